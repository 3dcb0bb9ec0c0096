"""A node process's end (f18_sil.ros.entry.end_process): once its rclpy context is shut down it ends at once, with
its exit status, its atexit callbacks run and its output flushed, and its DDS participant already gone (no Fast DDS
shared-memory segment of it left behind); a process whose context is still up ends the usual way."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from f18_sil.ros.launch import child_env, domain_lease

SHM = Path("/dev/shm")
SEGMENT = re.compile(r"fastrtps_[0-9a-f]{16}(_el)?")  # a participant's segment (the port files are shared)

NODE = """
import atexit, sys
import rclpy
from std_msgs.msg import String
from f18_sil.ros.entry import end_process
rclpy.init()
node = rclpy.create_node("exit_probe")
pub = node.create_publisher(String, "probe", 10)
atexit.register(lambda: print("atexit callback ran"))
print("buffered, never flushed by hand", end="")
if sys.argv[1] == "shut-down":
    node.destroy_node()
    rclpy.try_shutdown()
rc = end_process(7)
print(f" | end_process returned {rc}")
node.destroy_node()
rclpy.try_shutdown()
sys.exit(rc + 1)
"""


def segments() -> set[str]:
    return {p.name for p in SHM.iterdir() if SEGMENT.fullmatch(p.name)} if SHM.is_dir() else set()


def run_probe(mode: str) -> subprocess.CompletedProcess:
    with domain_lease() as domain:
        return subprocess.run([sys.executable, "-c", NODE, mode], env=child_env(domain), capture_output=True,
                              text=True, timeout=60)


def test_a_shut_down_node_process_ends_at_once_with_its_status_and_output() -> None:
    before = segments()
    r = run_probe("shut-down")
    assert r.returncode == 7, r.stderr
    assert r.stdout == "buffered, never flushed by hand" + "atexit callback ran\n"
    if SHM.is_dir():  # the participant was deleted (and its segment removed) before the process ended
        assert not segments() - before


def test_a_process_whose_context_is_up_ends_the_usual_way() -> None:
    r = run_probe("still-up")
    assert r.returncode == 8, r.stderr  # end_process returned 7, the script went on
    assert r.stdout == "buffered, never flushed by hand | end_process returned 7\natexit callback ran\n"


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm: Fast DDS's shared-memory transport is not in use")
def test_a_launch_leaves_no_participant_segment_behind(tmp_path: Path) -> None:
    before = segments()
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--set", "duration_s=0.1",
                        "--no-plots", "--bag-dir", str(tmp_path), "--timeout", "120"], capture_output=True,
                       text=True, timeout=180, env=dict(os.environ))
    assert r.returncode == 0, r.stdout + r.stderr
    assert not segments() - before
    logs = next(tmp_path.iterdir()) / "logs"
    for role in ("plant", "reference", "outer", "inner", "recorder"):  # each printed its last line before it ended
        assert re.search(rf"f18_{role}: peak_rss_kb=\d+", (logs / f"{role}.log").read_text()), role


def test_the_heap_freeze_turns_the_collector_on() -> None:
    """A node's entry turns the collector off for its start-up; the freeze once the nodes are built turns it on."""
    import gc

    from f18_sil.ros import run

    gc.disable()
    try:
        run.freeze_heap()
        assert gc.isenabled()
    finally:
        gc.unfreeze()
        gc.enable()
