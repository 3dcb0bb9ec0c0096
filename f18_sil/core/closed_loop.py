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

import collections
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from f18_inner_ctrl.core.inner import InnerController, InnerGains, SurfaceLimits
from f18_inner_ctrl.core.inner import limit_command
from f18_inner_ctrl.core.stepper import InnerStepper
from f18_outer_ctrl.core.smc import OuterController, OuterGains
from f18_outer_ctrl.core.stepper import OuterStepper
from f18_refgen.core.reference import CommandProfile, ReferenceGenerator
from f18_refgen.core.stepper import ReferenceStepper
from f18_sil.core.errors import DivergenceError, F18SilError, ParameterError, out_of_range
from f18_sim.core.eom import IALPHA, IBETA, IGAMMA, IP, IR, IV, IX, IZ, N_STATES, Plant, PlantOptions
from f18_sim.core.params import F18Params
from f18_sim.core.stepper import ACCEL_SOURCES, PlantStepper

FloatArray = NDArray[np.float64]
MODES = ("multirate", "continuous")


@dataclass(frozen=True)
class Rates:
    plant_hz: float = 1000.0
    inner_hz: float = 500.0
    outer_hz: float = 50.0
    continuous_hz: float = 2000.0
    #: plant steps from a sample to the application of the commands computed on it (multirate): 0 is the ideal
    #: zero-delay law; n >= 1 is a computational delay budget, what a real-time loop needs (README "Real time")
    command_delay_steps: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.command_delay_steps, int) or not 0 <= self.command_delay_steps <= 1000:
            raise ParameterError(out_of_range("rates.command_delay_steps", self.command_delay_steps,
                                              "an integer in [0, 1000] (plant steps)"))
        for n in ("plant_hz", "inner_hz", "outer_hz", "continuous_hz"):
            v = getattr(self, n)
            if not math.isfinite(v) or v <= 0.0:
                raise ParameterError(out_of_range(f"rates.{n}", v, "> 0"))
        if self.plant_hz < 1000.0:
            raise ParameterError(out_of_range("rates.plant_hz", self.plant_hz, ">= 1000 Hz"))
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
class Envelope:
    """Where the linear aerodynamics of Eqs. (3), (5) are credible; leaving it ends the run as diverged."""

    max_abs_dalpha_rad: float = math.radians(30.0)
    max_abs_beta_rad: float = math.radians(30.0)
    max_abs_gamma_rad: float = math.radians(85.0)
    V_ratio_range: tuple[float, float] = (0.3, 2.0)
    max_abs_rate_rad_s: float = 10.0
    max_abs_deflection_rad: float = math.radians(90.0)


@dataclass(frozen=True)
class ClosedLoopConfig:
    truth: F18Params
    nominal_outer: F18Params
    nominal_inner: F18Params
    profile: CommandProfile
    duration_s: float = 80.0
    outer: OuterGains = OuterGains()
    inner: InnerGains = InnerGains()
    rates: Rates = Rates()
    ref_lambdas_per_s: tuple[float, float, float] = (0.2, 0.2, 0.2)
    plant_options: PlantOptions = PlantOptions()
    accel_source: str = "measured_no_surface"
    envelope: Envelope = field(default_factory=Envelope)
    surface_limits: SurfaceLimits = SurfaceLimits()

    def __post_init__(self) -> None:
        if not math.isfinite(self.duration_s) or not 0.0 < self.duration_s <= 3600.0:
            raise ParameterError(out_of_range("duration_s", self.duration_s, "(0, 3600] s"))
        if self.accel_source not in ACCEL_SOURCES:
            raise ParameterError(out_of_range("outer.accel_source", self.accel_source, f"one of {ACCEL_SOURCES}"))
        if self.inner.tau_s < 2.0 / self.rates.inner_hz:  # Eq. (43) cannot be resolved below two inner periods
            raise ParameterError(out_of_range("inner.tau_s", self.inner.tau_s,
                                              f">= 2 inner periods = {2.0 / self.rates.inner_hz:g} s"))


SERIES = ("t_s", "x", "delta_rad", "thrust_rate_lbf_s", "omega_v_rad_s", "X1r_ft", "s1", "V_chi_gamma_r")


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

    def as_arrays(self) -> dict[str, FloatArray]:
        return {k: getattr(self, k) for k in SERIES}


