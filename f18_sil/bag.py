"""Bags as rosbag2 writes them: ``bags/<run-id>/<run-id>_0.mcap`` (profile ros2, schema encoding ros2msg, message
encoding cdr) plus ``metadata.yaml``; and reading them back into time histories and metrics. No rclpy needed: a
bag is read with the ``mcap`` and ``mcap-ros2-support`` packages alone; where rclpy is installed, the long channels
are read with the nodes' own codecs (:mod:`f18_sil.ros.wire`, the same values, several times faster), and what
they do not recognise byte for byte goes through mcap_ros2 as any message does.

A bag is untrusted input. :func:`scan` streams the file once, record by record, with every chunk CRC checked and a
cap on record and file sizes, and classifies it:

* ``COMPLETE``: an f18-sil bag, intact to its footer, with the recorder's end record;
* ``TRUNCATED``: an f18-sil bag that ends early (a crash, a full disk, a kill): the intact prefix is used, and
  the classification says how much of it there is;
* ``CORRUPT``: a chunk CRC mismatch, an invalid record, or content that is not finite or not ordered;
* ``FOREIGN``: not MCAP, or MCAP that is not an f18-sil bag.

Only :class:`BagError` leaves this module, whatever the file holds.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import stat
import sys
import threading
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from itertools import repeat
from operator import attrgetter, is_
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from f18_sil.core.errors import F18SilError
from f18_sil.core.metrics import compute_metrics, thrust_limits
from f18_sil import layout
from f18_sil.core.schedule import commands_in_force
from f18_sil.core.wire_units import SCALE, WIRE_COLUMNS

BUILTIN = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
           "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


class BagError(F18SilError, ValueError):
    """A file that is not a readable f18-sil bag. ``kind``: CORRUPT, FOREIGN, or EMPTY (an f18-sil bag of a run
    that ended before its first step)."""

    def __init__(self, message: str, kind: str = "CORRUPT") -> None:
        super().__init__(message)
        self.kind = kind


BAG_KINDS = ("COMPLETE", "TRUNCATED", "CORRUPT", "FOREIGN")

#: Every topic of an f18-sil bag (relative to the namespace; /clock global) and its type. Test: the same as
#: f18_sil.ros.interfaces.TOPICS (this module does not import ROS).
BAG_TOPICS = {"/clock": "rosgraph_msgs/msg/Clock", "state": "std_msgs/msg/Float64MultiArray",
              "outer_state": "std_msgs/msg/Float64MultiArray", "odom": "nav_msgs/msg/Odometry",
              "nav/odom": "nav_msgs/msg/Odometry",
              "reference": "std_msgs/msg/Float64MultiArray", "omega_v_cmd": "geometry_msgs/msg/Vector3Stamped",
              "thrust_rate_cmd": "std_msgs/msg/Float64MultiArray", "surface_cmd": "sensor_msgs/msg/JointState",
              "run_status": "std_msgs/msg/String", "ready": "std_msgs/msg/String", "imu": "sensor_msgs/msg/Imu",
              "tracking_error": "geometry_msgs/msg/Vector3Stamped", "reference_path": "nav_msgs/msg/Path"}
#: The metadata records of an f18-sil bag; each carries the SHA-256 of its other entries (``sealed``), so that a
#: truncated bag, which has no data-section CRC to check, still never yields a changed manifest.
RUN_RECORD, END_RECORD, LOOP_STATS_RECORD = "f18_sil.run", "f18_sil.end", "f18_sil.loop_stats"
#: the metadata record rosbag2's MCAP storage reads the bag's metadata from (key ``serialized_metadata``)
ROSBAG2_RECORD = "rosbag2"
DIGEST_KEY = "sha256"


def _digest(entries: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(entries, sort_keys=True, ensure_ascii=True).encode()).hexdigest()


def sealed(entries: dict[str, str]) -> dict[str, str]:
    """A metadata record's entries with the SHA-256 of the others (the recorder writes every record so)."""
    if DIGEST_KEY in entries:
        raise ValueError(f"a metadata record may not use the key {DIGEST_KEY!r}")
    return {**entries, DIGEST_KEY: _digest(entries)}


def _unsealed(name: str, entries: dict[str, str]) -> dict[str, str]:
    """The entries of a sealed record; BagError (CORRUPT) when its digest is missing or wrong."""
    rest = {k: v for k, v in entries.items() if k != DIGEST_KEY}
    if entries.get(DIGEST_KEY) != _digest(rest):
        raise BagError(f"metadata record {name!r}: its SHA-256 does not match its content (damaged or edited)")
    return rest


@dataclass
class Scan:
    """What :func:`scan` found: the classification and the intact messages, in file order."""

    path: Path
    kind: str  # one of BAG_KINDS
    detail: str
    schemas: dict[int, Any]
    channels: dict[int, Any]
    metadata: dict[str, dict[str, str]]
    messages: list[Any]  # mcap.records.Message, file order
    bytes_read: int
    file_bytes: int


def _open_bag(path: Path) -> tuple[Any, int]:
    from f18_sil.mcap_check import FILE_SIZE_LIMIT, open_regular

    try:
        return open_regular(path, FILE_SIZE_LIMIT)
    except (OSError, ValueError) as exc:
        raise BagError(f"{path}: cannot be read as a bag: {getattr(exc, 'strerror', None) or exc}",
                       "FOREIGN") from None


