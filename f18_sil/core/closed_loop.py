"""The paper's closed loop, in-process, in two settings.

``multirate`` is the discrete law the ROS 2 graph runs: plant RK4 at ``plant_rate_hz``; every ``inner`` tick the inner
law runs on the sampled state and its deflections are held; every ``outer`` tick the outer law runs first (same
sample), then the inner law uses that fresh omega_v. Memory updates are forward Euler over the loop's own period.

Surface limits (``cfg.surface_limits``, on by default): rate and position limits of the command every inner period in
``multirate``; position limits only in ``continuous``.

``continuous`` is the paper's setting: every controller state (integrals of Eq. 12, xi, eta, the Eq. 43 filter) is
an ODE state and the laws are evaluated at every RK4 stage at ``continuous_rate_hz``; omega_v_dot comes from
the Eq. (43) filter on the continuous omega_v (there is no rate transition, so ``inner.omega_v_dot_source`` does not
apply).

Time is ``t_s = k * dt_s`` (integer k). Each run ends ``completed`` or ``diverged`` (non-finite value or a state out of
the envelope of the linear aerodynamics), with the step and the quantity named.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from f18_inner_ctrl.core.inner import (InnerController, InnerGains, SurfaceLimits, inner_constants)
from f18_inner_ctrl.core.stepper import InnerStepper
from f18_outer_ctrl.core.smc import ENGINE_NONE, OuterController, OuterGains, singular_message
from f18_outer_ctrl.core.stepper import OuterStepper
from f18_refgen.core.reference import CommandProfile, ReferenceGenerator
from f18_refgen.core.stepper import ReferenceStepper
from f18_sil.core.errors import DivergenceError, ParameterError, out_of_range
from f18_sil.core.loop import (BAD_COMMAND, BAD_STATE, COMPLETED, N_AUG, SINGULAR_B_S, Z_PLANT, Z_REF,
                               ContinuousWork, ReferenceSeries, Series, SeriesBuffer, reference_series,
                               run_continuous, run_loop)
from f18_sil.core.schedule import Schedule
from f18_sim.core.config import Key, keyed
from f18_sim.core.envelope import Envelope, command_violation, state_violation
from f18_sim.core.eom import IGAMMA, IV, IX, IZ, N_STATES, REFERENCE_STARTS, Plant, PlantOptions, engine_of
from f18_sim.core.params import F18Params
from f18_sim.core.sensors import SensorModel, SensorOptions, measure_state
from f18_sim.core.stepper import ACCEL_SOURCES, N_ROW_COLUMNS, PlantStepper, gust_series

FloatArray = NDArray[np.float64]
MODES = ("multirate", "continuous")


#: The loop rates' scenario keys (section ``rates``), declared once.
RATES_KEYS = (
    Key("plant_hz", "number", 1000.0, "plant RK4 rate (multirate)", "Hz", lo=1000.0, hi=100000.0, lo_open=False),
    Key("inner_hz", "number", 500.0, "inner loop rate; an integer divisor of plant_hz", "Hz", lo=0.0, hi=100000.0),
    Key("outer_hz", "number", 50.0, "outer loop rate; an integer divisor of inner_hz", "Hz", lo=0.0, hi=100000.0),
    Key("continuous_hz", "number", 2000.0, "RK4 rate of the continuous mode (the laws at every stage)", "Hz",
        lo=100.0, hi=100000.0, lo_open=False),
    Key("command_delay_steps", "integer", 0, "multirate: plant steps from a sample to the application of the "
        "commands computed on it (both loops; trim before the first); 0 is the paper's zero-delay law; must be 0 "
        "in continuous mode (docs/RESULTS.md: the delay margin)", "steps", lo=0, hi=1000, lo_open=False),
)
RATES = keyed(RATES_KEYS)
#: The run's own keys (top level), declared once.
RUN_KEYS = (Key("duration_s", "number", 80.0, "simulated time", "s", lo=0.0, hi=3600.0),)
RUN = keyed(RUN_KEYS)


@dataclass(frozen=True)
class Rates:
    plant_hz: float = RATES["plant_hz"].default
    inner_hz: float = RATES["inner_hz"].default
    outer_hz: float = RATES["outer_hz"].default
    continuous_hz: float = RATES["continuous_hz"].default
    command_delay_steps: int = RATES["command_delay_steps"].default

    def __post_init__(self) -> None:
        for key in RATES_KEYS:
            key.check(getattr(self, key.name), f"rates.{key.name}")
        for n in ("inner_hz", "outer_hz"):
            ratio = self.plant_hz / getattr(self, n)
            if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                raise ParameterError(out_of_range(f"rates.{n}", getattr(self, n),
                                                  f"an integer divisor of plant_hz = {self.plant_hz}"))
        r = self.inner_hz / self.outer_hz
        if abs(r - round(r)) > 1e-9 or round(r) < 1:
            raise ParameterError(out_of_range("rates.outer_hz", self.outer_hz,
                                              f"an integer divisor of inner_hz = {self.inner_hz}"))

    @property
    def plant_steps_per_inner(self) -> int:
        return round(self.plant_hz / self.inner_hz)

    @property
    def plant_steps_per_outer(self) -> int:
        return round(self.plant_hz / self.outer_hz)


@dataclass(frozen=True)
class ClosedLoopConfig:
    truth: F18Params
    nominal_outer: F18Params
    nominal_inner: F18Params
    profile: CommandProfile
    duration_s: float = RUN["duration_s"].default
    outer: OuterGains = OuterGains()
    inner: InnerGains = InnerGains()
    rates: Rates = Rates()
    ref_lambdas_per_s: tuple[float, float, float] = (0.2, 0.2, 0.2)
    plant_options: PlantOptions = PlantOptions()
    accel_source: str = "measured_no_surface"
    accel_observer_s: float = 0.5
    air_data_filter_s: float = 0.0
    envelope: Envelope = field(default_factory=Envelope)
    surface_limits: SurfaceLimits = SurfaceLimits()
    sensors: SensorOptions = SensorOptions()
    #: the state at t = 0 minus the trim, in the state's units (scenario section ``initial``, f18_sim.core.eom)
    initial_offset: tuple[float, ...] = (0.0,) * N_STATES
    reference_start: str = "trim"  # initial.reference: trim or aircraft

    def __post_init__(self) -> None:
        RUN["duration_s"].check(self.duration_s, "duration_s")
        if len(self.initial_offset) != N_STATES or not all(math.isfinite(v) for v in self.initial_offset):
            raise ParameterError(out_of_range("initial", self.initial_offset, f"{N_STATES} finite offsets"))
        if self.reference_start not in REFERENCE_STARTS:
            raise ParameterError(out_of_range("initial.reference", self.reference_start,
                                              f"one of {REFERENCE_STARTS}"))
        if self.accel_source not in ACCEL_SOURCES:
            raise ParameterError(out_of_range("outer.accel_source", self.accel_source, f"one of {ACCEL_SOURCES}"))
        if self.air_data_filter_s > 0.0 and self.accel_source not in ("observer", "measured"):
            raise ParameterError(out_of_range("outer.air_data_filter_s", self.air_data_filter_s,
                                              "0 unless outer.accel_source is 'observer' or 'measured' (the "
                                              "filter's kinematics need the accelerometers)"))
        if self.inner.tau_s < 2.0 / self.rates.inner_hz:  # Eq. (43) cannot be resolved below two inner periods
            raise ParameterError(out_of_range("inner.tau_s", self.inner.tau_s,
                                              f">= 2 inner periods = {2.0 / self.rates.inner_hz:g} s"))


SERIES = Series._fields


@dataclass
class RunResult:
    """Time histories at the plant rate (multirate) or the integration rate (continuous)."""

    mode: str
    t_s: FloatArray
    x: FloatArray  # (n, 13)
    delta_rad: FloatArray  # (n, 3), held values applied over [t_k, t_k+1)
    thrust_rate_lbf_s: FloatArray  # (n,)
    omega_v_rad_s: FloatArray  # (n, 3)
    X1r_ft: FloatArray  # (n, 3)
    s1: FloatArray  # (n, 4)
    V_chi_gamma_r: FloatArray  # (n, 3)
    diverged: bool
    reason: str
    t_final_s: float
    command_bounds: tuple | None = None  # surface limits applied: (lo, hi, max_step, n_inner); None: unlimited
    engine: tuple | None = None  # the engine constants of the truth plant (f18_sim.core.engine); None: free thrust
    surfaces: tuple | None = None  # (trim deflections [rad], absolute limits [[lo, hi] deg] or None): surfaces_of
    position_error_ft: FloatArray | None = None  # (n, 3) the navigation solution's error (sensors); None: exact

    def as_arrays(self) -> dict[str, FloatArray]:
        return {k: getattr(self, k) for k in SERIES}


def command_bounds(cfg: ClosedLoopConfig, mode: str = "multirate") -> tuple | None:
    """The surface limits as the run applies them (for the saturated-fraction metric), or None when off."""
    lims = cfg.surface_limits
    if not lims.enabled:
        return None
    if mode == "continuous":
        lo, hi, _ = lims.bounds(cfg.truth.delta_e_trim_rad, 1.0 / cfg.rates.continuous_hz)
        return lo, hi, (math.inf,) * 3, 1
    n_inner = cfg.rates.plant_steps_per_inner
    return (*lims.bounds(cfg.truth.delta_e_trim_rad, n_inner / cfg.rates.plant_hz), n_inner)


def surfaces_of(cfg: ClosedLoopConfig) -> tuple:
    """(trim deflections (a, r, e) [rad], the absolute surface limits [[lo, hi] deg] or None when off): what the
    metrics need for the absolute deflection ranges."""
    lims = cfg.surface_limits
    limits = [[lims.min_deg[i], lims.max_deg[i]] for i in range(3)] if lims.enabled else None
    return (0.0, 0.0, cfg.truth.delta_e_trim_rad), limits


def engine_limits(cfg: ClosedLoopConfig) -> tuple | None:
    """The truth plant's engine constants (f18_sim.core.engine), or None for the paper's free thrust."""
    if not cfg.plant_options.engine.on:
        return None
    return engine_of(Plant(cfg.truth, cfg.plant_options).coefficients)


def check_state(x: FloatArray, cfg: ClosedLoopConfig, t_s: float) -> None:
    """Raise DivergenceError naming the quantity, if the state ``x`` is non-finite or out of the envelope."""
    code = state_violation(np.asarray(x, dtype=float), envelope_constants(cfg))
    if code:
        raise DivergenceError(cfg.envelope.state_message(code, x, cfg.truth.alpha0_rad, t_s))


def check_command(delta: FloatArray, thrust_rate_lbf_s: float, cfg: ClosedLoopConfig, t_s: float) -> None:
    """Raise DivergenceError if a command is non-finite or a deflection is beyond the envelope."""
    code = command_violation(np.asarray(delta, dtype=float), float(thrust_rate_lbf_s), envelope_constants(cfg))
    if code:
        raise DivergenceError(cfg.envelope.command_message(code, delta, thrust_rate_lbf_s, t_s))


def check_envelope(x: FloatArray, delta: FloatArray, cfg: ClosedLoopConfig, t_s: float,
                   thrust_rate_lbf_s: float = 0.0) -> None:
    """:func:`check_state` then :func:`check_command`."""
    check_state(x, cfg, t_s)
    check_command(delta, thrust_rate_lbf_s, cfg, t_s)


def envelope_constants(cfg: ClosedLoopConfig) -> tuple:
    """The envelope as the check functions take it (:meth:`Envelope.constants`)."""
    return cfg.envelope.constants(cfg.truth.alpha0_rad, cfg.truth.V0_ft_s)


# --- the steppers of each role, for either engine ---------------------------------------------------------------
ENGINES = ("fast", "reference")


def jit_of(engine: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """How the step functions run: compiled (``fast``: ahead of time when built, else by numba now,
    :mod:`f18_sil.core.native`) or as written (``reference``)."""
    if engine not in ENGINES:
        raise ParameterError(out_of_range("engine", engine, f"one of {ENGINES}"))
    if engine == "reference":
        return lambda f: f
    from f18_sil.core.native import fast

    return fast


def schedule_of(cfg: ClosedLoopConfig) -> Schedule:
    return Schedule.of(cfg.rates, cfg.duration_s)


def plant_stepper(cfg: ClosedLoopConfig, engine: str = "fast") -> PlantStepper:
    s = schedule_of(cfg)
    gusts = gust_series(cfg.plant_options, s.n_steps + 1, s.dt_s, cfg.truth.V0_ft_s)
    plant = Plant(cfg.truth, cfg.plant_options)
    return PlantStepper(plant, 1.0 / cfg.rates.plant_hz, cfg.accel_source, jit_of(engine), gusts,
                        plant.initial_state(cfg.initial_offset))


def reference_stepper(cfg: ClosedLoopConfig, engine: str = "fast") -> ReferenceStepper:
    """The reference from where the aircraft is, or is planned to be, at t = 0 as it knows it. ``initial.reference
    = trim``: the trim point (an ``initial`` offset is an initial tracking error), plus the navigation solution's
    error at step 0 with sensors (a maneuver starts from the navigated position, so the position bias is common to
    the aircraft and its reference and no step of it is commanded). ``aircraft``: engaged on the aircraft's state at
    step 0 as the loops see it (position, V, chi, gamma; through the sensors when they are on)."""
    V_chi_gamma_0 = None
    if cfg.reference_start == "aircraft":
        xm = Plant(cfg.truth, cfg.plant_options).initial_state(cfg.initial_offset)
        if cfg.sensors.on:
            x0, xm = xm, np.empty(N_STATES)
            measure_state(x0, 0, sensor_model(cfg, "reference").errors, xm)
        X1_0, V_chi_gamma_0 = xm[IX:IZ + 1], [float(v) for v in xm[IV:IGAMMA + 1]]
    else:
        X1_0 = np.array([0.0, 0.0, -cfg.truth.H_ft])
        if cfg.sensors.on:
            X1_0 = X1_0 + sensor_model(cfg, "reference").errors[0, 0:3]
    return ReferenceStepper(ReferenceGenerator(cfg.profile, cfg.ref_lambdas_per_s), 1.0 / cfg.rates.plant_hz,
                            [float(v) for v in X1_0], jit_of(engine), V_chi_gamma_0)


def sensor_model(cfg: ClosedLoopConfig, engine: str = "fast") -> SensorModel:
    """The run's sensors (f18_sim.core.sensors), as the loop and each controller node see them."""
    s = schedule_of(cfg)
    return SensorModel(cfg.sensors, s.n_steps + 1, s.dt_s, jit_of(engine))


