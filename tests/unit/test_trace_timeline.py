"""scripts/trace_timeline.py's placement of events on a step's timeline, on events whose offsets are known."""

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "trace_timeline", Path(__file__).resolve().parents[2] / "scripts" / "trace_timeline.py")
trace_timeline = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(trace_timeline)


def test_first_occurrence_within_the_window_median_offsets():
    steps = [10.0, 20.0, 30.0]
    events = [
        ("publish state", 10.0001, 10.0002), ("publish state", 20.0001, 20.0004), ("publish state", 30.0001, 30.0002),
        ("law", 10.0005, 10.0006), ("law", 10.0009, 10.0010),  # a second occurrence in the same step: ignored
        ("law", 20.0003, 20.0004), ("law", 30.0007, 30.0009),
        ("rare", 30.0002, 30.0003),  # in one step of three
        ("late", 10.0025, 10.0026),  # after the 2 ms window: on no timeline
    ]
    out = trace_timeline.timelines(events[::-1], steps, 2e-3)  # the order of the input does not matter
    assert list(out) == ["publish state", "rare", "law"]  # by median start
    assert out["publish state"] == pytest.approx({"start_ms": 0.1, "end_ms": 0.2, "n": 3})
    assert out["law"] == pytest.approx({"start_ms": 0.5, "end_ms": 0.6, "n": 3})  # medians of 0.5/0.3/0.7, 0.6/0.4/0.9
    assert out["rare"] == pytest.approx({"start_ms": 0.2, "end_ms": 0.3, "n": 1})
    assert "late" not in out
