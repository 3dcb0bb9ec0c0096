"""Inner loop: Eq. (31) with the homogeneity law Eq. (33) and super-twisting Eqs. (36)-(39); derivative filter Eq. (43).

    delta = B_omega*^-1 (-f3* + u_f + u_r),   f3* = f_omega* - omega_v_dot              (Eqs. 30, 31; ERRATA E9)
    u_f,i = -l_i sat(y_i/eps) |y_i|^mu_i,    y = omega - omega_v                         (Eq. 33, ERRATA E7)
    s2 = y + xi,  xi' = -u_f(y)                                                          (Eq. 36)
    u_r = -p1 |s2|^(1/2) sat(s2/eps) + eta,  eta' = -p2 sat(s2/eps), p1 = 1.5 sqrt(L_p), p2 = 1.1 L_p  (Eqs. 38-39, E8)

Memory (xi, eta and the filter state of Eq. 43) is explicit: the caller owns it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from f18_sim.core.config import Key, keyed
from f18_sim.core.errors import ParameterError, SingularInputMatrixError, out_of_range
from f18_sim.core.fused import fma
from f18_sim.core.eom import IP, IV, Plant, rates_rhs
from f18_sim.core.params import F18Params
from f18_sim.core.saturation import sat

FloatArray = NDArray[np.float64]
OMEGA_V_DOT_SOURCES = ("filter", "foh", "command_filter")


#: The inner loop's scenario keys (section ``inner``), declared once.
INNER_KEYS = (
    Key("l1", "number", 1.0, "Eq. (33) gain, p axis", "", lo=0.0),
    Key("l2", "number", 1.2, "Eq. (33) gain, q axis", "", lo=0.0),
    Key("l3", "number", 1.3, "Eq. (33) gain, r axis", "", lo=0.0),
    Key("mu1", "number", 6.0 / 7.0, "Eq. (33) exponent, p axis (ERRATA E7)", "", lo=0.0, hi=1.0, hi_open=True),
    Key("mu2", "number", 6.0 / 7.0, "Eq. (33) exponent, q axis", "", lo=0.0, hi=1.0, hi_open=True),
    Key("mu3", "number", 6.0 / 7.0, "Eq. (33) exponent, r axis", "", lo=0.0, hi=1.0, hi_open=True),
    Key("L_p", "number", 0.2, "Eq. (39): p1 = 1.5 sqrt(L_p), p2 = 1.1 L_p (ERRATA E8)", "1/s^2", lo=0.0),
    Key("eps", "number", 0.001, "boundary layer of sat in Eqs. (35), (39)", "rad/s", lo=0.0),
    Key("tau_s", "number", 0.005, "Eq. (43) time constant; at least two inner periods", "s", lo=0.0),
    Key("f_omega_nominal", "bool", False, "false: the paper's f_omega* = 0 (ERRATA E9); true: the nominal model's"),
    Key("omega_v_dot_source", "choice", "foh", "multirate rate transition: first-order hold (ERRATA E14), the Eq. "
        "(43) filter on the held omega_v, or a second-order command filter on it (its output and its exact "
        "derivative: command-filtered backstepping; inner.command_filter_hz, inner.command_filter_zeta); the "
        "continuous mode always uses Eq. (43)", choices=OMEGA_V_DOT_SOURCES),
    Key("command_filter_hz", "number", 4.0, "natural frequency of the command filter (omega_v_dot_source = "
        "command_filter)", "Hz", lo=0.0, hi=1000.0),
    Key("command_filter_zeta", "number", 0.7, "damping ratio of the command filter", "", lo=0.0, hi=10.0),
)
INNER = keyed(INNER_KEYS)
SURFACES = ("aileron", "rudder", "stabilator")
#: The actuator keys (section ``actuators``), declared once. Source of the nine limits: SURFACE_LIMITS_SOURCE.
ACTUATOR_KEYS = (
    Key("limits", "bool", True, "position and rate limits of the inner loop's command, every inner period"),
    Key("anti_windup", "bool", True, "hold the super-twisting eta of an axis while a surface acting on it is "
        "limited"),
    Key("lag_s", "number", 0.0, "first-order actuator lag on the command before the limits (0: none; the realistic "
        "presets: 0.0495 s, the 20.2 rad/s actuator of the F-16 model of Stevens, Lewis & Johnson, Aircraft Control "
        "and Simulation, 3rd ed., 2016, from NASA TP-1538: no F/A-18 actuator figure is public)", "s",
        lo=0.0, hi=1.0, lo_open=False),
    Key("phase_compensation_s", "number", 0.3, "rate limiter with phase compensation: the limited command moves "
        "with the law's change and recovers the lag it built up with this time constant, so that it turns when "
        "the law turns (0: the plain limiter, which turns only when it has caught up; docs/REALISM.md)", "s",
        lo=0.0, hi=10.0, lo_open=False),
) + tuple(
    Key(f"{s}_{what}", "number", default, doc, unit, lo=lo, hi=hi, lo_open=lo_open)
    for s, (mn, mx, rate) in zip(SURFACES, ((-25.0, 42.0, 100.0), (-30.0, 30.0, 82.0), (-24.0, 10.5, 40.0)))
    for what, default, doc, unit, lo, hi, lo_open in (
        ("min_deg", mn, f"{s} lower position limit (absolute angle)", "deg", -90.0, 90.0, False),
        ("max_deg", mx, f"{s} upper position limit (absolute angle)", "deg", -90.0, 90.0, False),
        ("rate_deg_s", rate, f"{s} rate limit", "deg/s", 0.0, 10000.0, True)))
ACTUATORS = keyed(ACTUATOR_KEYS)


@dataclass(frozen=True)
class InnerGains:
    """The gains of Eqs. (33)-(43) (:data:`INNER_KEYS`; paper values by default). ``f_omega_nominal``: False is the
    paper's f_omega* = 0 (ERRATA E9)."""

    l: tuple[float, float, float] = (INNER["l1"].default, INNER["l2"].default, INNER["l3"].default)
    mu: tuple[float, float, float] = (INNER["mu1"].default, INNER["mu2"].default, INNER["mu3"].default)
    L_p: float = INNER["L_p"].default
    eps: float = INNER["eps"].default
    tau_s: float = INNER["tau_s"].default
    f_omega_nominal: bool = INNER["f_omega_nominal"].default
    omega_v_dot_source: str = INNER["omega_v_dot_source"].default
    command_filter_hz: float = INNER["command_filter_hz"].default
    command_filter_zeta: float = INNER["command_filter_zeta"].default

    def __post_init__(self) -> None:
        for name, values in (("l", self.l), ("mu", self.mu)):
            if len(values) != 3:
                raise ParameterError(out_of_range(f"inner.{name}", values, "3 numbers (p, q, r axes)"))
            for i, v in enumerate(values):
                INNER[f"{name}{i + 1}"].check(v, f"inner.{name}{i + 1}")
        for n in ("L_p", "eps", "tau_s", "f_omega_nominal", "omega_v_dot_source", "command_filter_hz",
                  "command_filter_zeta"):
            INNER[n].check(getattr(self, n), f"inner.{n}")

    @property
    def p1(self) -> float:
        return 1.5 * math.sqrt(self.L_p)

    @property
    def p2(self) -> float:
        return 1.1 * self.L_p


