"""The plant node: owns sim time, steps the plant (the core's PlantStepper: the step, the checks and the rows in one
call), waits at the command barrier (:mod:`f18_sil.ros.barrier`), paces real time, publishes.

Lockstep protocol: the plant owns time and publishes only what a controller needs, when it needs it. At every inner
step k (k % n_inner == 0) it publishes ``state``: a block with one row per plant step since the previous inner step,
the last row being x(k). At every outer step it publishes ``/clock`` and ``odom``, once the commands of that step
arrived (they are off the critical path; see PlantNode._publish_clock_odom). The reference runs one outer
period ahead: on ``/clock(k)`` it publishes the ``reference`` block of the next outer period (at k = 0 the first two),
so the outer law never waits for it. At outer steps the outer law answers ``state(k)`` + the reference row k with
``omega_v_cmd(k)`` and ``thrust_rate_cmd(k)``; at inner steps the inner law answers ``state(k)`` (+ ``omega_v_cmd(k)``
at outer steps) with ``surface_cmd(k)``. The plant advances from k only when the commands stamped k have arrived
(stamped k - d with a command delay of d = ``rates.command_delay_steps`` plant steps: the core's delay line),
so the inner loop always uses the outer sample of the same step k (as the core's ``multirate`` run does), and the
run is bit-identical to it. Controllers are driven by the state messages (the step index is in the message), never
by sim-time timers. The bag still holds every plant step (the blocks), at a fraction of the messages.

``engine`` (a ROS parameter of every node, default ``fast``): the core steppers' step functions compiled
(ahead of time, :mod:`f18_sil.core.native`, or by numba, :mod:`f18_sil.core.compiled`); ``reference`` runs the same
functions as written, in Python (bit for bit the same).

Liveness, on the steady clock (``time.monotonic``) and keyed on the commands' own step index: in lockstep a command
missing for longer than ``lockstep_timeout_s`` ends the run ABORTED (a node that died or hangs); in real time a late
command is held, for at most ``max_held_steps`` plant steps, then the run ends ABORTED. The plant checks each new
state before it publishes it, so a non-finite or out-of-envelope state ends the run at that step, named.
"""

from __future__ import annotations

import json
import math
import os
import time
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.serialization import deserialize_message

from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import check_envelope, envelope_constants, sensor_model
from f18_sil.core.errors import F18SilError
from f18_sil.core.schedule import inner_fires, outer_fires, run_length
from f18_sil.core.odometry import NavigationCovariance, attitude, odometry_si, quaternion_xyzw, specific_force_frd
from f18_sil.core.wire_units import FT_M, LBF_N, SCALE, state_through_wire
from f18_sil.ros import delivery, identity
from f18_sil.ros import interfaces as itf
from f18_sil.ros import rosparams
from f18_sil.ros.barrier import CommandBarrier
from f18_sil.ros.nodes.base import F18Node
from f18_sil.ros.nodes.stats import LoopStats
from f18_sil.ros.stop import STOP, abort_reason
from f18_sil.ros.wire import BlockWire, ClockWire, ImuWire, NavOdometryWire, OdometryWire, SurfaceWire

#: a foreign publisher's node before its name is known (the graph's _NODE_NAME_UNKNOWN_, or one counted by the
#: inputs before the scan saw it)
UNNAMED = "?"


def _node_of(info: Any) -> str | None:
    """A publisher's node as /namespace/name, or None while its participant's node names have not arrived."""
    if info.node_name == "_NODE_NAME_UNKNOWN_" or info.node_namespace == "_NODE_NAMESPACE_UNKNOWN_":
        return None
    return f"{info.node_namespace.rstrip('/')}/{info.node_name}"


