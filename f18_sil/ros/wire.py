"""The serialized (CDR) form of the control loops' five messages, written and read without rclpy message objects:
``state`` and ``surface_cmd`` (500 Hz), ``outer_state``, ``omega_v_cmd`` and ``thrust_rate_cmd`` (50 Hz).

rclpy's conversions (a Python message object into a C struct into CDR on publish; CDR into a C struct into Python
objects on take) cost more than both control laws: measured here, 18 us to build and serialize a JointState and
19 us to take one, against 0.3 us and 1.4 us with these codecs (a 2-row state block: 0.6 us and 2 us).

Nothing about the layout is written by hand. Each codec serializes a template message with rclpy's own serializer
and learns from the deserializer which bytes matter:
- the content length: rclpy's serializer may append bytes past the message (a 116-byte JointState comes out as 124);
- the padding: the serializer leaves alignment padding uninitialised, so two serializations of one message can
  differ. A byte is padding when changing it leaves the deserialized message unchanged.
The variable fields (the stamp, the three positions, the rows) are found by serializing probe values. Encoding
writes new values into the template (padding zeroed). Decoding checks every other significant byte against the
template (same frame, names, labels, sizes, and the exact length a typed publish puts on the wire) and returns None
for anything else, so that the caller falls back to rclpy's deserializer: the fast path never misreads a message it
did not expect (a JointState begins like a Vector3Stamped, for one). tests/unit/test_wire.py compares
both directions with ``serialize_message`` / ``deserialize_message``.
"""

from __future__ import annotations

import contextlib
import math
import os
import struct
import sys
import threading
from collections.abc import Iterator

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from f18_sil.ros import interfaces as itf

_LITTLE = sys.byteorder == "little"  # CDR here is little-endian (the encapsulation header says so); so is x86/arm64