def homogeneity(y: float, l_gain: float, mu: float, eps: float) -> float:
    """Eq. (33) for one axis, with sgn replaced by sat (simulation section): u_f = -l sat(y/eps) |y|^mu."""
    return -l_gain * sat(y / eps) * math.pow(abs(y), mu)


def super_twisting(s2: float, eta: float, p1: float, p2: float, eps: float) -> tuple[float, float]:
    """Eqs. (38), (39) for one axis: (u_r, eta_dot)."""
    sw = sat(s2 / eps)
    return -p1 * math.sqrt(abs(s2)) * sw + eta, -p2 * sw


#: Where the default surface limits come from.
SURFACE_LIMITS_SOURCE = ("F/A-18 HARV simulation position and rate limits as the project's requirements state "
                         "them (stabilator -24/+10.5 deg, 40 deg/s; aileron -25/+42 deg, 100 deg/s; rudder +-30 deg, "
                         "82 deg/s); not checked against a primary HARV document here")


@dataclass(frozen=True)
class SurfaceLimits:
    """Position limits (absolute surface angles [deg]) and rate limits [deg/s] of (aileron, rudder, stabilator),
    applied to the inner loop's command every inner period (the command the flight computer sends is feasible).
    ``enabled = False`` is the paper's unlimited setting. ``lag_s`` > 0 passes the command through a first-order
    lag (exact for a command held over the inner period) before the limits, whether or not they are enabled.
    ``anti_windup``: the super-twisting integrator eta of an axis is held while a surface acting on it is limited
    (stabilator: q; aileron or rudder: p and r)."""

    enabled: bool = ACTUATORS["limits"].default
    anti_windup: bool = ACTUATORS["anti_windup"].default
    lag_s: float = ACTUATORS["lag_s"].default  # first-order actuator lag on the command (0: none), before the limits
    phase_compensation_s: float = ACTUATORS["phase_compensation_s"].default  # 0: the plain rate limiter
    min_deg: tuple[float, float, float] = tuple(ACTUATORS[f"{s}_min_deg"].default for s in SURFACES)  # type: ignore[assignment]
    max_deg: tuple[float, float, float] = tuple(ACTUATORS[f"{s}_max_deg"].default for s in SURFACES)  # type: ignore[assignment]
    rate_deg_s: tuple[float, float, float] = tuple(ACTUATORS[f"{s}_rate_deg_s"].default for s in SURFACES)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        ACTUATORS["lag_s"].check(self.lag_s, "actuators.lag_s")
        ACTUATORS["phase_compensation_s"].check(self.phase_compensation_s, "actuators.phase_compensation_s")
        for i, n in enumerate(SURFACES):
            for what, values in (("min_deg", self.min_deg), ("max_deg", self.max_deg), ("rate_deg_s", self.rate_deg_s)):
                ACTUATORS[f"{n}_{what}"].check(values[i], f"actuators.{n}_{what}")
            if not self.min_deg[i] < self.max_deg[i]:
                raise ParameterError(out_of_range(f"actuators.{n}_min_deg/{n}_max_deg", (self.min_deg[i],
                                                  self.max_deg[i]), "min < max"))

    def bounds(self, delta_e_trim_rad: float, dt_inner_s: float) -> tuple[tuple[float, ...], tuple[float, ...],
                                                                            tuple[float, ...]]:
        """(lo, hi, max_step) of the command, as perturbations from trim [rad] and [rad per inner period]; the
        trim deflections are (0, 0, delta_e_trim)."""
        trim = (0.0, 0.0, delta_e_trim_rad)
        lo = tuple(math.radians(v) - t for v, t in zip(self.min_deg, trim))
        hi = tuple(math.radians(v) - t for v, t in zip(self.max_deg, trim))
        step = tuple(math.radians(r) * dt_inner_s for r in self.rate_deg_s)
        if not all(a < 0.0 < b for a, b in zip(lo, hi)):
            raise ParameterError(out_of_range("actuators (position limits about trim)", (lo, hi),
                                              "limits that contain the trim deflection"))
        return lo, hi, step


