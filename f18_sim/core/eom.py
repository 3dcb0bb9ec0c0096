"""The paper's F/A-18 model, Eqs. (1)-(5), with thrust as a 13th state (ERRATA E1-E4 applied).

State vector (shape (13,)), NED position, wind-axis velocity and attitude, FRD body rates:
``x = (x_ft, y_ft, z_ft, V_ft_s, chi_rad, gamma_rad, mu_rad, alpha_rad, beta_rad, p_rad_s, q_rad_s, r_rad_s,
T_lbf)``. Inputs: ``delta_rad = (delta_a, delta_r, delta_e)`` (perturbations from trim) and ``thrust_rate_lbf_s``.

Scalar ``math`` is used rather than numpy on purpose: on 13-element states numpy's per-call overhead dominates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from f18_sim.core.params import F18Params

N_STATES = 13
IX, IY, IZ, IV, ICHI, IGAMMA, IMU, IALPHA, IBETA, IP, IQ, IR, IT = range(N_STATES)
STATE_NAMES = ("x_ft", "y_ft", "z_ft", "V_ft_s", "chi_rad", "gamma_rad", "mu_rad", "alpha_rad", "beta_rad",
               "p_rad_s", "q_rad_s", "r_rad_s", "T_lbf")

FloatArray = NDArray[np.float64]


def euler_angles(chi: float, gamma: float, mu: float, alpha: float, beta: float) -> tuple[float, float]:
    """Pitch and roll angles (theta, phi) [rad] of the body frame, from C_bh = R_y(alpha) R_z(-beta) C_wh(chi, gamma,
    mu), the third column of which is worked out by hand here (theta = -asin C13, phi = atan2(C23, C33))."""
    sa, ca, sb, cb = math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta)
    sg, cg, sm, cm = math.sin(gamma), math.cos(gamma), math.sin(mu), math.cos(mu)
    u0 = -cb * sg - sb * sm * cg
    u1 = -sb * sg + cb * sm * cg
    u2 = cm * cg
    c13 = ca * u0 - sa * u2
    c33 = sa * u0 + ca * u2
    return -math.asin(max(-1.0, min(1.0, c13))), math.atan2(u1, c33)


def body_yaw(chi: float, gamma: float, mu: float, alpha: float, beta: float) -> float:
    """Yaw angle psi [rad]: the heading of the body x axis, the first row of C_bh (see :func:`euler_angles`)."""
    sa, ca, sb, cb = math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta)
    sg, cg, sm, cm = math.sin(gamma), math.cos(gamma), math.sin(mu), math.cos(mu)
    sc, cc = math.sin(chi), math.cos(chi)
    # rows of C_wh = R_x(mu) R_y(gamma) R_z(chi)
    w0 = (cg * cc, cg * sc)
    w1 = (sm * sg * cc - cm * sc, sm * sg * sc + cm * cc)
    w2 = (cm * sg * cc + sm * sc, cm * sg * sc - sm * cc)
    # body x row = cos(alpha) (cos(beta) w0 - sin(beta) w1) - sin(alpha) w2
    bx = [ca * (cb * w0[i] - sb * w1[i]) - sa * w2[i] for i in range(2)]
    return math.atan2(bx[1], bx[0])


@dataclass(frozen=True)
class PlantOptions:
    """Which control-surface forces the simulated plant includes (the design model includes none)."""

    surface_forces: bool = True  # C_Ldelta_e, C_Qdelta_r of Eq. (3): neglected in design, restored in simulation
    extra_surface_forces: bool = False  # C_Ddelta_e, C_Qdelta_a: in the public model, not in the paper's Eq. (3)


class Plant:
    """Right-hand side of Eqs. (1)-(5) for one parameter set; the parameters are unpacked once, here."""

    def __init__(self, params: F18Params, options: PlantOptions = PlantOptions()) -> None:
        self.params = params
        self.options = options
        p = params
        self._qS_over_V2 = 0.5 * p.rho_slug_ft3 * p.S_ft2
        self._m, self._g, self._V0, self._a0 = p.mass_slug, p.g0_ft_s2, p.V0_ft_s, p.alpha0_rad
        self._cos_theta0 = math.cos(p.theta0_rad)
        sf = 1.0 if options.surface_forces else 0.0
        xf = 1.0 if options.extra_surface_forces else 0.0
        self._CL = (p.C_L0, p.C_Lalpha, p.C_LV, sf * p.C_Ldelta_e)
        self._CD = (p.C_D0, p.C_Dalpha, p.C_DV, xf * p.C_Ddelta_e)
        self._CQ = (p.C_Q0, p.C_Qbeta, p.C_QV, sf * p.C_Qdelta_r, xf * p.C_Qdelta_a)

    # -- Eq. (3) ----------------------------------------------------------------------------------------------------
    def forces_lbf(self, V: float, alpha: float, beta: float, da: float, dr: float, de: float
                   ) -> tuple[float, float, float]:
        """Lift, drag and side force Q (= -Y_wind, ERRATA E4) of Eq. (3)."""
        qS = self._qS_over_V2 * V * V
        dal, dV = alpha - self._a0, V - self._V0
        cl0, cla, clv, clde = self._CL
        cd0, cda, cdv, cdde = self._CD
        cq0, cqb, cqv, cqdr, cqda = self._CQ
        L = qS * (cl0 + cla * dal + clv * dV + clde * de)
        D = qS * (cd0 + cda * dal + cdv * dV + cdde * de)
        Q = qS * (cq0 + cqb * beta + cqv * dV + cqdr * dr + cqda * da)  # ERRATA E4: C_QV, not C_Qr
        return L, D, Q

    # -- Eq. (5) ----------------------------------------------------------------------------------------------------
    def rates_derivative(self, x: FloatArray | list[float], da: float, dr: float, de: float
                         ) -> tuple[float, float, float]:
        """(p_dot, q_dot, r_dot) = f_omega + B_omega delta of Eq. (5), with ERRATA E2, E3."""
        p_ = self.params
        V, gamma, chi, mu, alpha, beta = x[IV], x[IGAMMA], x[ICHI], x[IMU], x[IALPHA], x[IBETA]
        p, q, r = x[IP], x[IQ], x[IR]
        k2 = (V / self._V0) ** 2
        dal, dV = alpha - self._a0, V - self._V0
        theta, phi = euler_angles(chi, gamma, mu, alpha, beta)
        pd = k2 * (p_.l_beta * beta + p_.l_q * q + p_.l_r * r + (p_.l_betaalpha * beta + p_.l_ralpha * r) * dal
                   + p_.l_p * p + p_.l_delta_a * da + p_.l_delta_r * dr) - p_.i1 * q * r
        # ERRATA E2: the "-m_alpha p beta" and "m_alpha (g/V)(...)" terms are m_alphadot terms
        qd = k2 * (p_.m_alpha * dal + p_.m_q * q + p_.m_V * dV
                   + p_.m_alphadot * (-p * beta + (self._g / V) * (math.cos(theta) * math.cos(phi)
                                                                   - self._cos_theta0))
                   + p_.m_delta_e * de) + p_.i2 * p * r
        rd = k2 * (p_.n_beta * beta + p_.n_r * r + p_.n_p * p + p_.n_palpha * p * dal + p_.n_q * q
                   + p_.n_delta_a * da + p_.n_delta_r * dr) - p_.i3 * p * q
        return pd, qd, rd

    # -- Eqs. (1), (2), (4) --------------------------------------------------------------------------------------------
    def derivative_list(self, x: FloatArray | list[float], da: float, dr: float, de: float, thrust_rate: float
                        ) -> list[float]:
        V, chi, gamma, mu, alpha, beta = x[IV], x[ICHI], x[IGAMMA], x[IMU], x[IALPHA], x[IBETA]
        p, q, r, T = x[IP], x[IQ], x[IR], x[IT]
        m, g = self._m, self._g
        L, D, Q = self.forces_lbf(V, alpha, beta, da, dr, de)
        sa, ca, sb, cb = math.sin(alpha), math.cos(alpha), math.sin(beta), math.cos(beta)
        sg, cg, sm, cm = math.sin(gamma), math.cos(gamma), math.sin(mu), math.cos(mu)
        sc, cc = math.sin(chi), math.cos(chi)
        tb = sb / cb
        # Eq. (1)
        xd, yd, zd = V * cc * cg, V * sc * cg, -V * sg
        # Eq. (2)
        Vd = -g * sg + (T * ca * cb - D) / m
        chid = (T * (sa * sm - ca * sb * cm) - Q * cm + L * sm) / (m * V * cg)
        gamd = -g * cg / V + (T * (ca * sb * sm + sa * cm) + Q * sm + L * cm) / (m * V)
        # Eq. (4) with ERRATA E1 (the printed B_X3 has its q and r columns swapped)
        pw = p * ca + r * sa  # stability-axis roll rate
        mud = pw / cb + chid * (sg + sm * cg * tb) + gamd * cm * tb
        alphad = q - pw * tb - chid * sm * cg / cb - gamd * cm / cb
        betad = p * sa - r * ca + chid * cg * cm - gamd * sm
        pd, qd, rd = self.rates_derivative(x, da, dr, de)
        return [xd, yd, zd, Vd, chid, gamd, mud, alphad, betad, pd, qd, rd, thrust_rate]

    def derivative(self, x: FloatArray, delta_rad: FloatArray | tuple[float, float, float],
                   thrust_rate_lbf_s: float) -> FloatArray:
        """State derivative, shape (13,)."""
        da, dr, de = delta_rad
        return np.array(self.derivative_list(x, da, dr, de, thrust_rate_lbf_s))

    def acceleration_ned(self, x: FloatArray, delta_rad: tuple[float, float, float]) -> FloatArray:
        """Inertial acceleration X1'' [ft/s^2] (what an INS reports), from Eqs. (1), (2)."""
        d = self.derivative_list(x, delta_rad[0], delta_rad[1], delta_rad[2], 0.0)
        return velocity_jacobian_times(x, d[IV], d[ICHI], d[IGAMMA])

    def trim_state(self, x0_ft: float = 0.0, y0_ft: float = 0.0) -> FloatArray:
        """The trim of the parameter set: level flight at V0, alpha0, z = -H, zero rates."""
        p = self.params
        x = np.zeros(N_STATES)
        x[IX], x[IY], x[IZ] = x0_ft, y0_ft, -p.H_ft
        x[IV], x[IALPHA], x[IT] = p.V0_ft_s, p.alpha0_rad, p.thrust_trim_lbf
        return x


def velocity_jacobian_times(x: FloatArray | list[float], Vd: float, chid: float, gamd: float) -> FloatArray:
    """d/dt of Eq. (1): J1(X2) X2_dot."""
    V, chi, gamma = x[IV], x[ICHI], x[IGAMMA]
    sc, cc, sg, cg = math.sin(chi), math.cos(chi), math.sin(gamma), math.cos(gamma)
    return np.array([Vd * cc * cg - V * sc * cg * chid - V * cc * sg * gamd,
                     Vd * sc * cg + V * cc * cg * chid - V * sc * sg * gamd,
                     -Vd * sg - V * cg * gamd])
