"""``f18-sil replay BAG [--rate R] [--topics T ...]``: publish a bag again, like ``ros2 bag play --clock``.

Messages go out serialized, as recorded, on their recorded topics and types, paced by their log times divided by
``rate`` on the steady clock (``--rate 0``: as fast as the readers take them). ``/clock`` is published from the
recorded clock messages when the bag has them (a lockstep bag does: exact sim time), otherwise synthesised at each
message's log time.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path
from typing import Any

from f18_sil.bag import BagError, checked_scan, mcap_errors


def _msg_class(type_name: str) -> type:
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def iter_raw(bag: str | Path, topics: list[str] | None = None):  # type: ignore[no-untyped-def]
    """(topic, type name, log_time ns, raw bytes) in log-time order: a COMPLETE bag, or the intact prefix of a
    TRUNCATED one (said on stderr); CORRUPT and FOREIGN are a BagError."""
    s = checked_scan(bag)
    if s.kind == "TRUNCATED":
        print(f"replay: {s.path}: TRUNCATED: {s.detail}; replaying the intact prefix", file=sys.stderr)
    with mcap_errors(s.path):
        for m in sorted(s.messages, key=lambda m: m.log_time):
            ch = s.channels[m.channel_id]
            if topics is None or ch.topic in topics:
                schema = s.schemas.get(ch.schema_id)
                yield ch.topic, schema.name if schema else "", m.log_time, m.data


def replay(bag: str | Path, rate: float = 1.0, topics: list[str] | None = None, context: Any = None,
           domain_id: int | None = None, settle_s: float = 1.0, wait_subscribers_s: float = 0.0,
           foxglove_port: int | None = None, foxglove_wait_s: float = 0.0,
           progress: Any = None) -> dict[str, int]:
    """Publish the bag; returns messages published per topic. ``wait_subscribers_s`` > 0: first wait (up to that long)
    until every topic has a matched subscriber, so that a recorder on VOLATILE topics misses nothing.
    ``foxglove_port``: also serve every message to Foxglove (:mod:`f18_sil.ros.liveview`), after waiting up to
    ``foxglove_wait_s`` for a Foxglove client to subscribe (0: no wait). ``progress(done, total)``: the messages
    published so far."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rosgraph_msgs.msg import Clock

    from f18_sil.ros.interfaces import LATCHED_QOS, LOCKSTEP_QOS, STATUS_QOS, BlockingPublisher

    import math

    if not (math.isfinite(rate) and 0.0 <= rate <= 1e6):
        raise BagError(f"--rate = {rate} is out of range; allowed: [0, 1e6] (0: as fast as possible)")
    if not (math.isfinite(wait_subscribers_s) and 0.0 <= wait_subscribers_s <= 3600.0):
        raise BagError(f"--wait-subscribers = {wait_subscribers_s} is out of range; allowed: [0, 3600] s")
    if not (math.isfinite(foxglove_wait_s) and 0.0 <= foxglove_wait_s <= 3600.0):
        raise BagError(f"--foxglove-wait = {foxglove_wait_s} is out of range; allowed: [0, 3600] s")
    if foxglove_port is not None:
        from f18_sil.ros.liveview import check_port

        try:
            check_port(foxglove_port)
        except ValueError as exc:
            raise BagError(str(exc)) from None
    messages = list(iter_raw(bag, topics))
    if not messages:
        raise BagError(f"{bag}: nothing to replay (topics {topics or 'all'})")
    have_clock = any(t == "/clock" for t, _, _, _ in messages)
    own = context is None
    if own:
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node("f18_replay", context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    pubs: dict[str, Any] = {}
    counts: dict[str, int] = {}
    view = None
    try:
        for t, tname, _, _ in messages:
            if t not in pubs:
                qos = (STATUS_QOS if t.endswith(("/run_status", "/ready")) else
                       LATCHED_QOS if t.endswith("/reference_path") else LOCKSTEP_QOS)
                pub = node.create_publisher(_msg_class(tname), t, qos)
                pubs[t] = BlockingPublisher(pub) if qos is LOCKSTEP_QOS else pub
                counts[t] = 0
        if not have_clock:
            pubs["/clock"] = BlockingPublisher(node.create_publisher(Clock, "/clock", LOCKSTEP_QOS))
        # let subscribers match before the first message (VOLATILE topics)
        t_end = time.monotonic() + settle_s
        while time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.02)
        if wait_subscribers_s > 0:
            t_end = time.monotonic() + wait_subscribers_s
            while any(p.get_subscription_count() == 0 for p in pubs.values()):
                if time.monotonic() > t_end:
                    lonely = sorted(t for t, p in pubs.items() if p.get_subscription_count() == 0)
                    raise BagError(f"no subscriber matched {lonely} within --wait-subscribers {wait_subscribers_s} s")
                executor.spin_once(timeout_sec=0.02)
        if foxglove_port is not None:
            from f18_sil.ros.liveview import FoxgloveView

            view = FoxgloveView(foxglove_port, topics={t: tname for t, tname, _, _ in messages})
            print(f"replay: serving Foxglove at {view.url}" + (f"; waiting up to {foxglove_wait_s:g} s for a client"
                                                              if foxglove_wait_s else ""), flush=True)
            if foxglove_wait_s:
                view.wait_for_client(foxglove_wait_s)
        t0_bag = messages[0][2]
        t0_wall = time.monotonic()
        for topic, tname, log_ns, raw in messages:
            if rate > 0:
                due = t0_wall + (log_ns - t0_bag) / 1e9 / rate
                while (now := time.monotonic()) < due:
                    executor.spin_once(timeout_sec=min(0.01, due - now))
            if not have_clock:
                c = Clock()
                c.clock.sec, c.clock.nanosec = log_ns // 1_000_000_000, log_ns % 1_000_000_000
                pubs["/clock"].publish(c)
            pubs[topic].publish(raw)
            if view is not None:
                view.log(topic, tname, log_ns, raw)
            counts[topic] += 1
            if progress is not None:
                progress(sum(counts.values()), len(messages))
        for p in pubs.values():
            p.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
        return counts
    finally:
        if view is not None:
            view.close()
        node.destroy_node()
        executor.shutdown()
        if own:
            rclpy.try_shutdown(context=context)