class _Recorder:
    def __init__(self, n: int) -> None:
        self.t = np.full(n, np.nan)
        self.x = np.full((n, N_STATES), np.nan)
        self.delta = np.full((n, 3), np.nan)
        self.tdot = np.full(n, np.nan)
        self.omega_v = np.full((n, 3), np.nan)
        self.X1r = np.full((n, 3), np.nan)
        self.s1 = np.full((n, 4), np.nan)
        self.vcg = np.full((n, 3), np.nan)
        self.n = 0

    def put(self, t: float, x: FloatArray, delta: FloatArray, tdot: float, omega_v: FloatArray, X1r: FloatArray,
            s1: FloatArray, vcg: FloatArray) -> None:
        i = self.n
        self.t[i], self.x[i], self.delta[i], self.tdot[i] = t, x, delta, tdot
        self.omega_v[i], self.X1r[i], self.s1[i], self.vcg[i] = omega_v, X1r, s1, vcg
        self.n += 1

    def result(self, mode: str, diverged: bool, reason: str, command_bounds: tuple | None = None) -> RunResult:
        n = self.n
        return RunResult(mode, self.t[:n], self.x[:n], self.delta[:n], self.tdot[:n], self.omega_v[:n],
                         self.X1r[:n], self.s1[:n], self.vcg[:n], diverged, reason,
                         float(self.t[n - 1]) if n else 0.0, command_bounds)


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


def check_state(x: FloatArray, cfg: ClosedLoopConfig, t_s: float) -> None:
    """Raise DivergenceError naming the quantity, if the state ``x`` is non-finite or out of the envelope."""
    env, tr = cfg.envelope, cfg.truth
    if not np.all(np.isfinite(x)):
        bad = [i for i in range(N_STATES) if not math.isfinite(x[i])]
        raise DivergenceError(f"t = {t_s:.4f} s: non-finite state component(s) {bad}")
    checks = [
        ("|alpha - alpha0|", abs(x[IALPHA] - tr.alpha0_rad), env.max_abs_dalpha_rad),
        ("|beta|", abs(x[IBETA]), env.max_abs_beta_rad),
        ("|gamma|", abs(x[IGAMMA]), env.max_abs_gamma_rad),
        ("max |p, q, r|", float(np.max(np.abs(x[IP:IR + 1]))), env.max_abs_rate_rad_s),
    ]
    for name, v, lim in checks:
        if v > lim:
            raise DivergenceError(f"t = {t_s:.4f} s: {name} = {v:.4g} exceeds the envelope limit {lim:.4g}")
    lo, hi = env.V_ratio_range
    if not lo * tr.V0_ft_s < x[IV] < hi * tr.V0_ft_s:
        raise DivergenceError(f"t = {t_s:.4f} s: V = {x[IV]:.2f} ft/s outside ({lo} V0, {hi} V0)")


def check_command(delta: FloatArray, thrust_rate_lbf_s: float, cfg: ClosedLoopConfig, t_s: float) -> None:
    """Raise DivergenceError if a command is non-finite or a deflection is beyond the envelope."""
    if not np.all(np.isfinite(delta)):
        raise DivergenceError(f"t = {t_s:.4f} s: non-finite deflection command {delta.tolist()}")
    if not math.isfinite(thrust_rate_lbf_s):
        raise DivergenceError(f"t = {t_s:.4f} s: non-finite thrust-rate command {thrust_rate_lbf_s}")
    v, lim = float(np.max(np.abs(delta))), cfg.envelope.max_abs_deflection_rad
    if v > lim:
        raise DivergenceError(f"t = {t_s:.4f} s: max |delta| = {v:.4g} exceeds the envelope limit {lim:.4g}")


def check_envelope(x: FloatArray, delta: FloatArray, cfg: ClosedLoopConfig, t_s: float,
                   thrust_rate_lbf_s: float = 0.0) -> None:
    """:func:`check_state` then :func:`check_command`."""
    check_state(x, cfg, t_s)
    check_command(delta, thrust_rate_lbf_s, cfg, t_s)


