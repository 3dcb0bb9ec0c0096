"""Bags as rosbag2 writes them: ``bags/<run-id>/<run-id>_0.mcap`` (profile ros2, schema encoding ros2msg, message
encoding cdr) plus ``metadata.yaml``; and reading them back into time histories and metrics. No rclpy here: a bag
is read with the ``mcap`` and ``mcap-ros2-support`` packages alone.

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
import json
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from f18_sil.core.errors import F18SilError
from f18_sil.core.metrics import compute_metrics

BUILTIN = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
           "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


class BagError(F18SilError, ValueError):
    """A file that is not a readable f18-sil bag. ``kind``: CORRUPT, FOREIGN, or EMPTY (an f18-sil bag of a run
    that ended before its first step)."""

    def __init__(self, message: str, kind: str = "CORRUPT") -> None:
        super().__init__(message)
        self.kind = kind


MCAP_MAGIC = b"\x89MCAP0\r\n"
RECORD_SIZE_LIMIT = 64 * 2**20  # the recorder writes 64 KiB chunks; nothing of ours comes near this
MAX_BAG_BYTES = 4 * 2**30
BAG_KINDS = ("COMPLETE", "TRUNCATED", "CORRUPT", "FOREIGN")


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


def scan(bag: str | Path, namespace: str = "/f18") -> Scan:
    """Stream the bag once and classify it (see the module text). Raises BagError only (missing file)."""
    import struct
    import zlib

    from mcap import records as R
    from mcap.exceptions import EndOfFile, McapError
    from mcap.stream_reader import StreamReader, breakup_chunk

    path = find_mcap(bag)
    size = path.stat().st_size
    if size > MAX_BAG_BYTES:
        raise BagError(f"{path}: {size} bytes is above the {MAX_BAG_BYTES} byte limit of a bag", "FOREIGN")
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    out = Scan(path, "FOREIGN", "", {}, {}, {}, [], 0, size)
    if head != MCAP_MAGIC:
        out.detail = "not an MCAP file (no MCAP magic at the start)"
        return out
    footer = False
    problem = None
    with open(path, "rb") as f:
        try:
            reader = StreamReader(f, validate_crcs=True, record_size_limit=RECORD_SIZE_LIMIT, emit_chunks=True)
            for rec in reader.records:
                if isinstance(rec, R.Chunk):  # messages live in chunks, each with its CRC checked here
                    for m in breakup_chunk(rec, validate_crc=True):
                        if isinstance(m, R.Message):
                            if m.channel_id not in out.channels:
                                raise ValueError(f"a message on channel {m.channel_id}, which was never declared")
                            out.messages.append(m)
                        elif isinstance(m, R.Channel):
                            out.channels[m.id] = m
                        elif isinstance(m, R.Schema):
                            out.schemas[m.id] = m
                elif isinstance(rec, R.Message):
                    # the recorder writes every message into a CRC-checked chunk: one outside is damage (e.g. a
                    # flipped opcode turning a message index into a "message")
                    raise ValueError("a message record outside any chunk")
                elif isinstance(rec, R.Channel):
                    out.channels[rec.id] = rec
                elif isinstance(rec, R.Schema):
                    out.schemas[rec.id] = rec
                elif isinstance(rec, R.Metadata):
                    out.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, R.Footer):
                    footer = True
            out.bytes_read = f.tell()
        except EndOfFile:
            out.bytes_read = f.tell()
        except (McapError, ValueError, struct.error, zlib.error, UnicodeDecodeError, KeyError, IndexError,
                OverflowError, MemoryError, TypeError, EOFError, RuntimeError) as exc:
            # CRCValidationError is a ValueError; zstd/lz4 errors are ValueError/RuntimeError subclasses
            out.bytes_read = f.tell()
            if not (isinstance(exc, (struct.error, EOFError)) and out.bytes_read >= size):
                problem = ("CORRUPT", f"{type(exc).__name__}: {exc}"[:300])
            # else: the file ends inside a record header: truncated, not corrupt
    is_ours = "f18_sil.run" in out.metadata and any(c.topic == f"{namespace}/state" for c in out.channels.values())
    n = len(out.messages)
    t_last = max((m.log_time for m in out.messages), default=0) / 1e9
    if problem is not None:
        out.kind, out.detail = problem[0], f"{problem[1]} (after {n} intact messages, up to t = {t_last:.3f} s)"
    elif not is_ours:
        out.kind = "FOREIGN"
        out.detail = "MCAP, but not an f18-sil bag (no f18_sil.run manifest or no state topic)"
    elif not footer or "f18_sil.end" not in out.metadata:
        out.kind = "TRUNCATED"
        out.detail = (f"ends early at byte {out.bytes_read} of {size}: {n} intact messages, up to t = {t_last:.3f} s "
                      f"({'no footer' if not footer else 'no end record'})")
    else:
        out.kind, out.detail = "COMPLETE", f"{n} messages, up to t = {t_last:.3f} s"
    return out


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


def qos_yaml(reliability: str, durability: str, depth: int, history: str = "keep_last") -> str:
    """``offered_qos_profiles`` as rosbag2 (Jazzy) writes it in metadata and channel metadata."""
    inf = {"sec": 2147483647, "nsec": 4294967295}
    prof = [{"history": history, "depth": depth, "reliability": reliability, "durability": durability,
             "deadline": inf, "lifespan": inf, "liveliness": "automatic", "liveliness_lease_duration": inf,
             "avoid_ros_namespace_conventions": False}]
    return yaml.dump(prof, Dumper=_PlainDumper, sort_keys=False)


def write_metadata_yaml(bag_dir: Path, mcap_name: str, topics: list[dict[str, Any]], start_ns: int, end_ns: int,
                        custom: dict[str, str]) -> None:
    """rosbag2's metadata.yaml (version 9, Jazzy), written at a clean close. ``topics``: name, type, qos, count."""
    total = sum(t["count"] for t in topics)
    info = {"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(end_ns - start_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t["name"], "type": t["type"], "serialization_format": "cdr",
                                "offered_qos_profiles": t["qos"], "type_description_hash": ""},
             "message_count": t["count"]} for t in topics],
        "compression_format": "", "compression_mode": "",
        "relative_file_paths": [mcap_name],
        "files": [{"path": mcap_name, "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
                   "duration": {"nanoseconds": int(end_ns - start_ns)}, "message_count": total}],
        "custom_data": custom, "ros_distro": "jazzy"}}
    tmp = bag_dir / "metadata.yaml.tmp"
    tmp.write_text(yaml.dump(info, Dumper=_PlainDumper, sort_keys=False))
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


