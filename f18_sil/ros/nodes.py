"""The four rclpy nodes of the graph. Each wraps one core stepper: messages in, core call, messages out.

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
(:mod:`f18_sil.core.compiled`); ``reference`` runs the same functions as written, in Python (bit for bit the same).

Liveness, on the steady clock (``time.monotonic``) and keyed on the commands' own step index: in lockstep a command
missing for longer than ``lockstep_timeout_s`` ends the run ABORTED (a node that died or hangs); in real time a late
command is held, for at most ``max_held_steps`` plant steps, then the run ends ABORTED. The plant checks each new
state before it publishes it, so a non-finite or out-of-envelope state ends the run at that step, named.
"""

from __future__ import annotations

import json
import math
import time
from array import array
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.qos import QoSCompatibility, qos_check_compatible
from rclpy.serialization import deserialize_message

from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import ENGINES, STEPPERS, check_envelope, envelope_constants, role_stepper, schedule_of
from f18_sil.core.errors import F18SilError
from f18_sil.ros import interfaces as itf
from f18_sil.ros import rosparams
from f18_sil.ros.stop import STOP, abort_reason
from f18_sil.core.schedule import computed_at, inner_fires, outer_fires, run_length
from f18_sil.ros.wire import BlockWire, ClockWire, OdometryWire, OmegaWire, SurfaceWire
from f18_sim.core.eom import body_yaw, euler_angles


