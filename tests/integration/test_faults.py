"""Faults in a running graph (real nodes in one executor, in-process): each ends the run in a defined state, named,
with the bag closed and marked. The fast regression subset of scripts/fault_campaign.py."""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
import yaml

from f18_sil.bag import bag_metrics, read_bag, scan
from f18_sil.core import scenario as sc
from f18_sil.ros.launch import domain_lease, prepare_run

SETTING = ["uncertainty.factor=0.7"]


def run_with_fault(tmp_path, fault, at_step: int = 100, plant_params: dict | None = None, duration_s: float = 5.0,
                   real_time_factor: float = 0.0):
    """The graph in one executor; at plant step ``at_step`` apply ``fault`` (remove_inner, nan_state). Returns
    (plant node, recorder node, bag dir, the plant step at which the fault was applied)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from f18_sil.ros.run import close_graph, graph_nodes

    scen = sc.load("paper-fc1-turn", [f"duration_s={duration_s}"] + SETTING)
    setup = prepare_run(scen, tmp_path, run_id="fault")
    args = ["--ros-args", "-r", "__ns:=/f18", "--params-file", str(setup.params_file)]
    pp = [Parameter("real_time_factor", Parameter.Type.DOUBLE, float(real_time_factor))]
    for k, v in (plant_params or {}).items():
        pp.append(Parameter(k, Parameter.Type.DOUBLE if isinstance(v, float) else Parameter.Type.INTEGER, v))
    with domain_lease() as domain:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        ex, nodes = EventsExecutor(context=ctx), {}
        graph_nodes(setup.manifest, args, ctx, ex, nodes, plant_overrides=pp)
        rec = nodes["recorder"]
        plant, done, k_fault, t_end = nodes["plant"], False, -1, time.monotonic() + 120
        while not (plant.end_state and rec.complete()) and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=min(0.05, plant.next_due_s()))
            plant.rt_poll()
            if not done and plant.stepper.k >= at_step:
                if fault == "remove_inner":
                    ex.remove_node(nodes["inner"])
                elif fault == "nan_state":
                    plant.stepper.x = plant.stepper.x.copy()
                    plant.stepper.x[10] = math.nan  # q
                done, k_fault = True, plant.stepper.k
        close_graph(nodes, ex)
        rclpy.try_shutdown(context=ctx)
    return plant, rec, setup.bag_dir, k_fault


def _assert_marked_aborted(bag_dir) -> None:
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["end_state"] == "ABORTED"
    assert scan(bag_dir).kind == "COMPLETE"  # the file is intact; the run it holds was aborted
    c = read_bag(bag_dir)
    assert c.end_state == "ABORTED" and bag_metrics(c)["diverged"] is True


def test_missing_command_in_lockstep_aborts_on_the_steady_clock_watchdog(tmp_path):
    """The inner node disappears after 100 steps: the plant stops at the first step that needs its command (lockstep:
    it never steps on without it) and its steady-clock watchdog ends the run ABORTED, naming that step and the
    missing topic. How soon is a wall-clock figure (scripts/fault_campaign.py), not asserted here."""
    plant, _, bag, k_fault = run_with_fault(tmp_path, "remove_inner", plant_params={"lockstep_timeout_s": 1.0})
    assert plant.end_state == "ABORTED"
    k = plant.stepper.k
    assert k_fault <= k <= k_fault + 2  # the next inner step (n_inner = 2) at the latest
    assert f"step {k} " in plant.end_reason and "no surface_cmd within lockstep_timeout_s = 1.0 s" in plant.end_reason
    _assert_marked_aborted(bag)


def test_stale_command_in_real_time_is_held_then_aborts(tmp_path):
    """Real time x1: the inner node disappears; its last command is held for max_held_steps, then ABORTED. The limit
    (0.5 s) is well above the stalls of a shared host (over 100 ms seen), so that only the removal can end the run."""
    plant, _, bag, k_fault = run_with_fault(tmp_path, "remove_inner", plant_params={"max_held_steps": 500},
                                            real_time_factor=1.0, duration_s=3.0)
    assert plant.end_state == "ABORTED"
    assert "surface_cmd stale" in plant.end_reason and "max_held_steps = 500" in plant.end_reason
    # the last command (stamped at most 2 steps before the removal) held for 500 steps, then the end
    assert k_fault < plant.stepper.k <= k_fault + 500 + 2, (k_fault, plant.stepper.k)
    _assert_marked_aborted(bag)


def test_non_finite_state_aborts_at_once_naming_the_component(tmp_path):
    """A nan in the plant state (a numerical fault): the plant refuses to publish it and ends the run at that step,
    without waiting for the watchdog."""
    plant, _, bag, k_fault = run_with_fault(tmp_path, "nan_state")
    assert plant.end_state == "ABORTED"
    assert "non-finite state component(s)" in plant.end_reason
    assert plant.stepper.k <= k_fault + 1  # at the step of the fault, not after the watchdog
    _assert_marked_aborted(bag)
    x = read_bag(bag).series["x"]
    assert np.all(np.isfinite(x))  # the bad state never reached the bag


@pytest.mark.parametrize("override, field", [
    ("inner.tau_s=0.001", "inner.tau_s"),  # below two inner periods
    ("outer.k_v0=100", "outer.(k_v2*k_v1)"),  # s^3 + k_v2 s^2 + k_v1 s + k_v0 not Hurwitz
    ("actuators.stabilator_min_deg=20", "actuators.stabilator"),  # min above max
])
def test_bad_values_are_rejected_before_anything_starts(override, field):
    with pytest.raises(sc.ScenarioError, match=field.replace("(", r"\(").replace(")", r"\)").replace("*", r"\*")):
        sc.load("paper-fc1-turn", [override])


@pytest.mark.parametrize("topic, fault, param, expect", [
    ("surface_cmd", "duplicate", None, "COMPLETED"),  # keyed on the step index: a second copy changes nothing
    ("surface_cmd", "delay", 0.003, "COMPLETED"),  # a delay below the timeout only slows the lockstep
    ("omega_v_cmd", "reorder", "thrust_rate_cmd", "COMPLETED"),  # the outer's two commands in the other order
    ("surface_cmd", "drop", None, "ABORTED"),  # a lost command: the watchdog names the step
])
def test_message_faults_change_nothing_or_abort_naming_the_step(tmp_path, topic, fault, param, expect):
    from rclpy.parameter import Parameter

    from f18_sil.core.closed_loop import simulate
    from f18_sil.core.wire_units import as_recorded
    from f18_sil.ros.faultproxy import run_with_message_fault

    scen = sc.load("paper-fc1-turn", ["duration_s=0.6"] + SETTING)
    setup = prepare_run(scen, tmp_path, run_id=f"msg-{fault}")
    with domain_lease() as domain:
        state, reason, nodes = run_with_message_fault(
            setup.manifest, setup.params_file, topic, fault, onset_step=200, param=param, domain_id=domain,
            plant_overrides=[Parameter("lockstep_timeout_s", Parameter.Type.DOUBLE, 1.0)])
    assert state == expect, reason
    c = read_bag(setup.bag_dir)
    if expect == "COMPLETED":
        core = as_recorded(simulate(scen.config, "multirate"))
        np.testing.assert_array_equal(c.series["x"], core.x)  # bit for bit the clean run
        np.testing.assert_array_equal(c.series["delta_rad"], core.delta_rad)
    else:
        assert nodes["proxy"].dropped == [200]
        assert "step 200 " in reason and "no surface_cmd" in reason


def test_a_missing_node_fails_fast_at_start_up_naming_it(tmp_path):
    """No outer node (as if its QoS did not match): the plant never starts and ends ABORTED after start_timeout_s,
    naming who is not ready; the bag says so and holds no step."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from f18_sil.bag import BagError
    from f18_sil.ros.nodes import NODE_CLASSES, PlantNode
    from f18_sil.ros.recorder import RecorderNode

    scen = sc.load("paper-fc1-turn", ["duration_s=1"] + SETTING)
    setup = prepare_run(scen, tmp_path, run_id="nostart")
    args = ["--ros-args", "-r", "__ns:=/f18", "--params-file", str(setup.params_file)]
    sim = [Parameter("use_sim_time", Parameter.Type.BOOL, True)]
    with domain_lease() as domain:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        nodes = [NODE_CLASSES[r](context=ctx, cli_args=args, parameter_overrides=sim) for r in ("reference", "inner")]
        plant = PlantNode(context=ctx, cli_args=args, parameter_overrides=[
            Parameter("start_timeout_s", Parameter.Type.DOUBLE, 2.0)])
        rec = RecorderNode(setup.bag_dir, "nostart", setup.manifest, 1_000_000, setup.manifest["expected_counts"],
                           context=ctx, parameter_overrides=sim)
        ex = EventsExecutor(context=ctx)
        for n in [*nodes, plant, rec]:
            ex.add_node(n)
        t0 = time.monotonic()
        while not (plant.end_state and rec.complete()) and time.monotonic() - t0 < 30:
            ex.spin_once(timeout_sec=0.05)
        waited = time.monotonic() - t0
        rec.close()
        for n in [*nodes, plant, rec]:
            n.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
    assert plant.end_state == "ABORTED" and re.search(r"not ready: \[[^]]*'outer'", plant.end_reason)
    assert "incompatible QoS" in plant.end_reason and waited >= 2.0  # not before start_timeout_s
    with pytest.raises(BagError, match="EMPTY"):
        read_bag(setup.bag_dir)


def test_a_frozen_clock_stops_the_run_within_one_outer_period_naming_the_step(tmp_path):
    """/clock stops at step 200 (the plant keeps running): the reference no longer produces its blocks, the outer
    law waits for them, and the plant's watchdog ends the run at the next outer step, naming what is missing."""
    from rclpy.parameter import Parameter

    from f18_sil.ros.faultproxy import run_with_message_fault

    scen = sc.load("paper-fc1-turn", ["duration_s=1"] + SETTING)
    setup = prepare_run(scen, tmp_path, run_id="freeze")
    with domain_lease() as domain:
        state, reason, nodes = run_with_message_fault(
            setup.manifest, setup.params_file, "/clock", "freeze", onset_step=200, domain_id=domain,
            plant_overrides=[Parameter("lockstep_timeout_s", Parameter.Type.DOUBLE, 1.0)])
    assert state == "ABORTED", reason
    k = int(re.findall(r"step (\d+)", reason)[0])
    assert nodes["proxy"].dropped[0] == 200 and 200 <= k <= 220 and "thrust_rate_cmd" in reason