class MultirateLoop:
    """The discrete multirate closed loop, one plant step at a time: the same steppers the ROS 2 nodes wrap."""

    def __init__(self, cfg: ClosedLoopConfig) -> None:
        self.cfg = cfg
        r = cfg.rates
        self.dt_s = 1.0 / r.plant_hz
        self.n_inner, self.n_outer = r.plant_steps_per_inner, r.plant_steps_per_outer
        plant = Plant(cfg.truth, cfg.plant_options)
        self.plant = PlantStepper(plant, self.dt_s, cfg.accel_source)
        self.ref = ReferenceStepper(ReferenceGenerator(cfg.profile, cfg.ref_lambdas_per_s), self.dt_s,
                                    self.plant.x[IX:IZ + 1])
        self.outer = OuterStepper(OuterController(cfg.nominal_outer, cfg.outer), self.n_outer * self.dt_s)
        self.inner = InnerStepper(InnerController(cfg.nominal_inner, cfg.inner), self.n_inner * self.dt_s,
                                  self.n_outer * self.dt_s, cfg.surface_limits, cfg.truth.delta_e_trim_rad)
        self.delta = np.zeros(3)  # the commands as computed (held between the loops' steps)
        self.thrust_rate = 0.0
        self.s1 = np.zeros(4)
        # the commands as applied: those computed rates.command_delay_steps plant steps earlier (trim before)
        self.delay = cfg.rates.command_delay_steps
        self._computed: collections.deque[tuple[np.ndarray, float]] = collections.deque()
        self.delta_applied = np.zeros(3)
        self.thrust_rate_applied = 0.0

    def controls(self) -> None:
        """The laws due at the current step k, on the sampled state: outer first (same sample), then inner."""
        k, t = self.plant.k, self.plant.k * self.dt_s
        if k % self.n_outer == 0:
            # the accelerometer sees the deflections the aircraft has (applied over the last plant step)
            out = self.outer.update(self.plant.x, self.ref.at(k), self.plant.measured_accel(self.delta_applied))
            self.thrust_rate = float(out.u_c[0])
            self.inner.on_outer(out.u_c[1:], t)
            self.s1 = out.s1
        if k % self.n_inner == 0:
            self.delta = self.inner.update(self.plant.x, t).delta_rad
        # the commands in force over [k, k + 1]: computed at k - delay (a pure delay of the held signals)
        self._computed.append((self.delta, self.thrust_rate))
        if len(self._computed) > self.delay:
            self.delta_applied, self.thrust_rate_applied = self._computed.popleft()

    def step(self) -> None:
        self.plant.advance(self.delta_applied, self.thrust_rate_applied)


def simulate_multirate(cfg: ClosedLoopConfig) -> RunResult:
    """The discrete multirate law (outer 50 Hz, inner 500 Hz, plant 1 kHz by default), zero-order holds."""
    loop = MultirateLoop(cfg)
    n_steps = int(round(cfg.duration_s * cfg.rates.plant_hz))
    rec = _Recorder(n_steps + 1)
    diverged, reason = False, "completed"
    try:
        for k in range(n_steps + 1):
            t = k * loop.dt_s
            check_state(loop.plant.x, cfg, t)  # before the laws use the sample
            loop.controls()
            check_command(loop.delta_applied, loop.thrust_rate_applied, cfg, t)
            ref = loop.ref.at(k)
            rec.put(t, loop.plant.x, loop.delta_applied, loop.thrust_rate_applied, loop.inner.omega_v, ref.X1r,
                    loop.s1, ref.V_chi_gamma_r)
            if k < n_steps:
                loop.step()
    except F18SilError as exc:
        diverged, reason = True, str(exc)
    return rec.result("multirate", diverged, reason, command_bounds(cfg))


# --- continuous ------------------------------------------------------------------------------------------------------
# augmented state: plant (13) | reference (12) | outer integrals (4) | xi (3) | eta (3) | Eq. (43) filter state (3)
_SL_PLANT, _SL_REF, _SL_INT = slice(0, 13), slice(13, 25), slice(25, 29)
_SL_XI, _SL_ETA, _SL_FILT = slice(29, 32), slice(32, 35), slice(35, 38)
N_AUG = 38


