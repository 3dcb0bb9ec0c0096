"""The run starts without a settle time once every writer has matched every reader (f18_sil.ros.identity): what a
writer's graph calls a compatible reader is what DDS matches, a node reports its own participant's readers only,
and a launch between processes starts on the reports and still records the first message of every topic."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from f18_sil.bag import scan
from f18_sil.core import scenario as sc
from f18_sil.ros import identity
from f18_sil.ros.launch import domain_lease, prepare_run

pytestmark = pytest.mark.skipif(bool(identity.unavailable()), reason=identity.unavailable() or "")


def _spin_until(ex, done, timeout_s: float = 20.0) -> bool:  # type: ignore[no-untyped-def]
    t_end = time.monotonic() + timeout_s
    while not done() and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.02)
    return done()


def test_the_compatible_readers_a_writer_knows_are_the_ones_dds_matches():
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import DurabilityPolicy, QoSCompatibility, QoSProfile, ReliabilityPolicy, qos_check_compatible
    from std_msgs.msg import Float64MultiArray, String

    from f18_sil.ros import interfaces as itf

    with domain_lease() as domain:
        ctx, other, third = rclpy.Context(), rclpy.Context(), rclpy.Context()
        for context in (ctx, other, third):
            rclpy.init(context=context, domain_id=domain)
        try:
            ex = EventsExecutor(context=ctx)
            a = rclpy.create_node("writer", namespace="/t", context=ctx)
            b = rclpy.create_node("readers", namespace="/t", context=other)  # another participant
            ex.add_node(a)
            pub = a.create_publisher(Float64MultiArray, "state", itf.LOCKSTEP_QOS)
            profiles = {"lockstep": itf.LOCKSTEP_QOS,
                        "best effort": QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
                        "transient local": QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)}
            for q in profiles.values():
                b.create_subscription(Float64MultiArray, "state", lambda _m: None, q)
            c = rclpy.create_node("stranger", namespace="/t", context=third)  # another type on the topic: no match
            c.create_subscription(String, "state", lambda _m: None, itf.LOCKSTEP_QOS)
            infos = lambda: a.get_subscriptions_info_by_topic("/t/state")  # noqa: E731
            assert _spin_until(ex, lambda: len(infos()) == 4 and pub.get_subscription_count() == 2)
            time.sleep(0.2)
            ex.spin_once(timeout_sec=0.05)
            known = identity.compatible_readers(a, pub)
            assert known is not None and len(known) == pub.get_subscription_count() == 2  # DDS's own matching
            info = {identity.gid_hex(i.endpoint_gid): i for i in infos()}
            assert {info[g].qos_profile.durability for g in known} == {DurabilityPolicy.VOLATILE}
            assert {info[g].topic_type for g in known} == {"std_msgs/msg/Float64MultiArray"}
            # why the writer's profile is taken from the graph: rclpy's own profile of it is not comparable
            assert all(qos_check_compatible(pub.qos_profile, i.qos_profile)[0] == QoSCompatibility.ERROR
                       for i in infos() if i.topic_type == "std_msgs/msg/Float64MultiArray")
            # a node's own readers: those of its participant, none of the other's
            mine = identity.endpoint_matching(a, identity.participant_of(identity.publisher_gid(pub)),
                                              {"/t/state": 0}, [pub])
            assert mine["readers"] == {"/t/state": []} and mine["readers_complete"]
            assert mine["writers"] == {"/t/state": {"matched": 2, "known": sorted(known)}}
            b_pub = b.create_publisher(Float64MultiArray, "probe", itf.LOCKSTEP_QOS)
            theirs = identity.endpoint_matching(b, identity.participant_of(identity.publisher_gid(b_pub)),
                                                {"/t/state": 3}, [])
            # three readers of theirs, the transient-local one not waited for: the loop's writer never matches it
            assert len(theirs["readers"]["/t/state"]) == 2 and not theirs["readers_complete"]
            assert set(theirs["readers"]["/t/state"]) == set(known)
            for node in (a, b, c):
                node.destroy_node()
        finally:
            for context in (ctx, other, third):
                rclpy.try_shutdown(context=context)


def test_a_launch_between_processes_starts_on_the_reports_and_records_every_first_message(tmp_path):
    scen = sc.load("paper-fc1-turn", ["duration_s=0.2"])
    expected = prepare_run(scen, tmp_path / "expected", run_id="x").manifest["expected_counts"]
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--set", "duration_s=0.2",
                        "--no-plots", "--bag-dir", str(tmp_path / "b"), "--timeout", "120"],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    bag = next((tmp_path / "b").iterdir())
    s = scan(bag)
    counts: dict[str, int] = {}
    running = []
    for m in s.messages:
        topic = s.channels[m.channel_id].topic
        counts[topic] = counts.get(topic, 0) + 1
        if topic == "/f18/run_status":
            from rclpy.serialization import deserialize_message
            from std_msgs.msg import String

            body = json.loads(deserialize_message(m.data, String).data)
            if body["state"] == "RUNNING":
                running.append(body["reason"])
    assert running == ["graph connected (every writer has matched every reader), lockstep"]
    # every message of every topic, the first ones included (ready: each node's, and again as more matched)
    for topic, n in expected.items():
        got = counts.get(topic, 0)
        assert got >= n if topic.endswith("/ready") else got == n, (topic, got, n)
