"""``f18-sil campaign rerun DIR --run I [--launch [--node ROLE=...]] (--out OUT | --bag-dir BAGS)``: one run of a
campaign alone, in-process (``simulate``'s outputs in OUT) or through the full ROS 2 graph (a bag in BAGS, to look
at in Foxglove or compare), from the campaign's own record (``DIR/campaign.json``): its scenario, and run I's draw
recomputed as scenario keys (``uncertainty.factors`` for design factors; every dispersion of a campaign file). The
rerun's metrics are checked against the campaign's row of run I (``campaign.csv``) and the verdict printed.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from f18_sil.cli import EXIT_ABORTED, EXIT_BAD_INPUT
from f18_sil.cluster import SPEC_FILE
from f18_sil.core.errors import F18SilError, ScenarioError


def run_keys(ident: dict[str, Any], index: int) -> list[str]:
    """Run ``index``'s ``--set`` items, from a campaign's record."""
    from f18_sil.core.campaign import draw_factors

    if not 0 <= index < int(ident["runs"]):
        raise ScenarioError(f"--run = {index} is out of range; allowed: 0..{int(ident['runs']) - 1}")
    if "dispersions" in ident:
        from f18_sil.core.dispersion import CampaignFile, Dimension, overrides, run_values, samples, set_items

        cf = CampaignFile("", (), int(ident["runs"]), int(ident["seed"]), ident["sampling"],
                          tuple(Dimension(**d) for d in ident["dispersions"]))
        u = samples(cf)[index]
        return set_items(overrides(cf, run_values(cf, u, index)))
    from f18_sil.ros.graph_campaign import run_overrides

    names = tuple(ident["coefficients"])
    return run_overrides(names, draw_factors(int(ident["seed"]), index, names, tuple(ident["factor_range"])))


def campaign_row(folder: Path, index: int) -> dict[str, str] | None:
    """The campaign's own row of run ``index`` (campaign.csv, read capped), or None."""
    from f18_sil.core.safe_io import read_text_capped

    p = folder / "campaign.csv"
    if not p.is_file():
        return None
    for row in csv.DictReader(read_text_capped(p, "DIR/campaign.csv", 1 << 30, ScenarioError).splitlines()):
        if row.get("index") == str(index):
            return row
    return None


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="f18-sil campaign rerun", description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="a campaign's output folder (f18-sil campaign --out)")
    ap.add_argument("--run", type=int, required=True, help="the run's index")
    ap.add_argument("--launch", action="store_true", help="through the ROS 2 graph, recorded (--bag-dir)")
    ap.add_argument("--node", action="append", default=[], metavar="ROLE=PKG.MODULE:FUNCTION",
                    help="with --launch: ROLE run by your node")
    ap.add_argument("--out", default=None, help="in-process: simulate's output folder (a new or empty one)")
    ap.add_argument("--bag-dir", default="bags", help="with --launch: bags go to BAG_DIR/<run-id>/ (default bags)")
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    from f18_sil.core.safe_io import read_text_capped

    folder = Path(args.dir)
    try:
        if not (folder / SPEC_FILE).is_file():
            raise ScenarioError(f"DIR = {args.dir!r} holds no {SPEC_FILE} (a campaign folder of f18-sil is needed)")
        ident = json.loads(read_text_capped(folder / SPEC_FILE, f"DIR/{SPEC_FILE}", 1 << 24, ScenarioError))
        if not isinstance(ident, dict) or not {"scenario", "runs", "seed"} <= set(ident):
            raise ScenarioError(f"DIR/{SPEC_FILE}: not a campaign record")
        sets = run_keys(ident, args.run)
        if not args.launch and not args.out:
            raise ScenarioError("--out is needed for an in-process rerun (or --launch for the graph)")
        if args.node and not args.launch:
            raise ScenarioError("--node needs --launch")
    except (F18SilError, ValueError, KeyError, TypeError) as exc:
        print(f"f18-sil campaign rerun: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    import yaml

    with tempfile.TemporaryDirectory(prefix="f18-rerun-") as tmp:  # ours: the run's scenario as a file
        scen_file = Path(tmp) / f"{ident['scenario'].get('name', 'run')}.yaml"
        scen_file.write_text(yaml.safe_dump(ident["scenario"], sort_keys=False))
        cmd = [sys.executable, "-m", "f18_sil.cli"]
        if args.launch:
            cmd += ["launch", str(scen_file), "--bag-dir", args.bag_dir, "--quiet"]
            for n in args.node:
                cmd += ["--node", n]
        else:
            cmd += ["simulate", str(scen_file), "--out", args.out, "--quiet"]
        for s in sets:
            cmd += ["--set", s]
        print(f"run {args.run} of {args.dir}: {' '.join(sets)}", flush=True)
        r = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
    sys.stdout.write(r.stdout)
    sys.stderr.write(r.stderr)
    if r.returncode == 2:
        return EXIT_BAD_INPUT
    row = campaign_row(folder, args.run)
    metrics = _rerun_metrics(r.stdout, args)
    if row is not None and metrics is not None and not args.node:
        same = _same(row, metrics)
        verdict = "the campaign row, to its printed digits" if same else "DIFFERS from the campaign row"
        print(f"run {args.run}: {verdict} (campaign.csv: end state {row['end_state']}, max |E_r| x "
              f"{row['max_abs_error_x_ft']} ft)")
        if not same:
            return EXIT_ABORTED
    return r.returncode


def _rerun_metrics(stdout: str, args: argparse.Namespace) -> dict[str, Any] | None:
    """The rerun's metrics.json (simulate's --out, or the launch's bag folder)."""
    if args.launch:
        m = re.search(r"^bag: (.+)$", stdout, re.M)
        p = Path(m.group(1)) / "metrics.json" if m else None
    else:
        p = Path(args.out) / "metrics.json"
    if p is None or not p.is_file():
        return None
    return json.loads(p.read_text())


def _same(row: dict[str, str], m: dict[str, Any]) -> bool:
    """The rerun's metrics equal the campaign's row as campaign.csv prints them (6 significant digits)."""
    for i, a in enumerate("xyz"):
        if f"{m['max_abs_error_ft'][i]:.6g}" != row[f"max_abs_error_{a}_ft"]:
            return False
        if f"{m['final_abs_error_ft'][i]:.6g}" != row[f"final_abs_error_{a}_ft"]:
            return False
    return f"{m['max_thrust_lbf']:.6g}" == row["max_thrust_lbf"]
