"""A strict MCAP reader for untrusted files: every byte of a complete file is covered by a checked CRC.

One pass, record by record, never reading a record that does not fit the file or a size cap:

* the data section: the magic, then records whose opcodes a data section may hold (a header first); each chunk
  decompressed to at most its declared size and checked against its CRC, the records inside it bounded and of the
  three kinds a chunk may hold, each message on a declared channel and inside the chunk's time range; the data end
  record's CRC over every byte before it;
* the summary section: only summary records, its CRC in the footer (over the summary and the footer's own fields),
  the footer's offsets pointing where the summary and its offsets really start;
* the end magic, and nothing after it.

The first record that breaks a rule stops the reading (so the time spent is proportional to the valid content):
a file that ends inside a record or its end magic is ``truncated``, anything else that is wrong is ``corrupt``.
The result keeps every intact message, channel, schema and metadata record read before that point.
"""

from __future__ import annotations

import io
import os
import stat
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap import records as R
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode

MAGIC = b"\x89MCAP0\r\n"
RECORD_SIZE_LIMIT = 64 * 2**20  # the recorder writes 64 KiB chunks; nothing of ours comes near this
CHUNK_SIZE_LIMIT = 64 * 2**20  # uncompressed
FILE_SIZE_LIMIT = 4 * 2**30
COMPRESSIONS = ("", "zstd", "lz4")

_HEAD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time; the data fills the rest
_DATA_OPS = {Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.CHUNK, Opcode.MESSAGE_INDEX, Opcode.METADATA,
             Opcode.ATTACHMENT, Opcode.DATA_END}
_SUMMARY_OPS = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS, Opcode.CHUNK_INDEX, Opcode.ATTACHMENT_INDEX,
                Opcode.METADATA_INDEX, Opcode.SUMMARY_OFFSET}
_CHUNK_OPS = {Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE}
_MESSAGE_OP = int(Opcode.MESSAGE)
_READERS: dict[int, Any] = {
    Opcode.HEADER: R.Header.read, Opcode.SCHEMA: R.Schema.read, Opcode.CHANNEL: R.Channel.read,
    Opcode.CHUNK: R.Chunk.read, Opcode.MESSAGE_INDEX: R.MessageIndex.read, Opcode.METADATA: R.Metadata.read,
    Opcode.ATTACHMENT: R.Attachment.read, Opcode.DATA_END: R.DataEnd.read, Opcode.STATISTICS: R.Statistics.read,
    Opcode.CHUNK_INDEX: R.ChunkIndex.read, Opcode.ATTACHMENT_INDEX: R.AttachmentIndex.read,
    Opcode.METADATA_INDEX: R.MetadataIndex.read, Opcode.SUMMARY_OFFSET: R.SummaryOffset.read,
    Opcode.FOOTER: R.Footer.read,
}


class Message:
    """A message record: the fields of mcap's ``records.Message``, in a slotted class (a bag has a hundred thousand)."""

    __slots__ = ("channel_id", "sequence", "log_time", "publish_time", "data")

    def __init__(self, channel_id: int, sequence: int, log_time: int, publish_time: int, data: bytes) -> None:
        self.channel_id, self.sequence, self.log_time, self.publish_time, self.data = (channel_id, sequence, log_time,
                                                                                        publish_time, data)


