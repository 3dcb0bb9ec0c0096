"""An MCAP writer whose message path costs about a microsecond: the recorder's writer.

``mcap.writer.Writer`` builds a ``Message`` record object per message and writes it field by field through a
``BytesIO`` (measured here: 7 us per ``add_message``, the larger part of the recorder's cost per message). This
writer produces the same file, byte for byte, with the same calls (``start``, ``register_schema``,
``register_channel``, ``add_message``, ``add_metadata``, ``finish``) for the configuration the recorder uses:
chunked, every index, the summary with repeated schemas and channels, statistics and summary offsets, chunk,
data-section and summary CRCs (``mcap.writer.Writer(enable_crcs=True, enable_data_crcs=True)``). Only the message
path is its own:

* the open chunk is one ``bytearray``; a message record is its 31-byte head (one ``struct`` call) and the data;
* each channel's message index is a flat list (log time, offset, ...), packed with one ``struct`` call at the end of
  the chunk;
* the file's statistics are derived at the end: counts per channel as they come, the time range from the chunks.

Every other record (header, schema, channel, metadata, chunk index, statistics, summary offsets, footer, data end) is
written by mcap's own record classes. tests/unit/test_mcap_writer.py holds the output byte-identical to
``mcap.writer.Writer`` (hypothesis: random message sequences, chunk sizes and compressions) and reads it back
with mcap's reader (CRCs checked) and rosbags.
"""

from __future__ import annotations

import struct
import zlib
from typing import IO, Any

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex, Schema, Statistics,
                          SummaryOffset, Channel)
from mcap.writer import MCAP0_MAGIC

COMPRESSIONS = ("none", "zstd", "lz4")
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<BQQQQI")  # opcode, record length, start, end, uncompressed size, uncompressed crc


class FastMcapWriter:
    """The recorder's MCAP writer (see the module docstring). ``compression``: one of :data:`COMPRESSIONS`."""

    def __init__(self, stream: IO[bytes], chunk_size: int = 1024 * 1024, compression: str = "none") -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression = {compression!r} is out of range; allowed: one of {list(COMPRESSIONS)}")
        self._compress: Any = None
        if compression == "zstd":
            import zstandard

            self._compress = zstandard.compress
        elif compression == "lz4":
            import lz4.frame

            self._compress = lz4.frame.compress
        self._compression = "" if compression == "none" else compression
        self._stream = stream
        self._chunk_size = chunk_size
        self._records = RecordBuilder()  # records outside chunks, as mcap's Writer keeps them
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._channel_counts: dict[int, int] = {}  # the file's message count and time range come from the chunks
        self._metadata_count = 0
        self._data_crc = 0  # CRC-32 of every byte from the magic to the data end record (a reader checks it)
        self._new_chunk()

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}  # channel id -> [log time, offset, log time, offset, ...]
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0

    def _put(self, data: bytes) -> None:
        self._data_crc = zlib.crc32(data, self._data_crc)
        self._stream.write(data)

    def _flush(self) -> None:
        self._put(self._records.end())

    # -- the records mcap's Writer writes the same way ------------------------------------------------------------
    def start(self, profile: str = "", library: str = "") -> None:
        self._put(MCAP0_MAGIC)
        Header(profile, library).write(self._records)
        self._flush()

    def _into_chunk(self, record: Any) -> None:
        rb = RecordBuilder()
        record.write(rb)
        self._chunk += rb.end()
        self._maybe_finish_chunk()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        self._schemas[sid] = Schema(id=sid, data=data, encoding=encoding, name=name)
        self._into_chunk(self._schemas[sid])
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        cid = len(self._channels) + 1
        self._channels[cid] = Channel(id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                                      metadata=dict(metadata or {}))
        self._into_chunk(self._channels[cid])
        return cid

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._flush()
        offset = self._stream.tell()
        self._metadata_count += 1
        Metadata(name=name, metadata=data).write(self._records)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._records.count, name=name))
        self._flush()

    # -- the message path -----------------------------------------------------------------------------------------
    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        counts = self._channel_counts
        counts[channel_id] = counts.get(channel_id, 0) + 1
        if self._chunk_messages:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
        else:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        chunk = self._chunk
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index.append(log_time)
        index.append(len(chunk))
        self._chunk_messages += 1
        chunk += _MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time)
        chunk += data
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def _maybe_finish_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        if not self._chunk_messages:
            return
        raw = bytes(self._chunk)
        data = self._compress(raw) if self._compress else raw
        comp = self._compression.encode()
        self._flush()
        start = self._stream.tell()
        length = 8 + 8 + 8 + 4 + 4 + len(comp) + 8 + len(data)
        self._put(_CHUNK_HEAD.pack(Opcode.CHUNK, length, self._chunk_start, self._chunk_end, len(raw),
                                   zlib.crc32(raw)))
        self._put(struct.pack("<I", len(comp)) + comp + struct.pack("<Q", len(data)))
        self._put(data)
        index_start = start + 9 + length
        offsets: dict[int, int] = {}
        parts = []
        pos = 0
        for cid, flat in self._index.items():
            offsets[cid] = index_start + pos
            n = len(flat)
            parts.append(struct.pack(f"<BQHI{n}Q", Opcode.MESSAGE_INDEX, 6 + 8 * n, cid, 8 * n, *flat))
            pos += 15 + 8 * n
        self._put(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=start,
            chunk_length=9 + length, message_index_offsets=offsets, message_index_length=pos,
            compression=self._compression, compressed_size=len(data), uncompressed_size=len(raw)))
        self._new_chunk()

    # -- the end ----------------------------------------------------------------------------------------------------
    def finish(self) -> None:
        """The last chunk, the data end, the summary and the footer (the stream is left open, as mcap does)."""
        self._finish_chunk()
        DataEnd(self._data_crc).write(self._records)
        self._flush()
        summary_start = self._stream.tell()
        sb = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records: Any) -> None:
            g = sb.count
            for r in records:
                r.write(sb)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + g,
                                         group_length=sb.count - g))

        # every message is in a chunk: the file's time range is the chunks' (mcap's Writer tracks it per message)
        chunks = self._chunk_indexes
        stats = Statistics(attachment_count=0, channel_count=len(self._channels),
                           channel_message_counts=dict(self._channel_counts), chunk_count=len(chunks),
                           message_count=sum(self._channel_counts.values()), metadata_count=self._metadata_count,
                           message_start_time=min((c.message_start_time for c in chunks), default=0),
                           message_end_time=max((c.message_end_time for c in chunks), default=0),
                           schema_count=len(self._schemas))
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + sb.count
        for o in offsets:
            o.write(sb)
        summary = sb.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start),
                         zlib.crc32(summary))
        self._stream.write(summary)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(
            self._records)
        self._flush()
        self._stream.write(MCAP0_MAGIC)
