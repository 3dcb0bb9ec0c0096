"""scripts/thread_profile.py: the threads of a process tree read from /proc, on a child whose threads and wake-ups
are known (a thread named as Fast DDS names its event thread, woken a known number of times), and the table's
rates on snapshots whose counts are known."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "thread_profile", Path(__file__).resolve().parents[2] / "scripts" / "thread_profile.py")
thread_profile = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(thread_profile)

#: a node-like child: a thread named dds.ev.0 that sleeps 1 ms 200 times (each sleep a voluntary switch), then waits
#: for the process's end
CHILD = r"""
import ctypes, sys, threading, time
def events():
    ctypes.CDLL(None).prctl(15, b"dds.ev.0", 0, 0, 0)  # PR_SET_NAME, as Fast DDS names its threads
    ready.set()
    go.wait()
    for _ in range(200):
        time.sleep(0.001)
    done.set()
    threading.Event().wait()  # alive until the process exits
ready, go, done = threading.Event(), threading.Event(), threading.Event()
threading.Thread(target=events, daemon=True).start()
ready.wait()
print("ready", flush=True)
sys.stdin.readline()
go.set()
done.wait()
print("done", flush=True)
sys.stdin.readline()
"""


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux's /proc")
def test_a_process_tree_s_threads_are_found_by_role_and_kind_and_their_wake_ups_counted():
    child = subprocess.Popen([sys.executable, "-c", CHILD, "f18-plant"], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        before = thread_profile.snapshot(os.getpid())
        child.stdin.write("go\n")
        child.stdin.flush()
        assert child.stdout.readline().strip() == "done"
        after = thread_profile.snapshot(os.getpid())
    finally:
        child.stdin.close()
        child.wait(timeout=10)
    mine = {k: v for k, v in after.items() if k[0] == "plant"}  # the child's role, from its argv
    kinds = {v[0] for v in mine.values()}
    assert kinds == {"Fast DDS timed events", "main thread (the executor, the Python)"}
    (ev,) = [k for k, v in mine.items() if v[0] == "Fast DDS timed events"]
    woken = after[ev][1] - before[ev][1]
    assert 200 <= woken <= 260  # each of its 200 sleeps, and little else
    assert child.pid in {k[1] for k in mine} and os.getpid() not in {k[1] for k in mine}


def test_the_table_gives_rates_a_second_and_per_inner_step():
    a = {("plant", 1): ("main thread (the executor, the Python)", 100, 10, 50),
         ("plant", 2): ("Fast DDS timed events", 0, 0, 0),
         ("inner", 3): ("Fast DDS shared-memory receive", 0, 0, 0),
         ("inner", 4): ("Fast DDS shared-memory receive", 5, 0, 0)}
    tick = os.sysconf("SC_CLK_TCK")
    b = {("plant", 1): ("main thread (the executor, the Python)", 2100, 1010, 50 + tick),  # one CPU second
         ("plant", 2): ("Fast DDS timed events", 4000, 0, 0),
         ("inner", 3): ("Fast DDS shared-memory receive", 1000, 0, 0),
         ("inner", 4): ("Fast DDS shared-memory receive", 1005, 0, 0),
         ("inner", 5): ("Fast DDS shared-memory receive", 9999, 0, 0)}  # began within the window: left out
    lines = thread_profile.table(a, b, 2.0, 1000.0).splitlines()
    rows = {tuple(c.strip() for c in line.strip("|").split("|")[:2]): [c.strip() for c in line.strip("|").split("|")]
            for line in lines[2:]}
    assert rows[("plant", "Fast DDS timed events (1)")][2:] == ["2,000", "0", "0", "4.00"]
    assert rows[("inner", "Fast DDS shared-memory receive (2)")][2:] == ["1,000", "0", "0", "2.00"]
    assert rows[("plant", "main thread (the executor, the Python) (1)")][2:] == ["1,000", "500", "50", "2.00"]
    assert rows[("**all**", "")][2:] == ["4,000", "500", "50", "8.0"]
    assert lines[2].startswith("| plant | Fast DDS timed events")  # the busiest first