class F18Node(Node):
    """Common part: parameters declared from the scenario schema, the scenario rebuilt and validated by the core."""

    role = ""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(f"f18_{self.role}", **kwargs)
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
        self.state_block_rows = self.sched.state_block_rows()
        self.reference_block_rows = self.sched.reference_block_rows()
        self._inputs: list[Any] = []
        self._outputs: list[Any] = []  # the lockstep writers (rclpy publishers)
        self.real_time = False  # the plant's run mode, from its RUNNING status: only then are stale samples skipped
        if self.role != "plant":
            self._ready_pub = self._pub("ready")
            self._ready_timer = self.create_timer(0.05, self._announce, clock=self.steady)
            self.create_subscription(itf.TOPICS["run_status"][0], "run_status", self._on_run_status, itf.STATUS_QOS)

    def _pub(self, topic: str):  # type: ignore[no-untyped-def]
        typ, qos, _, _, _ = itf.TOPICS[topic]
        pub = self.create_publisher(typ, topic, qos)
        if qos is not itf.LOCKSTEP_QOS:
            return pub
        self._outputs.append(pub)
        return itf.BlockingPublisher(pub)

    def _writers_matched(self) -> bool:
        """Every lockstep writer has matched every QoS-compatible reader the ROS graph knows on its topic. Discovery
        matches the two sides separately: a reader that sees the writer (and says ``ready``) may not be seen by the
        writer yet, and a VOLATILE writer would send its first samples past it (seen with two launches starting at
        once). An incompatible reader (a tool asking for TRANSIENT_LOCAL, say) never matches and is not waited for."""
        for p in self._outputs:
            readers = [i for i in self.get_subscriptions_info_by_topic(p.topic_name)
                       if qos_check_compatible(p.qos_profile, i.qos_profile)[0] != QoSCompatibility.ERROR]
            if p.get_subscription_count() < len(readers):
                return False
        return True

    def _sub(self, topic: str, cb, raw: bool = False):  # type: ignore[no-untyped-def]
        typ, qos, _, _, _ = itf.TOPICS[topic]
        sub = self.create_subscription(typ, topic, cb, qos, raw=raw)
        self._inputs.append(sub)
        return sub

    def _on_run_status(self, msg) -> None:  # type: ignore[no-untyped-def]
        try:
            self.real_time = json.loads(msg.data).get("mode") == "real_time"
        except (ValueError, AttributeError):
            pass

    def _announce(self) -> None:
        """Say ``ready`` once every input has matched its publisher and every writer its readers (the plant starts on
        everybody's ready)."""
        if self._inputs and all(s.get_publisher_count() >= 1 for s in self._inputs) and self._writers_matched():
            msg = itf.TOPICS["ready"][0]()
            msg.data = json.dumps({"role": self.role})
            self._ready_pub.publish(msg)
            self._ready_timer.cancel()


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
        self._last_cmd_k = {"inner": 0, "outer": 0}  # the step of the command in force (real time)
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
        self.state_wire = BlockWire("state", rows=self.state_block_rows)
        self.surface_wire = SurfaceWire()
        self.outer_state_wire = BlockWire("outer_state", labelled=True, rows=(1,))
        self.thrust_wire = BlockWire("thrust_rate_cmd", labelled=True, rows=(1,))
        self.clock_wire, self.odom_wire = ClockWire(), OdometryWire()
        self.pub_clock = self._pub("/clock")
        self.pub_state = self._pub("state")
        self.pub_outer_state = self._pub("outer_state")
        self.pub_odom = self._pub("odom")
        self.pub_status = self._pub("run_status")
        self._sub("surface_cmd", self._on_surface, raw=True)
        self._sub("thrust_rate_cmd", self._on_thrust, raw=True)
        self.ready_roles: set[str] = set()
        self.create_subscription(itf.TOPICS["ready"][0], "ready", self._on_ready, itf.STATUS_QOS)
        self._t_ready: float | None = None
        self.delta = np.zeros(3)
        self.thrust_rate = 0.0
        self._clock_due: tuple[int, np.ndarray] | None = None  # an outer step whose /clock and odom wait: (k, x)
        self.delta_by_k: dict[int, np.ndarray] = {}
        self.tdot_by_k: dict[int, float] = {}
        self.started = False
        self.end_state: str | None = None
        self.end_reason = ""
        self._t_created = time.monotonic()
        self._t_last_progress = time.monotonic()
        self._watchdog = self.create_timer(0.05, self._tick, clock=self.steady)

    # -- start-up and liveness (steady clock) ---------------------------------------------------------------------
    def _on_ready(self, msg) -> None:  # type: ignore[no-untyped-def]
        self.ready_roles.add(json.loads(msg.data).get("role", "?"))

    SETTLE_S = 0.3  # after everybody's reader side matched, let the writer sides finish matching too

    def _graph_ready(self) -> bool:
        """Every node announced ready, and the plant's own endpoints are matched; then a short settle time."""
        record = bool(self.get_parameter("wait_for_recorder").value)
        need = {"reference", "outer", "inner"} | ({"recorder"} if record else set())
        ok = (need <= self.ready_roles and self.pub_state.get_subscription_count() >= 1 + record
              and self.pub_outer_state.get_subscription_count() >= 1 + record
              and self.pub_odom.get_subscription_count() >= record  # odom's only reader is the recorder
              and self.pub_clock.get_subscription_count() >= 1  # the reference (or a relay: f18_sil.ros.faultproxy)
              and all(s.get_publisher_count() >= 1 for s in self._inputs) and self._writers_matched())
        if not ok:
            self._t_ready = None
            return False
        if self._t_ready is None:
            self._t_ready = time.monotonic()
        return time.monotonic() - self._t_ready >= self.SETTLE_S

    def finish_stopped(self) -> None:
        """SIGINT/SIGTERM to this process mid-run: ABORTED on the record, with the launcher's reason."""
        why = abort_reason("SIGINT/SIGTERM: stopped by the launcher or the user")
        self._finish("ABORTED", f"stopped at step {self.stepper.k}: {why}")

    def _tick(self) -> None:
        now = time.monotonic()
        if self.end_state is not None:
            return
        if STOP:  # looked at here too: in one busy process (--composed) the executor's spin may not return
            self.finish_stopped()
            return
        if not self.started:
            if self._graph_ready():
                self.started = True
                self._t_last_progress = now
                self._status("RUNNING", "graph connected"
                             + (f", real time x{self.rt_factor:g}" if self.rt_factor else ", lockstep"))
                self._t0_wall = time.monotonic()
                if self._first_step() and self.rt_factor == 0.0:
                    self._try_advance()  # with a command delay, the first steps need no command
            elif now - self._t_created > self.start_timeout_s:
                need = {"reference", "outer", "inner", "recorder"} - self.ready_roles
                self._finish("ABORTED", f"graph not connected within start_timeout_s = {self.start_timeout_s} s: "
                                        f"not ready: {sorted(need) or 'none'} (a node missing, or incompatible "
                                        "QoS)")
            return
        if now - self._t_last_progress > self.timeout_s:
            k = self.stepper.k
            i = computed_at(self.sched, k)  # the step whose commands step k applies
            due = (("surface_cmd", self.n_inner, i in self.delta_by_k),
                   ("thrust_rate_cmd", self.n_outer, i in self.tdot_by_k))
            missing = [n if i == k else f"{n} of step {i}" for n, m, have in due if i >= 0 and i % m == 0 and not have]
            self._finish("ABORTED", f"step {k} (t = {k * self.dt_s:.3f} s): no {', '.join(missing)} within "
                                    f"lockstep_timeout_s = {self.timeout_s} s")

    # -- lockstep ---------------------------------------------------------------------------------------------------
    def _on_surface(self, raw: bytes) -> None:
        got = self.surface_wire.decode(raw)
        if got is None:  # not in the layout the inner node writes: rclpy's deserializer reads it
            msg = deserialize_message(raw, itf.TOPICS["surface_cmd"][0])
            got = itf.from_time_msg(msg.header.stamp), msg.position
        k = got[0] // self.dt_ns
        self.delta_by_k[k] = np.array(got[1], dtype=float)
        self.stats.arrived("inner", k, time.monotonic())
        self._t_last_progress = time.monotonic()
        if self._clock_due is not None and self._clock_due[0] <= k:
            self._publish_clock_odom()
        if self.rt_factor == 0.0:
            self._try_advance()

    def _on_thrust(self, raw: bytes) -> None:
        row = self.thrust_wire.read(raw)[0]
        k = int(row[1])
        self.tdot_by_k[k] = float(row[2])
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
            i = computed_at(self.sched, k)  # the step whose commands step k applies
            for loop, n, store in (("inner", self.n_inner, self.delta_by_k), ("outer", self.n_outer, self.tdot_by_k)):
                if i >= 0 and i % n == 0:
                    self.stats.deadline(loop, i in store)
                    ready = [j for j in store if j <= i]
                    if ready:
                        self._last_cmd_k[loop] = max(ready)
                        value = store[max(ready)]
                        if loop == "inner":
                            self.delta = value
                        else:
                            self.thrust_rate = value
                    for j in ready:
                        del store[j]
                    held = i - self._last_cmd_k[loop]
                    if held > self.max_held_steps:
                        topic = "surface_cmd" if loop == "inner" else "thrust_rate_cmd"
                        self._finish("ABORTED", f"step {k} (t = {k * self.dt_s:.3f} s): {topic} stale: the command "
                                                f"of step {self._last_cmd_k[loop]} held for {held} steps > "
                                                f"max_held_steps = {self.max_held_steps}")
                        return
            if not self._steps(k, 1):
                return

    def _end_if_last(self, k: int) -> bool:
        """At the last step: the final envelope check and the end of the run; False when the run has ended."""
        if k < self.n_steps:
            return True
        try:
            check_envelope(self.stepper.x, self.delta, self.cfg, k * self.dt_s, self.thrust_rate)
        except F18SilError as exc:
            self._finish("ABORTED", f"diverged: {exc}")
            return False
        self._finish("COMPLETED", f"{self.n_steps} steps")
        return False

    def _try_advance(self) -> None:
        while self.started and self.end_state is None:
            k = self.stepper.k
            i = computed_at(self.sched, k)  # the commands of step i act from step k (the core's delay line)
            inner_due = i >= 0 and inner_fires(self.sched, i)
            outer_due = i >= 0 and outer_fires(self.sched, i)
            if inner_due and i not in self.delta_by_k:
                return
            if outer_due and i not in self.tdot_by_k:
                return
            if inner_due:
                self.delta = self.delta_by_k.pop(i)
            if outer_due:
                self.thrust_rate = self.tdot_by_k.pop(i)
            self._t_last_progress = time.monotonic()
            if not self._steps(k, run_length(self.sched, k)):
                return

    def _steps(self, k: int, n: int) -> bool:
        """``n`` plant steps from k with the commands in force (at most :func:`run_length`), their rows, and what
        is due at the step reached (:meth:`_publish_ticks`); False when the run ended."""
        if not self._end_if_last(k):
            return False
        j, status, code = self.stepper.step_rows(self.delta, self.thrust_rate, self.env, self.inject_nan_k,
                                                 self._rows, self._n_rows, n)
        self._n_rows += j
        if status == 0:
            return self._publish_ticks()
        k_bad = self.stepper.k
        if code > 8:
            why = self.cfg.envelope.command_message(code - 8, self.delta, self.thrust_rate, k_bad * self.dt_s)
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
                self.pub_outer_state.publish(self.outer_state_wire.encode(self._rows[self._n_rows - 1]))
            self.pub_state.publish(self.state_wire.encode(self._rows[:self._n_rows]))
            self._n_rows = 0
            self._publish_clock_odom()  # an earlier outer step's, when its commands came late or not at all
        now = time.monotonic()
        if inner_fires(self.sched, k):
            self.stats.sent("inner", k, now)
        if outer_fires(self.sched, k):
            self.stats.sent("outer", k, now)
        if outer_tick:
            self._clock_due = (k, self.stepper.x.copy())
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
        k, x = self._clock_due
        self._clock_due = None
        t_ns = k * self.dt_ns
        self.pub_clock.publish(self.clock_wire.encode(t_ns))
        th, ph = euler_angles(x[4], x[5], x[6], x[7], x[8])
        psi = body_yaw(x[4], x[5], x[6], x[7], x[8])
        V, a, b = x[3], x[7], x[8]
        body_v = (V * math.cos(a) * math.cos(b), V * math.sin(b), V * math.sin(a) * math.cos(b))
        self.pub_odom.publish(self.odom_wire.encode(t_ns, itf.odometry_values(x, (th, ph, psi), body_v)))

    def _status(self, state: str, reason: str) -> None:
        s = itf.TOPICS["run_status"][0]()
        body = {"state": state, "reason": reason, "k": self.stepper.k, "t_s": self.stepper.k * self.dt_s,
                "run": self.scenario.name, "mode": "real_time" if self.rt_factor else "lockstep"}
        if state in ("COMPLETED", "ABORTED"):
            body["loop_stats"] = self.stats.summary(time.monotonic() - self._t0_wall if self.started else 0.0,
                                                    self.stepper.k * self.dt_s, self.rt_factor)
        s.data = json.dumps(body)
        self.pub_status.publish(s)

    def _finish(self, state: str, reason: str) -> None:
        self.end_state, self.end_reason = state, reason
        # the end state first, on the status topic (KEEP_LAST: it never blocks); the deferred /clock and odom of the
        # last outer step only for a completed run: on the lockstep topics a reader that died holds the writer's
        # history, and publishing there would delay the end state of an aborted run
        self._status(state, reason)
        if state == "COMPLETED":
            self._publish_clock_odom()
        (self.get_logger().info if state == "COMPLETED" else self.get_logger().error)(f"{state}: {reason}")


