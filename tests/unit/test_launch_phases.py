"""scripts/launch_phases.py: the phases of a launch from its processes' records, on records whose times are known,
and the tracer itself on a child process whose imports and calls are known."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "launch_phases", Path(__file__).resolve().parents[2] / "scripts" / "launch_phases.py")
launch_phases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(launch_phases)


def _rec(role, started, exit_, spin=None, publishes=None, calls=None, imports=None, cpu=1.0):
    return {"role": role, "started": started, "site": started + 0.05, "exit": exit_, "cpu_s": cpu,
            "imports": imports or {}, "calls": {**({"spin_until": [(spin, exit_ - 0.1)]} if spin else {}),
                                                **(calls or {})},
            "first_publish": {k: v[0] for k, v in (publishes or {}).items()},
            "last_publish": {k: v[1] for k, v in (publishes or {}).items()}}


def test_phases_cover_the_command_from_start_to_exit():
    t0 = 1000.0
    records = [
        _rec("launcher", t0, t0 + 9.0, calls={"launch_processes": [(t0 + 1.0, t0 + 6.0)],
                                              "read_bag": [(t0 + 6.1, t0 + 6.3)], "bag_metrics": [(t0 + 6.3, t0 + 6.4)],
                                              "plot_run": [(t0 + 7.0, t0 + 8.5)]},
             imports={"matplotlib": 0.5, "numpy": 0.1}),
        _rec("recorder", t0 + 1.0, t0 + 5.5, publishes={"/f18/run_status": (t0 + 2.0, t0 + 2.0)}),
        _rec("outer", t0 + 1.1, t0 + 5.9, spin=t0 + 3.5),
        _rec("plant", t0 + 1.2, t0 + 5.8, spin=t0 + 4.0, publishes={"/f18/state": (t0 + 4.5, t0 + 5.0)}),
    ]
    out = launch_phases.phases(records)
    got = dict(out["phases"])
    assert out["whole_s"] == pytest.approx(9.0)
    assert sum(got.values()) == pytest.approx(9.0)  # the spans tile the command
    assert list(got.values()) == pytest.approx([1.0,  # to the first node process's start
                                                3.0,  # to the last node set up (the plant's spin at 4.0)
                                                0.5, 0.5,  # to the first step, the loop
                                                1.0,  # to the end of launch_processes
                                                0.4,  # the bag read and its metrics
                                                2.1,  # from the metrics to the last figure (plot_run's end)
                                                0.5])  # the rest: 9.0 - 8.5
    rows = {p["process"]: p for p in out["processes"]}
    assert rows["recorder"]["set_up_at_s"] == pytest.approx(2.0)  # no spin_until: its first publish
    assert rows["plant"]["started_s"] == pytest.approx(1.2) and rows["launcher"]["set_up_at_s"] is None
    assert list(rows["launcher"]["imports_s"]) == ["matplotlib", "numpy"]  # the largest first


def test_a_launch_without_a_state_is_refused():
    t0 = 0.0
    records = [_rec("launcher", t0, 3.0), _rec("plant", 1.0, 2.0, spin=1.5)]
    with pytest.raises(ValueError, match="no state"):
        launch_phases.phases(records)


@pytest.mark.parametrize("argv, role", [
    (["/v/bin/f18-plant", "--ros-args"], "plant"),
    (["/v/bin/f18-recorder", "--manifest", "m.yaml"], "recorder"),
    (["-m", "group", "--group", "outer,inner"], "outer+inner"),
    (["/x/f18_sil/cli.py", "launch"], "launcher"),
])
def test_role_of_a_command_line(argv, role):
    assert launch_phases.role_of(argv) == role


def test_the_tracer_times_what_a_process_imports_and_calls(tmp_path):
    """A child with the tracer on its path: its record holds the watched imports (yaml is not imported by the
    interpreter itself), a timed f18_sil call, and an exit after its start."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(launch_phases.SITECUSTOMIZE)
    events = tmp_path / "events"
    events.mkdir()
    root = Path(__file__).resolve().parents[2]
    code = ("import yaml\nfrom f18_sil.core import preflight\nimport f18_sil.core.preflight as p\n"
            "assert p.check_reference.__name__ == 'timed'\n")
    env = dict(os.environ, F18_PHASES_DIR=str(events),
               PYTHONPATH=os.pathsep.join([str(site), str(root), os.environ.get("PYTHONPATH", "")]))
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=120)
    (rec_file,) = events.glob("*.json")
    rec = json.loads(rec_file.read_text())
    assert rec["imports"]["yaml"] > 0 and rec["imports"]["f18_sil"] > 0
    assert rec["exit"] > rec["site"] >= rec["started"] - 0.02  # /proc's start is in clock ticks (10 ms)
    assert rec["cpu_s"] > 0