@contextlib.contextmanager
def mcap_errors(path: Path) -> Iterator[None]:
    """Turn whatever the mcap reader raises on a damaged file (it raises many types; see issue 5) into one
    BagError naming the file."""
    try:
        yield
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise BagError(f"{path}: CORRUPT: unreadable content ({type(exc).__name__}: {str(exc)[:300]})") from exc


def find_mcap(bag: str | Path) -> Path:
    p = Path(bag)
    if p.is_dir():
        files = sorted(p.glob("*.mcap"))
        if not files:
            raise BagError(f"{p}: no .mcap file in this folder")
        return files[0]
    if not p.is_file():
        raise BagError(f"{p}: no such bag (a folder with an .mcap, or an .mcap file)")
    return p


def array_rows(decoded: Any) -> np.ndarray:
    """Rows of a labelled Float64MultiArray or a block (see f18_sil.ros.interfaces); a bad layout is a BagError."""
    d = np.asarray(decoded.data, dtype=float)
    dims = decoded.layout.dim
    m = int(dims[-1].size) if dims else d.size
    if m < 2 or d.size % m:
        raise BagError(f"a Float64MultiArray of {d.size} values does not divide into rows of {m}")
    return d.reshape(-1, m)


def checked_scan(bag: str | Path, namespace: str = "/f18") -> Scan:
    """:func:`scan`, with CORRUPT and FOREIGN turned into one BagError naming the file and the kind."""
    s = scan(bag, namespace)
    if s.kind in ("CORRUPT", "FOREIGN"):
        raise BagError(f"{s.path}: {s.kind}: {s.detail}", s.kind)
    return s


