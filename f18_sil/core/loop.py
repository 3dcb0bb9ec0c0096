"""The closed loops as plain functions: the multirate loop :func:`run_loop`, and the continuous mode's
:func:`run_continuous`. The readable engine runs them in Python, the compiled engine compiles them as they are
(:mod:`f18_sil.core.compiled`). They only drive the laws of the packages that own them.

Multirate, on the schedule of :mod:`f18_sil.core.schedule`: at every plant step k: check x(k); at an outer step the
outer law (its accelerometer sees the deflections applied over the last step), then at an inner step the inner
law, on the same sample; the delay line; check the commands; record; the plant's RK4 step. The reference does not
depend on the aircraft: :func:`reference_series` runs it over the whole run first (the runs of a campaign share it),
and the loop reads it.

Continuous (the paper's setting): one RK4 step of the augmented state (:data:`N_AUG`: plant, reference, the outer
integrals, xi, eta, the Eq. (43) filter) per step, the laws evaluated at every stage (:func:`continuous_rates`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from f18_inner_ctrl.core.inner import (InnerConstants, inner_law, inner_state, inner_update, limit_command,
                                       on_outer_sample)
from f18_outer_ctrl.core.smc import MAX_CONDITION_B_S, N_OUTER_MEMORY, OuterConstants, engine_limited_law, outer_update
from f18_refgen.core.reference import (N_REF_STATES, reference_derivative, reference_outputs, reference_step,
                                      segment_at)
from f18_sil.core.schedule import Schedule, delay_line, inner_fires, outer_fires
from f18_sil.core.wire_units import FT_M, LBF_N, state_through_wire, through_wire
from f18_sim.core.envelope import command_violation, state_violation
from f18_sim.core.eom import IZ, N_STATES, rhs, turbulence_of
from f18_sim.core.sensors import measure_accel, measure_state
from f18_sim.core.stepper import accel_ned, rk4_plant
from f18_sim.core.turbulence import gust_at

# how a run ends
COMPLETED, BAD_STATE, SINGULAR_B_S, BAD_COMMAND = 0, 1, 2, 3


class Series(NamedTuple):
    """The recorded time histories, one row per plant step (allocated by the caller, filled by :func:`run_loop`)."""

    t_s: np.ndarray
    x: np.ndarray  # (n, 13)
    delta_rad: np.ndarray  # (n, 3), the deflections applied over [t_k, t_k+1)
    thrust_rate_lbf_s: np.ndarray
    omega_v_rad_s: np.ndarray  # (n, 3), the latest outer sample
    X1r_ft: np.ndarray  # (n, 3)
    s1: np.ndarray  # (n, 4)
    V_chi_gamma_r: np.ndarray  # (n, 3)

    @staticmethod
    def empty(n: int, n_reference: int | None = None) -> Series:
        """n rows of nan; the reference's two series ``n_reference`` rows (default n: 0 where a
        :class:`ReferenceSeries` will take their place)."""
        f, m = np.full, n if n_reference is None else n_reference
        return Series(f(n, np.nan), f((n, N_STATES), np.nan), f((n, 3), np.nan), f(n, np.nan), f((n, 3), np.nan),
                      f((m, 3), np.nan), f((n, 4), np.nan), f((m, 3), np.nan))


class ReferenceSeries(NamedTuple):
    """The reference of a multirate run (:func:`reference_series`; nothing writes it once made: the runs of a
    campaign share it): every plant step's X1r and filtered (V_r, chi_r, gamma_r), which are the run's series of
    them, and X1r .. X1r''' at each outer step, what the outer law reads."""

    X1r_ft: np.ndarray  # (n, 3)
    V_chi_gamma_r: np.ndarray  # (n, 3)
    outer_R: np.ndarray  # (outer steps, 4, 3): row j at plant step j n_outer

    @staticmethod
    def empty(sched: Schedule) -> ReferenceSeries:
        n = sched.n_steps + 1
        return ReferenceSeries(np.empty((n, 3)), np.empty((n, 3)), np.empty((sched.n_steps // sched.n_outer + 1, 4, 3)))


def reference_series(r, segs, lam, sched: Schedule, X1r, V_chi_gamma, outer_R) -> None:  # type: ignore[no-untyped-def]
    """The reference from the state ``r`` at step 0 (advanced in place) over the run's plant steps, as the loop
    reads it (:class:`ReferenceSeries`): at each step k its outputs, then one RK4 step of the reference; X1r'
    .. X1r''' (:func:`~f18_refgen.core.reference.reference_outputs`) only at the outer steps, where they are read."""
    work = np.empty((5, N_REF_STATES))
    for k in range(sched.n_steps + 1):
        if outer_fires(sched, k):
            reference_outputs(r, outer_R[k // sched.n_outer])
        for i in range(3):
            X1r[k, i] = r[9 + i]  # reference_outputs' first row
        V_chi_gamma[k, 0], V_chi_gamma[k, 1], V_chi_gamma[k, 2] = r[0], r[3], r[6]
        if k < sched.n_steps:
            reference_step(k * sched.dt_s, r, segs, lam, sched.dt_s, work)


class SeriesBuffer:
    """The memory of one run's :class:`Series`, kept for the next run (a campaign's runs, one after the other): a
    fresh 80 s series is 16 MB of new pages each run (the loop's; the reference's are the :class:`ReferenceSeries`).
    :meth:`series` returns the first ``n`` rows as an earlier run left them (nan in new memory): :func:`run_loop`
    writes every value of each row it records, and a run's result is those rows only (tests/unit/test_campaign.py),
    so they are not filled again (filling them had cost 2% of a campaign). What a run returned from it is
    overwritten by the next run. The last run's reference is kept with its inputs (:meth:`reference`), and is a
    result's X1r_ft and V_chi_gamma_r: the runs of a campaign differ in the aircraft, not in the reference, and a
    caller reduces a result, it does not write it."""

    def __init__(self) -> None:
        self._full: Series | None = None
        self._reference: tuple[tuple, ReferenceSeries] | None = None

    def series(self, n: int, ref: ReferenceSeries) -> Series:
        """The loop's rows 0 .. n - 1, the reference's series ``ref`` (n rows) as theirs."""
        if self._full is None or len(self._full.t_s) < n:
            self._full = Series.empty(n, 0)
        return Series(*(a[:n] for a in self._full))._replace(X1r_ft=ref.X1r_ft, V_chi_gamma_r=ref.V_chi_gamma_r)

    def reference(self, key: tuple, make) -> ReferenceSeries:  # type: ignore[no-untyped-def]
        """The reference of the inputs ``key``: the last one if its inputs were the same, else ``make()``."""
        if self._reference is None or self._reference[0] != key:
            self._reference = None  # its memory goes before the next is made
            self._reference = (key, make())
        return self._reference[1]


def run_loop(x, c_truth: tuple, c_accel: tuple, use_meas: bool, outer_R, KO: OuterConstants,  # type: ignore[no-untyped-def]
             KI: InnerConstants, c_inner: tuple, env: tuple, sched: Schedule, out: Series, fail, gusts,
             sensors_on: bool, sensor_errors) -> tuple:
    """The run from x(0) = ``x`` (advanced in place) over ``sched.n_steps``, the outer law on the reference's
    ``outer_R`` (:class:`ReferenceSeries`, whose two series ``out`` holds: the loop writes the others), in the gusts
    of the unit series ``gusts`` (f18_sim.core.turbulence; one row of zeros: still air). With ``sensors_on``
    both laws see the state and the accelerometers through the errors ``sensor_errors`` (f18_sim.core.sensors); the
    truth is what is recorded. The laws see the state, the accelerometer, the reference and the thrust rate as the
    graph's nodes receive them, through the wire's SI (:mod:`f18_sil.core.wire_units`).

    Returns (end, rows recorded, cond(B_s), check code): ``end`` one of COMPLETED, BAD_STATE (x(k) outside: the code
    of :func:`state_violation`), SINGULAR_B_S, BAD_COMMAND (the code of :func:`command_violation`); ``fail`` holds
    the state, or the applied commands (delta, thrust rate), at the step the run ended."""
    xn = np.empty(N_STATES)
    integrals, integrand = np.zeros(N_OUTER_MEMORY), np.empty(N_OUTER_MEMORY)
    s1, f_s = np.zeros(4), np.empty(4)
    B_s, u_c = np.empty((4, 4)), np.zeros(4)
    S = inner_state()
    delta_computed, omega_v = S.delta, S.omega_v  # views of the inner state (changed in place by its updates)
    held_delta, held_thrust = np.zeros((sched.delay + 1, 3)), np.zeros(sched.delay + 1)
    applied = np.zeros(4)  # the commands in force: delta, thrust rate (trim before the first)
    a_meas, a_true, gust = np.zeros(3), np.zeros(3), np.zeros(3)
    xm, xw = np.empty(N_STATES), np.empty(N_STATES)  # the state the laws see; as the wire delivers it
    Rw = np.empty((4, 3))  # the reference as the wire delivers it
    ct = turbulence_of(c_truth)
    thrust_rate = 0.0
    out_t, out_x, out_delta, out_thrust, out_omega, _, out_s1, _ = out
    for k in range(sched.n_steps + 1):
        t = k * sched.dt_s
        code = state_violation(x, env)
        if code:
            fail[:N_STATES] = x
            return BAD_STATE, k, 0.0, code
        if ct[0] != 0.0:  # still air: the gust stays zero (and the call is not made)
            gust_at(-x[IZ], k, gusts, ct, gust)
        fires_outer, fires_inner = outer_fires(sched, k), inner_fires(sched, k)
        if fires_outer or fires_inner:
            state_through_wire(x, xw)
            if sensors_on:
                measure_state(xw, k, sensor_errors, xm)
            else:
                for i in range(N_STATES):
                    xm[i] = xw[i]
        if fires_outer:
            if use_meas:  # the accelerometer sees the deflections applied over the last plant step
                if sensors_on:
                    accel_ned(x, applied, gust, c_accel, a_true)
                    through_wire(a_true, FT_M)
                    measure_accel(a_true, k, sensor_errors, a_meas)
                else:
                    accel_ned(x, applied, gust, c_accel, a_meas)
                    through_wire(a_meas, FT_M)
            Rw[:, :] = outer_R[k // sched.n_outer]
            through_wire(Rw, FT_M)
            cond = outer_update(xm, Rw, integrals, a_meas, use_meas, KO, s1, f_s, B_s, u_c, integrand)
            if not cond < MAX_CONDITION_B_S:
                fail[:N_STATES] = x
                return SINGULAR_B_S, k, cond, 0
            thrust_rate = (u_c[0] * LBF_N) / LBF_N  # as the plant receives it
            on_outer_sample(S, KI, u_c[1:], t)
        if fires_inner:
            inner_update(S, KI, c_inner, xm, t)
        delay_line(sched, k, held_delta, held_thrust, delta_computed, thrust_rate, applied)
        code = command_violation(applied, applied[3], env)
        if code:
            fail[:4] = applied
            return BAD_COMMAND, k, 0.0, code
        out_t[k] = t
        for i in range(N_STATES):
            out_x[k, i] = x[i]
        for i in range(3):
            out_delta[k, i] = applied[i]
            out_omega[k, i] = omega_v[i]
        out_thrust[k] = applied[3]
        for i in range(4):
            out_s1[k, i] = s1[i]
        if k < sched.n_steps:
            rk4_plant(x, applied[0], applied[1], applied[2], applied[3], gust, c_truth, sched.dt_s, xn)
            x[:] = xn
    return COMPLETED, sched.n_steps + 1, 0.0, 0


# --- the continuous mode -------------------------------------------------------------------------------------------
#: augmented state: plant (13) | reference (12) | outer integrals (4) | xi (3) | eta (3) | Eq. (43) filter (3)
Z_PLANT, Z_REF, Z_INT, Z_XI, Z_ETA, Z_FILT = 0, 13, 25, 29, 32, 35
N_AUG = 38


class ContinuousWork(NamedTuple):
    """Scratch arrays of :func:`run_continuous` (allocated once by the caller)."""

    k1: np.ndarray  # (N_AUG,) the four RK4 stages
    k2: np.ndarray
    k3: np.ndarray
    k4: np.ndarray
    zs: np.ndarray  # (N_AUG,) a stage's state
    R: np.ndarray  # (4, 3) X1r and its derivatives
    a: np.ndarray  # (3,) the accelerometer's X1''
    still: np.ndarray  # (4,) no deflection, no gust
    s1: np.ndarray  # (4,)
    f_s: np.ndarray  # (4,)
    B_s: np.ndarray  # (4, 4)
    u_c: np.ndarray  # (4,) (T_dot, omega_v)
    integrand: np.ndarray  # (N_OUTER_MEMORY,)
    omega_v: np.ndarray  # (3,)
    w_dot: np.ndarray  # (3,)
    delta: np.ndarray  # (3,) the deflections applied
    xi_dot: np.ndarray  # (3,)
    eta_dot: np.ndarray  # (3,)
    ref_dot: np.ndarray  # (12,)

    @staticmethod
    def empty() -> ContinuousWork:
        e = np.empty
        return ContinuousWork(e(N_AUG), e(N_AUG), e(N_AUG), e(N_AUG), e(N_AUG), e((4, 3)), np.zeros(3), np.zeros(4),
                              np.zeros(4), e(4), e((4, 4)), np.zeros(4), e(N_OUTER_MEMORY), e(3), e(3), e(3), e(3),
                              e(3), e(12))


def continuous_rates(t: float, z, seg: int, c_truth: tuple, c_accel: tuple, use_meas: bool, segs, lam,  # type: ignore[no-untyped-def]
                     KO: OuterConstants, KI: InnerConstants, c_nominal: tuple, tau_s: float, limits_on: bool, lo,
                     hi, w: ContinuousWork, dz) -> float:
    """d/dt of the augmented state ``z`` at ``t`` on command segment ``seg`` into ``dz``, the laws evaluated at
    ``z``: the outer law on the reference's outputs (its X1'' from the surface-free airframe ``c_accel`` when
    ``use_meas``, else the design model's), the Eq. (43) filter on its omega_v, the inner law, the position limits
    (``limits_on``: [lo, hi] about trim; a rate limit needs actuator states this mode does not have). The commands
    are left in ``w`` (u_c, s1, delta, R). Returns cond(B_s); ``dz`` is not written when it is not below
    MAX_CONDITION_B_S."""
    x = z[Z_PLANT:Z_PLANT + N_STATES]
    r = z[Z_REF:Z_REF + 12]
    reference_outputs(r, w.R)
    if use_meas:  # measured_no_surface: it does not depend on the deflections ('measured' is refused here)
        accel_ned(x, w.still, w.still, c_accel, w.a)
    for i in range(4):
        w.s1[i] = 0.0
        w.u_c[i] = 0.0
    cond = engine_limited_law(x, w.R, z[Z_INT:Z_INT + 4], w.a, use_meas, KO, w.s1, w.f_s, w.B_s, w.u_c,
                              w.integrand)
    if not cond < MAX_CONDITION_B_S:
        return cond
    for i in range(3):
        w.omega_v[i] = w.u_c[1 + i]
        w.w_dot[i] = (w.omega_v[i] - z[Z_FILT + i]) / tau_s  # Eq. (43)
    inner_law(x, w.omega_v, w.w_dot, z[Z_XI:Z_XI + 3], z[Z_ETA:Z_ETA + 3], KI, c_nominal, w.delta, w.xi_dot,
              w.eta_dot)
    if limits_on:
        for i in range(3):
            w.delta[i] = limit_command(w.delta[i], w.delta[i], lo[i], hi[i], 0.0)
    d = rhs(x, w.delta[0], w.delta[1], w.delta[2], w.u_c[0], c_truth)
    for i in range(N_STATES):
        dz[Z_PLANT + i] = d[i]
    reference_derivative(t, r, seg, segs, lam, w.ref_dot)
    for i in range(12):
        dz[Z_REF + i] = w.ref_dot[i]
    for i in range(4):
        dz[Z_INT + i] = w.integrand[i]
    for i in range(3):
        dz[Z_XI + i] = w.xi_dot[i]
        dz[Z_ETA + i] = w.eta_dot[i]
        dz[Z_FILT + i] = w.w_dot[i]
    return cond


def run_continuous(z, k_from: int, k_to: int, n_steps: int, dt: float, c_truth: tuple, c_accel: tuple,  # type: ignore[no-untyped-def]
                   use_meas: bool, segs, lam, KO: OuterConstants, KI: InnerConstants, c_nominal: tuple, tau_s: float,
                   limits_on: bool, lo, hi, env: tuple, out: Series, fail, w: ContinuousWork) -> tuple:
    """Steps ``k_from`` to ``k_to - 1`` (at most ``n_steps``) of the continuous mode from the augmented state ``z``
    at step ``k_from`` (advanced in place): at step k the laws at z (:func:`continuous_rates`), the envelope checks
    of x(k) and of the commands, the record, then one RK4 step of ``dt`` on the command segment of the step's
    midpoint (the laws at every stage). Returns (end, rows recorded, cond(B_s), check code) as :func:`run_loop`;
    ``fail`` holds the state (of the stage, for SINGULAR_B_S), or the commands, at the end."""
    k1, k2, k3, k4, zs = w.k1, w.k2, w.k3, w.k4, w.zs
    out_t, out_x, out_delta, out_thrust, out_omega, out_X1r, out_s1, out_vcg = out
    h = 0.5 * dt
    for k in range(k_from, k_to):
        t = k * dt
        seg = segment_at(t + h, segs[:, 0])
        x = z[Z_PLANT:Z_PLANT + N_STATES]
        cond = continuous_rates(t, z, seg, c_truth, c_accel, use_meas, segs, lam, KO, KI, c_nominal, tau_s,
                                limits_on, lo, hi, w, k1)
        if not cond < MAX_CONDITION_B_S:
            fail[:N_STATES] = x
            return SINGULAR_B_S, k, cond, 0
        code = state_violation(x, env)
        if code:
            fail[:N_STATES] = x
            return BAD_STATE, k, 0.0, code
        code = command_violation(w.delta, w.u_c[0], env)
        if code:
            fail[:3] = w.delta
            fail[3] = w.u_c[0]
            return BAD_COMMAND, k, 0.0, code
        out_t[k] = t
        for i in range(N_STATES):
            out_x[k, i] = x[i]
        for i in range(3):
            out_delta[k, i] = w.delta[i]
            out_omega[k, i] = w.u_c[1 + i]
            out_X1r[k, i] = w.R[0, i]
        out_thrust[k] = w.u_c[0]
        for i in range(4):
            out_s1[k, i] = w.s1[i]
        out_vcg[k, 0], out_vcg[k, 1], out_vcg[k, 2] = z[Z_REF], z[Z_REF + 3], z[Z_REF + 6]
        if k == n_steps:
            return COMPLETED, k + 1, 0.0, 0
        for i in range(N_AUG):
            zs[i] = z[i] + h * k1[i]
        cond = continuous_rates(t + h, zs, seg, c_truth, c_accel, use_meas, segs, lam, KO, KI, c_nominal, tau_s,
                                limits_on, lo, hi, w, k2)
        if cond < MAX_CONDITION_B_S:
            for i in range(N_AUG):
                zs[i] = z[i] + h * k2[i]
            cond = continuous_rates(t + h, zs, seg, c_truth, c_accel, use_meas, segs, lam, KO, KI, c_nominal,
                                    tau_s, limits_on, lo, hi, w, k3)
        if cond < MAX_CONDITION_B_S:
            for i in range(N_AUG):
                zs[i] = z[i] + dt * k3[i]
            cond = continuous_rates(t + dt, zs, seg, c_truth, c_accel, use_meas, segs, lam, KO, KI, c_nominal,
                                    tau_s, limits_on, lo, hi, w, k4)
        if not cond < MAX_CONDITION_B_S:
            fail[:N_STATES] = zs[Z_PLANT:Z_PLANT + N_STATES]
            return SINGULAR_B_S, k + 1, cond, 0
        c6 = dt / 6.0
        for i in range(N_AUG):
            z[i] = z[i] + c6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return COMPLETED, k_to, 0.0, 0
