"""Topics, QoS profiles and message packing of the graph: the one place that says what goes over the wire.

Frames (REP 103/105 names with the REP 147 suffixes; no hidden conversion anywhere): positions are NED in
``map_ned`` (x north, y east, z down), body quantities are FRD in ``base_link_frd``. Stamps are sim time,
``t = k * dt`` in integer nanoseconds from the plant step k.

Units are SI (REP 103: m, m/s, rad, N, s) on every topic, converted from the core's ft and lbf at the node
boundary (:mod:`f18_sil.core.wire_units`); each array's label names the unit of each column.

Where no standard message carries a quantity exactly, a ``std_msgs/Float64MultiArray`` is used. A single sample has
one layout dimension whose ``label`` lists the fields, comma-separated, with units (see LABELS). A block of samples
(``state``, ``reference``) has two: ``samples`` (rows) and the fields (columns), row-major. Column 0 is always ``t_s``
and column 1 the plant step index ``k``. Blocks carry every plant step while costing one message per control period:
the graph's speed is set by the number of messages, not their size.
"""

from __future__ import annotations

import array
import collections
import functools
import time
from collections.abc import Sequence

import numpy as np

from geometry_msgs.msg import Vector3Stamped
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy._rclpy_pybind11 import RCLError
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout, String

from f18_sil.layout import array_rows
from f18_sil.ros import delivery
from f18_sil.ros.stop import STOP
from f18_sil.core.odometry import quaternion_xyzw, specific_force_frd  # noqa: F401 - this module's API too
from f18_sil.core.wire_units import WIRE_COLUMNS

NAMESPACE = "/f18"
FRAME_NED = "map_ned"
FRAME_FRD = "base_link_frd"
SURFACE_NAMES = ("aileron", "rudder", "stabilator")

# --- QoS ---------------------------------------------------------------------------------------------------------
#: Lockstep and recorded topics: RELIABLE (a lost state or command would stall the barrier or corrupt the bag) and
#: KEEP_ALL (no sample is overwritten before every reader has it: a recorder that falls behind slows the writer down
#: instead of losing messages, as KEEP_LAST would), VOLATILE (acked
#: samples are freed; no late joiner needs history because the plant starts only after every node has announced
#: on ``ready`` that its subscriptions are matched).
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
#: Run status: RELIABLE and TRANSIENT_LOCAL so that a recorder or launcher that matches late still sees the end state.
STATUS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The plant's count of a foreign publisher's messages on a loop topic (f18_sil.ros.identity): BEST_EFFORT, so that
#: this reader never holds a RELIABLE writer's history (it is emptied twice a second).
SENTINEL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
#: A message published once for the whole run (the reference path): latched, so that a tool that joins late has it.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

# --- topics (relative names, under the node namespace; /clock is global) -------------------------------------------
#: name -> (type, QoS, publisher node, rate, meaning)
TOPICS: dict[str, tuple[type, QoSProfile, str, str, str]] = {
    "/clock": (Clock, LOCKSTEP_QOS, "plant", "outer",
               "sim time, every outer period (nodes key on the step index in the messages, not on /clock)"),
    "state": (Float64MultiArray, LOCKSTEP_QOS, "plant", "inner",
              "block: one row per plant step since the last inner tick, (t_s, k, the wind-axis state (13), the "
              "accelerometer's X1'' (NED)), SI as labelled; the last row is the sample the controllers use"),
    "outer_state": (Float64MultiArray, LOCKSTEP_QOS, "plant", "outer",
                    "the state row of an outer step alone (the same row as in state): the outer law's input, so "
                    "that it is not woken at the inner rate"),
    "odom": (Odometry, LOCKSTEP_QOS, "plant", "outer",
             "the true state, SI: pose in map_ned, FRD body twist in base_link_frd (for tools; controllers use "
             "state); zero covariances: the simulator's truth"),
    "nav/odom": (Odometry, LOCKSTEP_QOS, "plant", "outer",
                 "the navigation solution: the state as the controllers see it (sensors.model: the truth with the "
                 "run's bias and noise), SI, frames as odom; covariances from the sensor model (pose: x, y, z, "
                 "rotation about x, y, z in map_ned; twist: u, v, w, p, q, r in base_link_frd), zero without sensors"),
    "imu": (Imu, LOCKSTEP_QOS, "plant", "outer",
            "what an ideal IMU at the c.g. reads, in base_link_frd: the specific force [m/s^2] (level flight: z = "
            "-g), the body rates [rad/s], the orientation relative to map_ned (for tools)"),
    "tracking_error": (Vector3Stamped, LOCKSTEP_QOS, "reference", "outer",
                       "the true position minus the reference, X1 - X1r [m], map_ned (for tools)"),
    "reference_path": (Path, LATCHED_QOS, "reference", "event",
                       "the whole reference path, a pose per outer period (at most 1000), map_ned [m] (for tools; "
                       "latched)"),
    "reference": (Float64MultiArray, LOCKSTEP_QOS, "reference", "outer",
                  "block: one row per plant step of one outer period (X1r, X1r', X1r'', X1r''', V/chi/gamma_r), "
                  "SI as labelled, published one period ahead of the plant"),
    "omega_v_cmd": (Vector3Stamped, LOCKSTEP_QOS, "outer", "outer", "virtual rates omega_v [rad/s], base_link_frd"),
    "thrust_rate_cmd": (Float64MultiArray, LOCKSTEP_QOS, "outer", "outer",
                        "T_dot [N/s] and s1 of Eq. (12) [m/s^2, rad]"),
    "surface_cmd": (JointState, LOCKSTEP_QOS, "inner", "inner",
                    "deflections from trim [rad]: aileron, rudder, stabilator"),
    "run_status": (String, STATUS_QOS, "plant", "event", "JSON end state: RUNNING, COMPLETED, ABORTED"),
    "ready": (String, STATUS_QOS, "every node", "event",
              "JSON {role, publishers: {topic: GID}, readers, writers}: the node's endpoints are all matched; its "
              "publishers, the only ones its readers accept, and what its endpoints matched (f18_sil.ros.identity)"),
}

