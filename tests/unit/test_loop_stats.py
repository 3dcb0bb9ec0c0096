"""The plant's loop statistics (f18_sil.ros.nodes.LoopStats) against values worked out by hand."""

import pytest

from f18_sil.ros.nodes import LoopStats


def test_latency_period_jitter_and_deadlines_by_hand():
    # inner period 2 ms, outer 20 ms, 10 inner steps per outer period (outer_steps counts plant steps: k % 20)
    st = LoopStats(0.002, 0.020, outer_steps=20)
    # 101 inner commands, i = 1..101: state(k = 2i) sent at 2k ms, its command back i ms later, so they arrive at
    # 5i ms, 5 ms apart; k = 20, 40, ... (i = 10, 20, ...) are outer steps
    for i in range(1, 102):
        k = 2 * i
        st.sent("inner", k, 2e-3 * k)
        st.arrived("inner", k, 2e-3 * k + 1e-3 * i)
    st.arrived("inner", 999, 1.0)  # a command never asked for: an arrival, no latency sample
    for met in (True, False, True, True):
        st.deadline("inner", met)
    for s in (0.0, 1e-3, 3e-3):
        st.step_late(s)
    d = st.summary(wall_s=2.0, sim_s=1.0, rt_factor=0.5)
    lat = d["inner"]["latency"]
    # linear interpolation on 1..101 ms: p50 = 51, p99 = 1 + 0.99 * 100 = 100 ms
    assert lat["n"] == 101
    assert lat["p50_ms"] == pytest.approx(51.0, abs=1e-9)
    assert lat["p99_ms"] == pytest.approx(100.0, abs=1e-9)
    assert lat["max_ms"] == pytest.approx(101.0, abs=1e-9)
    # outer steps among k = 2i: i = 10, 20, ..., 100, latencies 10..100 ms
    at_outer = d["inner"]["latency_at_outer_steps"]
    assert at_outer["n"] == 10
    assert at_outer["p50_ms"] == pytest.approx(55.0, abs=1e-9)
    assert at_outer["max_ms"] == pytest.approx(100.0, abs=1e-9)
    # 100 periods of 5 ms between the answered commands, then 1000 - 505 ms to the stray one
    per = d["inner"]["period"]
    assert per["n"] == 101
    assert per["p50_ms"] == pytest.approx(5.0, abs=1e-9)
    assert per["max_ms"] == pytest.approx(495.0, abs=1e-9)
    # nominal period at x0.5 real time: 4 ms; jitter |5 - 4| = 1 ms for 100 periods and 491 ms for the last: the
    # p99 of 101 values is the sorted value at index 0.99 * 100 = 99, still 1 ms
    assert d["inner"]["nominal_period_ms"] == pytest.approx(4.0, abs=1e-12)
    assert d["inner"]["jitter_p99_ms"] == pytest.approx(1.0, abs=1e-9)
    assert (d["inner"]["deadlines"], d["inner"]["missed_deadlines"]) == (4, 1)
    assert d["plant_step_lateness"]["max_ms"] == pytest.approx(3.0, abs=1e-12)
    assert d["plant_step_lateness"]["p50_ms"] == pytest.approx(1.0, abs=1e-12)
    assert d["real_time_factor_achieved"] == pytest.approx(0.5, abs=1e-12)
    # a loop that received nothing has empty statistics, not an error
    assert d["outer"]["latency"] == {} and d["outer"]["period"] == {}


def test_lockstep_summary_has_no_deadlines_or_jitter():
    st = LoopStats(0.002, 0.020)
    st.sent("outer", 0, 0.0)
    st.arrived("outer", 0, 0.004)
    d = st.summary(wall_s=1.0, sim_s=8.0, rt_factor=0.0)
    assert d["outer"]["latency"]["p50_ms"] == pytest.approx(4.0, abs=1e-12)
    assert "deadlines" not in d["outer"] and "jitter_p99_ms" not in d["outer"] and "plant_step_lateness" not in d


def test_samples_are_stored_as_doubles():
    # 8 bytes a sample, so that an hour of real time (7.7 million samples) costs 64 MB, not 248 MB
    st = LoopStats(0.002, 0.020, outer_steps=20)
    for buf in (st.latency["inner"], st.arrivals["outer"], st.inner_latency_at_outer, st.lateness):
        assert buf.itemsize == 8 and buf.typecode == "d"