class Stop(Exception):
    """The reading stops here. ``kind``: 'truncated' (the file ends early) or 'corrupt'."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass
class McapScan:
    """What a strict read found. ``stop`` is None for a file valid to its end magic."""

    size: int
    stop: Stop | None = None
    bytes_valid: int = 0  # the offset up to which every record was valid
    header: Any = None
    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    messages: list[Any] = field(default_factory=list)
    data_crc: int = 0  # as stored in the data end record (0: the writer computed none)
    summary_crc: int = 0  # as stored in the footer (0: none)
    summary_channels: dict[int, Any] = field(default_factory=dict)
    statistics: Any = None
    footer: Any = None

    @property
    def complete(self) -> bool:
        return self.stop is None and self.footer is not None


_INDEX_HEAD = struct.Struct("<HI")  # a message index: channel id, the byte length of its (log time, offset) pairs


def _parse(op: int, body: bytes, where: str) -> Any:
    if op == Opcode.MESSAGE_INDEX:  # one per channel and chunk: its pairs are not used, only checked to fill it
        if len(body) < _INDEX_HEAD.size:
            raise Stop("corrupt", f"{where}: a MESSAGE_INDEX record that does not parse (error: {len(body)} "
                                  "bytes, fewer than its header's 6)")
        channel_id, n = _INDEX_HEAD.unpack_from(body)
        take = _INDEX_HEAD.size + 16 * -(-n // 16)  # as mcap's reader: whole pairs until n bytes are read
        if take != len(body):
            raise Stop("corrupt", f"{where}: a MESSAGE_INDEX record of {len(body)} bytes whose fields take {take}")
        return channel_id
    stream = ReadDataStream(io.BytesIO(body))
    try:
        rec = R.Message.read(stream, len(body)) if op == Opcode.MESSAGE else _READERS[op](stream)
    except Exception as exc:  # noqa: BLE001 - any failure to parse a record's fields is damage
        raise Stop("corrupt", f"{where}: a {Opcode(op).name} record that does not parse ({type(exc).__name__}: "
                              f"{str(exc)[:120]})") from None
    if stream.count != len(body):  # a record's fields fill it exactly: anything left over is damage
        raise Stop("corrupt", f"{where}: a {Opcode(op).name} record of {len(body)} bytes whose fields take "
                              f"{stream.count}")
    return rec


def _decompress(chunk: Any, where: str) -> bytes:
    n = chunk.uncompressed_size
    if n > CHUNK_SIZE_LIMIT:
        raise Stop("corrupt", f"{where}: a chunk of {n} bytes uncompressed, above the limit {CHUNK_SIZE_LIMIT}")
    if chunk.compression not in COMPRESSIONS:
        raise Stop("corrupt", f"{where}: a chunk compressed with {chunk.compression[:40]!r}; allowed: "
                              f"{list(COMPRESSIONS)}")
    try:
        if chunk.compression == "zstd":
            import zstandard

            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=n)
        elif chunk.compression == "lz4":
            import lz4.frame

            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=n)
        else:
            data = chunk.data
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise their own error types on damaged frames
        raise Stop("corrupt", f"{where}: a chunk that does not decompress ({type(exc).__name__})") from None
    if len(data) != n:
        raise Stop("corrupt", f"{where}: a chunk of {len(data)} bytes where {n} are declared")
    crc = zlib.crc32(data)
    if crc != chunk.uncompressed_crc:
        raise Stop("corrupt", f"{where}: chunk CRC mismatch (stored {chunk.uncompressed_crc:#010x}, computed "
                              f"{crc:#010x})")
    return bytes(data)


def _chunk_records(out: McapScan, chunk: Any, offset: int) -> None:
    where = f"chunk at byte {offset}"
    data = _decompress(chunk, where)
    pos, n = 0, len(data)
    messages: list[Message] = []
    others: list[Any] = []  # schemas and channels, in their order
    head, message_head, append = _HEAD.unpack_from, _MESSAGE.unpack_from, messages.append
    fixed, least, message_op = 9 + _MESSAGE.size, _MESSAGE.size, _MESSAGE_OP
    while pos < n:
        if n - pos < 9:
            raise Stop("corrupt", f"{where}: {n - pos} stray bytes at its end")
        op, length = head(data, pos)
        if length > n - pos - 9:
            raise Stop("corrupt", f"{where}: a record of {length} bytes that does not fit the chunk")
        if op == message_op:  # the bulk of a bag: its fixed fields read directly, not through a stream
            if length < least:
                raise Stop("corrupt", f"{where}, record at {pos}: a message of {length} bytes")
            append(Message(*message_head(data, pos + 9), data[pos + fixed:pos + 9 + length]))
        elif op not in _CHUNK_OPS:
            raise Stop("corrupt", f"{where}: opcode {op:#04x} inside a chunk (allowed: schema, channel, message)")
        else:
            others.append(_parse(op, data[pos + 9:pos + 9 + length], f"{where}, record at {pos}"))
        pos += 9 + length
    # apply only once the whole chunk is valid: a damaged chunk contributes nothing
    known = out.channels.keys() | {r.id for r in others if isinstance(r, R.Channel)}  # before or after its messages
    lo, hi = chunk.message_start_time, chunk.message_end_time
    for rec in messages:
        if rec.channel_id not in known:
            raise Stop("corrupt", f"{where}: a message on channel {rec.channel_id}, which was never declared")
        if not lo <= rec.log_time <= hi:
            raise Stop("corrupt", f"{where}: a message at {rec.log_time} ns outside the chunk's range")
    for rec in others:
        if isinstance(rec, R.Schema):
            out.schemas[rec.id] = rec
        else:
            out.channels[rec.id] = rec
    out.messages.extend(messages)


def _read_exact(f: Any, n: int) -> bytes:
    b = f.read(n)
    return b if b is not None else b""


def check_regular(st: os.stat_result, max_bytes: int = FILE_SIZE_LIMIT) -> None:
    """ValueError with a message unless ``st`` is a regular file's of at most ``max_bytes``."""
    if not stat.S_ISREG(st.st_mode):
        raise ValueError("not a regular file")
    if st.st_size > max_bytes:
        raise ValueError(f"{st.st_size} bytes, above the {max_bytes} byte limit of a bag")


