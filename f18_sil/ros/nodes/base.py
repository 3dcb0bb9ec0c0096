"""The part every node of the graph shares: its parameters declared from the scenario keys, the scenario
rebuilt and validated by the core, its core stepper, the readiness handshake."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import ENGINES, STEPPERS, role_stepper, schedule_of, sensor_model
from f18_sil.ros import delivery, identity
from f18_sil.ros import interfaces as itf
from f18_sil.ros import rosparams


class F18Node(Node):
    """Common part: parameters declared from the scenario schema, the scenario rebuilt and validated by the core."""

    role = ""

    def __init__(self, intra: Any = None, **kwargs: Any) -> None:
        super().__init__(self.role, **kwargs)  # /f18/plant: the namespace says f18 already
        # composed: the loop topics delivered within the process (f18_sil.ros.intra), None: over DDS
        self.intra = intra
        try:
            rosparams.declare(self, self.role)
        except ParameterException as exc:  # a -p override outside the descriptor's range or of the wrong type
            raise sc.ScenarioError(f"ROS parameter refused: {exc}") from exc
        self.scenario = sc.build(rosparams.document(self, self.role))  # ScenarioError: refused at start-up
        cfg = self.scenario.config
        self.cfg = cfg
        self.dt_ns = round(1e9 / cfg.rates.plant_hz)
        if abs(self.dt_ns * cfg.rates.plant_hz - 1e9) > 1e-6:
            raise sc.ScenarioError(f"rates.plant_hz = {cfg.rates.plant_hz}: the plant period must be an integer "
                                   "number of nanoseconds")
        self.sched = schedule_of(cfg)
        self.dt_s, self.n_inner, self.n_outer, self.n_steps = (self.sched.dt_s, self.sched.n_inner,
                                                               self.sched.n_outer, self.sched.n_steps)
        self.steady = RclClock(clock_type=ClockType.STEADY_TIME)
        self.declare_parameter("engine", "fast", ParameterDescriptor(
            description=f"the arithmetic: one of {list(ENGINES)}", read_only=True))
        self.engine = str(self.get_parameter("engine").value)
        if self.engine not in ENGINES:
            raise sc.ScenarioError(f"engine = {self.engine!r} is out of range; allowed: one of {list(ENGINES)}")
        if self.role in STEPPERS:  # the core stepper this node wraps, its compiled code loaded now
            self.stepper: Any = role_stepper(cfg, self.role, self.engine, warm=True)
        if self.role in ("outer", "inner"):  # what the laws see of the state (f18_sim.core.sensors)
            self.sensors = sensor_model(cfg, self.engine)
            self.sensors.accel(0, self.sensors.state(0, np.zeros(13))[:3])  # compiled or loaded now, not in step 0
        self.state_block_rows = self.sched.state_block_rows()
        self.reference_block_rows = self.sched.reference_block_rows()
        self._inputs: list[Any] = []
        self._outputs: list[Any] = []  # the lockstep writers (rclpy publishers)
        self._all_pubs: list[Any] = []  # every writer, announced with its GID on ready
        self.real_time = False  # the plant's run mode, from its RUNNING status: only then are stale samples skipped
        # who may drive this node: the publishers announced on ready (f18_sil.ros.identity)
        self.announced = identity.Publishers()
        self.ready_roles: set[str] = set()
        self.ready_bodies: dict[str, dict[str, Any]] = {}  # role -> its last ready message
        self._participant: str | None = None  # the GUID prefix of this node's DDS participant
        self._said_ready = False
        self._reported: dict[str, Any] | None = None  # the matching of the last ready said
        self.refused_total = 0
        self._ready_pub = self._pub("ready")
        self.create_subscription(itf.TOPICS["ready"][0], "ready", self._on_ready, itf.STATUS_QOS)
        if identity.unavailable() and self.role == "plant":
            self.get_logger().warning(f"publisher identities are not checked: {identity.unavailable()}")
        if self.role != "plant":
            self._ready_timer = self.create_timer(0.01, self._announce, clock=self.steady)
            self._status_sub = identity.VerifiedSubscription(
                self, itf.TOPICS["run_status"][0], "run_status", self._on_run_status, itf.STATUS_QOS,
                self.announced, self._on_refused)

    def _pub(self, topic: str):  # type: ignore[no-untyped-def]
        typ, qos, _, _, _ = itf.TOPICS[topic]
        pub = self.create_publisher(typ, topic, qos)
        self._all_pubs.append(pub)
        if qos is not itf.LOCKSTEP_QOS:
            return pub
        self._outputs.append(pub)
        if self.intra is not None and self.intra.carries(topic):
            return self.intra.publisher(identity.full_topic(self, topic), itf.BlockingPublisher(pub))
        return itf.BlockingPublisher(pub)

    def writers(self) -> list[Any]:
        """Every writer of the node's topics (the rclpy publishers, as made by :meth:`_pub`)."""
        return list(self._all_pubs)

    def _writers_matched(self) -> bool:
        """Every lockstep writer has matched every QoS-compatible reader the ROS graph knows on its topic. Discovery
        matches the two sides separately: a reader that sees the writer (and says ``ready``) may not be seen by the
        writer yet, and a VOLATILE writer would send its first samples past it (seen with two launches starting at
        once). An incompatible reader (a tool asking for TRANSIENT_LOCAL, or of another type) never matches and is
        not waited for."""
        return all(p.get_subscription_count() >= len(identity.compatible_readers(self, p)) for p in self._outputs)

    def _sub(self, topic: str, cb):  # type: ignore[no-untyped-def]
        """A loop input (raw bytes to ``cb``), passed on only from the publisher announced for it (within the
        process, composed: from the process's own publisher)."""
        typ, qos, _, _, _ = itf.TOPICS[topic]
        if self.intra is not None and self.intra.carries(topic):
            intra_sub = self.intra.subscribe(identity.full_topic(self, topic), cb)
            self._inputs.append(intra_sub)
            return intra_sub
        kind = (identity.ListenerSubscription if delivery.listener() and not identity.unavailable()
                else identity.VerifiedSubscription)
        sub = kind(self, typ, topic, cb, qos, self.announced, self._on_refused)
        self._inputs.append(sub)
        return sub

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):  # type: ignore[no-untyped-def]
        """rclpy's, its callback under the process's callback lock (f18_sil.ros.delivery)."""
        return super().create_subscription(msg_type, topic, delivery.guarded(callback), qos_profile, **kwargs)

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):  # type: ignore[no-untyped-def]
        """rclpy's, its callback under the process's callback lock (f18_sil.ros.delivery)."""
        return super().create_timer(timer_period_sec, delivery.guarded(callback), *args, **kwargs)

    def start_inputs(self) -> None:
        """Listener delivery: the loop inputs' messages reach the callbacks from now on (the node is built)."""
        for s in self._inputs:
            if isinstance(s, identity.ListenerSubscription):
                s.start()

    def _on_ready(self, msg) -> None:  # type: ignore[no-untyped-def]
        try:
            body = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(body, dict):
            role = str(body.get("role", "?"))
            self.ready_roles.add(role)
            self.announced.announce(body)
            if self.announced.speaks_for(role, body):  # not a node claiming another's role
                self.ready_bodies[role] = body

    def _on_refused(self, topic: str, gid: str, n: int) -> None:
        """A loop message from a publisher not announced in this run: refused, counted, logged (the first of each
        publisher, then every 1000th)."""
        self.refused_total += 1
        if n == 1 or n % 1000 == 0:
            self.get_logger().warning(f"refused {n} message(s) on {topic} from publisher {gid}: not announced in "
                                      "this run's ready handshake")

    def _on_run_status(self, raw: bytes) -> None:
        try:
            body = json.loads(deserialize_message(raw, itf.TOPICS["run_status"][0]).data)
        except (ValueError, AttributeError):
            return
        self.real_time = body.get("mode") == "real_time"
        if body.get("state") in ("RUNNING", "COMPLETED", "ABORTED"):
            self.announced.freeze()  # the run has started: every publisher of it is known

    def _inputs_known(self) -> bool:
        """The publisher of every input (and of run_status) has announced itself."""
        subs = [*self._inputs, *([self._status_sub] if self.role != "plant" else [])]
        return identity.unavailable() != "" or all(self.announced.known(s.topic) for s in subs)

    def matching(self) -> dict[str, Any] | None:
        """What this node's loop endpoints have matched (:func:`f18_sil.ros.identity.endpoint_matching`), or None
        without publisher identities."""
        if identity.unavailable():
            return None
        if self._participant is None:
            self._participant = identity.participant_of(identity.publisher_gid(self._ready_pub))
        reads: dict[str, int] = {}
        for s in self._inputs:
            if isinstance(s, identity.VerifiedSubscription):  # not an intra-process one
                reads[s.topic] = reads.get(s.topic, 0) + s.dds_readers
        return identity.endpoint_matching(self, self._participant, reads, self._outputs)

    def announce_ready(self) -> None:
        msg = itf.TOPICS["ready"][0]()
        self._reported = self.matching()
        msg.data = json.dumps(identity.announcement(self.role, self, self._all_pubs, self._reported))
        self._ready_pub.publish(msg)
        self._said_ready = True

    def reannounce(self) -> None:
        """Before the run starts: say ``ready`` again when what the endpoints have matched has changed (the plant
        starts once every writer has matched every reader of the run: f18_sil.ros.identity)."""
        if self._said_ready and not self.announced.frozen and self.matching() != self._reported:
            self.announce_ready()

    def _announce(self) -> None:
        """Say ``ready`` (with the GID of every publisher of this node) once every input has matched its publisher
        and knows it from its announcement, and every writer has matched its readers (the plant starts on
        everybody's ready); then again as its endpoints match more, until the run starts."""
        if self._said_ready:
            if self.announced.frozen:
                self._ready_timer.cancel()
            else:
                self.reannounce()
        elif (self._inputs and all(s.get_publisher_count() >= 1 for s in self._inputs) and self._writers_matched()
                and self._inputs_known()):
            self.announce_ready()

    def stop_inputs(self) -> None:
        """Listener delivery: no input callback from now on (before any node of the process is destroyed)."""
        identity.stop_all(self._inputs)

    def destroy_node(self) -> None:
        identity.destroy_all([*self._inputs, *([self._status_sub] if hasattr(self, "_status_sub") else [])])
        super().destroy_node()


def _skip_to_newest(node: Any, states: dict[int, Any], extra: dict[int, Any]) -> None:
    """A controller behind the plant in real time drops the stale samples and computes on the newest one, as a real
    loop that overran would; the plant holds its last command. In lockstep every sample is answered (with a command
    delay the plant runs ahead, so several states can be pending there)."""
    if node.real_time and len(states) > 1:
        newest = max(states)
        for k in [k for k in states if k < newest]:
            del states[k]
        for k in [k for k in extra if k < newest]:
            del extra[k]
        node.next_k = newest
