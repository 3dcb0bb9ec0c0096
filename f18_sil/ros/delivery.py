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