def _deserializes_to(cdr: bytes, typ: type, msg) -> bool:  # type: ignore[no-untyped-def]
    try:
        return bool(deserialize_message(cdr, typ) == msg)
    except Exception:  # noqa: BLE001 - rclpy raises RMWError (Fast CDR) on a short or malformed buffer
        return False


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """The deserializer prints each refusal to the process's stderr (C code); the probing below makes hundreds."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def significant(cdr: bytes, typ: type, first: int = 0, last: int | None = None,
                known: tuple[tuple[int, int], ...] = ()) -> tuple[int, list[tuple[int, int]]]:
    """(content length, spans [start, end) of the bytes in [first, last) the deserialized message depends on).
    ``known``: spans known to matter (the slots of distinct probe values: any change of their bytes is another
    number), not tested one byte at a time."""
    with _quiet_stderr():
        return _significant(cdr, typ, first, last, known)


def _significant(cdr: bytes, typ: type, first: int, last: int | None,
                 known: tuple[tuple[int, int], ...] = ()) -> tuple[int, list[tuple[int, int]]]:
    msg = deserialize_message(cdr, typ)
    end = len(cdr)
    while end > 4 and _deserializes_to(cdr[:end - 1], typ, msg):
        end -= 1
    last = end if last is None else min(last, end)
    keep = []
    for i in range(first, last):
        if any(a <= i < b for a, b in known):
            keep.append(True)
            continue
        flipped = cdr[:i] + bytes([cdr[i] ^ 0xA5]) + cdr[i + 1:end]
        keep.append(not _deserializes_to(flipped, typ, msg))
    spans: list[tuple[int, int]] = []
    for j, k in enumerate(keep):
        i = first + j
        if k and spans and spans[-1][1] == i:
            spans[-1] = (spans[-1][0], i + 1)
        elif k:
            spans.append((i, i + 1))
    return end, spans


def _zero_padding(cdr: bytes, spans: list[tuple[int, int]], first: int, last: int) -> bytes:
    out = bytearray(last - first)
    for s, e in spans:
        out[s - first:e - first] = cdr[s:e]
    return bytes(out)


class StampedWire:
    """A message with a header stamp (the first field) and ``n_values`` float64 values in a fixed layout, built by
    ``make(t_ns, values)``: ``surface_cmd`` (sensor_msgs/JointState: frame base_link_frd, the three surface names,
    three positions, no velocity or effort), ``omega_v_cmd`` (geometry_msgs/Vector3Stamped), ``/clock``
    (rosgraph_msgs/Clock: the stamp alone) and ``odom`` (nav_msgs/Odometry: pose, orientation and twist, 13 values;
    frames and the zero covariances fixed)."""

    def __init__(self, make, typ: type, name: str, n_values: int = 3,  # type: ignore[no-untyped-def]
                 fixed_floats=None) -> None:
        """``fixed_floats(values)``: for a message whose template has fixed float64 fields (zero covariances), one
        of the same layout with every float64 field set from ``values`` (distinct): their slots matter and are not
        probed one byte at a time."""
        probe = tuple((i + 1) * 1.0e-3 * math.pi + 1.0e-7 * math.e * i * i for i in range(n_values))
        t = serialize_message(make(123_456_789_012, probe))
        offsets = [t.find(struct.pack("<d", v)) for v in probe]
        if (struct.unpack_from("<iI", t, 4) != (123, 456_789_012) or min(offsets, default=12) < 12
                or any(t.find(struct.pack("<d", v), o + 1) >= 0 for v, o in zip(probe, offsets))):
            raise RuntimeError(f"{name}: cannot locate the stamp and values in the CDR template")
        # ``end``: the content's length, which is what a typed publish puts on the wire and what encode writes
        # (rclpy's serialize_message may append more, and readers such as rosbags refuse a longer message)
        known = [(o, o + 8) for o in offsets]
        if fixed_floats is not None:
            floats = tuple(2.0 + i * 1.0e-3 * math.pi for i in range(256))
            f = serialize_message(fixed_floats(floats))
            if len(f) != len(t):
                raise RuntimeError(f"{name}: the float probe's layout is not the template's")
            known += [(o, o + 8) for o in (f.find(struct.pack("<d", v)) for v in floats) if o >= 12]
        self.end, spans = significant(t, typ, known=tuple(known))
        if self.end % 4:
            raise RuntimeError(f"{name}: a content of {self.end} bytes would need CDR end padding")
        self.offsets = offsets
        slots = [(4, 12)] + [(o, o + 8) for o in offsets]
        # the fixed spans: everything significant except the stamp and the values
        self.fixed = [(s, e) for s, e in _cut(spans, slots)]
        self.fixed_bytes = [t[s:e] for s, e in self.fixed]
        z = _zero_padding(t, spans, 0, self.end)
        # one struct for the whole message: the fixed bytes between the slots as strings, the slots as numbers;
        # ``_args`` is its argument list with the stamp and the values left to fill in (their indices kept)
        fmt, args, pos, self._value_index = "<4siI", [z[:4], 0, 0], 12, [0] * n_values
        for i in sorted(range(n_values), key=lambda i: offsets[i]):
            if offsets[i] > pos:
                fmt += f"{offsets[i] - pos}s"
                args.append(z[pos:offsets[i]])
            fmt += "d"
            self._value_index[i] = len(args)
            args.append(0.0)
            pos = offsets[i] + 8
        if pos < self.end:
            fmt += f"{self.end - pos}s"
            args.append(z[pos:self.end])
        self._struct, self._args = struct.Struct(fmt), args
        self._fixed_index = [i for i, a in enumerate(args) if isinstance(a, bytes)]

    def encode(self, t_ns: int, values=()) -> bytes:  # type: ignore[no-untyped-def]
        args = self._args.copy()
        args[1], args[2] = divmod(t_ns, 1_000_000_000)
        for i, a in enumerate(self._value_index):
            args[a] = float(values[i])
        return self._struct.pack(*args)

    def decode(self, raw: bytes) -> tuple[int, tuple[float, ...]] | None:
        """(t_ns, values) of a message in exactly the template's layout and size (as a typed publish puts it on
        the wire), else None. The size must match: a longer message with the same beginning (a JointState starts
        like a Vector3Stamped) is another message."""
        if len(raw) != self.end:
            return None
        u = self._struct.unpack(raw)
        args = self._args
        # this codec's own messages (padding zeroed) match the template's fixed parts whole; others byte by byte
        if any(u[i] != args[i] for i in self._fixed_index):
            for (s, e), b in zip(self.fixed, self.fixed_bytes):
                if raw[s:e] != b:
                    return None
        return u[1] * 1_000_000_000 + u[2], tuple(u[a] for a in self._value_index)

    def decode_many(self, raws: list[bytes]) -> list[tuple[int, tuple[float, ...]] | None]:
        """:meth:`decode` of each of ``raws``, the same values (and None for the same messages), read as one array:
        a bag's thousands of messages of a topic at the cost of a few array operations."""
        out: list[tuple[int, tuple[float, ...]] | None] = [None] * len(raws)
        idx = [i for i, r in enumerate(raws) if len(r) == self.end]
        if not idx:
            return out
        a, ok = _stacked(raws, idx, self.end, self.fixed, self.fixed_bytes)
        t_ns = (np.ascontiguousarray(a[:, 4:8]).view("<i4")[:, 0].astype(np.int64) * 1_000_000_000
                + np.ascontiguousarray(a[:, 8:12]).view("<u4")[:, 0])
        values = [np.ascontiguousarray(a[:, o:o + 8]).view("<f8")[:, 0].tolist() for o in self.offsets]
        rows = list(zip(*values)) if values else [()] * len(idx)
        if len(idx) == len(raws) and ok.all():  # every message in this layout (a bag of this version's nodes)
            return list(zip(t_ns.tolist(), rows))
        for j, (i, t, good) in enumerate(zip(idx, t_ns.tolist(), ok.tolist())):
            if good:
                out[i] = (t, rows[j])
        return out


