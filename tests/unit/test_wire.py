"""The serialized forms of the loops' messages (f18_sil.ros.wire) against rclpy's own serializer and
deserializer, the second formulation: both directions exact, anything else refused (None), never misread."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from f18_sil.ros import interfaces as itf
from f18_sil.ros.wire import BlockWire, OmegaWire, SurfaceWire

SURFACE = SurfaceWire()
OMEGA = OmegaWire()
STATE = BlockWire("state")
for _n in (1, 2, 3):
    STATE.learn(_n)

def on_wire(msg, typ, wire):
    """The bytes a typed publish sends: rclpy's serialize_message may append bytes past the content, which the
    wire does not carry (and which deserialize_message does not read: checked)."""
    raw = serialize_message(msg)[:wire.end]
    assert deserialize_message(raw, typ) == msg
    return raw


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
stamps = st.integers(min_value=0, max_value=2**31 * 10**9 - 1)


STAMPED = {"surface_cmd": (SURFACE, itf.surface_msg, JointState),
           "omega_v_cmd": (OMEGA, itf.vector3_msg, Vector3Stamped)}


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(sorted(STAMPED)), stamps, st.tuples(finite, finite, finite))
def test_stamped_both_directions_equal_rclpy(topic, t_ns, values):
    wire, make, typ = STAMPED[topic]
    msg = make(t_ns, values)
    assert deserialize_message(wire.encode(t_ns, values), typ) == msg
    assert wire.decode(on_wire(msg, typ, wire)) == (t_ns, values)
    # a JointState begins like a Vector3Stamped (header first): neither is read as the other
    assert SURFACE.decode(OMEGA.encode(t_ns, values)) is None and OMEGA.decode(SURFACE.encode(t_ns, values)) is None


@pytest.mark.parametrize("kind", ["outer_state", "thrust_rate_cmd"])
def test_labelled_arrays_both_directions_equal_rclpy(kind):
    wire = BlockWire(kind, labelled=True)
    row = np.linspace(-3.0, 7.0, len(itf.LABELS[kind]))
    msg = itf.labelled_array(kind, list(row))
    assert wire.decode(serialize_message(msg)) is None  # not learnt yet
    np.testing.assert_array_equal(wire.read(serialize_message(msg))[0], row)
    assert deserialize_message(wire.encode(row), Float64MultiArray) == msg
    np.testing.assert_array_equal(wire.decode(serialize_message(msg))[0], row)
    assert STATE.decode(serialize_message(msg)) is None  # a labelled array is not a block


def test_surface_keeps_nan_and_inf_bits():
    t_ns, got = SURFACE.decode(SURFACE.encode(4_000_000, (math.nan, math.inf, -0.0)))
    assert t_ns == 4_000_000 and math.isnan(got[0]) and got[1] == math.inf and math.copysign(1, got[2]) < 0


@pytest.mark.parametrize("change", ["frame", "names", "velocity", "four positions"])
def test_surface_other_layouts_are_refused(change):
    msg = itf.surface_msg(2_000_000, (0.1, 0.2, 0.3))
    if change == "frame":
        msg.header.frame_id = "base_link"
    elif change == "names":
        msg.name = ["aileron", "stabilator", "rudder"]
    elif change == "velocity":
        msg.velocity = [0.0, 0.0, 0.0]
    else:
        msg.position = [0.1, 0.2, 0.3, 0.4]
    assert SURFACE.decode(serialize_message(msg)) is None
    assert SURFACE.decode(serialize_message(msg)[:SURFACE.end]) is None


@settings(max_examples=100, deadline=None)
@given(st.integers(min_value=1, max_value=3), st.data())
def test_block_both_directions_equal_rclpy(n, data):
    rows = np.array(data.draw(st.lists(st.lists(finite, min_size=18, max_size=18), min_size=n, max_size=n)))
    msg = itf.block_array("state", rows)
    assert deserialize_message(STATE.encode(rows), Float64MultiArray) == msg
    np.testing.assert_array_equal(STATE.decode(serialize_message(msg)), rows)


def test_block_other_layouts_are_refused_and_read_falls_back():
    rows = np.arange(5 * 18, dtype=float).reshape(5, 18)
    raw = serialize_message(itf.block_array("state", rows))
    wire = BlockWire("state")
    assert wire.decode(raw) is None  # 5 rows: not learnt
    np.testing.assert_array_equal(wire.read(raw), rows)  # rclpy reads it, and 5-row blocks are learnt
    np.testing.assert_array_equal(wire.decode(raw), rows)
    other = itf.block_array("state", rows)
    other.layout.dim[1].label = "something,else"
    assert wire.decode(serialize_message(other)) is None
    single = serialize_message(itf.labelled_array("outer_state", list(rows[0])))  # one dimension, not a block
    assert wire.decode(single) is None


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(["surface", "omega", "state"]), st.data())
def test_a_corrupted_message_is_never_misread(kind, data):
    """Flip bytes of a valid message: the codec returns None, or exactly what rclpy's deserializer reads."""
    if kind == "surface":
        raw = bytearray(SURFACE.encode(6_000_000, (0.25, -0.5, 0.125)))
    elif kind == "omega":
        raw = bytearray(OMEGA.encode(6_000_000, (0.25, -0.5, 0.125)))
    else:
        raw = bytearray(serialize_message(itf.block_array("state", np.linspace(0, 1, 36).reshape(2, 18))))
    for _ in range(data.draw(st.integers(min_value=1, max_value=3))):
        i = data.draw(st.integers(min_value=0, max_value=len(raw) - 1))
        raw[i] ^= data.draw(st.integers(min_value=1, max_value=255))
    raw = bytes(raw)
    got = {"surface": SURFACE, "omega": OMEGA, "state": STATE}[kind].decode(raw)
    if got is None:
        return
    if kind == "omega":
        msg = deserialize_message(raw, Vector3Stamped)
        assert got == (itf.from_time_msg(msg.header.stamp), (msg.vector.x, msg.vector.y, msg.vector.z))
        assert msg.header.frame_id == itf.FRAME_FRD
    elif kind == "surface":
        msg = deserialize_message(raw, JointState)
        assert got == (itf.from_time_msg(msg.header.stamp), tuple(msg.position))
        assert list(msg.name) == list(itf.SURFACE_NAMES) and msg.header.frame_id == itf.FRAME_FRD
    else:
        msg = deserialize_message(raw, Float64MultiArray)
        np.testing.assert_array_equal(got, itf.rows_of(msg))
        assert msg.layout.dim[1].label == ",".join(itf.LABELS["state"])


