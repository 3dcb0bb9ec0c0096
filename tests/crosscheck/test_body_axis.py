"""The wind-axis model (Eqs. 1-5, ERRATA E1) against an independent body-axis six-degree-of-freedom integration with
the same forces and moments: body velocities (u, v, w), a quaternion, NED position. Open-loop doublets on all three
surfaces plus a thrust ramp. Tolerance 1e-8 relative to each quantity's scale (both integrated at rtol 1e-12)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from f18_sim.core.eom import Plant


def frame(axis, t):
    c, s = math.cos(t), math.sin(t)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    if axis == "y":
        return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def C_bh(chi, gamma, mu, alpha, beta):
    return frame("y", alpha) @ frame("z", -beta) @ frame("x", mu) @ frame("y", gamma) @ frame("z", chi)


def dcm_from_quat(q):
    q0, q1, q2, q3 = q / np.linalg.norm(q)
    return np.array([  # C_bh: NED -> body coordinates
        [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2)],
        [2 * (q1 * q2 - q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 + q0 * q1)],
        [2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3]])


def quat_from_dcm(C):
    q0 = 0.5 * math.sqrt(1 + C[0, 0] + C[1, 1] + C[2, 2])
    return np.array([q0, (C[1, 2] - C[2, 1]) / (4 * q0), (C[2, 0] - C[0, 2]) / (4 * q0),
                     (C[0, 1] - C[1, 0]) / (4 * q0)])


def body_rhs(plant, delta, tdot):
    P = plant.params

    def f(t, s):
        (u, v, w), quat, (p, q, r), T = s[3:6], s[6:10], s[10:13], s[13]  # s[0:3]: NED position
        V = math.sqrt(u * u + v * v + w * w)
        alpha, beta = math.atan2(w, u), math.asin(v / V)
        L, D, Q = plant.forces_lbf(V, alpha, beta, *delta)
        Cbh = dcm_from_quat(quat)
        Cbw = frame("y", alpha) @ frame("z", -beta)
        F = Cbw @ np.array([-D, -Q, -L]) + np.array([T, 0.0, 0.0]) + Cbh @ np.array([0, 0, P.mass_slug * P.g0_ft_s2])
        m = P.mass_slug
        acc = F / m + np.array([r * v - q * w, p * w - r * u, q * u - p * v])
        # Eq. (5), typed again from the paper (m_alphadot = 0 for this parameter set)
        k2 = (V / P.V0_ft_s) ** 2
        dal = alpha - P.alpha0_rad
        da, dr, de = delta
        pd = k2 * (P.l_beta * beta + P.l_q * q + P.l_r * r + (P.l_betaalpha * beta + P.l_ralpha * r) * dal
                   + P.l_p * p + P.l_delta_a * da + P.l_delta_r * dr) - P.i1 * q * r
        qd = k2 * (P.m_alpha * dal + P.m_q * q + P.m_V * (V - P.V0_ft_s) + P.m_delta_e * de) + P.i2 * p * r
        rd = k2 * (P.n_beta * beta + P.n_r * r + P.n_p * p + P.n_palpha * p * dal + P.n_q * q
                   + P.n_delta_a * da + P.n_delta_r * dr) - P.i3 * p * q
        q0, q1, q2, q3 = quat
        qdot = 0.5 * np.array([-p * q1 - q * q2 - r * q3, p * q0 + r * q2 - q * q3,
                               q * q0 - r * q1 + p * q3, r * q0 + q * q1 - p * q2])
        return np.concatenate([Cbh.T @ np.array([u, v, w]), acc, qdot, [pd, qd, rd, tdot]])
    return f


# (t_start, t_end, (da, dr, de) rad, thrust rate lbf/s): doublets on each surface, then a thrust ramp
SCHEDULE = [(0.0, 0.5, (0.02, 0.0, 0.0), 0.0), (0.5, 1.0, (-0.02, 0.01, 0.0), 0.0),
            (1.0, 1.5, (0.0, -0.01, -0.01), 0.0), (1.5, 2.0, (0.0, 0.0, 0.01), 500.0), (2.0, 3.0, (0.0, 0.0, 0.0), 0.0)]


@pytest.mark.parametrize("surface_forces", [True, False])
def test_wind_axis_model_equals_body_axis_6dof(params, surface_forces):
    from f18_sim.core.eom import PlantOptions

    plant = Plant(params, PlantOptions(surface_forces=surface_forces))
    xw = plant.trim_state()
    V, chi, gam, mu, al, be = xw[3], xw[4], xw[5], xw[6], xw[7], xw[8]
    xb = np.concatenate([xw[0:3], [V * math.cos(al) * math.cos(be), V * math.sin(be), V * math.sin(al) * math.cos(be)],
                         quat_from_dcm(C_bh(chi, gam, mu, al, be)), xw[9:12], [xw[12]]])
    tol = dict(method="DOP853", rtol=1e-12, atol=1e-12)
    for t0, t1, delta, tdot in SCHEDULE:
        xw = solve_ivp(lambda t, x: plant.derivative(x, delta, tdot), (t0, t1), xw, **tol).y[:, -1]
        xb = solve_ivp(body_rhs(plant, delta, tdot), (t0, t1), xb, **tol).y[:, -1]
    u, v, w = xb[3:6]
    Cbh = dcm_from_quat(xb[6:10])
    Vb = math.sqrt(u * u + v * v + w * w)
    alpha, beta = math.atan2(w, u), math.asin(v / Vb)
    vel_ned = Cbh.T @ xb[3:6]
    chi_b, gam_b = math.atan2(vel_ned[1], vel_ned[0]), -math.asin(vel_ned[2] / Vb)
    Cwh = (frame("y", alpha) @ frame("z", -beta)).T @ Cbh
    mu_b = math.atan2(Cwh[1, 2], Cwh[2, 2])
    from_body = np.concatenate([xb[0:3], [Vb, chi_b, gam_b, mu_b, alpha, beta], xb[10:14]])
    scale = np.array([1e4, 1e3, 1e4, 1e3] + [1.0] * 8 + [1e4])
    assert np.max(np.abs(from_body - xw) / scale) < 1e-8
    assert abs(xw[8]) > 1e-4 and abs(xw[6]) > 1e-3  # the doublets excited the lateral motion