def limit_command(cmd: float, prev: float, lo: float, hi: float, max_step: float) -> float:
    """One surface: rate limit (|change| <= max_step) then position limit. A non-finite command (nan, +-inf) is
    returned as it is, so that the envelope check downstream ends the run on it: the limiter never turns a fault
    into a plausible, finite deflection or a hard-over."""
    if not math.isfinite(cmd):
        return cmd
    d = cmd - prev
    if d > max_step:
        v = prev + max_step
    elif d < -max_step:
        v = prev - max_step
    else:
        v = cmd  # within the rate limit: the command itself (prev + (cmd - prev) can differ from it in the last bit)
    if v > hi:
        v = hi
    elif v < lo:
        v = lo
    return v


def phase_compensated(law: float, sent: float, law_prev: float, pc_gain: float) -> float:
    """The command into the rate limiter: with phase compensation (``pc_gain`` > 0) the last command sent moved by
    the law's change since the last update, plus the lag (law - sent) recovered at the rate ``pc_gain``; without,
    the law's command itself."""
    if pc_gain > 0.0:
        return sent + (law - law_prev) + pc_gain * (law_prev - sent)
    return law


class InnerConstants(NamedTuple):
    """What the inner step functions take besides the state (:meth:`InnerStepper.constants` builds it)."""

    l: tuple  # Eq. (33) gains, per axis
    mu: tuple  # Eq. (33) exponents
    p1: float  # Eq. (38)
    p2: float  # Eq. (39)
    eps: float  # the boundary layer of sat
    B0_inv: np.ndarray  # B_omega*^-1 at V0 (3, 3)
    V0_ft_s: float
    f_omega_nominal: bool  # f_omega* of the nominal model (its coefficients passed to the law beside these)
    foh: bool  # the rate transition: first-order hold (True) or the Eq. (43) filter
    cmd_filter: bool  # the rate transition: the second-order command filter (overrides foh)
    cf: tuple  # its exact discretisation over dt_s: (phi11, phi12, phi21, phi22, g1, g2)
    tau_s: float  # Eq. (43)
    alpha_filter: float  # Eq. (43) discretised exactly over dt_s: 1 - exp(-dt_s / tau_s)
    dt_s: float  # the inner period
    dt_outer_s: float
    lag_alpha: float  # the actuator lag over dt_s, 1 - exp(-dt_s / lag_s) (0: none)
    pc_gain: float  # phase compensation over dt_s, 1 - exp(-dt_s / phase_compensation_s) (0: the plain limiter)
    limits_on: bool
    anti_windup: bool
    lo: tuple  # position limits about trim [rad]
    hi: tuple
    max_step: tuple  # rate limits [rad per inner period]


