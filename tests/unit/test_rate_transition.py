"""The 50 Hz -> 500 Hz rate transition on a steady ramp of omega_v: the derivative the inner law receives.

Analytic target for the paper's Eq. (43) filter on the zero-order-held omega_v (exact discretisation with the
output averaged over each inner period, ERRATA E15; inner period T_i, outer period T_o, time constant tau,
alpha = 1 - exp(-T_i / tau)): in the periodic steady state, k inner samples after an outer update,
omega_v_dot / slope = (T_o / T_i) alpha exp(-k T_i / tau) / (1 - exp(-T_o / tau)). With the paper's numbers that
swings from 3.36x to 0.092x the true slope within every outer period: a ripple ratio (max / min) of
exp(9 T_i / tau) = 36.6, with a mean over the period of exactly 1. The first-order hold feeds the ramp's slope
forward: ratio 1 by construction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from f18_inner_ctrl.core.inner import InnerGains, SurfaceLimits, inner_constants
from f18_inner_ctrl.core.stepper import InnerStepper
from f18_sim.core.eom import Plant

T_I, T_O, TAU, SLOPE = 0.002, 0.02, 0.005, 0.01  # s, s, s, rad/s^2


def _omega_v_dot_over_one_period(fc1, source: str) -> np.ndarray:
    """The omega_v_dot the rate transition handed to the law at each inner step of the last outer period (the
    stepper keeps the last update's intermediate values in its state's ``work`` rows)."""
    st = InnerStepper(inner_constants(fc1, InnerGains(tau_s=TAU, omega_v_dot_source=source), T_I, T_O,
                                      SurfaceLimits(enabled=False)), Plant(fc1).coefficients)
    n_per = round(T_O / T_I)
    x = Plant(fc1).trim_state()
    seen = []
    for j in range(100):  # 2 s: the filter's transient is long gone
        t_outer = j * T_O
        st.on_outer(np.array([SLOPE * t_outer, 0.0, 0.0]), t_outer)
        for k in range(n_per):
            st.update(x, t_outer + k * T_I)
            seen.append(float(st.S.work[1, 0]))
    return np.array(seen[-n_per:]) / SLOPE


def test_eq43_filter_ripple_matches_the_analytic_periodic_solution(fc1):
    got = _omega_v_dot_over_one_period(fc1, "filter")
    k = np.arange(len(got))
    alpha = 1.0 - math.exp(-T_I / TAU)
    want = (T_O / T_I) * alpha * np.exp(-k * T_I / TAU) / (1.0 - math.exp(-T_O / TAU))
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert got.mean() == pytest.approx(1.0, rel=1e-9)  # the period's mean is the true slope
    assert got.max() / got.min() == pytest.approx(math.exp(9 * T_I / TAU), rel=1e-9)  # 36.6


def test_first_order_hold_has_no_ripple(fc1):
    got = _omega_v_dot_over_one_period(fc1, "foh")
    np.testing.assert_allclose(got, 1.0, rtol=1e-9)  # the true slope at every inner sample: ratio 1
