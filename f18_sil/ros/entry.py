"""The node scripts' entry points (``f18-plant`` ... ``f18-recorder``): SIGINT and SIGTERM become a stop request
(f18_sil.ros.stop) before anything heavy is imported, so that a node stopped while it starts up (importing rclpy,
numpy, loading its compiled code: seconds on a loaded host) still ends through its own teardown instead
of dying of the signal; then the node's main in f18_sil.ros.run."""

from __future__ import annotations

import atexit
import gc
import os
import sys

from f18_sil import own_process
from f18_sil.ros.stop import STOP


def end_process(rc: int) -> int:
    """End a node's process at once with status ``rc`` once its rclpy context is shut down: its nodes are destroyed
    by then, and with the last of them its DDS participant (deleted, its leaving announced, its shared-memory
    segment removed), so what Python's finalization would still run is Fast DDS's participant-factory destructor,
    which sleeps 100 ms after the participants are gone (DomainParticipantFactory::~DomainParticipantFactory), and
    the freeing of memory that the kernel frees anyway. The atexit callbacks run and the standard streams are
    flushed first. A process whose context is still up (a teardown that failed half-way) returns ``rc`` and ends the
    usual way."""
    import rclpy

    if rclpy.ok():
        return rc
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or full log: nothing more can be said there
            pass
    os._exit(rc)


def _node(role: str) -> int:
    STOP.install()
    # no cyclic collection during the imports and the nodes' construction: each walks everything and finds little
    # (run.freeze_heap collects once the nodes are built, and turns the collector on)
    gc.disable()
    own_process()  # one BLAS thread, before numpy's import
    from f18_sil.ros import run

    return end_process(run.recorder_main() if role == "recorder" else run.node_main(role))


def plant_main() -> int:
    return _node("plant")


def reference_main() -> int:
    return _node("reference")


def outer_main() -> int:
    return _node("outer")


def inner_main() -> int:
    return _node("inner")


def recorder_main() -> int:
    return _node("recorder")


def user_main(argv: list[str]) -> int:
    """``python -m f18_sil.ros.entry user ROLE PKG.MODULE:FUNCTION --ros-args ...``: a user's node for ROLE
    (``f18-sil launch --node ROLE=...``), called as a console script is: no arguments, ``sys.argv`` holding
    the entry point's name and the ``--ros-args``; its return value is the exit status. Exit 2 if it cannot be
    imported or is not callable (the launcher then reports a node that refused to start)."""
    import importlib
    import sys
    import traceback

    if len(argv) < 2:
        print("usage: python -m f18_sil.ros.entry user ROLE PKG.MODULE:FUNCTION [--ros-args ...]", file=sys.stderr)
        return 2
    role, spec = argv[0], argv[1]
    module, _, name = spec.partition(":")
    try:
        fn = getattr(importlib.import_module(module), name, None)
    except Exception:  # noqa: BLE001 - the user's module: any import error is a start-up refusal, with its traceback
        traceback.print_exc()
        print(f"f18-sil: --node {role}={spec}: {module} cannot be imported", file=sys.stderr)
        return 2
    if not callable(fn):
        print(f"f18-sil: --node {role}={spec}: {module} has no callable {name!r}", file=sys.stderr)
        return 2
    sys.argv = [spec, *argv[2:]]
    rc = fn()
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":  # python -m f18_sil.ros.entry {composed,group,user} ...: the launcher's other processes
    if len(sys.argv) >= 2 and sys.argv[1] == "user":  # the user's code handles its own signals
        sys.exit(user_main(sys.argv[2:]))
    STOP.install()
    gc.disable()  # as in _node
    own_process()
    from f18_sil.ros import run as _run

    if len(sys.argv) < 2 or sys.argv[1] not in _run.PROCESSES:
        print(f"usage: python -m f18_sil.ros.entry {{{','.join(_run.PROCESSES)}}} ...", file=sys.stderr)
        sys.exit(_run.EXIT_REJECTED)
    sys.exit(end_process(_run.PROCESSES[sys.argv[1]](sys.argv[2:])))
