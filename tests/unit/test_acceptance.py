"""A campaign run's acceptance: the paper study's bounds in still air with exact sensors, the realistic presets'
(docs/REALISM.md) in turbulence or with sensors; each bound checked on both sides of its threshold."""

from __future__ import annotations

import copy

import pytest

from f18_sil.core import scenario as sc
from f18_sil.core.metrics import Acceptance, accepted, acceptance_of

GOOD_RANGES = [[-10.0, 10.0], [-5.0, 5.0], [-8.0, 2.0]]
BASE = {"diverged": False, "max_abs_error_ft": [1.0, 2.0, 3.0], "final_abs_error_ft": [0.001, 0.002, 0.003],
        "max_abs_tracking_error_ft": [0.5, 0.5, 0.5], "thrust_limit_s": [0.0, 0.0],
        "chatter_deg_per_s": [1.0, 2.0, 3.0]}


def _with(**kw):  # type: ignore[no-untyped-def]
    m = copy.deepcopy(BASE)
    m.update(kw)
    return m


def test_the_rule_follows_the_scenario():
    assert acceptance_of(sc.load("paper-fc1-turn").resolved) == Acceptance("paper", True)
    assert acceptance_of(sc.load("paper-fc2-helix").resolved) == Acceptance("paper", False)
    for name in sc.REALISTIC_PRESETS:
        assert acceptance_of(sc.load(name).resolved).kind == "realistic"
    only_gusts = sc.load("paper-fc1-turn", ["turbulence.severity=light"]).resolved
    only_sensors = sc.load("paper-fc1-turn", ["sensors.model=navigation"]).resolved
    assert acceptance_of(only_gusts).kind == acceptance_of(only_sensors).kind == "realistic"


@pytest.mark.parametrize("rule", [Acceptance("paper", True), Acceptance("realistic", True)])
def test_a_run_within_every_bound_is_accepted(rule):
    assert accepted(BASE, GOOD_RANGES, rule) == (True, "meets all bounds")


def test_the_paper_rule_bounds_the_true_error_and_a_turns_final_error():
    paper = Acceptance("paper", True)
    assert accepted(_with(max_abs_error_ft=[1.0, 10.0, 3.0]), GOOD_RANGES, paper)[0]
    ok, why = accepted(_with(max_abs_error_ft=[1.0, 10.01, 3.0]), GOOD_RANGES, paper)
    assert not ok and "max error 10 ft > 10" in why
    ok, why = accepted(_with(final_abs_error_ft=[0.0, 0.01, 0.0]), GOOD_RANGES, paper)
    assert not ok and "final error" in why
    assert accepted(_with(final_abs_error_ft=[0.0, 0.01, 0.0]), GOOD_RANGES, Acceptance("paper", False))[0]
    # chatter and the thrust limit are not bounds of the paper study
    assert accepted(_with(chatter_deg_per_s=[50.0, 0, 0], thrust_limit_s=[0.0, 3.0]), GOOD_RANGES, paper)[0]


def test_the_realistic_rule_bounds_the_navigated_error_thrust_and_chatter():
    real = Acceptance("realistic", True)
    # the true error carries the GPS bias, the final error the gusts: neither is a bound
    assert accepted(_with(max_abs_error_ft=[30.0, 2.0, 3.0], final_abs_error_ft=[1.0, 1.0, 1.0]), GOOD_RANGES,
                    real)[0]
    ok, why = accepted(_with(max_abs_tracking_error_ft=[0.5, 10.5, 0.5]), GOOD_RANGES, real)
    assert not ok and "as navigated 10.5 ft" in why
    ok, why = accepted(_with(thrust_limit_s=[0.0, 0.25]), GOOD_RANGES, real)
    assert not ok and "0.25 s at maximum thrust" in why
    assert accepted(_with(chatter_deg_per_s=[4.99, 0.0, 0.0]), GOOD_RANGES, real)[0]
    ok, why = accepted(_with(chatter_deg_per_s=[0.0, 0.0, 5.0]), GOOD_RANGES, real)
    assert not ok and "chatter 5 deg/s" in why
    # exact sensors (no navigated error): the true error is the one the controller sees
    ok, why = accepted(_with(max_abs_tracking_error_ft=None, max_abs_error_ft=[11.0, 0.0, 0.0]), GOOD_RANGES, real)
    assert not ok and "as navigated 11 ft" in why


@pytest.mark.parametrize("rule", [Acceptance("paper", True), Acceptance("realistic", False)])
def test_both_rules_bound_divergence_and_the_deflection_ranges(rule):
    ok, why = accepted(_with(diverged=True), GOOD_RANGES, rule)
    assert not ok and why.startswith("diverged")
    ok, why = accepted(BASE, [[-10.0, 10.0], [-30.5, 5.0], [-8.0, 2.0]], rule)
    assert not ok and "delta_r range" in why
    assert accepted(BASE, [[-25.0, 25.0], [-30.0, 30.0], [-24.0, 10.5]], rule)[0]  # the ranges' own ends
