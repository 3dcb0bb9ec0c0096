"""Short closed-loop runs (15 s of the FC1 turn: trim, then the first 5 s of the maneuver) in both modes.

Bounds are those the study measures over 80 s at the same setting (docs/RESULTS.md), with margin: a run that stays
within them here tracks as documented; the long runs belong to scripts/reproduce_paper.py."""

import numpy as np
import pytest

from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate
from f18_sil.core.metrics import metrics_of_run


def _run(overrides, mode):
    s = sc.load("paper-fc1-turn", ["duration_s=15"] + overrides, mode)
    return simulate(s.config, s.mode)


def test_multirate_foh_tracks_within_bounds():
    r = _run(["uncertainty.factor=0.7", "inner.omega_v_dot_source=foh"], "multirate")
    m = metrics_of_run(r)
    assert not r.diverged and r.t_final_s == 15.0
    assert max(m["max_abs_error_ft"]) < 1.0
    assert max(m["max_abs_deflection_deg"]) < 8.0
    assert max(m["chatter_deg_per_s"]) < 5.0
    assert m["max_abs_beta_deg"] < 0.1


def test_continuous_tracks_within_bounds():
    r = _run(["uncertainty.factor=0.7", "rates.continuous_hz=1000"], "continuous")
    m = metrics_of_run(r)
    assert not r.diverged and r.t_final_s == 15.0
    assert max(m["max_abs_error_ft"]) < 1.0
    assert max(m["max_abs_deflection_deg"]) < 25.0


def test_multirate_is_deterministic():
    a = _run(["duration_s=3", "uncertainty.factor=1.0"], "multirate")
    b = _run(["duration_s=3", "uncertainty.factor=1.0"], "multirate")
    assert np.array_equal(a.x, b.x) and np.array_equal(a.delta_rad, b.delta_rad)


def test_preset_holds_at_the_paper_uncertainty():
    """The preset (0.3x design model, eps_xyz = 3 ft/s^2, FOH): 15 s within the bounds the study reports."""
    r = _run([], "multirate")
    m = metrics_of_run(r)
    assert not r.diverged and max(m["max_abs_error_ft"]) < 1.0 and max(m["max_abs_deflection_deg"]) < 5.0


def test_small_boundary_layers_end_diverged_with_a_reason():
    """eps = 0.5 ft/s^2 with the Eq. 43 filter at 0.3x diverges in our surrogate (docs/RESULTS.md): the run must end
    in a defined state that names the quantity, with finite histories up to there."""
    r = _run(["outer.eps_x=0.5", "outer.eps_y=0.5", "outer.eps_z=0.5", "inner.omega_v_dot_source=filter"],
             "multirate")
    assert r.diverged and "exceeds the envelope limit" in r.reason
    assert r.t_final_s < 15.0 and np.all(np.isfinite(r.x))
    assert metrics_of_run(r)["diverged"] is True


def test_bad_mode_combinations_are_refused():
    from f18_sil.core.errors import ParameterError

    s = sc.load("paper-fc1-turn", ["outer.accel_source=measured"], "continuous")
    with pytest.raises(ParameterError, match="accel_source"):
        simulate(s.config, s.mode)


@pytest.mark.parametrize("d", [0, 1, 3, 7])
def test_command_delay_is_a_pure_delay_of_the_held_commands(d):
    """rates.command_delay_steps = d: the deflection and thrust rate applied over [k, k + 1] are those computed at
    step k - d (trim before): the schedule's delay line against a FIFO queue, on random commands."""
    import collections

    from f18_sil.core.schedule import Schedule, delay_line

    rng = np.random.default_rng(d)
    sched = Schedule(1e-3, 2, 20, d, 500)
    held_delta, held_thrust, applied = np.zeros((d + 1, 3)), np.zeros(d + 1), np.zeros(4)
    fifo = collections.deque([np.zeros(4)] * d)
    for k in range(500):
        cmd = rng.normal(size=4)
        delay_line(sched, k, held_delta, held_thrust, cmd[:3], cmd[3], applied)
        fifo.append(cmd)
        assert np.array_equal(applied, fifo.popleft()), k


def test_command_delay_is_validated():
    for bad in ("-1", "1.5", "true", "1001"):
        with pytest.raises(sc.ScenarioError, match="rates.command_delay_steps"):
            sc.load("paper-fc1-turn", [f"rates.command_delay_steps={bad}"])
    from f18_sil.core.errors import ParameterError

    s = sc.load("paper-fc1-turn", ["rates.command_delay_steps=1"], "continuous")
    with pytest.raises(ParameterError, match="rates.command_delay_steps"):
        simulate(s.config, s.mode)
