"""The ROS 2 graph: real nodes in-process (one executor) against the core's multirate run, bag contents, replay,
the multi-process launcher, and two launches at once. Each test leases its own ROS domain."""

import json
import os
import re
import resource
import shlex
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from f18_sil.bag import bag_metrics, read_bag
from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate
from f18_sil.core.metrics import metrics_of_run
from f18_sil.core.wire_units import STATE_SCALE, as_recorded
from f18_sil.ros.launch import RT_PRIORITY_LOCKSTEP, domain_lease, prepare_run, rt_priority_allowed
from f18_sil.ros.run import run_composed
from f18_sim.core.engine import thrust_available
from f18_sim.core.eom import Plant

SETTING = ["uncertainty.factor=0.7", "inner.omega_v_dot_source=foh"]


def _composed_run(scen, tmp_path, run_id, engine="fast"):  # type: ignore[no-untyped-def]
    """``scen`` through the composed graph, recorded in ``tmp_path``, and the same scenario in the core: (the bag's
    contents, the core's run as its bag reads back: f18_sil.core.wire_units.as_recorded); the graph's run must have
    completed."""
    setup = prepare_run(scen, tmp_path, run_id=run_id, engine=engine)
    with domain_lease() as domain:
        state, reason, _ = run_composed(setup.manifest, setup.params_file, domain_id=domain)
    assert state == "COMPLETED", reason
    return read_bag(setup.bag_dir), as_recorded(simulate(scen.config, "multirate", engine))


@pytest.fixture(scope="module", params=[True, False], ids=["intra-process", "over-dds"])
def composed(tmp_path_factory, request):
    """12 s of the FC1 turn (10 s of trim, 2 s of the maneuver) through the composed graph, recorded: its loop topics
    within the process (f18_sil.ros.intra, the default), and over DDS as between processes."""
    scen = sc.load("paper-fc1-turn", ["duration_s=12"] + SETTING)
    setup = prepare_run(scen, tmp_path_factory.mktemp("bags"), run_id="composed-12s")
    with domain_lease() as domain:
        state, reason, _ = run_composed(setup.manifest, setup.params_file, domain_id=domain,
                                        intra_process=request.param)
    truth = simulate(scen.config, "multirate")
    return {"setup": setup, "scen": scen, "state": state, "reason": reason, "bag": read_bag(setup.bag_dir),
            "core": as_recorded(truth), "truth": truth}