def decoded_messages(s: Scan) -> Iterator[tuple[Any, Any, Any]]:
    """(channel, message, decoded) for the intact messages of a scan, in file order; a payload that does not decode
    is a BagError (CORRUPT)."""
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    decoders: dict[int, Any] = {}
    for m in s.messages:
        ch = s.channels[m.channel_id]
        if m.channel_id not in decoders:
            schema = s.schemas.get(ch.schema_id)
            with mcap_errors(s.path):
                decoders[m.channel_id] = factory.decoder_for(ch.message_encoding, schema)
            if decoders[m.channel_id] is None:
                raise BagError(f"{s.path}: FOREIGN: no decoder for {ch.topic} ({ch.message_encoding})", "FOREIGN")
        with mcap_errors(s.path):
            decoded = decoders[m.channel_id](m.data)
        yield ch, m, decoded


def read_bag(bag: str | Path, namespace: str = "/f18") -> BagContents:
    """The time histories of a bag (COMPLETE, or the intact prefix of a TRUNCATED one); CORRUPT or FOREIGN is a
    BagError. The content is checked: every state finite, the plant steps unique."""
    s = checked_scan(bag, namespace)
    with mcap_errors(s.path):
        return _contents(s, namespace)


def _contents(s: Scan, namespace: str) -> BagContents:
    path = s.path
    states: list[list[float]] = []
    refs: list[list[float]] = []
    surfaces: list[tuple[int, list[float]]] = []
    status: list[dict[str, Any]] = []
    counts: dict[str, int] = {}
    topics: dict[str, str] = {}
    meta = s.metadata
    with mcap_errors(path):
        for channel, message, decoded in decoded_messages(s):
            schema = s.schemas.get(channel.schema_id)
            topics[channel.topic] = schema.name if schema else "?"
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            t = channel.topic
            if t == f"{namespace}/state":  # a block of plant steps (or, in older bags, one)
                states.extend(array_rows(decoded).tolist())
            elif t == f"{namespace}/reference":
                refs.extend(array_rows(decoded).tolist())
            elif t == f"{namespace}/surface_cmd":
                ns = decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec
                surfaces.append((ns, list(decoded.position)))
            elif t == f"{namespace}/run_status":
                status.append(json.loads(decoded.data))
    if not states:
        if "f18_sil.run" in meta:  # ours, but the run ended before its first step (or the prefix holds none)
            end = meta.get("f18_sil.end", {})
            raise BagError(f"{path}: EMPTY: no plant step was recorded ({s.kind}; run "
                           f"{end.get('end_state', 'not ended')}: {end.get('reason', s.detail)})", "EMPTY")
        raise BagError(f"{path}: no {namespace}/state messages (kind {s.kind}: {s.detail})", "FOREIGN")
    S = np.array(sorted(states, key=lambda r: r[1]))
    if S.ndim != 2 or S.shape[1] < 15:
        raise BagError(f"{path}: CORRUPT: state rows of the wrong width {S.shape}")
    if not np.all(np.isfinite(S[:, :15])):
        bad = int(np.argmax(~np.all(np.isfinite(S[:, :15]), axis=1)))
        raise BagError(f"{path}: CORRUPT: a non-finite state value in row {bad} (step {S[bad, 1]!r})")
    if np.any(np.diff(S[:, 1]) <= 0):
        raise BagError(f"{path}: CORRUPT: plant steps repeated or out of order in the state blocks")
    R = {int(r[1]): r for r in refs}
    run = meta.get("f18_sil.run", {})
    # the plant period: from the manifest, else from the first two state stamps
    dt_ns = int(run.get("dt_ns", "0"))
    if not dt_ns:
        if len(S) < 2:
            raise BagError(f"{path}: one state and no dt_ns in the run manifest: cannot tell the plant period")
        dt_ns = int(round((S[1, 0] - S[0, 0]) * 1e9))
    delay = _command_delay_steps(run.get("scenario_yaml", ""))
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
    X1r = np.array([R[k][2:5] if k in R else [np.nan] * 3 for k in ks])
    # deflections held, as the plant applies them: delta at step k is the latest surface_cmd stamped at or before
    # k - rates.command_delay_steps (trim before the first)
    surfaces.sort()
    d = np.zeros((len(ks), 3))
    j, cur = 0, np.zeros(3)
    for i, k in enumerate(ks):
        while j < len(surfaces) and surfaces[j][0] <= (k - delay) * dt_ns:
            cur = np.array(surfaces[j][1])
            j += 1
        d[i] = cur
    end = status[-1] if status else {"state": "UNKNOWN", "reason": "no run_status message"}
    end_state, reason = str(end.get("state")), str(end.get("reason", ""))
    rec_end = meta.get("f18_sil.end", {})
    if rec_end.get("end_state") and (end_state not in ("COMPLETED", "ABORTED") or rec_end["end_state"] != end_state):
        # the recorder's verdict at close: it also knows a plant that never sent its end, or missing messages
        end_state, reason = str(rec_end["end_state"]), str(rec_end.get("reason", ""))
    if s.kind == "TRUNCATED":
        end_state, reason = "TRUNCATED", f"{s.detail}; last run status: {end_state} {reason}".strip()
    series = {"t_s": S[:, 0], "x": S[:, 2:15], "X1r_ft": X1r, "delta_rad": d}
    with mcap_errors(path):
        loop_stats = json.loads(meta.get("f18_sil.loop_stats", {}).get("json", "{}"))
    return BagContents(path, meta, topics, counts, series, end_state, reason, loop_stats, s.kind, s.detail)


