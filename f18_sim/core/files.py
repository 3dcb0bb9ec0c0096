"""Reading a file the user names, bounded: :func:`read_capped` opens a path without blocking (a FIFO or a device
never hangs the reader), checks on the opened descriptor that it is a regular file no larger than a cap, and reads
at most that many bytes. Every failure is the caller's error class, with a message naming the field, the path and
what is allowed. (The bottom layer: the parameter table is read with it.)"""

from __future__ import annotations

import os
import stat

from f18_sim.core.errors import F18SilError


def read_capped(path: str | os.PathLike[str], field: str, max_bytes: int,
                error: type[Exception] = F18SilError) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; ``error(message)`` for anything else."""
    where = f"{field} = {str(path)!r}"
    if not str(path):
        raise error(f"{field} is empty; allowed: the path of a regular file")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(f"{where} cannot be opened: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{where} is not a regular file; allowed: a regular file of at most {max_bytes} bytes")
        if st.st_size > max_bytes:
            raise error(f"{where} has {st.st_size} bytes; allowed: a regular file of at most {max_bytes} bytes")
        chunks, left = [], max_bytes + 1
        while left > 0:
            b = os.read(fd, min(left, 1 << 20))
            if not b:
                break
            chunks.append(b)
            left -= len(b)
    except OSError as exc:
        raise error(f"{where} cannot be read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > max_bytes:  # it grew while we read it
        raise error(f"{where} has more than {max_bytes} bytes; allowed: at most {max_bytes}")
    return data


def read_text_capped(path: str | os.PathLike[str], field: str, max_bytes: int,
                     error: type[Exception] = F18SilError) -> str:
    """:func:`read_capped`, decoded as UTF-8 (strictly: a binary or Latin-1 file is refused by name)."""
    data = read_capped(path, field, max_bytes, error)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{field} = {str(path)!r} is not UTF-8 text (byte {exc.start}); allowed: a UTF-8 text "
                    "file") from None
