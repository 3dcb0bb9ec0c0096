"""Only this run's nodes drive the loop (f18_sil.ros.identity): a rogue participant on the same ROS domain, with a node
of the same name as ours, injects commands and states stamped with the very step the plant waits for. The run must be
bit for bit the core's, every injected message refused and counted; a rogue that keeps injecting ends the run
ABORTED; a rogue that announces itself as one of our roles stops the run from starting."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from f18_sil.bag import read_bag
from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate
from f18_sil.core.wire_units import as_recorded
from f18_sil.ros import identity
from f18_sil.ros.launch import domain_lease, prepare_run

SETTING = ["uncertainty.factor=0.7"]

pytestmark = pytest.mark.skipif(bool(identity.unavailable()), reason=identity.unavailable() or "")


def _graph_with_rogue(tmp_path, n_inject: int, duration_s: float = 3.0, plant_params: dict | None = None,
                      announce_as_inner: bool = False, stride: int = 1, intra_process: bool = False):
    """The graph in one executor and a rogue on a context (a DDS participant) of its own. From the plant's start,
    at every ``stride``-th turn of the loop until ``n_inject`` of each are sent, the rogue publishes a surface_cmd
    (to the plant) and a state block (to the inner node) stamped with the plant's current step, with values that
    would change the run. With ``intra_process`` the graph's loop topics go within its process (f18_sil.ros.intra,
    as ``launch --composed``): the rogue then has no reader until the plant's scan finds it and counts its messages.
    Returns (plant, inner, recorder, bag dir, messages sent per topic)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from f18_sil.ros import interfaces as itf
    from f18_sil.ros.intra import IntraProcess
    from f18_sil.ros.run import close_graph, graph_nodes, spin_graph_once

    scen = sc.load("paper-fc1-turn", [f"duration_s={duration_s}"] + SETTING)
    setup = prepare_run(scen, tmp_path, run_id="rogue")
    args = ["--ros-args", "-r", "__ns:=/f18", "--params-file", str(setup.params_file)]
    pp = [Parameter(k, Parameter.Type.INTEGER, v) for k, v in (plant_params or {}).items()]
    sent = {"surface_cmd": 0, "state": 0}
    with domain_lease() as domain:
        ctx, rogue_ctx = rclpy.Context(), rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        rclpy.init(context=rogue_ctx, domain_id=domain)
        rogue = rclpy.create_node("inner", namespace="/f18", context=rogue_ctx)  # our inner node's very name
        r_surface = rogue.create_publisher(itf.TOPICS["surface_cmd"][0], "surface_cmd", itf.LOCKSTEP_QOS)
        r_state = rogue.create_publisher(itf.TOPICS["state"][0], "state", itf.LOCKSTEP_QOS)
        if announce_as_inner:
            r_ready = rogue.create_publisher(itf.TOPICS["ready"][0], "ready", itf.STATUS_QOS)
            r_ready.publish(itf.TOPICS["ready"][0](data=json.dumps(identity.announcement("inner", rogue,
                                                                                         [r_surface]))))
        ex, nodes = EventsExecutor(context=ctx), {}
        intra = IntraProcess() if intra_process else None
        graph_nodes(setup.manifest, args, ctx, ex, nodes, plant_overrides=pp, intra=intra)
        readers = 1 if intra_process else 2  # the plant's sentinel; over DDS the plant (inner) and the recorder
        rec = nodes["recorder"]
        plant, turn, t_end = nodes["plant"], 0, time.monotonic() + 180
        rows = np.zeros((2, len(itf.LABELS["state"])))
        while not (plant.end_state and rec.complete()) and time.monotonic() < t_end:
            if intra is None:
                ex.spin_once(timeout_sec=0.05)
            else:
                spin_graph_once(ex, intra, 0.05)
            turn += 1
            if not plant.started or plant.end_state or turn % stride:
                continue
            k = plant.stepper.k  # the step whose commands the plant waits for
            if sent["surface_cmd"] < n_inject and r_surface.get_subscription_count() >= readers:
                r_surface.publish(itf.surface_msg(k * plant.dt_ns, [0.3, -0.3, 0.3]))
                sent["surface_cmd"] += 1
            if sent["state"] < n_inject and k % 2 == 0 and r_state.get_subscription_count() >= readers:
                rows[:, 1] = k - 1, k
                rows[:, 2] = 100.0  # V [m/s]: far from the run's own state
                r_state.publish(itf.block_array("state", rows))
                sent["state"] += 1
        close_graph(nodes, ex)
        rogue.destroy_node()
        rclpy.try_shutdown(context=ctx)
        rclpy.try_shutdown(context=rogue_ctx)
    return plant, nodes["inner"], rec, setup.bag_dir, sent, scen


