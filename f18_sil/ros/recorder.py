"""The recorder: every topic of the run to MCAP, serialized messages as they arrive (raw subscriptions; no
deserialize/serialize), laid out as rosbag2 does. ``log_time`` and ``publish_time`` are the message's own sim-time
stamp, read straight from the CDR bytes (header stamp, or the step index of a labelled array).

Small chunks (64 KiB) with CRCs, so that a crash loses little: the open chunk.
The run manifest (run id, resolved scenario, parameter set, version) and, at close, the end state are MCAP metadata
records; ``metadata.yaml`` is written at close, as rosbag2 does.

A write that fails (disk full, a file-size limit: SIGXFSZ is ignored so that it arrives as an OSError) stops the
recording at once: ``failed`` says why, nothing more is written, and the file is left without its end record and
footer, so that every reader classifies it TRUNCATED (never complete). Before the first write, the free space of the
bag's file system is checked against the run's expected size.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import struct
import time
from pathlib import Path
from typing import Any

from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rclpy.serialization import serialize_message

from f18_sil import __version__
from f18_sil.bag import (END_RECORD, LOOP_STATS_RECORD, ROSBAG2_RECORD, RUN_RECORD, bag_metadata, msg_definition,
                          qos_profiles, qos_yaml, sealed, serialized_metadata, write_metadata_yaml)
from f18_sil.mcap_writer import FastMcapWriter
from f18_sil.ros import identity
from f18_sil.ros import interfaces as itf
from f18_sil.ros.wire import BlockWire

CHUNK_BYTES = 64 * 1024


class RecorderNode(Node):
    def __init__(self, bag_dir: Path, run_id: str, manifest: dict[str, Any], dt_ns: int,
                 expected_counts: dict[str, int], namespace: str = itf.NAMESPACE, compression: str = "none",
                 intra: Any = None, **kwargs: Any) -> None:
        super().__init__("recorder", namespace=namespace, **kwargs)
        self.bag_dir = Path(bag_dir)
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.run_id = run_id
        self.dt_ns = dt_ns
        self.expected = expected_counts
        self.mcap_name = f"{run_id}_0.mcap"
        self.failed: str | None = None  # why the recording stopped early (a write failed)
        self.run_mode = "lockstep"  # from run_status: "real_time" runs may skip controller samples
        free = shutil.disk_usage(self.bag_dir).free
        need = int(manifest.get("expected_bag_bytes", 0))
        if need and free < need:
            raise OSError(f"{self.bag_dir}: {free / 1e6:.0f} MB free, the run needs about {need / 1e6:.0f} MB")
        if hasattr(signal, "SIGXFSZ"):
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a file-size limit then fails the write instead
        # a buffered file; a 64 KiB chunk is larger than the buffer and goes to the OS in one write anyway.
        # The writer is mcap's Writer, byte for byte, with a message path of about a microsecond (f18_sil.mcap_writer)
        self._file = open(self.bag_dir / self.mcap_name, "wb")
        self.writer = FastMcapWriter(self._file, chunk_size=CHUNK_BYTES, compression=compression)
        self.writer.start(profile="ros2", library=f"f18-sil {__version__}")
        self.writer.add_metadata(RUN_RECORD, sealed({
            "run_id": run_id, "version": __version__, "dt_ns": str(dt_ns),
            "scenario_yaml": manifest.get("scenario_yaml", ""), "params_json": manifest.get("params_json", ""),
            "nodes_json": json.dumps(manifest.get("nodes", {})),
            "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}))
        self.channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.topic_types: dict[str, str] = {}
        self.qos_profiles: dict[str, list] = {}
        self.type_hashes: dict[str, str] = {}
        self.first_ns: int | None = None
        self.last_ns = 0
        self.end_state: str | None = None
        self.end_reason = ""
        self.end_wall: float | None = None
        self.last_arrival = time.monotonic()
        self.closed = False
        # the live view (f18-sil launch --foxglove): every message the recorder takes, served as it is recorded
        self.view: Any = None
        self.view_wait = bool(manifest.get("foxglove_wait"))  # ready only once a client has subscribed
        self._subs: list[Any] = []
        # in a run (the launcher's manifest says so), only the announced publishers are recorded
        # (f18_sil.ros.identity); the ready announcements themselves are recorded as they come
        self.verify = bool(manifest.get("verify_publishers", False))
        self.announced = identity.Publishers()
        self.refused: dict[str, int] = {}
        # every topic but ready is read by a GidReader, emptied every DRAIN_S: each message with its publisher's
        # GID at the cost of one take (the recorder is off the loop's critical path, so it needs neither an
        # executor callback per message nor a second reader, as the loop's nodes do: f18_sil.ros.identity)
        self._readers: list[tuple[str, Any, Any]] = []  # (full topic, GidReader, record function)
        self._lockstep_reads: dict[str, int] = {}  # full topic -> its GID readers, for the ready's matching report
        self._held: list[tuple[str, str, bytes, Any]] = []  # from a publisher not announced yet
        self.announced.listeners.append(self._release)
        self.ready_pub = self.create_publisher(itf.TOPICS["ready"][0], "ready", itf.STATUS_QOS)
        self._ready_timer = self.create_timer(0.01, self._announce,
                                              clock=RclClock(clock_type=ClockType.STEADY_TIME))
        ns = self.get_namespace().rstrip("/")
        schemas: dict[str, int] = {}
        for topic, (typ, qos, _, _, _) in itf.TOPICS.items():
            full = topic if topic.startswith("/") else f"{ns}/{topic}"
            tname = itf.type_name(typ)
            if tname not in schemas:
                schemas[tname] = self.writer.register_schema(name=tname, encoding="ros2msg",
                                                             data=msg_definition(tname).encode())
            profiles = qos_profiles(qos.reliability.name.lower(), qos.durability.name.lower(), qos.depth,
                                    qos.history.name.lower())
            handler = self._handler(full, self._stamp_reader(typ, topic))
            if topic == "ready":
                self._subs.append(self.create_subscription(typ, topic, self._ready_handler(handler), qos, raw=True))
            elif intra is not None and intra.carries(topic):  # composed: from the process's own publishers
                self._subs.append(intra.subscribe(full, handler))
            elif not identity.unavailable():
                reader = identity.GidReader(self, typ, topic, qos)
                self._readers.append((full, reader, handler))
                if qos is itf.LOCKSTEP_QOS:  # a VOLATILE topic: its writer must match this reader before the run
                    self._lockstep_reads[full] = 1
                self._subs.append(reader)
            else:
                self._subs.append(self.create_subscription(typ, topic, handler, qos, raw=True))
            # the type's RIHS01 hash, from this node's own subscription (rosbag2 records the publishers')
            # (composed: the topics within the process have no DDS reader here; their publishers' is the same type)
            own = self.get_subscriptions_info_by_topic(full) or self.get_publishers_info_by_topic(full)
            type_hash = str(own[0].topic_type_hash) if own else ""
            self.channels[full] = self.writer.register_channel(
                topic=full, message_encoding="cdr", schema_id=schemas[tname],
                metadata={"offered_qos_profiles": qos_yaml(profiles), "topic_type_hash": type_hash})
            self.counts[full] = 0
            self.topic_types[full] = tname
            self.qos_profiles[full] = profiles
            self.type_hashes[full] = type_hash
        if manifest.get("foxglove_port"):  # every channel made before the server starts
            from f18_sil.ros.liveview import FoxgloveView

            self.view = FoxgloveView(int(manifest["foxglove_port"]), topics=self.topic_types)
        # composed, within the process, only the events come over DDS: emptied less often
        self._drain_timer = self.create_timer(self.DRAIN_S if intra is None else self.EVENTS_DRAIN_S, self.drain,
                                              clock=RclClock(clock_type=ClockType.STEADY_TIME))

    DRAIN_S = 0.002
    EVENTS_DRAIN_S = 0.02

    def drain(self) -> None:
        """Record what has arrived on every topic: a message of a publisher announced for its topic (or any, outside
        a run), held while its publisher may still announce itself, else refused and counted."""
        for topic, reader, record in self._readers:
            while (got := reader.take_one()) is not None:
                self._verdict(topic, got[0], got[1], record)

    def _verdict(self, topic: str, gid: str, raw: bytes, record: Any) -> None:
        v = self.announced.verdict(topic, gid) if self.verify else "accept"
        if v == "accept":
            record(raw)
        elif v == "hold":
            self._held.append((topic, gid, raw, record))
        else:
            self.refused[topic] = self.refused.get(topic, 0) + 1
            n = self.refused[topic]
            if n == 1 or n % 1000 == 0:
                self.get_logger().warning(f"not recorded: {n} message(s) on {topic} from publishers not announced "
                                          f"in this run's ready handshake (the last from {gid})")

    def _release(self) -> None:
        held, self._held = self._held, []
        for topic, gid, raw, record in held:
            self._verdict(topic, gid, raw, record)

    def _ready_handler(self, record):  # type: ignore[no-untyped-def]
        def on_ready(raw: bytes) -> None:
            body = self._status_json(raw)
            if self.verify and body:
                self.announced.announce(body)
            record(raw)

        return on_ready

    def destroy_node(self) -> None:
        for _, reader, _ in self._readers:
            reader.destroy()
        self._readers = []
        super().destroy_node()

    def _announce(self) -> None:
        """Say ``ready`` once every subscription has matched a publisher and, in a run, every publisher has
        announced itself (the plant waits for it)."""
        known = not self.verify or all(self.announced.known(t) for t, _, _ in self._readers)
        if self.view_wait and self.view is not None and not self.view.listener.subscribed.is_set():
            return  # launch --foxglove-wait: the run starts when somebody watches
        if known and all(sub.get_publisher_count() >= 1 for sub in self._subs):
            matching = None
            if self._readers:  # what the plant checks before it starts (f18_sil.ros.identity.unmatched)
                participant = identity.participant_of(identity.publisher_gid(self.ready_pub))
                matching = identity.endpoint_matching(self, participant, self._lockstep_reads, [])
                if not matching["readers_complete"]:
                    return  # its own readers not on its graph yet: looked at again at the next tick
            msg = itf.TOPICS["ready"][0]()
            msg.data = json.dumps(identity.announcement("recorder", self, [self.ready_pub], matching))
            self.ready_pub.publish(msg)
            self._ready_timer.cancel()

    def _stamp_reader(self, typ: type, topic: str):  # type: ignore[no-untyped-def]
        """A function raw CDR bytes -> sim-time stamp [ns], or None (use the latest stamp seen)."""
        if topic == "reference":
            # a block, valid from its first row on: that row's step
            wire = BlockWire("reference")
            return lambda raw: int(wire.read(raw)[0, 1]) * self.dt_ns
        if topic in itf.LABELS:
            # a labelled array or a block of rows: the stamp is the last row's (state: the sample x(k))
            n = len(itf.LABELS[topic])

            def from_array(raw: bytes, n: int = n) -> int:
                # the float64 array ends the message: data[1] (the step index k) is 8 n - 8 bytes before the end
                return int(struct.unpack_from("<d", raw, len(raw) - 8 * n + 8)[0]) * self.dt_ns

            check = serialize_message(itf.labelled_array(topic, [0.0, 7.0] + [0.0] * (n - 2)))
            if from_array(check) != 7 * self.dt_ns:
                raise RuntimeError(f"recorder: cannot locate the step index in {topic}'s CDR layout")
            return from_array
        if typ.__name__ in ("Clock", "Odometry", "JointState", "Vector3Stamped", "Imu", "Path"):
            # CDR: 4-byte encapsulation header, then builtin_interfaces/Time (int32 sec, uint32 nanosec) first
            return lambda raw: struct.unpack_from("<i", raw, 4)[0] * 1_000_000_000 + struct.unpack_from("<I", raw, 8)[0]
        # run_status / ready: rare JSON strings; their time is the step k they carry (ready: before step 0)
        return lambda raw: int(self._status_json(raw).get("k", 0)) * self.dt_ns

    @staticmethod
    def _status_json(raw: bytes) -> dict[str, Any]:
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import String

        try:
            return dict(json.loads(deserialize_message(raw, String).data))
        except (ValueError, TypeError):
            return {}

    def _handler(self, topic: str, stamp):  # type: ignore[no-untyped-def]
        """The callback of one topic: the message's stamp, then the record (a few us: the recorder takes every
        message of the graph). The channel is looked up at the message: it is registered after the subscription,
        whose endpoint gives the type hash."""
        channels = self.channels
        counts = self.counts
        add = self.writer.add_message
        status = topic.endswith("/run_status")
        monotonic = time.monotonic
        # events (ready, run_status, the latched reference path, published before the run) do not start the run's
        # stall watchdog: until the first message of the run itself, the start-up allowance START_S applies
        event = itf.TOPICS.get(topic if topic == "/clock" else topic.rsplit("/", 1)[-1], (0, 0, 0, ""))[3] == "event"

        def on_raw(raw: bytes) -> None:
            if self.closed or self.failed:
                return
            t = stamp(raw)
            if status:
                self._on_status(raw)
            if t > self.last_ns:
                self.last_ns = t
            if self.first_ns is None and not event:
                self.first_ns = t
            try:
                add(channels[topic], t, raw, t, counts[topic])
            except OSError as exc:
                self._fail(f"write failed after {sum(counts.values())} messages: {exc}")
                return
            counts[topic] += 1
            self.last_arrival = monotonic()
            if self.view is not None:
                self._show(topic, self.topic_types[topic], t, raw)

        return on_raw

    def _show(self, topic: str, type_name: str, t: int, raw: bytes) -> None:
        """The live view of one message; a view that fails is closed, with one line, and the recording goes on."""
        try:
            self.view.log(topic, type_name, t, raw)
        except Exception as exc:  # noqa: BLE001 - the bag matters, the view does not
            self.get_logger().warning(f"the Foxglove view stopped: {exc}")
            view, self.view = self.view, None
            with contextlib.suppress(Exception):
                view.close()

    def _on_status(self, raw: bytes) -> None:
        st = self._status_json(raw)
        self.run_mode = st.get("mode", self.run_mode)
        if st.get("state") in ("RUNNING", "COMPLETED", "ABORTED"):
            self.announced.freeze()
        if st.get("state") in ("COMPLETED", "ABORTED"):
            self.end_state, self.end_reason = st["state"], st.get("reason", "")
            self.loop_stats = st.get("loop_stats", {})
            self.end_wall = time.monotonic()

    def _fail(self, why: str) -> None:
        self.failed = why
        self.get_logger().error(f"recording stopped: {why}; the bag is left TRUNCATED")
        try:
            self._file.close()
        except OSError:
            pass

    QUIET_S = 5.0  # after the end state, close once nothing more has arrived for this long
    ABORT_QUIET_S = 0.3  # the same after ABORTED (the controllers' last commands are in flight for milliseconds)
    STALL_S = 15.0  # while running, nothing at all for this long: a node (the plant) is stopped or hangs
    START_S = 90.0  # nothing at all since the recorder started (the plant's start_timeout_s is 60 s)

    def complete(self) -> bool:
        """True once the run has ended and every expected message is in, or nothing has arrived for QUIET_S (the
        rest is not coming: close() then marks the bag as missing messages)."""
        if self.failed:
            return True
        if self.end_state is None:
            # the plant's own watchdog cannot run when the plant itself is stopped (SIGSTOP) or hangs: the
            # recorder, which hears every topic, ends the record on a stall of the whole graph
            limit = self.STALL_S if self.first_ns is not None else self.START_S
            if time.monotonic() - self.last_arrival > limit:
                self.end_state = "ABORTED"
                self.end_reason = (f"no message on any topic for {limit:g} s (wall) after sim time "
                                   f"{self.last_ns / 1e9:.3f} s: a node stopped or hangs")
                self.end_wall = time.monotonic()
                self.get_logger().error(self.end_reason)
                return True
            return False
        if all(self.counts.get(t, 0) >= n for t, n in self.expected.items()):
            return True
        quiet = time.monotonic() - max(self.last_arrival, self.end_wall or 0.0)
        return quiet > (self.QUIET_S if self.end_state == "COMPLETED" else self.ABORT_QUIET_S)

    def close(self, end_state: str | None = None, reason: str = "") -> None:
        """Finish the MCAP (summary, CRCs) and write metadata.yaml. Idempotent; called from ``finally``."""
        if self.closed:
            return
        if not self.failed:
            self.drain()  # what arrived since the last drain
            self.announced.freeze()  # what is still held was never announced: refused
        self.closed = True
        if self.view is not None:
            with contextlib.suppress(Exception):
                self.view.close()
            self.view = None
        if self.failed:  # nothing more goes into the file: no end record, no footer (a reader sees TRUNCATED)
            self.final_state = "ABORTED"
            return
        state = end_state or self.end_state or "ABORTED"
        why = reason or self.end_reason or "recorder stopped before the run ended"
        expected = self.expected
        if self.run_mode == "real_time":
            # in real time a controller that falls behind skips samples: only the plant's own topics are due in full
            plant_topics = {t for t, v in itf.TOPICS.items() if v[2] == "plant"}
            expected = {t: n for t, n in expected.items() if t.rsplit("/", 1)[-1] in plant_topics or t in plant_topics}
        missing = {t: n - self.counts.get(t, 0) for t, n in expected.items() if self.counts.get(t, 0) < n}
        if state == "COMPLETED" and missing:
            state, why = "ABORTED", f"messages missing at close: {missing}"
        end = {"end_state": state, "reason": why, "counts": json.dumps(self.counts),
               "refused_counts": json.dumps(self.refused)}
        topics = [{"name": t, "type": self.topic_types[t], "qos": self.qos_profiles[t],
                   "type_hash": self.type_hashes[t], "count": c} for t, c in self.counts.items()]
        metadata = bag_metadata(self.mcap_name, topics, self.first_ns or 0, self.last_ns,
                                {"run_id": self.run_id, "end_state": state, "reason": why})
        try:
            self.writer.add_metadata(END_RECORD, sealed(end))
            self.writer.add_metadata(LOOP_STATS_RECORD, sealed({"json": json.dumps(getattr(self, "loop_stats", {}))}))
            self.writer.add_metadata(ROSBAG2_RECORD, {"serialized_metadata": serialized_metadata(metadata)})
            self.writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
        except OSError as exc:
            self._fail(f"closing the bag failed: {exc}")
            self.final_state = "ABORTED"
            return
        write_metadata_yaml(self.bag_dir, metadata)
        self.final_state = state