class InnerState(NamedTuple):
    """The inner loop's memory, arrays of 3 (one per axis p, q, r or surface a, r, e) changed in place."""

    omega_v: np.ndarray  # the latest outer sample
    omega_v_prev: np.ndarray  # the one before (first-order hold)
    slope: np.ndarray  # (omega_v - omega_v_prev) / T_o
    z_filter: np.ndarray  # Eq. (43) filter state; the command filter's output
    z_rate: np.ndarray  # the command filter's output rate
    xi: np.ndarray  # Eq. (36)
    eta: np.ndarray  # Eq. (39)
    delta: np.ndarray  # the last command sent [rad] (trim at the start)
    delta_law: np.ndarray  # the law's command before the limits, of the last update (phase compensation)
    limited: np.ndarray  # which surfaces the limits changed in the last update (bool)
    clock: np.ndarray  # (t of the latest outer sample [s], 1.0 once there is one)
    work: np.ndarray  # (5, 3) of the last update: omega_v and omega_v_dot as commanded, delta of the law, xi', eta'


def inner_state() -> InnerState:
    """The inner loop's memory at the start: every array zero (the commands at trim)."""
    return InnerState(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
                      np.zeros(3), np.zeros(3), np.zeros(3, dtype=np.bool_), np.zeros(2), np.zeros((5, 3)))


