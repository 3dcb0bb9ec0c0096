"""The multirate closed loop compiled with numba: the fast path of :func:`f18_sil.core.closed_loop.simulate_multirate`.

What is shared and what is written twice:

* The physics has one source. The plant's right-hand side (:func:`f18_sim.core.eom.rhs` and the functions it calls)
  and the generated design-model terms are plain scalar functions; they are registered here with numba and
  compiled as they are. They are checked independently elsewhere (the body-axis 6-DoF, finite differences).
* The loop is written a second time, here, with scalar loops instead of the reference's small numpy arrays: the
  schedule (outer first, then inner, zero-order holds), the reference generator of Eq. (44), the outer law
  Eq. (21), the inner law Eqs. (31)-(39), the rate transition (FOH or Eq. 43) and the envelope checks. The reference
  (:class:`f18_sil.core.closed_loop.MultirateLoop`) stays the readable definition; a test holds this kernel to it.

Each arithmetic expression keeps the reference's order of operations; squares are products on both sides (the
compiler rewrites pow(x, 2) as x*x); other powers call the same libm ``pow``; the small matrix products and the
solve go to the same BLAS/LAPACK routines. The kernel reproduces the reference bit for bit on this machine.

The compiled code is cached on disk (numba ``cache=True``) in a directory keyed by a hash of the sources it is
compiled from, so that an edit of the plant or the design model can never reuse a stale kernel. Set
``NUMBA_CACHE_DIR`` to put it elsewhere.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numba
import numpy as np
from numba.extending import register_jitable

from f18_outer_ctrl.core import _design_model_generated as design_generated
from f18_outer_ctrl.core.smc import MAX_CONDITION_B_S, DesignModel, OuterOutput
from f18_sil.core.errors import SingularInputMatrixError
from f18_sim.core import eom
from f18_sim.core.eom import Plant, PlantOptions, plant_coefficients

from f18_inner_ctrl.core import inner as _inner_core  # noqa: E402

#: The readable modules whose functions the kernel compiles as they are. The on-disk cache is keyed on these files
#: (and this one): numba itself checks only the time stamp of the file a jitted function is defined in.
SHARED_SOURCES = ((eom, ("euler_angles", "forces", "rates_rhs", "rhs")), (design_generated, ("design_terms",)),
                  (_inner_core, ("limit_command",)))
for _mod, _names in SHARED_SOURCES:
    for _name in _names:
        register_jitable(getattr(_mod, _name))

# status codes of the kernel
COMPLETED, BAD_STATE, SINGULAR_B_S, BAD_COMMAND = 0, 1, 2, 3
ACCEL_CODES = {"design": 0, "measured": 1, "measured_no_surface": 2}


def _cache_dir() -> str:
    """A cache directory per version of the compiled sources (numba checks only its own file's time stamp)."""
    h = hashlib.sha256(numba.__version__.encode())
    for mod, _ in SHARED_SOURCES:
        h.update(Path(mod.__file__).read_bytes())
    h.update(Path(__file__).read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "f18-sil" / "numba" / h.hexdigest()[:16])


def _compile(fn):
    """njit(cache=True) with the cache in :func:`_cache_dir` (unless NUMBA_CACHE_DIR is set)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return numba.njit(cache=True)(fn)
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = _cache_dir()
    try:
        return numba.njit(cache=True)(fn)
    finally:
        numba.config.CACHE_DIR = saved


# --- pieces of the loop (compiled into the kernel) -------------------------------------------------------------------

@register_jitable
def _plant_rk4(x, da, dr, de, td, c, dt, out):
    """f18_sim.core.integrate.rk4_step on eom.rhs, component by component, into ``out``."""
    n = x.shape[0]
    s = np.empty(n)
    k1 = eom.rhs(x, da, dr, de, td, c)
    for i in range(n):
        s[i] = x[i] + (0.5 * dt) * k1[i]
    k2 = eom.rhs(s, da, dr, de, td, c)
    for i in range(n):
        s[i] = x[i] + (0.5 * dt) * k2[i]
    k3 = eom.rhs(s, da, dr, de, td, c)
    for i in range(n):
        s[i] = x[i] + dt * k3[i]
    k4 = eom.rhs(s, da, dr, de, td, c)
    for i in range(n):
        out[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@register_jitable
def _ref_rhs(t, r, seg, segs, lam, out):
    """ReferenceGenerator.derivative_list: Eq. (44) filters and Eq. (1). ``lam`` rows: (l^3, 3 l^2, 3 l)."""
    u0 = segs[seg, 1]
    u1 = segs[seg, 2] + segs[seg, 3] * (t - segs[seg, 0])
    u2 = segs[seg, 4]
    for i in range(3):
        u = u0 if i == 0 else (u1 if i == 1 else u2)
        y, yd, ydd = r[3 * i], r[3 * i + 1], r[3 * i + 2]
        out[3 * i] = yd
        out[3 * i + 1] = ydd
        out[3 * i + 2] = lam[i, 0] * (u - y) - lam[i, 1] * yd - lam[i, 2] * ydd
    V, chi, gam = r[0], r[3], r[6]
    cg = math.cos(gam)
    out[9] = V * math.cos(chi) * cg
    out[10] = V * math.sin(chi) * cg
    out[11] = -V * math.sin(gam)


@register_jitable
def _ref_rk4(t, r, seg, segs, lam, dt):
    """ReferenceStepper.advance: RK4 with the segment of the step's midpoint."""
    k1, k2, k3, k4, s = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    _ref_rhs(t, r, seg, segs, lam, k1)
    for i in range(12):
        s[i] = r[i] + (0.5 * dt) * k1[i]
    _ref_rhs(t + 0.5 * dt, s, seg, segs, lam, k2)
    for i in range(12):
        s[i] = r[i] + (0.5 * dt) * k2[i]
    _ref_rhs(t + 0.5 * dt, s, seg, segs, lam, k3)
    for i in range(12):
        s[i] = r[i] + dt * k3[i]
    _ref_rhs(t + dt, s, seg, segs, lam, k4)
    for i in range(12):
        r[i] = r[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@register_jitable
def _ref_step(t, r, segs, seg_starts, lam, dt):
    """ReferenceStepper.advance: one plant step on the segment of the step's midpoint (CommandProfile.segment_index)."""
    tm = t + 0.5 * dt
    seg = 0
    for j in range(seg_starts.shape[0]):
        if tm >= seg_starts[j]:
            seg = j
    _ref_rk4(t, r, seg, segs, lam, dt)


@register_jitable
def _ref_outputs(r, out):
    """ReferenceGenerator.outputs into ``out`` (4, 3): X1r, X1r', X1r'', X1r''' (ERRATA E5)."""
    V, Vd, Vdd, chi, cd, cdd, gam, gd, gdd = r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]
    sc, cc, sg, cg = math.sin(chi), math.cos(chi), math.sin(gam), math.cos(gam)
    e = (cc * cg, sc * cg, -sg)
    e_c = (-sc * cg, cc * cg, 0.0)
    e_g = (-cc * sg, -sc * sg, -cg)
    e_cc = (-cc * cg, -sc * cg, 0.0)
    e_cg = (sc * sg, -cc * sg, 0.0)
    e_gg = (-cc * cg, -sc * cg, sg)
    for i in range(3):
        e_d = e_c[i] * cd + e_g[i] * gd
        e_dd = (e_cc[i] * (cd * cd) + 2.0 * e_cg[i] * cd * gd + e_gg[i] * (gd * gd) + e_c[i] * cdd
                + e_g[i] * gdd)
        out[0, i] = r[9 + i]
        out[1, i] = V * e[i]
        out[2, i] = Vd * e[i] + V * e_d
        out[3, i] = Vdd * e[i] + 2.0 * Vd * e_d + V * e_dd


@register_jitable
def _sat(v):
    """np.clip(v, -1, 1) with a nan kept as nan (sat_vec of the inner loop)."""
    if v < -1.0:
        return -1.0
    if v > 1.0:
        return 1.0
    return v


@register_jitable
def _outer_law(x, R, integrals, a_meas, use_meas, dprm, og, eps_o, s1, f_s, B_s, u_c, integrand):
    """OuterController.law, Eqs. (12), (13), (21). Returns cond(B_s); u_c is left untouched when B_s is singular."""
    k_v0, k_v1, k_v2, k_b0, K1, K2 = og
    t = design_generated.design_terms(x[3], x[4], x[5], x[6], x[7], x[8], x[12], dprm)
    V, chi, gam = x[3], x[4], x[5]
    v_ned = (V * math.cos(chi) * math.cos(gam), V * math.sin(chi) * math.cos(gam), -V * math.sin(gam))
    beta = x[8]
    for i in range(3):
        a = a_meas[i] if use_meas else t[i]
        e0 = x[i] - R[0, i]
        e1 = v_ned[i] - R[1, i]
        e2 = a - R[2, i]
        s1[i] = e2 + k_v2 * e1 + k_v1 * e0 + k_v0 * integrals[i]  # Eq. (12)
        f_s[i] = t[3 + i] - R[3, i] + k_v2 * e2 + k_v1 * e1 + k_v0 * e0  # Eq. (13)
        integrand[i] = e0
        for j in range(4):
            B_s[i, j] = t[6 + 4 * i + j]
    s1[3] = beta + k_b0 * integrals[3]
    f_s[3] = t[18] + k_b0 * beta
    integrand[3] = beta
    for j in range(4):
        B_s[3, j] = t[19 + j]
    for i in range(4):
        for j in range(4):
            if not math.isfinite(B_s[i, j]):
                return math.nan
    cond = np.linalg.cond(B_s)
    if not cond < MAX_CONDITION_B_S:
        return cond
    rhs = np.empty(4)
    for i in range(4):
        v = s1[i] / eps_o[i]
        sw = v if (v != v or -1.0 < v < 1.0) else (1.0 if v > 0.0 else -1.0)  # smc.sat (a nan stays nan)
        rhs[i] = -f_s[i] - K2 * s1[i] - K1 * sw
    sol = np.linalg.solve(B_s, rhs)  # Eq. (21)
    for i in range(4):
        u_c[i] = sol[i]
    return cond


@register_jitable
def _inner_law(x, w_cmd, w_dot, xi, eta, ig, l_gain, mu, B0_inv, V0_inner, c_inner, f_omega_nominal, delta,
               xi_dot, eta_dot):
    """InnerController.law, Eqs. (30), (31), (33), (36), (38), (39)."""
    p1, p2, eps = ig
    if f_omega_nominal:
        f_om = eom.rates_rhs(x, 0.0, 0.0, 0.0, c_inner)
    else:
        f_om = (0.0, 0.0, 0.0)  # ERRATA E9
    v = np.empty(3)
    for i in range(3):
        y = x[9 + i] - w_cmd[i]
        u_f = -l_gain[i] * _sat(y / eps) * abs(y) ** mu[i]  # Eq. (33)
        s2 = y + xi[i]  # Eq. (36)
        sw = _sat(s2 / eps)
        u_r = -p1 * math.sqrt(abs(s2)) * sw + eta[i]  # Eq. (38)
        eta_dot[i] = -p2 * sw  # Eq. (39)
        xi_dot[i] = -u_f
        f3 = f_om[i] - w_dot[i]  # Eq. (30)
        v[i] = -f3 + u_f + u_r
    k = V0_inner / x[3]
    Binv = B0_inv * (k * k)
    d = Binv @ v  # Eq. (31)
    for i in range(3):
        delta[i] = d[i]


@register_jitable
def _state_ok(x, env):
    """check_state without the message: True if finite and inside the envelope."""
    a0, max_dal, max_beta, max_gamma, max_rate, _max_defl, V_lo, V_hi = env
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    if abs(x[7] - a0) > max_dal or abs(x[8]) > max_beta or abs(x[5]) > max_gamma:
        return False
    if max(abs(x[9]), abs(x[10]), abs(x[11])) > max_rate:
        return False
    return V_lo < x[3] < V_hi


@register_jitable
def _command_ok(delta, tdot, env):
    for i in range(3):
        if not math.isfinite(delta[i]):
            return False
    if not math.isfinite(tdot):
        return False
    return max(abs(delta[0]), abs(delta[1]), abs(delta[2])) <= env[5]


@register_jitable
def _inner_update(x, t, t_outer, foh, wv, wv_prev, slope, z_filt, tau, alpha_filter, xi, eta, delta_sent, limited,
                  ig, l_gain, mu, B0_inv, V0_inner, c_inner, f_omega_nominal, dt_inner, lag_alpha, lim_on,
                  anti_windup, lim_lo, lim_hi, lim_step, w_cmd, w_dot, delta, xi_dot, eta_dot):
    """InnerStepper.update: the rate transition, the law, the lag, the limits and anti-windup; ``delta`` gets the
    command, and z_filt, xi, eta, delta_sent, limited are advanced in place."""
    for i in range(3):
        if foh:
            w_cmd[i] = wv_prev[i] + slope[i] * (t - t_outer)
            w_dot[i] = slope[i]
        else:
            w_cmd[i] = wv[i]
            w_dot[i] = (wv[i] - z_filt[i]) / tau  # Eq. (43)
            z_filt[i] = z_filt[i] + alpha_filter * (wv[i] - z_filt[i])
    _inner_law(x, w_cmd, w_dot, xi, eta, ig, l_gain, mu, B0_inv, V0_inner, c_inner, f_omega_nominal,
               delta, xi_dot, eta_dot)
    for i in range(3):
        xi[i] = xi[i] + dt_inner * xi_dot[i]
    if lag_alpha > 0.0:  # InnerStepper: the actuator lag before the limits
        for i in range(3):
            delta[i] = delta_sent[i] + lag_alpha * (delta[i] - delta_sent[i])
    if lim_on:  # InnerStepper: rate then position limits, anti-windup of eta
        for i in range(3):
            v = _inner_core.limit_command(delta[i], delta_sent[i], lim_lo[i], lim_hi[i], lim_step[i])
            limited[i] = v != delta[i]
            delta[i] = v
        if anti_windup:
            if limited[0] or limited[1]:
                eta_dot[0] = 0.0
                eta_dot[2] = 0.0
            if limited[2]:
                eta_dot[1] = 0.0
    for i in range(3):
        eta[i] = eta[i] + dt_inner * eta_dot[i]
        delta_sent[i] = delta[i]


def _inner_update_piece(x, t, t_outer, foh, wv, wv_prev, slope, z_filt, tau, alpha_filter, xi, eta, delta_sent,
                        limited, ig, l_gain, mu, B0_inv, V0_inner, c_inner, f_omega_nominal, dt_inner, lag_alpha,
                        lim_on, anti_windup, lim_lo, lim_hi, lim_step):
    w_cmd, w_dot, delta, xi_dot, eta_dot = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    _inner_update(x, t, t_outer, foh, wv, wv_prev, slope, z_filt, tau, alpha_filter, xi, eta, delta_sent, limited,
                  ig, l_gain, mu, B0_inv, V0_inner, c_inner, f_omega_nominal, dt_inner, lag_alpha, lim_on,
                  anti_windup, lim_lo, lim_hi, lim_step, w_cmd, w_dot, delta, xi_dot, eta_dot)
    return delta


def _run(x0, c_truth, c_accel, accel_code, dprm, og, eps_o, ig, l_gain, mu, B0_inv, V0_inner, c_inner,
         f_omega_nominal, foh, tau, alpha_filter, lim_on, anti_windup, lim_lo, lim_hi, lim_step, lag_alpha, outer_aw,
         segs, seg_starts, lam,
         env, dt, n_inner, n_outer, n_steps, delay, out_t, out_x, out_delta, out_tdot, out_wv, out_X1r, out_s1,
         out_vcg, fail_x, fail_u):
    """MultirateLoop + simulate_multirate. Returns (status, rows written, cond(B_s) at a singular step)."""
    x = x0.copy()
    xn = np.empty(13)
    # reference: filters at rest on the first command; X1r(0) = X1(0)
    r = np.empty(12)
    r[0], r[1], r[2] = segs[0, 1], 0.0, 0.0
    r[3], r[4], r[5] = segs[0, 2], 0.0, 0.0
    r[6], r[7], r[8] = segs[0, 4], 0.0, 0.0
    r[9], r[10], r[11] = x0[0], x0[1], x0[2]
    R = np.empty((4, 3))
    integrals, s1, f_s, integrand = np.zeros(4), np.zeros(4), np.empty(4), np.empty(4)
    B_s, u_c = np.empty((4, 4)), np.zeros(4)
    xi, eta, z_filt = np.zeros(3), np.zeros(3), np.zeros(3)
    wv, wv_prev, slope = np.zeros(3), np.zeros(3), np.zeros(3)
    w_cmd, w_dot = np.empty(3), np.empty(3)
    xi_dot, eta_dot = np.empty(3), np.empty(3)
    delta = np.zeros(3)  # the command as computed (held)
    delta_sent = np.zeros(3)  # InnerStepper.delta: the last command sent
    # MultirateLoop's delay line: the computed commands of the last ``delay`` steps (a ring), and those applied
    held_delta, held_tdot = np.zeros((delay + 1, 3)), np.zeros(delay + 1)
    delta_app = np.zeros(3)
    tdot_app = 0.0
    limited = np.zeros(3, dtype=np.bool_)
    a_meas = np.zeros(3)
    tdot = 0.0
    t_outer = 0.0
    have_outer = False
    dt_outer, dt_inner = n_outer * dt, n_inner * dt
    for k in range(n_steps + 1):
        t = k * dt
        if not _state_ok(x, env):
            fail_x[:] = x
            return BAD_STATE, k, 0.0
        _ref_outputs(r, R)
        if k % n_outer == 0:
            use_meas = accel_code != 0
            if use_meas:  # PlantStepper.accel_at: X1'' = J1(X2) X2' at the applied deflections, T' = 0
                d = eom.rhs(x, delta_app[0], delta_app[1], delta_app[2], 0.0, c_accel)
                Vd, chid, gamd = d[3], d[4], d[5]
                V, sc, cc = x[3], math.sin(x[4]), math.cos(x[4])
                sg, cg = math.sin(x[5]), math.cos(x[5])
                a_meas[0] = Vd * cc * cg - V * sc * cg * chid - V * cc * sg * gamd
                a_meas[1] = Vd * sc * cg + V * cc * cg * chid - V * sc * sg * gamd
                a_meas[2] = -Vd * sg - V * cg * gamd
            cond = _outer_law(x, R, integrals, a_meas, use_meas, dprm, og, eps_o, s1, f_s, B_s, u_c, integrand)
            if not cond < MAX_CONDITION_B_S:
                fail_x[:] = x
                return SINGULAR_B_S, k, cond
            for i in range(4):  # OuterStepper, with its conditional integration
                if outer_aw and not abs(s1[i]) < eps_o[i]:
                    integrand[i] = 0.0
                integrals[i] = integrals[i] + dt_outer * integrand[i]
            tdot = u_c[0]
            # InnerStepper.on_outer
            for i in range(3):
                wv_prev[i] = wv[i] if have_outer else u_c[1 + i]
                wv[i] = u_c[1 + i]
                slope[i] = (wv[i] - wv_prev[i]) / dt_outer
            t_outer = t
            have_outer = True
        if k % n_inner == 0:
            _inner_update(x, t, t_outer, foh, wv, wv_prev, slope, z_filt, tau, alpha_filter, xi, eta, delta_sent,
                          limited, ig, l_gain, mu, B0_inv, V0_inner, c_inner, f_omega_nominal, dt_inner, lag_alpha,
                          lim_on, anti_windup, lim_lo, lim_hi, lim_step, w_cmd, w_dot, delta, xi_dot, eta_dot)
        j = k % (delay + 1)  # the delay line: in at k, out at k + delay
        held_delta[j] = delta
        held_tdot[j] = tdot
        if k >= delay:
            jo = (k - delay) % (delay + 1)
            delta_app[:] = held_delta[jo]
            tdot_app = held_tdot[jo]
        if not _command_ok(delta_app, tdot_app, env):
            fail_u[:3] = delta_app
            fail_u[3] = tdot_app
            return BAD_COMMAND, k, 0.0
        out_t[k] = t
        out_x[k] = x
        out_delta[k] = delta_app
        out_tdot[k] = tdot_app
        out_wv[k] = wv
        for i in range(3):
            out_X1r[k, i] = R[0, i]
        out_s1[k] = s1
        out_vcg[k, 0], out_vcg[k, 1], out_vcg[k, 2] = r[0], r[3], r[6]
        if k < n_steps:
            _plant_rk4(x, delta_app[0], delta_app[1], delta_app[2], tdot_app, c_truth, dt, xn)
            x[:] = xn
            _ref_step(t, r, segs, seg_starts, lam, dt)
    return COMPLETED, n_steps + 1, 0.0


_run_compiled = None


def kernel():
    """The compiled kernel (compiled, or loaded from the cache, on first use)."""
    global _run_compiled
    if _run_compiled is None:
        _run_compiled = _compile(_run)
    return _run_compiled


def reference_arrays(cfg):
    """The command segments (t_start, V*, chi*, chi rate, gamma*) and the filter constants (l^3, 3 l^2, 3 l) of Eq.
    (44), as the compiled reference takes them (ReferenceGenerator._jerks computes the same products)."""
    segs = np.array([[s.t_start_s, s.V_ft_s, s.chi_rad, s.chi_rate_rad_s, s.gamma_rad] for s in cfg.profile.segments])
    lam = np.array([[v ** 3, 3.0 * v ** 2, 3.0 * v] for v in cfg.ref_lambdas_per_s])
    return segs, lam


def envelope_tuple(cfg):
    """The Envelope of ``cfg`` as the kernel's checks take it."""
    env, tr = cfg.envelope, cfg.truth
    return (tr.alpha0_rad, env.max_abs_dalpha_rad, env.max_abs_beta_rad, env.max_abs_gamma_rad,
            env.max_abs_rate_rad_s, env.max_abs_deflection_rad, env.V_ratio_range[0] * tr.V0_ft_s,
            env.V_ratio_range[1] * tr.V0_ft_s)


def simulate_multirate_fast(cfg):
    """Same contract and result as the reference :func:`~f18_sil.core.closed_loop.simulate_multirate`."""
    from f18_sil.core.closed_loop import RunResult, check_command, check_state, command_bounds

    r = cfg.rates
    dt = 1.0 / r.plant_hz
    n_inner, n_outer = r.plant_steps_per_inner, r.plant_steps_per_outer
    n_steps = int(round(cfg.duration_s * r.plant_hz))
    plant = Plant(cfg.truth, cfg.plant_options)
    c_accel = (plant.coefficients if cfg.accel_source == "measured"
               else plant_coefficients(cfg.truth, PlantOptions(surface_forces=False, extra_surface_forces=False)))
    nom = cfg.nominal_outer
    dprm = DesignModel(nom).prm
    og = cfg.outer
    k = inner_constants(cfg.nominal_inner, cfg.inner, cfg.surface_limits, cfg.truth.delta_e_trim_rad, n_inner * dt)
    segs, lam = reference_arrays(cfg)
    envt = envelope_tuple(cfg)
    n = n_steps + 1
    out = {"t": np.full(n, np.nan), "x": np.full((n, 13), np.nan), "delta": np.full((n, 3), np.nan),
           "tdot": np.full(n, np.nan), "wv": np.full((n, 3), np.nan), "X1r": np.full((n, 3), np.nan),
           "s1": np.full((n, 4), np.nan), "vcg": np.full((n, 3), np.nan)}
    fail_x, fail_u = np.full(13, np.nan), np.full(4, np.nan)
    status, rows, cond = kernel()(
        plant.trim_state(), plant.coefficients, c_accel, ACCEL_CODES[cfg.accel_source], dprm,
        (og.k_v0, og.k_v1, og.k_v2, og.k_b0, og.K1, og.K2), tuple(float(e) for e in og.eps),
        *(k[n] for n in ("ig", "l_gain", "mu", "B0_inv", "V0_inner", "c_inner", "f_omega_nominal", "foh", "tau",
                         "alpha_filter", "lim_on", "anti_windup", "lim_lo", "lim_hi", "lim_step", "lag_alpha")),
        bool(og.anti_windup), segs,
        segs[:, 0].copy(), lam, envt, dt, n_inner, n_outer, n_steps, r.command_delay_steps,
        out["t"], out["x"], out["delta"], out["tdot"], out["wv"], out["X1r"], out["s1"], out["vcg"], fail_x, fail_u)
    diverged, reason = status != COMPLETED, "completed"
    if status != COMPLETED:
        t_fail = rows * dt
        try:  # the reference's own checks word the reason, on the values the kernel stopped at
            if status == BAD_STATE:
                check_state(fail_x, cfg, t_fail)
            elif status == BAD_COMMAND:
                check_command(fail_u[:3], float(fail_u[3]), cfg, t_fail)
            raise SingularInputMatrixError(
                f"B_s condition number {cond:.3g} >= {MAX_CONDITION_B_S:g} at gamma = "
                f"{math.degrees(fail_x[5]):.2f} deg, alpha = {fail_x[7]:.4f} rad (condition (14) of the paper)")
        except Exception as exc:  # noqa: BLE001 - every check raises an F18SilError with its message
            reason = str(exc)
    m = rows
    return RunResult("multirate", out["t"][:m], out["x"][:m], out["delta"][:m], out["tdot"][:m], out["wv"][:m],
                     out["X1r"][:m], out["s1"][:m], out["vcg"][:m], diverged, reason,
                     float(out["t"][m - 1]) if m else 0.0, command_bounds(cfg))


# --- compiled pieces for the graph's nodes: the same functions, one call per step -------------------------------------
# Each node of the ROS 2 graph wraps one core stepper; these drop-in replacements run that stepper's arithmetic
# through the kernel's compiled functions, so that a node costs microseconds per step and the graph stays bit for bit
# equal to the core (the kernel equals the reference).

def _plant_advance(x, da, dr, de, td, c, dt):
    out = np.empty(13)
    _plant_rk4(x, da, dr, de, td, c, dt, out)
    return out


@register_jitable
def _accel(x, da, dr, de, c):
    d = eom.rhs(x, da, dr, de, 0.0, c)
    Vd, chid, gamd = d[3], d[4], d[5]
    V, sc, cc = x[3], math.sin(x[4]), math.cos(x[4])
    sg, cg = math.sin(x[5]), math.cos(x[5])
    return np.array([Vd * cc * cg - V * sc * cg * chid - V * cc * sg * gamd,
                     Vd * sc * cg + V * cc * cg * chid - V * sc * sg * gamd, -Vd * sg - V * cg * gamd])


@register_jitable
def _plant_step_row(x, delta, td, c, dt, c_accel, use_accel, env, k_next, inject_nan, row):
    """One step of the graph's plant node: the envelope check of (x(k), the commands), the RK4 step, the check of
    x(k + 1), and its bag row (t_s, k + 1, x(k + 1), the accelerometer's X1'' or nan) written into ``row``.
    Returns 0, or 1 (x(k) or a command outside: nothing done), or 2 (x(k + 1) outside: the row holds it)."""
    if not (_state_ok(x, env) and _command_ok(delta, td, env)):
        return 1
    xn = np.empty(13)
    _plant_rk4(x, delta[0], delta[1], delta[2], td, c, dt, xn)
    if inject_nan:
        xn[10] = math.nan
    row[0] = k_next * dt
    row[1] = k_next
    for i in range(13):
        row[2 + i] = xn[i]
    if not _state_ok(xn, env):
        return 2
    if use_accel:
        a = _accel(xn, delta[0], delta[1], delta[2], c_accel)
        row[15], row[16], row[17] = a[0], a[1], a[2]
    else:
        row[15] = row[16] = row[17] = math.nan
    return 0


def _plant_step_rows(x, delta, td, c, dt, c_accel, use_accel, env, k, n, inject_k, rows, r0):
    """Up to ``n`` plant steps from x(k) = ``x`` with the same commands: :func:`_plant_step_row` for each, rows
    ``r0``, ``r0 + 1``, ... of ``rows``, ``x`` overwritten with each new state. Returns 4 j + status: j steps
    done (x = x(k + j)); status 0 when all n were done, else the status of step k + j, which is not done (the caller
    words the failure by taking that step alone)."""
    for j in range(n):
        s = _plant_step_row(x, delta, td, c, dt, c_accel, use_accel, env, k + j + 1, k + j + 1 == inject_k,
                            rows[r0 + j])
        if s != 0:
            return 4 * j + s
        for i in range(13):
            x[i] = rows[r0 + j, 2 + i]
    return 4 * n


def _reference_rows(r, k0, dt, segs, seg_starts, lam, out):
    """Rows k0 .. k0 + len(out) - 1 of the reference (t_s, k, X1r, X1r', X1r'', X1r''', V_r, chi_r, gamma_r),
    advancing the reference state ``r`` (at step k0 on entry) to the step after the last row."""
    R = np.empty((4, 3))
    for j in range(out.shape[0]):
        k = k0 + j
        t = k * dt
        _ref_outputs(r, R)
        out[j, 0] = t
        out[j, 1] = k
        for a in range(4):
            for i in range(3):
                out[j, 2 + 3 * a + i] = R[a, i]
        out[j, 14], out[j, 15], out[j, 16] = r[0], r[3], r[6]
        _ref_step(t, r, segs, seg_starts, lam, dt)


def _outer(x, R, integrals, a_meas, use_meas, dprm, og, eps_o):
    s1, f_s, integrand = np.zeros(4), np.empty(4), np.empty(4)
    B_s, u_c = np.empty((4, 4)), np.zeros(4)
    cond = _outer_law(x, R, integrals, a_meas, use_meas, dprm, og, eps_o, s1, f_s, B_s, u_c, integrand)
    return cond, u_c, s1, integrand


_compiled_pieces: dict = {}


def _piece(fn):
    if fn.__name__ not in _compiled_pieces:
        _compiled_pieces[fn.__name__] = _compile(fn)
    return _compiled_pieces[fn.__name__]


def fast_plant_stepper(plant, dt_s, accel_source="measured_no_surface"):
    """A :class:`~f18_sim.core.stepper.PlantStepper` whose RK4 step and accelerometer are compiled."""
    from f18_sim.core.stepper import PlantStepper

    class FastPlantStepper(PlantStepper):
        def __init__(self):
            super().__init__(plant, dt_s, accel_source)
            self._c = plant.coefficients
            self._c_accel = (plant.coefficients if accel_source == "measured"
                             else self._plant_no_surface.coefficients)
            self._step, self._acc = _piece(_plant_advance), _piece(_accel)
            x0 = plant.trim_state()
            self._step(x0, 0.0, 0.0, 0.0, 0.0, self._c, self.dt_s)  # compile or load now, not in the first step
            self._acc(x0, 0.0, 0.0, 0.0, self._c_accel)

        def advance(self, delta_rad, thrust_rate_lbf_s):
            self.x = self._step(self.x, float(delta_rad[0]), float(delta_rad[1]), float(delta_rad[2]),
                                float(thrust_rate_lbf_s), self._c, self.dt_s)
            self.k += 1
            return self.x

        def accel_at(self, x, delta_rad):
            if self.accel_source == "design":
                return None
            return self._acc(np.asarray(x, dtype=float), float(delta_rad[0]), float(delta_rad[1]),
                             float(delta_rad[2]), self._c_accel)

        def step_row(self, delta_rad, thrust_rate_lbf_s, env, inject_nan, row):
            """advance + the checks + the bag row in one compiled call (:func:`_plant_step_row`); the status
            0 / 1 / 2 tells the caller which reference check words the failure."""
            status = self._step_row(self.x, delta_rad, float(thrust_rate_lbf_s), self._c, self.dt_s, self._c_accel,
                                    self.accel_source != "design", env, self.k + 1, inject_nan, row)
            if status != 1:
                self.x = row[2:15].copy()
                self.k += 1
            return status

        def step_rows(self, delta_rad, thrust_rate_lbf_s, env, inject_k, rows, r0, n):
            """Up to ``n`` steps with the same commands in one compiled call (:func:`_plant_step_rows`), rows from
            ``rows[r0]`` on. Returns (steps done, status of the step after them: 0 when all n were done)."""
            x = self.x.copy()
            code = self._step_rows(x, delta_rad, float(thrust_rate_lbf_s), self._c, self.dt_s, self._c_accel,
                                   self.accel_source != "design", env, self.k, n, inject_k, rows, r0)
            j = code >> 2
            if j:
                self.x = x
                self.k += j
            return j, code & 3

        def warm_step_row(self, env):
            """Compile or load :meth:`step_row` and :meth:`step_rows` now (no state changes), not in the first step
            of a run."""
            use = self.accel_source != "design"
            self._step_row(self.x, np.zeros(3), 0.0, self._c, self.dt_s, self._c_accel, use, env, self.k + 1, False,
                           np.empty(18))
            self._step_rows(self.x.copy(), np.zeros(3), 0.0, self._c, self.dt_s, self._c_accel, use, env, self.k, 1,
                            -1, np.empty((1, 18)), 0)

    stepper = FastPlantStepper()
    stepper._step_row = _piece(_plant_step_row)
    stepper._step_rows = _piece(_plant_step_rows)
    return stepper


class FastReferenceBlocks:
    """The reference of :class:`~f18_refgen.core.stepper.ReferenceStepper`, produced a block of rows at a time."""

    N_COLUMNS = 17

    def __init__(self, cfg, dt_s, X1_0):
        from f18_refgen.core.reference import ReferenceGenerator

        self.r = ReferenceGenerator(cfg.profile, cfg.ref_lambdas_per_s).initial_state(X1_0)
        self.k = 0
        self.dt_s = dt_s
        self.segs, self.lam = reference_arrays(cfg)
        self.seg_starts = self.segs[:, 0].copy()
        self._rows = _piece(_reference_rows)
        self._rows(self.r.copy(), 0, self.dt_s, self.segs, self.seg_starts, self.lam, np.empty((1, self.N_COLUMNS)))

    def next_rows(self, n):
        """The next ``n`` rows (from the current step on), shape (n, 17)."""
        out = np.empty((n, self.N_COLUMNS))
        self._rows(self.r, self.k, self.dt_s, self.segs, self.seg_starts, self.lam, out)
        self.k += n
        return out


class FastOuterController:
    """:class:`~f18_outer_ctrl.core.smc.OuterController` with the law compiled (the same OuterOutput)."""

    def __init__(self, nominal, gains):
        from f18_outer_ctrl.core.smc import OuterController

        self.ref_impl = OuterController(nominal, gains)  # validation and the design model's documentation
        self.gains = gains
        self.dprm = self.ref_impl.model.prm
        self.og = (gains.k_v0, gains.k_v1, gains.k_v2, gains.k_b0, gains.K1, gains.K2)
        self.eps = tuple(float(e) for e in gains.eps)
        self._law = _piece(_outer)
        x0 = Plant(nominal).trim_state()
        self._law(x0, np.zeros((4, 3)), np.zeros(4), np.zeros(3), True, self.dprm, self.og, self.eps)

    def law(self, x, ref, integrals, accel_ned=None):
        R = np.array([ref.X1r, ref.X1r_d, ref.X1r_dd, ref.X1r_ddd], dtype=float)
        use = accel_ned is not None
        a = np.asarray(accel_ned, dtype=float) if use else np.zeros(3)
        x = np.asarray(x, dtype=float)
        cond, u_c, s1, integrand = self._law(x, R, np.asarray(integrals, dtype=float), a, use, self.dprm, self.og,
                                             self.eps)
        if not cond < MAX_CONDITION_B_S:
            raise SingularInputMatrixError(f"B_s condition number {cond:.3g} >= {MAX_CONDITION_B_S:g} at "
                                           f"gamma = {math.degrees(x[5]):.2f} deg, alpha = {x[7]:.4f} rad "
                                           "(condition (14) of the paper)")
        return OuterOutput(u_c, s1, integrand, float(cond))


def inner_constants(nominal, gains, limits, delta_e_trim_rad, dt_inner_s):
    """The inner loop's constants as the compiled functions take them (the kernel and FastInnerStepper)."""
    from f18_inner_ctrl.core.inner import InnerController

    ctrl = InnerController(nominal, gains)  # validates B_omega*; its inverse is used as is
    lo, hi, step = limits.bounds(delta_e_trim_rad, dt_inner_s)
    return {"ig": (gains.p1, gains.p2, gains.eps), "l_gain": tuple(float(v) for v in gains.l),
            "mu": tuple(float(v) for v in gains.mu), "B0_inv": ctrl._B0_inv, "V0_inner": float(nominal.V0_ft_s),
            "c_inner": ctrl._plant_nom.coefficients, "f_omega_nominal": bool(gains.f_omega_nominal),
            "foh": gains.omega_v_dot_source == "foh", "tau": float(gains.tau_s),
            "alpha_filter": 1.0 - math.exp(-dt_inner_s / gains.tau_s), "lim_on": bool(limits.enabled),
            "anti_windup": bool(limits.anti_windup), "lim_lo": lo, "lim_hi": hi, "lim_step": step,
            "lag_alpha": 1.0 - math.exp(-dt_inner_s / limits.lag_s) if limits.lag_s > 0.0 else 0.0}


class FastInnerStepper:
    """:class:`~f18_inner_ctrl.core.stepper.InnerStepper` with its whole update compiled (:func:`_inner_update`,
    the kernel's own inner step): the same commands, one compiled call per inner period."""

    class Output:
        __slots__ = ("delta_rad",)

        def __init__(self, delta_rad):
            self.delta_rad = delta_rad

    def __init__(self, nominal, gains, dt_inner_s, dt_outer_s, limits, delta_e_trim_rad):
        k = inner_constants(nominal, gains, limits, delta_e_trim_rad, dt_inner_s)
        self.dt_outer_s = dt_outer_s
        self.wv, self.wv_prev, self.slope = np.zeros(3), np.zeros(3), np.zeros(3)
        self.z_filt, self.xi, self.eta, self.delta_sent = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
        self.limited = np.zeros(3, dtype=np.bool_)
        self.t_outer_s = 0.0
        self._have_outer = False
        self.foh, self._tau, self._alpha = k["foh"], k["tau"], k["alpha_filter"]
        law = ("ig", "l_gain", "mu", "B0_inv", "V0_inner", "c_inner", "f_omega_nominal")
        actuator = ("lag_alpha", "lim_on", "anti_windup", "lim_lo", "lim_hi", "lim_step")
        self._consts = tuple(k[n] for n in law) + (dt_inner_s,) + tuple(k[n] for n in actuator)
        self._update = _piece(_inner_update_piece)
        self._call(Plant(nominal).trim_state(), 0.0, self.z_filt.copy(), self.xi.copy(), self.eta.copy(),
                   self.delta_sent.copy(), self.limited.copy())  # compile or load now

    def _call(self, x, t_s, z_filt, xi, eta, delta_sent, limited):
        return self._update(np.asarray(x, dtype=float), float(t_s), self.t_outer_s, self.foh, self.wv,
                            self.wv_prev, self.slope, z_filt, self._tau, self._alpha, xi, eta, delta_sent, limited,
                            *self._consts)

    def on_outer(self, omega_v, t_s):
        """InnerStepper.on_outer: a new outer sample omega_v(t_s)."""
        w = np.array(omega_v, dtype=float)
        self.wv_prev = self.wv.copy() if self._have_outer else w.copy()
        self.wv = w
        self.slope = (self.wv - self.wv_prev) / self.dt_outer_s
        self.t_outer_s = float(t_s)
        self._have_outer = True

    def update(self, x, t_s):
        return self.Output(self._call(x, t_s, self.z_filt, self.xi, self.eta, self.delta_sent, self.limited))


def _envelope_ok(x, delta, tdot, env):
    return _state_ok(x, env) and _command_ok(delta, tdot, env)


def _state_inside(x, env):
    return _state_ok(x, env)


class FastEnvelope:
    """check_state (+ check_command) as a compiled test (True: inside); the caller words a failure with the
    reference checks, which then raise."""

    def __init__(self, cfg):
        self.env = envelope_tuple(cfg)
        self._ok, self._state = _piece(_envelope_ok), _piece(_state_inside)
        x0 = np.zeros(13)
        self._ok(x0, np.zeros(3), 0.0, self.env)  # compile or load now, not in the first step
        self._state(x0, self.env)

    def __call__(self, x, delta, thrust_rate):
        return self._ok(x, np.asarray(delta, dtype=float), float(thrust_rate), self.env)

    def state_inside(self, x):
        return self._state(x, self.env)


def warm_up(cfg) -> float:
    """Compile (first run after an edit) or load every piece the graph's nodes use, in this process, so that the
    nodes started next only load the cache instead of compiling at once. Returns the seconds it took."""
    import time

    from f18_sim.core.eom import Plant as _Plant

    t0 = time.perf_counter()
    dt = 1.0 / cfg.rates.plant_hz
    fast_plant_stepper(_Plant(cfg.truth, cfg.plant_options), dt, cfg.accel_source).warm_step_row(envelope_tuple(cfg))
    FastReferenceBlocks(cfg, dt, [0.0, 0.0, -cfg.truth.H_ft])
    FastOuterController(cfg.nominal_outer, cfg.outer)
    r = cfg.rates
    FastInnerStepper(cfg.nominal_inner, cfg.inner, r.plant_steps_per_inner * dt, r.plant_steps_per_outer * dt,
                     cfg.surface_limits, cfg.truth.delta_e_trim_rad)
    FastEnvelope(cfg)
    return time.perf_counter() - t0