def test_rogue_commands_and_states_leave_the_run_unchanged_bit_for_bit(tmp_path):
    plant, inner, rec, bag, sent, scen = _graph_with_rogue(tmp_path, n_inject=40, stride=3)
    assert plant.end_state == "COMPLETED", plant.end_reason
    assert sent == {"surface_cmd": 40, "state": 40}
    core = as_recorded(simulate(scen.config, "multirate"))
    s = read_bag(bag).series
    np.testing.assert_array_equal(s["x"], core.x)  # bit for bit: not one injected message was used
    np.testing.assert_array_equal(s["delta_rad"], core.delta_rad)
    # every injected message refused, counted where it arrived, and named by its publisher
    summary = plant.foreign_summary()
    assert plant.refused_total == 40 and inner.refused_total == 40
    assert rec.refused == {"/f18/surface_cmd": 40, "/f18/state": 40}
    (gid_s, e_s), = [(g, e) for g, e in summary["publishers"].items() if e["topic"] == "/f18/surface_cmd"]
    assert e_s["messages"] == 40 and gid_s not in plant.announced.gids.values()
    # the rogue's state publisher was seen on the graph, named; the plant counts its messages from the scan that
    # found it on (twice a second: on a fast host all 40 may have gone before)
    (e_x,) = [e for e in summary["publishers"].values() if e["topic"] == "/f18/state"]
    assert e_x["node"] == "/f18/inner" and 0 <= e_x["messages"] <= 40
    assert read_bag(bag).end_state == "COMPLETED"


def test_composed_within_the_process_a_rogue_reaches_no_node_and_is_counted(tmp_path):
    """Composed, loop topics within the process: the rogue's messages reach neither the plant, the inner node nor the
    recorder (they have no DDS reader of those topics); the plant finds the rogue on the graph and counts what it
    sends from then on."""
    plant, inner, rec, bag, sent, scen = _graph_with_rogue(tmp_path, n_inject=40, duration_s=20.0,
                                                           intra_process=True)
    assert plant.end_state == "COMPLETED", plant.end_reason
    assert sent["surface_cmd"] == 40 and sent["state"] >= 1
    core = as_recorded(simulate(scen.config, "multirate"))
    s = read_bag(bag).series
    np.testing.assert_array_equal(s["x"], core.x)
    np.testing.assert_array_equal(s["delta_rad"], core.delta_rad)
    assert plant.refused_total == 0 and inner.refused_total == 0 and rec.refused == {}
    summary = plant.foreign_summary()
    (e_s,) = [e for e in summary["publishers"].values() if e["topic"] == "/f18/surface_cmd"]
    assert e_s["node"] == "/f18/inner" and 1 <= e_s["messages"] <= 40  # the sentinel's reader is BEST_EFFORT


def test_a_rogue_that_keeps_injecting_ends_the_run_aborted(tmp_path):
    plant, _, _, _, sent, _ = _graph_with_rogue(tmp_path, n_inject=400, plant_params={"max_foreign_messages": 50},
                                                duration_s=10.0)
    assert plant.end_state == "ABORTED"
    assert "max_foreign_messages = 50" in plant.end_reason and "/f18/" in plant.end_reason, plant.end_reason
    assert sent["surface_cmd"] > 50


def test_a_rogue_announcing_one_of_our_roles_stops_the_run_from_starting(tmp_path):
    plant, _, _, _, sent, _ = _graph_with_rogue(tmp_path, n_inject=0, announce_as_inner=True)
    assert plant.end_state == "ABORTED" and not plant.started
    assert "refused to start" in plant.end_reason and "/f18/surface_cmd: two publishers announced as inner" \
        in plant.end_reason, plant.end_reason


def test_composed_within_the_process_a_rogue_that_keeps_injecting_ends_the_run_aborted(tmp_path):
    plant, _, _, _, sent, _ = _graph_with_rogue(tmp_path, n_inject=2000, plant_params={"max_foreign_messages": 50},
                                                duration_s=60.0, intra_process=True)
    assert plant.end_state == "ABORTED"
    assert "max_foreign_messages = 50" in plant.end_reason and "/f18/" in plant.end_reason, plant.end_reason
    assert sent["surface_cmd"] > 50
