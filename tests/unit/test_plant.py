"""Plant: trim, attitude from the state, simple analytic motions."""

import math

import numpy as np
import pytest

from f18_sim.core.eom import Plant, body_yaw, euler_angles
from f18_sim.core.stepper import PlantStepper


def test_trim_derivatives_vanish(params):
    plant = Plant(params)
    d = plant.derivative(plant.trim_state(), (0.0, 0.0, 0.0), 0.0)
    assert np.max(np.abs(d[3:])) < 1e-9
    assert d[0] == pytest.approx(params.V0_ft_s, rel=1e-15)


def test_straight_flight_x_equals_V_t(fc1):
    """At gamma = chi = 0 in trim, x(t) = V0 t exactly (up to RK4 rounding): the plant's own step, 2 s at 1 kHz."""
    st = PlantStepper(Plant(fc1), 1e-3)
    for _ in range(2000):
        x = st.advance(np.zeros(3), 0.0)
    assert x[0] == pytest.approx(fc1.V0_ft_s * 2.0, rel=1e-9)
    assert abs(x[2] + fc1.H_ft) < 1e-6


def _rot(axis, t):
    c, s = math.cos(t), math.sin(t)
    return {"x": np.array([[1, 0, 0], [0, c, s], [0, -s, c]]), "y": np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]]),
            "z": np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])}[axis]


@pytest.mark.parametrize("seed", range(20))
def test_euler_angles_from_rotation_matrices(seed):
    rng = np.random.default_rng(seed)
    chi, gam, mu, al, be = rng.uniform(-1, 1, 5) * np.array([3.0, 1.2, 1.4, 0.4, 0.3])
    C = _rot("y", al) @ _rot("z", -be) @ _rot("x", mu) @ _rot("y", gam) @ _rot("z", chi)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-14)  # orthonormal
    theta, phi = euler_angles(chi, gam, mu, al, be)
    assert theta == pytest.approx(-math.asin(C[0, 2]), abs=1e-13)
    assert phi == pytest.approx(math.atan2(C[1, 2], C[2, 2]), abs=1e-13)
    assert body_yaw(chi, gam, mu, al, be) == pytest.approx(math.atan2(C[0, 1], C[0, 0]), abs=1e-13)


def test_surface_forces_only_in_simulation(fc1):
    """C_Ldelta_e enters the plant's lift; with surface_forces off it does not (the design assumption)."""
    from f18_sim.core.eom import PlantOptions

    x = Plant(fc1).trim_state()
    L1, _, _ = Plant(fc1).forces_lbf(x[3], x[7], 0.0, 0.0, 0.0, 0.05)
    L0, _, _ = Plant(fc1, PlantOptions(surface_forces=False)).forces_lbf(x[3], x[7], 0.0, 0.0, 0.0, 0.05)
    assert L1 - L0 == pytest.approx(fc1.qbar0_lbf_ft2 * fc1.S_ft2 * fc1.C_Ldelta_e * 0.05, rel=1e-12)
