"""The compiled engine: the laws' own functions, compiled with numba as they are. No arithmetic lives here.

Each model and controller package writes its step functions once, as plain functions of arrays, tuples and named
tuples (:data:`SOURCES` lists them). This module registers them with numba, so that a compiled function calling
another one compiles the callee too, and :func:`jit` returns the compiled form of an entry point (the whole loop
:func:`f18_sil.core.loop.run_loop`, or a node's step function). The readable engine calls the same functions
uncompiled; an edit of a law changes both.

The compiled code is cached on disk (numba ``cache=True``) in a directory keyed by a hash of every source file
listed here: numba itself checks only the time stamp of the file the entry point is defined in, and the laws it
inlines live in other files. Set ``NUMBA_CACHE_DIR`` to put the cache elsewhere.

The entry points compile with numba's ``error_model="numpy"``: a division by zero gives inf or nan, as numpy's does
(and the envelope check ends the run on it), instead of a check and a Python exception at every division; the
arithmetic is the same, so the results are bit for bit those of the Python error model, and faster
(docs/PERFORMANCE.md).
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path
from typing import Any, Callable

import numba
from numba.extending import register_jitable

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
    (smc, ("eq21_rhs", "outer_law", "limit_thrust", "engine_limited_law", "air_angle_rates", "air_data_filter",
           "outer_update")),
    (inner, ("homogeneity", "super_twisting", "limit_command", "inner_law", "inner_state",
             "on_outer_sample", "rate_transition", "actuate", "inner_update")),
    (schedule, ("outer_fires", "inner_fires", "computed_at", "delay_line", "run_length")),
    (wire_units, ("through_wire", "state_through_wire")),
    (loop, ("run_loop", "continuous_rates", "run_continuous")),
)
#: inlined into their callers by numba's IR inliner (small functions called every plant step: a call with array
#: arguments costs more than their body). Only these: inlining the laws, or functions that change a named tuple's
#: arrays, compiled to wrong results here (numba 0.68.1, warning "variable ... is not in scope"); the golden and
#: engine-equality tests are what shows an addition to this list is safe.
INLINED = ("outer_fires", "inner_fires", "computed_at", "delay_line")
for _mod, _names in SOURCES:
    for _name in _names:
        register_jitable(inline="always" if _name in INLINED else "never")(getattr(_mod, _name))


def _cache_dir() -> str:
    """A cache directory per version of the compiled sources and of numba."""
    h = hashlib.sha256(numba.__version__.encode())
    for mod, _ in SOURCES:
        h.update(Path(mod.__file__).read_bytes())
    h.update(Path(__file__).read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "f18-sil" / "numba" / h.hexdigest()[:16])


_compiled: dict[Callable[..., Any], Callable[..., Any]] = {}
JIT_OPTIONS = {"cache": True, "error_model": "numpy"}


def jit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """The compiled form of the plain function ``fn`` (one of :data:`SOURCES`), made once per process; numba
    compiles it on its first call, or loads it from the cache."""
    if fn not in _compiled:
        if os.environ.get("NUMBA_CACHE_DIR"):
            _compiled[fn] = numba.njit(**JIT_OPTIONS)(fn)
        else:
            saved = numba.config.CACHE_DIR
            numba.config.CACHE_DIR = _cache_dir()
            try:
                _compiled[fn] = numba.njit(**JIT_OPTIONS)(fn)
            finally:
                numba.config.CACHE_DIR = saved
    return _compiled[fn]


def warm_up(cfg: Any) -> float:
    """Compile (first run after an edit) or load every entry point the graph's nodes use, by one short run of each
    node's stepper in this process, so that the nodes started next only load the cache. Returns the seconds."""
    from f18_sil.core.closed_loop import STEPPERS, role_stepper

    t0 = time.perf_counter()
    for role in STEPPERS:
        role_stepper(cfg, role, "fast", warm=True)
    return time.perf_counter() - t0