class PlantNode(F18Node):
    """Integrates the plant (f18_sim.core.stepper.PlantStepper), owns sim time, publishes /clock and the state."""

    role = "plant"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        try:
            node_params = rosparams.declare_node_params(self, self.role)
            self.declare_parameter("wait_for_recorder", True, ParameterDescriptor(
                description="start only once the recorder is ready", read_only=True))
            self.declare_parameter("real_time_factor", 0.0, ParameterDescriptor(
                description="0: lockstep; (0, 100]: sim s per wall s", read_only=True))
        except ParameterException as exc:
            raise sc.ScenarioError(f"ROS parameter refused: {exc}") from exc
        # fault injection (scripts/fault_campaign.py): a nan in the state at this step (-1: never)
        self.inject_nan_k = node_params["inject_nan_state_at_step"]
        self.max_held_steps = node_params["max_held_steps"]
        self.rt_factor = float(self.get_parameter("real_time_factor").value)
        if not (math.isfinite(self.rt_factor) and 0.0 <= self.rt_factor <= 100.0):
            raise sc.ScenarioError(f"real_time_factor = {self.rt_factor} is out of range; allowed: 0 (lockstep) "
                                   "or (0, 100] (sim s per wall s)")
        self.stats = LoopStats(self.n_inner * self.dt_s, self.n_outer * self.dt_s, self.n_outer)
        self._t0_wall = 0.0
        self.timeout_s = node_params["lockstep_timeout_s"]
        self.start_timeout_s = node_params["start_timeout_s"]
        self.env = envelope_constants(self.cfg)
        # the state rows since the last inner step (the next block), and the two messages of the inner loop in
        # their serialized form (f18_sil.ros.wire: no rclpy message objects per step)
        self._rows = np.empty((max(self.n_inner, 1), len(itf.LABELS["state"])))
        self._n_rows = 0
        self._state_si = SCALE["state"]  # the rows go out in SI (f18_sil.core.wire_units)
        self.surface_wire = SurfaceWire()
        self.thrust_wire = BlockWire("thrust_rate_cmd", labelled=True, rows=(1,))
        self._outputs_learnt = False  # the codecs of what it publishes in the run: _learn_output_codecs
        self.nav_sensors = sensor_model(self.cfg, "reference") if self.cfg.sensors.on else None
        self.nav_covariance = NavigationCovariance(self.cfg.sensors, self.dt_s)
        self.pub_clock = self._pub("/clock")
        self.pub_state = self._pub("state")
        self.pub_outer_state = self._pub("outer_state")
        self.pub_odom = self._pub("odom")
        self.pub_nav_odom = self._pub("nav/odom")
        self.pub_imu = self._pub("imu")
        self.pub_status = self._pub("run_status")
        self._sub("surface_cmd", self._on_surface)
        self._sub("thrust_rate_cmd", self._on_thrust)
        # foreign publishers on the loop topics (f18_sil.ros.identity): what the plant refused, what it saw elsewhere
        self.max_foreign = node_params["max_foreign_messages"]
        self.foreign: dict[str, dict[str, Any]] = {}  # gid -> {topic, node, messages}
        self._sentinels: dict[str, Any] = {}  # topic -> a GidReader counting a foreign publisher's messages there
        self._next_scan = 0.0
        self.announce_ready()  # the controllers wait for the plant's publishers before they say ready
        self._t_ready: float | None = None
        self._unmatched = ""  # what kept the run from starting before the settle time, if it waited for it
        self._settled = 0.0  # how long after everybody was ready the run started without a full match
        # an outer step whose /clock, odom and imu wait: (k, x, the deflections in force over the step to k)
        self._clock_due: tuple[int, np.ndarray, np.ndarray] | None = None
        self.barrier = CommandBarrier(self.sched, self.max_held_steps)
        self.started = False
        self.end_state: str | None = None
        self.end_reason = ""
        self._t_created = time.monotonic()
        self._t_last_progress = time.monotonic()
        self._progress_file = os.environ.get("F18_PROGRESS_FILE", "")  # the launcher's progress bar reads it
        self._next_progress = 0.0
        self._watchdog = self.create_timer(0.05, self._tick, clock=self.steady)
        # until the run starts, the start-up checks at START_POLL_S too: the handshake ends on a tick
        self._start_poll = self.create_timer(self.START_POLL_S, self._tick, clock=self.steady)
        if self._progress_file:  # step 0 at once: the launcher's wait for the nodes ends here, before the handshake
            self._write_progress(time.monotonic())

    # -- start-up and liveness (steady clock) ---------------------------------------------------------------------
    SETTLE_S = 0.3  # after everybody's reader side matched, the writer sides' time to match too, when the ready
    # messages do not report what they matched (f18_sil.ros.identity.unmatched)
    MATCH_WAIT_S = 5.0  # when they do: the longest wait for a writer to match a reader it has not matched yet
    START_POLL_S = 0.01  # how often the graph is looked at before the run starts

    def _learn_output_codecs(self) -> None:
        """The codecs of what the plant publishes once the run has started (state and outer_state blocks, /clock,
        odom, nav/odom, imu), learnt from rclpy's serializer (f18_sil.ros.wire): about 0.15 s of CPU, the most of
        any node's, so they are learnt when the handshake's settle begins, with the other nodes set up and idle,
        instead of in the construction, which ends the start-up of all five processes on two cores."""
        if self._outputs_learnt:
            return
        self.state_wire = BlockWire("state", rows=self.state_block_rows)
        self.outer_state_wire = BlockWire("outer_state", labelled=True, rows=(1,))
        self.clock_wire, self.odom_wire, self.imu_wire = ClockWire(), OdometryWire(), ImuWire()
        # nav/odom: the state as the controllers see it, with the sensor model's covariances (f18_sil.core.odometry)
        self.nav_odom_wire = NavOdometryWire()
        self._outputs_learnt = True

    def _graph_ready(self) -> bool:
        """Every node announced ready, and the plant's own endpoints are matched; then a short settle time."""
        record = bool(self.get_parameter("wait_for_recorder").value)
        need = {"reference", "outer", "inner"} | ({"recorder"} if record else set())
        ok = (need <= self.ready_roles and self.pub_state.get_subscription_count() >= 1 + record
              and self.pub_outer_state.get_subscription_count() >= 1 + record
              and self.pub_odom.get_subscription_count() >= record  # odom's only reader is the recorder
              and self.pub_clock.get_subscription_count() >= 1  # the reference (or a relay: f18_sil.ros.faultproxy)
              and all(s.get_publisher_count() >= 1 for s in self._inputs) and self._writers_matched()
              and self._inputs_known())
        if not ok:
            self._t_ready = None
            return False
        if self._t_ready is None:
            self._t_ready = time.monotonic()
            self._learn_output_codecs()  # within the settle
        # composed, within the process (f18_sil.ros.intra): the loop's readers need no DDS match, and no settle
        if self.intra is not None:
            return True
        # every writer of the run has matched every reader of the run, each by its GID: no settle needed
        own = self.matching()
        # the plant's own readers (of the commands) as it sees them now, with everybody else's as reported
        bodies = dict(self.ready_bodies, plant=dict(own or {}, writers={}))
        self._unmatched = (identity.unmatched(bodies, need | {"plant"}, own["writers"]) if own is not None
                           else "no identities") or self._unheard_ready()
        if not self._unmatched:
            return True
        waited = time.monotonic() - self._t_ready
        if own is not None and identity.all_report(bodies, need | {"plant"}):
            # a writer has not matched a reader of the run yet: waited for, not settled past (bounded, then said)
            if waited < self.MATCH_WAIT_S:
                return False
            self.get_logger().warning(f"starting after {self.MATCH_WAIT_S} s although {self._unmatched}: that "
                                      "reader may miss the run's first messages")
            self._settled = self.MATCH_WAIT_S
            return True
        self._settled = self.SETTLE_S
        return waited >= self.SETTLE_S

    def _unheard_ready(self) -> str:
        """A publisher on ``ready`` that no ready message of this run names as its own (a node on this domain whose
        announcement has not arrived: it may claim a role of this run, which must stop the run before it starts),
        or ""."""
        topic = identity.full_topic(self, "ready")
        heard = {b.get("publishers", {}).get(topic) for b in self.ready_bodies.values()}
        unheard = sorted({identity.gid_hex(i.endpoint_gid) for i in self.get_publishers_info_by_topic(topic)} - heard)
        return f"the announcement of the ready publisher {unheard[0]} has not arrived" if unheard else ""

    def finish_stopped(self) -> None:
        """SIGINT/SIGTERM to this process mid-run: ABORTED on the record, with the launcher's reason."""
        why = abort_reason("SIGINT/SIGTERM: stopped by the launcher or the user")
        self._finish("ABORTED", f"stopped at step {self.stepper.k}: {why}")

    PROGRESS_S = 0.5

    def _write_progress(self, now: float) -> None:
        """The step reached, for the launcher's progress bar: "k n_steps", replaced whole (never read half-way)."""
        self._next_progress = now + self.PROGRESS_S
        tmp = self._progress_file + ".tmp"
        try:
            with open(tmp, "w") as f:
                f.write(f"{self.stepper.k} {self.n_steps}\n")
            os.replace(tmp, self._progress_file)
        except OSError:
            self._progress_file = ""  # a progress bar is not worth a failed run

    def _tick(self) -> None:
        now = time.monotonic()
        if self._progress_file and self.started and now >= self._next_progress:
            self._write_progress(now)
        if self.end_state is not None:
            return
        if STOP:  # looked at here too: in one busy process (--composed) the executor's spin may not return
            self.finish_stopped()
            return
        if not self.started:
            if self.announced.conflicts:
                self._finish("ABORTED", "refused to start: " + "; ".join(self.announced.conflicts)
                             + " (another node on this ROS domain claims a role of this run)")
            elif self._graph_ready():  # the output codecs learnt by now, in the settle
                self.announced.freeze()
                self.started = True
                self._start_poll.cancel()
                self._t_last_progress = now
                how = (f" after {self._settled} s ({self._unmatched})" if self._unmatched
                       else " (every writer has matched every reader)" if self.intra is None else "")
                self._status("RUNNING", "graph connected" + how
                             + (f", real time x{self.rt_factor:g}" if self.rt_factor else ", lockstep"))
                self._t0_wall = time.monotonic()
                if self._first_step() and self.rt_factor == 0.0:
                    self._try_advance()  # with a command delay, the first steps need no command
            elif now - self._t_created > self.start_timeout_s:
                need = {"reference", "outer", "inner", "recorder"} - self.ready_roles
                unannounced = [s.topic for s in self._inputs if not self.announced.known(s.topic)]
                self._finish("ABORTED", f"graph not connected within start_timeout_s = {self.start_timeout_s} s: "
                                        f"not ready: {sorted(need) or 'none'} (a node missing, or incompatible "
                                        "QoS)" + (f"; no publisher announced for {unannounced} (a ready message "
                                                  "without its publishers' GIDs: docs/NODE_CONTRACT.md)"
                                                  if unannounced and not need else ""))
            return
        if now >= self._next_scan:
            self._next_scan = now + self.SCAN_S
            self._scan_foreign()
            if self.end_state is not None:
                return
        if now - self._t_last_progress > self.timeout_s:
            k = self.stepper.k
            missing = self.barrier.missing(k)
            self._finish("ABORTED", f"step {k} (t = {k * self.dt_s:.3f} s): no {', '.join(missing)} within "
                                    f"lockstep_timeout_s = {self.timeout_s} s")

    # -- foreign publishers ---------------------------------------------------------------------------------------
    SCAN_S = 0.5  # how often the loop topics' writers are compared with the announced ones

    def _loop_topics(self) -> list[str]:
        ns = self.get_namespace().rstrip("/")
        return [t if t.startswith("/") else f"{ns}/{t}" for t, v in itf.TOPICS.items() if t != "ready"]

    def _scan_foreign(self) -> None:
        """A writer on a loop topic that nobody announced: named in the log once, and its messages counted from
        then on (a reader of that topic for the plant alone); past max_foreign_messages the run ends ABORTED."""
        for topic in self._loop_topics():
            for info in self.get_publishers_info_by_topic(topic):
                gid = identity.gid_hex(info.endpoint_gid)
                if gid == self.announced.gids.get(topic):
                    continue
                if gid in self.foreign:
                    self._name_foreign(gid, info)
                    continue
                self.foreign[gid] = {"topic": topic, "node": _node_of(info) or UNNAMED, "messages": 0}
                self.get_logger().warning(f"foreign publisher on {topic}: {self.foreign[gid]['node']} ({gid}), not "
                                          "announced in this run's ready handshake; its messages are refused")
                # the inputs read over DDS count what they refuse themselves (within the process, composed, the
                # inputs never see a foreign message: the sentinel counts them)
                inputs = {s.topic for s in self._inputs if isinstance(s, identity.VerifiedSubscription)}
                if topic not in self._sentinels and topic not in inputs and not identity.unavailable():
                    self._sentinels[topic] = None  # made where no listener runs (f18_sil.ros.delivery)
                    delivery.main_loop_job(lambda topic=topic: self._make_sentinel(topic))
        for topic, reader in self._sentinels.items():
            if reader is None:
                continue
            own = self.announced.gids.get(topic)
            for gid, _ in reader.take():
                if gid != own:
                    self._count_foreign(topic, gid)

    def _make_sentinel(self, topic: str) -> None:
        typ = itf.TOPICS[topic if topic == "/clock" else topic[len(self.get_namespace().rstrip("/")) + 1:]][0]
        self._sentinels[topic] = identity.GidReader(self, typ, topic, itf.SENTINEL_QOS)
        if self.intra is not None:  # composed: our own publishers leave it to the foreign one
            self.intra.own_dds_reader(topic)

    def _name_foreign(self, gid: str, info: Any) -> None:
        """A foreign publisher first seen before its participant's node names arrived (the graph then reports
        _NODE_NAME_UNKNOWN_): named once they do."""
        entry, node = self.foreign[gid], _node_of(info)
        if node is not None and entry["node"] == UNNAMED:
            entry["node"] = node
            self.get_logger().warning(f"foreign publisher {gid} on {entry['topic']} is node {node}")

    def _rename_foreign(self) -> None:
        """The last look for the names of the foreign publishers still unnamed, before the run's end is reported."""
        for topic in {e["topic"] for e in self.foreign.values() if e["node"] == UNNAMED}:
            for info in self.get_publishers_info_by_topic(topic):
                gid = identity.gid_hex(info.endpoint_gid)
                if gid in self.foreign:
                    self._name_foreign(gid, info)

    def _on_refused(self, topic: str, gid: str, n: int) -> None:
        super()._on_refused(topic, gid, n)
        self._count_foreign(topic, gid)

    def _count_foreign(self, topic: str, gid: str) -> None:
        entry = self.foreign.setdefault(gid, {"topic": topic, "node": UNNAMED, "messages": 0})
        entry["messages"] += 1
        total = sum(e["messages"] for e in self.foreign.values())
        if total > self.max_foreign and self.end_state is None and self.started:
            self._finish("ABORTED", f"{total} loop messages from publishers not announced in this run "
                                    f"(max_foreign_messages = {self.max_foreign}), the last on {topic} from {gid}")

    def foreign_summary(self) -> dict[str, Any]:
        return {"refused_by_plant": self.refused_total,
                "messages": sum(e["messages"] for e in self.foreign.values()),
                "publishers": {g: dict(e) for g, e in self.foreign.items()}}

    def destroy_node(self) -> None:
        self.stop_inputs()  # before any reader goes (f18_sil.ros.delivery)
        for reader in self._sentinels.values():
            if reader is not None:
                reader.destroy()
        self._sentinels.clear()
        super().destroy_node()

    # -- lockstep ---------------------------------------------------------------------------------------------------
    def _on_surface(self, raw: bytes) -> None:
        got = self.surface_wire.decode(raw)
        if got is None:  # not in the layout the inner node writes: rclpy's deserializer reads it
            msg = deserialize_message(raw, itf.TOPICS["surface_cmd"][0])
            got = itf.from_time_msg(msg.header.stamp), msg.position
        k = got[0] // self.dt_ns
        self.barrier.put("inner", k, np.array(got[1], dtype=float))
        self.stats.arrived("inner", k, time.monotonic())
        self._t_last_progress = time.monotonic()
        if self._clock_due is not None and self._clock_due[0] <= k:
            self._publish_clock_odom()
        if self.rt_factor == 0.0:
            self._try_advance()

    def _on_thrust(self, raw: bytes) -> None:
        row = self.thrust_wire.read(raw)[0]
        k = int(row[1])
        self.barrier.put("outer", k, float(row[2]) / LBF_N)
        self.stats.arrived("outer", k, time.monotonic())
        self._t_last_progress = time.monotonic()
        if self.rt_factor == 0.0:
            self._try_advance()

    # -- real time ----------------------------------------------------------------------------------------------------
    def next_due_s(self) -> float:
        """Seconds of wall time until the next plant step is due (real time), or a polling period (lockstep)."""
        if self.rt_factor == 0.0 or not self.started or self.end_state is not None:
            return 0.05
        due = self._t0_wall + (self.stepper.k + 1) * self.dt_s / self.rt_factor
        return max(0.0, due - time.monotonic())

    def rt_poll(self) -> None:
        """Real time: take every step that is due. The newest command at or before the step is applied (held when
        late); a command for the step itself missing at that moment is a missed deadline."""
        if self.rt_factor == 0.0 or not self.started:
            return
        while self.end_state is None:
            k = self.stepper.k
            due = self._t0_wall + (k + 1) * self.dt_s / self.rt_factor
            now = time.monotonic()
            if now < due:
                return
            self.stats.step_late(now - due)
            stale = self.barrier.hold(k, self.stats)
            if stale:
                self._finish("ABORTED", stale)
                return
            if not self._steps(k, 1):
                return

    def _end_if_last(self, k: int) -> bool:
        """At the last step: the final envelope check and the end of the run; False when the run has ended."""
        if k < self.n_steps:
            return True
        try:
            check_envelope(self.stepper.x, self.barrier.delta, self.cfg, k * self.dt_s, self.barrier.thrust_rate)
        except F18SilError as exc:
            self._finish("ABORTED", f"diverged: {exc}")
            return False
        self._finish("COMPLETED", f"{self.n_steps} steps")
        return False

    def _try_advance(self) -> None:
        """Lockstep: take the steps whose commands have all arrived, as many at a time as the schedule allows."""
        while self.started and self.end_state is None:
            k = self.stepper.k
            if not self.barrier.take(k):
                return
            self._t_last_progress = time.monotonic()
            if not self._steps(k, run_length(self.sched, k)):
                return

    def _steps(self, k: int, n: int) -> bool:
        """``n`` plant steps from k with the commands in force (at most :func:`run_length`), their rows, and what
        is due at the step reached (:meth:`_publish_ticks`); False when the run ended."""
        if not self._end_if_last(k):
            return False
        delta, thrust_rate = self.barrier.delta, self.barrier.thrust_rate
        j, status, code = self.stepper.step_rows(delta, thrust_rate, self.env, self.inject_nan_k, self._rows,
                                                 self._n_rows, n)
        self._n_rows += j
        if status == 0:
            return self._publish_ticks()
        k_bad = self.stepper.k
        if code > 8:
            why = self.cfg.envelope.command_message(code - 8, delta, thrust_rate, k_bad * self.dt_s)
        else:
            why = self.cfg.envelope.state_message(code, self.stepper.x, self.cfg.truth.alpha0_rad, k_bad * self.dt_s)
        self._finish("ABORTED", f"diverged: {why}")
        return False

    def _first_step(self) -> bool:
        """The row of x(0), its check, and what step 0 publishes."""
        code = self.stepper.first_row(self.env, self.inject_nan_k, self._rows[0])
        if code:
            x = self._rows[0, 2:15]
            self._finish("ABORTED", "diverged: " + self.cfg.envelope.state_message(code, x, self.cfg.truth.alpha0_rad,
                                                                                    0.0))
            return False
        self._n_rows = 1
        return self._publish_ticks()

    def _publish_ticks(self) -> bool:
        """At inner steps (and the last) the state block; at outer steps (and the last) the outer state row,
        /clock and odom. The longest chain goes first: outer_state (outer, then inner), then state (inner); /clock
        (the reference, which runs a period ahead) and odom (tools) wait for the step's commands
        (:meth:`_publish_clock_odom`), except at the first and the last step."""
        k = self.stepper.k
        last = k >= self.n_steps
        outer_tick = outer_fires(self.sched, k) or last
        if inner_fires(self.sched, k) or last:
            if outer_fires(self.sched, k):
                self.pub_outer_state.publish(self.outer_state_wire.encode(self._rows[self._n_rows - 1]
                                                                          * self._state_si))
            self.pub_state.publish(self.state_wire.encode(self._rows[:self._n_rows] * self._state_si))
            self._n_rows = 0
            self._publish_clock_odom()  # an earlier outer step's, when its commands came late or not at all
        now = time.monotonic()
        if inner_fires(self.sched, k):
            self.stats.sent("inner", k, now)
        if outer_fires(self.sched, k):
            self.stats.sent("outer", k, now)
        if outer_tick:
            self._clock_due = (k, self.stepper.x.copy(), np.array(self.barrier.delta, dtype=float))
            if k == 0 or last:  # the reference's first blocks answer /clock(0); at the end no command comes
                self._publish_clock_odom()
        return True

    def _publish_clock_odom(self) -> None:
        """/clock and odom of the outer step k reached last (:meth:`_publish_ticks`; its state kept), published once
        the commands of step k arrived, or after the next inner step's state, whichever comes first. Both are off
        the critical path (the reference answers /clock a period ahead; odom is for tools), and their readers (the
        reference, every node's sim-time TimeSource, the recorder) would otherwise wake while the outer and inner
        laws compute: in real time that was part of the inner latency at outer steps, and so of the period p99
        (scripts/trace_timeline.py shows where each callback runs)."""
        if self._clock_due is None:
            return
        k, x, delta = self._clock_due
        self._clock_due = None
        t_ns = k * self.dt_ns
        self.pub_clock.publish(self.clock_wire.encode(t_ns))
        th, ph, psi = attitude(x)
        q = quaternion_xyzw((th, ph, psi))  # odom's and imu's orientation
        odom = odometry_si(x, q)
        self.pub_odom.publish(self.odom_wire.encode(t_ns, odom))
        self.pub_nav_odom.publish(self.nav_odom_wire.encode(t_ns, self._nav_odom_values(k, x, odom)))
        accel = self.stepper.true_accel_ned(x, delta, k)  # ft/s^2, the true airframe in the step's gust
        f = specific_force_frd(accel, self.cfg.truth.g0_ft_s2, (th, ph, psi))
        self.pub_imu.publish(self.imu_wire.encode(t_ns, (*q, *x[9:12], *(c * FT_M for c in f))))

    def _nav_odom_values(self, k: int, x: np.ndarray, odom: tuple[float, ...]) -> tuple[float, ...]:
        """nav/odom's 85 values at step k: the odometry of the state the controllers see (the truth ``x`` through
        the wire and the sensors: f18_sil.ros.nodes.base), then its pose and twist covariances; without sensors
        the truth's ``odom`` and zero covariances."""
        if self.nav_sensors is None:
            return (*odom, *([0.0] * 72))
        xw = np.empty(13)
        state_through_wire(x, xw)
        xm = self.nav_sensors.state(k, xw)
        pose, twist = self.nav_covariance.covariances(xm)
        return (*odometry_si(xm), *pose.ravel().tolist(), *twist.ravel().tolist())

    def _status(self, state: str, reason: str) -> None:
        s = itf.TOPICS["run_status"][0]()
        body = {"state": state, "reason": reason, "k": self.stepper.k, "t_s": self.stepper.k * self.dt_s,
                "run": self.scenario.name, "mode": "real_time" if self.rt_factor else "lockstep"}
        if state in ("COMPLETED", "ABORTED"):
            self._rename_foreign()
            body["loop_stats"] = self.stats.summary(time.monotonic() - self._t0_wall if self.started else 0.0,
                                                    self.stepper.k * self.dt_s, self.rt_factor)
        body["foreign"] = self.foreign_summary()
        s.data = json.dumps(body)
        self.pub_status.publish(s)

    def _finish(self, state: str, reason: str) -> None:
        self.end_state, self.end_reason = state, reason
        self._start_poll.cancel()
        if self._progress_file:
            self._write_progress(time.monotonic())  # where the run ended
        # the end state first, on the status topic (KEEP_LAST: it never blocks); the deferred /clock and odom of the
        # last outer step only for a completed run: on the lockstep topics a reader that died holds the writer's
        # history, and publishing there would delay the end state of an aborted run
        self._status(state, reason)
        if state == "COMPLETED":
            self._publish_clock_odom()
        (self.get_logger().info if state == "COMPLETED" else self.get_logger().error)(f"{state}: {reason}")
