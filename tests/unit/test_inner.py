"""Inner laws: finite-time convergence of Eq. (33) against its closed form; super-twisting rejects disturbances with
|dg/dt| <= L_p (property-based); sat and signed powers on edge values."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from f18_inner_ctrl.core.inner import (InnerGains, SurfaceLimits, homogeneity, inner_constants, inner_state,
                                       on_outer_sample, rate_transition, sat, super_twisting)
from f18_sil.core.errors import ParameterError


def test_homogeneity_reaches_zero_at_the_analytic_time():
    """1-D y' = -l sgn(y)|y|^mu: y(t) = (|y0|^(1-mu) - l (1-mu) t)^(1/(1-mu)), zero at T = |y0|^(1-mu)/(l(1-mu)).
    RK4 at 1e-4 s with a 1e-12 boundary layer (so that sat is sgn here) against the closed form: 1e-6 relative."""
    l, mu, y0 = 1.2, 6.0 / 7.0, 0.5
    g = InnerGains(l=(l, l, l), mu=(mu, mu, mu), eps=1e-12)
    T = y0 ** (1 - mu) / (l * (1 - mu))
    dt = 1e-4
    y = np.array([y0, -y0, 0.25 * y0])
    f = lambda v: np.array([homogeneity(y, l, mu, g.eps) for y in v])  # noqa: E731
    for k in range(int(0.9 * T / dt)):
        k1 = f(y); k2 = f(y + 0.5 * dt * k1); k3 = f(y + 0.5 * dt * k2); k4 = f(y + dt * k3)  # noqa: E702
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = (k + 1) * dt
        if k % 2000 == 0:
            exact = (y0 ** (1 - mu) - l * (1 - mu) * t) ** (1 / (1 - mu))
            assert y[0] == pytest.approx(exact, rel=1e-6)
            assert y[1] == pytest.approx(-exact, rel=1e-6)  # odd symmetry: negative bases are exact
    T3 = (0.25 * y0) ** (1 - mu) / (l * (1 - mu))
    assert T3 < 0.9 * T and abs(y[2]) < 1e-6  # the smaller initial error reached zero first, and stayed


@settings(max_examples=10, deadline=None)
@given(amp=st.floats(0.05, 0.5), w_frac=st.floats(0.05, 1.0), phase=st.floats(0, 2 * math.pi),
       s0=st.floats(-0.05, 0.05))
def test_super_twisting_rejects_bounded_rate_disturbance(amp, w_frac, phase, s0):
    """s' = g(t) + u_r with g = A sin(w t + phi) and A w = w_frac L_p <= L_p (Eq. 41). After the reaching phase the
    error stays within the boundary-layer band: |s| <= 0.01 (ten boundary layers) over the last 20 s of 60 s,
    while the disturbance itself would drift s by up to 2A/w."""
    g = InnerGains()
    w = w_frac * g.L_p / amp
    dt = 1e-3
    s, eta = np.array([s0]), np.array([0.0])
    worst = 0.0
    for k in range(60000):
        t = k * dt
        u_r, eta_dot = super_twisting(float(s[0]), float(eta[0]), g.p1, g.p2, g.eps)
        s = s + dt * (amp * math.sin(w * t + phase) + u_r)
        eta = eta + dt * eta_dot
        if t > 40.0:
            worst = max(worst, abs(float(s[0])))
    assert worst <= 0.01


def test_sat_and_signed_power_edges():
    out = [sat(v / 1e-3) for v in (np.nan, np.inf, -np.inf, 0.0, 5e-4, -2.0)]
    assert math.isnan(out[0])  # a nan is never turned into a hard-over
    assert out[1:] == [1.0, -1.0, 0.0, 0.5, -1.0]
    # |y|^mu for a negative y: the sign comes from sat, never a complex or nan power
    assert homogeneity(-8.0, 1.0, 1.0 / 3.0, 1e-3) == 2.0 and homogeneity(8.0, 1.0, 1.0 / 3.0, 1e-3) == -2.0
    assert all(math.isfinite(homogeneity(y, 1.0, 6.0 / 7.0, 1e-3)) for y in (-1e-300, -3.0, 3.0))


def test_derivative_filter_ramp(fc1):
    """Eq. (43) on a ramp of slope c sampled every inner period settles to c exactly (tau = 5 ms, 2 ms steps)."""
    K = inner_constants(fc1, InnerGains(tau_s=0.005, omega_v_dot_source="filter"), 0.002, 0.002,
                        SurfaceLimits(enabled=False))
    S = inner_state()
    w_cmd, w_dot = np.empty(3), np.empty(3)
    c = 0.3
    for k in range(200):
        on_outer_sample(S, K, np.array([c * k * 0.002, 0.0, 0.0]), k * 0.002)
        rate_transition(S, K, k * 0.002, w_cmd, w_dot)
    # steady state on a ramp: z lags u by c T / alpha, and the period-averaged output alpha (u - z) / T is c exactly
    assert w_dot[0] == pytest.approx(c, rel=1e-9)


def test_derivative_filter_integrates_a_step_to_the_step(fc1):
    """ERRATA E15: a unit step of omega_v through the discretised Eq. (43) filter integrates (sum of w_dot T_i) to
    1 (the continuous filter's integral), to 1e-12; the output sampled as (u - z)/tau would give 1.213."""
    K = inner_constants(fc1, InnerGains(tau_s=0.005, omega_v_dot_source="filter"), 0.002, 0.002,
                        SurfaceLimits(enabled=False))
    S = inner_state()
    w_cmd, w_dot = np.empty(3), np.empty(3)
    on_outer_sample(S, K, np.array([1.0, 0.0, 0.0]), 0.0)
    total = 0.0
    for k in range(2000):
        rate_transition(S, K, k * 0.002, w_cmd, w_dot)
        total += w_dot[0] * 0.002
    assert total == pytest.approx(1.0, rel=1e-12)
    assert 0.002 / (0.005 * K.alpha_filter) == pytest.approx(1.213, abs=5e-4)


@pytest.mark.parametrize("kw,field", [({"L_p": 0.0}, "L_p"), ({"mu": (0.5, 1.0, 0.5)}, "mu"),
                                      ({"eps": -1.0}, "eps"), ({"tau_s": 0.0}, "tau_s"),
                                      ({"omega_v_dot_source": "magic"}, "omega_v_dot_source")])
def test_bad_inner_gains(kw, field):
    with pytest.raises(ParameterError, match=field):
        InnerGains(**kw)
