"""Listener delivery (f18_sil.ros.delivery): a loop input's messages, sent from another process, are taken in the
Fast DDS thread that received them, under the process's callback lock, in order, with their publisher's GID
checked; a write that finds its history full there joins a backlog that the main loop writes out, instead of
waiting for acknowledgements that only the waiting thread could read; a callback's exception reaches the main
loop."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest

from f18_sil.ros import delivery, identity
from f18_sil.ros.launch import child_env, domain_lease

pytestmark = pytest.mark.skipif(bool(identity.unavailable()), reason=identity.unavailable() or "")

# The other process: "source N" publishes N numbered messages on /tl/state once matched, then three from a second
# publisher (not announced); "sink M" publishes one message on /tl/state, then counts /tl/surface_cmd in order;
# "flood S" publishes on /tl/state and /tl/surface_cmd as fast as it can for S seconds.
HELPER = r'''
import sys, time, rclpy
from rclpy.experimental import EventsExecutor
from std_msgs.msg import Float64MultiArray
from f18_sil.ros import identity, interfaces as itf
role, n = sys.argv[1], int(sys.argv[2])
rclpy.init()
ex = EventsExecutor()
node = rclpy.create_node("helper", namespace="/tl")
ex.add_node(node)
pub = node.create_publisher(Float64MultiArray, "state", itf.LOCKSTEP_QOS)
print("GID", identity.publisher_gid(pub), flush=True)
got = []
if role == "sink":
    node.create_subscription(Float64MultiArray, "surface_cmd", lambda m: got.append(m.data[0]), itf.LOCKSTEP_QOS)
t_end = time.monotonic() + 20
while pub.get_subscription_count() < 1 and time.monotonic() < t_end:
    ex.spin_once(timeout_sec=0.02)
while len(node.get_publishers_info_by_topic("/tl/surface_cmd")) < (1 if role == "sink" else 0) \
        and time.monotonic() < t_end:
    ex.spin_once(timeout_sec=0.02)
time.sleep(0.3)  # the reader's side of the match
msg = Float64MultiArray()
if role == "flood":
    other = node.create_publisher(Float64MultiArray, "surface_cmd", itf.LOCKSTEP_QOS)
    print("FLOODING", flush=True)
    msg.data = [1.0]
    t_stop = time.monotonic() + n
    while time.monotonic() < t_stop:
        for p in (pub, other):
            try:
                p.publish(msg)
            except Exception:  # a full history (the reader went): go on until the time is up
                time.sleep(0.001)
elif role == "source":
    rogue = node.create_publisher(Float64MultiArray, "state", itf.LOCKSTEP_QOS)
    for i in range(n):
        msg.data = [float(i)]
        pub.publish(msg)
    while rogue.get_subscription_count() < 1 and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.02)
    time.sleep(0.3)
    for _ in range(3):
        msg.data = [-1.0]
        rogue.publish(msg)
    for p in (pub, rogue):
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
else:
    msg.data = [0.0]
    pub.publish(msg)
    while len(got) < n and time.monotonic() < t_end + 40:
        ex.spin_once(timeout_sec=0.05)
    print("GOT", len(got), "ORDERED", got == [float(i) for i in range(n)], flush=True)
'''


@pytest.fixture
def listener_process():
    """This process in listener delivery for the test (the node's own process would be), restored after."""
    was = delivery.listener()
    delivery.use_listener(True)
    yield
    delivery.use_listener(was)  # and a fault of the test dropped


def _helper(role: str, n: int, domain: int) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", HELPER, role, str(n)], env=child_env(domain),
                            stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline() if proc.stdout else ""
    assert line.startswith("GID "), line
    proc.gid = line.split()[1]  # type: ignore[attr-defined]
    return proc


def _node(domain: int):  # type: ignore[no-untyped-def]
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    return ctx, rclpy.create_node("listener", namespace="/tl", context=ctx)


def test_messages_from_another_process_are_taken_in_the_receive_thread_in_order_and_checked(listener_process):
    from std_msgs.msg import Float64MultiArray

    from f18_sil.ros import interfaces as itf

    n = 2000
    seen: list[tuple[int, bool, float]] = []
    calls_here: list[int] = []  # what the thread's own state (a threading.local) counted before each call
    refused: list[str] = []
    with domain_lease() as domain:
        helper = _helper("source", n, domain)
        ctx, node = _node(domain)
        try:
            pubs = identity.Publishers()
            pubs.announce({"role": "plant", "publishers": {"/tl/state": helper.gid}})
            pubs.freeze()  # the run has started: a publisher not announced is refused
            from rclpy.serialization import deserialize_message

            mine = threading.local()

            def on(raw: bytes) -> None:
                value = deserialize_message(raw, Float64MultiArray).data[0]
                seen.append((threading.get_ident(), delivery.LOCK._is_owned(), value))  # type: ignore[attr-defined]
                calls_here.append(getattr(mine, "calls", 0))
                mine.calls = getattr(mine, "calls", 0) + 1

            sub = identity.ListenerSubscription(node, Float64MultiArray, "state", on, itf.LOCKSTEP_QOS, pubs,
                                                lambda _t, gid, _k: refused.append(gid))
            assert sub.get_publisher_count() >= 0
            sub.start()
            t_end = time.monotonic() + 30
            while (len(seen) < n or len(refused) < 3) and time.monotonic() < t_end:
                time.sleep(0.01)
                delivery.raise_fault()
            helper.wait(timeout=20)
            sub.destroy()
        finally:
            helper.kill()
            node.destroy_node()
            ctx.try_shutdown()
    assert [v for _, _, v in seen] == [float(i) for i in range(n)]  # every message, in order, none of the rogue's
    assert all(owned for _, owned, _ in seen)  # under the process's callback lock
    assert threading.get_ident() not in {t for t, _, _ in seen}  # not in this (the main) thread
    # the receive thread's Python state lives from one call to the next (ctypes would make one per call)
    assert calls_here[-1] == sum(1 for t, _, _ in seen if t == seen[-1][0]) - 1
    assert len(refused) == 3 and helper.gid not in refused and sub.refused[refused[0]] == 3


def test_a_write_that_finds_its_history_full_in_a_listener_callback_is_written_out_by_the_main_loop(
        listener_process):
    """5000 samples fill a KEEP_ALL writer here (the writer's default resource limit). Writing 6000 in one callback
    of the receive thread: without the backlog the 5001st write fails after the writer's blocking time, and again
    each retry, since the acknowledgements that would free the history wait for that very thread."""
    from std_msgs.msg import Float64MultiArray

    from f18_sil.ros import interfaces as itf

    m = 6000
    longest_backlog = [0]
    with domain_lease() as domain:
        helper = _helper("sink", m, domain)
        ctx, node = _node(domain)
        try:
            out = itf.BlockingPublisher(node.create_publisher(Float64MultiArray, "surface_cmd", itf.LOCKSTEP_QOS),
                                        timeout_s=5.0)
            pubs = identity.Publishers()
            pubs.announce({"role": "plant", "publishers": {"/tl/state": helper.gid}})

            def on(_raw: bytes) -> None:
                msg = Float64MultiArray()
                for i in range(m):
                    msg.data = [float(i)]
                    out.publish(msg)
                longest_backlog[0] = len(out.backlog)

            sub = identity.ListenerSubscription(node, Float64MultiArray, "state", on, itf.LOCKSTEP_QOS, pubs)
            sub.start()
            t_end = time.monotonic() + 60
            while helper.poll() is None and time.monotonic() < t_end:
                delivery.raise_fault()
                delivery.drain()  # the main loop's turn (f18_sil.ros.run.between_spins)
                time.sleep(0.01)
            report = helper.stdout.read() if helper.stdout else ""
            sub.destroy()
        finally:
            helper.kill()
            node.destroy_node()
            ctx.try_shutdown()
    assert longest_backlog[0] > 0  # the callback did not wait for room: its writes past the history went to the backlog
    assert f"GOT {m} ORDERED True" in report, report


def test_an_exception_in_a_listener_callback_is_raised_by_the_main_loop(listener_process):
    from std_msgs.msg import Float64MultiArray

    from f18_sil.ros import interfaces as itf

    with domain_lease() as domain:
        helper = _helper("source", 5, domain)
        ctx, node = _node(domain)
        try:
            pubs = identity.Publishers()
            pubs.announce({"role": "plant", "publishers": {"/tl/state": helper.gid}})
            calls = []

            def on(_raw: bytes) -> None:
                calls.append(1)
                raise ValueError("a fault in the callback")

            sub = identity.ListenerSubscription(node, Float64MultiArray, "state", on, itf.LOCKSTEP_QOS, pubs)
            sub.start()
            t_end = time.monotonic() + 20
            while not delivery.faulted() and time.monotonic() < t_end:
                time.sleep(0.01)
            with pytest.raises(ValueError, match="a fault in the callback"):
                delivery.raise_fault()
            time.sleep(0.3)
            sub.destroy()
        finally:
            helper.kill()
            node.destroy_node()
            ctx.try_shutdown()
    assert len(calls) == 1 and delivery.faulted()  # the messages after the fault were left to the reader


# A process with two listener inputs, both flooded from another process, makes a reader during the run as the plant
# does (delivery.main_loop_job) and destroys everything the way its nodes do (identity.destroy_all), five times
# over; prints DESTROYED when done.
DESTROYER = r'''
import sys, time, rclpy
from std_msgs.msg import Float64MultiArray
from f18_sil.ros import delivery, identity, interfaces as itf
delivery.use_listener(True)
rclpy.init()
node = rclpy.create_node("destroyer", namespace="/tl")
pubs = identity.Publishers()
pubs.announce({"role": "plant", "publishers": {"/tl/state": sys.argv[1]}})
pubs.announce({"role": "inner", "publishers": {"/tl/surface_cmd": sys.argv[2]}})
pubs.freeze()
got = [0]
def on(raw):
    got[0] += 1
for _ in range(5):
    subs = [identity.ListenerSubscription(node, Float64MultiArray, t, on, itf.LOCKSTEP_QOS, pubs)
            for t in ("state", "surface_cmd")]
    for sub in subs:
        sub.start()
    t_end = time.monotonic() + 10
    while got[0] < 200 and time.monotonic() < t_end:
        time.sleep(0.01)
    made = []  # a reader made during the run, as the plant's of a foreign writer's topic
    delivery.main_loop_job(lambda: made.append(identity.GidReader(node, Float64MultiArray, "imu", itf.LOCKSTEP_QOS)))
    assert not made  # not yet: the main loop's turn makes it
    delivery.run_jobs()
    assert len(made) == 1 and all(s._started for s in subs)  # made, and the listeners running again
    got[0] = 0
    while got[0] < 200 and time.monotonic() < t_end + 10:
        time.sleep(0.01)
    assert got[0] >= 200, got[0]
    identity.destroy_all([*subs, *made])
    got[0] = 0
print("DESTROYED", flush=True)
node.destroy_node()
rclpy.shutdown()
'''


def test_readers_are_made_and_destroyed_while_the_listeners_messages_keep_coming():
    """Making or deleting a DDS reader (rclpy holds the GIL meanwhile) waits for the participant's lock, which a
    receive thread holds while it waits for the GIL in an input's callback: a plant whose late commands kept coming
    hung in its teardown when it destroyed its inputs one after the other. A reader made during the run is made in
    the main loop's turn with the listeners paused, and at the end all are stopped first, then destroyed: it
    ends."""
    with domain_lease() as domain:
        env = child_env(domain)
        flood = subprocess.Popen([sys.executable, "-c", HELPER, "flood", "60"], env=env, stdout=subprocess.PIPE,
                                 text=True)
        try:
            gid = flood.stdout.readline().split()[1] if flood.stdout else ""
            assert flood.stdout is not None and flood.stdout.readline().startswith("FLOODING")
            # the flood's second publisher's GID is not needed: the state input's callback is the busy one, and a
            # refused message takes the same path through the callback
            r = subprocess.run([sys.executable, "-c", DESTROYER, gid, "0" * 32], env=env, capture_output=True,
                               text=True, timeout=90)
        finally:
            flood.kill()
            flood.wait(timeout=10)
    assert r.returncode == 0 and "DESTROYED" in r.stdout, r.stdout + r.stderr
