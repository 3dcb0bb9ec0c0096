"""The scheduling a launch gives its plant and controller processes (f18_sil.ros.launch): the priority each mode
asks for, and the check that the OS grants it, against the kernel's own rule (a process without CAP_SYS_NICE may
take SCHED_FIFO up to its RLIMIT_RTPRIO, no higher)."""

import os
import shutil
import subprocess
import sys

import pytest

from f18_sil.ros.launch import RT_PRIORITY_REAL_TIME, rt_priority_allowed, rt_priority_of
from f18_sil.ros.nodes.stats import thread_scheduling


def test_each_mode_has_its_default_and_an_explicit_priority_wins():
    assert RT_PRIORITY_REAL_TIME == 50
    assert rt_priority_of(None, real_time=False) == 0 and rt_priority_of(None, real_time=True) == 50
    assert rt_priority_of(0, real_time=False) == 0 and rt_priority_of(7, real_time=True) == 7


def test_this_thread_reads_as_time_shared():
    """The test process itself is time-shared (SCHED_OTHER): what the plant reports in its loop timing then."""
    assert os.sched_getscheduler(0) != os.SCHED_FIFO
    assert thread_scheduling() == "time-shared"


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("capsh") is None,
                    reason="needs root (whose CAP_SYS_NICE capsh drops) and capsh")
def test_the_check_follows_the_kernels_rule_without_cap_sys_nice():
    """Without CAP_SYS_NICE (capsh drops it) a priority up to RLIMIT_RTPRIO is granted and one above it refused,
    with the OS's reason and the limit (the check forks a child that tries it; the process that asks stays
    time-shared); with the capability (root here) any priority is granted."""
    code = ("import os, resource; from f18_sil.ros.launch import rt_priority_allowed as a; "
            "n = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]; "
            "print(n); print(repr(a(n) if n else None)); print(repr(a(n + 1) if n < 99 else 'over 99')); "
            "print(os.sched_getscheduler(0) == os.SCHED_FIFO)")
    r = subprocess.run(["capsh", "--drop=cap_sys_nice", "--", "-c", f'exec "{sys.executable}" -c "{code}"'],
                       capture_output=True, text=True, timeout=120, cwd=os.getcwd())
    assert r.returncode == 0, r.stderr
    limit, at, above, fifo_here = r.stdout.split("\n")[:4]
    assert at == "None"
    if int(limit) < 99:
        assert (f"SCHED_FIFO priority {int(limit) + 1} refused (Operation not permitted" in above
                and f"RLIMIT_RTPRIO is {limit}" in above), above
    assert fifo_here == "False"
    assert rt_priority_allowed(99) is None  # root, with the capability
