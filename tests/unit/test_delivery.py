"""f18_sil.ros.delivery's rules that need no DDS: a guarded callback keeps the signature rclpy reads and runs under
the process's lock; a fault is kept once, raised once, and stops the listeners until the delivery is set again;
the environment's choice."""

from __future__ import annotations

import inspect
import threading

import pytest

from f18_sil.ros import delivery


def test_a_guarded_callback_keeps_its_signature_and_runs_under_the_lock():
    seen = []

    def on_timer(info):  # type: ignore[no-untyped-def]
        seen.append((info, delivery.LOCK._is_owned()))  # type: ignore[attr-defined]
        return "r"

    def on_message(msg, msg_info):  # type: ignore[no-untyped-def]
        return msg

    g = delivery.guarded(on_timer)
    # rclpy binds a subscription's callback to one or two arguments, and its executor gives a timer a TimerInfo
    # when the callback takes an argument: both read the signature
    assert inspect.signature(g) == inspect.signature(on_timer)
    assert inspect.signature(delivery.guarded(on_message)) == inspect.signature(on_message)
    assert len(inspect.signature(delivery.guarded(lambda: None)).parameters) == 0
    assert g("i") == "r" and seen == [("i", True)]
    assert not delivery.LOCK._is_owned()  # type: ignore[attr-defined]


def test_the_lock_keeps_another_threads_callback_out():
    order = []
    inside = threading.Event()
    release = threading.Event()

    def slow() -> None:
        order.append("slow in")
        inside.set()
        release.wait(5)
        order.append("slow out")

    t = threading.Thread(target=delivery.guarded(slow))
    t.start()
    assert inside.wait(5)
    other = threading.Thread(target=delivery.guarded(lambda: order.append("other")))
    other.start()
    other.join(0.2)
    assert other.is_alive()  # waiting for the lock
    release.set()
    t.join(5)
    other.join(5)
    assert order == ["slow in", "slow out", "other"]


def test_a_fault_is_raised_once_and_stops_the_listeners_until_the_delivery_is_set_again():
    was = delivery.listener()
    try:
        delivery.use_listener(True)
        assert not delivery.faulted()
        delivery.fault(ValueError("first"))
        delivery.fault(KeyError("second"))  # only the first is kept
        assert delivery.faulted()
        with pytest.raises(ValueError, match="first"):
            delivery.raise_fault()
        delivery.raise_fault()  # raised once
        assert delivery.faulted()  # and the listeners stay stopped
        delivery.use_listener(True)
        assert not delivery.faulted()
    finally:
        delivery.use_listener(was)


@pytest.mark.parametrize("value,listener", [(None, True), ("listener", True), ("executor", False),
                                            (" Executor ", False)])
def test_the_environment_chooses_the_delivery(monkeypatch, value, listener):
    if value is None:
        monkeypatch.delenv(delivery.ENV, raising=False)
    else:
        monkeypatch.setenv(delivery.ENV, value)
    assert delivery.requested() is listener