def scan(bag: str | Path, namespace: str = "/f18") -> Scan:
    """Read the bag strictly once and classify it (see the module text). Raises BagError only when there is no
    regular file to read (missing, a folder without one, a FIFO, a device, above the size limit)."""
    from f18_sil.mcap_check import read_strict

    path = find_mcap(bag)
    f, size = _open_bag(path)
    with f:
        r = read_strict(f, size)
    return _classified(path, r, size, namespace)


class BagFollower:
    """Reads a bag while its recorder writes it, so that little is left to read once the run ends (a launch's
    report: about a second of an 80 s run's bag). A thread takes every record that is whole as the file grows
    (:class:`f18_sil.mcap_check.StrictReader`: the recorder only appends); :meth:`scan`, once the recorder has
    closed the file, reads the rest with the same rules and classifies the bag: the same Scan as :func:`scan` of
    the closed file. It gives None, for the caller to read the bag afresh, wherever following did not go as
    planned: the folder's bag is no longer the file it followed (another name, another inode), the thread failed.
    The file is opened as :func:`scan` opens it (a regular file within the size limit) and checked again at the
    end."""

    def __init__(self, bag_dir: Path, poll_s: float = 0.2, stop: threading.Event | None = None) -> None:
        from f18_sil.mcap_check import StrictReader

        self.bag_dir, self.poll_s = Path(bag_dir), poll_s
        self.reader = StrictReader()
        self.path: Path | None = None
        self._f: Any = None
        self._stop = stop if stop is not None else threading.Event()
        self._failed = False
        self._thread: threading.Thread | None = None

    def start(self) -> BagFollower:
        self._thread = threading.Thread(target=self._follow, name="bag-follower", daemon=True)
        self._thread.start()
        return self

    def follow_here(self) -> None:
        """Follow in the calling thread until :meth:`stop` (what :meth:`start`'s thread runs)."""
        self._follow()

    def _follow(self) -> None:
        try:
            while not self._stop.is_set():
                if self._f is None:
                    with contextlib.suppress(BagError):
                        path = find_mcap(self.bag_dir)
                        self._f, _ = _open_bag(path)
                        self.path = path
                if self._f is not None and self.reader.read(self._f, os.fstat(self._f.fileno()).st_size, False):
                    return  # a stop (damage): the final read classifies it
                self._stop.wait(self.poll_s)
        except Exception:  # noqa: BLE001 - following is an optimisation: the bag is then read afresh
            self._failed = True

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def close(self) -> None:
        self.stop()
        if self._f is not None:
            self._f.close()
            self._f = None

    def scan(self, namespace: str = "/f18") -> Scan | None:
        """The bag's Scan, read to its end now (the recorder gone), or None (see the class text)."""
        from f18_sil.mcap_check import check_regular

        self.stop()
        try:
            if self._failed or self._f is None or self.path is None:
                return None
            try:
                path = find_mcap(self.bag_dir)
                st, now = os.fstat(self._f.fileno()), os.stat(path)
            except (BagError, OSError):
                return None
            if path != self.path or (st.st_dev, st.st_ino) != (now.st_dev, now.st_ino):
                return None
            try:
                check_regular(st)
            except ValueError:
                return None  # as scan would refuse it: let it say so
            self.reader.read(self._f, st.st_size, True)
            return _classified(path, self.reader.out, st.st_size, namespace)
        finally:
            self.close()


def _classified(path: Path, r: Any, size: int, namespace: str) -> Scan:
    """The Scan of a strict read ``r`` of the file at ``path`` of ``size`` bytes (see :func:`scan`)."""
    out = Scan(path, "FOREIGN", "", r.schemas, r.channels, {}, r.messages, r.bytes_valid, size)
    if r.stop is not None and r.stop.kind == "foreign":
        out.detail = str(r.stop)
        return out
    n = len(r.messages)
    t_last = max((m.log_time for m in r.messages), default=0) / 1e9
    is_ours = RUN_RECORD in r.metadata and any(c.topic == f"{namespace}/state" for c in r.channels.values())
    if not is_ours and r.stop is None:
        out.detail = "MCAP, but not an f18-sil bag (no f18_sil.run manifest or no state topic)"
        return out
    try:
        if r.stop is not None and r.stop.kind == "corrupt":
            raise BagError(str(r.stop))
        out.metadata = {name: _unsealed(name, e) if name.startswith("f18_sil.") else e
                        for name, e in r.metadata.items()}
        _check_channels(r, namespace)
        if r.complete:
            if not r.data_crc or not r.summary_crc:
                raise BagError("no data-section or summary CRC: the file cannot be verified (written by a tool "
                               "other than the f18-sil recorder, or an f18-sil before 0.2)")
            _check_summary(r)
    except BagError as exc:
        out.kind, out.detail = "CORRUPT", f"{exc} (after {n} intact messages, up to t = {t_last:.3f} s)"
        return out
    if not r.complete or END_RECORD not in out.metadata:
        why = str(r.stop) if r.stop is not None else "no end record"
        out.kind = "TRUNCATED"
        out.detail = (f"ends early at byte {r.bytes_valid} of {size}: {n} intact messages, up to t = {t_last:.3f} s "
                      f"({why})")
    else:
        out.kind, out.detail = "COMPLETE", f"{n} messages, up to t = {t_last:.3f} s"
    return out