def _command_delay_steps(scenario_yaml: str) -> int:
    """rates.command_delay_steps of the run manifest's scenario (0 when absent: bags written before the key)."""
    import yaml

    try:
        doc = yaml.safe_load(scenario_yaml) if scenario_yaml else {}
        return int(((doc or {}).get("rates") or {}).get("command_delay_steps") or 0)
    except (yaml.YAMLError, AttributeError, TypeError, ValueError) as exc:
        raise BagError(f"the run manifest's scenario does not parse: {exc}", "CORRUPT") from exc


def bag_metrics(contents: BagContents) -> dict[str, Any]:
    """The same metrics as ``f18-sil simulate`` (metrics.json keys), from a bag alone."""
    s = contents.series
    x = s["x"]
    m = compute_metrics(s["t_s"], x[:, 0:3], s["X1r_ft"], x[:, 12], s["delta_rad"], x[:, 8],
                        diverged=contents.end_state != "COMPLETED", command_bounds=_command_bounds(contents))
    return m


def _command_bounds(contents: BagContents) -> tuple | None:
    """The surface limits the run applied, from the scenario in the bag's run manifest (None: none recorded)."""
    import yaml

    from f18_sil.core import scenario as sc
    from f18_sil.core.closed_loop import command_bounds

    text = contents.metadata.get("f18_sil.run", {}).get("scenario_yaml")
    if not text:
        return None
    try:
        return command_bounds(sc.build(yaml.safe_load(text)).config)
    except (sc.ScenarioError, yaml.YAMLError) as exc:
        raise BagError(f"{contents.path}: the run manifest's scenario does not build: {exc}") from exc
