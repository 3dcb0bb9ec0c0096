"""A user's node in a role of the graph: the example inner loop (examples/ndi_inner.py) through ``f18-sil launch
--node inner=...`` and ``--external inner`` (started here from the command the launcher prints), one process per
node, recorded. The two runs are bit for bit the same; every surface command in the bag is the example's law
recomputed from the bag's own states and omega_v commands (the node follows the contract's steps and stamps); the
run record and ``compare`` name the swapped role; bad ``--node``/``--external`` input is refused before anything
starts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

CASE = ["paper-fc1-turn", "--set", "duration_s=12"]  # 10 s of trim, then 2 s of the turn


def _launch(tmp_path: Path, extra: list[str], external: bool = False):  # type: ignore[no-untyped-def]
    from own_controller_study import launch

    rc, out, bag = launch(CASE[0], tmp_path, [*CASE[1:], *extra], external=external, timeout_s=600)
    assert rc == 0 and bag is not None, out[-3000:]
    return bag, out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("own")
    node_bag, node_out = _launch(root / "node", ["--node", "inner=examples.ndi_inner:main"])
    ext_bag, ext_out = _launch(root / "external", ["--external", "inner"], external=True)
    return {"node": node_bag, "external": ext_bag, "node_out": node_out, "external_out": ext_out}


def test_node_and_external_runs_are_the_same_bit_for_bit(runs):
    from f18_sil.bag import read_bag

    a, b = read_bag(runs["node"]), read_bag(runs["external"])
    assert a.end_state == b.end_state == "COMPLETED"
    np.testing.assert_array_equal(a.series["x"], b.series["x"])
    np.testing.assert_array_equal(a.series["delta_rad"], b.series["delta_rad"])
    assert "ROS_DOMAIN_ID=" in runs["external_out"] and "--params-file" in runs["external_out"]
    assert "inner: the user's node examples.ndi_inner:main" in runs["node_out"]


def test_every_surface_command_is_the_example_law_on_the_recorded_inputs(runs):
    """The law recomputed outside the graph: the state of each inner step from the bag (SI -> ft), the omega_v
    samples from the bag's omega_v_cmd, ramped between outer samples (first-order hold), through
    examples.ndi_inner.ndi_deflections. Equal to the bag's surface_cmd to rounding."""
    from rclpy.serialization import deserialize_message
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import JointState

    from examples.ndi_inner import ndi_deflections
    from f18_sil.bag import read_bag
    from f18_sil.core import scenario as sc
    from f18_sil.ros.replay import iter_raw
    from f18_sim.core.eom import Plant

    cfg = sc.load(CASE[0], [CASE[2]]).config
    c = Plant(cfg.nominal_inner).coefficients
    x = read_bag(runs["node"]).series["x"]  # the core's units, every plant step
    omega = {t // 1_000_000: np.array([m.vector.x, m.vector.y, m.vector.z])
             for _, _, t, raw in iter_raw(runs["node"], ["/f18/omega_v_cmd"])
             for m in [deserialize_message(raw, Vector3Stamped)]}
    sent = {t // 1_000_000: np.array(deserialize_message(raw, JointState).position)
            for _, _, t, raw in iter_raw(runs["node"], ["/f18/surface_cmd"])}
    n_inner, n_outer, T_o = 2, 20, 0.02
    assert sorted(sent) == list(range(0, 12001, n_inner))
    worst = 0.0
    for k in sorted(sent):
        ko = k - k % n_outer
        prev = omega[ko - n_outer] if ko >= n_outer else omega[ko]
        slope = (omega[ko] - prev) / T_o
        want = ndi_deflections(x[k], prev + slope * (k - ko) * 1e-3, slope, 0.05, c)
        worst = max(worst, float(np.max(np.abs(want - sent[k]))))
    # the bag's state went through the wire's SI and back, as the node's did (measured: 1.4e-15 rad at most)
    assert worst < 1e-12, worst
    assert max(float(np.max(np.abs(v))) for v in sent.values()) > 1e-3  # the turn had started


