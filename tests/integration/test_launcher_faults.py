"""The launcher under signals and deaths (real launches, one process per node): SIGINT or SIGTERM to the launcher
and the death of a node each end the run ABORTED (exit 3) with every node stopped, the bag closed and classified,
status.json and metrics.json for the recorded prefix, the reason naming what happened; a full disk is exit 3 with
one message and nothing half-written. The times these take are measured by scripts/fault_campaign.py."""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from f18_sil.bag import read_bag, scan


def _children(pid: int) -> list[int]:
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            kids.setdefault(ppid, []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _node_pid(launcher: int, role: str) -> int:
    for pid in _children(launcher):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if re.search(rf"f18-{role}\b", cmd):
            return pid
    raise AssertionError(f"no {role} process under the launcher")


def _launch_and(tmp_path: Path, act, extra: tuple[str, ...] = (),  # type: ignore[no-untyped-def]
                duration_s: float = 40.0) -> tuple[subprocess.CompletedProcess, Path, list[int]]:
    """Launch a run, wait until the plant steps (the bag grows), call ``act(launcher_pid)``, wait for the end."""
    bags = tmp_path / "bags"
    p = subprocess.Popen([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--set",
                          f"duration_s={duration_s}", "--no-plots", "--bag-dir", str(bags), *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    t_end = time.monotonic() + 120
    while time.monotonic() < t_end and p.poll() is None:
        if any(f.stat().st_size > 200_000 for f in bags.glob("*/*.mcap")):
            break
        time.sleep(0.02)
    assert p.poll() is None, "the run ended before the fault"
    kids = _children(p.pid)
    act(p.pid)
    out, _ = p.communicate(timeout=120)
    return subprocess.CompletedProcess(p.args, p.returncode, out, ""), next(bags.iterdir()), kids


def _alive(pids: list[int]) -> list[int]:
    alive = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.append(pid)
    return alive


@pytest.mark.parametrize("sig, layout", [(signal.SIGINT, ()), (signal.SIGTERM, ()), (signal.SIGTERM, ("--composed",))],
                         ids=["SIGINT", "SIGTERM", "SIGTERM-composed"])
def test_a_signal_to_the_launcher_ends_the_run_aborted_with_its_outputs(tmp_path, sig, layout):
    # composed runs about 11x real time: a longer run, so that the signal finds it running
    r, run, kids = _launch_and(tmp_path, lambda pid: os.kill(pid, sig), layout, 400.0 if layout else 40.0)
    assert r.returncode == 3, r.stdout
    assert not _alive(kids), "nodes left running"
    st = json.loads((run / "status.json").read_text())
    assert st["end_state"] == "ABORTED" and signal.Signals(sig).name in st["reason"]
    assert (run / "metrics.json").is_file() and "Traceback" not in r.stdout
    assert scan(run).kind == "COMPLETE"  # closed, with the ABORTED end record
    c = read_bag(run)
    assert c.end_state == "ABORTED" and signal.Signals(sig).name in c.reason
    assert not (run / ".launch").exists()  # the launch's own scratch files are gone


@pytest.mark.parametrize("role", ["inner", "plant"])
def test_a_dead_node_ends_the_run_at_once_naming_it(tmp_path, role):
    r, run, kids = _launch_and(tmp_path, lambda pid: os.kill(_node_pid(pid, role), signal.SIGKILL))
    assert r.returncode == 3, r.stdout
    assert not _alive(kids)
    st = json.loads((run / "status.json").read_text())
    assert f"node {role} died (killed by SIGKILL)" in st["reason"], st
    assert st["launcher_fault"] == f"node {role} died (killed by SIGKILL)"
    assert scan(run).kind == "COMPLETE" and read_bag(run).end_state == "ABORTED"


def test_simulate_on_a_full_disk_exits_3_and_writes_nothing(tmp_path, tmp_path_factory):
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))  # smaller than timeseries.npz

    # the compiled loop's cache is written first, without the limit (on a fresh install numba writes it on the
    # first run; the case under test is the result that cannot be written)
    warm = subprocess.run([sys.executable, "-m", "f18_sil.cli", "simulate", "paper-fc1-turn", "--set",
                           "duration_s=0.01", "--no-plots", "--quiet", "--out",
                           str(tmp_path_factory.mktemp("warm") / "o")], capture_output=True, text=True, timeout=600)
    assert warm.returncode == 0, warm.stderr
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "simulate", "paper-fc1-turn", "--set", "duration_s=5",
                        "--no-plots", "--out", str(out)], capture_output=True, text=True, timeout=300,
                       preexec_fn=limit)
    assert r.returncode == 3, r.stderr
    assert "could not be written" in r.stderr and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []  # neither the result nor its temporary sibling


def test_simulate_that_cannot_write_the_compiled_code_cache_exits_3_in_one_line(tmp_path, tmp_path_factory):
    """The first run after an install or an edit writes numba's cache: an empty cache folder (NUMBA_CACHE_DIR) and a
    20 kB file-size limit make that write fail, before any result exists (numba's just-in-time engine: the
    ahead-of-time module, which writes nothing at run time, is turned off)."""
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    cache = tmp_path_factory.mktemp("numba-cache")
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "simulate", "paper-fc1-turn", "--set", "duration_s=1",
                        "--no-plots", "--out", str(out)], capture_output=True, text=True, timeout=600,
                       preexec_fn=limit, env=dict(os.environ, NUMBA_CACHE_DIR=str(cache), F18_SIL_NATIVE="0"))
    assert r.returncode == 3, r.stderr
    assert "Traceback" not in r.stderr and "could not be written" in r.stderr and "File too large" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_signal_to_simulate_aborts_it_and_leaves_nothing(tmp_path):
    out = tmp_path / "o"
    p = subprocess.Popen([sys.executable, "-m", "f18_sil.cli", "simulate", "paper-fc1-turn", "--engine", "reference",
                          "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)  # imports and the first simulated seconds of the readable engine (80 s take far longer)
    assert p.poll() is None, "the run ended before the signal"
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 3 and "ABORTED" in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []  # no result and no temporary sibling
