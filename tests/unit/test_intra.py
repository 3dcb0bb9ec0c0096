"""The composed graph's intra-process queue (f18_sil.ros.intra): first in first out across topics, no callback inside
another, a budget that leaves the rest queued, the spin loop woken by a post, and DDS written to only while DDS has
a reader other than the process's own counters. Checked against a log of what each fake reader was handed."""

from __future__ import annotations

import pytest
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from f18_sil.ros import interfaces as itf
from f18_sil.ros import intra as intra_mod
from f18_sil.ros.intra import IntraProcess


class FakeDds:
    """A DDS publisher: what was written, and how many DDS readers it has."""

    def __init__(self, readers: int = 0) -> None:
        self.readers = readers
        self.written: list[bytes] = []

    def publish(self, raw: bytes) -> None:
        self.written.append(raw)

    def get_subscription_count(self) -> int:
        return self.readers


class FakeFuture:
    def __init__(self) -> None:
        self.result = None

    def set_result(self, value) -> None:  # type: ignore[no-untyped-def]
        self.result = value


def test_the_loop_topics_and_only_they_go_within_the_process():
    want = {t for t, v in itf.TOPICS.items() if v[1] is itf.LOCKSTEP_QOS}
    assert IntraProcess.TOPICS == want
    assert {"state", "surface_cmd", "/clock", "reference"} <= want
    assert not {"ready", "run_status", "reference_path"} & want  # handshake, end state, latched: DDS


def test_messages_are_handed_on_in_order_and_never_inside_another_callback():
    bus = IntraProcess()
    log: list[tuple[str, bytes, int]] = []
    depth = [0]
    pub_a, pub_b = bus.publisher("/a", FakeDds()), bus.publisher("/b", FakeDds())

    def reader(name):  # type: ignore[no-untyped-def]
        def cb(raw: bytes) -> None:
            depth[0] += 1
            log.append((name, raw, depth[0]))
            if name == "a1" and raw == b"1":  # posts while being handed a message: queued, not called now
                pub_b.publish(b"from-a1")
            depth[0] -= 1
        return cb

    bus.subscribe("/a", reader("a1"))
    bus.subscribe("/a", reader("a2"))
    bus.subscribe("/b", reader("b1"))
    pub_a.publish(b"1")
    pub_b.publish(b"2")
    pub_a.publish(b"3")
    assert log == [] and bus.pending()  # nothing runs at the post
    assert bus.drain(1.0) == 6
    assert [(n, r) for n, r, _ in log] == [("a1", b"1"), ("a2", b"1"), ("b1", b"2"), ("a1", b"3"), ("a2", b"3"),
                                           ("b1", b"from-a1")]
    assert {d for _, _, d in log} == {1}
    assert not bus.pending() and bus.delivered == 6


def test_a_budget_leaves_the_rest_queued(monkeypatch):
    bus = IntraProcess()
    got: list[bytes] = []
    bus.subscribe("/a", got.append)
    pub = bus.publisher("/a", FakeDds())
    for i in range(100):
        pub.publish(str(i).encode())
    clock = iter(range(1000))
    monkeypatch.setattr(intra_mod.time, "monotonic", lambda: float(next(clock)))  # one "second" per look
    assert bus.drain(0.5) == 32  # the clock is looked at every 32 messages
    assert got == [str(i).encode() for i in range(32)] and bus.pending()
    monkeypatch.undo()
    assert bus.drain(10.0) == 68 and got == [str(i).encode() for i in range(100)]


def test_a_post_wakes_the_waiting_spin_once_and_a_topic_without_readers_queues_nothing():
    bus = IntraProcess()
    wake = FakeFuture()
    bus.wait_with(wake)
    bus.publisher("/nobody", FakeDds()).publish(b"x")
    assert wake.result is None and not bus.pending()  # no reader: nothing queued, nobody woken
    bus.subscribe("/a", lambda raw: None)
    bus.publisher("/a", FakeDds()).publish(b"y")
    assert wake.result is True and bus.pending()
    again = FakeFuture()
    bus.wait_with(again)
    bus.stop_waiting()
    bus.publisher("/a", FakeDds()).publish(b"z")
    assert again.result is None


def test_dds_is_written_only_while_it_has_a_reader_other_than_our_own_counters(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(intra_mod.time, "monotonic", lambda: now[0])
    bus = IntraProcess()
    bus.subscribe("/f18/state", lambda raw: None)
    dds = FakeDds(readers=0)
    pub = bus.publisher("/f18/state", dds)
    pub.publish(b"1")
    dds.readers = 1  # a tool joins: seen at the next look, DDS_READERS_S later
    pub.publish(b"2")
    now[0] += intra_mod.DDS_READERS_S
    pub.publish(b"3")
    assert dds.written == [b"3"]
    bus.own_dds_reader("/f18/state")  # the one reader is the plant's counter of a foreign publisher
    now[0] += intra_mod.DDS_READERS_S
    pub.publish(b"4")
    assert dds.written == [b"3"]
    assert pub.get_subscription_count() == 1 + 1  # the process's reader and the DDS one
    assert bus.writer_count("/f18/state") == 1 and bus.reader_count("/f18/state") == 1


def test_a_message_object_is_serialized_once_for_every_reader():
    bus = IntraProcess()
    got: list[bytes] = []
    bus.subscribe("/a", got.append)
    sub = bus.subscribe("/a", got.append)
    assert sub.get_publisher_count() == 0
    pub = bus.publisher("/a", FakeDds())
    assert sub.get_publisher_count() == 1
    pub.publish(String(data="hello"))
    bus.drain(1.0)
    assert len(got) == 2 and got[0] is got[1]
    assert deserialize_message(got[0], String).data == "hello"
    sub.destroy()
    pub.publish(b"after")
    bus.drain(1.0)
    assert got[2:] == [b"after"]


def test_a_readers_exception_reaches_the_caller_and_leaves_the_rest_queued():
    bus = IntraProcess()
    got: list[bytes] = []

    def bad(raw: bytes) -> None:
        if raw == b"boom":
            raise ValueError("a reader failed")
        got.append(raw)

    bus.subscribe("/a", bad)
    pub = bus.publisher("/a", FakeDds())
    for raw in (b"1", b"boom", b"2"):
        pub.publish(raw)
    with pytest.raises(ValueError, match="a reader failed"):
        bus.drain(1.0)
    assert got == [b"1"] and bus.pending()
    bus.drain(1.0)
    assert got == [b"1", b"2"]