def inner_law(x, w_cmd, w_dot, xi, eta, K: InnerConstants, c_nominal: tuple, delta, xi_dot, eta_dot) -> None:  # type: ignore[no-untyped-def]
    """Eqs. (30), (31), (33), (36), (38), (39) at state ``x`` for the commanded rates ``w_cmd`` and their derivative
    ``w_dot``: the deflections into ``delta``, the memory's derivatives into ``xi_dot``, ``eta_dot``. ``c_nominal``:
    the nominal plant's coefficients (:attr:`f18_sim.core.eom.Plant.coefficients`), for f_omega*. ``delta`` holds
    Eq. (31)'s bracket until the product: none of the inputs may be it."""
    f_om = nominal_rates(x, K.f_omega_nominal, c_nominal)
    for i in range(3):  # v = -f3* + u_f + u_r into delta, which matvec3 then turns into the deflections
        y = x[IP + i] - w_cmd[i]
        u_f = homogeneity(y, K.l[i], K.mu[i], K.eps)  # Eq. (33)
        s2 = y + xi[i]  # Eq. (36)
        u_r, eta_dot[i] = super_twisting(s2, eta[i], K.p1, K.p2, K.eps)  # Eqs. (38), (39)
        xi_dot[i] = -u_f
        f3 = f_om[i] - w_dot[i]  # Eq. (30)
        delta[i] = -f3 + u_f + u_r
    k = K.V0_ft_s / x[IV]
    matvec3(K.B0_inv, k * k, delta, delta)  # Eq. (31), B_omega*^-1 = (V0/V)^2 B0^-1 (Eq. 5)


def nominal_rates(x, on: bool, c_nominal: tuple) -> tuple:  # type: ignore[no-untyped-def]
    """f_omega* of Eq. (30): the nominal model's (p, q, r)' without deflections, or (``on`` False) zero, as the
    paper sets it (ERRATA E9)."""
    if on:
        return rates_rhs(x, 0.0, 0.0, 0.0, c_nominal)
    return (0.0, 0.0, 0.0)


def matvec3(B, s: float, v, out) -> None:  # type: ignore[no-untyped-def]
    """``out`` = (s B) v for a 3x3 ``B``: (s B) element by element, then each row's dot product as OpenBLAS's
    double-precision matrix-vector kernel forms it on x86-64 processors with FMA (what numpy's and numba's ``@``
    computed here, and the results were first computed with): fma(b2, v2, fma(b0, v0, b1 v1)), added to 0. The
    same bits on every machine, whatever its BLAS, and no library call (tests/unit/test_fused.py)."""
    v0, v1, v2 = v[0], v[1], v[2]  # read before ``out`` is written: it may be ``v``
    for i in range(3):
        b0, b1, b2 = B[i, 0] * s, B[i, 1] * s, B[i, 2] * s
        out[i] = 0.0 + fma(b2, v2, fma(b0, v0, b1 * v1))


def on_outer_sample(S: InnerState, K: InnerConstants, omega_v, t_s: float) -> None:  # type: ignore[no-untyped-def]
    """A new outer sample omega_v(t_s): the rate transition's memory."""
    for i in range(3):
        S.omega_v_prev[i] = S.omega_v[i] if S.clock[1] > 0.0 else omega_v[i]
        S.omega_v[i] = omega_v[i]
        S.slope[i] = (S.omega_v[i] - S.omega_v_prev[i]) / K.dt_outer_s
    S.clock[0] = t_s
    S.clock[1] = 1.0


