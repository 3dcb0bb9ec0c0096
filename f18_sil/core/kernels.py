"""The plain functions the compiled engines compile, listed once: numba's just-in-time engine
(:mod:`f18_sil.core.compiled`) and the ahead-of-time build (:mod:`f18_sil.core.aot`, loaded by
:mod:`f18_sil.core.native`) compile these and nothing else. No numba here: a process that runs the ahead-of-time
module reads this list without importing numba.
"""

from __future__ import annotations

from pathlib import Path

from f18_inner_ctrl.core import inner
from f18_outer_ctrl.core import _design_model_generated as design_model
from f18_outer_ctrl.core import smc
from f18_refgen.core import reference
from f18_sil.core import loop, metrics, schedule, wire_units
from f18_sim.core import atmosphere, engine, envelope, eom, fused, saturation, sensors, stepper, turbulence

#: (module, the plain functions of it that the compiled code calls)
SOURCES = (
    (saturation, ("sat",)),
    (atmosphere, ("isa", "isa_density")),
    (engine, ("thrust_available", "thrust_rate_bounds", "engine_thrust_rate")),
    (turbulence, ("sigma_ft_s", "gust_at")),
    (sensors, ("measure_state", "measure_accel")),
    (eom, ("euler_angles", "density_ratio", "forces", "rates_rhs", "air_rates_rhs", "rhs", "gust_rhs",
           "velocity_jacobian_times", "engine_of", "turbulence_of", "air_relative", "thrust_derivative")),
    (envelope, ("state_violation", "command_violation")),
    (stepper, ("rk4_plant", "accel_ned", "state_row", "plant_rows")),
    (reference, ("reference_derivative", "segment_at", "reference_step", "reference_outputs", "reference_rows")),
    (design_model, ("design_terms",)),
    (smc, ("condition_bound", "eq21_rhs", "outer_law", "limit_thrust", "engine_limited_law", "air_angle_rates",
           "air_data_filter", "outer_update")),
    (inner, ("homogeneity", "super_twisting", "limit_command", "inner_law", "nominal_rates", "matvec3", "inner_state",
             "on_outer_sample", "rate_transition", "phase_compensated", "actuate", "inner_update")),
    (schedule, ("outer_fires", "inner_fires", "computed_at", "delay_line", "run_length")),
    (wire_units, ("through_wire", "state_through_wire")),
    (loop, ("reference_series", "run_loop", "continuous_rates", "run_continuous")),
    (metrics, ("series_reductions",)),
)
#: (module, function, its compiled replacement): in compiled code the replacement runs wherever the function is
#: called; the same results wherever their callers look (tests/unit/test_condition_bound.py), faster there, and
#: slower in Python, where the function itself runs
REPLACED = ((smc, "condition_number", "condition_bound"),)
#: (module, function): plain functions that compiled code runs as one machine operation (f18_sil.core.compiled):
#: the fused multiply-add, exact in both (tests/unit/test_fused.py)
INTRINSICS = ((fused, "fma"),)
#: inlined into their callers by numba's IR inliner: functions called every plant or inner step, where a call costs
#: more than their body, or costs much (the plant's derivative and its RK4 step: the 54 coefficients copied into
#: each call; the inner law's pieces: the reference counts of the arrays passed). Each assigns every name once: the
#: inliner can lose a name assigned on two paths and compile other numbers (numba issue 7802; it did, in gust_rhs),
#: which f18_sil.core.compiled.guard_inliner turns into an error and tests/unit/test_fused.py checks in their
#: sources.
INLINED = ("outer_fires", "inner_fires", "computed_at", "delay_line", "gust_rhs", "rk4_plant", "rate_transition",
           "actuate", "inner_law", "matvec3")


def source_files() -> list[Path]:
    """The files whose text the compiled code is made of (the laws', the loop's, and this list)."""
    return [Path(mod.__file__) for mod, _ in SOURCES + INTRINSICS] + [Path(__file__)]
