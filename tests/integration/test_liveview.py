"""The Foxglove live view (f18_sil.ros.liveview), with a real WebSocket client (the websockets library, not
Foxglove's SDK) speaking the Foxglove WebSocket protocol (subprotocol foxglove.sdk.v1): it reads the server's
advertisements, subscribes, and decodes the binary message frames (opcode 1: subscription id, log time, payload).
What it receives must be the bag's own messages, byte for byte, and decode with rclpy as the ROS types they claim."""

from __future__ import annotations

import asyncio
import json
import os
import socket
import struct
import subprocess
import sys

import pytest

from f18_sil.bag import read_bag
from f18_sil.core import scenario as sc
from f18_sil.ros.launch import domain_lease, prepare_run
from f18_sil.ros.replay import iter_raw
from f18_sil.ros.run import run_composed

websockets = pytest.importorskip("websockets")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _client(port: int, topics: list[str], until: int, timeout_s: float = 120.0) -> tuple[dict, dict]:
    """Connect (retrying while the server starts), subscribe to ``topics``, collect (log time, payload) per topic
    until ``until`` messages in all or the server closes. Returns (channels by topic, messages by topic)."""
    uri = f"ws://127.0.0.1:{port}"
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while True:
        try:
            ws = await websockets.connect(uri, subprotocols=["foxglove.sdk.v1"], max_size=None)
            break
        except OSError:
            if loop.time() > deadline:
                raise
            await asyncio.sleep(0.1)
    channels: dict[str, dict] = {}
    got: dict[str, list] = {t: [] for t in topics}
    async with ws:
        while not all(t in channels for t in topics):
            m = await asyncio.wait_for(ws.recv(), deadline - loop.time())
            if isinstance(m, str) and json.loads(m)["op"] == "advertise":
                channels.update({c["topic"]: c for c in json.loads(m)["channels"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": channels[t]["id"]} for i, t in enumerate(topics)]}))
        try:
            while sum(len(v) for v in got.values()) < until:
                m = await asyncio.wait_for(ws.recv(), deadline - loop.time())
                if isinstance(m, bytes) and m[0] == 1:  # MessageData
                    sub_id, log_ns = struct.unpack_from("<IQ", m, 1)
                    got[topics[sub_id]].append((log_ns, m[13:]))
                elif isinstance(m, str) and json.loads(m)["op"] == "advertise":
                    channels.update({c["topic"]: c for c in json.loads(m)["channels"]})
        except websockets.ConnectionClosed:
            pass
    return channels, got


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    scen = sc.load("paper-fc1-turn", ["duration_s=2", "maneuver.t_start_s=0.5"])
    setup = prepare_run(scen, tmp_path_factory.mktemp("bags"), run_id="live-2s")
    with domain_lease() as domain:
        state, reason, _ = run_composed(setup.manifest, setup.params_file, domain_id=domain)
    assert state == "COMPLETED", reason
    return setup.bag_dir


def _recorded(bag_dir, topic):  # type: ignore[no-untyped-def]
    return [(t, bytes(raw)) for _, _, t, raw in iter_raw(bag_dir, [topic])]


def test_replay_serves_every_message_of_the_bag_to_a_foxglove_client(bag):
    from rclpy.serialization import deserialize_message
    from geometry_msgs.msg import Vector3Stamped
    from nav_msgs.msg import Odometry

    port = _free_port()
    topics = ["/f18/odom", "/f18/tracking_error", "/tf"]
    odom, error = _recorded(bag, "/f18/odom"), _recorded(bag, "/f18/tracking_error")
    with domain_lease() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        proc = subprocess.Popen([sys.executable, "-m", "f18_sil.cli", "replay", str(bag), "--rate", "2",
                                 "--foxglove", str(port), "--foxglove-wait", "120"], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            channels, got = asyncio.run(_client(port, topics, until=len(odom) * 2 + len(error)))
        finally:
            out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    assert f"serving Foxglove at ws://127.0.0.1:{port}" in out
    # every topic of the bag is advertised with its ROS type and the ros2msg schema; /tf as foxglove's own
    assert {c["topic"] for c in channels.values()} >= {t for t, _, _, _ in iter_raw(bag)}
    assert (channels["/f18/odom"]["encoding"], channels["/f18/odom"]["schemaName"],
            channels["/f18/odom"]["schemaEncoding"]) == ("cdr", "nav_msgs/msg/Odometry", "ros2msg")
    assert "geometry_msgs/PoseWithCovariance pose" in channels["/f18/odom"]["schema"]  # the message definition
    assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    # the bag's messages, byte for byte and at their log times, none lost
    assert got["/f18/odom"] == odom and got["/f18/tracking_error"] == error
    assert len(got["/tf"]) == len(odom)
    last = deserialize_message(got["/f18/odom"][-1][1], Odometry)
    assert last.header.frame_id == "map_ned" and last.child_frame_id == "base_link_frd"
    assert deserialize_message(got["/f18/tracking_error"][-1][1], Vector3Stamped).header.frame_id == "map_ned"


def test_launch_serves_the_run_live_from_the_recorder(tmp_path):
    """``f18-sil launch --foxglove PORT``: a client that connects while the run goes receives odom messages that
    are the bag's own (the view is the recorder's: what is shown is what is recorded)."""
    from f18_sil.ros.interfaces import TOPICS

    port = _free_port()
    # --foxglove-wait: the run starts once the client has subscribed (a 2 s lockstep run takes well under a second,
    # and a client that connects after it has ended has nothing to see)
    proc = subprocess.Popen([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--set", "duration_s=2",
                             "--bag-dir", str(tmp_path), "--no-plots", "--foxglove", str(port), "--foxglove-wait"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        channels, got = asyncio.run(_client(port, ["/f18/odom"], until=10**9))  # until the run ends
    finally:
        out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert {c["topic"] for c in channels.values()} >= {t if t.startswith("/") else f"/f18/{t}" for t in TOPICS}
    bag_dir = next(tmp_path.iterdir())
    recorded = dict(_recorded(bag_dir, "/f18/odom"))
    assert got["/f18/odom"], "no odom message reached the client during the run"
    assert all(recorded.get(t) == raw for t, raw in got["/f18/odom"])
    assert read_bag(bag_dir).end_state == "COMPLETED"


def test_a_busy_or_bad_port_is_refused_before_anything_starts(tmp_path, capsys):
    from f18_sil.cli import main

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        for port, why in ((busy, "the port is in use"), (80, "is out of range")):
            rc = main(["launch", "paper-fc1-turn", "--bag-dir", str(tmp_path), "--foxglove", str(port)])
            err = capsys.readouterr().err
            assert rc == 2 and f"--foxglove = {port}" in err and why in err, err
    assert list(tmp_path.iterdir()) == []