class LoopStats:
    """Wall-clock timing of the command loops, seen from the plant (steady clock): latency from state(k) to the
    command stamped k, arrival period and jitter, missed deadlines (real time), lateness of the plant's own steps."""

    def __init__(self, inner_period_s: float, outer_period_s: float, outer_steps: int = 0) -> None:
        self.nominal = {"inner": inner_period_s, "outer": outer_period_s}
        self.outer_steps = outer_steps  # plant steps per outer period: the inner latency at those steps is kept apart
        self._sent: dict[str, dict[int, float]] = {"inner": {}, "outer": {}}
        # doubles in arrays, 8 bytes a sample (a list holds a 24-byte float object per sample besides its pointer):
        # a 3600 s real-time run keeps 7.7 million samples (the plant's lateness at 1 kHz, latency and arrival per
        # command), 64 MB instead of 248 MB (measured with tracemalloc)
        self.latency: dict[str, array] = {"inner": array("d"), "outer": array("d")}
        self.inner_latency_at_outer = array("d")  # the inner command waits for the outer one there
        self.arrivals: dict[str, array] = {"inner": array("d"), "outer": array("d")}
        self.missed = {"inner": 0, "outer": 0}
        self.deadlines = {"inner": 0, "outer": 0}
        self.lateness = array("d")

    def sent(self, loop: str, k: int, t: float) -> None:
        self._sent[loop][k] = t

    def arrived(self, loop: str, k: int, t: float) -> None:
        t0 = self._sent[loop].pop(k, None)
        if t0 is not None:
            self.latency[loop].append(t - t0)
            if loop == "inner" and self.outer_steps and k % self.outer_steps == 0:
                self.inner_latency_at_outer.append(t - t0)
        self.arrivals[loop].append(t)

    def deadline(self, loop: str, met: bool) -> None:
        self.deadlines[loop] += 1
        self.missed[loop] += 0 if met else 1

    def step_late(self, s: float) -> None:
        self.lateness.append(s)

    def summary(self, wall_s: float, sim_s: float, rt_factor: float) -> dict[str, Any]:
        def pct(v: array | np.ndarray) -> dict[str, float]:
            if not len(v):
                return {}
            a = np.asarray(v, dtype=float) * 1e3
            return {"p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99)),
                    "max_ms": float(a.max()), "n": int(a.size)}

        out: dict[str, Any] = {"wall_s": wall_s, "sim_s": sim_s,
                               "real_time_factor_achieved": sim_s / wall_s if wall_s > 0 else 0.0,
                               "real_time_factor_requested": rt_factor}
        for loop in ("inner", "outer"):
            per = np.diff(np.asarray(self.arrivals[loop], dtype=float))
            d = {"latency": pct(self.latency[loop]), "period": pct(per),
                 "nominal_period_ms": self.nominal[loop] / (rt_factor or 1.0) * 1e3}
            if per.size and rt_factor:
                d["jitter_p99_ms"] = float(np.percentile(np.abs(per - self.nominal[loop] / rt_factor), 99) * 1e3)
            if rt_factor:
                d["deadlines"], d["missed_deadlines"] = self.deadlines[loop], self.missed[loop]
            if loop == "inner":
                d["latency_at_outer_steps"] = pct(self.inner_latency_at_outer)
            out[loop] = d
        if rt_factor:
            out["plant_step_lateness"] = pct(self.lateness)
        return out