@settings(max_examples=100, deadline=None)
@given(stamps, st.tuples(*[finite] * 13))
def test_odometry_and_clock_both_directions_equal_rclpy(t_ns, values):
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    from f18_sil.ros.wire import ClockWire, OdometryWire

    odom, clock = OdometryWire(), ClockWire()
    msg = itf.odometry_from_values(t_ns, values)
    assert deserialize_message(odom.encode(t_ns, values), Odometry) == msg
    assert odom.decode(on_wire(msg, Odometry, odom)) == (t_ns, values)
    assert deserialize_message(clock.encode(t_ns), Clock) == itf.clock_msg(t_ns)
    assert clock.decode(on_wire(itf.clock_msg(t_ns), Clock, clock)) == (t_ns, ())
    assert odom.decode(clock.encode(t_ns)) is None and clock.decode(odom.encode(t_ns, values)) is None


def test_odometry_values_make_the_odom_message():
    """odometry_si of a state (ft) into the odom message: position by hand (0.3048), the body velocity against the
    NED velocity V (cos g cos c, cos g sin c, -sin g) rotated into the body by the message's own quaternion."""
    from f18_sil.core.odometry import odometry_si

    x = np.array([1000.0, -2000.0, -3000.0, 600.0, 0.4, 0.1, 0.3, 0.08, -0.02, 0.1, 0.2, 0.3, 9000.0])
    o = itf.odometry_from_values(5_000_000, odometry_si(x))
    qo = o.pose.pose.orientation
    w_, v_ = qo.w, np.array([qo.x, qo.y, qo.z])
    V, c, g = x[3] * 0.3048, x[4], x[5]
    vn = np.array([V * math.cos(g) * math.cos(c), V * math.cos(g) * math.sin(c), -V * math.sin(g)])
    # q* v q: NED into the body
    t = 2.0 * np.cross(-v_, vn)
    body = vn + w_ * t + np.cross(-v_, t)
    lin = o.twist.twist.linear
    np.testing.assert_allclose((lin.x, lin.y, lin.z), body, rtol=0, atol=1e-12 * V)
    p = o.pose.pose.position
    assert (p.x, p.y, p.z) == (1000.0 * 0.3048, -2000.0 * 0.3048, -3000.0 * 0.3048)
    assert (o.twist.twist.angular.x, o.twist.twist.angular.z) == (0.1, 0.3)
    assert list(o.pose.covariance) == [0.0] * 36 and list(o.twist.covariance) == [0.0] * 36

    x = np.linspace(0.1, 1.3, 13)
    msg = itf.odometry_from_values(5_000_000, (*x[:3], *itf.quaternion_xyzw((0.1, -0.2, 0.3)), 500.0, 1.0, -2.0,
                                               *x[9:12]))
    q = msg.pose.pose.orientation
    assert math.isclose(q.w**2 + q.x**2 + q.y**2 + q.z**2, 1.0, rel_tol=1e-15)
    # yaw-pitch-roll (0.3, 0.1, -0.2) as a quaternion, composed independently: qz(psi) qy(theta) qx(phi)
    def qmul(a, b):
        return (a[0]*b[0] - a[1]*b[1] - a[2]*b[2] - a[3]*b[3], a[0]*b[1] + a[1]*b[0] + a[2]*b[3] - a[3]*b[2],
                a[0]*b[2] - a[1]*b[3] + a[2]*b[0] + a[3]*b[1], a[0]*b[3] + a[1]*b[2] - a[2]*b[1] + a[3]*b[0])
    w = qmul(qmul((math.cos(0.15), 0, 0, math.sin(0.15)), (math.cos(0.05), 0, math.sin(0.05), 0)),
             (math.cos(-0.1), math.sin(-0.1), 0, 0))
    np.testing.assert_allclose((q.w, q.x, q.y, q.z), w, atol=1e-15)
    assert (msg.twist.twist.angular.x, msg.twist.twist.linear.x, msg.pose.pose.position.z) == (x[9], 500.0, x[2])


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(["surface", "omega", "imu", "state"]), st.data())
def test_decoding_many_at_once_gives_what_decoding_each_gives(kind, data):
    """A bag's channel decoded as one array (``decode_many``): for valid messages, corrupted ones (bytes flipped,
    some in padding, some in fixed fields), shortened and lengthened ones and other row counts, exactly the list of
    ``decode``'s results (the same values, None for the same messages)."""
    from f18_sil.ros.wire import ImuWire

    imu = ImuWire()
    wire = {"surface": SURFACE, "omega": OMEGA, "imu": imu, "state": STATE}[kind]
    raws = []
    for j in range(data.draw(st.integers(min_value=1, max_value=12))):
        t_ns = data.draw(stamps)
        if kind == "state":
            n = data.draw(st.integers(min_value=1, max_value=4))  # 4 rows: a layout not learnt
            raw = bytearray(STATE.encode(np.arange(n * 18, dtype=float).reshape(n, 18) * (j + 1.5)))
        else:
            values = data.draw(st.tuples(*[finite] * (10 if kind == "imu" else 3)))
            raw = bytearray(wire.encode(t_ns, values))
        for _ in range(data.draw(st.integers(min_value=0, max_value=2))):
            i = data.draw(st.integers(min_value=0, max_value=len(raw) - 1))
            raw[i] ^= data.draw(st.integers(min_value=1, max_value=255))
        cut = data.draw(st.sampled_from([0, 0, 0, -4, 4]))
        raw = raw[:cut] if cut < 0 else raw + bytes(cut)
        raws.append(bytes(raw))
    one_by_one = [wire.decode(r) for r in raws]
    at_once = wire.decode_many(raws)
    assert len(at_once) == len(raws)
    for a, b in zip(at_once, one_by_one):
        if b is None or a is None:
            assert a is None and b is None
        elif kind == "state":
            assert a.tobytes() == b.tobytes() and a.shape == b.shape
        else:
            assert a[0] == b[0] and np.array(a[1]).tobytes() == np.array(b[1]).tobytes()  # nan bits too


