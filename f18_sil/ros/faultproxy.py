"""Message-level faults: a proxy node between a publisher and its readers, for scripts/fault_campaign.py and the tests.

The publishing node's topic is remapped to ``<topic>_raw``; the proxy takes the serialized messages from there and
republishes them on ``<topic>`` with a fault, from a given plant step on:

* ``drop``: the first message stamped at or after the onset step is not passed on;
* ``duplicate``: every message is passed on twice;
* ``delay``: every message is passed on after ``param`` seconds of wall time (steady clock);
* ``reorder``: every message is held until the next one of a second topic (``param``) has been passed on, so that
  the two arrive in the opposite order (e.g. omega_v_cmd after thrust_rate_cmd of the same outer step);
* ``freeze``: nothing from the onset on (on ``/clock``: time stops for every node but the plant).

In lockstep the protocol is keyed on step indices: a duplicate, a delay below ``lockstep_timeout_s`` or a reordering
must leave the run bit for bit unchanged, and a drop must end it ABORTED, naming the step.
"""

from __future__ import annotations

import struct
import time
from collections import deque
from pathlib import Path
from typing import Any

from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node

from f18_sil.ros import interfaces as itf

FAULTS = ("drop", "duplicate", "delay", "reorder", "freeze")


def _header_step(raw: bytes, dt_ns: int) -> int:
    """The step of a stamped message (JointState, Vector3Stamped: the header stamp comes first in the CDR)."""
    return (struct.unpack_from("<i", raw, 4)[0] * 1_000_000_000 + struct.unpack_from("<I", raw, 8)[0]) // dt_ns


class FaultProxy(Node):
    def __init__(self, topic: str, fault: str, onset_step: int, dt_ns: int, param: Any = None,
                 namespace: str = itf.NAMESPACE, **kwargs: Any) -> None:
        if fault not in FAULTS:
            raise ValueError(f"fault = {fault!r}; allowed: {FAULTS}")
        super().__init__(f"f18_fault_proxy_{topic.strip('/')}", namespace=namespace, **kwargs)
        typ, qos, _, _, _ = itf.TOPICS[topic]
        self.topic, self.fault, self.onset, self.dt_ns, self.param = topic, fault, onset_step, dt_ns, param
        self.pub = itf.BlockingPublisher(self.create_publisher(typ, topic, qos))
        # the relay takes over the topic from its publisher (now on <topic>_raw): announced as that role, so that
        # the readers accept it (f18_sil.ros.identity)
        import json

        from f18_sil.ros import identity

        self._ready_pub = self.create_publisher(itf.TOPICS["ready"][0], "ready", itf.STATUS_QOS)
        self._ready_pub.publish(itf.TOPICS["ready"][0](data=json.dumps(identity.announcement(
            itf.TOPICS[topic][2], self, [self.pub]))))
        self.create_subscription(typ, f"{topic}_raw", self._on_raw, qos, raw=True)
        self.dropped: list[int] = []
        self.passed = 0
        self._late: deque[tuple[float, bytes]] = deque()
        self._held: list[bytes] = []
        if fault == "delay":
            self.create_timer(0.0005, self._release_due, clock=RclClock(clock_type=ClockType.STEADY_TIME))
        if fault == "reorder":
            other_typ, other_qos, _, _, _ = itf.TOPICS[param]
            self.create_subscription(other_typ, param, self._on_other, other_qos, raw=True)

    def _active(self, raw: bytes) -> bool:
        return _header_step(raw, self.dt_ns) >= self.onset

    def _send(self, raw: bytes) -> None:
        self.pub.publish(raw)
        self.passed += 1

    def _on_raw(self, raw: bytes) -> None:
        if not self._active(raw):
            self._send(raw)
        elif self.fault == "drop" and not self.dropped:
            self.dropped.append(_header_step(raw, self.dt_ns))
        elif self.fault == "freeze":
            self.dropped.append(_header_step(raw, self.dt_ns))
        elif self.fault == "duplicate":
            self._send(raw)
            self._send(raw)
        elif self.fault == "delay":
            self._late.append((time.monotonic() + float(self.param), raw))
        elif self.fault == "reorder":
            self._held.append(raw)
        else:
            self._send(raw)

    def _release_due(self) -> None:
        now = time.monotonic()
        while self._late and self._late[0][0] <= now:
            self._send(self._late.popleft()[1])

    def _on_other(self, _raw: bytes) -> None:
        """The other topic's message has gone by: release what was held, now second."""
        held, self._held = self._held, []
        for raw in held:
            self._send(raw)