class ReferenceNode(F18Node):
    """Eq. (44) and Eq. (1) (f18_refgen.core.stepper.ReferenceStepper), one outer period ahead of the plant: block b
    holds the plant steps [b n_outer, (b + 1) n_outer) (the last block ends at the last step)."""

    role = "reference"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.next_block = 0
        self.n_blocks = self.sched.n_reference_blocks
        self.pub_ref = self._pub("reference")
        self.ref_wire = BlockWire("reference", rows=self.reference_block_rows)
        self.clock_wire = ClockWire()
        self._sub("/clock", self._on_clock, raw=True)

    def _on_clock(self, raw: bytes) -> None:
        got = self.clock_wire.decode(raw)
        t_ns = got[0] if got is not None else itf.from_time_msg(deserialize_message(raw, itf.TOPICS["/clock"][0]).clock)
        k = t_ns // self.dt_ns
        ahead = min(k // self.n_outer + 1, self.n_blocks - 1)  # the block of the next outer period
        while self.next_block <= ahead:
            _, n = self.sched.reference_block(self.next_block)
            self.pub_ref.publish(self.ref_wire.encode(self.stepper.next_rows(n)))
            self.next_block += 1


class OuterNode(F18Node):
    """Eqs. (12), (21) (f18_outer_ctrl.core.stepper.OuterStepper) at the outer rate, on state(k) + reference(k)."""

    role = "outer"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.use_design_accel = self.cfg.accel_source == "design"
        self.pub_omega = self._pub("omega_v_cmd")
        self.pub_thrust = self._pub("thrust_rate_cmd")
        self.omega_wire = OmegaWire()
        self.thrust_wire = BlockWire("thrust_rate_cmd", labelled=True, rows=(1,))
        self.outer_state_wire = BlockWire("outer_state", labelled=True, rows=(1,))
        self._sub("outer_state", self._on_state, raw=True)
        self.ref_wire = BlockWire("reference", rows=self.reference_block_rows)
        self._sub("reference", self._on_reference, raw=True)
        self.states: dict[int, np.ndarray] = {}
        self.refs: dict[int, Any] = {}
        self.next_k = 0

    def _on_state(self, raw: bytes) -> None:
        row = self.outer_state_wire.read(raw)[-1]
        k = int(row[1])
        if outer_fires(self.sched, k) and k >= self.next_k:
            self.states[k] = row.copy()
            self._run()

    def _on_reference(self, raw: bytes) -> None:
        row = self.ref_wire.read(raw)[0].copy()  # a block starts at an outer step
        k = int(row[1])
        if outer_fires(self.sched, k) and k >= self.next_k:
            self.refs[k] = row[2:14].reshape(4, 3)
            self._run()

    def _run(self) -> None:
        _skip_to_newest(self, self.states, extra=self.refs)
        k = self.next_k
        while k in self.states and k in self.refs:
            d = self.states.pop(k)
            ref = self.refs.pop(k)
            x = d[2:15]
            accel = None if self.use_design_accel else d[15:18]
            try:
                out = self.stepper.update(x, ref, accel)
            except F18SilError as exc:  # e.g. B_s singular: say so; the plant's watchdog ends the run
                self.get_logger().error(f"outer law failed at step {k}: {exc}")
                return
            t_ns = k * self.dt_ns
            self.pub_omega.publish(self.omega_wire.encode(t_ns, out.u_c[1:]))
            self.pub_thrust.publish(self.thrust_wire.encode(np.array([k * self.dt_s, k, out.u_c[0], *out.s1])))
            k += self.n_outer
            self.next_k = k


class InnerNode(F18Node):
    """Eqs. (31)-(43) (f18_inner_ctrl.core.stepper.InnerStepper) at the inner rate, on state(k) [+ omega_v(k)]."""

    role = "inner"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.pub_surface = self._pub("surface_cmd")
        # fault injection (scripts/fault_campaign.py): a nan command at this step (-1: never)
        try:
            self.inject_nan_k = rosparams.declare_node_params(self, self.role)["inject_nan_command_at_step"]
        except ParameterException as exc:
            raise sc.ScenarioError(f"ROS parameter refused: {exc}") from exc
        self.state_wire = BlockWire("state", rows=self.state_block_rows)
        self.surface_wire = SurfaceWire()
        self._sub("state", self._on_state, raw=True)
        self.omega_wire = OmegaWire()
        self._sub("omega_v_cmd", self._on_omega, raw=True)
        self.states: dict[int, np.ndarray] = {}
        self.omegas: dict[int, np.ndarray] = {}
        self.next_k = 0

    def _on_state(self, raw: bytes) -> None:
        row = self.state_wire.read(raw)[-1]
        k = int(row[1])
        if inner_fires(self.sched, k) and k >= self.next_k:
            self.states[k] = row[2:15].copy()
            self._run()

    def _on_omega(self, raw: bytes) -> None:
        got = self.omega_wire.decode(raw)
        if got is None:  # not in the layout the outer node writes: rclpy's deserializer reads it
            msg = deserialize_message(raw, itf.TOPICS["omega_v_cmd"][0])
            got = itf.from_time_msg(msg.header.stamp), (msg.vector.x, msg.vector.y, msg.vector.z)
        k = got[0] // self.dt_ns
        if k >= self.next_k:
            self.omegas[k] = np.array(got[1], dtype=float)
            self._run()

    def _run(self) -> None:
        _skip_to_newest(self, self.states, extra=self.omegas)
        k = self.next_k
        while k in self.states and (not outer_fires(self.sched, k) or k in self.omegas):
            x = self.states.pop(k)
            t = k * self.dt_s
            if outer_fires(self.sched, k):
                self.stepper.on_outer(self.omegas.pop(k), t)
            delta = self.stepper.update(x, t)
            if k == self.inject_nan_k:
                delta = np.full(3, math.nan)
            self.pub_surface.publish(self.surface_wire.encode(k * self.dt_ns, delta))
            k += self.n_inner
            self.next_k = k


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


NODE_CLASSES = {"plant": PlantNode, "reference": ReferenceNode, "outer": OuterNode, "inner": InnerNode}