def SurfaceWire() -> StampedWire:  # noqa: N802 - a codec, named as one
    return StampedWire(itf.surface_msg, JointState, "surface_cmd")


def OmegaWire() -> StampedWire:  # noqa: N802
    return StampedWire(itf.vector3_msg, Vector3Stamped, "omega_v_cmd")


def ClockWire() -> StampedWire:  # noqa: N802
    return StampedWire(lambda t_ns, _v: itf.clock_msg(t_ns), Clock, "/clock", n_values=0)


def OdometryWire() -> StampedWire:  # noqa: N802
    """The 13 values of :func:`f18_sil.core.odometry.odometry_si`, in that order."""
    return StampedWire(itf.odometry_from_values, Odometry, "odom", n_values=13,
                       fixed_floats=lambda v: itf.odometry_from_values(123_456_789_012, v[:85]))


def NavOdometryWire() -> StampedWire:  # noqa: N802
    """``nav/odom``: the 13 odometry values, then the pose and the twist covariances (36 each, row-major)."""
    return StampedWire(itf.odometry_from_values, Odometry, "nav/odom", n_values=13 + 72)


def ImuWire() -> StampedWire:  # noqa: N802
    """The 10 values of :func:`f18_sil.ros.interfaces.imu_from_values`, in that order."""
    return StampedWire(itf.imu_from_values, Imu, "imu", n_values=10, fixed_floats=_imu_floats)


def _imu_floats(v):  # type: ignore[no-untyped-def]
    m = itf.imu_from_values(123_456_789_012, v[:10])
    m.orientation_covariance, m.angular_velocity_covariance, m.linear_acceleration_covariance = (
        [float(c) for c in v[10:19]], [float(c) for c in v[19:28]], [float(c) for c in v[28:37]])
    return m


def TrackingErrorWire() -> StampedWire:  # noqa: N802
    """``tracking_error``: a Vector3Stamped in map_ned."""
    return StampedWire(lambda t_ns, v: itf.vector3_msg(t_ns, v, itf.FRAME_NED), Vector3Stamped, "tracking_error")


