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

from f18_sim.core.atmosphere import isa_density
from f18_sim.core.config import Key
from f18_sim.core.engine import ENGINE_COEFFICIENTS, EngineOptions, engine_constants, engine_thrust_rate
from f18_sim.core.errors import ParameterError, out_of_range
from f18_sim.core.params import F18Params
from f18_sim.core.turbulence import SEVERITIES, TURBULENCE, TURBULENCE_COEFFICIENTS, turbulence_constants

N_STATES = 13
IX, IY, IZ, IV, ICHI, IGAMMA, IMU, IALPHA, IBETA, IP, IQ, IR, IT = range(N_STATES)
STATE_NAMES = ("x_ft", "y_ft", "z_ft", "V_ft_s", "chi_rad", "gamma_rad", "mu_rad", "alpha_rad", "beta_rad",
               "p_rad_s", "q_rad_s", "r_rad_s", "T_lbf")

FloatArray = NDArray[np.float64]

#: The initial state's offsets from the trim (scenario section ``initial``), one per state in state order, declared
#: once; angles and rates in degrees here, in radians in the state.
OFFSET_KEYS = (
    Key("dx_ft", "number", 0.0, "north position at t = 0 from the trim point", "ft", lo=-20000.0, hi=20000.0,
        lo_open=False),
    Key("dy_ft", "number", 0.0, "east position at t = 0 from the trim point", "ft", lo=-20000.0, hi=20000.0,
        lo_open=False),
    Key("dz_ft", "number", 0.0, "down position at t = 0 from the trim point (NED: positive is lower)", "ft",
        lo=-20000.0, hi=20000.0, lo_open=False),
    Key("dV_ft_s", "number", 0.0, "airspeed at t = 0 minus V0", "ft/s", lo=-300.0, hi=300.0, lo_open=False),
    Key("dchi_deg", "number", 0.0, "heading at t = 0 (trim: 0)", "deg", lo=-180.0, hi=180.0, lo_open=False),
    Key("dgamma_deg", "number", 0.0, "flight-path angle at t = 0 (trim: 0)", "deg", lo=-45.0, hi=45.0,
        lo_open=False),
    Key("dmu_deg", "number", 0.0, "bank angle at t = 0 (trim: 0)", "deg", lo=-90.0, hi=90.0, lo_open=False),
    Key("dalpha_deg", "number", 0.0, "angle of attack at t = 0 minus alpha0", "deg", lo=-15.0, hi=15.0,
        lo_open=False),
    Key("dbeta_deg", "number", 0.0, "sideslip at t = 0 (trim: 0)", "deg", lo=-15.0, hi=15.0, lo_open=False),
    Key("dp_deg_s", "number", 0.0, "roll rate at t = 0 (trim: 0)", "deg/s", lo=-90.0, hi=90.0, lo_open=False),
    Key("dq_deg_s", "number", 0.0, "pitch rate at t = 0 (trim: 0)", "deg/s", lo=-90.0, hi=90.0, lo_open=False),
    Key("dr_deg_s", "number", 0.0, "yaw rate at t = 0 (trim: 0)", "deg/s", lo=-90.0, hi=90.0, lo_open=False),
    Key("dT_lbf", "number", 0.0, "thrust at t = 0 minus the trim thrust", "lbf", lo=-20000.0, hi=20000.0,
        lo_open=False),
)
REFERENCE_STARTS = ("trim", "aircraft")
INITIAL_KEYS = OFFSET_KEYS + (
    Key("reference", "choice", "trim", "where the reference starts: trim (the planned start, the trim point at V0, "
        "heading 0, level: an offset is an initial tracking error the loops must remove) or aircraft (engaged on "
        "the aircraft's position, V, chi and gamma at t = 0 as it measures them; its filters then bring them to "
        "the commands)", choices=REFERENCE_STARTS),)
#: per state, the factor from the key's unit to the state's
OFFSET_TO_STATE = tuple(math.pi / 180.0 if k.unit.startswith("deg") else 1.0 for k in OFFSET_KEYS)


def initial_offset(values: dict[str, float]) -> tuple[float, ...]:
    """The offsets of section ``initial`` (key -> value in the key's unit) as a state offset, shape (13,), in
    the state's units."""
    return tuple(float(values.get(k.name, 0.0)) * f for k, f in zip(OFFSET_KEYS, OFFSET_TO_STATE))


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


ATMOSPHERES = ("constant", "isa")


