"""Monte-Carlo campaigns: reproducible per run, independent of the worker count, bad input refused."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from f18_sil.core import scenario as sc
from f18_sil.core.campaign import CampaignSpec, draw_factors, run_campaign, run_one
from f18_sil.core.errors import ScenarioError
from f18_sil.core.metrics import Acceptance

PAPER_TURN = Acceptance("paper", True)

NAMES = ("C_Lalpha", "C_LV", "C_Dalpha", "C_DV", "C_Qbeta", "C_QV")


def test_draws_are_per_run_and_in_range():
    a = draw_factors(7, 3, NAMES, (0.3, 1.7))
    assert a == draw_factors(7, 3, NAMES, (0.3, 1.7))  # the same run, drawn again
    assert a != draw_factors(7, 4, NAMES, (0.3, 1.7))
    assert list(a) == list(NAMES) and all(0.3 <= v <= 1.7 for v in a.values())


def test_campaign_is_independent_of_the_worker_count_and_each_run_reproduces_alone():
    cfg = sc.load("paper-fc1-turn", ["duration_s=12"]).config  # past the maneuver start at 10 s
    one = run_campaign(cfg, PAPER_TURN, CampaignSpec(runs=4, seed=5, workers=1), NAMES)
    two = run_campaign(cfg, PAPER_TURN, CampaignSpec(runs=4, seed=5, workers=2), NAMES)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in one["runs"]]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in two["runs"]]
    alone = run_one(cfg, PAPER_TURN, 5, 2, NAMES, (0.3, 1.7))
    assert alone["metrics"] == one["runs"][2]["metrics"] and alone["factors"] == one["runs"][2]["factors"]
    # the draw really changes the design model: different runs, different errors
    assert one["runs"][0]["metrics"]["max_abs_error_ft"] != one["runs"][1]["metrics"]["max_abs_error_ft"]
    assert one["summary"]["runs"] == 4 and one["summary"]["completed"] == 4


@pytest.mark.parametrize("kwargs, field", [({"runs": 0}, "campaign.runs"),
                                           ({"runs": 3, "factor_range": (0.0, 1.0)}, "campaign.factor_range"),
                                           ({"runs": 3, "factor_range": (1.5, 1.0)}, "campaign.factor_range"),
                                           ({"runs": 3, "workers": -1}, "campaign.workers")])
def test_bad_campaign_spec_names_the_field(kwargs, field):
    with pytest.raises(ScenarioError, match=field):
        CampaignSpec(**kwargs)


def test_campaign_cli_writes_csv_and_summary_and_refuses_bad_input(tmp_path):
    out = tmp_path / "c"
    cmd = [sys.executable, "-m", "f18_sil.cli", "campaign", "paper-fc2-turn", "--runs", "2", "--workers", "1",
           "--set", "duration_s=2", "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = (out / "campaign.csv").read_text().splitlines()
    assert len(lines) == 3 and lines[0].startswith("index,end_state,accepted,factor_C_Lalpha")
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == 2 and s["coefficients"] == list(NAMES)
    bad = subprocess.run(cmd[:-2] + ["--coefficients", "C_Lnope", "--out", str(tmp_path / "d")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "C_Lnope" in bad.stderr and not (tmp_path / "d").exists()


def test_a_runs_draw_as_scenario_keys_is_the_same_design_model():
    """uncertainty.factors (what ``campaign --launch`` passes each launch) builds run i's design model exactly as
    the in-process campaign scales it; bad lists are refused, naming the key."""
    from dataclasses import astuple

    from f18_sil.ros.graph_campaign import run_overrides

    base = sc.load("paper-fc1-turn", [])
    f = draw_factors(5, 2, NAMES, (0.3, 1.7))
    want = base.config.truth.scaled_each(f)
    got = sc.load("paper-fc1-turn", run_overrides(NAMES, f)).config.nominal_outer
    assert astuple(got)[1:] == astuple(want)[1:]  # every coefficient bit for bit (the first field is the name)
    assert got != base.config.nominal_outer
    with pytest.raises(ScenarioError, match=r"uncertainty.factors.*one per uncertainty.coefficients entry"):
        sc.load("paper-fc1-turn", [f"uncertainty.coefficients=[{', '.join(NAMES)}]", "uncertainty.factors=[0.5]"])
    with pytest.raises(ScenarioError, match=r"uncertainty.factors\[1\]"):
        sc.load("paper-fc1-turn", ["uncertainty.coefficients=[C_LV, C_DV]", "uncertainty.factors=[0.5, -1]"])


def test_campaign_csv_holds_what_the_realistic_rule_reads(tmp_path):
    """With sensors, each row has the error as navigated, the chatter and the time on maximum thrust, the values of
    the run's own metrics (run_one alone), so the acceptance can be checked from the table."""
    from f18_sil.core.metrics import acceptance_of

    out = tmp_path / "r"
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "campaign", "realistic-fc1-turn", "--runs", "2",
                        "--workers", "1", "--set", "duration_s=2", "--out", str(out), "--no-plots", "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    import csv

    rows = list(csv.DictReader((out / "campaign.csv").read_text().splitlines()))
    scen = sc.load("realistic-fc1-turn", ["duration_s=2"])
    alone = run_one(scen.config, acceptance_of(scen.resolved), 1, 1, NAMES, (0.3, 1.7))
    m = alone["metrics"]
    row = rows[1]
    assert [float(row[f"max_abs_tracking_error_{a}_ft"]) for a in "xyz"] == [float(f"{v:.6g}") for v in
                                                                               m["max_abs_tracking_error_ft"]]
    assert [float(row[f"chatter_{s}_deg_s"]) for s in "are"] == [float(f"{v:.6g}") for v in m["chatter_deg_per_s"]]
    assert float(row["max_thrust_s"]) == m["thrust_limit_s"][1]
    assert json.loads((out / "summary.json").read_text())["acceptance"].startswith("realistic:")


