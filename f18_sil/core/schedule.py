"""The multirate schedule, in one place: which loop fires at plant step k, the command delay line, the plant node's
runs of steps, the rows of the state and reference blocks, and the messages a run publishes.

The core's loop (:mod:`f18_sil.core.loop`, both engines), the graph's nodes, the launcher and the bag reader all take
it from here. Plant step k is at t = k dt. At an outer step (k % n_outer == 0) the outer law runs first on the
sample x(k), then, at an inner step (k % n_inner == 0), the inner law on the same sample; the commands computed at
step k act over [k + d, k + d + 1] with d = ``rates.command_delay_steps`` (trim before).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Schedule(NamedTuple):
    dt_s: float  # the plant period
    n_inner: int  # plant steps per inner period
    n_outer: int  # plant steps per outer period
    delay: int  # plant steps from a sample to the application of the commands computed on it
    n_steps: int  # plant steps of the run (its last state is x(n_steps))

    @staticmethod
    def of(rates, duration_s: float) -> Schedule:  # type: ignore[no-untyped-def]
        """The schedule of a :class:`~f18_sil.core.closed_loop.Rates` over ``duration_s``."""
        return Schedule(1.0 / rates.plant_hz, rates.plant_steps_per_inner, rates.plant_steps_per_outer,
                        int(rates.command_delay_steps), int(round(duration_s * rates.plant_hz)))

    # -- the graph's message layout (Python only) -------------------------------------------------------------------
    def state_block_rows(self) -> tuple[int, ...]:
        """Row counts of a ``state`` block: the first (k = 0), one per inner period, and a shorter last one."""
        return (1, self.n_inner, self.n_steps % self.n_inner)

    def reference_block_rows(self) -> tuple[int, ...]:
        """Row counts of a ``reference`` block: one per outer period, the last one ending at the last step."""
        return (self.n_outer, self.n_steps + 1 - (self.n_steps // self.n_outer) * self.n_outer)

    def reference_block(self, b: int) -> tuple[int, int]:
        """(first step, rows) of reference block b."""
        return b * self.n_outer, min(self.n_outer, self.n_steps + 1 - b * self.n_outer)

    @property
    def n_reference_blocks(self) -> int:
        return self.n_steps // self.n_outer + 1

    def expected_counts(self, namespace: str = "/f18") -> dict[str, int]:
        """Messages a completed lockstep run publishes on each topic (run_status: RUNNING and the end state).
        Blocks and /clock go out at the ticks of their loop and at the last step."""
        n, ns = self.n_steps, namespace.rstrip("/")

        def ticks(m: int) -> int:
            return n // m + 1 + (1 if n % m else 0)

        return {"/clock": ticks(self.n_outer), f"{ns}/state": ticks(self.n_inner),
                f"{ns}/reference": self.n_reference_blocks, f"{ns}/odom": ticks(self.n_outer),
                f"{ns}/nav/odom": ticks(self.n_outer),
                f"{ns}/outer_state": n // self.n_outer + 1, f"{ns}/surface_cmd": n // self.n_inner + 1,
                f"{ns}/omega_v_cmd": n // self.n_outer + 1, f"{ns}/thrust_rate_cmd": n // self.n_outer + 1,
                f"{ns}/run_status": 2, f"{ns}/ready": 3, f"{ns}/imu": ticks(self.n_outer),
                f"{ns}/tracking_error": ticks(self.n_outer), f"{ns}/reference_path": 1}


# -- plain functions: both engines and the nodes run these ---------------------------------------------------------

def outer_fires(s: Schedule, k: int) -> bool:
    """The outer law runs at step k."""
    return k % s.n_outer == 0


def inner_fires(s: Schedule, k: int) -> bool:
    """The inner law runs at step k (after the outer law, on the same sample)."""
    return k % s.n_inner == 0


def computed_at(s: Schedule, k: int) -> int:
    """The step whose commands act over [k, k + 1] (negative: none yet, trim)."""
    return k - s.delay


def delay_line(s: Schedule, k: int, held_delta, held_thrust, delta, thrust_rate: float, applied) -> None:  # type: ignore[no-untyped-def]
    """The pure delay of the held commands: (delta, thrust_rate) computed at step k go in, and ``applied`` (delta,
    thrust rate: 4 numbers) becomes what was computed at k - delay (left as it is, trim, before). ``held_*`` is a
    ring of delay + 1 rows."""
    j = k % (s.delay + 1)
    for i in range(3):
        held_delta[j, i] = delta[i]
    held_thrust[j] = thrust_rate
    if k >= s.delay:
        jo = (k - s.delay) % (s.delay + 1)
        for m in range(3):  # (compiled, this function is inlined: a name of its own for each loop)
            applied[m] = held_delta[jo, m]
        applied[3] = held_thrust[jo]


def commands_in_force(delay: int, stamps_ns: np.ndarray, values: np.ndarray, ks: np.ndarray, dt_ns: int
                      ) -> np.ndarray:
    """The commands acting at each plant step of ``ks`` with a command delay of ``delay`` steps: the latest of
    ``values`` (rows, sorted by their stamps ``stamps_ns``) stamped at or before step k - delay (trim, zeros, before
    the first), as the plant applies them (the bag reader's view of :func:`delay_line`)."""
    idx = np.searchsorted(np.asarray(stamps_ns, dtype=np.int64), (np.asarray(ks, dtype=np.int64) - delay)
                          * int(dt_ns), side="right") - 1
    vals = np.asarray(values, dtype=float).reshape(len(stamps_ns), -1)
    out = np.zeros((len(ks), vals.shape[1]))
    ok = idx >= 0
    out[ok] = vals[idx[ok]]
    return out


def run_length(s: Schedule, k: int) -> int:
    """The plant steps from k on that need no new command and publish nothing before the last of them: up to the
    next inner or outer tick, the next step whose commands are due (with a command delay), and the end."""
    d, ni, no = s.delay, s.n_inner, s.n_outer
    return min(ni - k % ni, no - k % no, ni - (k - d) % ni, no - (k - d) % no, s.n_steps - k)
