"""The US 1976 atmosphere (f18_sim.core.atmosphere) against its published layer values and against a second
formulation (the hydrostatic equation integrated numerically); the truth plant's ISA option against the constant-
density plant with the density replaced."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from f18_sim.core import atmosphere as A
from f18_sim.core.eom import IZ, Plant, PlantOptions, density_ratio, rhs


def _geometric_ft(h_geopotential_m: float) -> float:
    return A.R_EARTH_M * h_geopotential_m / (A.R_EARTH_M - h_geopotential_m) / A.FT_M


@pytest.mark.parametrize("h_m, T_K, p_Pa", [(0.0, 288.15, 101325.0), (11000.0, 216.65, 22632.06),
                                             (20000.0, 216.65, 5474.889)])
def test_layer_values_of_the_us_1976_standard(h_m, T_K, p_Pa):
    """The base values of the US Standard Atmosphere 1976 layers (7 digits). Pressure to 3e-6 relative: the 1976
    gas constant is 8314.32 / 28.9644 = 287.0531 J/(kg K) (with it these formulas give 22632.064 and 5474.8887 Pa),
    ours is ISO 2533's 287.05287, which moves the pressure at 20 km by 2.1e-6 (at 11 km by 1e-6); the temperature is
    exact."""
    rho, a, T, p = A.isa(_geometric_ft(h_m))
    assert T == pytest.approx(T_K, rel=1e-9)
    assert p == pytest.approx(p_Pa, rel=3e-6)
    assert rho * A.KGM3_PER_SLUGFT3 == pytest.approx(p_Pa / (287.05287 * T_K), rel=3e-6)
    if h_m == 0.0:
        assert rho * A.KGM3_PER_SLUGFT3 == pytest.approx(1.225, rel=1e-4)
        assert a * A.FT_M == pytest.approx(340.294, rel=1e-6)


def test_density_against_the_hydrostatic_equation_integrated():
    """dp/dh = -rho g0 with rho = p / (R T(h)) (geopotential h, the lapse profile), integrated by an adaptive
    Runge-Kutta at 1e-12: the closed form agrees to 1e-9 relative from sea level to 65,000 ft."""
    def T_of(h):
        return A.T0_K - A.LAPSE_K_M * min(h, A.H_TROPOPAUSE_M)

    sol = solve_ivp(lambda h, p: [-p[0] * A.G0_M_S2 / (A.R_AIR_J_KG_K * T_of(h))], (0.0, 19800.0), [A.P0_PA],
                    rtol=1e-12, atol=1e-9, dense_output=True, max_step=100.0)
    for h_ft in (0.0, 10000.0, 25000.0, 30000.0, 36089.0, 45000.0, 65000.0):
        z = h_ft * A.FT_M
        h = A.R_EARTH_M * z / (A.R_EARTH_M + z)
        p = float(sol.sol(h)[0])
        rho, _, T, p_closed = A.isa(h_ft)
        assert p_closed == pytest.approx(p, rel=1e-9), h_ft
        assert rho * A.KGM3_PER_SLUGFT3 == pytest.approx(p / (A.R_AIR_J_KG_K * T_of(h)), rel=1e-9), h_ft


def test_the_isa_plant_is_the_constant_plant_with_the_local_density(fc1):
    """At trim altitude the ISA plant is the constant one bit for bit; 5,000 ft higher its force equations equal
    the constant plant's with rho replaced by rho(h) (scaled to the table's trim density), and its moments are the
    constant plant's times rho(h)/rho(H_trim) (Eq. 5's (V/V0)^2 is the dynamic-pressure ratio)."""
    isa_plant, const = Plant(fc1, PlantOptions(atmosphere="isa")), Plant(fc1)
    x = const.trim_state()
    x[9:12] = 0.0
    d = (0.02, -0.01, 0.03)
    assert rhs(x, *d, 10.0, isa_plant.coefficients) == rhs(x, *d, 10.0, const.coefficients)
    x[IZ] -= 5000.0
    sigma = A.isa_density(fc1.H_ft + 5000.0) / A.isa_density(fc1.H_ft)
    assert density_ratio(x, isa_plant.coefficients) == pytest.approx(sigma, rel=1e-15)
    assert 0.8 < sigma < 0.9
    thin = Plant(dataclasses.replace(fc1, rho_slug_ft3=fc1.rho_slug_ft3 * sigma))
    a, b = np.array(rhs(x, *d, 10.0, isa_plant.coefficients)), np.array(rhs(x, *d, 10.0, thin.coefficients))
    np.testing.assert_allclose(a[:6], b[:6], rtol=1e-12)  # positions, V, chi, gamma: the forces
    c = np.array(rhs(x, *d, 10.0, const.coefficients))
    np.testing.assert_allclose(a[9:12], sigma * c[9:12], rtol=1e-12)  # p, q, r derivatives at zero rates
    assert math.isfinite(a[3])