def run_with_message_fault(manifest: dict[str, Any], params_file: Path, topic: str, fault: str, onset_step: int,
                           param: Any = None, domain_id: int | None = None, plant_overrides: list | None = None,
                           timeout_s: float = 300.0) -> tuple[str, str, dict[str, Any]]:
    """The graph in one executor (as run_composed), with ``topic`` passing through a FaultProxy. Returns
    (end state, reason, nodes)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from f18_sil.ros.nodes import NODE_CLASSES, PlantNode
    from f18_sil.ros.recorder import RecorderNode
    from f18_sil.ros.run import spin_until, close_graph

    publisher_role = {"surface_cmd": "inner", "omega_v_cmd": "outer", "thrust_rate_cmd": "outer",
                      "reference": "reference", "/clock": "plant"}[topic]
    remap = ["-r", f"{topic}:={topic}_raw"]
    args = ["--ros-args", "-r", "__ns:=/f18", "--params-file", str(params_file)]
    sim = [Parameter("use_sim_time", Parameter.Type.BOOL, True)]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    nodes: dict[str, Any] = {}
    ex = EventsExecutor(context=ctx)
    try:
        for role in ("reference", "outer", "inner"):
            extra = remap if role == publisher_role else []
            nodes[role] = NODE_CLASSES[role](context=ctx, cli_args=args + extra, parameter_overrides=sim)
        nodes["plant"] = PlantNode(context=ctx, cli_args=args + (remap if publisher_role == "plant" else []),
                                   parameter_overrides=plant_overrides or [])
        nodes["recorder"] = RecorderNode(Path(manifest["bag_dir"]), manifest["run_id"], manifest,
                                         int(manifest["dt_ns"]), manifest["expected_counts"], context=ctx,
                                         parameter_overrides=sim)
        nodes["proxy"] = FaultProxy(topic, fault, onset_step, int(manifest["dt_ns"]), param, context=ctx)
        for n in nodes.values():
            ex.add_node(n)
        plant, rec = nodes["plant"], nodes["recorder"]
        t_end = time.monotonic() + timeout_s
        spin_until(ex, lambda: bool(plant.end_state and rec.complete()) or time.monotonic() >= t_end)
        return plant.end_state or "ABORTED", plant.end_reason or "timeout", nodes
    finally:
        close_graph(nodes, ex)
        rclpy.try_shutdown(context=ctx)


def main(argv: list[str] | None = None) -> int:
    """``python -m f18_sil.ros.faultproxy TOPIC FAULT ONSET_STEP [PARAM] [--set k=v ...] --bag-dir DIR``: one
    in-process run with the fault; prints a JSON line {end_state, reason, dropped, bag} (scripts/fault_campaign.py)."""
    import argparse
    import json
    import sys

    from rclpy.parameter import Parameter

    from f18_sil.core import scenario as sc
    from f18_sil.ros.launch import domain_lease, prepare_run

    ap = argparse.ArgumentParser(prog="f18-fault-proxy")
    ap.add_argument("topic", choices=("surface_cmd", "omega_v_cmd", "thrust_rate_cmd", "/clock"))
    ap.add_argument("fault", choices=FAULTS)
    ap.add_argument("onset_step", type=int)
    ap.add_argument("param", nargs="?", default=None)
    ap.add_argument("--scenario", default="paper-fc1-turn")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--bag-dir", required=True)
    ap.add_argument("--lockstep-timeout", type=float, default=2.0)
    a = ap.parse_args(argv)
    param: Any = a.param
    if a.fault == "delay":
        param = float(a.param)
    scen = sc.load(a.scenario, a.set, "multirate")
    setup = prepare_run(scen, Path(a.bag_dir))
    with domain_lease() as domain:
        state, reason, nodes = run_with_message_fault(
            setup.manifest, setup.params_file, a.topic, a.fault, a.onset_step, param, domain_id=domain,
            plant_overrides=[Parameter("lockstep_timeout_s", Parameter.Type.DOUBLE, a.lockstep_timeout)])
        dropped = nodes["proxy"].dropped
    print(json.dumps({"end_state": state, "reason": reason, "dropped": dropped, "bag": str(setup.bag_dir)}))
    sys.stdout.flush()
    return 0 if state == "COMPLETED" else 3


if __name__ == "__main__":
    import sys

    sys.exit(main())