#: what each node reads (its lockstep inputs and the events it waits on); what it writes is in TOPICS
SUBSCRIBES = {"plant": ("surface_cmd", "thrust_rate_cmd", "ready"),
              "reference": ("/clock", "odom", "run_status", "ready"),
              "outer": ("outer_state", "reference", "run_status", "ready"),
              "inner": ("state", "omega_v_cmd", "run_status", "ready"),
              "recorder": tuple(TOPICS)}

#: the columns of each array topic, with their SI units (f18_sil.core.wire_units: the conversion at the boundary)
LABELS = {topic: tuple(name for name, _ in cols) for topic, cols in WIRE_COLUMNS.items()}


def type_name(cls: type) -> str:
    """A message class's ROS type name, as the graph and a bag write it: std_msgs/msg/Float64MultiArray."""
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"  # module: e.g. std_msgs.msg._float64_multi_array


class BlockingPublisher:
    """A publisher on a KEEP_ALL topic that waits for room instead of failing.

    With KEEP_ALL, Fast DDS does not block forever when a reader lags: ``publish`` raises ``RCLError`` ("cannot
    publish data") once the writer's blocking time has passed (measured here: a replay at full speed into a
    recorder). The history is freed by DDS's own threads as acknowledgements arrive, so retrying after a short sleep
    is safe even inside a callback. Past ``timeout_s``, or once the process is asked to stop (a reader that died
    holds the history for good), the error is raised: a reader that stopped taking messages is a fault, not a
    reason to hang."""

    def __init__(self, publisher, timeout_s: float = 30.0) -> None:  # type: ignore[no-untyped-def]
        self.pub = publisher
        self.timeout_s = timeout_s
        self.backlog: collections.deque = collections.deque()  # listener delivery: what waits for room, in order

    def publish(self, msg) -> None:  # type: ignore[no-untyped-def]
        """Write ``msg``, waiting for room; in a process with listener delivery (f18_sil.ros.delivery), where the
        waiting thread may be the one that reads the acknowledgements, a write that finds no room (or a backlog)
        joins the backlog instead, for the main loop to write out (:meth:`drain`)."""
        if delivery.listener():
            if not self.backlog:
                try:
                    self.pub.publish(msg)
                    return
                except RCLError:
                    pass
            # kept serialized: a writer may fill the same message object again for its next write
            self.backlog.append(msg if isinstance(msg, bytes) else serialize_message(msg))
            delivery.backlogged(self)
            return
        self._publish_waiting(msg)

    def drain(self) -> None:
        """Write out the backlog in order (the main loop, outside every callback); a write appended meanwhile by a
        callback goes after it."""
        while self.backlog:
            self._publish_waiting(self.backlog[0])
            self.backlog.popleft()

    def _publish_waiting(self, msg) -> None:  # type: ignore[no-untyped-def]
        deadline = None
        while True:
            try:
                self.pub.publish(msg)
                return
            except RCLError:
                now = time.monotonic()
                deadline = deadline or now + self.timeout_s
                if now > deadline or STOP:
                    raise
                time.sleep(0.0005)

    def get_subscription_count(self) -> int:
        return self.pub.get_subscription_count()

    def wait_for_all_acked(self, timeout):  # type: ignore[no-untyped-def]
        return self.pub.wait_for_all_acked(timeout)


def stamp_ns(k: int, dt_ns: int) -> int:
    return k * dt_ns


def to_time_msg(t_ns: int, msg_stamp) -> None:  # type: ignore[no-untyped-def]
    msg_stamp.sec = t_ns // 1_000_000_000
    msg_stamp.nanosec = t_ns % 1_000_000_000