def _check_channels(r: Any, namespace: str) -> None:
    """Every channel is a topic of ours with its own type, CDR on ros2msg schemas; BagError otherwise."""
    ns = namespace.rstrip("/")
    want = {(t if t.startswith("/") else f"{ns}/{t}"): typ for t, typ in BAG_TOPICS.items()}
    for c in r.channels.values():
        schema = r.schemas.get(c.schema_id)
        if c.topic not in want:
            raise BagError(f"channel {c.id}: topic {c.topic[:80]!r} is not a topic of an f18-sil bag")
        if schema is None or schema.name != want[c.topic] or schema.encoding != "ros2msg" \
                or c.message_encoding != "cdr":
            raise BagError(f"channel {c.topic}: type {getattr(schema, 'name', None)!r} / "
                           f"{c.message_encoding!r}; expected {want[c.topic]} in cdr")


def _check_summary(r: Any) -> None:
    """The summary repeats the data section: the same channels, and statistics that count its messages."""
    if r.summary_channels and r.summary_channels != r.channels:
        raise BagError("the summary's channels differ from the data section's")
    st = r.statistics
    if st is not None:
        counts = dict(Counter(map(attrgetter("channel_id"), r.messages)))
        if st.message_count != len(r.messages) or {k: v for k, v in st.channel_message_counts.items() if v} \
                != counts:
            raise BagError(f"the summary counts {st.message_count} messages, the data section holds "
                           f"{len(r.messages)}")


def msg_share_dirs() -> list[Path]:
    return [Path(sys.prefix) / "share", Path(sys.base_prefix) / "share"]


def _msg_text(pkg: str, name: str) -> str:
    for d in msg_share_dirs():
        p = d / pkg / "msg" / f"{name}.msg"
        if p.is_file():
            return p.read_text()
    raise FileNotFoundError(f"no {pkg}/msg/{name}.msg under {[str(d) for d in msg_share_dirs()]}")


def _deps(pkg: str, text: str) -> list[tuple[str, str]]:
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        if len(words) > 1 and "=" in words[1]:
            continue  # a constant: NAME=value
        base = re.sub(r"<=\d+|\[.*\]", "", words[0])  # string<=N, arrays T[], T[N], T[<=N]
        if base in BUILTIN:
            continue
        if base == "Header":
            out.append(("std_msgs", "Header"))
        elif "/" in base:
            parts = base.split("/")
            out.append((parts[0], parts[-1]))
        else:
            out.append((pkg, base))
    return out