def test_lockstep_graph_equals_core_multirate(composed):
    assert composed["state"] == "COMPLETED", composed["reason"]
    s, core = composed["bag"].series, composed["core"]
    assert s["x"].shape == core.x.shape == (12001, 13)
    # the same discrete law on the same inputs: equal to 1e-9 in every state (measured: bit-identical)
    np.testing.assert_allclose(s["x"], core.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(s["delta_rad"], core.delta_rad, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s["X1r_ft"], core.X1r_ft, rtol=0, atol=1e-9)
    assert np.max(np.abs(core.x[-1, 9:12])) > 1e-3  # the maneuver had started: a non-trivial comparison


def test_bag_metrics_equal_in_process_metrics(composed):
    assert bag_metrics(composed["bag"]) == metrics_of_run(composed["core"])


def test_bag_topics_counts_and_stamps(composed):
    c = composed["bag"]
    n = 12000
    # state: a block per inner step (500 Hz) holding every plant step; /clock, odom, outer_state at 50 Hz;
    # reference: a block per outer period (50 Hz), one period ahead
    assert c.counts["/f18/state"] == n // 2 + 1 and c.counts["/f18/surface_cmd"] == n // 2 + 1
    for topic in ("/clock", "/f18/odom", "/f18/outer_state", "/f18/reference", "/f18/omega_v_cmd",
                  "/f18/thrust_rate_cmd"):
        assert c.counts[topic] == n // 20 + 1, topic
    assert c.topics["/f18/odom"] == "nav_msgs/msg/Odometry"
    assert c.topics["/f18/surface_cmd"] == "sensor_msgs/msg/JointState"
    np.testing.assert_array_equal(c.series["t_s"], np.arange(n + 1) * 1e-3)
    from mcap.reader import make_reader

    with open(c.path, "rb") as f:
        r = make_reader(f)
        assert r.get_header().profile == "ros2"
        summary = r.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {ch.message_encoding for ch in summary.channels.values()} == {"cdr"}
        assert all("offered_qos_profiles" in ch.metadata for ch in summary.channels.values())
        stamps = {}
        for _, ch, m in r.iter_messages(topics=["/f18/surface_cmd", "/f18/omega_v_cmd", "/f18/state",
                                                "/f18/reference"]):
            stamps.setdefault(ch.topic, []).append(m.log_time)
    # sim-time stamps: a command's own step; a state block's last row (its sample); a reference block's first row
    assert np.all(np.diff(stamps["/f18/surface_cmd"]) == 2_000_000)  # 2 ms apart, sim time
    assert np.all(np.diff(stamps["/f18/state"]) == 2_000_000)
    assert np.all(np.diff(stamps["/f18/omega_v_cmd"]) == 20_000_000)
    assert np.all(np.diff(sorted(stamps["/f18/reference"])) == 20_000_000) and stamps["/f18/reference"][0] == 0


def test_odom_and_clock_hold_their_own_step(composed):
    """/clock and odom of an outer step go out once that step's commands arrived (PlantNode._publish_clock_odom),
    while the plant is still at that step: each holds the state of its own stamp, not of a later step. In SI
    (REP 103), checked against the core's state converted by hand (1 ft = 0.3048 m): position and body rates,
    speed against |body velocity|, all to 1e-12 relative."""
    from rclpy.serialization import deserialize_message
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    from f18_sil.ros import interfaces as itf
    from f18_sil.ros.replay import iter_raw

    c = composed["bag"]
    x = composed["truth"].x
    odom, clock = [], []
    for topic, _, _, raw in iter_raw(c.path, ["/f18/odom", "/clock"]):
        (odom if topic == "/f18/odom" else clock).append(raw)
    assert len(odom) == len(clock) == 12000 // 20 + 1
    ks = []
    for raw in odom:
        m = deserialize_message(raw, Odometry)
        k = itf.from_time_msg(m.header.stamp) // 1_000_000
        p, w, v = m.pose.pose.position, m.twist.twist.angular, m.twist.twist.linear
        assert (m.header.frame_id, m.child_frame_id) == ("map_ned", "base_link_frd")
        np.testing.assert_allclose([p.x, p.y, p.z], x[k, 0:3] * 0.3048, rtol=1e-12, atol=0)
        np.testing.assert_allclose([w.x, w.y, w.z], x[k, 9:12], rtol=0, atol=1e-12)
        assert abs(np.hypot(np.hypot(v.x, v.y), v.z) - x[k, 3] * 0.3048) <= 1e-12 * x[k, 3]
        ks.append(k)
    assert ks == list(range(0, 12001, 20))
    clock_k = [itf.from_time_msg(deserialize_message(r, Clock).clock) // 1_000_000 for r in clock]
    assert clock_k == ks


def test_bag_describes_itself(composed):
    c, setup = composed["bag"], composed["setup"]
    run = c.metadata["f18_sil.run"]
    assert run["run_id"] == "composed-12s" and yaml.safe_load(run["scenario_yaml"])["duration_s"] == 12.0
    assert json.loads(run["params_json"])["name"] == "FC1"
    assert c.metadata["f18_sil.end"]["end_state"] == "COMPLETED"
    meta = yaml.safe_load((setup.bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["relative_file_paths"] == ["composed-12s_0.mcap"]
    assert meta["custom_data"]["end_state"] == "COMPLETED"
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts["/f18/state"] == 6001  # blocks of the 12001 plant steps, one per inner step


def test_the_bag_has_rosbag2_jazzys_layout(composed):
    """What `ros2 bag info` / `ros2 bag play` (rosbag2 Jazzy) read: metadata.yaml passes the strict version-9 reader
    (tests/unit/test_rosbag2_layout.py); the MCAP holds rosbag2's own ``rosbag2`` metadata record with the same
    metadata, and every channel its QoS sequence and the type hash the metadata gives, with counts equal to the
    MCAP's statistics."""
    from mcap.reader import make_reader

    from tests.unit.test_rosbag2_layout import qos_problems, rosbag2_v9_problems

    setup, c = composed["setup"], composed["bag"]
    meta = yaml.safe_load((setup.bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert rosbag2_v9_problems(meta) == []
    assert yaml.safe_load(c.metadata["rosbag2"]["serialized_metadata"]) == meta
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in meta["topics_with_message_count"]}
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    with open(c.path, "rb") as f:
        summary = make_reader(f).get_summary()
    for cid, ch in summary.channels.items():
        assert qos_problems(yaml.safe_load(ch.metadata["offered_qos_profiles"]), ch.topic) == []
        assert ch.metadata["topic_type_hash"] == hashes[ch.topic]
        assert summary.statistics.channel_message_counts.get(cid, 0) == counts[ch.topic]
    assert hashes["/clock"] != hashes["/f18/state"]  # each type its own hash


def test_replayed_and_rerecorded_bag_holds_the_same_messages(composed, tmp_path):
    import rclpy
    from rclpy.experimental import EventsExecutor

    from f18_sil.ros.recorder import RecorderNode
    from f18_sil.ros.replay import iter_raw

    src = composed["setup"].bag_dir
    expected = {t: n for t, n in composed["bag"].counts.items() if not t.endswith("/ready")}
    with domain_lease() as domain:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        rec = RecorderNode(tmp_path / "again", "again", {}, 1_000_000, expected, context=ctx)
        ex = EventsExecutor(context=ctx)
        ex.add_node(rec)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        proc = subprocess.Popen([sys.executable, "-m", "f18_sil.cli", "replay", str(src), "--rate", "0",
                                 "--wait-subscribers", "60"], env=env)
        t_end = time.monotonic() + 120
        while not rec.complete() and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        rec.close()
        assert proc.wait(timeout=60) == 0
        rec.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
    from rclpy.serialization import deserialize_message

    from f18_sil.ros.replay import _msg_class

    def msgs(bag):
        """topic -> [(log time, message)], deserialized: the transport may re-pad a CDR buffer's tail."""
        out = {}
        for topic, tname, log_ns, raw in iter_raw(bag):
            if not topic.endswith("/ready"):
                out.setdefault(topic, []).append((log_ns, deserialize_message(bytes(raw), _msg_class(tname))))
        return out

    a, b = msgs(src), msgs(tmp_path / "again")
    assert set(a) == set(b)
    for t in a:
        key = lambda m: m[0]  # noqa: E731
        assert len(a[t]) == len(b[t]), t
        assert all(x == y for x, y in zip(sorted(a[t], key=key), sorted(b[t], key=key))), t


def test_composed_within_the_process_a_tool_outside_sees_every_loop_message(tmp_path):
    """The composed graph's loop topics go within its process (f18_sil.ros.intra), and still to DDS for a reader
    outside it: a tool on a participant of its own, matched before the run, gets every state block and every
    surface command, byte for byte what the bag holds."""
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from f18_sil.ros import interfaces as itf
    from f18_sil.ros.replay import iter_raw

    scen = sc.load("paper-fc1-turn", ["duration_s=1"] + SETTING)
    setup = prepare_run(scen, tmp_path, run_id="tool")
    got: dict[str, list[bytes]] = {"/f18/state": [], "/f18/surface_cmd": []}
    with domain_lease() as domain:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        tool = rclpy.create_node("tool", context=ctx)
        for topic in got:
            tool.create_subscription(itf.TOPICS[topic.rsplit("/", 1)[-1]][0], topic, got[topic].append,
                                     itf.LOCKSTEP_QOS, raw=True)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(tool)
        stop = threading.Event()
        spinner = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.02) for _ in iter(stop.is_set, True)])
        spinner.start()
        try:
            state, reason, _ = run_composed(setup.manifest, setup.params_file, domain_id=domain)
            # each topic comes in on its own reader: the last surface commands may still be on their way when
            # the last state block is in
            t_end = time.monotonic() + 30
            while (any(len(got[t]) < setup.manifest["expected_counts"][t] for t in got)
                   and time.monotonic() < t_end):
                time.sleep(0.02)
        finally:
            stop.set()
            spinner.join()
            tool.destroy_node()
            rclpy.try_shutdown(context=ctx)
    assert state == "COMPLETED", reason
    in_bag: dict[str, list[bytes]] = {t: [] for t in got}
    for topic, _, _, raw in iter_raw(setup.bag_dir):
        if topic in in_bag:
            in_bag[topic].append(bytes(raw))
    assert len(in_bag["/f18/state"]) == setup.manifest["expected_counts"]["/f18/state"] == 501
    assert got == in_bag


def _launch_cmd(tmp_path, tag, extra, args=()):
    return [sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--set", "duration_s=2", "--bag-dir",
            str(tmp_path / tag), "--timeout", "120"] + sum((["--set", s] for s in extra), []) + list(args)


def _launch(tmp_path, tag, extra, args=(), env=None):
    cmd = _launch_cmd(tmp_path, tag, extra, args)
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=None if env is None else {**os.environ, **env})


#: what a lockstep launch's loop runs at by default (f18_sil.ros.launch.RT_PRIORITY_LOCKSTEP): time-shared where
#: the OS refuses SCHED_FIFO
DEFAULT_SCHEDULING = ("time-shared" if rt_priority_allowed(RT_PRIORITY_LOCKSTEP)
                      else f"SCHED_FIFO {RT_PRIORITY_LOCKSTEP}")


def _check_launch(proc, tmp_path, tag, extra, scheduling=DEFAULT_SCHEDULING):
    """The launch ended well, with the core's run in its bag, the scheduling its plant reported (the results do not
    depend on it), its progress, metrics and no scratch files left."""
    out, _ = proc.communicate(timeout=180)
    assert proc.returncode == 0, out
    bag = next((tmp_path / tag).iterdir())
    contents = read_bag(bag)
    assert contents.loop_stats["scheduling"] == scheduling
    assert f"lockstep, {scheduling})" in out, out
    core = as_recorded(simulate(sc.load("paper-fc1-turn", ["duration_s=2"] + extra).config, "multirate"))
    np.testing.assert_allclose(contents.series["x"], core.x, rtol=0, atol=1e-9)
    assert contents.counts["/f18/state"] == 1001  # 2001 steps in 500 Hz blocks: no message from the other launch
    assert re.search(r": 100% \(2/2 sim s\)", out), out  # the launcher's progress, as a log gets it
    assert not (bag / ".launch").exists()  # the launch's own scratch files (manifest, progress) are gone
    assert json.loads((bag / "metrics.json").read_text()) == metrics_of_run(core)
    return out


def test_a_launch_with_the_executors_delivery_equals_the_core(tmp_path):
    """``F18_LOOP_DELIVERY=executor``: the loop inputs of the nodes' own processes handed to rclpy's executor
    instead of taken in Fast DDS's receive thread (f18_sil.ros.delivery, the default); the same run bit for bit."""
    _check_launch(_launch(tmp_path, "x", SETTING, env={"F18_LOOP_DELIVERY": "executor"}), tmp_path, "x", SETTING)


def test_two_multiprocess_launches_at_once_do_not_see_each_other(tmp_path):
    """Each node its own process, as ros2 run starts it (the loop inputs taken in Fast DDS's receive threads:
    f18_sil.ros.delivery); two launches side by side with different settings."""
    a_set, b_set = SETTING, ["uncertainty.factor=1.2"]
    a, b = _launch(tmp_path, "a", a_set), _launch(tmp_path, "b", b_set)
    out_a = _check_launch(a, tmp_path, "a", a_set)
    out_b = _check_launch(b, tmp_path, "b", b_set)
    dom = [line.split("ROS_DOMAIN_ID=")[1].split(",")[0] for line in (out_a + out_b).splitlines()
           if "ROS_DOMAIN_ID=" in line]
    assert len(dom) == 2 and dom[0] != dom[1]


def test_a_launch_at_rt_priority_0_runs_its_loop_time_shared_and_equals_the_core(tmp_path):
    """``--rt-priority 0`` in lockstep: the plant reports its loop time-shared, and the run is the core's bit for bit
    (as every other launch here, at the default SCHED_FIFO 1 where the OS grants it)."""
    _check_launch(_launch(tmp_path, "f", SETTING, ["--rt-priority", "0"]), tmp_path, "f", SETTING,
                  scheduling="time-shared")


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("capsh") is None
                    or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] > 0,
                    reason="needs root (whose CAP_SYS_NICE capsh drops), capsh and RLIMIT_RTPRIO 0")