def from_time_msg(stamp) -> int:  # type: ignore[no-untyped-def]
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def labelled_array(kind: str, values: Sequence[float]) -> Float64MultiArray:
    labels = LABELS[kind]
    if len(values) != len(labels):
        raise ValueError(f"{kind}: {len(values)} values for {len(labels)} labels")
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=",".join(labels), size=len(labels), stride=len(labels))]
    m.data = [float(v) for v in values]
    return m


@functools.lru_cache(maxsize=64)
def _block_layout(kind: str, n_rows: int) -> MultiArrayLayout:
    m = len(LABELS[kind])
    return MultiArrayLayout(dim=[MultiArrayDimension(label="samples", size=n_rows, stride=n_rows * m),
                                 MultiArrayDimension(label=",".join(LABELS[kind]), size=m, stride=m)])


def block_array(kind: str, rows: np.ndarray) -> Float64MultiArray:
    """A block of samples (rows x LABELS[kind]) as one Float64MultiArray (two layout dimensions, row-major)."""
    rows = np.ascontiguousarray(rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != len(LABELS[kind]):
        raise ValueError(f"{kind}: a block needs shape (n, {len(LABELS[kind])}), got {rows.shape}")
    m = Float64MultiArray()
    m.layout = _block_layout(kind, rows.shape[0])  # shared, never mutated: serialized at publish
    data = array.array("d")
    data.frombytes(rows.tobytes())
    m.data = data
    return m


def rows_of(msg) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The samples of a labelled array or a block, shape (n, fields): the bag reader's parse of the same layout."""
    return array_rows(msg)


def clock_msg(t_ns: int) -> Clock:
    c = Clock()
    to_time_msg(t_ns, c.clock)
    return c


def odometry_from_values(t_ns: int, v: Sequence[float]) -> Odometry:
    """The odom message of the 13 values of :func:`f18_sil.core.odometry.odometry_si`; with 85 values, the
    last 72 are the pose and the twist covariances (6 x 6 each, row-major), else the covariances are zero."""
    o = Odometry()
    if len(v) == 13 + 72:
        o.pose.covariance = [float(c) for c in v[13:49]]
        o.twist.covariance = [float(c) for c in v[49:85]]
    to_time_msg(t_ns, o.header.stamp)
    o.header.frame_id = FRAME_NED
    o.child_frame_id = FRAME_FRD
    p, q = o.pose.pose.position, o.pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = (float(a) for a in v[:7])
    lin, ang = o.twist.twist.linear, o.twist.twist.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = (float(a) for a in v[7:13])
    return o


def vector3_msg(t_ns: int, v: Sequence[float], frame: str = FRAME_FRD) -> Vector3Stamped:
    m = Vector3Stamped()
    to_time_msg(t_ns, m.header.stamp)
    m.header.frame_id = frame
    m.vector.x, m.vector.y, m.vector.z = float(v[0]), float(v[1]), float(v[2])
    return m


def imu_from_values(t_ns: int, v: Sequence[float]) -> Imu:
    """The imu message of 10 values: the orientation quaternion (x, y, z, w; :func:`quaternion_xyzw`), the body
    rates [rad/s] and the specific force [m/s^2], base_link_frd; zero covariances (the simulator's truth)."""
    m = Imu()
    to_time_msg(t_ns, m.header.stamp)
    m.header.frame_id = FRAME_FRD
    q, w, a = m.orientation, m.angular_velocity, m.linear_acceleration
    q.x, q.y, q.z, q.w = (float(c) for c in v[:4])
    w.x, w.y, w.z = (float(c) for c in v[4:7])
    a.x, a.y, a.z = (float(c) for c in v[7:10])
    return m


def path_msg(t_ns: int, positions_m: np.ndarray, stamps_ns: Sequence[int]) -> Path:
    """The reference path: one PoseStamped per row of ``positions_m`` (n, 3) in map_ned, identity orientations."""
    path = Path()
    to_time_msg(t_ns, path.header.stamp)
    path.header.frame_id = FRAME_NED
    poses = []
    for (x, y, z), ns in zip(np.asarray(positions_m, dtype=float).tolist(), stamps_ns):
        ps = PoseStamped()
        to_time_msg(int(ns), ps.header.stamp)
        ps.header.frame_id = FRAME_NED
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = x, y, z
        ps.pose.orientation.w = 1.0
        poses.append(ps)
    path.poses = poses
    return path


def surface_msg(t_ns: int, delta_rad: Sequence[float]) -> JointState:
    m = JointState()
    to_time_msg(t_ns, m.header.stamp)
    m.header.frame_id = FRAME_FRD
    m.name = list(SURFACE_NAMES)
    m.position = [float(v) for v in delta_rad]
    return m
