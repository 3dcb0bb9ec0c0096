"""Where a node process runs its loop inputs' callbacks: in the executor's thread (rclpy's way) or in the Fast DDS
thread that received the message (``listener``, a node's own process).

Between two processes, a message handed to rclpy's EventsExecutor wakes two threads of the reader: Fast DDS's
receive thread, which posts an event, then the executor's thread, which takes the message and runs the Python.
In ``listener`` delivery the receive thread takes the message itself (rcl's on-new-message callback of the loop
input's only DDS reader, with the publisher's GID in its message info: f18_sil.ros.identity.ListenerSubscription)
and runs the callback: one thread less on every hop of the lockstep loop, and one DDS reader per input instead of
two (docs/PERFORMANCE.md has the numbers).

What that asks of a process, and what this module gives:

- **One lock** (:data:`LOCK`) around every callback of the process's nodes, in either thread: the executor's
  timers and subscriptions (wrapped by :func:`guarded`, which F18Node applies to all it creates) and the listener's
  messages. A node's state is touched by one callback at a time, as with one executor thread.
- **No blocking write in a callback.** The receive thread that runs a callback also handles the acknowledgements
  that free the writers' histories: a KEEP_ALL writer whose history is full would wait for an acknowledgement that
  only its own waiting thread can read. A lockstep write that fails (a reader 5000 samples behind) is kept, in
  order, in its writer's backlog (f18_sil.ros.interfaces.BlockingPublisher); the process's main loop writes the
  backlog out between two spins of the executor, outside the lock (:func:`drain`).
- **No DDS endpoint made or deleted while a listener may run.** rclpy creates and destroys a reader holding the
  GIL, and both wait for the participant's lock, which a receive thread holds while its callback waits for the
  GIL: a deadlock (seen in a plant's teardown). Endpoints are made before the listeners start and deleted after
  all have stopped; one made during the run (the plant's reader of a foreign writer's topic) is a job for the main
  loop (:func:`main_loop_job`), run with every listener of the process paused (:func:`run_jobs`).
- **A fault is the main loop's.** An exception in a listener callback is kept (:func:`fault`) and raised by the
  main loop (:func:`raise_fault`), as the executor would have raised it from ``spin``; later messages are left
  untaken.

``F18_LOOP_DELIVERY=executor`` in a node's environment keeps rclpy's way (for A/B runs and as a way out). A process
with several nodes (``--group``, ``--composed``) and in-process tests keep it too: their nodes hand messages to
each other within the process.
"""

from __future__ import annotations

import functools
import os
import threading
from collections.abc import Callable
from typing import Any

ENV = "F18_LOOP_DELIVERY"  # "listener" (the default for a node's own process) or "executor"

LOCK = threading.RLock()  # reentrant: a callback's write can be delivered at once to a reader of the same process
_state: dict[str, Any] = {"listener": False, "fault": None, "stopped": False}
_backlogged: set[Any] = set()  # writers holding messages that a listener callback could not write
_listening: set[Any] = set()  # the started listener inputs (f18_sil.ros.identity.ListenerSubscription)
_jobs: list[Callable[[], None]] = []  # what the main loop runs with the listeners paused


def requested() -> bool:
    """Whether this process's environment asks for listener delivery (the default) rather than the executor's."""
    return os.environ.get(ENV, "listener").strip().lower() != "executor"


def use_listener(on: bool) -> None:
    """Set this process's delivery, before its nodes are built (their inputs are made for it); a fault kept from
    before is dropped."""
    _state.update(listener=bool(on), fault=None, stopped=False)


def listener() -> bool:
    return bool(_state["listener"])


def guarded(callback: Callable[..., Any]) -> Callable[..., Any]:
    """``callback`` run under :data:`LOCK`, with its signature (rclpy and its executor read it: a subscription's
    one or two arguments, a timer's TimerInfo)."""

    @functools.wraps(callback)
    def run(*args: Any, **kwargs: Any) -> Any:
        with LOCK:
            return callback(*args, **kwargs)

    return run


def fault(exc: BaseException) -> None:
    """Keep the first exception of a listener callback for the main loop; no listener callback runs after it."""
    if not _state["stopped"]:
        _state.update(fault=exc, stopped=True)


def faulted() -> bool:
    """A listener callback has failed (raised or not yet): the listeners deliver nothing more."""
    return bool(_state["stopped"])


def raise_fault() -> None:
    """Raise, in the main loop, the exception a listener callback met (once)."""
    exc, _state["fault"] = _state["fault"], None
    if exc is not None:
        raise exc


def backlogged(writer: Any) -> None:
    """``writer`` has a backlog for :func:`drain` to write."""
    _backlogged.add(writer)


def drain() -> None:
    """Write out every writer's backlog, in order, waiting for room as a write outside a callback may (the main
    loop, not holding :data:`LOCK`: the receive threads go on reading acknowledgements meanwhile)."""
    for writer in list(_backlogged):
        writer.drain()
        if not writer.backlog:
            _backlogged.discard(writer)


def listening(sub: Any, on: bool) -> None:
    """A listener input has started (``on``) or stopped."""
    if on:
        _listening.add(sub)
    else:
        _listening.discard(sub)


def main_loop_job(job: Callable[[], None]) -> None:
    """Run ``job`` (one that makes a DDS endpoint) where no listener can run: with listener delivery, in the main
    loop's next turn with every listener paused (:func:`run_jobs`); otherwise now."""
    if listener():
        _jobs.append(job)
    else:
        job()


def run_jobs() -> None:
    """The main loop's turn (outside :data:`LOCK`): pause every listener, run the jobs under the lock, restart the
    listeners (what arrived meanwhile is delivered at once)."""
    if not _jobs:
        return
    paused = list(_listening)
    for sub in paused:
        sub.stop()
    try:
        while _jobs:
            job = _jobs.pop(0)
            with LOCK:
                job()
    finally:
        for sub in paused:
            sub.start()