def open_regular(path: Path, max_bytes: int = FILE_SIZE_LIMIT) -> tuple[Any, int]:
    """(a binary file object, its size) for a regular file of at most ``max_bytes``; OSError or ValueError with a
    message otherwise. Opened without blocking, so a FIFO or a device never hangs the reader."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    try:
        st = os.fstat(fd)
        check_regular(st, max_bytes)
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb", buffering=1 << 20), st.st_size
    except BaseException:
        os.close(fd)
        raise


def read_strict(f: Any, size: int) -> McapScan:
    """Read an opened MCAP file strictly (see the module text). Never raises on content."""
    reader = StrictReader()
    reader.read(f, size, final=True)
    return reader.out


class _Wait(Exception):
    """Following a file still being written: the next record is not all there yet (the reading goes on from
    :attr:`StrictReader.pos`, the start of that record, at the next call)."""


class StrictReader:
    """:func:`read_strict` in steps, for a file that its writer only appends to (the recorder's bag while it
    runs): each :meth:`read` with ``final=False`` takes every record that lies whole within ``size`` and stops
    before the first that does not, to go on from there at the next call; the call with ``final=True`` reads to
    the end under the rules of :func:`read_strict`, whose result it then is, the same as one reading of the whole
    file (the same checks on the same bytes, every CRC among them, in the same order)."""

    def __init__(self) -> None:
        self.out = McapScan(0)
        self.pos = 0  # where the next record starts (0: before the magic)
        self.done = False  # the footer and end magic read, or a stop
        self._data_crc = 0
        self._in_summary = False
        self._summary_start = self._summary_offsets_start = self._summary_crc = 0

    def read(self, f: Any, size: int, final: bool) -> bool:
        """Read on from :attr:`pos` (``f`` positioned there) within ``size`` bytes; True once done."""
        out = self.out
        out.size = size
        if self.done:
            return True
        try:
            if self.pos == 0:
                if not final and size < len(MAGIC):
                    raise _Wait
                head = _read_exact(f, len(MAGIC))
                if head != MAGIC:
                    if not final and len(head) < len(MAGIC):
                        raise _Wait
                    out.stop = Stop("foreign", "not an MCAP file (no MCAP magic at the start)")
                    self.done = True
                    return True
                self.pos = len(MAGIC)
                self._data_crc = zlib.crc32(head)
            while True:
                self._record(f, size, final)
                if self.done:
                    return True
        except _Wait:
            f.seek(self.pos)
            return False
        except Stop as stop:
            out.stop = stop
        except (OSError, MemoryError) as exc:
            out.stop = Stop("corrupt", f"reading failed at byte {self.pos}: {type(exc).__name__}: {exc}")
        self.done = True
        return True

    def _record(self, f: Any, size: int, final: bool) -> None:
        """One record at :attr:`pos`: checked and applied, or _Wait (not final, not all there), or Stop."""
        out, pos, in_summary = self.out, self.pos, self._in_summary
        out.bytes_valid = pos
        if not final and size - pos < 9:
            raise _Wait
        hdr = _read_exact(f, 9)
        if len(hdr) < 9:
            if not final:
                raise _Wait
            where = "after the last record" if not hdr else "inside a record header"
            raise Stop("truncated", f"the file ends {where} at byte {pos + len(hdr)}, before its "
                                    f"{'footer' if in_summary else 'data end record'}")
        op, length = _HEAD.unpack(hdr)
        where = f"record at byte {pos}"
        allowed = _SUMMARY_OPS | {Opcode.FOOTER} if in_summary else _DATA_OPS
        if op not in allowed:
            raise Stop("corrupt", f"{where}: opcode {op:#04x} where the "
                                  f"{'summary' if in_summary else 'data section'} cannot hold it")
        if length > RECORD_SIZE_LIMIT:
            raise Stop("corrupt", f"{where}: a record of {length} bytes, above the limit {RECORD_SIZE_LIMIT}")
        if not final and (length > size - pos - 9 or op == Opcode.FOOTER):  # the footer and end magic: at the end
            raise _Wait
        if length > size - pos - 9:
            raise Stop("truncated", f"{where}: a record of {length} bytes, but the file ends at byte {size}")
        body = _read_exact(f, length)
        if len(body) != length:
            if not final:
                raise _Wait
            raise Stop("truncated", f"{where}: the file ends inside the record")
        if (op == Opcode.HEADER) != (pos == len(MAGIC)):
            raise Stop("corrupt", f"{where}: the header must be the first record, and only that")
        rec = _parse(op, body, where)
        if not in_summary:
            if op == Opcode.DATA_END:
                out.data_crc = rec.data_section_crc
                if rec.data_section_crc and rec.data_section_crc != self._data_crc:
                    raise Stop("corrupt", f"{where}: data-section CRC mismatch (stored "
                                          f"{rec.data_section_crc:#010x}, computed {self._data_crc:#010x})")
                self._in_summary = True
                self._summary_start = pos + 9 + length
            else:
                self._data_crc = zlib.crc32(body, zlib.crc32(hdr, self._data_crc))
                if op == Opcode.HEADER:
                    out.header = rec
                elif op == Opcode.CHUNK:
                    _chunk_records(out, rec, pos)
                elif op == Opcode.SCHEMA:
                    out.schemas[rec.id] = rec
                elif op == Opcode.CHANNEL:
                    out.channels[rec.id] = rec
                elif op == Opcode.METADATA:
                    out.metadata[rec.name] = dict(rec.metadata)
        elif op == Opcode.FOOTER:
            has_summary = pos > self._summary_start
            want_start = self._summary_start if has_summary else 0
            if rec.summary_start != want_start or (rec.summary_offset_start
                                                   not in (self._summary_offsets_start, 0)):
                raise Stop("corrupt", f"{where}: the footer's offsets ({rec.summary_start}, "
                                      f"{rec.summary_offset_start}) do not point at the summary")
            crc = zlib.crc32(hdr + body[:16], self._summary_crc)
            out.summary_crc = rec.summary_crc
            if rec.summary_crc and rec.summary_crc != crc:
                raise Stop("corrupt", f"{where}: summary CRC mismatch (stored {rec.summary_crc:#010x}, "
                                      f"computed {crc:#010x})")
            end = _read_exact(f, len(MAGIC))
            if end != MAGIC:
                if len(end) < len(MAGIC) and MAGIC.startswith(end):
                    raise Stop("truncated", f"the file ends inside its end magic ({len(end)} of 8 bytes)")
                raise Stop("corrupt", "no MCAP magic after the footer")
            if _read_exact(f, 1):
                raise Stop("corrupt", f"{size - pos - 9 - length - len(MAGIC)} bytes after the end magic")
            out.footer = rec
            out.bytes_valid = size
            self.done = True
            return
        else:
            self._summary_crc = zlib.crc32(body, zlib.crc32(hdr, self._summary_crc))
            if op == Opcode.SUMMARY_OFFSET and not self._summary_offsets_start:
                self._summary_offsets_start = pos
            if op == Opcode.CHANNEL:
                out.summary_channels[rec.id] = rec
            elif op == Opcode.STATISTICS:
                out.statistics = rec
        self.pos = pos + 9 + length
