"""The plant's command barrier (f18_sil.ros.barrier) against the schedule written out by hand: with a command delay
d, the commands computed at step i act from step i + d; in lockstep a step waits for them, in real time the newest
one is held, for at most max_held_steps."""

from __future__ import annotations

import numpy as np

from f18_sil.core.schedule import Schedule
from f18_sil.ros.barrier import CommandBarrier


class _Stats:
    def __init__(self) -> None:
        self.met: list[tuple[str, bool]] = []

    def deadline(self, loop: str, met: bool) -> None:
        self.met.append((loop, met))


def test_lockstep_waits_for_the_commands_of_step_k_minus_d():
    b = CommandBarrier(Schedule(1e-3, 2, 20, 3, 100), max_held_steps=5)
    for k in range(3):  # before step d nothing is due: trim
        assert b.take(k) and b.missing(k) == []
    assert not b.take(3)
    assert b.missing(3) == ["surface_cmd of step 0", "thrust_rate_cmd of step 0"]
    b.put("inner", 0, np.array([0.1, 0.2, 0.3]))
    assert b.missing(3) == ["thrust_rate_cmd of step 0"] and not b.take(3)
    b.put("outer", 0, 7.0)
    assert b.take(3) and b.thrust_rate == 7.0 and b.delta.tolist() == [0.1, 0.2, 0.3]
    assert b.take(4)  # computed at 1: neither loop fires there
    assert not b.take(5) and b.missing(5) == ["surface_cmd of step 2"]  # the inner loop fires at 2, not the outer


def test_real_time_holds_the_newest_command_and_ends_a_stale_run():
    b = CommandBarrier(Schedule(1e-3, 2, 20, 0, 100), max_held_steps=4)
    st = _Stats()
    b.put("inner", 0, np.ones(3))
    b.put("outer", 0, 1.0)
    assert b.hold(0, st) is None and st.met == [("inner", True), ("outer", True)]
    assert b.hold(2, st) is None and b.delta.tolist() == [1.0] * 3  # late: the command of step 0 held
    assert st.met[-1] == ("inner", False)
    assert b.hold(4, st) is None  # held for 4 steps: still allowed
    msg = b.hold(6, st)
    assert msg is not None and "surface_cmd stale: the command of step 0 held for 6 steps > max_held_steps = 4" in msg