def simulate_continuous(cfg: ClosedLoopConfig) -> RunResult:
    """The paper's continuous-time closed loop, RK4 at ``rates.continuous_hz`` with the laws in the ODE."""
    if cfg.accel_source == "measured":
        raise ParameterError("outer.accel_source = 'measured' is not defined in continuous mode (an algebraic loop "
                             "through the elevator lift); allowed there: 'design', 'measured_no_surface'")
    if cfg.rates.command_delay_steps:
        raise ParameterError(out_of_range("rates.command_delay_steps", cfg.rates.command_delay_steps,
                                          "0 in continuous mode (a delay in plant steps is a multirate setting)"))
    # inner.omega_v_dot_source is the multirate rate transition; here omega_v is continuous and Eq. (43) is used
    dt = 1.0 / cfg.rates.continuous_hz
    plant = Plant(cfg.truth, cfg.plant_options)
    sensors = PlantStepper(plant, dt, cfg.accel_source)  # only its accelerometer is used here
    refgen = ReferenceGenerator(cfg.profile, cfg.ref_lambdas_per_s)
    outer = OuterController(cfg.nominal_outer, cfg.outer)
    inner = InnerController(cfg.nominal_inner, cfg.inner)
    n_steps = int(round(cfg.duration_s * cfg.rates.continuous_hz))
    z = np.zeros(N_AUG)
    z[_SL_PLANT] = plant.trim_state()
    z[_SL_REF] = refgen.initial_state(z[IX:IZ + 1])
    tau = cfg.inner.tau_s
    no_deflection = np.zeros(3)
    lims = cfg.surface_limits
    lo, hi, _ = lims.bounds(cfg.truth.delta_e_trim_rad, dt)

    def laws(t: float, z: FloatArray, seg: int) -> tuple[FloatArray, float, FloatArray, FloatArray, FloatArray,
                                                         FloatArray]:
        x = z[_SL_PLANT]
        ref = refgen.outputs(z[_SL_REF])
        # measured_no_surface does not depend on the deflections ('measured' is refused in this mode)
        out = outer.law(x, ref, z[_SL_INT], sensors.accel_at(x, no_deflection))
        omega_v = out.u_c[1:]
        w_dot = (omega_v - z[_SL_FILT]) / tau  # Eq. (43)
        io = inner.law(x, omega_v, w_dot, z[_SL_XI], z[_SL_ETA])
        dz = np.empty(N_AUG)
        d = io.delta_rad
        if lims.enabled:  # position limits only: a rate limit needs actuator states this mode does not have
            d = np.array([limit_command(float(d[i]), float(d[i]), lo[i], hi[i], 0.0) for i in range(3)])
        dz[_SL_PLANT] = plant.derivative_list(x, d[0], d[1], d[2], float(out.u_c[0]))
        dz[_SL_REF] = refgen.derivative_list(t, z[_SL_REF], seg)
        dz[_SL_INT] = out.integrand
        dz[_SL_XI] = io.xi_dot
        dz[_SL_ETA] = io.eta_dot
        dz[_SL_FILT] = w_dot
        return dz, float(out.u_c[0]), omega_v, d, out.s1, ref.X1r

    rec = _Recorder(n_steps + 1)
    diverged, reason = False, "completed"
    try:
        for k in range(n_steps + 1):
            t = k * dt
            seg = cfg.profile.segment_index(t + 0.5 * dt)
            k1, tdot, omega_v, delta, s1, X1r = laws(t, z, seg)
            x = z[_SL_PLANT]
            check_envelope(x, delta, cfg, t, tdot)
            rec.put(t, x, delta, tdot, omega_v, X1r, s1, z[_SL_REF][[0, 3, 6]])
            if k == n_steps:
                break
            k2 = laws(t + 0.5 * dt, z + 0.5 * dt * k1, seg)[0]
            k3 = laws(t + 0.5 * dt, z + 0.5 * dt * k2, seg)[0]
            k4 = laws(t + dt, z + dt * k3, seg)[0]
            z = z + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    except F18SilError as exc:
        diverged, reason = True, str(exc)
    return rec.result("continuous", diverged, reason, command_bounds(cfg, "continuous"))


ENGINES = ("fast", "reference")


def simulate(cfg: ClosedLoopConfig, mode: str = "multirate", engine: str = "fast") -> RunResult:
    """Run ``cfg`` in ``mode``. ``engine``: ``fast`` is the compiled multirate kernel (:mod:`f18_sil.core.fast`,
    the same result bit for bit on this machine, tested to 1e-12); ``reference`` the readable steppers. The
    continuous mode has one engine (the reference)."""
    if mode not in MODES:
        raise ParameterError(out_of_range("mode", mode, f"one of {MODES}"))
    if engine not in ENGINES:
        raise ParameterError(out_of_range("engine", engine, f"one of {ENGINES}"))
    if mode == "continuous":
        return simulate_continuous(cfg)
    if engine == "fast":
        from f18_sil.core.fast import simulate_multirate_fast

        return simulate_multirate_fast(cfg)
    return simulate_multirate(cfg)
