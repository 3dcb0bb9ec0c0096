"""The example inner loop's law (examples/ndi_inner.py), against a second formulation: the nominal rate dynamics
written out as f + G delta with G = sigma (V/V0)^2 B0 (Eq. (5): the moments' control terms), and the inversion
identity (the nominal model driven by the law's deflections has the commanded rate derivative)."""

from __future__ import annotations

import numpy as np

from examples.ndi_inner import ndi_deflections
from f18_inner_ctrl.core.inner import nominal_B0
from f18_sil.core import scenario as sc
from f18_sim.core.eom import IP, IR, IV, Plant, density_ratio, rates_rhs


def _state(cfg):  # type: ignore[no-untyped-def]
    x = Plant(cfg.truth, cfg.plant_options).trim_state().copy()
    x[IP:IR + 1] = (0.05, -0.02, 0.03)  # rolling, pitching, yawing
    x[IV] *= 1.1
    x[2] -= 500.0  # 500 ft higher
    return x


def test_ndi_deflections_invert_the_nominal_rate_dynamics():
    cfg = sc.load("paper-fc1-turn", []).config
    c = Plant(cfg.nominal_inner).coefficients
    x = _state(cfg)
    w_cmd, w_dot, tau = np.array([0.1, 0.02, -0.01]), np.array([0.3, -0.1, 0.05]), 0.05
    delta = ndi_deflections(x, w_cmd, w_dot, tau, c)
    nu = w_dot + (w_cmd - x[IP:IR + 1]) / tau
    np.testing.assert_allclose(rates_rhs(x, *delta, c), nu, rtol=0, atol=1e-12)
    # the same deflections from f + G delta written out: G = sigma (V/V0)^2 B0 (sigma: the density ratio)
    V0 = cfg.nominal_inner.V0_ft_s
    G = density_ratio(x, c) * (x[IV] / V0) ** 2 * nominal_B0(cfg.nominal_inner)
    f = np.array(rates_rhs(x, 0.0, 0.0, 0.0, c))
    np.testing.assert_allclose(delta, np.linalg.solve(G, nu - f), rtol=1e-10, atol=1e-14)
    assert np.all(np.abs(delta) > 1e-4)  # a non-trivial command on every surface