def rate_transition(S: InnerState, K: InnerConstants, t_s: float, w_cmd, w_dot) -> None:  # type: ignore[no-untyped-def]
    """The 50 Hz -> 500 Hz rate transition at inner time ``t_s``: the commanded rates and their derivative.

    ``filter`` (paper): omega_v held between outer samples and differentiated by Eq. (43), H(s) = s/(tau s + 1),
    discretised exactly for the held input: the state z advances by alpha (u - z), alpha = 1 - exp(-T_i/tau), and
    the output is the filter's output averaged over the inner period, alpha (u - z) / T_i, so that a step in
    omega_v integrates to exactly that step (ERRATA E15: the output (u - z)/tau sampled at the period's start
    integrates to alpha^-1 T_i/tau = 1.213 times it at the paper's numbers).
    ``foh`` (ERRATA E14): omega_v ramped from the previous outer sample to the latest over one outer period, the
    ramp's slope fed forward; it costs one outer period of delay."""
    for i in range(3):
        if K.cmd_filter:
            w_cmd[i] = S.z_filter[i]
            w_dot[i] = S.z_rate[i]
            z, zr, u = S.z_filter[i], S.z_rate[i], S.omega_v[i]
            S.z_filter[i] = K.cf[0] * z + K.cf[1] * zr + K.cf[4] * u
            S.z_rate[i] = K.cf[2] * z + K.cf[3] * zr + K.cf[5] * u
        elif K.foh:
            w_cmd[i] = S.omega_v_prev[i] + S.slope[i] * (t_s - S.clock[0])
            w_dot[i] = S.slope[i]
        else:
            w_cmd[i] = S.omega_v[i]
            w_dot[i] = (S.omega_v[i] - S.z_filter[i]) * K.alpha_filter / K.dt_s  # Eq. (43), ERRATA E15
            S.z_filter[i] = S.z_filter[i] + K.alpha_filter * (S.omega_v[i] - S.z_filter[i])


def actuate(sent, law_prev, limited, K: InnerConstants, delta, eta_dot) -> None:  # type: ignore[no-untyped-def]
    """The command ``delta`` of the law as sent: the actuator's first-order lag (exact for the held command), then
    the rate and position limits (:func:`limit_command`) with anti-windup: eta of an axis is held (its ``eta_dot``
    zeroed) while a surface acting on it is limited (stabilator: q; aileron or rudder: p and r). ``sent``,
    ``law_prev``, ``limited``: the inner state's ``delta``, ``delta_law`` and ``limited`` (of the last update; only
    ``delta_law`` and ``limited`` are changed here). Compiled, the three arrays cost less to pass than the whole
    state."""
    if K.lag_alpha > 0.0:
        for j in range(3):  # (compiled, this function is inlined: a name of its own for each loop)
            delta[j] = sent[j] + K.lag_alpha * (delta[j] - sent[j])
    if K.limits_on:
        for i in range(3):
            cmd = phase_compensated(delta[i], sent[i], law_prev[i], K.pc_gain)
            if K.pc_gain > 0.0:
                law_prev[i] = delta[i]
            v = limit_command(cmd, sent[i], K.lo[i], K.hi[i], K.max_step[i])
            limited[i] = v != delta[i]
            delta[i] = v
        if K.anti_windup:
            if limited[0] or limited[1]:
                eta_dot[0] = 0.0
                eta_dot[2] = 0.0
            if limited[2]:
                eta_dot[1] = 0.0


def inner_update(S: InnerState, K: InnerConstants, c_nominal: tuple, x, t_s: float) -> None:  # type: ignore[no-untyped-def]
    """One inner period at ``t_s``: the rate transition, the law, xi and eta by forward Euler over ``K.dt_s``, the
    actuator; the command sent is ``S.delta`` afterwards."""
    w_cmd, w_dot, delta, xi_dot, eta_dot = S.work[0], S.work[1], S.work[2], S.work[3], S.work[4]
    rate_transition(S, K, t_s, w_cmd, w_dot)
    inner_law(x, w_cmd, w_dot, S.xi, S.eta, K, c_nominal, delta, xi_dot, eta_dot)
    for i in range(3):
        S.xi[i] = S.xi[i] + K.dt_s * xi_dot[i]
    actuate(S.delta, S.delta_law, S.limited, K, delta, eta_dot)
    for i in range(3):
        S.eta[i] = S.eta[i] + K.dt_s * eta_dot[i]
        S.delta[i] = delta[i]


@dataclass(frozen=True)
class InnerOutput:
    delta_rad: FloatArray  # (delta_a, delta_r, delta_e), perturbation from trim
    xi_dot: FloatArray
    eta_dot: FloatArray


