"""Progress on stderr: a line at every 10% in a log, a bar with the rate and the time left on a terminal, nothing
with --quiet; and the commands that take long report it."""

from __future__ import annotations

import io
import re

from f18_sil.progress import Progress


def test_a_log_gets_one_line_at_every_tenth():
    out = io.StringIO()
    with Progress(250, "campaign", "runs", stream=out, tty=False) as p:
        for i in range(251):
            p.update(i)
    lines = out.getvalue().splitlines()
    assert [int(re.match(r"campaign: (\d+)%", ln).group(1)) for ln in lines] == list(range(10, 101, 10))
    assert lines[-1].startswith("campaign: 100% (250/250 runs), ") and lines[-1].endswith(" 0:00 left")


def test_a_run_that_stops_early_says_where():
    out = io.StringIO()
    with Progress(80.0, "run", "sim s", stream=out, tty=False) as p:
        p.update(37.2)
    assert out.getvalue().splitlines()[-1].startswith("run: 46% (37.2/80 sim s)")


def test_a_terminal_gets_a_redrawn_bar_with_rate_and_time_left():
    out = io.StringIO()
    p = Progress(1000, "replay", "msgs", stream=out, tty=True)
    for i in range(1001):
        p.update(i)
    p.close()
    text = out.getvalue()
    # redrawn in place (carriage returns), at most ten times a second plus the first and the last
    assert 2 <= text.count("\r") <= 4 and text.endswith("\n")
    last = text.rsplit("\r", 1)[1]
    assert "[" + "#" * 30 + "] 100.0%" in last and "msgs/s" in last and "elapsed, 0:00 left" in last


def test_quiet_writes_nothing():
    out = io.StringIO()
    with Progress(10, "x", stream=out, tty=False, quiet=True) as p:
        for i in range(11):
            p.update(i)
    assert out.getvalue() == ""


def test_simulate_continuous_reports_its_steps_unless_quiet(tmp_path, capsys):
    from f18_sil.cli import main

    base = ["simulate", "paper-fc1-turn", "--mode", "continuous", "--set", "duration_s=0.5", "--no-plots"]
    assert main(base + ["--out", str(tmp_path / "a")]) == 0
    tenths = re.findall(r"^simulate: (\d+)% \(\d+/1000 steps\)", capsys.readouterr().err, re.M)
    assert tenths == [str(p) for p in range(10, 101, 10)]
    assert main(base + ["--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert "simulate:" not in capsys.readouterr().err


def test_the_launchers_progress_calls_on_start_once_when_the_first_step_is_reported(tmp_path):
    """f18_sil.ros.launch.RunProgress: ``on_start`` (the figures' import during a lockstep run) runs at the first
    step the plant reports (step 0, once the plant is set up), not before, and once."""
    from types import SimpleNamespace

    from f18_sil.ros.launch import RunProgress

    setup = SimpleNamespace(work_dir=tmp_path, manifest={"dt_ns": 1_000_000}, run_id="r",
                            scenario=SimpleNamespace(config=SimpleNamespace(duration_s=1.0)))
    calls = []
    bar = RunProgress(setup, quiet=True, on_start=lambda: calls.append(1))
    bar.poll()
    assert calls == []  # no progress file yet: the nodes are still starting
    (tmp_path / "progress").write_text("0 1000\n")
    bar.poll()
    (tmp_path / "progress").write_text("500 1000\n")
    bar.poll()
    bar.close()
    assert calls == [1]