@dataclass(frozen=True)
class PlantOptions:
    """Which control-surface forces the simulated plant includes (the design model includes none), and its air:
    ``constant`` (the paper: the trim density everywhere) or ``isa`` (US 1976 density at the aircraft's altitude,
    scaling the forces and the moments of Eqs. 3, 5 by rho(h) / rho(H_trim)), and its engines
    (:mod:`f18_sim.core.engine`; the paper's free thrust by default)."""

    surface_forces: bool = True  # C_Ldelta_e, C_Qdelta_r of Eq. (3): neglected in design, restored in simulation
    extra_surface_forces: bool = False  # C_Ddelta_e, C_Qdelta_a: in the public model, not in the paper's Eq. (3)
    atmosphere: str = "constant"
    engine: EngineOptions = EngineOptions()
    turbulence: str = TURBULENCE["severity"].default  # Dryden severity (f18_sim.core.turbulence)
    turbulence_seed: int = TURBULENCE["seed"].default


#: Order of the coefficient tuple the scalar functions below take (:func:`plant_coefficients` builds it). The
#: control-surface force terms are already multiplied by the PlantOptions switches.
PLANT_COEFFICIENTS = ("half_rho_S", "mass_slug", "g0_ft_s2", "V0_ft_s", "alpha0_rad", "cos_theta0",
                      "C_L0", "C_Lalpha", "C_LV", "C_Ldelta_e", "C_D0", "C_Dalpha", "C_DV", "C_Ddelta_e",
                      "C_Q0", "C_Qbeta", "C_QV", "C_Qdelta_r", "C_Qdelta_a",
                      "l_beta", "l_q", "l_r", "l_betaalpha", "l_ralpha", "l_p", "l_delta_a", "l_delta_r", "i1",
                      "m_alpha", "m_q", "m_V", "m_alphadot", "m_delta_e", "i2",
                      "n_beta", "n_r", "n_p", "n_palpha", "n_q", "n_delta_a", "n_delta_r", "i3",
                      "isa_on", "H_trim_ft", "rho_isa_trim_slug_ft3") + ENGINE_COEFFICIENTS + TURBULENCE_COEFFICIENTS
_FLIGHT, _FORCE, _MOMENT = slice(0, 6), slice(6, 19), slice(19, 42)  # the three groups of PLANT_COEFFICIENTS
_ENGINE_ON = 45  # engine_on, the first of the engine's constants (f18_sim.core.engine)
_ENGINE = slice(_ENGINE_ON, _ENGINE_ON + len(ENGINE_COEFFICIENTS))
_TURBULENCE = slice(_ENGINE.stop, _ENGINE.stop + len(TURBULENCE_COEFFICIENTS))  # (f18_sim.core.turbulence)


# The right-hand side is written as plain functions of scalars and a coefficient tuple, so that one source serves
# the readable engine (interpreted) and the compiled one (f18_sil.core.compiled compiles these same functions).

def density_ratio(x, c: tuple) -> float:  # type: ignore[no-untyped-def]
    """rho(h) / rho(H_trim) at the state's altitude h = -z with the ISA atmosphere; exactly 1 with the constant one."""
    if c[42] == 0.0:
        return 1.0
    return isa_density(-x[IZ]) / c[44]


def forces(V: float, alpha: float, beta: float, da: float, dr: float, de: float, c: tuple, sigma: float) -> tuple:
    """Lift, drag and side force Q (= -Y_wind, ERRATA E4) of Eq. (3) [lbf]; ``sigma`` is the density ratio
    (:func:`density_ratio`)."""
    half_rho_S, mass_slug, g0_ft_s2, V0_ft_s, alpha0_rad, cos_theta0 = c[_FLIGHT]
    (C_L0, C_Lalpha, C_LV, C_Ldelta_e, C_D0, C_Dalpha, C_DV, C_Ddelta_e, C_Q0, C_Qbeta, C_QV, C_Qdelta_r,
     C_Qdelta_a) = c[_FORCE]
    qS = half_rho_S * sigma * V * V
    dal, dV = alpha - alpha0_rad, V - V0_ft_s
    L = qS * (C_L0 + C_Lalpha * dal + C_LV * dV + C_Ldelta_e * de)
    D = qS * (C_D0 + C_Dalpha * dal + C_DV * dV + C_Ddelta_e * de)
    Q = qS * (C_Q0 + C_Qbeta * beta + C_QV * dV + C_Qdelta_r * dr + C_Qdelta_a * da)  # ERRATA E4: C_QV, not C_Qr
    return L, D, Q


def rates_rhs(x, da: float, dr: float, de: float, c: tuple) -> tuple:
    """(p_dot, q_dot, r_dot) = f_omega + B_omega delta of Eq. (5), with ERRATA E2, E3."""
    return air_rates_rhs(x, x[IV], x[IALPHA], x[IBETA], da, dr, de, c)