def outer_controller(cfg: ClosedLoopConfig) -> OuterController:
    """The outer law on the design model, with the limits the truth plant's engine control reports."""
    engine = engine_limits(cfg) or ENGINE_NONE
    e = cfg.plant_options.engine
    tau = cfg.accel_observer_s if cfg.accel_source == "observer" else 0.0
    return OuterController(cfg.nominal_outer, cfg.outer, engine, e.anti_windup, e.reallocate, tau,
                           cfg.air_data_filter_s)


def outer_stepper(cfg: ClosedLoopConfig, engine: str = "fast") -> OuterStepper:
    s = schedule_of(cfg)
    return OuterStepper(outer_controller(cfg), s.n_outer * s.dt_s, jit_of(engine))


def inner_stepper(cfg: ClosedLoopConfig, engine: str = "fast") -> InnerStepper:
    s = schedule_of(cfg)
    return InnerStepper(inner_constants(cfg.nominal_inner, cfg.inner, s.n_inner * s.dt_s, s.n_outer * s.dt_s,
                                        cfg.surface_limits, cfg.truth.delta_e_trim_rad),
                        Plant(cfg.nominal_inner).coefficients, jit_of(engine))


STEPPERS = {"plant": plant_stepper, "reference": reference_stepper, "outer": outer_stepper, "inner": inner_stepper}


