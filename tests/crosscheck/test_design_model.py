"""f_s and B_s (Eqs. 11-13) of the generated design model against central finite differences of the plant.

With the design factor 1 and no surface forces the design model *is* the plant, so along any state x and input
u_p = (T_dot, omega): X1'' = a(x) equals J1 X2' of the plant, and d/dt a(x(t)) = L_f^3 w_p + L_B L_f^2 w_p u_p equals
(a(x + h xdot) - a(x - h xdot)) / 2h with xdot from the plant; likewise beta' = L_f beta + L_B beta u_p.
Tolerance: 1e-6 relative (central differences, h = 1e-5 s, error O(h^2) times the third derivative)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from f18_outer_ctrl.core.smc import DesignModel
from f18_sim.core.eom import IBETA, ICHI, IGAMMA, IV, Plant, PlantOptions, velocity_jacobian_times

ROOT = Path(__file__).resolve().parents[2]
RNG = np.random.default_rng(7)


def random_state(plant, rng):
    x = plant.trim_state()
    x[3] *= 1 + 0.1 * rng.uniform(-1, 1)
    x[4:9] += rng.uniform(-1, 1, 5) * np.array([3.0, 0.4, 1.0, 0.1, 0.1])
    x[9:12] = rng.uniform(-0.3, 0.3, 3)
    x[12] *= 1 + 3 * rng.uniform(0, 1)
    return x


@pytest.mark.parametrize("seed", range(6))
def test_lie_derivatives_match_finite_differences(params, seed):
    rng = np.random.default_rng(seed)
    plant = Plant(params, PlantOptions(surface_forces=False))
    model = DesignModel(params)
    x = random_state(plant, rng)
    u_p = np.concatenate([[rng.uniform(-2000, 2000)], x[9:12]])  # omega is the state's own rates

    def accel(z):
        d = plant.derivative_list(z, 0.0, 0.0, 0.0, u_p[0])
        return velocity_jacobian_times(z, d[IV], d[ICHI], d[IGAMMA])

    a, jerk_drift, B_jerk, beta_drift, B_beta = model.terms(x)
    np.testing.assert_allclose(a, accel(x), rtol=1e-12, atol=1e-9)
    xdot = plant.derivative(x, (0.0, 0.0, 0.0), u_p[0])
    h = 1e-5
    jerk_fd = (accel(x + h * xdot) - accel(x - h * xdot)) / (2 * h)
    jerk = jerk_drift + B_jerk @ u_p
    np.testing.assert_allclose(jerk, jerk_fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(jerk_fd)))
    np.testing.assert_allclose(beta_drift + B_beta @ u_p, xdot[IBETA], rtol=1e-12, atol=1e-12)


def test_input_matrix_columns_are_the_input_sensitivities(fc1):
    """Each column of L_B L_f^2 w_p is d(jerk)/d(u_p,j): perturb one input at a time (T_dot, p, q, r)."""
    plant = Plant(fc1, PlantOptions(surface_forces=False))
    model = DesignModel(fc1)
    x = random_state(plant, np.random.default_rng(11))
    _, _, B_jerk, _, B_beta = model.terms(x)
    h = 1e-5

    def jerk(z, tdot):
        d = plant.derivative(z, (0.0, 0.0, 0.0), tdot)
        def acc(w):
            e = plant.derivative_list(w, 0.0, 0.0, 0.0, tdot)
            return velocity_jacobian_times(w, e[IV], e[ICHI], e[IGAMMA])
        return (acc(z + h * d) - acc(z - h * d)) / (2 * h)

    base = jerk(x, 0.0)
    np.testing.assert_allclose(jerk(x, 1.0) - base, B_jerk[:, 0], rtol=1e-5, atol=1e-9)
    for j, idx in enumerate((9, 10, 11)):
        xp = x.copy()
        xp[idx] += 1e-3
        np.testing.assert_allclose((jerk(xp, 0.0) - base) / 1e-3, B_jerk[:, j + 1], rtol=2e-3)
    assert B_beta[0] == 0.0


def test_generated_file_is_current():
    # sympy is pinned in the test extras: without it this test must fail, not skip
    rc = subprocess.run([sys.executable, str(ROOT / "scripts" / "generate_design_model.py"), "--check"]).returncode
    assert rc == 0, "f18_outer_ctrl/core/_design_model_generated.py is stale: run scripts/generate_design_model.py"
