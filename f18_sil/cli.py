"""Command line: ``f18-sil simulate SCENARIO [--mode continuous|multirate] [--set key=value ...] --out DIR``.

Exit codes: 0 the run completed; 2 bad input (nothing written); 3 the run diverged (results written, marked
``diverged: true``); 1 internal error.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_ABORTED = 0, 1, 2, 3


def _write_outputs(out_dir: Path, scenario: Any, result: Any, metrics: dict[str, Any], plots: bool) -> None:
    """Write everything into a sibling temporary folder, then move it into place: never a half-written DIR."""
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        (tmp / "scenario.resolved.yaml").write_text(yaml.safe_dump(scenario.resolved, sort_keys=False))
        np.savez_compressed(tmp / "timeseries.npz", **result.as_arrays())
        if plots:
            from f18_sil.plots import plot_run

            plot_run(result.as_arrays(), tmp, scenario.name)
        status = {"end_state": "DIVERGED" if result.diverged else "COMPLETED", "reason": result.reason,
                  "mode": result.mode}
        (tmp / "status.json").write_text(json.dumps(status, indent=2))
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2))
        if out_dir.exists():
            shutil.rmtree(out_dir)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def cmd_simulate(args: argparse.Namespace) -> int:
    from f18_sil.core import scenario as sc
    from f18_sil.core.closed_loop import simulate
    from f18_sil.core.errors import ScenarioError
    from f18_sil.core.metrics import PAPER_RESULTS, metrics_of_run, metrics_table

    try:
        scen = sc.load(args.scenario, args.set, args.mode)
    except ScenarioError as exc:
        print(f"f18-sil simulate: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        print(f"f18-sil simulate: --out = {str(out_dir)!r} exists and is not a directory", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        t0 = time.perf_counter()
        result = simulate(scen.config, scen.mode)
        wall = time.perf_counter() - t0
    except ScenarioError as exc:
        print(f"f18-sil simulate: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    metrics = metrics_of_run(result)
    _write_outputs(out_dir, scen, result, metrics, plots=not args.no_plots)
    paper = PAPER_RESULTS.get(scen.name)
    cols = {"paper": paper, f"ours ({scen.mode})": metrics} if paper else {f"ours ({scen.mode})": metrics}
    print(f"{scen.name}: {scen.mode}, {result.t_final_s:.2f} s simulated in {wall:.1f} s wall; {result.reason}")
    print(metrics_table(cols))
    print(f"results in {out_dir}")
    return EXIT_ABORTED if result.diverged else EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="f18-sil", description="F/A-18 robust trajectory control, software in the loop")
    sub = ap.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run a scenario in-process (no ROS)")
    s.add_argument("scenario", help="a preset (paper-fc1-turn, paper-fc1-helix, paper-fc2-turn, paper-fc2-helix) "
                                    "or a scenario YAML file")
    s.add_argument("--mode", choices=("continuous", "multirate"), default=None,
                   help="override the scenario's mode")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a dotted scenario key, e.g. outer.k_v0=3.0 or duration_s=20 (repeatable)")
    s.add_argument("--out", required=True, help="output folder (replaced atomically when the run ends)")
    s.add_argument("--no-plots", action="store_true", help="skip the figures")
    s.set_defaults(func=cmd_simulate)

    la = sub.add_parser("launch", help="run a scenario through the ROS 2 graph (one process per node), record it")
    la.add_argument("scenario")
    la.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    la.add_argument("--bag-dir", default="bags", help="bags go to BAG_DIR/<run-id>/ (default: bags)")
    la.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a free one, 1..101)")
    la.add_argument("--composed", action="store_true", help="all nodes in one process (one executor)")
    la.add_argument("--compression", choices=("none", "zstd", "lz4"), default="none", help="MCAP chunk compression")
    la.add_argument("--timeout", type=float, default=3600.0, help="wall-clock limit for the whole run [s]")
    la.add_argument("--no-plots", action="store_true", help="skip the figures (BAG/figures/)")
    la.add_argument("--real-time", nargs="?", type=float, const=1.0, default=None, metavar="FACTOR",
                    help="pace the plant against the wall clock (FACTOR sim s per wall s, default 1); commands are "
                         "held when late and missed deadlines counted")
    la.set_defaults(func=_cmd_launch)

    me = sub.add_parser("metrics", help="metrics of a recorded run, from the bag alone")
    me.add_argument("bag")
    me.add_argument("--json", action="store_true", help="print metrics.json instead of the table")
    me.set_defaults(func=cmd_metrics)

    rp = sub.add_parser("replay", help="publish a bag again with /clock (like ros2 bag play --clock)")
    rp.add_argument("bag")
    rp.add_argument("--rate", type=float, default=1.0, help="playback rate (0: as fast as possible)")
    rp.add_argument("--topics", nargs="+", default=None, help="only these topics")
    rp.add_argument("--wait-subscribers", type=float, default=0.0, metavar="SECONDS",
                    help="first wait until every topic has a subscriber (at most SECONDS)")
    rp.set_defaults(func=cmd_replay)

    pl = sub.add_parser("plot", help="the figures of a recorded run")
    pl.add_argument("bag")
    pl.add_argument("--out", required=True)
    pl.set_defaults(func=cmd_plot)
    return ap


def _cmd_launch(args: argparse.Namespace) -> int:
    from f18_sil.ros.launch import cmd_launch

    return cmd_launch(args)


def _read(bag: str, command: str):  # type: ignore[no-untyped-def]
    """The bag's contents, or None after one clear message (an unreadable bag is bad input: exit 2)."""
    from f18_sil.bag import BagError, read_bag

    try:
        return read_bag(bag)
    except BagError as exc:
        print(f"f18-sil {command}: {exc}", file=sys.stderr)
        return None


def cmd_metrics(args: argparse.Namespace) -> int:
    from f18_sil.bag import bag_metrics
    from f18_sil.core.metrics import PAPER_RESULTS, metrics_table

    contents = _read(args.bag, "metrics")
    if contents is None:
        return EXIT_BAD_INPUT
    m = bag_metrics(contents)
    m["end_state"], m["end_reason"] = contents.end_state, contents.reason
    m["message_counts"] = contents.counts
    m["loop_stats"] = contents.loop_stats
    if args.json:
        print(json.dumps(m, indent=2))
        return EXIT_OK
    name = yaml.safe_load(contents.metadata.get("f18_sil.run", {}).get("scenario_yaml", "") or "{}").get("name", "")
    paper = PAPER_RESULTS.get(name)
    print(f"{contents.path}: {name or '?'}, {contents.end_state} ({contents.reason})")
    print(metrics_table({"paper": paper, "bag": m} if paper else {"bag": m}))
    for t, n in sorted(contents.counts.items()):
        print(f"  {t}: {n} messages")
    if contents.loop_stats:
        from f18_sil.ros.launch import format_loop_stats

        print(format_loop_stats(contents.loop_stats))
    return EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    from f18_sil.bag import BagError
    from f18_sil.ros.replay import replay

    try:
        counts = replay(args.bag, args.rate, args.topics, wait_subscribers_s=args.wait_subscribers)
    except BagError as exc:
        print(f"f18-sil replay: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for t, n in sorted(counts.items()):
        print(f"  {t}: {n} messages")
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    from f18_sil.plots import plot_run

    contents = _read(args.bag, "plot")
    if contents is None:
        return EXIT_BAD_INPUT
    for p in plot_run(contents.series, args.out, Path(contents.path).stem):
        print(p)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad usage, which is our bad-input code too
        return int(exc.code or 0)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("f18-sil: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
