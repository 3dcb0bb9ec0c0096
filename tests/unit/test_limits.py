"""Limiters on non-finite and finite input (property tests), and the surface limits in a closed loop.

Specification: sat() of both loops maps nan to nan and +-inf to +-1 (never a hard-over from a nan); limit_command()
returns a non-finite command unchanged (the envelope check ends the run on it) and otherwise a value within the
position limits that moved at most max_step from the previous one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from f18_inner_ctrl.core.inner import SurfaceLimits, limit_command
from f18_sim.core.saturation import sat
from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate
from f18_sil.core.errors import ParameterError

any_float = st.floats(allow_nan=True, allow_infinity=True)
finite = st.floats(-1e6, 1e6)


@given(s=any_float, eps=st.floats(1e-6, 1e3))
def test_sat_nan_stays_nan_and_everything_else_is_within_one(s, eps):
    v = sat(s / eps)
    if math.isnan(s):
        assert math.isnan(v)
    else:
        assert -1.0 <= v <= 1.0
        if math.isinf(s):
            assert v == math.copysign(1.0, s)
        elif abs(s / eps) < 1.0:
            assert v == s / eps
        else:
            assert v == math.copysign(1.0, s)


@given(cmd=any_float, prev=st.floats(-0.3, 0.3), lo=st.floats(-0.6, -0.01), hi=st.floats(0.01, 0.6),
       step=st.floats(1e-6, 0.1))
def test_limit_command(cmd, prev, lo, hi, step):
    v = limit_command(cmd, prev, lo, hi, step)
    if not math.isfinite(cmd):
        assert v == cmd or (math.isnan(v) and math.isnan(cmd))  # handed on unchanged, never made plausible
        return
    assert lo <= v <= hi
    if lo <= prev <= hi:
        assert abs(v - prev) <= step * (1 + 1e-12) + 1e-15 or v in (lo, hi)
    if lo <= cmd <= hi and abs(cmd - prev) <= step:
        assert v == cmd  # a feasible command passes unchanged


@pytest.mark.parametrize("kwargs, field", [({"min_deg": (50.0, -30.0, -24.0)}, "aileron"),
                                           ({"max_deg": (42.0, 30.0, 100.0)}, "stabilator"),
                                           ({"rate_deg_s": (100.0, 0.0, 40.0)}, "rudder_rate_deg_s")])
def test_bad_surface_limits_name_the_field(kwargs, field):
    with pytest.raises(ParameterError, match=field):
        SurfaceLimits(**kwargs)


def test_limits_bound_the_command_in_the_closed_loop():
    """FC1 turn with the HARV limits, through the maneuver start (the unlimited loop asks for 132 deg/s of
    stabilator and 935 deg/s of aileron at t = 10.02 s): every command is within the position limits and moves at
    most rate x T_i per inner period; the saturated-fraction metric sees it; both engines agree."""
    cfg = sc.load("paper-fc1-turn", ["duration_s=11", "actuators.limits=true"]).config
    fast, ref = simulate(cfg, "multirate", "fast"), simulate(cfg, "multirate", "reference")
    np.testing.assert_array_equal(fast.delta_rad, ref.delta_rad)
    lo, hi, step, n_inner = fast.command_bounds
    d = fast.delta_rad[::n_inner]
    assert np.all(d >= np.array(lo) - 1e-15) and np.all(d <= np.array(hi) + 1e-15)
    assert np.all(np.abs(np.diff(d, axis=0)) <= np.array(step) * (1 + 1e-9))
    from f18_sil.core.metrics import metrics_of_run

    frac = metrics_of_run(fast)["saturated_fraction"]
    assert frac[2] > 0.0  # the stabilator hit its rate limit at the maneuver start
    unlimited = simulate(sc.load("paper-fc1-turn", ["duration_s=11"]).config)
    assert unlimited.command_bounds is None
    rate = np.abs(np.diff(unlimited.delta_rad[::n_inner], axis=0)).max(axis=0)
    assert rate[2] > step[2]  # so the limit was doing something


def test_actuator_lag_is_the_exact_first_order_step_response(fc1):
    """A constant command c through the lag: after n inner updates the sent command is c (1 - exp(-n T_i / tau))."""
    from f18_inner_ctrl.core.inner import InnerGains, actuate, inner_constants, inner_state

    c = np.array([0.01, -0.02, 0.03])
    tau, t_i = 0.02, 0.002
    K = inner_constants(fc1, InnerGains(), t_i, 0.02, SurfaceLimits(enabled=False, lag_s=tau))
    S = inner_state()
    for n in range(1, 51):
        sent = c.copy()  # the law's command, held constant
        actuate(S.delta, S.delta_law, S.limited, K, sent, np.zeros(3))
        S.delta[:] = sent
        np.testing.assert_allclose(sent, c * (1.0 - math.exp(-n * t_i / tau)), rtol=1e-12)


def test_outer_anti_windup_holds_the_integrals_outside_the_boundary_layer(fc1):
    """Far from the reference (|s1| >> eps) the conditional integration holds the integrals; without it they move."""
    from dataclasses import replace

    from f18_outer_ctrl.core.smc import OuterController, OuterGains
    from f18_outer_ctrl.core.stepper import OuterStepper
    from f18_refgen.core.reference import CommandProfile, ReferenceGenerator
    from f18_sim.core.eom import Plant

    x = Plant(fc1).trim_state()
    gen = ReferenceGenerator(CommandProfile.paper_turn(fc1.V0_ft_s))
    r = gen.initial_state([x[0] + 500.0, x[1] - 300.0, x[2] + 200.0])  # the reference 500 ft away: |s1| >> eps
    ref = gen.outputs(r)
    for aw, moves in ((True, False), (False, True)):
        st = OuterStepper(OuterController(fc1, replace(OuterGains(), anti_windup=aw)), 0.02)
        out = st.update(x, ref, None)
        assert np.all(np.abs(out.s1[:3]) > 3.0)
        assert bool(np.any(st.integrals[:3] != 0.0)) is moves


def test_condition_14_is_checked_along_the_whole_reference_before_the_start():
    """B_s along the preset's reference stays far below the 1e10 limit (measured: 1.5e5, at the end of the turn);
    the check names the time and the number where it fails (here with a limit lowered to show it)."""
    from f18_sil.core.preflight import check_reference

    cfg = sc.load("paper-fc1-turn").config
    r = check_reference(cfg)
    assert 1.0 < r["max_condition"] < 1e7
    with pytest.raises(sc.ScenarioError, match=r"condition \(14\) of the paper fails along the reference at t = "):
        check_reference(cfg, max_condition=r["max_condition"] / 2.0)


# --- the phase-compensated rate limiter (actuators.phase_compensation_s) -------------------------------------------

def _limiter(tau_s: float, rate_deg_s: float = 40.0, dt_s: float = 0.002):  # type: ignore[no-untyped-def]
    """actuate() on the stabilator alone (aileron and rudder commands stay 0), the plain limiter for tau_s = 0."""
    from f18_inner_ctrl.core.inner import InnerGains, actuate, inner_constants, inner_state
    from f18_sim.core.params import load_params

    lims = SurfaceLimits(rate_deg_s=(100.0, 82.0, rate_deg_s), phase_compensation_s=tau_s,
                         min_deg=(-25.0, -30.0, -89.0), max_deg=(42.0, 30.0, 89.0))
    K = inner_constants(load_params(condition="FC1"), InnerGains(), dt_s, 10 * dt_s, lims, 0.0)
    S = inner_state()

    def step(law_rad: float) -> float:
        d = np.array([0.0, 0.0, law_rad])
        actuate(S.delta, S.delta_law, S.limited, K, d, np.zeros(3))
        S.delta[:] = d
        return float(d[2])

    return step, K


def test_phase_compensation_passes_a_feasible_command_unchanged():
    """A command within the rate limit from trim: the compensated limiter sends it (to 1e-15 rad), as the plain
    one does."""
    step, _ = _limiter(0.3)
    t = np.arange(500) * 0.002
    law = np.radians(2.0) * np.sin(2 * np.pi * 0.5 * t)  # 6.3 deg/s peak, limit 40
    sent = np.array([step(v) for v in law])
    assert np.max(np.abs(sent - law)) < 1e-15


def test_phase_compensation_recovers_the_lag_at_its_time_constant():
    """After a step the limiter cannot follow (20 deg at 40 deg/s), the law held: the lag law - sent first falls at
    the rate limit, then, once within the rate limit, by the factor exp(-T/tau) per period exactly."""
    tau, dt = 0.3, 0.002
    step, K = _limiter(tau)
    target = math.radians(20.0)
    sent = [step(target) for _ in range(3000)]
    lag = target - np.array(sent)
    R = math.radians(40.0) * dt
    assert lag[0] == pytest.approx(target - R, abs=1e-15)  # the first period moves at the rate limit
    free = np.where(np.abs(np.diff(lag)) < R * (1 - 1e-9))[0]  # periods no longer rate-limited
    k0 = free[0] + 1
    ratio = lag[k0 + 1:k0 + 200] / lag[k0:k0 + 199]
    np.testing.assert_allclose(ratio, math.exp(-dt / tau), rtol=1e-9)


def test_phase_compensation_turns_with_the_law():
    """A sine the stabilator cannot follow (amplitude A = 10 deg at 2 Hz: 126 deg/s peak against 40): the
    compensated limiter turns after the law's own turn by what its lag recovery adds, dt = g e / (A w^2 T) (the
    law's change -A w^2 (t - t_peak) T against the recovery g e, with e the lag at the law's peak), to within two
    periods; the plain limiter turns only when it has met the law again, much later; both stay within the rate
    limit."""
    dt = 0.002
    t = np.arange(int(1.0 / dt)) * dt
    A, w = math.radians(10.0), 2 * np.pi * 2.0
    law = A * np.sin(w * t)
    law_turn = 0.125  # sin peaks at a quarter period
    k_peak = int(round(law_turn / dt))
    turns = {}
    for tau in (0.0, 0.3):
        step, K = _limiter(tau)
        sent = np.array([step(v) for v in law])
        assert np.max(np.abs(np.diff(sent))) <= K.max_step[2] * (1 + 1e-12)
        turns[tau] = t[np.argmax(sent[:int(0.25 / dt)])]  # the first maximum of the sent command
        if tau:
            predicted = K.pc_gain * (law[k_peak] - sent[k_peak]) / (A * w * w * dt)
            assert abs(turns[tau] - law_turn - predicted) <= 2 * dt, (turns[tau], predicted)
    assert turns[0.0] - law_turn > 3 * (turns[0.3] - law_turn)
