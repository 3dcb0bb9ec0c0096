"""A live view in Foxglove: every topic of the graph (from the recorder, which takes every message) or of a bag
being replayed, served over the Foxglove WebSocket protocol (foxglove-sdk), as recorded: CDR with the ros2msg
schemas the bags carry, so that Foxglove decodes a live run as it decodes a bag. The server's time follows sim time
(``/clock``).

For the 3D panel, ``/tf`` (foxglove.FrameTransforms) is added at every odom: ``map_enu`` -> ``map_ned`` (x east,
y north, z up: a display frame in which altitude is up) and ``map_ned`` -> ``base_link_frd`` (the aircraft's pose).
A shipped layout (``f18_sil/data/foxglove_layout.json``, scripts/foxglove_layout.py) shows the 3-D path with the
reference, the tracking errors, the deflections and the flow angles.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from typing import Any

DEFAULT_PORT = 8765
PORT_RANGE = (1024, 65535)
#: map_enu -> map_ned: a rotation by pi about (1, 1, 0)/sqrt(2), i.e. (x, y, z)_enu = (y, x, -z)_ned
NED_IN_ENU_XYZW = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)


def check_port(port: Any, field: str = "--foxglove", host: str = "127.0.0.1") -> int:
    """The port, if it is an integer in PORT_RANGE that nothing listens on; else ValueError naming ``field``."""
    lo, hi = PORT_RANGE
    try:
        p = int(port)
    except (TypeError, ValueError):
        raise ValueError(f"{field} = {str(port)[:40]!r} is out of range; allowed: a TCP port in [{lo}, {hi}]") from None
    if not lo <= p <= hi:
        raise ValueError(f"{field} = {p} is out of range; allowed: a TCP port in [{lo}, {hi}]")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, p))
        except OSError:
            raise ValueError(f"{field} = {p}: the port is in use on {host}; allowed: a free TCP port in "
                             f"[{lo}, {hi}]") from None
    return p


class _Listener:
    """Counts the clients' subscriptions (a replay waits for the first one)."""

    def __init__(self) -> None:
        self.subscribed = threading.Event()
        self.topics: set[str] = set()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.topics.add(channel.topic)
        self.subscribed.set()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        return None


class FoxgloveView:
    """A Foxglove WebSocket server on ``host:port`` with one channel per topic, made at its first message."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1", name: str = "f18-sil",
                 topics: dict[str, str] | None = None) -> None:
        """``topics`` (name -> type): their channels are made before the server starts, so that a client that
        connects at once sees them all and can subscribe (a subscription sent right after a channel's
        advertisement, while the server was still adding channels, was refused as "unknown channel")."""
        import foxglove
        from foxglove.channels import FrameTransformsChannel
        from foxglove.websocket import Capability

        self._foxglove = foxglove
        self.listener = _Listener()
        self.channels: dict[str, Any] = {}
        self.tf = FrameTransformsChannel("/tf")
        self.advertise(topics or {})
        self.server = foxglove.start_server(name=name, host=host, port=port, capabilities=[Capability.Time],
                                            server_listener=self.listener)
        self.host = host
        self.messages = 0

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.server.port}"

    def _channel(self, topic: str, type_name: str) -> Any:
        from f18_sil.bag import msg_definition

        schema = self._foxglove.Schema(name=type_name, encoding="ros2msg", data=msg_definition(type_name).encode())
        ch = self._foxglove.Channel(topic, schema=schema, message_encoding="cdr")
        self.channels[topic] = ch
        return ch

    def advertise(self, topics: dict[str, str]) -> None:
        """Channels for ``topics`` (name -> type) now, so that a client that connects first sees them all."""
        for topic, type_name in topics.items():
            if topic not in self.channels:
                self._channel(topic, type_name)

    def log(self, topic: str, type_name: str, t_ns: int, raw: bytes) -> None:
        """One message as recorded (CDR), at sim time ``t_ns``."""
        ch = self.channels.get(topic) or self._channel(topic, type_name)
        ch.log(bytes(raw), log_time=int(t_ns))
        self.messages += 1
        if topic == "/clock":
            self.server.broadcast_time(int(t_ns))
        elif topic.endswith("/odom") and not topic.endswith("/nav/odom"):  # the truth's body frame
            self._frames(int(t_ns), raw)

    def _frames(self, t_ns: int, raw: bytes) -> None:
        from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
        from rclpy.serialization import deserialize_message
        from nav_msgs.msg import Odometry

        o = deserialize_message(bytes(raw), Odometry)
        p, q = o.pose.pose.position, o.pose.pose.orientation
        stamp = Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)
        x, y, z, w = NED_IN_ENU_XYZW
        self.tf.log(FrameTransforms(transforms=[
            FrameTransform(timestamp=stamp, parent_frame_id="map_enu", child_frame_id=o.header.frame_id,
                           translation=Vector3(x=0.0, y=0.0, z=0.0), rotation=Quaternion(x=x, y=y, z=z, w=w)),
            FrameTransform(timestamp=stamp, parent_frame_id=o.header.frame_id, child_frame_id=o.child_frame_id,
                           translation=Vector3(x=p.x, y=p.y, z=p.z),
                           rotation=Quaternion(x=q.x, y=q.y, z=q.z, w=q.w))]), log_time=t_ns)

    SETTLE_S = 0.5  # a client's subscriptions arrive one by one: after the first, give the rest this long

    def wait_for_client(self, timeout_s: float) -> bool:
        """True once a client has subscribed to a channel (within ``timeout_s``), and SETTLE_S later."""
        if not self.listener.subscribed.wait(timeout_s):
            return False
        time.sleep(self.SETTLE_S)
        return True

    DRAIN_S = 0.5  # the server sends from its own threads: the last messages logged reach the clients first

    def close(self) -> None:
        time.sleep(self.DRAIN_S)
        for ch in self.channels.values():
            ch.close()
        self.tf.close()
        self.server.stop()