def test_where_sched_fifo_is_refused_the_default_goes_on_time_shared_in_silence_and_an_asked_one_says_why(tmp_path):
    """Without CAP_SYS_NICE (capsh drops it) and no RLIMIT_RTPRIO: the lockstep default runs time-shared, said only by
    the loop timing line; ``--rt-priority 1`` asked for says in one line why it is not granted; both equal the core."""
    outs = {}
    for tag, args in (("d", []), ("e", ["--rt-priority", "1"])):
        cmd = " ".join(shlex.quote(w) for w in _launch_cmd(tmp_path, tag, SETTING, args))
        proc = subprocess.Popen(["capsh", "--drop=cap_sys_nice", "--", "-c", f"exec {cmd}"], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        outs[tag] = _check_launch(proc, tmp_path, tag, SETTING, scheduling="time-shared")
    assert "refused" not in outs["d"] and "priority" not in outs["d"], outs["d"]
    assert "SCHED_FIFO priority 1 refused (Operation not permitted" in outs["e"], outs["e"]
    assert "the nodes run time-shared (the same results, a slower loop)" in outs["e"], outs["e"]


@pytest.mark.parametrize("layout", [["--composed"], ["--composed", "--composed-over-dds"]],
                         ids=["composed", "composed-over-dds"])
def test_composed_launch_both_ways_equals_the_core(tmp_path, layout):
    """``launch --composed``: the loop within the process (the default) or over DDS; the same bag either way."""
    _check_launch(_launch(tmp_path, "c", SETTING, layout), tmp_path, "c", SETTING, scheduling="time-shared")


def test_composed_over_dds_without_composed_is_refused(tmp_path):
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--composed-over-dds",
                        "--bag-dir", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--composed-over-dds needs --composed" in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_bad_parameter_is_refused_before_anything_starts(tmp_path):
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--set", "inner.L_p=-1",
                        "--bag-dir", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "inner.L_p = -1 is out of range" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_node_refuses_a_bad_ros_parameter_override():
    """A node started as ros2 run would, with a bad -p override: exit 2 and a message naming the parameter."""
    with domain_lease() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        r = subprocess.run([sys.executable, "-c", "import sys; from f18_sil.ros.entry import inner_main; "
                            "sys.exit(inner_main())", "--ros-args", "-p", "inner.mu1:=1.5"],
                           capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 2, r.stderr
    assert "inner.mu1" in r.stderr


def test_ros_parameters_are_read_only_after_start_up():
    """A node reads its parameters once: `ros2 param set` (set_parameters) is refused, not accepted and ignored."""
    import rclpy
    from rclpy.parameter import Parameter

    from f18_sil.ros.nodes import NODE_CLASSES

    with domain_lease() as domain:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        try:
            for role in ("plant", "inner"):
                node = NODE_CLASSES[role](context=ctx)
                names = ["outer.accel_source" if role == "plant" else "inner.L_p", "engine"]
                names += ["lockstep_timeout_s"] if role == "plant" else ["inject_nan_command_at_step"]
                for name in names:
                    value = node.get_parameter(name).value
                    res = node.set_parameters([Parameter(name, value=value)])[0]
                    assert not res.successful and "read-only" in res.reason, (name, res.reason)
                node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)


def test_real_time_run_completes_and_reports_loop_timing(tmp_path):
    """Real time (composed, x1): the run completes with held commands and the bag carries the loop statistics. How
    well 500 Hz holds is a benchmark figure (scripts/bench.py), not asserted here. A command may be held for longer than
    the run (max_held_steps = 2000 > 1000 steps): in real time a held command measures the host's stalls (a shared CPU
    stalls for over 100 ms), and the stale-command limit has its own test (test_faults)."""
    scen = sc.load("paper-fc1-turn", ["duration_s=1"] + SETTING)
    setup = prepare_run(scen, tmp_path, run_id="rt", node_params={"max_held_steps": 2000})
    with domain_lease() as domain:
        state, reason, _ = run_composed(setup.manifest, setup.params_file, domain_id=domain, real_time_factor=1.0)
    assert state == "COMPLETED", reason
    c = read_bag(setup.bag_dir)
    st = c.loop_stats
    assert st["real_time_factor_requested"] == 1.0 and st["wall_s"] >= 0.95  # paced: 1 s took at least ~1 s
    for loop, n in (("inner", 501), ("outer", 51)):
        assert st[loop]["deadlines"] == n and isinstance(st[loop]["missed_deadlines"], int)
        assert st[loop]["latency"]["n"] > 0 and st[loop]["nominal_period_ms"] == pytest.approx(2.0 if loop == "inner"
                                                                                              else 20.0)
    assert c.counts["/f18/state"] == 501 and len(c.series["t_s"]) == 1001 and c.end_state == "COMPLETED"


def test_typed_topics_for_tools_hold_the_core_run_in_si(composed):
    """imu, tracking_error and reference_path (sensor_msgs/Imu, geometry_msgs/Vector3Stamped, nav_msgs/Path), in SI
    and their frames, against the core's run converted by hand (1 ft = 0.3048 m). The specific force against a
    second-order backward difference of the NED velocity over the two plant steps of one held inner command (its
    truncation at dt = 1 ms: about 1e-5 m/s^2) minus gravity, with the body reading rotated into NED by the
    message's own quaternion (q f q*)."""
    from rclpy.serialization import deserialize_message
    from nav_msgs.msg import Path
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import Imu

    from f18_sil.ros import interfaces as itf
    from f18_sil.ros.replay import iter_raw

    core, c, dt = composed["truth"], composed["bag"], 1e-3
    x, ft = core.x, 0.3048
    g_m_s2 = composed["scen"].config.truth.g0_ft_s2 * ft
    V, chi, gam = x[:, 3] * ft, x[:, 4], x[:, 5]
    v_ned = np.column_stack([V * np.cos(gam) * np.cos(chi), V * np.cos(gam) * np.sin(chi), -V * np.sin(gam)])
    got = {"/f18/imu": [], "/f18/tracking_error": [], "/f18/reference_path": [], "/f18/odom": [], "/f18/nav/odom": []}
    for topic, _, _, raw in iter_raw(c.path, list(got)):
        got[topic].append(raw)
    assert len(got["/f18/imu"]) == len(got["/f18/tracking_error"]) == 12000 // 20 + 1
    # without sensors the navigation solution is the truth, with zero covariances
    assert got["/f18/nav/odom"] == got["/f18/odom"]
    worst = 0.0
    for raw in got["/f18/imu"]:
        m = deserialize_message(raw, Imu)
        k = itf.from_time_msg(m.header.stamp) // 1_000_000
        assert m.header.frame_id == "base_link_frd"
        np.testing.assert_allclose([m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z], x[k, 9:12],
                                   rtol=0, atol=1e-12)
        if k < 2:
            continue
        want = (3 * v_ned[k] - 4 * v_ned[k - 1] + v_ned[k - 2]) / (2 * dt) - [0.0, 0.0, g_m_s2]
        q = m.orientation
        u, w = np.array([q.x, q.y, q.z]), q.w
        f = np.array([m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z])
        f_ned = f + 2 * w * np.cross(u, f) + 2 * np.cross(u, np.cross(u, f))  # q f q*
        worst = max(worst, float(np.max(np.abs(f_ned - want))))
    assert worst < 1e-4, worst  # measured: 2.8e-6 m/s^2
    # level trim at t = 0: the accelerometer reads 1 g, upward (FRD z negative)
    m0 = deserialize_message(got["/f18/imu"][0], Imu)
    assert m0.linear_acceleration.z < -0.9 * g_m_s2
    for raw in got["/f18/tracking_error"]:
        m = deserialize_message(raw, Vector3Stamped)
        k = itf.from_time_msg(m.header.stamp) // 1_000_000
        assert m.header.frame_id == "map_ned"
        np.testing.assert_allclose([m.vector.x, m.vector.y, m.vector.z], (x[k, 0:3] - core.X1r_ft[k]) * ft,
                                   rtol=0, atol=1e-9)
    (raw,) = got["/f18/reference_path"]
    path = deserialize_message(raw, Path)
    ks = [itf.from_time_msg(p.header.stamp) // 1_000_000 for p in path.poses]
    assert path.header.frame_id == "map_ned" and ks == list(range(0, 12001, 20))
    np.testing.assert_allclose([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses],
                               core.X1r_ft[ks] * ft, rtol=1e-12, atol=1e-9)


def test_bag_opens_with_the_independent_rosbags_library(composed):
    """rosbags (not our code, not rosbag2's) reads metadata.yaml and the MCAP and decodes every message with its own
    Jazzy type store: what `ros2 bag info` and Foxglove need is there."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(composed["setup"].bag_dir) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/f18/state"] == 6001 and counts["/f18/surface_cmd"] == 6001
        n, last_state = 0, None
        for conn, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            n += 1
            if conn.topic == "/f18/state":
                last_state = msg
        assert n == reader.message_count
    # the last block's last row (its layout: samples x fields) is the final state, in SI as its label says
    rows, cols = (d.size for d in last_state.layout.dim)
    assert last_state.layout.dim[1].label.startswith("t_s,k,x_m,y_m,z_m,V_m_s,")
    assert last_state.layout.dim[1].label.split(",")[14] == "T_N"
    np.testing.assert_array_equal(np.asarray(last_state.data).reshape(rows, cols)[-1, 2:15],
                                  composed["truth"].x[-1] * STATE_SCALE)


def test_lockstep_graph_with_a_command_delay_equals_core(tmp_path):
    """rates.command_delay_steps = 3 (the plant applies each command 3 steps after its state): the graph, where
    the plant runs ahead of the controllers, equals the core's delay line bit for bit, and so do the bag's
    applied deflections (read_bag shifts surface_cmd by the manifest's delay)."""
    scen = sc.load("paper-fc1-turn", ["duration_s=3", "maneuver.t_start_s=0.5", "rates.command_delay_steps=3"]
                   + SETTING)
    setup = prepare_run(scen, tmp_path, run_id="delay3")
    with domain_lease() as domain:
        state, reason, _ = run_composed(setup.manifest, setup.params_file, domain_id=domain)
    assert state == "COMPLETED", reason
    s, core = read_bag(setup.bag_dir).series, as_recorded(simulate(scen.config, "multirate"))
    np.testing.assert_allclose(s["x"], core.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(s["delta_rad"], core.delta_rad, rtol=0, atol=1e-12)
    undelayed = simulate(sc.load("paper-fc1-turn", ["duration_s=3", "maneuver.t_start_s=0.5"] + SETTING).config,
                         "multirate")
    assert np.max(np.abs(undelayed.x[:, 10] - core.x[:, 10])) > 1e-6  # the delay changed the run


def test_bad_rt_priority_is_refused_before_anything_starts(tmp_path):
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--real-time",
                        "--rt-priority", "100", "--bag-dir", str(tmp_path)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "--rt-priority = 100 is out of range" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_grouped_controllers_equal_core(tmp_path):
    """--group outer,inner: the two controller nodes in one process (omega_v_cmd stays in it), the plant, the
    reference and the recorder in theirs; still bit for bit the core's run."""
    out = _check_launch(_launch(tmp_path, "g", SETTING, ["--group", "inner,outer"]), tmp_path, "g", SETTING)
    assert "outer+inner in one process" in out


@pytest.mark.parametrize("group", ["outer", "outer,plant", "inner,inner", "outer,recorder"])
def test_bad_group_is_refused_before_anything_starts(tmp_path, group):
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", "paper-fc1-turn", "--group", group,
                        "--bag-dir", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and f"--group = '{group}' is out of range" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_readable_engine_in_the_graph_equals_the_core(tmp_path):
    """Every node with ``engine = reference`` (the laws run as written, in Python): the bag equals the core's
    multirate run bit for bit, as with the compiled nodes."""
    scen = sc.load("paper-fc1-turn", ["duration_s=3", "maneuver.t_start_s=0.5"] + SETTING)
    contents, core = _composed_run(scen, tmp_path, "readable-3s", "reference")
    s = contents.series
    np.testing.assert_array_equal(s["x"], core.x)
    np.testing.assert_array_equal(s["delta_rad"], core.delta_rad)
    assert np.max(np.abs(core.x[-1, 9:12])) > 1e-3  # the maneuver had started: a non-trivial comparison


def test_the_isa_truth_plant_in_the_graph_equals_the_core(tmp_path):
    """params.atmosphere = isa (the truth plant's density at its altitude): the graph's bag equals the core's run
    bit for bit, and the climb moved the aircraft off its trim altitude (so the density changed)."""
    scen = sc.load("paper-fc1-turn", ["duration_s=4", "maneuver.t_start_s=0.5", "params.atmosphere=isa"])
    contents, core = _composed_run(scen, tmp_path, "isa-4s")
    s = contents.series
    np.testing.assert_array_equal(s["x"], core.x)
    # measured: 8.3 ft up by 4 s, so the ISA density (and every force) differs from the constant plant's
    assert -core.x[-1, 2] - scen.config.truth.H_ft > 1.0


def test_the_engine_and_the_observer_in_the_graph_equal_the_core(tmp_path):
    """engine.model = f404 with a slow spool (10 s idle to maximum, so that its rate limit acts within 4 s) and the
    acceleration observer (at factor 0.7: it does not hold at 0.3): the graph's bag equals the core's run bit for
    bit (its metrics from the bag alone too: the time at the thrust limits, the absolute deflection ranges and
    limits), the commanded thrust rate met the spool's bound, and the same run without the engine asks for more
    than that bound."""
    over = ["duration_s=4", "maneuver.t_start_s=0.5", "params.atmosphere=isa", "outer.accel_source=observer",
            "uncertainty.factor=0.7"]
    scen = sc.load("paper-fc1-turn", over + ["engine.model=f404", "engine.spool_s=10"])
    contents, core = _composed_run(scen, tmp_path, "engine-4s")
    np.testing.assert_array_equal(contents.series["x"], core.x)
    np.testing.assert_array_equal(contents.series["delta_rad"], core.delta_rad)
    from_bag, from_core = bag_metrics(contents), metrics_of_run(core)
    for key in ("thrust_limit_s", "deflection_range_abs_deg", "surface_limits_abs_deg"):
        assert from_bag[key] == from_core[key], key
    assert from_bag["thrust_limit_s"] is not None and from_bag["deflection_range_abs_deg"] is not None
    free = simulate(sc.load("paper-fc1-turn", over).config, "multirate")
    idle, _, top = thrust_available(scen.config.truth.H_ft, scen.config.truth.V0_ft_s, core.engine)
    spool_rate = (top - idle) / 10.0
    assert np.max(core.thrust_rate_lbf_s) <= spool_rate * 1.01
    assert np.max(core.thrust_rate_lbf_s) >= spool_rate * 0.95
    assert np.max(free.thrust_rate_lbf_s) > spool_rate * 1.5


def test_a_realistic_preset_in_the_graph_equals_the_core(tmp_path):
    """realistic-fc2-turn (ISA, engines, actuators and surface limits with the phase-compensated limiter, the
    observer with the air-data filter, light turbulence, navigation sensors, factor 0.7), shortened to 6 s with the
    turn from 1 s: the graph's bag equals the core's run bit for bit (the reference node starts at the navigated
    position, each controller node measures its state through the same errors), with the surfaces moving and the
    thrust off its trim value (a non-trivial comparison); the metrics of the bag, the navigation error among them,
    are the core's; without the sensors the run is another."""
    scen = sc.load("realistic-fc2-turn", ["duration_s=6", "maneuver.t_start_s=1"])
    contents, core = _composed_run(scen, tmp_path, "realistic-6s")
    s = contents.series
    np.testing.assert_array_equal(s["x"], core.x)
    np.testing.assert_array_equal(s["delta_rad"], core.delta_rad)
    np.testing.assert_array_equal(s["X1r_ft"], core.X1r_ft)
    assert np.max(np.abs(core.delta_rad)) > 1e-3 and core.x[-1, 12] > scen.config.truth.thrust_trim_lbf + 100.0
    assert bag_metrics(contents) == metrics_of_run(core)
    assert metrics_of_run(core)["max_abs_nav_error_ft"][2] > 1.0
    exact = simulate(sc.load("realistic-fc2-turn", ["duration_s=6", "maneuver.t_start_s=1",
                                                    "sensors.model=none"]).config, "multirate")
    assert np.max(np.abs(exact.delta_rad - core.delta_rad)) > 1e-5
    _assert_nav_odom_is_the_measured_state(contents, scen, core)


@pytest.mark.parametrize("start", ["trim", "aircraft"])
def test_an_initial_state_off_the_trim_in_the_graph_equals_the_core(tmp_path, start):
    """realistic-fc1-turn, 3 s with the turn from 1 s, started off the trim in every state (scenario section
    ``initial``), the reference at the planned start or engaged on the aircraft as its sensors see it: the plant node
    starts at that state and the reference node at that reference, and the bag equals the core's run bit for bit."""
    over = ["duration_s=3", "maneuver.t_start_s=1", "initial.dx_ft=3", "initial.dy_ft=-2", "initial.dz_ft=4",
            "initial.dV_ft_s=5", "initial.dchi_deg=1", "initial.dgamma_deg=0.5", "initial.dmu_deg=2",
            "initial.dalpha_deg=0.3", "initial.dbeta_deg=-0.3", "initial.dp_deg_s=1", "initial.dq_deg_s=-1",
            "initial.dr_deg_s=0.5", "initial.dT_lbf=200", f"initial.reference={start}"]
    scen = sc.load("realistic-fc1-turn", over)
    contents, core = _composed_run(scen, tmp_path, f"initial-{start}")
    s = contents.series
    np.testing.assert_array_equal(s["x"], core.x)
    np.testing.assert_array_equal(s["delta_rad"], core.delta_rad)
    np.testing.assert_array_equal(s["X1r_ft"], core.X1r_ft)
    trim = Plant(scen.config.truth, scen.config.plant_options).trim_state()  # the offsets are really in the run
    assert abs(core.x[0, 3] - trim[3] - 5.0) < 1e-9 and abs(core.x[0, 12] - trim[12] - 200.0) < 1e-9
    gap = np.abs(core.x[0, 0:3] - core.X1r_ft[0])
    assert (gap.max() > 2.0) if start == "trim" else (gap.max() < 30.0)  # engaged: only the GPS error of step 0


def _assert_nav_odom_is_the_measured_state(contents, scen, core) -> None:  # type: ignore[no-untyped-def]
    """nav/odom at every outer step: the odometry of the core's state as the controllers measure it (the recorded
    state is the truth as it comes through the wire, what the plant measures), with the sensor model's covariances
    (f18_sil.core.odometry), bit for bit; and not the truth's odom."""
    from rclpy.serialization import deserialize_message
    from nav_msgs.msg import Odometry

    from f18_sil.core.closed_loop import sensor_model
    from f18_sil.core.odometry import NavigationCovariance, odometry_si
    from f18_sil.ros import interfaces as itf
    from f18_sil.ros.replay import iter_raw

    sensors = sensor_model(scen.config, "reference")
    cov = NavigationCovariance(scen.config.sensors, 1e-3)
    n, moved = 0, 0.0
    truth = {itf.from_time_msg(m.header.stamp): m for m in
             (deserialize_message(raw, Odometry) for _, _, _, raw in iter_raw(contents.path, ["/f18/odom"]))}
    for _, _, _, raw in iter_raw(contents.path, ["/f18/nav/odom"]):
        m = deserialize_message(raw, Odometry)
        t_ns = itf.from_time_msg(m.header.stamp)
        k = t_ns // 1_000_000
        xm = sensors.state(k, core.x[k])
        p, q, lin, ang = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist.linear, m.twist.twist.angular
        got = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
        assert got == odometry_si(xm), k
        pose, twist = cov.covariances(xm)
        assert list(m.pose.covariance) == pose.ravel().tolist() and list(m.twist.covariance) == twist.ravel().tolist()
        assert m.header.frame_id == "map_ned" and m.child_frame_id == "base_link_frd"
        moved = max(moved, abs(p.z - truth[t_ns].pose.pose.position.z))
        n += 1
    assert n == contents.counts["/f18/odom"] > 0 and moved > 0.1  # the GPS bias (1-sigma 7.7 m vertical)


def test_turbulence_in_the_graph_equals_the_core(tmp_path):
    """Moderate Dryden turbulence, seed 5, 3 s of trim at FC2 (factor 0.7, the design model's acceleration): the
    plant node draws the core's gusts and the bag equals the core's run bit for bit; still air gives another run."""
    over = ["duration_s=3", "uncertainty.factor=0.7", "outer.accel_source=design"]
    scen = sc.load("paper-fc2-turn", over + ["turbulence.severity=moderate", "turbulence.seed=5"])
    contents, core = _composed_run(scen, tmp_path, "turbulence-3s")
    np.testing.assert_array_equal(contents.series["x"], core.x)
    np.testing.assert_array_equal(contents.series["delta_rad"], core.delta_rad)
    still = simulate(sc.load("paper-fc2-turn", over).config, "multirate")
    assert np.max(np.abs(still.x[:, 7] - core.x[:, 7])) > 1e-5  # the gusts moved alpha