def test_a_block_layout_learnt_once_serves_every_codec_of_the_topic(monkeypatch):
    """BlockWire.learn keeps a layout for the process (f18_sil.ros.wire._LAYOUTS): a second codec takes it without
    probing rclpy's serializer again, and encodes and decodes as a codec that probed it itself."""
    from f18_sil.ros import wire as w

    monkeypatch.setattr(w, "_LAYOUTS", {})
    probes = []
    real = w.BlockWire._layout
    monkeypatch.setattr(w.BlockWire, "_layout", lambda self, n: probes.append(n) or real(self, n))
    first, second = w.BlockWire("state"), w.BlockWire("state")
    first.learn(3)
    second.learn(3)
    assert probes == [3]
    monkeypatch.setattr(w, "_LAYOUTS", {})
    fresh = w.BlockWire("state")
    fresh.learn(3)
    assert probes == [3, 3]
    rows = np.arange(3 * 18, dtype=float).reshape(3, 18) - 7.25
    raw = fresh.encode(rows)
    assert second.encode(rows) == raw == serialize_message(itf.block_array("state", rows))
    assert second.decode(raw).tobytes() == fresh.decode(raw).tobytes() == rows.tobytes()
    assert w.BlockWire("reference")._by_rows == {}  # another topic's layouts are its own