def test_the_run_record_and_compare_name_the_swapped_role(runs, tmp_path):
    from f18_sil.bag import RUN_RECORD, read_bag

    assert json.loads(read_bag(runs["node"]).metadata[RUN_RECORD]["nodes_json"])["inner"] == \
        "examples.ndi_inner:main"
    assert json.loads(read_bag(runs["external"]).metadata[RUN_RECORD]["nodes_json"])["inner"] == "external"
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "compare", str(runs["node"]), str(runs["external"])],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "nodes.inner = 'external' (A: 'examples.ndi_inner:main')" in r.stdout, r.stdout


@pytest.mark.parametrize("extra, says", [
    (["--node", "plant=examples.ndi_inner:main"], "ROLE one of ['reference', 'outer', 'inner']"),
    (["--node", "inner=examples.ndi_inner"], "is not PKG.MODULE:FUNCTION"),
    (["--node", "inner=no_such_package.mod:main"], "module 'no_such_package.mod' not found"),
    (["--node", "inner=examples.ndi_inner:main", "--composed"], "--composed exclude each other"),
    (["--external", "inner", "--group", "outer,inner"], "which --node/--external give to the user's node"),
    (["--external", "inner", "--node", "inner=examples.ndi_inner:main"], "given twice"),
    (["--external", "recorder"], "--external 'recorder' is out of range"),
])
def test_bad_node_options_are_refused_before_anything_starts(tmp_path, extra, says):
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", *CASE, "--bag-dir", str(tmp_path / "b"),
                        *extra], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 2 and says in r.stderr, r.stderr
    assert not (tmp_path / "b").exists()  # nothing written


def test_a_node_entry_point_that_is_not_there_is_a_node_that_refused_to_start(tmp_path):
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "launch", *CASE, "--bag-dir", str(tmp_path),
                        "--no-plots", "--quiet", "--node", "inner=examples.ndi_inner:no_such_function"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "node inner refused to start" in r.stderr and "has no callable 'no_such_function'" in r.stderr


def test_a_campaign_through_the_graph_equals_the_in_process_one_and_takes_a_user_node(tmp_path):
    """``campaign --launch``: each draw a launch of its own, recorded. With our nodes its campaign.csv is the
    in-process campaign's byte for byte (run i has run i's design model through uncertainty.factors); with
    ``--node inner=...`` the same draws run the example and the summary says so."""
    base = [sys.executable, "-m", "f18_sil.cli", "campaign", *CASE, "--runs", "2", "--quiet"]
    runs = {}
    for name, extra in (("core", ["--workers", "1"]), ("graph", ["--launch"]),
                        ("ndi", ["--launch", "--node", "inner=examples.ndi_inner:main"])):
        r = subprocess.run([*base, "--out", str(tmp_path / name), *extra], capture_output=True, text=True,
                           timeout=900, cwd=ROOT)
        assert r.returncode == 0, r.stderr[-2000:]
        runs[name] = (tmp_path / name / "campaign.csv").read_text()
    assert runs["graph"] == runs["core"]
    assert runs["ndi"] != runs["core"] and runs["ndi"].splitlines()[0] == runs["core"].splitlines()[0]
    summary = json.loads((tmp_path / "ndi" / "summary.json").read_text())
    assert summary["nodes"] == {"inner": "examples.ndi_inner:main"} and summary["runs"] == 2
    assert len(list((tmp_path / "ndi" / "bags").iterdir())) == 2


def test_a_campaign_node_needs_launch(tmp_path):
    r = subprocess.run([sys.executable, "-m", "f18_sil.cli", "campaign", *CASE, "--runs", "2", "--out",
                        str(tmp_path / "c"), "--node", "inner=examples.ndi_inner:main"],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 2 and "--node needs --launch" in r.stderr and not (tmp_path / "c").exists()
