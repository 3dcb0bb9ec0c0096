"""Intra-process delivery for the composed graph (every node in one process, ``f18-sil launch --composed``), as
rclcpp's intra-process manager gives a component container: a loop message published by one of the process's
nodes reaches the process's other nodes as the very bytes the publisher serialized, without a DDS round trip, a
second take for its publisher's identity or an executor event per reader.

What goes this way: the lockstep topics (:data:`f18_sil.ros.interfaces.LOCKSTEP_QOS`: the state blocks, the commands,
/clock, odom, imu, the reference, the tracking error). The handshake (``ready``), ``run_status`` and the latched
reference path stay on DDS, and so does every loop message for a reader outside the process (a live tool, another
participant): a publisher also writes to DDS whenever DDS has a reader of its topic (rclcpp does the same), so the
topics look the same from outside.

Who sent a message needs no check here: only the process's own publishers post to it. A foreign publisher on a loop
topic reaches no node of the process at all (the nodes have no DDS reader of it); the plant still finds it on the
graph, names it and counts its messages (:meth:`f18_sil.ros.nodes.plant.PlantNode._scan_foreign`).

Order: one first-in first-out queue for the whole process, each message handed to its topic's readers in the order
they subscribed. A message posted while the queue is being emptied waits its turn (no callback runs inside
another), so the deepest call chain is one callback. The queue is emptied by the spin loop
(:func:`f18_sil.ros.run.spin_graph`), a budget at a time, between which the executor runs the timers and the DDS
events that are due.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable
from typing import Any

from rclpy.serialization import serialize_message

from f18_sil.ros import interfaces as itf

#: how often a publisher looks again whether DDS has a reader of its topic outside the process [s]
DDS_READERS_S = 0.1


def intra_topics() -> frozenset[str]:
    """The topics (relative names, as in :data:`f18_sil.ros.interfaces.TOPICS`) delivered within the process."""
    return frozenset(t for t, v in itf.TOPICS.items() if v[1] is itf.LOCKSTEP_QOS)


class IntraProcess:
    """The process's queue of loop messages and who reads which topic (full topic names)."""

    TOPICS = intra_topics()

    def __init__(self) -> None:
        self._readers: dict[str, list[Callable[[bytes], None]]] = collections.defaultdict(list)
        self._writers: collections.Counter[str] = collections.Counter()
        self._queue: collections.deque[tuple[Callable[[bytes], None], bytes]] = collections.deque()
        self._wake: Any = None  # a Future the spin loop waits on while the queue is empty
        # DDS readers of the process's own that need none of its messages (the plant's counters of a foreign
        # publisher's messages: written to, they would be flooded by ours and lose the foreign ones)
        self._own_dds_readers: collections.Counter[str] = collections.Counter()
        self.delivered = 0

    def carries(self, topic: str) -> bool:
        """Whether ``topic`` (relative, as in TOPICS) is delivered within the process."""
        return topic in self.TOPICS

    def subscribe(self, full_topic: str, callback: Callable[[bytes], None]) -> IntraSubscription:
        self._readers[full_topic].append(callback)
        return IntraSubscription(self, full_topic, callback)

    def unsubscribe(self, full_topic: str, callback: Callable[[bytes], None]) -> None:
        readers = self._readers.get(full_topic, [])
        if callback in readers:
            readers.remove(callback)

    def publisher(self, full_topic: str, dds_publisher: Any) -> IntraPublisher:
        self._writers[full_topic] += 1
        return IntraPublisher(self, full_topic, dds_publisher)

    def own_dds_reader(self, full_topic: str) -> None:
        """A DDS reader of ``full_topic`` in this process that the process's publishers do not write to."""
        self._own_dds_readers[full_topic] += 1

    def dds_readers(self, publisher: Any, full_topic: str) -> int:
        """The DDS readers of ``full_topic`` a publisher of the process writes to."""
        return max(0, publisher.get_subscription_count() - self._own_dds_readers[full_topic])

    def reader_count(self, full_topic: str) -> int:
        return len(self._readers.get(full_topic, ()))

    def writer_count(self, full_topic: str) -> int:
        return self._writers[full_topic]

    def post(self, full_topic: str, raw: bytes) -> None:
        """Queue ``raw`` for every reader of ``full_topic``; wake the spin loop if it waits."""
        readers = self._readers.get(full_topic)
        if not readers:
            return
        queue = self._queue
        for callback in readers:
            queue.append((callback, raw))
        if self._wake is not None:
            wake, self._wake = self._wake, None
            wake.set_result(True)

    def pending(self) -> bool:
        return bool(self._queue)

    def wait_with(self, future: Any) -> None:
        """``future`` is completed by the next post (the spin loop waits on it while the queue is empty)."""
        self._wake = future

    def stop_waiting(self) -> None:
        self._wake = None

    def drain(self, budget_s: float) -> int:
        """Hand queued messages to their readers, those the readers post too, until the queue is empty or
        ``budget_s`` has passed (looked at every 32 messages). Returns the number handed on. An exception of a
        reader leaves the rest queued and goes to the caller, as an executor's callback's does."""
        queue = self._queue
        popleft = queue.popleft
        t_end = time.monotonic() + budget_s
        n = 0
        while queue:
            callback, raw = popleft()
            callback(raw)
            n += 1
            if not n & 31 and time.monotonic() > t_end:
                break
        self.delivered += n
        return n


class IntraSubscription:
    """A node's reader of a topic within the process: what the node's readiness checks and teardown ask of a
    subscription."""

    def __init__(self, intra: IntraProcess, full_topic: str, callback: Callable[[bytes], None]) -> None:
        self.intra, self.topic, self.callback = intra, full_topic, callback

    def get_publisher_count(self) -> int:
        return self.intra.writer_count(self.topic)

    def destroy(self) -> None:
        self.intra.unsubscribe(self.topic, self.callback)


class IntraPublisher:
    """A loop publisher of a composed node: posts each message to the process's readers, and writes it to DDS too
    while DDS has readers of the topic other than the process's own counters (looked at every DDS_READERS_S; a
    reader that joins sees the topic from then on, as a VOLATILE reader would). Messages are the serialized bytes
    the node's wire codec made (a message object is serialized once)."""

    def __init__(self, intra: IntraProcess, full_topic: str, dds_publisher: Any) -> None:
        self.intra = intra
        self.topic = full_topic
        self.dds = dds_publisher
        self.pub = getattr(dds_publisher, "pub", dds_publisher)  # the rclpy publisher (its GID, its topic name)
        self._dds_readers = 0
        self._next_look = 0.0

    def publish(self, msg: Any) -> None:
        raw = msg if isinstance(msg, bytes) else serialize_message(msg)
        self.intra.post(self.topic, raw)
        now = time.monotonic()
        if now >= self._next_look:
            self._next_look = now + DDS_READERS_S
            self._dds_readers = self.intra.dds_readers(self.pub, self.topic)
        if self._dds_readers:
            self.dds.publish(raw)

    def get_subscription_count(self) -> int:
        """Readers within the process and on DDS."""
        return self.intra.reader_count(self.topic) + self.pub.get_subscription_count()

    def wait_for_all_acked(self, timeout: Any) -> bool:
        return self.pub.wait_for_all_acked(timeout)
