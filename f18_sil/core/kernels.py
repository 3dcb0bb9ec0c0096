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
from f18_sil.core import loop, schedule, wire_units
from f18_sim.core import atmosphere, engine, envelope, eom, saturation, sensors, stepper, turbulence

#: (module, the plain functions of it that the compiled code calls)
SOURCES = (
    (saturation, ("sat",)),
    (atmosphere, ("isa", "isa_density")),
    (engine, ("thrust_available", "thrust_rate_bounds", "engine_thrust_rate")),
    (turbulence, ("sigma_ft_s", "gust_at")),
    (sensors, ("measure_state", "measure_accel")),
    (eom, ("euler_angles", "density_ratio", "forces", "rates_rhs", "air_rates_rhs", "rhs", "gust_rhs",
           "velocity_jacobian_times", "engine_of", "turbulence_of")),
    (envelope, ("state_violation", "command_violation")),
    (stepper, ("rk4_plant", "accel_ned", "state_row", "plant_rows")),
    (reference, ("reference_derivative", "segment_at", "reference_step", "reference_outputs", "reference_rows")),
    (design_model, ("design_terms",)),
    (smc, ("condition_bound", "eq21_rhs", "outer_law", "limit_thrust", "engine_limited_law", "air_angle_rates",
           "air_data_filter", "outer_update")),
    (inner, ("homogeneity", "super_twisting", "limit_command", "inner_law", "inner_state",
             "on_outer_sample", "rate_transition", "actuate", "inner_update")),
    (schedule, ("outer_fires", "inner_fires", "computed_at", "delay_line", "run_length")),
    (wire_units, ("through_wire", "state_through_wire")),
    (loop, ("run_loop", "continuous_rates", "run_continuous")),
)
#: (module, function, its compiled replacement): in compiled code the replacement runs wherever the function is
#: called; the same results wherever their callers look (tests/unit/test_condition_bound.py), faster there, and
#: slower in Python, where the function itself runs
REPLACED = ((smc, "condition_number", "condition_bound"),)
#: inlined into their callers by numba's IR inliner (small functions called every plant step: a call with array
#: arguments costs more than their body). Only these: inlining the laws, or functions that change a named tuple's
#: arrays, compiled to wrong results here (numba 0.68.1, warning "variable ... is not in scope"); the golden and
#: engine-equality tests are what shows an addition to this list is safe.
INLINED = ("outer_fires", "inner_fires", "computed_at", "delay_line")


def source_files() -> list[Path]:
    """The files whose text the compiled code is made of (the laws', the loop's, and this list)."""
    return [Path(mod.__file__) for mod, _ in SOURCES] + [Path(__file__)]
