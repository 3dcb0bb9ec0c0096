"""``timeseries.npz`` written on every core: the same file ``np.load`` reads as one of ``np.savez_compressed``, with
the deflate work split into independent pieces that threads compress at once (zlib releases the GIL), as pigz does.

Each array member is its ``.npy`` bytes (header, then the data in C order), deflated (level 1) in pieces of
:data:`PIECE_BYTES`: every piece but a member's last ends with a sync flush (a byte-aligned empty stored block), so
that the pieces, concatenated, are one valid deflate stream. Each member's local header holds its size and CRC-32
(its compressed size is written into it once its last piece is in), so the file needs no data descriptors. An
archive that may pass the 32-bit zip limits goes through :mod:`zipfile` (zip64), one piece at a time, as before.

:func:`start` returns at once and writes in the background (a caller draws its figures meanwhile);
:meth:`Pending.result` waits and raises what writing raised (a full disk, a file-size limit).
"""

from __future__ import annotations

import collections
import io
import os
import struct
import time
import zlib
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

LEVEL = 1  # deflate level: measured on an 80 s run, as small as numpy's level 6 to 0.4% in 60% of the time
PIECE_BYTES = 1 << 20  # a piece loses the window of the one before it: 0.1% larger at this size
ZIP32_MAX = 0xFFFFFFFE  # a size or offset beyond this needs zip64
_LOCAL = struct.Struct("<4s5H3L2H")
_CENTRAL = struct.Struct("<4s6H3L5H2L")
_END = struct.Struct("<4s4H2LH")


def _members(arrays: dict[str, Any]) -> list[tuple[str, bytes, memoryview]]:
    out = []
    for name, a in arrays.items():
        a = np.asanyarray(a)
        if not a.flags.c_contiguous:
            a = a.copy(order="C")  # (not np.ascontiguousarray: it makes a 0-d array 1-d)
        if a.dtype.hasobject:
            raise ValueError(f"{name}: an object array cannot be written without pickle")
        head = io.BytesIO()
        np.lib.format.write_array_header_1_0(head, np.lib.format.header_data_from_array_1_0(a))
        out.append((f"{name}.npy", head.getvalue(), memoryview(a.reshape(-1)).cast("B")))
    return out


def _deflate(piece: Any, last: bool) -> bytes:
    c = zlib.compressobj(LEVEL, zlib.DEFLATED, -15)
    return c.compress(piece) + c.flush(zlib.Z_FINISH if last else zlib.Z_SYNC_FLUSH)


def _dos_time(t: float) -> tuple[int, int]:
    y, mo, d, h, mi, s = time.localtime(t)[:6]
    return (h << 11) | (mi << 5) | (s // 2), ((max(y, 1980) - 1980) << 9) | (mo << 5) | d


def _write_zip64(path: Path, members: list[tuple[str, bytes, memoryview]]) -> None:
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=LEVEL) as zf:
        for name, head, data in members:
            with zf.open(name, "w", force_zip64=True) as f:
                f.write(head)
                for i in range(0, len(data), PIECE_BYTES):
                    f.write(data[i:i + PIECE_BYTES])


def _bound(n: int) -> int:
    """At most what deflating ``n`` bytes in pieces gives (stored blocks at worst, and each piece's flush)."""
    return n + n // 1000 + 64 * (n // PIECE_BYTES + 2)


def write(path: str | Path, arrays: dict[str, Any], pool: ThreadPoolExecutor | None = None) -> None:
    """Write ``arrays`` to ``path`` as a compressed ``.npz``; the pieces go to ``pool`` (default: one thread per
    CPU for this call), at most a few per thread at a time (the memory held is that, not the archive)."""
    path = Path(path)
    members = _members(arrays)
    if sum(_bound(len(h) + len(d)) + 2 * len(n) + 100 for n, h, d in members) > ZIP32_MAX:
        _write_zip64(path, members)
        return
    own = pool is None
    workers = max(1, min(8, os.cpu_count() or 1))
    pool = pool or ThreadPoolExecutor(max_workers=workers)
    try:
        clock, date = _dos_time(time.time())
        central, offset = [], 0
        with open(path, "wb") as fh:
            for name, head, data in members:
                raw, size = name.encode(), len(head) + len(data)
                crc = zlib.crc32(data, zlib.crc32(head))
                fh.write(_LOCAL.pack(b"PK\x03\x04", 20, 0, 8, clock, date, crc, 0, size, len(raw), 0) + raw)
                pieces = [head, *(data[i:i + PIECE_BYTES] for i in range(0, len(data), PIECE_BYTES))]
                window: collections.deque[Future] = collections.deque()
                csize = 0
                for k, piece in enumerate(pieces):
                    window.append(pool.submit(_deflate, piece, k == len(pieces) - 1))
                    if len(window) > 2 * workers:
                        csize += fh.write(window.popleft().result())
                while window:
                    csize += fh.write(window.popleft().result())
                end = fh.tell()
                fh.seek(offset + 18)  # the local header's compressed size, known now
                fh.write(struct.pack("<L", csize))
                fh.seek(end)
                central.append(_CENTRAL.pack(b"PK\x01\x02", 20 | (3 << 8), 20, 0, 8, clock, date, crc, csize, size,
                                             len(raw), 0, 0, 0, 0, 0o100644 << 16, offset) + raw)
                offset = end
            cd = b"".join(central)
            fh.write(cd)
            fh.write(_END.pack(b"PK\x05\x06", 0, 0, len(central), len(central), len(cd), offset, 0))
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


class Pending:
    """A write under way in a background thread."""

    def __init__(self, future: Future, pool: ThreadPoolExecutor) -> None:
        self._future, self._pool = future, pool

    def result(self) -> None:
        """Wait for the file; raise what writing it raised."""
        try:
            self._future.result()
        finally:
            self._pool.shutdown(wait=True)


def start(path: str | Path, arrays: dict[str, Any]) -> Pending:
    """:func:`write` in the background: the caller goes on (its figures), then calls ``result()``."""
    pool = ThreadPoolExecutor(max_workers=max(2, min(8, os.cpu_count() or 1)) + 1)
    return Pending(pool.submit(write, path, arrays, pool), pool)
