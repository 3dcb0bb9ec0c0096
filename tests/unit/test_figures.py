"""The figures say what they show: the scenario and its setting in the title, a run that did not complete marked
with its end state and time, the reference beside the response, altitude up (h = -z) wherever it is drawn. Read
back from the PNG's own Description and from the drawn lines (matplotlib's figure before it is saved)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from f18_sil import plots
from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate


@pytest.fixture(scope="module")
def diverged():
    """The FC1 turn with the surface limits and the plain rate limiter: it diverges at 14.8 s (golden case)."""
    scen = sc.load("paper-fc1-turn", ["actuators.limits=true", "actuators.phase_compensation_s=0", "duration_s=16"])
    res = simulate(scen.config)
    assert res.diverged
    return scen, res


def test_an_aborted_run_says_so_and_when_on_both_pages(diverged, tmp_path):
    scen, res = diverged
    end = ("ABORTED", f"diverged: {res.reason}")
    paths = plots.plot_run(res.as_arrays(), tmp_path, scen.name, scenario=scen.resolved, end=end)
    t_end = res.t_s[-1]
    for p in paths:
        text = Image.open(p).text["Description"]
        lines = text.splitlines()
        assert lines[0].startswith(f"{scen.name}: ")
        assert "design model 0.3x" in lines[1] and "surface limits on" in lines[1] and "sensors none" in lines[1]
        assert lines[2].startswith(f"ABORTED at t = {t_end:.3f} s: diverged: ")
    ok = plots.plot_run(res.as_arrays(), tmp_path / "as-if-completed", scen.name, scenario=scen.resolved,
                        end=("COMPLETED", ""))
    assert all("ABORTED" not in Image.open(p).text["Description"] for p in ok)


def test_the_state_panels_overlay_the_reference_with_altitude_up(diverged, tmp_path, monkeypatch):
    scen, res = diverged
    figs = []
    monkeypatch.setattr(plots.plt, "close", lambda fig: figs.append(fig))
    plots.plot_run(res.as_arrays(), tmp_path, scen.name, scenario=scen.resolved, parallel=False)  # both pages here
    position = figs[0].axes[0]
    lines = {ln.get_label(): ln for ln in position.get_lines()}
    h = lines["h = -z"].get_ydata()
    np.testing.assert_array_equal(h, plots.envelope(res.t_s, -res.x[:, 2])[1])  # altitude up, as in the 3-D panel
    dashed = [ln for ln in position.get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == 3  # x, y, h of the reference
    np.testing.assert_array_equal(dashed[2].get_ydata(), plots.envelope(res.t_s, -res.X1r_ft[:, 2])[1])
    angles = {ln.get_label() for ln in figs[0].axes[1].get_lines()}  # row-major: chi, gamma beside position
    assert {"chi_r", "gamma_r"} <= angles
    path3d = figs[1].axes[-1]
    assert path3d.get_zlabel() == "h = -z [ft]"


def test_a_line_is_its_series_min_max_envelope():
    """plots.envelope against a loop written out: in each run of samples the drawn points are that run's minimum
    and maximum (a chattering series keeps every peak), in time order, with the last sample; at most 2 B + 1
    points; a short series is drawn whole."""
    rng = np.random.default_rng(3)
    n, b = 80_001, 500
    t = np.arange(n) * 1e-3
    y = np.sin(t) + 0.1 * rng.standard_normal(n) * (rng.random(n) < 0.01)  # rare spikes
    te, ye = plots.envelope(t, y, b)
    run = n // b
    want = set()
    for i in range(b):
        seg = y[i * run:(i + 1) * run]
        want |= {i * run + int(np.argmin(seg)), i * run + int(np.argmax(seg))}
    want.add(n - 1)
    idx = sorted(want)
    np.testing.assert_array_equal(te, t[idx])
    np.testing.assert_array_equal(ye, y[idx])
    assert len(ye) <= 2 * b + 1 and ye.max() == y.max() and ye.min() == y.min()
    short = np.arange(100.0)
    assert plots.envelope(short, short, b)[1] is short


def test_the_pages_drawn_on_two_cores_are_the_pages_drawn_in_one_process(diverged, tmp_path):
    """The second page in a forked process (f18_sil.forked) gives the same PNG bytes as both drawn here."""
    scen, res = diverged
    end = ("ABORTED", f"diverged: {res.reason}")
    two = plots.plot_run(res.as_arrays(), tmp_path / "two", scen.name, scenario=scen.resolved, end=end)
    one = plots.plot_run(res.as_arrays(), tmp_path / "one", scen.name, scenario=scen.resolved, end=end,
                         parallel=False)
    assert [p.name for p in two] == [p.name for p in one]
    for a, b in zip(two, one):
        assert a.read_bytes() == b.read_bytes(), a.name
