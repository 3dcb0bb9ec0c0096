"""The US Standard Atmosphere 1976 below 20 km (troposphere and the isothermal lower stratosphere), as one plain
function that the parameter derivation, the truth plant and the compiled engine all call.

Altitude is geometric, converted to geopotential with the US 1976 earth radius. The gas constant is ISO 2533's
(287.05287 J/(kg K)); the 1976 tables' 287.0531 differs by 1e-6 in pressure at 11 km, 2e-6 at 20 km. Above 20 km
the isothermal layer is extended (the envelope keeps the aircraft far below it); below sea level the troposphere's
lapse is extended.
"""

from __future__ import annotations

import math

FT_M = 0.3048
KGM3_PER_SLUGFT3 = 515.378818
R_AIR_J_KG_K, GAMMA_AIR, G0_M_S2, R_EARTH_M = 287.05287, 1.4, 9.80665, 6356766.0
T0_K, P0_PA, LAPSE_K_M, H_TROPOPAUSE_M = 288.15, 101325.0, 0.0065, 11000.0


def isa(h_ft: float) -> tuple[float, float, float, float]:
    """(density [slug/ft^3], speed of sound [ft/s], temperature [K], pressure [Pa]) at geometric altitude ``h_ft``."""
    z_m = h_ft * FT_M
    h_m = R_EARTH_M * z_m / (R_EARTH_M + z_m)  # geopotential altitude
    if h_m <= H_TROPOPAUSE_M:
        T = T0_K - LAPSE_K_M * h_m
        p = P0_PA * math.pow(T / T0_K, G0_M_S2 / (LAPSE_K_M * R_AIR_J_KG_K))
    else:
        T = T0_K - LAPSE_K_M * H_TROPOPAUSE_M
        p11 = P0_PA * math.pow(T / T0_K, G0_M_S2 / (LAPSE_K_M * R_AIR_J_KG_K))
        p = p11 * math.exp(-G0_M_S2 * (h_m - H_TROPOPAUSE_M) / (R_AIR_J_KG_K * T))
    rho = p / (R_AIR_J_KG_K * T)
    return rho / KGM3_PER_SLUGFT3, math.sqrt(GAMMA_AIR * R_AIR_J_KG_K * T) / FT_M, T, p


def isa_density(h_ft: float) -> float:
    """ISA density [slug/ft^3] at geometric altitude ``h_ft``."""
    return isa(h_ft)[0]
