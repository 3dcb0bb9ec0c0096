"""The realistic presets (docs/REALISM.md): every effect that f18-sil has beyond the paper on, a maneuver the
engines can fly, and the acceptance bounds of the paper study at the design-model factor 0.7."""

from __future__ import annotations

import math

import numpy as np
import pytest

from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate
from f18_sil.core.metrics import ACCEPT_MAX_CHATTER_DEG_S, ACCEPT_MAX_ERROR_FT, metrics_of_run


@pytest.mark.parametrize("name", sc.REALISTIC_PRESETS)
def test_realistic_presets_switch_every_effect_on(name):
    s = sc.load(name)
    r, cfg = s.resolved, s.config
    assert r["params"]["atmosphere"] == "isa" and r["engine"]["model"] == "f404"
    assert cfg.surface_limits.enabled and cfg.surface_limits.phase_compensation_s > 0.0
    assert cfg.accel_source == "observer" and r["uncertainty"]["factor"] == 0.7
    assert r["turbulence"]["severity"] == "light" and cfg.sensors.on and cfg.surface_limits.lag_s > 0.0
    assert cfg.air_data_filter_s > 0.0
    paper = sc.load(name.replace("realistic", "paper"))
    assert cfg.truth.name == paper.config.truth.name and r["maneuver"]["type"] == paper.resolved["maneuver"]["type"]
    assert "paper" in r["description"]  # it says how it differs from the paper's maneuver


@pytest.mark.parametrize("name", sc.REALISTIC_PRESETS)
def test_realistic_presets_meet_the_acceptance_bounds(name):
    """80 s in light turbulence with the navigation sensors (seed 0 each): completed, max position error within 10
    ft as the aircraft navigates (the true error is that plus the navigation error: the GPS bias, 16 ft vertical at
    seed 0, which no controller sees), never on maximum thrust, no chattering, every deflection within its
    absolute limit (by construction: checked)."""
    s = sc.load(name)
    res = simulate(s.config)
    assert not res.diverged, res.reason
    m = metrics_of_run(res)
    assert max(m["max_abs_tracking_error_ft"]) < ACCEPT_MAX_ERROR_FT
    true_bound = np.array(m["max_abs_tracking_error_ft"]) + np.array(m["max_abs_nav_error_ft"])
    assert np.all(np.array(m["max_abs_error_ft"]) <= true_bound + 1e-9)
    assert m["thrust_limit_s"][1] == 0.0
    assert max(m["chatter_deg_per_s"]) < ACCEPT_MAX_CHATTER_DEG_S
    lims = s.config.surface_limits
    trim = (0.0, 0.0, math.degrees(s.config.truth.delta_e_trim_rad))
    d = np.degrees(res.delta_rad) + np.array(trim)
    assert np.all(d >= np.array(lims.min_deg) - 1e-9) and np.all(d <= np.array(lims.max_deg) + 1e-9)


def test_the_metrics_report_absolute_deflection_ranges_beside_the_absolute_limits():
    """The stabilator's range includes its trim (-3.3 deg at FC1): the absolute range is the perturbation's shifted by
    the trim deflection, to 1e-12, and the limits are the HARV ones the run applied (None with the paper's unlimited
    surfaces)."""
    res = simulate(sc.load("realistic-fc1-turn", ["duration_s=15"]).config)
    m = metrics_of_run(res)
    trim_deg = math.degrees(sc.load("realistic-fc1-turn").config.truth.delta_e_trim_rad)
    e = np.degrees(res.delta_rad[:, 2])
    assert m["deflection_range_abs_deg"][2] == pytest.approx([e.min() + trim_deg, e.max() + trim_deg], abs=1e-12)
    assert m["surface_limits_abs_deg"] == [[-25.0, 42.0], [-30.0, 30.0], [-24.0, 10.5]]
    paper = metrics_of_run(simulate(sc.load("paper-fc1-turn", ["duration_s=1"]).config))
    assert paper["surface_limits_abs_deg"] is None
