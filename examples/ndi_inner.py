"""An inner loop of your own: nonlinear dynamic inversion (NDI) of the rate dynamics with a first-order rate command,
on the nominal model, as a ROS 2 node that follows docs/NODE_CONTRACT.md.

    omega_dot = f(x) + G(x) delta                                   (the nominal rotational model, Eq. (5))
    nu        = omega_v_dot + (omega_v - omega) / tau_s             (first-order rate command, omega_v ramped)
    delta     = G(x)^-1 (nu - f(x)),  then the surface limits

f and G come from the nominal model's own moment equations (``f18_sim.core.eom.rates_rhs``), which are affine in the
deflections: f at zero deflection (trim), each column of G from a unit deflection. Unlike the paper's inner loop
(Eqs. 31-43) there is no robust term: the model error of the uncertain cases goes straight into the rate error.

Run it in the graph in place of ours (from the repository root, where ``examples`` is importable)::

    f18-sil launch paper-fc1-turn --node inner=examples.ndi_inner:main
    f18-sil launch paper-fc1-turn --external inner      # then start it yourself with the command it prints

It reads ``state`` and ``omega_v_cmd``, writes ``surface_cmd``, says ``ready`` with its publisher's GID, and exits
when the run has ended. Its one parameter of its own: ``ndi.tau_s`` (default 0.05 s).
"""

from __future__ import annotations

import json
import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.task import Future
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray, String

from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import schedule_of, sensor_model
from f18_sil.core.wire_units import STATE_SCALE
from f18_sil.ros import rosparams
from f18_sil.ros.identity import publisher_gid
from f18_sim.core.eom import IP, IR, Plant, rates_rhs

# the contract's QoS (docs/NODE_CONTRACT.md): lockstep topics reliable and keep-all; ready and run_status latched
LOCKSTEP = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
STATUS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)


def ndi_deflections(x: np.ndarray, omega_cmd: np.ndarray, omega_cmd_dot: np.ndarray, tau_s: float,
                    c_nominal: tuple) -> np.ndarray:
    """The NDI law: deflections from trim [rad] (aileron, rudder, stabilator) at the state ``x`` (the core's
    units: ft, rad) for the commanded rates and their derivative [rad/s, rad/s^2]."""
    f = np.array(rates_rhs(x, 0.0, 0.0, 0.0, c_nominal))
    G = np.column_stack([np.array(rates_rhs(x, *e, c_nominal)) - f for e in np.eye(3)])
    nu = omega_cmd_dot + (omega_cmd - x[IP:IR + 1]) / tau_s
    return np.linalg.solve(G, nu - f)