def _stacked(raws: list[bytes], idx: list[int], size: int, spans: list[tuple[int, int]],
             fixed: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """The messages ``raws[i]`` for i in ``idx`` (each ``size`` bytes) as rows of one uint8 array, and for each
    whether its bytes in ``spans`` are ``fixed`` (what ``decode`` checks one message at a time)."""
    a = np.frombuffer(b"".join([raws[i] for i in idx]), dtype=np.uint8).reshape(len(idx), size)
    ok = np.ones(len(idx), dtype=bool)
    for (s, e), b in zip(spans, fixed):
        ok &= (a[:, s:e] == np.frombuffer(b, dtype=np.uint8)).all(axis=1)
    return a, ok


def _cut(spans: list[tuple[int, int]], holes: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """``spans`` minus the ``holes``."""
    out = []
    for s, e in spans:
        pieces = [(s, e)]
        for hs, he in holes:
            nxt = []
            for a, b in pieces:
                if he <= a or hs >= b:
                    nxt.append((a, b))
                    continue
                if a < hs:
                    nxt.append((a, hs))
                if he < b:
                    nxt.append((he, b))
            pieces = nxt
        out += pieces
    return out


#: (kind, labelled, rows) -> a block layout learnt from rclpy's serializer (BlockWire.learn), for the process
_LAYOUTS: dict[tuple[str, bool, int], tuple[tuple[bytes, list[tuple[int, int]], list[bytes]], int]] = {}
_LAYOUTS_LOCK = threading.Lock()


class BlockWire:
    """A block of rows (std_msgs/Float64MultiArray with the two-dimensional layout of
    :func:`f18_sil.ros.interfaces.block_array`). The float64 data ends the message, so a block of n rows is a fixed
    prefix followed by the rows' bytes; each row count's prefix is learnt on first use."""

    def __init__(self, kind: str, labelled: bool = False, rows: tuple[int, ...] = ()) -> None:
        """``labelled``: the one-dimensional layout of :func:`f18_sil.ros.interfaces.labelled_array` (one row).
        ``rows``: the row counts to learn now (zeros ignored); others are learnt on first use."""
        self.kind = kind
        self.labelled = labelled
        self.m = len(itf.LABELS[kind])
        self._by_rows: dict[int, tuple[bytes, list[tuple[int, int]], list[bytes]]] = {}
        self._rows_by_size: dict[int, int] = {}
        for n in rows:
            if n:
                self.learn(n)

    def learn(self, n: int) -> None:
        """Learn the layout of blocks of ``n`` rows (once per n and process: a few ms; every codec of the topic
        shares it)."""
        if n in self._by_rows:
            return
        if self.labelled and n != 1:
            raise ValueError(f"{self.kind}: a labelled array holds one row, not {n}")
        key = (self.kind, self.labelled, n)
        with _LAYOUTS_LOCK:
            if key not in _LAYOUTS:
                _LAYOUTS[key] = self._layout(n)
            layout, size = _LAYOUTS[key]
        self._by_rows[n] = layout
        self._rows_by_size[size] = n

    def _layout(self, n: int) -> tuple[tuple[bytes, list[tuple[int, int]], list[bytes]], int]:
        """(prefix with its padding zeroed, the prefix's significant spans, their bytes), and a block's size."""
        probe = np.arange(n * self.m, dtype=float).reshape(n, self.m) + 0.5
        t = serialize_message(self._message(probe))
        body = probe.astype("<f8").tobytes()
        p = len(t) - len(body)
        if not t.endswith(body):
            raise RuntimeError(f"{self.kind}: the rows are not the end of the CDR template")
        end, spans = significant(t, Float64MultiArray, 0, p)
        if end != len(t):
            raise RuntimeError(f"{self.kind}: bytes past the rows in the CDR template")
        return (_zero_padding(t, spans, 0, p), spans, [t[s:e] for s, e in spans]), len(t)

    def _message(self, rows: np.ndarray) -> Float64MultiArray:
        return itf.labelled_array(self.kind, list(rows[0])) if self.labelled else itf.block_array(self.kind, rows)

    def encode(self, rows: np.ndarray) -> bytes:
        rows = np.asarray(rows, dtype=float)
        if rows.ndim == 1:
            rows = rows.reshape(1, -1)
        n = rows.shape[0]
        if not _LITTLE or rows.shape[1] != self.m or n == 0 or (self.labelled and n != 1):
            return serialize_message(self._message(rows))
        if n not in self._by_rows:
            self.learn(n)
        return self._by_rows[n][0] + np.ascontiguousarray(rows, dtype=float).tobytes()

    def decode(self, raw: bytes) -> np.ndarray | None:
        """The rows (n, m), read-only, of a block in a learnt layout, else None."""
        n = self._rows_by_size.get(len(raw))
        if n is None or not _LITTLE:
            return None
        prefix, spans, fixed = self._by_rows[n]
        if not raw.startswith(prefix):  # this codec's own blocks (padding zeroed) match whole; others byte by byte
            for (s, e), b in zip(spans, fixed):
                if raw[s:e] != b:
                    return None
        return np.frombuffer(raw, dtype=np.float64, offset=len(prefix)).reshape(n, self.m)

    def knows(self, n: int) -> bool:
        """Whether the layout of blocks of ``n`` rows is learnt."""
        return n in self._by_rows

    def prefix_bytes(self) -> int | None:
        """The length of what comes before the rows in the layouts learnt (the same for every row count), or None
        before the first."""
        first = next(iter(self._by_rows.values()), None)
        return None if first is None else len(first[0])

    def decode_many(self, raws: list[bytes]) -> list[np.ndarray | None]:
        """:meth:`decode` of each of ``raws`` (the same rows, None for the same messages), read as one array per row
        count."""
        out: list[np.ndarray | None] = [None] * len(raws)
        if not _LITTLE:
            return out
        by_size: dict[int, list[int]] = {}
        for i, r in enumerate(raws):
            by_size.setdefault(len(r), []).append(i)
        for size, idx in by_size.items():
            n = self._rows_by_size.get(size)
            if n is None:
                continue
            prefix, spans, fixed = self._by_rows[n]
            a, ok = _stacked(raws, idx, size, spans, fixed)
            rows = np.ascontiguousarray(a[:, len(prefix):]).view(np.float64).reshape(len(idx), n, self.m)
            rows.flags.writeable = False
            for j, (i, good) in enumerate(zip(idx, ok.tolist())):
                if good:
                    out[i] = rows[j]
        return out

    def read(self, raw: bytes) -> np.ndarray:
        """The rows of any block on the topic: :meth:`decode`, else rclpy's deserializer (then blocks of that
        many rows are learnt, so that the next one decodes directly). A bad layout raises BagError."""
        rows = self.decode(raw)
        if rows is None:
            rows = itf.rows_of(deserialize_message(raw, Float64MultiArray))
            if rows.shape[1] == self.m and (rows.shape[0] == 1 if self.labelled else rows.shape[0] > 0):
                self.learn(rows.shape[0])
        return rows


#: the codec of each topic the nodes write in a fixed layout (relative to the namespace; /clock is global)
_STAMPED = {"surface_cmd": SurfaceWire, "omega_v_cmd": OmegaWire, "/clock": ClockWire, "odom": OdometryWire,
            "nav/odom": NavOdometryWire, "imu": ImuWire, "tracking_error": TrackingErrorWire}
_BLOCKS = {"state": False, "reference": False, "outer_state": True, "thrust_rate_cmd": True}  # topic: labelled
STAMPED_TOPICS = tuple(_STAMPED)


def topic_codec(topic: str) -> StampedWire | BlockWire | None:
    """A new codec of the layout this version's nodes put on ``topic`` (relative to the namespace, /clock global),
    or None for a topic without one (run_status, ready, reference_path). Blocks learn their row counts on use; a
    labelled array (one row) knows its layout at once."""
    if topic in _STAMPED:
        return _STAMPED[topic]()
    if topic in _BLOCKS:
        return BlockWire(topic, labelled=_BLOCKS[topic], rows=(1,) if _BLOCKS[topic] else ())
    return None