def air_rates_rhs(x, V: float, alpha: float, beta: float, da: float, dr: float, de: float, c: tuple) -> tuple:  # type: ignore[no-untyped-def]
    """:func:`rates_rhs` with the moments at the air-relative speed and angles ``V``, ``alpha``, ``beta`` (the
    attitude from the state's own)."""
    half_rho_S, mass_slug, g0_ft_s2, V0_ft_s, alpha0_rad, cos_theta0 = c[_FLIGHT]
    (l_beta, l_q, l_r, l_betaalpha, l_ralpha, l_p, l_delta_a, l_delta_r, i1, m_alpha, m_q, m_V, m_alphadot, m_delta_e,
     i2, n_beta, n_r, n_p, n_palpha, n_q, n_delta_a, n_delta_r, i3) = c[_MOMENT]
    gamma, chi, mu = x[IGAMMA], x[ICHI], x[IMU]
    p, q, r = x[IP], x[IQ], x[IR]
    vr = V / V0_ft_s
    # the dynamic-pressure ratio; a product, not ** 2: libm pow(x, 2) differs from x*x in the last bit
    k2 = density_ratio(x, c) * vr * vr
    dal, dV = alpha - alpha0_rad, V - V0_ft_s
    theta, phi = euler_angles(chi, gamma, mu, x[IALPHA], x[IBETA])
    pd = k2 * (l_beta * beta + l_q * q + l_r * r + (l_betaalpha * beta + l_ralpha * r) * dal
               + l_p * p + l_delta_a * da + l_delta_r * dr) - i1 * q * r
    # ERRATA E2: the "-m_alpha p beta" and "m_alpha (g/V)(...)" terms are m_alphadot terms
    qd = k2 * (m_alpha * dal + m_q * q + m_V * dV
               + m_alphadot * (-p * beta + (g0_ft_s2 / V) * (math.cos(theta) * math.cos(phi) - cos_theta0))
               + m_delta_e * de) + i2 * p * r
    rd = k2 * (n_beta * beta + n_r * r + n_p * p + n_palpha * p * dal + n_q * q
               + n_delta_a * da + n_delta_r * dr) - i3 * p * q
    return pd, qd, rd


def rhs(x, da: float, dr: float, de: float, thrust_rate: float, c: tuple) -> tuple:
    """The state derivative of Eqs. (1)-(5) plus T' = thrust_rate (within the engine's bounds when it has one,
    :func:`~f18_sim.core.engine.engine_thrust_rate`), as a 13-tuple, in still air."""
    return gust_rhs(x, da, dr, de, thrust_rate, 0.0, 0.0, 0.0, c)


def gust_rhs(x, da: float, dr: float, de: float, thrust_rate: float, ug: float, vg: float, wg: float,  # type: ignore[no-untyped-def]
             c: tuple) -> tuple:
    """:func:`rhs` in a gust (u_g, v_g, w_g) [ft/s] along the wind axes (forward, right, down): the forces and
    moments at the air-relative V - u_g, alpha - w_g / V, beta - v_g / V (f18_sim.core.turbulence)."""
    V, chi, gamma, mu, alpha, beta = x[IV], x[ICHI], x[IGAMMA], x[IMU], x[IALPHA], x[IBETA]
    p, q, r, T = x[IP], x[IQ], x[IR], x[IT]
    m, g = c[1], c[2]
    Va, aa, ba = air_relative(V, alpha, beta, ug, vg, wg)
    L, D, Q = forces(Va, aa, ba, da, dr, de, c, density_ratio(x, c))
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
    pd, qd, rd = air_rates_rhs(x, Va, aa, ba, da, dr, de, c)
    Td = thrust_derivative(-x[IZ], V, T, thrust_rate, c[_ENGINE])
    return (xd, yd, zd, Vd, chid, gamd, mud, alphad, betad, pd, qd, rd, Td)


# gust_rhs assigns each of its names once: compiled code inlines it into its callers (f18_sil.core.kernels.INLINED),
# and numba's inliner loses track of a name assigned on two paths. The branches are in these two.

def air_relative(V: float, alpha: float, beta: float, ug: float, vg: float, wg: float) -> tuple:
    """(V, alpha, beta) relative to the air moving at the gust (u_g, v_g, w_g) along the wind axes; exactly
    (V, alpha, beta) in still air."""
    if ug != 0.0 or vg != 0.0 or wg != 0.0:
        return V - ug, alpha - wg / V, beta - vg / V
    return V, alpha, beta


def thrust_derivative(h_ft: float, V: float, T: float, thrust_rate: float, ce: tuple) -> float:
    """T': the commanded rate itself (the paper's free thrust), or within the engine's bounds when the engine
    constants ``ce`` (:func:`engine_of`) have one."""
    if ce[0] != 0.0:  # engine_on
        return engine_thrust_rate(h_ft, V, T, thrust_rate, ce)
    return thrust_rate


