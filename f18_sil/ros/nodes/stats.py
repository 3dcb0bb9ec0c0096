"""Wall-clock timing of the command loops, as the plant sees them (no rclpy)."""

from __future__ import annotations

import os
from array import array
from typing import Any

import numpy as np


def thread_scheduling() -> str:
    """How the calling thread is scheduled, as a loop's timing is read with it: ``SCHED_FIFO <priority>`` (the
    launcher's ``--rt-priority``, f18_sil.ros.run.raise_priority) or ``time-shared``."""
    try:
        if hasattr(os, "SCHED_FIFO") and os.sched_getscheduler(0) == os.SCHED_FIFO:
            return f"SCHED_FIFO {os.sched_getparam(0).sched_priority}"
    except OSError:
        pass
    return "time-shared"


class LoopStats:
    """Wall-clock timing of the command loops, seen from the plant (steady clock): latency from state(k) to the
    command stamped k, arrival period and jitter, missed deadlines (real time), lateness of the plant's own steps."""

    def __init__(self, inner_period_s: float, outer_period_s: float, outer_steps: int = 0) -> None:
        self.nominal = {"inner": inner_period_s, "outer": outer_period_s}
        self.outer_steps = outer_steps  # plant steps per outer period: the inner latency at those steps is kept apart
        self._sent: dict[str, dict[int, float]] = {"inner": {}, "outer": {}}
        # doubles in arrays, 8 bytes a sample (a list holds a 24-byte float object per sample besides its pointer):
        # a 3600 s real-time run keeps 7.7 million samples (the plant's lateness at 1 kHz, latency and arrival per
        # command), 64 MB instead of 248 MB (measured with tracemalloc)
        self.latency: dict[str, array] = {"inner": array("d"), "outer": array("d")}
        self.inner_latency_at_outer = array("d")  # the inner command waits for the outer one there
        self.arrivals: dict[str, array] = {"inner": array("d"), "outer": array("d")}
        self.missed = {"inner": 0, "outer": 0}
        self.deadlines = {"inner": 0, "outer": 0}
        self.lateness = array("d")

    def sent(self, loop: str, k: int, t: float) -> None:
        self._sent[loop][k] = t

    def arrived(self, loop: str, k: int, t: float) -> None:
        t0 = self._sent[loop].pop(k, None)
        if t0 is not None:
            self.latency[loop].append(t - t0)
            if loop == "inner" and self.outer_steps and k % self.outer_steps == 0:
                self.inner_latency_at_outer.append(t - t0)
        self.arrivals[loop].append(t)

    def deadline(self, loop: str, met: bool) -> None:
        self.deadlines[loop] += 1
        self.missed[loop] += 0 if met else 1

    def step_late(self, s: float) -> None:
        self.lateness.append(s)

    def summary(self, wall_s: float, sim_s: float, rt_factor: float) -> dict[str, Any]:
        def pct(v: array | np.ndarray) -> dict[str, float]:
            if not len(v):
                return {}
            a = np.asarray(v, dtype=float) * 1e3
            return {"p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99)),
                    "max_ms": float(a.max()), "n": int(a.size)}

        out: dict[str, Any] = {"wall_s": wall_s, "sim_s": sim_s,
                               "real_time_factor_achieved": sim_s / wall_s if wall_s > 0 else 0.0,
                               "real_time_factor_requested": rt_factor, "scheduling": thread_scheduling()}
        for loop in ("inner", "outer"):
            per = np.diff(np.asarray(self.arrivals[loop], dtype=float))
            d = {"latency": pct(self.latency[loop]), "period": pct(per),
                 "nominal_period_ms": self.nominal[loop] / (rt_factor or 1.0) * 1e3}
            if per.size and rt_factor:
                d["jitter_p99_ms"] = float(np.percentile(np.abs(per - self.nominal[loop] / rt_factor), 99) * 1e3)
            if rt_factor:
                d["deadlines"], d["missed_deadlines"] = self.deadlines[loop], self.missed[loop]
            if loop == "inner":
                d["latency_at_outer_steps"] = pct(self.inner_latency_at_outer)
            out[loop] = d
        if rt_factor:
            out["plant_step_lateness"] = pct(self.lateness)
        return out
