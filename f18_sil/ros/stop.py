"""SIGINT and SIGTERM of a node's process, as a request that its loops look at."""

from __future__ import annotations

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