class NdiInner(Node):
    def __init__(self) -> None:
        super().__init__("inner")  # the role's name; the launcher puts it in /f18
        rosparams.declare(self, "inner")  # the scenario's keys, from the run's parameters file
        cfg = sc.build(rosparams.document(self, "inner")).config
        self.tau_s = float(self.declare_parameter("ndi.tau_s", 0.05).value)
        s = schedule_of(cfg)
        self.dt_ns, self.n_inner, self.n_outer, self.T_outer_s = round(s.dt_s * 1e9), s.n_inner, s.n_outer, \
            s.n_outer * s.dt_s
        self.c_nominal = Plant(cfg.nominal_inner).coefficients  # the inner loop's nominal model
        self.sensors = sensor_model(cfg, "reference")  # what a law sees of the state: the scenario's sensors
        self.limits = cfg.surface_limits.enabled  # actuators.limits (the paper's cases: unlimited surfaces)
        self.lo, self.hi, self.max_step = (np.array(b) for b in cfg.surface_limits.bounds(
            cfg.truth.delta_e_trim_rad, s.n_inner * s.dt_s))
        self.states: dict[int, np.ndarray] = {}
        self.omegas: dict[int, np.ndarray] = {}
        self.omega_prev = self.omega_last = None
        self.t_last_s = 0.0
        self.delta = np.zeros(3)
        self.next_k = 0
        self.done = Future()  # the run's end state has come
        self.pub = self.create_publisher(JointState, "surface_cmd", LOCKSTEP)
        self.ready_pub = self.create_publisher(String, "ready", STATUS)
        self.subs = [self.create_subscription(Float64MultiArray, "state", self.on_state, LOCKSTEP),
                     self.create_subscription(Vector3Stamped, "omega_v_cmd", self.on_omega, LOCKSTEP),
                     self.create_subscription(String, "run_status", self.on_status, STATUS)]
        # a steady-clock timer: with use_sim_time, ROS time stands still until the plant starts (on everybody's ready)
        self.ready_timer = self.create_timer(0.05, self.say_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def say_ready(self) -> None:
        """Ready once every input has a publisher and surface_cmd has matched every reader the graph shows (the
        plant's and the recorder's, at least two)."""
        readers = len(self.get_subscriptions_info_by_topic(self.pub.topic_name))
        if (all(sub.get_publisher_count() >= 1 for sub in self.subs)
                and self.pub.get_subscription_count() >= max(2, readers)):
            body = {"role": "inner", "publishers": {self.pub.topic_name: publisher_gid(self.pub)}}
            self.ready_pub.publish(String(data=json.dumps(body)))
            self.ready_timer.cancel()

    def on_state(self, msg: Float64MultiArray) -> None:
        row = np.asarray(msg.data).reshape(msg.layout.dim[0].size, -1)[-1]  # the block's last row: x(k)
        k = int(row[1])
        if k % self.n_inner == 0 and k >= self.next_k:
            self.states[k] = row[2:15] / STATE_SCALE  # SI on the wire; the model is in ft
            self.run()

    def on_omega(self, msg: Vector3Stamped) -> None:
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.omegas[t_ns // self.dt_ns] = np.array([msg.vector.x, msg.vector.y, msg.vector.z])
        self.run()

    def on_status(self, msg: String) -> None:
        if json.loads(msg.data).get("state") in ("COMPLETED", "ABORTED") and not self.done.done():
            self.done.set_result(True)

    def run(self) -> None:
        """Answer every state whose inputs are in: at an outer step, state(k) and omega_v_cmd(k)."""
        k = self.next_k
        while k in self.states and (k % self.n_outer or k in self.omegas):
            t_s = k * self.dt_ns * 1e-9
            if k % self.n_outer == 0:  # a new outer sample: the ramp from the previous one (first-order hold)
                self.omega_prev = self.omega_last if self.omega_last is not None else self.omegas[k]
                self.omega_last, self.t_last_s = self.omegas.pop(k), t_s
            slope = (self.omega_last - self.omega_prev) / self.T_outer_s
            omega_cmd = self.omega_prev + slope * (t_s - self.t_last_s)
            x = self.sensors.state(k, self.states.pop(k))
            law = ndi_deflections(x, omega_cmd, slope, self.tau_s, self.c_nominal)
            if self.limits:  # the surfaces' rate and position limits (the plant refuses a command outside them)
                law = np.clip(np.clip(law, self.delta - self.max_step, self.delta + self.max_step), self.lo, self.hi)
            self.delta = law
            out = JointState(name=["aileron", "rudder", "stabilator"], position=self.delta.tolist())
            out.header.stamp.sec, out.header.stamp.nanosec = divmod(k * self.dt_ns, 1_000_000_000)
            out.header.frame_id = "base_link_frd"
            self.pub.publish(out)
            k += self.n_inner
            self.next_k = k


def main() -> int:
    rclpy.init(args=sys.argv)
    node = NdiInner()
    executor = EventsExecutor()  # rclpy's event-driven executor (rclpy.experimental in Jazzy): fewer us per message
    executor.add_node(node)
    try:
        while rclpy.ok() and not node.done.done():  # (in Jazzy its spin needs a timeout to serve timers)
            executor.spin_until_future_complete(node.done, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):  # SIGINT: the launcher stops the run's nodes
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
