"""Work in a forked copy of this process, for what is CPU-bound in Python (the figures): :class:`Forked` runs a
function in a child on the other core, optionally sends it its input later (so that the child can import what it
needs while this process still computes that input), and reports its result or its error back.

A fork copies only the forking thread, and with it any lock another thread held: so a process forks only while it
has no other thread (:func:`can_fork`), and the child leaves through ``os._exit`` (none of the parent's exit
handlers, buffers or temporary folders are the child's). An OSError in the child is raised in the parent with its
errno (a full disk reads the same), anything else as a RuntimeError naming it; a child killed by a signal, or
stopped by :meth:`Forked.abort`, is reaped.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import sys
import threading
import time
from typing import Any, Callable

MAX_REPORT_BYTES = 1 << 20


def can_fork() -> bool:
    return hasattr(os, "fork") and threading.active_count() == 1


def _read_all(fd: int, cap: int | None = None) -> bytes:
    chunks, n = [], 0
    while True:
        b = os.read(fd, 1 << 20)
        if not b:
            return b"".join(chunks)
        chunks.append(b)
        n += len(b)
        if cap is not None and n > cap:
            return b"".join(chunks)[:cap]


class Forked:
    """``fn(receive)`` in a forked child: ``receive()`` returns what :meth:`send` sends (None if the parent sends
    nothing), and ``fn``'s return value (JSON) is what :meth:`result` returns. Raises RuntimeError when this process
    cannot fork safely (check :func:`can_fork` first)."""

    def __init__(self, fn: Callable[[Callable[[], Any]], Any]) -> None:
        if not can_fork():
            raise RuntimeError("a process with more than one thread does not fork")
        job_r, job_w = os.pipe()
        rep_r, rep_w = os.pipe()
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        pid = os.fork()
        if pid == 0:
            os.close(job_w)
            os.close(rep_r)
            self._child(fn, job_r, rep_w)
        os.close(job_r)
        os.close(rep_w)
        self.pid, self._job, self._report = pid, job_w, rep_r

    @staticmethod
    def _child(fn: Callable[[Callable[[], Any]], Any], job_fd: int, report_fd: int) -> None:
        code = 0
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):  # the parent decides what a signal does to the run
                signal.signal(sig, signal.SIG_DFL)

            def receive() -> Any:
                data = _read_all(job_fd)
                return pickle.loads(data) if data else None

            report: list[Any] = ["ok", fn(receive)]
        except OSError as exc:
            report, code = ["os", exc.errno, exc.strerror or str(exc), exc.filename and str(exc.filename)], 1
        except BaseException as exc:  # noqa: BLE001 - reported to the parent, which raises it
            report, code = ["error", f"{type(exc).__name__}: {exc}"], 1
        try:
            data = json.dumps(report).encode()
            while data:
                data = data[os.write(report_fd, data):]
        finally:
            os._exit(code)

    def send(self, obj: Any) -> None:
        """The child's input (pickled through a pipe); once."""
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            with os.fdopen(self._job, "wb") as fh:
                fh.write(data)
        except BrokenPipeError:
            pass  # the child has ended: result() says how
        self._job = -1

    def result(self) -> Any:
        """Wait for the child; its function's return value, or its error raised here."""
        if self._job >= 0:
            os.close(self._job)  # nothing sent: the child's receive() gets None
            self._job = -1
        try:
            report = _read_all(self._report, MAX_REPORT_BYTES)
        finally:
            os.close(self._report)
            self._report = -1
            _, status = os.waitpid(self.pid, 0)
            self.pid = 0
        try:
            got = json.loads(report) if report else None
        except ValueError:
            got = None
        if got and got[0] == "ok" and os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0:
            return got[1]
        if got and got[0] == "os":
            raise OSError(got[1], got[2], got[3])
        if got and got[0] == "error":
            raise RuntimeError(f"in a forked process: {got[1]}")
        how = f"killed by signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status) else f"status {status}"
        raise RuntimeError(f"a forked process ended without its result ({how})")

    def abort(self, grace_s: float = 0.0) -> None:
        """Stop the child if it still runs and reap it (idempotent). ``grace_s``: first close its input and let it
        end by itself for up to this long (a child importing matplotlib may be writing matplotlib's font cache,
        whose lock file a kill would leave behind), then kill it."""
        for fd in (self._job, self._report):
            if fd >= 0:
                os.close(fd)
        self._job = self._report = -1
        if not self.pid:
            return
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline:
            if os.waitpid(self.pid, os.WNOHANG)[0]:
                self.pid = 0
                return
            time.sleep(0.01)
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(self.pid, 0)
        self.pid = 0