def msg_definition(type_name: str) -> str:
    """The full concatenated definition of ``pkg/msg/Type`` in rosbag2's format: the root text, then every dependency
    once, each after a line of 80 '=' and ``MSG: pkg/Type``."""
    pkg, _, name = type_name.split("/")
    root = _msg_text(pkg, name)
    seen: list[tuple[str, str]] = []
    stack = list(reversed(_deps(pkg, root)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.append(dep)
        stack.extend(reversed(_deps(dep[0], _msg_text(*dep))))
    parts = [root.rstrip("\n")]
    for p, n in seen:
        parts.append(f"{SEPARATOR}\nMSG: {p}/{n}\n{_msg_text(p, n).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


class _PlainDumper(yaml.SafeDumper):
    """No anchors/aliases: every reader of metadata.yaml sees plain values."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


#: RMW_DURATION_INFINITE, as rosbag2 Jazzy writes an infinite deadline, lifespan or lease ({sec, nsec})
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}


def qos_profiles(reliability: str, durability: str, depth: int, history: str = "keep_last") -> list[dict[str, Any]]:
    """``offered_qos_profiles`` as rosbag2 Jazzy (metadata version 9) encodes them
    (rosbag2_storage/src/rosbag2_storage/qos.cpp, ``convert<rclcpp::QoS>::encode``): a sequence of one QoS map per
    publisher, the policies as rmw's strings ("keep_last", "reliable", "volatile", "automatic"), the durations as
    {sec, nsec}."""
    return [{"history": history, "depth": depth, "reliability": reliability, "durability": durability,
             "deadline": dict(INFINITE_DURATION), "lifespan": dict(INFINITE_DURATION), "liveliness": "automatic",
             "liveliness_lease_duration": dict(INFINITE_DURATION), "avoid_ros_namespace_conventions": False}]


def qos_yaml(profiles: list[dict[str, Any]]) -> str:
    """The profiles as one YAML string: an MCAP channel's ``offered_qos_profiles`` metadata, as rosbag2's MCAP
    storage writes it (``serialize_rclcpp_qos_vector``, version 9)."""
    return yaml.dump(profiles, Dumper=_PlainDumper, sort_keys=False)


def bag_metadata(mcap_name: str, topics: list[dict[str, Any]], start_ns: int, end_ns: int,
                 custom: dict[str, str]) -> dict[str, Any]:
    """rosbag2's BagMetadata (version 9, Jazzy; ``convert<BagMetadata>::encode`` of rosbag2_storage/yaml.hpp) of a
    closed bag. ``topics``: name, type, qos (:func:`qos_profiles`), type_hash (RIHS01_...), count."""
    total = sum(t["count"] for t in topics)
    return {
        "version": 9, "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(end_ns - start_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t["name"], "type": t["type"], "serialization_format": "cdr",
                                "offered_qos_profiles": t["qos"], "type_description_hash": t["type_hash"]},
             "message_count": t["count"]} for t in topics],
        "compression_format": "", "compression_mode": "",
        "relative_file_paths": [mcap_name],
        "files": [{"path": mcap_name, "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
                   "duration": {"nanoseconds": int(end_ns - start_ns)}, "message_count": total}],
        "custom_data": custom, "ros_distro": "jazzy"}


def serialized_metadata(metadata: dict[str, Any]) -> str:
    """The YAML of :func:`bag_metadata`: metadata.yaml's ``rosbag2_bagfile_information`` and the MCAP metadata record
    ``rosbag2`` / ``serialized_metadata`` that rosbag2's MCAP storage writes (``update_metadata``) and reads back."""
    return yaml.dump(metadata, Dumper=_PlainDumper, sort_keys=False)


def write_metadata_yaml(bag_dir: Path, metadata: dict[str, Any]) -> None:
    """rosbag2's metadata.yaml of :func:`bag_metadata`, written at a clean close (to a temporary name first)."""
    tmp = bag_dir / "metadata.yaml.tmp"
    tmp.write_text(yaml.dump({"rosbag2_bagfile_information": metadata}, Dumper=_PlainDumper, sort_keys=False))
    tmp.replace(bag_dir / "metadata.yaml")


# --- reading ---------------------------------------------------------------------------------------------------------
@dataclass
class BagContents:
    path: Path
    metadata: dict[str, dict[str, str]]  # MCAP metadata records
    topics: dict[str, str]  # topic -> type
    counts: dict[str, int]
    series: dict[str, np.ndarray]
    end_state: str
    reason: str
    loop_stats: dict[str, Any]
    kind: str = "COMPLETE"  # COMPLETE or TRUNCATED (see scan); CORRUPT and FOREIGN raise BagError
    kind_detail: str = ""
    command_bounds: tuple | None = None  # the surface limits the run applied (None: off)
    engine: tuple | None = None  # the truth plant's engine constants (None: the paper's free thrust)
    surfaces: tuple | None = None  # trim deflections and absolute limits (closed_loop.surfaces_of)
    scenario: dict[str, Any] | None = None  # the resolved scenario of the run manifest


@contextlib.contextmanager
def mcap_errors(path: Path) -> Iterator[None]:
    """Turn whatever the mcap reader raises on a damaged file (it raises many types) into one
    BagError naming the file."""
    try:
        yield
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise BagError(f"{path}: CORRUPT: unreadable content ({type(exc).__name__}: {str(exc)[:300]})") from exc


def find_mcap(bag: str | Path) -> Path:
    """The .mcap file of a bag folder (the first, as rosbag2 names them ``<name>_0.mcap``) or the file itself;
    only regular files (a folder, a FIFO or a looping symlink named ``*.mcap`` is not a bag)."""
    if not str(bag) or "\0" in str(bag):
        raise BagError(f"{str(bag)!r}: not a bag path (a folder with an .mcap, or an .mcap file)", "FOREIGN")
    p = Path(bag)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise BagError(f"{p}: no such bag ({exc.strerror}); allowed: a folder with an .mcap, or an .mcap "
                       "file", "FOREIGN") from None
    if stat.S_ISDIR(st.st_mode):
        try:
            names = sorted(n for n in os.listdir(p) if n.endswith(".mcap"))
        except OSError as exc:
            raise BagError(f"{p}: cannot be listed ({exc.strerror})", "FOREIGN") from None
        for n in names:
            try:
                if stat.S_ISREG(os.stat(p / n).st_mode):
                    return p / n
            except OSError:
                continue
        raise BagError(f"{p}: no .mcap file in this folder (regular files only)", "FOREIGN")
    if not stat.S_ISREG(st.st_mode):
        raise BagError(f"{p}: not a regular file; allowed: a folder with an .mcap, or an .mcap file", "FOREIGN")
    return p


def array_rows(decoded: Any) -> np.ndarray:
    """Rows of a labelled Float64MultiArray or a block (:mod:`f18_sil.layout`); a bad layout is a BagError."""
    return layout.array_rows(decoded, BagError)


def _in_core_units(topic: str, decoded: Any, path: Path) -> np.ndarray:
    """The rows of a state or reference array in the core's units (ft, lbf): SI as labelled (the third column
    ``x_m`` / ``xr_m``) converted back, or the bags written before the wire was SI (``x_ft``) as they are."""
    rows = array_rows(decoded)
    dims = decoded.layout.dim
    fields = str(dims[-1].label).split(",") if dims else []
    if len(fields) > 2 and fields[2] == WIRE_COLUMNS[topic][2][0]:
        if rows.shape[1] != len(WIRE_COLUMNS[topic]):
            raise BagError(f"{path}: CORRUPT: {topic} rows of {rows.shape[1]} SI columns "
                           f"({len(WIRE_COLUMNS[topic])} expected)")
        return rows / SCALE[topic]
    return rows


def checked_scan(bag: str | Path, namespace: str = "/f18", follower: BagFollower | None = None) -> Scan:
    """:func:`scan` (or ``follower``'s, where it has one), with CORRUPT and FOREIGN turned into one BagError naming
    the file and the kind."""
    s = follower.scan(namespace) if follower is not None else None
    if s is None:
        s = scan(bag, namespace)
    if s.kind in ("CORRUPT", "FOREIGN"):
        raise BagError(f"{s.path}: {s.kind}: {s.detail}", s.kind)
    return s


#: a channel of at least this many messages is read with the nodes' own codecs when rclpy is there (building one
#: costs 3-90 ms, what mcap_ros2 takes for 100-1700 of its messages); and rclpy is imported for them only when it
#: is not loaded already and those channels hold this many messages together (its import: about 0.25 s)
WIRE_MIN_MESSAGES, WIRE_IMPORT_MIN_MESSAGES = 2000, 20000
#: row counts of blocks a codec learns from the bag itself (beyond those, mcap_ros2 decodes): a few per topic
WIRE_MAX_LEARNT, WIRE_MAX_LEARNT_ROWS = 8, 64


def _wire_codecs(s: Scan, namespace: str) -> dict[int, Any]:
    """Channel id -> the codec of the layout this version's nodes put on that topic (f18_sil.ros.wire: every
    significant byte of a message is checked against a template learnt from rclpy's own serializer, and anything
    else is None, which then goes through mcap_ros2 as before), for the channels of at least
    :data:`WIRE_MIN_MESSAGES` messages of the expected type. Empty without rclpy: a bag is read without ROS, and a
    message a codec reads gives the values mcap_ros2 gives (the same bytes)."""
    counts = Counter(map(attrgetter("channel_id"), s.messages))
    wanted = {i for i, n in counts.items() if n >= WIRE_MIN_MESSAGES}
    if not wanted or ("rclpy" not in sys.modules and sum(counts[i] for i in wanted) < WIRE_IMPORT_MIN_MESSAGES):
        return {}
    try:
        from f18_sil.ros import interfaces as itf
        from f18_sil.ros import wire
    except ImportError:
        return {}
    out: dict[int, Any] = {}
    for i in wanted:
        ch = s.channels[i]
        schema = s.schemas.get(ch.schema_id)
        rel = ch.topic if ch.topic == "/clock" else ch.topic.removeprefix(namespace + "/")
        if ch.message_encoding != "cdr" or schema is None or schema.name != BAG_TOPICS.get(rel):
            continue
        # the state and reference rows read are divided by SCALE: this version's blocks must be labelled as
        # WIRE_COLUMNS says (SI)
        if rel in ("state", "reference") and list(itf.LABELS[rel]) != [n for n, _ in WIRE_COLUMNS[rel]]:
            continue
        codec = _topic_codec(wire, rel)
        if codec is not None:
            out[i] = codec
    return out


#: topic -> its StampedWire codec, built once per process (its layout is fixed once learnt; a block's codec learns
#: row counts from each bag and is built for each read)
_STAMPED_CODECS: dict[str, Any] = {}
_CODECS_LOCK = threading.Lock()


def _topic_codec(wire: Any, rel: str) -> Any:
    with _CODECS_LOCK:
        codec = _STAMPED_CODECS.get(rel)
        if codec is None:
            codec = wire.topic_codec(rel)
            if isinstance(codec, wire.StampedWire):
                _STAMPED_CODECS[rel] = codec
        return codec


def wants_codecs(expected_counts: dict[str, int]) -> bool:
    """Whether a bag of these message counts (by topic) is read with the nodes' codecs in a process without rclpy
    (:func:`_wire_codecs`' rule): a short run's bag is read by mcap_ros2 alone."""
    wanted = [n for n in expected_counts.values() if n >= WIRE_MIN_MESSAGES]
    return bool(wanted) and sum(wanted) >= WIRE_IMPORT_MIN_MESSAGES


def warm_readers(block_rows: dict[str, tuple[int, ...]] | None = None) -> None:
    """What :func:`read_bag` imports and the codecs it builds, done ahead of it (``f18-sil launch`` does this while
    its run goes on). ``block_rows``: topic -> the row counts of its blocks in the bag to come, whose layouts are
    learnt now (for the process: f18_sil.ros.wire.BlockWire.learn). Without rclpy, only mcap_ros2's decoder."""
    from mcap_ros2.decoder import DecoderFactory  # noqa: F401 - imported for the read to come

    try:
        from f18_sil.ros import wire
    except ImportError:
        return
    for rel in wire.STAMPED_TOPICS:
        _topic_codec(wire, rel)
    for rel, rows in (block_rows or {}).items():
        codec = wire.topic_codec(rel)
        for n in rows:
            if n and isinstance(codec, wire.BlockWire) and not codec.labelled:
                codec.learn(n)


def _decoded_by_channel(s: Scan, codecs: dict[int, Any], learnt: dict[int, int]) -> dict[int, list[Any]]:
    """Each codec channel's messages decoded at once (``decode_many``: what ``decode`` gives each, in file order).
    A block channel first learns the row counts its message sizes imply (as many as the one-by-one reading would
    learn from mcap_ros2's decode: WIRE_MAX_LEARNT of at most WIRE_MAX_LEARNT_ROWS rows); a layout learnt from a
    size alone still checks every byte before its rows, so a message it does not fit is decoded by mcap_ros2."""
    data: dict[int, list[bytes]] = {cid: [] for cid in codecs}
    for m in s.messages:
        if m.channel_id in data:
            data[m.channel_id].append(m.data)
    out: dict[int, list[Any]] = {}
    for cid, raws in data.items():
        codec = codecs[cid]
        if not raws or not hasattr(codec, "decode_many"):
            continue
        if hasattr(codec, "learn") and not codec.labelled:
            if codec.prefix_bytes() is None:
                codec.learn(1)
            prefix, row_bytes = codec.prefix_bytes(), 8 * codec.m
            for size in sorted({len(r) for r in raws}):
                n, rest = divmod(size - prefix, row_bytes)
                if (not rest and 0 < n <= WIRE_MAX_LEARNT_ROWS and not codec.knows(n)
                        and learnt.get(cid, 0) < WIRE_MAX_LEARNT):
                    learnt[cid] = learnt.get(cid, 0) + 1
                    codec.learn(n)
        out[cid] = codec.decode_many(raws)
    return out


def decoded_messages(s: Scan, codecs: dict[int, Any] | None = None, batch: dict[int, list[Any]] | None = None,
                     learnt: dict[int, int] | None = None,
                     skip: frozenset[int] = frozenset()) -> Iterator[tuple[Any, Any, Any, Any]]:
    """(channel, message, decoded, read) for the intact messages of a scan, in file order: ``read``, what the
    channel's codec of ``codecs`` (:func:`_wire_codecs`) read, with ``decoded`` None; or ``read`` None and
    ``decoded`` mcap_ros2's message. A payload that does not decode is a BagError (CORRUPT). ``batch``: the codec
    channels already decoded (:func:`_decoded_by_channel`, with its ``learnt``); ``skip``: channels left out."""
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    decoders: dict[int, Any] = {}
    codecs = codecs or {}
    learnt = {} if learnt is None else learnt
    reads = {cid: iter(v) for cid, v in (_decoded_by_channel(s, codecs, learnt) if batch is None else batch).items()}
    for m in s.messages:
        if m.channel_id in skip:
            continue
        codec = codecs.get(m.channel_id)
        if codec is not None:
            got = next(reads[m.channel_id]) if m.channel_id in reads else codec.decode(m.data)
            if got is not None:
                yield s.channels[m.channel_id], m, None, got
                continue
        ch = s.channels[m.channel_id]
        if m.channel_id not in decoders:
            schema = s.schemas.get(ch.schema_id)
            with mcap_errors(s.path):
                decoders[m.channel_id] = factory.decoder_for(ch.message_encoding, schema)
            if decoders[m.channel_id] is None:
                raise BagError(f"{s.path}: FOREIGN: no decoder for {ch.topic} ({ch.message_encoding})", "FOREIGN")
        with mcap_errors(s.path):
            decoded = decoders[m.channel_id](m.data)
        if codec is not None and hasattr(codec, "learn") and not codec.labelled:
            # a block of a row count not learnt yet: learnt now (a few per topic), so that the next ones decode
            with contextlib.suppress(Exception):
                n = array_rows(decoded).shape[0]
                if 0 < n <= WIRE_MAX_LEARNT_ROWS and learnt.get(m.channel_id, 0) < WIRE_MAX_LEARNT:
                    learnt[m.channel_id] = learnt.get(m.channel_id, 0) + 1
                    codec.learn(n)
        yield ch, m, decoded, None


def read_bag(bag: str | Path, namespace: str = "/f18", follower: BagFollower | None = None) -> BagContents:
    """The time histories of a bag (COMPLETE, or the intact prefix of a TRUNCATED one); CORRUPT or FOREIGN is a
    BagError. The content is checked: every state finite, the plant steps unique. ``follower``: one that read the
    bag while it was written (:class:`BagFollower`), whose reading is then finished instead of a new one."""
    s = checked_scan(bag, namespace, follower)
    with mcap_errors(s.path):
        return _contents(s, namespace)


def _contents(s: Scan, namespace: str) -> BagContents:
    path = s.path
    states: list[np.ndarray] = []  # blocks of rows, in file order
    refs: list[np.ndarray] = []
    surfaces: list[tuple[int, list[float]]] = []
    status: list[dict[str, Any]] = []
    counts: dict[str, int] = {}
    topics: dict[str, str] = {}
    meta = s.metadata
    with mcap_errors(path):
        codecs, learnt = _wire_codecs(s, namespace), {}
        batch = _decoded_by_channel(s, codecs, learnt)
        order = dict.fromkeys(m.channel_id for m in s.messages)  # the channels with messages, as they first come
        per_topic = Counter(s.channels[cid].topic for cid in order)
        for cid in order:
            channel = s.channels[cid]
            if channel.topic not in topics:
                schema = s.schemas.get(channel.schema_id)
                topics[channel.topic] = schema.name if schema else "?"
                counts[channel.topic] = 0
        # a topic of one channel whose every message its codec read is taken whole (the same rows, in the same
        # order, as message by message); the others message by message, in file order
        bulk = frozenset(cid for cid, reads in batch.items()
                         if per_topic[s.channels[cid].topic] == 1 and not any(map(is_, reads, repeat(None))))
        for cid in bulk:
            t, reads = s.channels[cid].topic, batch[cid]
            counts[t] += len(reads)
            if t == f"{namespace}/state":
                states.append(np.concatenate(reads) / SCALE["state"])
            elif t == f"{namespace}/reference":
                refs.append(np.concatenate(reads) / SCALE["reference"])
            elif t == f"{namespace}/surface_cmd":  # the codec's layout holds three positions
                surfaces.extend((ns, list(pos)) for ns, pos in reads)
        for channel, message, decoded, read in decoded_messages(s, codecs, batch, learnt, bulk):
            t = channel.topic
            counts[t] += 1
            if t == f"{namespace}/state":  # a block of plant steps (or, in older bags, one)
                states.append(read / SCALE["state"] if read is not None else _in_core_units("state", decoded, path))
            elif t == f"{namespace}/reference":
                refs.append(read / SCALE["reference"] if read is not None
                            else _in_core_units("reference", decoded, path))
            elif t == f"{namespace}/surface_cmd":
                if read is not None:
                    ns, pos = read[0], list(read[1])
                else:
                    ns = decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec
                    pos = [float(v) for v in decoded.position]
                if len(pos) != 3:  # a non-finite command is recorded evidence of a fault (the plant ended on it)
                    raise BagError(f"{path}: CORRUPT: a surface_cmd of {len(pos)} values (3 expected)")
                surfaces.append((ns, pos))
            elif t == f"{namespace}/run_status":
                st = json.loads(decoded.data)
                if not isinstance(st, dict):
                    raise BagError(f"{path}: CORRUPT: a run_status that is not a JSON object")
                status.append(st)
    if not states:
        if RUN_RECORD in meta:  # ours, but the run ended before its first step (or the prefix holds none)
            end = meta.get(END_RECORD, {})
            raise BagError(f"{path}: EMPTY: no plant step was recorded ({s.kind}; run "
                           f"{end.get('end_state', 'not ended')}: {end.get('reason', s.detail)})", "EMPTY")
        raise BagError(f"{path}: no {namespace}/state messages (kind {s.kind}: {s.detail})", "FOREIGN")
    widths = {b.shape[1] for b in states}
    if len(widths) != 1 or min(widths) < 15:
        raise BagError(f"{path}: CORRUPT: state rows of the wrong width {sorted(widths)}")
    S = np.concatenate(states)
    S = S[np.argsort(S[:, 1], kind="stable")]  # by plant step; rows of one step keep their file order
    if not np.all(np.isfinite(S[:, :15])):
        bad = int(np.argmax(~np.all(np.isfinite(S[:, :15]), axis=1)))
        raise BagError(f"{path}: CORRUPT: a non-finite state value in row {bad} (step {S[bad, 1]!r})")
    if np.any(np.diff(S[:, 1]) <= 0):
        raise BagError(f"{path}: CORRUPT: plant steps repeated or out of order in the state blocks")
    ref_widths = {b.shape[1] for b in refs}
    if len(ref_widths) > 1 or min(ref_widths, default=5) < 5:
        raise BagError(f"{path}: CORRUPT: reference rows of the wrong width {sorted(ref_widths)}")
    Rall = np.concatenate(refs) if refs else np.zeros((0, 5))
    if not np.all(np.isfinite(Rall[:, 1])):
        raise BagError(f"{path}: CORRUPT: a reference row whose step is not a finite number")
    R = {int(k): i for i, k in enumerate(Rall[:, 1].tolist())}  # step -> its row (the last in the file)
    dt_ns, resolved, (bounds, engine, trim_and_limits, sensors) = _manifest(s)
    # each row is the sample of plant step k at t = k dt: a row whose time and step disagree is not a recording
    if np.any(S[:, 1] != np.round(S[:, 1])) or np.any(np.abs(S[:, 0] - S[:, 1] * (dt_ns * 1e-9)) > 1e-6):
        raise BagError(f"{path}: CORRUPT: state rows whose time is not their step index times dt = {dt_ns} ns")
    delay = int(resolved["rates"]["command_delay_steps"])
    if s.kind == "TRUNCATED":
        # a prefix ends where its evidence ends: beyond the last command or reference row that made it to the
        # file, a step's deflection or reference is unknown (not "held"), so those steps are left out
        last_cmd = max((t for t, _ in surfaces), default=-1) // dt_ns
        last_cmd = last_cmd + delay if last_cmd >= 0 else last_cmd
        last_ref = max(R, default=-1)
        S = S[S[:, 1] <= min(last_cmd, last_ref)]
        if len(S) == 0:
            raise BagError(f"{path}: TRUNCATED before the first command: nothing usable ({s.detail})", "CORRUPT")
    ks = S[:, 1].astype(int)
    at = np.array([R.get(k, -1) for k in ks.tolist()], dtype=np.int64)  # each step's reference row, or -1
    X1r, vcg = np.full((len(ks), 3), np.nan), np.full((len(ks), 3), np.nan)
    X1r[at >= 0] = Rall[at[at >= 0], 2:5]
    if Rall.shape[1] >= 17:
        vcg[at >= 0] = Rall[at[at >= 0], 14:17]
    # deflections held, as the plant applies them (the schedule's delay line)
    surfaces.sort()
    d = commands_in_force(delay, np.array([t for t, _ in surfaces], dtype=np.int64),
                          np.array([v for _, v in surfaces], dtype=float).reshape(len(surfaces), 3), ks, dt_ns)
    end = status[-1] if status else {"state": "UNKNOWN", "reason": "no run_status message"}
    end_state, reason = str(end.get("state")), str(end.get("reason", ""))
    rec_end = meta.get(END_RECORD, {})
    if rec_end.get("end_state") and (end_state not in ("COMPLETED", "ABORTED") or rec_end["end_state"] != end_state):
        # the recorder's verdict at close: it also knows a plant that never sent its end, or missing messages
        end_state, reason = str(rec_end["end_state"]), str(rec_end.get("reason", ""))
    if s.kind == "TRUNCATED":
        end_state, reason = "TRUNCATED", f"{s.detail}; last run status: {end_state} {reason}".strip()
    series = {"t_s": S[:, 0], "x": S[:, 2:15], "X1r_ft": X1r, "delta_rad": d, "V_chi_gamma_r": vcg}
    if sensors is not None:  # the navigation solution's error at each recorded step (regenerated from its seed)
        series["position_error_ft"] = sensors.errors[np.minimum(ks, sensors.errors.shape[0] - 1), 0:3]
    with mcap_errors(path):
        loop_stats = json.loads(meta.get(LOOP_STATS_RECORD, {}).get("json", "{}"))
    if not isinstance(loop_stats, dict):
        raise BagError(f"{path}: CORRUPT: the loop statistics record is not a JSON object")
    return BagContents(path, meta, topics, counts, series, end_state, reason, loop_stats, s.kind, s.detail, bounds,
                       engine, trim_and_limits, resolved)


def _manifest(s: Scan) -> tuple[int, dict[str, Any], tuple]:
    """(plant period [ns], resolved scenario, (surface limits, engine constants, surfaces, the sensors or None))
    from the run manifest alone: the scenario is validated as a scenario file would be, the parameter table is the
    one recorded (``params_json``), and no other file is opened (a recorded ``params.file`` is provenance, never
    read). BagError
    (CORRUPT) on anything amiss."""
    from f18_sil.core import scenario as sc
    from f18_sil.core.closed_loop import command_bounds, engine_limits, sensor_model, surfaces_of
    from f18_sim.core.params import from_mapping

    run = s.metadata.get(RUN_RECORD, {})
    raw_dt = run.get("dt_ns", "")
    if not re.fullmatch(r"[0-9]{1,9}", raw_dt) or not 10_000 <= int(raw_dt) <= 1_000_000:
        raise BagError(f"{s.path}: CORRUPT: run manifest dt_ns = {raw_dt[:40]!r}; allowed: an integer in [10000, "
                       "1000000] ns (plant rates 1-100 kHz)")
    dt_ns = int(raw_dt)
    try:
        doc = sc.parse_yaml(run.get("scenario_yaml", ""), "the run manifest's scenario")
        if not isinstance(doc, dict) or not doc:
            raise sc.ScenarioError("the run manifest's scenario is not a mapping")
        resolved = sc.resolve(doc)
        if dt_ns != round(1e9 / float(resolved["rates"]["plant_hz"])):
            raise sc.ScenarioError(f"dt_ns = {dt_ns} disagrees with rates.plant_hz = {resolved['rates']['plant_hz']}")
        table = json.loads(run.get("params_json", ""))
        if not isinstance(table, dict):
            raise sc.ScenarioError("params_json is not a mapping")
        truth = from_mapping(table)
        cfg = sc.build(doc, truth=truth).config
        bounds = (command_bounds(cfg), engine_limits(cfg), surfaces_of(cfg),
                  sensor_model(cfg, "reference") if cfg.sensors.on else None)
    except (F18SilError, ValueError, TypeError, RecursionError) as exc:
        raise BagError(f"{s.path}: CORRUPT: the run manifest does not describe a run: {str(exc)[:300]}") from None
    return dt_ns, resolved, bounds


def bag_metrics(contents: BagContents) -> dict[str, Any]:
    """The same metrics as ``f18-sil simulate`` (metrics.json keys), from a bag alone."""
    s = contents.series
    x = s["x"]
    m = compute_metrics(s["t_s"], x[:, 0:3], s["X1r_ft"], x[:, 12], s["delta_rad"], x[:, 8],
                        diverged=contents.end_state != "COMPLETED", command_bounds=contents.command_bounds,
                        thrust_limits_lbf=thrust_limits(x, contents.engine), surfaces=contents.surfaces,
                        position_error_ft=s.get("position_error_ft"))
    return m
