"""Each law is written once: an edit of one law, in a copy of the tree, changes the readable engine, the compiled
engine and the in-process ROS 2 graph, and by the same amount; the ahead-of-time module built for the unedited
sources is not used for the edited ones.

The edit doubles the super-twisting gain's use inside the inner law (p1 in Eq. 38). The edited tree runs in a
subprocess (its own numba cache), 3 s of the FC1 turn with the maneuver from 0.5 s. Its readable run must move away
from the unedited one (measured: 3.1e-4 ft within 3 s, against rounding at 1e-12), and its compiled run and its
graph's bag must equal its readable run bit for bit (the graph's lockstep is the same discrete law; the runs are
compared as the bag reads back, f18_sil.core.wire_units.as_recorded).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("f18_sim", "f18_refgen", "f18_outer_ctrl", "f18_inner_ctrl", "f18_sil")
OVERRIDES = ["duration_s=3", "maneuver.t_start_s=0.5"]
LAW_LINE = "    return -p1 * math.sqrt(abs(s2)) * sw + eta, -p2 * sw\n"

CHILD = r"""
import json, sys
import numpy as np
import f18_inner_ctrl.core.inner as inner
assert inner.__file__.startswith(sys.argv[1]), inner.__file__  # the edited copy runs, not the checkout
from f18_sil.bag import read_bag
from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate
from f18_sil.core.wire_units import as_recorded
from f18_sil.ros.launch import domain_lease, prepare_run
from f18_sil.ros.run import run_composed
from pathlib import Path

scen = sc.load("paper-fc1-turn", json.loads(sys.argv[2]))
out = {}
for engine in ("reference", "fast"):
    res = as_recorded(simulate(scen.config, "multirate", engine))  # as a bag reads back (SI on the wire)
    out[engine] = res.x.tolist()
setup = prepare_run(scen, Path(sys.argv[3]), run_id="edited", engine="fast")
with domain_lease() as domain:
    state, reason, _ = run_composed(setup.manifest, setup.params_file, domain_id=domain)
assert state == "COMPLETED", reason
out["graph"] = read_bag(setup.bag_dir).series["x"].tolist()
from f18_sil.core import native
out["native"] = native.status()
print(json.dumps(out))
"""


def test_one_edit_of_a_law_changes_every_engine_and_the_graph_alike(tmp_path):
    tree = tmp_path / "tree"
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, tree / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    law = tree / "f18_inner_ctrl" / "core" / "inner.py"
    text = law.read_text()
    assert text.count(LAW_LINE) == 1, "the super-twisting law is not where this test edits it"
    law.write_text(text.replace(LAW_LINE, LAW_LINE.replace("-p1 *", "-2.0 * p1 *")))
    (tmp_path / "bags").mkdir()
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    r = subprocess.run([sys.executable, "-c", CHILD, str(tree), json.dumps(OVERRIDES), str(tmp_path / "bags")],
                       capture_output=True, text=True, env=env, timeout=900, cwd=tmp_path)  # not the checkout's cwd
    assert r.returncode == 0, r.stderr[-3000:]
    edited = json.loads(r.stdout.splitlines()[-1])
    # the ahead-of-time module built for the checkout is stale for the edited sources: numba's engine ran
    assert "not built for these sources" in edited.pop("native")
    edited = {k: np.array(v) for k, v in edited.items()}
    unedited = simulate(sc.load("paper-fc1-turn", OVERRIDES).config, "multirate", "reference").x
    moved_ft = float(np.max(np.abs(edited["reference"][:, :3] - unedited[:, :3])))
    assert moved_ft > 1e-4, f"the edit moved the aircraft by only {moved_ft:.3g} ft"  # the law did change
    np.testing.assert_array_equal(edited["fast"], edited["reference"])  # the compiled engine changed alike
    np.testing.assert_array_equal(edited["graph"], edited["reference"])  # and the graph's nodes
