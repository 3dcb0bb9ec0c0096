"""The scheduling a launch gives its plant and controller processes (f18_sil.ros.launch): the priority each mode
asks for, and the check that the OS grants it, against the kernel's own rule (a process without CAP_SYS_NICE may
take SCHED_FIFO up to its RLIMIT_RTPRIO, no higher)."""

import os
import shutil
import subprocess
import sys

import pytest

from f18_sil.ros.launch import RT_PRIORITY_LOCKSTEP, RT_PRIORITY_REAL_TIME, rt_priority_allowed, rt_priority_of
from f18_sil.ros.nodes.stats import thread_scheduling
from f18_sil.ros.run import FASTDDS_RECEIVE_THREAD, fifo_threads


def test_each_mode_has_its_default_and_an_explicit_priority_wins():
    assert RT_PRIORITY_REAL_TIME == 50 and RT_PRIORITY_LOCKSTEP == 1
    assert rt_priority_of(None, real_time=False) == 1 and rt_priority_of(None, real_time=True) == 50
    assert rt_priority_of(None, real_time=False, composed=True) == 0
    assert rt_priority_of(None, real_time=True, composed=True) == 50
    assert rt_priority_of(0, real_time=False) == 0 and rt_priority_of(7, real_time=True) == 7
    assert rt_priority_of(3, real_time=False, composed=True) == 3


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


#: the threads of a node process as Fast DDS 2.14, rclpy and Python name them (read from a plant's /proc)
NODE_THREADS = {100: "f18-plant", 101: "f18-plant", 102: "f18-plant", 110: "dds.shm.wdog", 111: "dds.ev.0",
                112: "dds.shm.7669", 113: "dds.udp.7668", 114: "dds.udp.7669", 115: "dds.asyn.0.0",
                116: "dds.shm.7003", 117: "dds.udp.7003", 118: "f18-plant"}


def test_the_loops_threads_are_the_caller_and_fastdds_receive_threads():
    assert fifo_threads(NODE_THREADS, caller=100) == {100, 112, 113, 114, 116, 117}
    assert fifo_threads(NODE_THREADS, caller=999) == {112, 113, 114, 116, 117}  # a caller not among them
    other_rmw = {100: "f18-plant", 101: "recvUC", 102: "tev"}  # no Fast DDS name: none can be told apart
    assert fifo_threads(other_rmw, caller=100) == set(other_rmw)


CHILD = """
import os, sys, rclpy
from f18_sil.ros.run import raise_priority
rclpy.init(domain_id={domain})
node = rclpy.create_node("rt_probe", namespace="/f18")
node.create_publisher(__import__("std_msgs.msg").msg.Float64, "probe", 10)
print("priority", raise_priority())
for tid in sorted(os.listdir("/proc/self/task"), key=int):
    name = open(f"/proc/self/task/{{tid}}/comm").read().strip()
    fifo = os.sched_getscheduler(int(tid)) == os.SCHED_FIFO
    print(tid, name, os.sched_getparam(int(tid)).sched_priority if fifo else 0, int(tid) == os.getpid())
"""


@pytest.mark.skipif(not os.path.isdir("/proc/self/task") or rt_priority_allowed(1) is not None,
                    reason="needs /proc and the right to SCHED_FIFO (root or RLIMIT_RTPRIO)")
def test_a_node_process_runs_its_main_and_receive_threads_at_sched_fifo_and_no_other():
    """raise_priority in a process with a real DDS participant, each thread's policy read back from the kernel:
    the main thread and every Fast DDS receive thread at the priority asked for; the asynchronous writer, the event
    thread, the watchdog and rclpy's threads time-shared."""
    from f18_sil.ros.launch import domain_lease

    with domain_lease() as domain:
        env = dict(os.environ, F18_RT_PRIORITY="3", ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        r = subprocess.run([sys.executable, "-c", CHILD.format(domain=domain)], capture_output=True, text=True,
                           timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.split("\n")
    assert lines[0] == "priority 3"
    threads = [line.split() for line in lines[1:] if line]
    names = {name for _, name, _, _ in threads}
    assert any(n.startswith("dds.shm.") and n != "dds.shm.wdog" for n in names), names  # the test can fail
    assert any(n.startswith("dds.asyn.") for n in names) and "dds.ev.0" in names, names
    for tid, name, prio, main in threads:
        loop = main == "True" or FASTDDS_RECEIVE_THREAD.fullmatch(name) is not None
        assert int(prio) == (3 if loop else 0), (tid, name, prio)