class Plant:
    """Eqs. (1)-(5) for one parameter set; the coefficient tuple is built once, here."""

    def __init__(self, params: F18Params, options: PlantOptions = PlantOptions()) -> None:
        self.params = params
        self.options = options
        self.coefficients = plant_coefficients(params, options)

    def forces_lbf(self, V: float, alpha: float, beta: float, da: float, dr: float, de: float
                   ) -> tuple[float, float, float]:
        """Lift, drag and side force Q (= -Y_wind, ERRATA E4) of Eq. (3), at the trim density."""
        return forces(V, alpha, beta, da, dr, de, self.coefficients, 1.0)

    def rates_derivative(self, x: FloatArray | list[float], da: float, dr: float, de: float
                         ) -> tuple[float, float, float]:
        """(p_dot, q_dot, r_dot) = f_omega + B_omega delta of Eq. (5), with ERRATA E2, E3."""
        return rates_rhs(x, da, dr, de, self.coefficients)

    def derivative_list(self, x: FloatArray | list[float], da: float, dr: float, de: float, thrust_rate: float
                        ) -> tuple:
        """State derivative as a 13-tuple (no array allocation)."""
        return rhs(x, da, dr, de, thrust_rate, self.coefficients)

    def derivative(self, x: FloatArray, delta_rad: FloatArray | tuple[float, float, float],
                   thrust_rate_lbf_s: float) -> FloatArray:
        """State derivative, shape (13,)."""
        da, dr, de = delta_rad
        return np.array(rhs(x, da, dr, de, thrust_rate_lbf_s, self.coefficients))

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

    def initial_state(self, offset: tuple[float, ...] | None = None) -> FloatArray:
        """The state at t = 0: the trim plus ``offset`` (shape (13,), the state's units; None: the trim)."""
        x = self.trim_state()
        if offset is not None and any(offset):
            if len(offset) != N_STATES:
                raise ParameterError(out_of_range("initial", f"{len(offset)} offsets", f"{N_STATES}, one per state"))
            x = x + np.asarray(offset, dtype=float)
        return x


def plant_coefficients(params: F18Params, options: PlantOptions = PlantOptions()) -> tuple:
    """The coefficient tuple (order :data:`PLANT_COEFFICIENTS`) of ``params`` with the ``options`` switches."""
    p = params
    sf = 1.0 if options.surface_forces else 0.0
    xf = 1.0 if options.extra_surface_forces else 0.0
    if options.atmosphere not in ATMOSPHERES:
        raise ParameterError(out_of_range("params.atmosphere", options.atmosphere, f"one of {list(ATMOSPHERES)}"))
    isa_on = options.atmosphere == "isa"
    derived = {"half_rho_S": 0.5 * p.rho_slug_ft3 * p.S_ft2, "cos_theta0": math.cos(p.theta0_rad),
               "isa_on": 1.0 if isa_on else 0.0, "H_trim_ft": p.H_ft,
               "rho_isa_trim_slug_ft3": isa_density(p.H_ft) if isa_on else 0.0,
               "C_Ldelta_e": sf * p.C_Ldelta_e, "C_Qdelta_r": sf * p.C_Qdelta_r,
               "C_Ddelta_e": xf * p.C_Ddelta_e, "C_Qdelta_a": xf * p.C_Qdelta_a}
    derived.update(zip(ENGINE_COEFFICIENTS, engine_constants(options.engine, isa_on, p.H_ft)))
    if options.turbulence not in SEVERITIES:
        raise ParameterError(out_of_range("turbulence.severity", options.turbulence, f"one of {list(SEVERITIES)}"))
    derived.update(zip(TURBULENCE_COEFFICIENTS, turbulence_constants(options.turbulence)))
    return tuple(float(derived[n]) if n in derived else float(getattr(p, n)) for n in PLANT_COEFFICIENTS)


def engine_of(c: tuple) -> tuple:
    """The engine's constants (:mod:`f18_sim.core.engine`) in the coefficient tuple ``c``."""
    return c[_ENGINE]


def turbulence_of(c: tuple) -> tuple:
    """The turbulence's constants (:mod:`f18_sim.core.turbulence`) in the coefficient tuple ``c``."""
    return c[_TURBULENCE]


def velocity_jacobian_times(x: FloatArray | list[float], Vd: float, chid: float, gamd: float) -> FloatArray:
    """d/dt of Eq. (1): J1(X2) X2_dot."""
    V, chi, gamma = x[IV], x[ICHI], x[IGAMMA]
    sc, cc, sg, cg = math.sin(chi), math.cos(chi), math.sin(gamma), math.cos(gamma)
    out = np.empty(3)  # filled element by element: compiled, a list literal would cost two allocations
    out[0] = Vd * cc * cg - V * sc * cg * chid - V * cc * sg * gamd
    out[1] = Vd * sc * cg + V * cc * cg * chid - V * sc * sg * gamd
    out[2] = -Vd * sg - V * cg * gamd
    return out
