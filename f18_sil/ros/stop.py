"""SIGINT and SIGTERM of a node's process, as a request that its loops look at."""

from __future__ import annotations

import os
import time
from typing import Any


class StopRequest:
    """SIGINT and SIGTERM as a flag that the spin loops look at (every poll period, 50 ms at most). A handler that
    raises would raise inside whatever callback runs at that moment, and rclpy's executor catches and logs an
    exception of a callback instead of letting it end the spin (seen: a plant that went on after SIGINT until the
    launcher killed it)."""

    def __init__(self) -> None:
        self.t: float | None = None  # time.monotonic of the first request

    def install(self) -> None:
        import signal

        signal.signal(signal.SIGINT, self._on)
        signal.signal(signal.SIGTERM, self._on)

    def _on(self, _signum: int, _frame: Any) -> None:
        if self.t is None:
            self.t = time.monotonic()

    def __bool__(self) -> bool:
        return self.t is not None


STOP = StopRequest()


ABORT_FILE_ENV = "F18_ABORT_FILE"
#: after an abort, how long the plant waits for its readers to acknowledge its last messages: a reader that died
#: never does, and the recorder on this host does so within milliseconds
ABORT_ACK_S = 0.1


def abort_reason(default: str) -> str:
    """Why the launcher stopped this run, from the file it names in ``F18_ABORT_FILE`` (written before it sends
    SIGINT: a node died, a node was stopped, the launcher itself was interrupted); ``default`` without one."""
    from f18_sil.core.errors import F18SilError
    from f18_sil.core.safe_io import read_text_capped

    path = os.environ.get(ABORT_FILE_ENV, "")
    if not path or not os.path.exists(path):
        return default
    try:
        text = read_text_capped(path, ABORT_FILE_ENV, 4096).strip()
    except F18SilError:
        return default
    return text or default
