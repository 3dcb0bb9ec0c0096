"""The plant node's barrier: the commands it has received, by the step they were computed at, and those in force.

No rclpy here: the plant node hands it each command as it arrives and asks it, at each step, whether the step can
be taken (lockstep: every command due has arrived) or which command to hold (real time). Which commands are due at
a step is the schedule's (:mod:`f18_sil.core.schedule`): those computed at k - delay, at the inner and outer ticks.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from f18_sil.core.schedule import Schedule, computed_at, inner_fires, outer_fires

TOPICS = {"inner": "surface_cmd", "outer": "thrust_rate_cmd"}


class CommandBarrier:
    def __init__(self, sched: Schedule, max_held_steps: int) -> None:
        self.sched = sched
        self.max_held_steps = max_held_steps
        self.received: dict[str, dict[int, Any]] = {"inner": {}, "outer": {}}  # computed at step -> value
        self.delta = np.zeros(3)  # in force (trim before the first)
        self.thrust_rate = 0.0
        self.last_k = {"inner": 0, "outer": 0}  # the step of the command in force (real time)

    def put(self, loop: str, k: int, value: Any) -> None:
        """A command of ``loop`` ("inner": deflections, "outer": thrust rate) computed at step k."""
        self.received[loop][k] = value

    def _due(self, k: int) -> list[str]:
        """The loops whose commands act from step k (computed at k - delay, at that loop's tick)."""
        i = computed_at(self.sched, k)
        if i < 0:
            return []
        return [loop for loop, fires in (("inner", inner_fires), ("outer", outer_fires)) if fires(self.sched, i)]

    def _apply(self, loop: str, value: Any) -> None:
        if loop == "inner":
            self.delta = value
        else:
            self.thrust_rate = value

    def take(self, k: int) -> bool:
        """Lockstep: if every command due at step k has arrived, put them in force and say True."""
        i, due = computed_at(self.sched, k), self._due(k)
        if any(i not in self.received[loop] for loop in due):
            return False
        for loop in due:
            self._apply(loop, self.received[loop].pop(i))
        return True

    def missing(self, k: int) -> list[str]:
        """The topics whose command due at step k has not arrived (the watchdog's message)."""
        i = computed_at(self.sched, k)
        return [TOPICS[loop] if i == k else f"{TOPICS[loop]} of step {i}" for loop in self._due(k)
                if i not in self.received[loop]]

    def hold(self, k: int, stats: Any) -> str | None:
        """Real time at step k: the newest command at or before the one due is put in force (held when late); a
        command due but missing is a missed deadline. Returns why the run must end (a command held for more than
        ``max_held_steps``), or None."""
        i = computed_at(self.sched, k)
        for loop in self._due(k):
            store = self.received[loop]
            stats.deadline(loop, i in store)
            ready = [j for j in store if j <= i]
            if ready:
                self.last_k[loop] = max(ready)
                self._apply(loop, store[max(ready)])
            for j in ready:
                del store[j]
            held = i - self.last_k[loop]
            if held > self.max_held_steps:
                return (f"step {k} (t = {k * self.sched.dt_s:.3f} s): {TOPICS[loop]} stale: the command of step "
                        f"{self.last_k[loop]} held for {held} steps > max_held_steps = {self.max_held_steps}")
        return None