def role_stepper(cfg: ClosedLoopConfig, role: str, engine: str = "fast", warm: bool = False) -> Any:
    """The stepper of a node of the graph; ``warm``: call its entry points once first (compile or load them now,
    not in the first step of a run), on a separate stepper, so that nothing of the returned one changes."""
    if warm:  # the entry points the node calls, and only those
        st, x = STEPPERS[role](cfg, engine), Plant(cfg.truth, cfg.plant_options).trim_state()
        if role == "plant":
            st.first_row(envelope_constants(cfg), -1, np.empty(N_ROW_COLUMNS))
            st.step_rows(np.zeros(3), 0.0, envelope_constants(cfg), -1, np.empty((1, N_ROW_COLUMNS)), 0, 1)
            st.true_accel_ned(x, np.zeros(3), 0)  # the imu topic's
        elif role == "reference":
            st.next_rows(1)
        elif role == "outer":
            st.update(x, np.zeros((4, 3)), np.zeros(3))
        else:
            st.on_outer(np.zeros(3), 0.0)
            st.update(x, 0.0)
    return STEPPERS[role](cfg, engine)


def warm_up(cfg: ClosedLoopConfig) -> float:
    """Compile (first run after an edit) or load every entry point the graph's nodes use, by one short run of each
    node's stepper in this process, so that the nodes started next only load the cache (nothing to compile when
    the ahead-of-time module is built for these sources and types). Returns the seconds."""
    t0 = time.perf_counter()
    for role in STEPPERS:
        role_stepper(cfg, role, "fast", warm=True)
    return time.perf_counter() - t0


