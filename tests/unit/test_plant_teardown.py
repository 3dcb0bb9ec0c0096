"""The plant's last wait (f18_sil.ros.run.wait_for_readers) on a fake node and a fake clock: it ends when every
publisher is acknowledged, when the recorder of a recorded run has left, or when the budget is spent."""

from types import SimpleNamespace

import pytest

from f18_sil.ros import run


class Clock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def monotonic(self) -> float:
        return self.t_s


class Pub:
    """Acknowledged after ``acked_after`` waits (never if None); each wait spends its whole timeout."""

    def __init__(self, clock: Clock, topic: str, acked_after: int | None) -> None:
        self.clock, self.topic_name, self.acked_after, self.waits = clock, topic, acked_after, []

    def wait_for_all_acked(self, timeout) -> bool:
        self.waits.append(timeout.nanoseconds * 1e-9)
        if self.acked_after is not None and len(self.waits) >= self.acked_after:
            return True
        self.clock.t_s += self.waits[-1]
        return False


class Node:
    """The plant's status, state and /clock writers, acknowledged as ``acked_after`` says, and its four others
    (outer_state, odom, nav/odom, imu) acknowledged at the first wait."""

    def __init__(self, clock: Clock, recorded: bool, acked_after: tuple, recorder_polls: int | None) -> None:
        self.recorded, self.recorder_polls, self.looks = recorded, recorder_polls, 0
        self.pub_status, self.pub_state, self.pub_clock = (
            Pub(clock, t, a) for t, a in zip(("/f18/run_status", "/f18/state", "/clock"), acked_after))
        self.others = [Pub(clock, t, 1) for t in ("/f18/outer_state", "/f18/odom", "/f18/nav/odom", "/f18/imu")]

    def writers(self) -> list:
        return [self.pub_status, self.pub_state, self.pub_clock, *self.others]

    def get_parameter(self, name: str):
        assert name == "wait_for_recorder"
        return SimpleNamespace(value=self.recorded)

    def get_subscriptions_info_by_topic(self, topic: str):
        assert topic == "/f18/run_status"
        self.looks += 1
        here = self.recorder_polls is None or self.looks <= self.recorder_polls
        return [SimpleNamespace(node_name="outer")] + ([SimpleNamespace(node_name="recorder")] if here else [])


@pytest.fixture
def clock(monkeypatch) -> Clock:
    c = Clock()
    monkeypatch.setattr(run.time, "monotonic", c.monotonic)
    return c


def test_a_recorded_run_ends_once_the_recorder_has_left(clock):
    # the other readers never acknowledge /clock (a heartbeat away): the recorder's leaving ends the wait
    node = Node(clock, recorded=True, acked_after=(None, None, None), recorder_polls=3)
    run.wait_for_readers(node, budget_s=5.0)
    assert node.looks == 4 and len(node.pub_clock.waits) == 4
    assert clock.t_s - 100.0 == pytest.approx(4 * 3 * run.ACK_POLL_S)  # four polls of three publishers


def test_every_publisher_acknowledged_ends_the_wait_at_once(clock):
    node = Node(clock, recorded=False, acked_after=(1, 2, 1), recorder_polls=None)
    run.wait_for_readers(node, budget_s=5.0)
    assert [len(p.waits) for p in (node.pub_status, node.pub_state, node.pub_clock)] == [1, 2, 1]
    assert clock.t_s - 100.0 == pytest.approx(run.ACK_POLL_S)  # only /f18/state's first wait spent time


def test_an_unrecorded_run_waits_for_its_readers_not_for_a_recorder(clock):
    # no recorder ever (recorder_polls=0), but the run is not recorded: the acknowledgements are awaited
    node = Node(clock, recorded=False, acked_after=(1, 1, 30), recorder_polls=0)
    run.wait_for_readers(node, budget_s=5.0)
    assert len(node.pub_clock.waits) == 30 and node.looks == 0


def test_the_budget_bounds_the_wait_and_the_last_step_is_what_is_left(clock):
    node = Node(clock, recorded=True, acked_after=(None, None, None), recorder_polls=None)  # a reader that died
    run.wait_for_readers(node, budget_s=2.5 * run.ACK_POLL_S)
    # two whole polls and what was left, then no more: the budget is kept to the last wait
    assert node.pub_status.waits + node.pub_state.waits + node.pub_clock.waits == pytest.approx(
        [run.ACK_POLL_S, run.ACK_POLL_S, 0.5 * run.ACK_POLL_S], abs=1e-9)
    assert clock.t_s - 100.0 == pytest.approx(2.5 * run.ACK_POLL_S, abs=1e-9)


def test_a_writer_of_a_tool_topic_not_yet_acknowledged_keeps_the_wait(clock):
    """imu's last samples not yet acknowledged (a recorder behind asks for them again): the plant waits for them
    too, though its loop writers are acknowledged."""
    node = Node(clock, recorded=False, acked_after=(1, 1, 1), recorder_polls=None)
    imu = node.others[-1]
    imu.acked_after = 5
    run.wait_for_readers(node, budget_s=5.0)
    assert len(imu.waits) == 5 and clock.t_s - 100.0 == pytest.approx(4 * run.ACK_POLL_S)