def nominal_B0(nominal: F18Params) -> FloatArray:
    """B_omega* at V0 of the nominal parameter set (Eq. 5); SingularInputMatrixError when it cannot be inverted."""
    p = nominal
    B0 = np.array([[p.l_delta_a, p.l_delta_r, 0.0], [0.0, 0.0, p.m_delta_e], [p.n_delta_a, p.n_delta_r, 0.0]])
    c = np.linalg.cond(B0)
    if not c < 1e10:
        raise SingularInputMatrixError(f"B_omega* condition number {c:.3g} >= 1e10")
    return B0


def command_filter_discrete(f_hz: float, zeta: float, dt_s: float) -> tuple:
    """The command filter z'' = w^2 (u - z) - 2 zeta w z' (w = 2 pi ``f_hz``) discretised exactly for u held over
    ``dt_s``: (phi11, phi12, phi21, phi22, g1, g2) of [z, z'](k+1) = Phi [z, z'](k) + G u(k)."""
    w = 2.0 * math.pi * f_hz
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    M = np.zeros((3, 3))
    M[:2, :2], M[1, 2] = A * dt_s, w * w * dt_s
    from scipy.linalg import expm  # (scipy takes a second to import; the command filter is off by default)

    E = expm(M)
    return (float(E[0, 0]), float(E[0, 1]), float(E[1, 0]), float(E[1, 1]), float(E[0, 2]), float(E[1, 2]))


def inner_constants(nominal: F18Params, gains: InnerGains, dt_s: float, dt_outer_s: float,
                    limits: SurfaceLimits = SurfaceLimits(), delta_e_trim_rad: float = 0.0) -> InnerConstants:
    """The constants of the inner step functions for the nominal rotational model, the gains, the periods and the
    surface limits."""
    lo, hi, step = limits.bounds(delta_e_trim_rad, dt_s)
    g = gains
    return InnerConstants(
        tuple(float(v) for v in g.l), tuple(float(v) for v in g.mu), g.p1, g.p2, float(g.eps),
        np.linalg.inv(nominal_B0(nominal)), float(nominal.V0_ft_s), bool(g.f_omega_nominal),
        g.omega_v_dot_source == "foh", g.omega_v_dot_source == "command_filter",
        command_filter_discrete(g.command_filter_hz, g.command_filter_zeta, dt_s)
        if g.omega_v_dot_source == "command_filter" else (0.0,) * 6, float(g.tau_s),  # read only when it is on
        1.0 - math.exp(-dt_s / g.tau_s),
        float(dt_s), float(dt_outer_s), 1.0 - math.exp(-dt_s / limits.lag_s) if limits.lag_s > 0.0 else 0.0,
        1.0 - math.exp(-dt_s / limits.phase_compensation_s) if limits.phase_compensation_s > 0.0 else 0.0,
        bool(limits.enabled), bool(limits.anti_windup), lo, hi, step)


class InnerController:
    """Eq. (31) on the nominal rotational model (:func:`inner_law`), memory passed in: the continuous mode's law."""

    def __init__(self, nominal: F18Params, gains: InnerGains = InnerGains()) -> None:
        self.gains = gains
        self.nominal = nominal
        self.constants = inner_constants(nominal, gains, 1.0, 1.0, SurfaceLimits(enabled=False))
        self.c_nominal = Plant(nominal).coefficients

    def law(self, x: FloatArray, omega_v: FloatArray, omega_v_dot: FloatArray, xi: FloatArray, eta: FloatArray
            ) -> InnerOutput:
        delta, xi_dot, eta_dot = np.empty(3), np.empty(3), np.empty(3)
        inner_law(np.asarray(x, dtype=float), np.asarray(omega_v, dtype=float), np.asarray(omega_v_dot, dtype=float),
                  np.asarray(xi, dtype=float), np.asarray(eta, dtype=float), self.constants, self.c_nominal, delta,
                  xi_dot, eta_dot)
        return InnerOutput(delta, xi_dot, eta_dot)