def compiled_loop() -> Callable[..., Any]:
    """The compiled :func:`~f18_sil.core.loop.run_loop`: the ahead-of-time module's, or numba's, compiled or loaded
    from the cache now (a short run)."""
    from f18_sil.core import native

    if (run := native.entry(run_loop)) is not None:
        return run
    from f18_sil.core.compiled import jit

    run = jit(run_loop)
    if not run.signatures:
        from f18_sil.core import scenario as sc

        simulate_multirate(sc.load("paper-fc1-turn", ["duration_s=0.1"]).config, "fast")
    return run


# --- multirate ------------------------------------------------------------------------------------------------------

def end_reason(cfg: ClosedLoopConfig, end: int, t_fail_s: float, cond: float, code: int, fail: FloatArray) -> str:
    """How a run of :func:`run_loop` or :func:`run_continuous` ended, from what it returned (``end``, cond(B_s), the
    check code) and ``fail`` (the state, or the commands, at the step it ended, at ``t_fail_s``)."""
    if end == BAD_STATE:
        return cfg.envelope.state_message(code, fail, cfg.truth.alpha0_rad, t_fail_s)
    if end == BAD_COMMAND:
        return cfg.envelope.command_message(code, fail[:3], float(fail[3]), t_fail_s)
    if end == SINGULAR_B_S:
        return singular_message(cond, fail)
    return "completed"