def test_a_reused_series_buffer_gives_what_fresh_series_give():
    """f18_sil.core.loop.SeriesBuffer against Series.empty: a shorter run after a longer one gets the first rows of
    the same memory (C-contiguous, as the compiled loop takes them), not filled again, and its result equals a fresh
    run's."""
    import numpy as np

    from f18_sil.core.closed_loop import SERIES, schedule_of, simulate_multirate
    from f18_sil.core.loop import ReferenceSeries, Series, SeriesBuffer

    buf = SeriesBuffer()
    long_cfg = sc.load("paper-fc1-turn", ["duration_s=1.0"]).config
    short_cfg = sc.load("paper-fc1-helix", ["duration_s=0.5", "maneuver.t_start_s=0.1"]).config
    long_run = simulate_multirate(long_cfg, "fast", buf)
    rows = buf.series(501, ReferenceSeries.empty(schedule_of(short_cfg)))
    for a, b in zip(rows, Series.empty(501)):
        assert a.shape == b.shape and a.flags.c_contiguous
    np.testing.assert_array_equal(rows.x, long_run.x[:501])  # the long run's rows, as it left them
    reused = simulate_multirate(short_cfg, "fast", buf)
    alone = simulate_multirate(short_cfg, "fast")
    assert reused.reason == alone.reason and reused.t_final_s == alone.t_final_s
    for name in SERIES:
        np.testing.assert_array_equal(getattr(reused, name), getattr(alone, name), err_msg=name)
    assert len(buf.series(2001, ReferenceSeries.empty(schedule_of(long_cfg)._replace(n_steps=2000))).t_s) == 2001


def test_the_runs_of_a_buffer_share_a_reference_only_where_its_inputs_are_the_same():
    """SeriesBuffer.reference: a campaign's second run (other design-model factors) takes the first run's reference
    (the same arrays, not made again) and gives what a run alone gives; another maneuver, another duration, another
    start of the reference or another engine makes its own; each run gives what it gives alone."""
    import dataclasses

    import numpy as np

    from f18_sil.core.closed_loop import SERIES, simulate_multirate
    from f18_sil.core.loop import SeriesBuffer

    buf, made = SeriesBuffer(), []
    keep = buf.reference
    buf.reference = lambda key, make: keep(key, lambda: made.append(key) or make())  # type: ignore[method-assign]
    base = sc.load("paper-fc1-turn", ["duration_s=1.0", "maneuver.t_start_s=0.2"]).config
    x1r = simulate_multirate(base, "fast", buf).X1r_ft
    helix = ["duration_s=0.5", "maneuver.t_start_s=0.2"]
    aircraft = ["maneuver.t_start_s=0.05", "initial.reference=aircraft", "initial.dz_ft=20"]
    runs = [(dataclasses.replace(base, nominal_outer=base.truth.scaled_each({"C_Lalpha": 1.4}, "*t")), "fast", False),
            (sc.load("paper-fc1-helix", ["duration_s=1.0", "maneuver.t_start_s=0.2"]).config, "fast", True),
            (sc.load("paper-fc1-helix", helix).config, "fast", True),
            (sc.load("paper-fc1-helix", helix + ["initial.reference=aircraft", "initial.dz_ft=20"]).config, "fast",
             True),
            (sc.load("paper-fc1-helix", ["duration_s=0.1"] + aircraft).config, "fast", True),
            (sc.load("paper-fc1-helix", ["duration_s=0.1"] + aircraft).config, "reference", True),
            (sc.load("paper-fc1-helix", ["duration_s=0.1"] + aircraft).config, "reference", False)]
    for cfg, engine, new in runs:
        before = len(made)
        res = simulate_multirate(cfg, engine, buf)
        assert len(made) == before + new, (cfg.duration_s, cfg.reference_start, engine)
        if (cfg, engine) == runs[0][:2]:
            assert np.shares_memory(res.X1r_ft, x1r)
        alone = simulate_multirate(cfg, engine)
        for name in SERIES:
            np.testing.assert_array_equal(getattr(res, name), getattr(alone, name), err_msg=name)


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("case", [["duration_s=2"],
                                  ["actuators.limits=true", "actuators.phase_compensation_s=0", "duration_s=16"]],
                         ids=["completed", "aborted"])
def test_the_loop_writes_every_value_of_every_row_it_returns(case, engine):
    """What lets SeriesBuffer leave its memory as the last run left it: in a buffer whose every value is a sentinel,
    a run (one that completes, one that the envelope ends at 14.8 s) leaves none in the rows it returns."""
    from f18_sil.core.closed_loop import SERIES, schedule_of, simulate_multirate
    from f18_sil.core.loop import ReferenceSeries, SeriesBuffer

    sentinel = 7.0e300
    cfg = sc.load("paper-fc1-turn", case).config
    buf = SeriesBuffer()
    for a in buf.series(schedule_of(cfg).n_steps + 1, ReferenceSeries.empty(schedule_of(cfg))):  # the run's rows
        a.fill(sentinel)
    res = simulate_multirate(cfg, engine, buf)
    assert res.diverged == (len(case) > 1)
    for name in SERIES:
        a = getattr(res, name)
        assert len(a) and not (a == sentinel).any(), name
