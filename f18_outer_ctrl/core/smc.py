"""Outer loop: sliding surface Eq. (12), f_s and B_s of Eq. (13) on the nominal design model, law Eq. (21).

Controlled output w_c = (x, y, z, beta); input u_c = (T_dot [lbf/s], omega_v [rad/s]). The design model neglects the
control-surface forces and uses nominal coefficients (a separate parameter set: the paper's 70% error, ERRATA E10).
``sgn`` is replaced by ``sat(s/eps_i)`` with one boundary layer per channel (ERRATA E11, E13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from f18_outer_ctrl.core._design_model_generated import design_terms
from f18_refgen.core.reference import Reference
from f18_sim.core.config import Key, keyed
from f18_sim.core.errors import ParameterError, SingularInputMatrixError, out_of_range
from f18_sim.core.engine import EngineOptions, engine_constants, thrust_rate_bounds
from f18_sim.core.eom import IALPHA, IBETA, ICHI, IGAMMA, IMU, IT, IV, IX, IZ
from f18_sim.core.params import F18Params
from f18_sim.core.saturation import sat
from f18_sim.core.stepper import ACCEL_SOURCES

FloatArray = NDArray[np.float64]
MAX_CONDITION_B_S = 1e10
#: the outer loop's memory: the integrals of Eq. (12) (X1 - X1r, beta), the acceleration observer's state (3), the
#: air-data filter's alpha and beta estimates and its started flag (3)
N_OUTER_MEMORY = 10
_AIR = 7  # index of the air-data filter's memory
EPS_KEYS = ("eps_x", "eps_y", "eps_z", "eps_beta")


#: The outer loop's scenario keys (section ``outer``), declared once: the gains' defaults and checks come from here.
OUTER_KEYS = (
    Key("k_v0", "number", 3.375, "Eq. (12) gain of the integral of the position error; with k_v1, k_v2: "
        "s^3 + k_v2 s^2 + k_v1 s + k_v0 Hurwitz, k_v2 k_v1 > k_v0 (paper: (s + 1.5)^3)", "1/s^3", lo=0.0),
    Key("k_v1", "number", 6.75, "Eq. (12) gain of the position error", "1/s^2", lo=0.0),
    Key("k_v2", "number", 4.5, "Eq. (12) gain of the velocity error", "1/s", lo=0.0),
    Key("k_b0", "number", 1.5, "Eq. (12) gain of the integral of beta", "1/s", lo=0.0),
    Key("K1", "number", 1.5, "Eq. (21) switching gain (ERRATA E6)", "", lo=0.0, lo_open=False),
    Key("K2", "number", 1.5, "Eq. (21) linear gain", "1/s", lo=0.0),
    Key("eps_x", "number", 3.0, "boundary layer of sat(s1/eps), x channel (ERRATA E11, E13)", "ft/s^2", lo=0.0),
    Key("eps_y", "number", 3.0, "boundary layer, y channel", "ft/s^2", lo=0.0),
    Key("eps_z", "number", 3.0, "boundary layer, z channel", "ft/s^2", lo=0.0),
    Key("eps_beta", "number", 0.1, "boundary layer, beta channel", "rad", lo=0.0),
    Key("accel_source", "choice", "measured_no_surface", "the X1'' in s1 (ERRATA E12): the design model's, the "
        "true airframe's, the true airframe's without the surface forces, or the observer's: the design model's "
        "plus the low-passed difference between the measured X1'' (accelerometers and INS, surface forces "
        "included) and it (no coefficient of the truth model; docs/REALISM.md)", choices=ACCEL_SOURCES),
    Key("accel_observer_s", "number", 0.5, "time constant of the observer's low-pass (outer.accel_source = "
        "observer)", "s", lo=0.0, hi=100.0),
    Key("anti_windup", "bool", False, "integrate (X1 - X1r) and beta only inside the boundary layer, "
        "abs(s1_i) < eps_i"),
    Key("air_data_filter_s", "number", 0.0, "time constant of the complementary filter of alpha and beta: the "
        "kinematics of Eq. (4) on the gyros, the INS and the accelerometers at high frequency, the vanes below "
        "1 / (2 pi tau) (0: the vanes as measured; needs outer.accel_source = observer or measured)", "s", lo=0.0,
        hi=100.0, lo_open=False),
)
OUTER = keyed(OUTER_KEYS)


@dataclass(frozen=True)
class OuterGains:
    """Gains of Eqs. (12) and (21) (:data:`OUTER_KEYS`; paper values by default, ERRATA E6: "K_p, K_z" are K1,
    K2). ``eps`` are the boundary layers of sat(s1_i / eps_i) for the channels (x, y, z) [ft/s^2] and beta [rad]."""

    k_v0: float = OUTER["k_v0"].default
    k_v1: float = OUTER["k_v1"].default
    k_v2: float = OUTER["k_v2"].default
    k_b0: float = OUTER["k_b0"].default
    K1: float = OUTER["K1"].default
    K2: float = OUTER["K2"].default
    eps: tuple[float, float, float, float] = tuple(OUTER[n].default for n in EPS_KEYS)  # type: ignore[assignment]
    anti_windup: bool = OUTER["anti_windup"].default

    def __post_init__(self) -> None:
        for n in ("k_v0", "k_v1", "k_v2", "k_b0", "K1", "K2"):
            OUTER[n].check(getattr(self, n), f"outer.{n}")
        if len(self.eps) != 4:
            raise ParameterError(out_of_range("outer.eps", self.eps, "4 numbers (x, y, z ft/s^2; beta rad)"))
        for n, e in zip(EPS_KEYS, self.eps):
            OUTER[n].check(e, f"outer.{n}")
        # s^3 + k_v2 s^2 + k_v1 s + k_v0 is Hurwitz iff all > 0 and k_v2 k_v1 > k_v0 (Routh)
        if not self.k_v2 * self.k_v1 > self.k_v0:
            raise ParameterError(out_of_range("outer.(k_v2*k_v1)", self.k_v2 * self.k_v1,
                                              f"> k_v0 = {self.k_v0} (s^3 + k_v2 s^2 + k_v1 s + k_v0 Hurwitz)"))

    def max_stable_rate_gain(self) -> float:
        """Largest per-sample linear gain inside the boundary layer, (K2 + K1/min eps) (ERRATA E13)."""
        return self.K2 + self.K1 / min(self.eps)


class DesignModel:
    """The nominal design model (no surface forces) evaluated through the generated exact Lie derivatives."""

    def __init__(self, nominal: F18Params) -> None:
        self.params = nominal
        self.prm = (nominal.mass_slug, nominal.g0_ft_s2, 0.5 * nominal.rho_slug_ft3 * nominal.S_ft2,
                    nominal.V0_ft_s, nominal.alpha0_rad, nominal.C_L0, nominal.C_Lalpha, nominal.C_LV,
                    nominal.C_D0, nominal.C_Dalpha, nominal.C_DV, nominal.C_Q0, nominal.C_Qbeta, nominal.C_QV)

    def terms(self, x: FloatArray | list[float]) -> tuple[FloatArray, FloatArray, FloatArray, float, FloatArray]:
        """(a = X1'', L_f^3 w_p, L_B L_f^2 w_p (3x4), L_f beta, L_B beta (4,)) at state ``x`` (Eqs. 9-11)."""
        t = design_terms(x[IV], x[ICHI], x[IGAMMA], x[IMU], x[IALPHA], x[IBETA], x[IT], self.prm)
        return (np.array(t[0:3]), np.array(t[3:6]), np.array(t[6:18]).reshape(3, 4), t[18], np.array(t[19:23]))


class OuterConstants(NamedTuple):
    """What :func:`outer_law` and :func:`outer_update` take besides the state: the design model's parameters
    (:attr:`DesignModel.prm`), the gains of Eqs. (12), (21) and the outer period."""

    design: tuple
    k_v0: float
    k_v1: float
    k_v2: float
    k_b0: float
    K1: float
    K2: float
    eps: tuple
    anti_windup: bool
    dt_s: float
    engine: tuple  # the engine control's limits (f18_sim.core.engine constants; engine[0] = 0: none)
    engine_anti_windup: bool
    engine_reallocate: bool
    observer: bool  # X1'' of s1 from the observer (design model + low-passed measured - design)
    observer_tau_s: float
    air_data_tau_s: float  # the complementary filter of alpha and beta (0: off)


def eq21_rhs(f_s, s1, K: OuterConstants, i: int) -> float:  # type: ignore[no-untyped-def]
    """Row ``i`` of the right-hand side of Eq. (21): -f_s - K2 s1 - K1 sat(s1 / eps)."""
    return -f_s[i] - K.K2 * s1[i] - K.K1 * sat(s1[i] / K.eps[i])


#: bounds on rounding in :func:`condition_bound`, with room: a dot product of up to 6 terms relative to the sum of
#: its terms' magnitudes (gamma_6 < 7 u, u = 2^-53), and the product of four norms and two quotients
_DOT_ROUNDING = 16.0 * 2.0 ** -53
_NORM_ROUNDING = 1e-12


def condition_number(B, limit: float) -> float:  # type: ignore[no-untyped-def]
    """cond_2(B) of a finite square B (LAPACK's SVD), for the test ``< limit``. The compiled engines run
    :func:`condition_bound` in its place (f18_sil.core.kernels.REPLACED): the same decision, and the same value
    when it is not below ``limit``, in a tenth of the time there; in Python its loops would cost eight times
    the SVD."""
    return np.linalg.cond(B)


def condition_bound(B, limit: float) -> float:  # type: ignore[no-untyped-def]
    """cond_2(B) of a finite square B, or an upper bound of it that is below ``limit`` / 2: below ``limit``
    exactly when np.linalg.cond(B) is, and np.linalg.cond(B) itself (LAPACK's SVD) whenever that is not below
    ``limit``, so that a singular message quotes it. (The halved limit leaves room for the SVD's own error near
    the limit: a relative p(n) u cond, below 1e-4 at cond 1e10.)

    The SVD costs microseconds a call in compiled code; most matrices are certified first, in a tenth of that:
    X an approximate inverse (Gauss-Jordan), R = I - X B with the rounding of its products bounded and
    added (|fl(x.y) - x.y| <= gamma_n |x|.|y|, Higham, Accuracy and Stability of Numerical Algorithms, 2nd ed.,
    Sec. 3.1); with ||R|| < 1/2 in the 1- and the infinity-norm, ||B^-1|| <= ||X|| / (1 - ||R||) in each, and
    ||A||_2 <= sqrt(||A||_1 ||A||_inf) for A = B and B^-1 bounds the 2-norm condition number."""
    n = B.shape[0]
    A = np.empty((n, 2 * n))  # [B | I], reduced to [I | X]
    for i in range(n):
        for j in range(n):
            A[i, j] = B[i, j]
            A[i, n + j] = 1.0 if i == j else 0.0
    certified = True
    for col in range(n):
        piv = col
        for i in range(col + 1, n):
            if abs(A[i, col]) > abs(A[piv, col]):
                piv = i
        if not abs(A[piv, col]) > 0.0:
            certified = False
            break
        if piv != col:
            for j in range(2 * n):
                A[col, j], A[piv, j] = A[piv, j], A[col, j]
        inv_p = 1.0 / A[col, col]
        for j in range(2 * n):
            A[col, j] *= inv_p
        for i in range(n):
            if i != col:
                f = A[i, col]
                for j in range(2 * n):
                    A[i, j] -= f * A[col, j]
    if certified:
        X = A[:, n:]
        # |R| entrywise, each with the bound of its own rounding added
        r_row = np.zeros(n)
        r_col = np.zeros(n)
        for i in range(n):
            for j in range(n):
                s = 1.0 if i == j else 0.0
                e = 0.0
                for k in range(n):
                    s -= X[i, k] * B[k, j]
                    e += abs(X[i, k]) * abs(B[k, j])
                r = abs(s) + _DOT_ROUNDING * (e + 1.0)
                r_row[i] += r
                r_col[j] += r
        r_inf, r_one = np.max(r_row) * (1.0 + _DOT_ROUNDING), np.max(r_col) * (1.0 + _DOT_ROUNDING)
        if r_inf < 0.5 and r_one < 0.5:
            b_one = b_inf = x_one = x_inf = 0.0
            for i in range(n):
                bi = xi = bj = xj = 0.0
                for j in range(n):
                    bi += abs(B[i, j])
                    xi += abs(X[i, j])
                    bj += abs(B[j, i])
                    xj += abs(X[j, i])
                b_inf, x_inf, b_one, x_one = max(b_inf, bi), max(x_inf, xi), max(b_one, bj), max(x_one, xj)
            bound = (math.sqrt(b_one) * math.sqrt(b_inf) * math.sqrt(x_one / (1.0 - r_one))
                     * math.sqrt(x_inf / (1.0 - r_inf)))  # Python floats: an overflow is inf, not a warning
            bound *= 1.0 + _NORM_ROUNDING
            if bound < 0.5 * limit:
                return bound
    return np.linalg.cond(B)


def outer_law(x, R, integrals, a_meas, use_meas: bool, K: OuterConstants, s1, f_s, B_s, u_c,  # type: ignore[no-untyped-def]
              integrand) -> float:
    """Eqs. (12), (13), (21) at state ``x`` and reference rows ``R`` (X1r, X1r', X1r'', X1r'''), into s1, f_s,
    B_s, u_c = (T_dot, omega_v) and integrand = d/dt of ``integrals`` (X1 - X1r, beta). ``a_meas`` is the X1'' of
    s1 when ``use_meas`` (ERRATA E12), else the design model's. Returns cond(B_s) (compiled: or a bound of it
    below :data:`MAX_CONDITION_B_S`, :func:`condition_number`); u_c is left untouched when B_s is singular (not
    finite, or cond >= :data:`MAX_CONDITION_B_S`)."""
    t = design_terms(x[IV], x[ICHI], x[IGAMMA], x[IMU], x[IALPHA], x[IBETA], x[IT], K.design)
    V, chi, gam = x[IV], x[ICHI], x[IGAMMA]
    v_ned = (V * math.cos(chi) * math.cos(gam), V * math.sin(chi) * math.cos(gam), -V * math.sin(gam))
    beta = x[IBETA]
    for i in range(3):
        if K.observer:  # the design model's X1'' plus the low-passed model error; the observer's state moves
            a = t[i] + integrals[4 + i]
            integrand[4 + i] = (a_meas[i] - t[i] - integrals[4 + i]) / K.observer_tau_s
        else:
            a = a_meas[i] if use_meas else t[i]
            integrand[4 + i] = 0.0
        e0 = x[IX + i] - R[0, i]
        e1 = v_ned[i] - R[1, i]
        e2 = a - R[2, i]
        s1[i] = e2 + K.k_v2 * e1 + K.k_v1 * e0 + K.k_v0 * integrals[i]  # Eq. (12)
        # Eq. (13): f_s (the printed version drops the error signs; these are d/dt of Eq. 12)
        f_s[i] = t[3 + i] - R[3, i] + K.k_v2 * e2 + K.k_v1 * e1 + K.k_v0 * e0
        integrand[i] = e0
        for j in range(4):
            B_s[i, j] = t[6 + 4 * i + j]
    s1[3] = beta + K.k_b0 * integrals[3]
    f_s[3] = t[18] + K.k_b0 * beta
    integrand[3] = beta
    for j in range(4):
        B_s[3, j] = t[19 + j]
    for i in range(4):
        for j in range(4):
            if not math.isfinite(B_s[i, j]):
                return math.nan
    cond = condition_number(B_s, MAX_CONDITION_B_S)
    if not cond < MAX_CONDITION_B_S:
        return cond
    rhs = np.empty(4)
    for i in range(4):
        rhs[i] = eq21_rhs(f_s, s1, K, i)
    sol = np.linalg.solve(B_s, rhs)  # Eq. (21)
    for i in range(4):
        u_c[i] = sol[i]
    return cond


def limit_thrust(x, R, s1, f_s, B_s, u_c, integrand, K: OuterConstants) -> bool:  # type: ignore[no-untyped-def]
    """The thrust-rate command u_c[0] within what the engines can give at ``x`` (the engine control reports its
    limits, :func:`~f18_sim.core.engine.thrust_rate_bounds`), in place, after :func:`outer_law` filled s1, f_s,
    B_s and u_c. While it is limited: with ``engine_reallocate``, omega_v = u_c[1:] is solved again from Eq. (21)
    with the limited thrust rate for the two position channels normal to the reference velocity X1r' and the beta
    channel (the along-track channel, which only thrust holds, yields; the reference's, not the aircraft's,
    direction: an aircraft that lags along a curved path would otherwise see its lag as a cross-track error);
    with ``engine_anti_windup`` the integrands of the position error are zeroed. Returns whether it was limited
    (never without an engine)."""
    if K.engine[0] == 0.0:
        return False
    lo, hi = thrust_rate_bounds(-x[IZ], x[IV], x[IT], K.engine)
    if lo <= u_c[0] <= hi:
        return False
    u_c[0] = hi if u_c[0] > hi else lo
    if K.engine_reallocate:
        chi, gam = math.atan2(R[1, 1], R[1, 0]), math.atan2(-R[1, 2], math.hypot(R[1, 0], R[1, 1]))
        sc, cc, sg, cg = math.sin(chi), math.cos(chi), math.sin(gam), math.cos(gam)
        # rows: the unit vectors normal to X1r' = V (cos chi cos gamma, sin chi cos gamma, -sin gamma), horizontal
        # and vertical, on the position channels; the beta channel as it is
        W = np.zeros((3, 4))
        W[0, 0], W[0, 1] = -sc, cc
        W[1, 0], W[1, 1], W[1, 2] = cc * sg, sc * sg, cg
        W[2, 3] = 1.0
        A, b = np.zeros((3, 3)), np.zeros(3)
        for i in range(4):
            rhs_i = eq21_rhs(f_s, s1, K, i) - B_s[i, 0] * u_c[0]
            for row in range(3):
                b[row] += W[row, i] * rhs_i
                for j in range(3):
                    A[row, j] += W[row, i] * B_s[i, 1 + j]
        if condition_number(A, MAX_CONDITION_B_S) < MAX_CONDITION_B_S:
            omega = np.linalg.solve(A, b)
            for j in range(3):
                u_c[1 + j] = omega[j]
    if K.engine_anti_windup:
        for i in range(3):
            integrand[i] = 0.0
    return True


def engine_limited_law(x, R, integrals, a_meas, use_meas: bool, K: OuterConstants, s1, f_s, B_s, u_c,  # type: ignore[no-untyped-def]
                       integrand) -> float:
    """:func:`outer_law` (the same arguments), then :func:`limit_thrust` when B_s could be inverted."""
    cond = outer_law(x, R, integrals, a_meas, use_meas, K, s1, f_s, B_s, u_c, integrand)
    if cond < MAX_CONDITION_B_S:
        limit_thrust(x, R, s1, f_s, B_s, u_c, integrand, K)
    return cond


def air_angle_rates(x, alpha: float, beta: float, a_ned) -> tuple:  # type: ignore[no-untyped-def]
    """(alpha', beta') of Eq. (4) at ``alpha``, ``beta`` with the rest of the state ``x`` (the gyros' p, r, q and
    the INS's V, chi, gamma, mu) and chi', gamma' from the accelerometers' X1'' ``a_ned`` (Eq. 1 differentiated:
    chi' = a . e_chi / (V cos gamma), gamma' = a . e_gamma / V): kinematics only, no aerodynamic coefficient."""
    V, chi, gam, mu = x[IV], x[ICHI], x[IGAMMA], x[IMU]
    p, q, r = x[9], x[10], x[11]
    sc, cc, sg, cg = math.sin(chi), math.cos(chi), math.sin(gam), math.cos(gam)
    chid = (-sc * a_ned[0] + cc * a_ned[1]) / (V * cg)
    gamd = (-sg * cc * a_ned[0] - sg * sc * a_ned[1] - cg * a_ned[2]) / V
    sa, ca, sb, cb = math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta)
    sm, cm = math.sin(mu), math.cos(mu)
    pw = p * ca + r * sa
    alphad = q - pw * sb / cb - chid * sm * cg / cb - gamd * cm / cb
    betad = p * sa - r * ca + chid * cg * cm - gamd * sm
    return alphad, betad


def air_data_filter(x, a_meas, integrals, K: OuterConstants, xs) -> None:  # type: ignore[no-untyped-def]
    """The state the law sees into ``xs``: ``x`` with, when ``K.air_data_tau_s`` > 0, alpha and beta from the
    complementary filter (its memory in ``integrals``): the last estimate advanced over the period by
    :func:`air_angle_rates`, then moved towards the vanes by 1 - exp(-T / tau). Vane noise above 1 / (2 pi tau)
    is removed without the lag of a low-pass; a vane bias stays (it is below every frequency)."""
    for i in range(x.shape[0]):
        xs[i] = x[i]
    if K.air_data_tau_s <= 0.0:
        return
    if integrals[_AIR + 2] == 0.0:  # the first sample: the vanes
        integrals[_AIR], integrals[_AIR + 1], integrals[_AIR + 2] = x[IALPHA], x[IBETA], 1.0
    else:
        ad, bd = air_angle_rates(x, integrals[_AIR], integrals[_AIR + 1], a_meas)
        g = 1.0 - math.exp(-K.dt_s / K.air_data_tau_s)
        a_pred = integrals[_AIR] + K.dt_s * ad
        b_pred = integrals[_AIR + 1] + K.dt_s * bd
        integrals[_AIR] = a_pred + g * (x[IALPHA] - a_pred)
        integrals[_AIR + 1] = b_pred + g * (x[IBETA] - b_pred)
    xs[IALPHA], xs[IBETA] = integrals[_AIR], integrals[_AIR + 1]


def outer_update(x, R, integrals, a_meas, use_meas: bool, K: OuterConstants, s1, f_s, B_s, u_c,  # type: ignore[no-untyped-def]
                 integrand) -> float:
    """The outer law at its period: the air-data filter (:func:`air_data_filter`), :func:`engine_limited_law` (the
    same arguments), then the integrals of Eq. (12), in place, by forward Euler over ``K.dt_s`` (with
    ``anti_windup``: a channel integrates only inside its boundary layer |s1_i| < eps_i). Returns cond(B_s);
    nothing is integrated when B_s is singular."""
    if K.air_data_tau_s > 0.0:
        xs = np.empty(x.shape[0])
        air_data_filter(x, a_meas, integrals, K, xs)
        cond = engine_limited_law(xs, R, integrals, a_meas, use_meas, K, s1, f_s, B_s, u_c, integrand)
    else:
        cond = engine_limited_law(x, R, integrals, a_meas, use_meas, K, s1, f_s, B_s, u_c, integrand)
    if not cond < MAX_CONDITION_B_S:
        return cond
    for i in range(4):
        if K.anti_windup and not abs(s1[i]) < K.eps[i]:
            integrand[i] = 0.0
        integrals[i] = integrals[i] + K.dt_s * integrand[i]
    if K.observer:
        for i in range(4, 7):
            integrals[i] = integrals[i] + K.dt_s * integrand[i]
    return cond


def singular_message(cond: float, x) -> str:  # type: ignore[no-untyped-def]
    """Why the outer law could not be inverted at ``x``."""
    return (f"B_s condition number {cond:.3g} >= {MAX_CONDITION_B_S:g} at gamma = {math.degrees(x[IGAMMA]):.2f} "
            f"deg, alpha = {x[IALPHA]:.4f} rad (condition (14) of the paper)")


@dataclass(frozen=True)
class OuterOutput:
    u_c: FloatArray  # (T_dot lbf/s, p_v, q_v, r_v rad/s)
    s1: FloatArray  # Eq. (12), shape (4,)
    integrand: FloatArray  # d/dt of the integral states: (X1 - X1r, beta)
    cond_B_s: float


def outer_output(law, K: OuterConstants, x, ref, integrals, accel_ned) -> OuterOutput:  # type: ignore[no-untyped-def]
    """Run ``law`` (:func:`outer_law` or :func:`outer_update`, as written or compiled) at state ``x`` and reference
    ``ref`` (a :class:`Reference`, or its rows (4, 3)) with the measured X1'' ``accel_ned`` (None: the design
    model's); SingularInputMatrixError when B_s cannot be inverted."""
    R = ref if isinstance(ref, np.ndarray) else np.array([ref.X1r, ref.X1r_d, ref.X1r_dd, ref.X1r_ddd], dtype=float)
    x = np.asarray(x, dtype=float)
    use = accel_ned is not None
    a = np.asarray(accel_ned, dtype=float) if use else np.zeros(3)
    s1, f_s, integrand, B_s, u_c = np.zeros(4), np.empty(4), np.empty(N_OUTER_MEMORY), np.empty((4, 4)), np.zeros(4)
    cond = law(x, R, integrals, a, use, K, s1, f_s, B_s, u_c, integrand)
    if not cond < MAX_CONDITION_B_S:
        raise SingularInputMatrixError(singular_message(cond, x))
    return OuterOutput(u_c, s1, integrand, float(cond))


#: the engine constants of the paper's free thrust (no limits)
ENGINE_NONE = engine_constants(EngineOptions(), False, 0.0)


class OuterController:
    """Eq. (21): u_c = B_s*^-1 (-f_s* - K2 s1 - K1 sat(s1/eps)) (:func:`outer_law`). Memory (the integrals of
    Eq. 12) is explicit: the caller owns it and passes it in; :meth:`law` returns its derivative. The constants'
    period is 0 here: :class:`~f18_outer_ctrl.core.stepper.OuterStepper` sets its own."""

    def __init__(self, nominal: F18Params, gains: OuterGains = OuterGains(), engine: tuple = ENGINE_NONE,
                 engine_anti_windup: bool = True, engine_reallocate: bool = True, observer_tau_s: float = 0.0,
                 air_data_tau_s: float = 0.0) -> None:
        self.model = DesignModel(nominal)
        self.gains = gains
        g = gains
        self.constants = OuterConstants(self.model.prm, g.k_v0, g.k_v1, g.k_v2, g.k_b0, g.K1, g.K2,
                                        tuple(float(e) for e in g.eps), bool(g.anti_windup), 0.0,
                                        tuple(float(v) for v in engine), bool(engine_anti_windup),
                                        bool(engine_reallocate), observer_tau_s > 0.0, float(observer_tau_s),
                                        float(air_data_tau_s))

    def law(self, x: FloatArray, ref: Reference, integrals: FloatArray,
            accel_ned: FloatArray | None = None) -> OuterOutput:
        """``integrals`` = (int (X1 - X1r) dt [ft s], int beta dt [rad s]); ``accel_ned`` is the X1'' used in s1
        and f_s (ERRATA E12); ``None`` takes the design model's. The thrust rate is limited to the engine's
        (:func:`limit_thrust`)."""
        return outer_output(engine_limited_law, self.constants, x, ref, np.asarray(integrals, dtype=float),
                            accel_ned)