def reference_of_run(ref: ReferenceStepper, sched: Schedule, engine: str = "fast") -> ReferenceSeries:
    """The reference of a multirate run from the stepper's state (:func:`f18_sil.core.loop.reference_series`; the
    stepper is left as it was)."""
    out = ReferenceSeries.empty(sched)
    jit_of(engine)(reference_series)(ref.r.copy(), ref.gen.segs, ref.gen.lam, sched, *out)
    return out


def simulate_multirate(cfg: ClosedLoopConfig, engine: str = "fast", buffer: SeriesBuffer | None = None) -> RunResult:
    """The discrete multirate law (outer 50 Hz, inner 500 Hz, plant 1 kHz by default), zero-order holds:
    :func:`f18_sil.core.loop.run_loop`, compiled (``fast``) or as written (``reference``). ``buffer``: the
    series' memory, reused (the result's arrays are then valid until the buffer's next run)."""
    run = jit_of(engine)(run_loop)
    sched = schedule_of(cfg)
    # the constants and initial states of the nodes' own steppers (their step functions are not called here)
    plant, ref = plant_stepper(cfg, "reference"), reference_stepper(cfg, "reference")
    outer, inner = outer_stepper(cfg, "reference"), inner_stepper(cfg, "reference")
    sensors = sensor_model(cfg, "reference")
    buffer = SeriesBuffer() if buffer is None else buffer
    key = (engine, ref.r.tobytes(), ref.gen.segs.tobytes(), ref.gen.lam.tobytes(), sched)
    reference = buffer.reference(key, lambda: reference_of_run(ref, sched, engine))
    out = buffer.series(sched.n_steps + 1, reference)
    fail = np.full(N_STATES, np.nan)
    end, rows, cond, code = run(plant.x.copy(), plant.plant.coefficients, plant.c_accel, cfg.accel_source != "design",
                                reference.outer_R, outer.K, inner.K, inner.c_nominal, envelope_constants(cfg), sched,
                                out, fail, plant.gusts, cfg.sensors.on, sensors.errors)
    reason = end_reason(cfg, end, rows * sched.dt_s, cond, code, fail)
    m = rows
    return RunResult("multirate", *(a[:m] for a in out), end != COMPLETED, reason,
                     float(out.t_s[m - 1]) if m else 0.0, command_bounds(cfg), engine_limits(cfg), surfaces_of(cfg),
                     sensors.position_error_ft(m))


