"""f18_sil.forked: a child's result, its errors raised in the parent as they were (an OSError with its errno), a
child that dies or is stopped reaped, and no fork from a process with a second thread."""

from __future__ import annotations

import errno
import os
import signal
import threading
import time

import pytest

from f18_sil import forked


def test_the_child_gets_what_is_sent_and_its_result_comes_back():
    child = forked.Forked(lambda receive: {"pid": os.getpid(), "sum": sum(receive())})
    child.send(list(range(100_000)))  # more than a pipe's buffer
    got = child.result()
    assert got["sum"] == sum(range(100_000)) and got["pid"] != os.getpid()


def test_nothing_sent_reaches_the_child_as_none():
    child = forked.Forked(lambda receive: receive())
    assert child.result() is None


def test_an_oserror_in_the_child_is_raised_here_with_its_errno(tmp_path):
    def full_disk(_):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "f.png"))

    with pytest.raises(OSError) as exc:
        forked.Forked(full_disk).result()
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(tmp_path / "f.png")


def test_another_error_is_a_runtime_error_naming_it():
    def fails(_):
        raise ValueError("no such panel")

    with pytest.raises(RuntimeError, match="ValueError: no such panel"):
        forked.Forked(fails).result()


def test_a_child_killed_by_a_signal_is_reported_and_reaped():
    def dies(_):
        os.kill(os.getpid(), signal.SIGKILL)

    child = forked.Forked(dies)
    pid = child.pid
    with pytest.raises(RuntimeError, match="killed by signal 9"):
        child.result()
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # already reaped


def test_abort_stops_a_running_child_and_reaps_it():
    child = forked.Forked(lambda _: time.sleep(60))
    pid = child.pid
    t0 = time.monotonic()
    child.abort()
    child.abort()  # idempotent
    assert time.monotonic() - t0 < 10
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)


def test_a_process_with_a_second_thread_does_not_fork():
    stop = threading.Event()
    th = threading.Thread(target=stop.wait)
    th.start()
    try:
        assert not forked.can_fork()
        with pytest.raises(RuntimeError, match="more than one thread"):
            forked.Forked(lambda _: None)
    finally:
        stop.set()
        th.join()
    assert forked.can_fork()


def test_abort_with_grace_lets_a_child_waiting_for_input_end_by_itself():
    """Its input closed, receive() gives None and the child returns normally (no kill) within the grace."""
    ended = []
    child = forked.Forked(lambda receive: receive())
    pid = child.pid
    t0 = time.monotonic()
    child.abort(grace_s=10.0)
    ended.append(time.monotonic() - t0)
    assert ended[0] < 5.0
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)


def test_abort_with_grace_kills_a_child_that_does_not_end():
    child = forked.Forked(lambda _: time.sleep(60))
    t0 = time.monotonic()
    child.abort(grace_s=0.3)
    assert 0.3 <= time.monotonic() - t0 < 10