# --- continuous ------------------------------------------------------------------------------------------------------
def check_continuous(cfg: ClosedLoopConfig) -> None:
    """Raise ParameterError naming the first setting the continuous mode does not define (before anything runs)."""
    if cfg.accel_source in ("measured", "observer"):
        raise ParameterError(f"outer.accel_source = '{cfg.accel_source}' is not defined in continuous mode (an "
                             "algebraic loop through the elevator lift); allowed there: 'design', "
                             "'measured_no_surface'")
    if cfg.rates.command_delay_steps:
        raise ParameterError(out_of_range("rates.command_delay_steps", cfg.rates.command_delay_steps,
                                          "0 in continuous mode (a delay in plant steps is a multirate setting)"))
    if cfg.plant_options.turbulence != "none":
        raise ParameterError(out_of_range("turbulence.severity", cfg.plant_options.turbulence,
                                          "'none' in continuous mode (the gust series is sampled at the plant rate)"))
    if cfg.sensors.on:
        raise ParameterError(out_of_range("sensors.model", cfg.sensors.model,
                                          "'none' in continuous mode (the errors are sampled at the plant rate)"))
    if any(cfg.initial_offset):
        raise ParameterError(out_of_range("initial", "an offset from the trim", "none in continuous mode (its "
                                          "Eq. (43) filter starts at rest on a zero omega_v: an initial error makes "
                                          "omega_v_dot a step at t = 0)"))


def simulate_continuous(cfg: ClosedLoopConfig, engine: str = "fast",
                        progress: Callable[[int, int], None] | None = None) -> RunResult:
    """The paper's continuous-time closed loop, RK4 at ``rates.continuous_hz`` with the laws in the ODE:
    :func:`f18_sil.core.loop.run_continuous`, compiled (``fast``) or as written (``reference``), 1% of the run
    per call so that ``progress`` hears of it."""
    check_continuous(cfg)
    run = jit_of(engine)(run_continuous)
    # inner.omega_v_dot_source is the multirate rate transition; here omega_v is continuous and Eq. (43) is used
    dt = 1.0 / cfg.rates.continuous_hz
    plant = Plant(cfg.truth, cfg.plant_options)
    c_accel = PlantStepper(plant, dt, cfg.accel_source).c_accel  # the accelerometer's airframe
    refgen = ReferenceGenerator(cfg.profile, cfg.ref_lambdas_per_s)
    outer = outer_controller(cfg)
    inner = InnerController(cfg.nominal_inner, cfg.inner)
    n_steps = int(round(cfg.duration_s * cfg.rates.continuous_hz))
    z = np.zeros(N_AUG)
    z[Z_PLANT:Z_PLANT + N_STATES] = plant.initial_state(cfg.initial_offset)
    z[Z_REF:Z_REF + 12] = refgen.initial_state(plant.trim_state()[IX:IZ + 1])  # the planned start (as multirate)
    lims = cfg.surface_limits
    lo, hi = (np.asarray(b, dtype=float) for b in lims.bounds(cfg.truth.delta_e_trim_rad, dt)[:2])
    out = Series.empty(n_steps + 1)
    fail = np.full(N_STATES, np.nan)
    w = ContinuousWork.empty()
    env = envelope_constants(cfg)
    chunk = max(100, (n_steps + 1) // 100)  # a call per 1% of the run: the progress bar's resolution
    end, rows, cond, code = COMPLETED, 0, 0.0, 0
    for k0 in range(0, n_steps + 1, chunk):
        end, rows, cond, code = run(z, k0, min(k0 + chunk, n_steps + 1), n_steps, dt, plant.coefficients, c_accel,
                                    cfg.accel_source != "design", refgen.segs, refgen.lam, outer.constants,
                                    inner.constants, inner.c_nominal, cfg.inner.tau_s, lims.enabled, lo, hi, env,
                                    out, fail, w)
        if progress is not None:
            progress(min(rows, n_steps), n_steps)
        if end != COMPLETED:
            break
    reason = end_reason(cfg, end, rows * dt, cond, code, fail)
    m = rows
    return RunResult("continuous", *(a[:m] for a in out), end != COMPLETED, reason,
                     float(out.t_s[m - 1]) if m else 0.0, command_bounds(cfg, "continuous"), engine_limits(cfg),
                     surfaces_of(cfg))


def simulate(cfg: ClosedLoopConfig, mode: str = "multirate", engine: str = "fast",
             progress: Callable[[int, int], None] | None = None) -> RunResult:
    """Run ``cfg`` in ``mode``. ``engine``: ``fast`` runs the compiled loop (:mod:`f18_sil.core.compiled`),
    ``reference`` the same functions as written, in Python; the continuous mode reports (steps done, steps) to
    ``progress`` at every 1% of the run (the multirate loop is one compiled call)."""
    if mode not in MODES:
        raise ParameterError(out_of_range("mode", mode, f"one of {MODES}"))
    if engine not in ENGINES:
        raise ParameterError(out_of_range("engine", engine, f"one of {ENGINES}"))
    if mode == "continuous":
        return simulate_continuous(cfg, engine, progress)
    return simulate_multirate(cfg, engine)
