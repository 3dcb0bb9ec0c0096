"""Command line: ``f18-sil simulate|campaign|launch|metrics|compare|replay|plot``.

Every run ends COMPLETED, ABORTED (reason) or REJECTED (reason), and says so: in status.json or the bag, on stdout or
stderr, and in the exit code: 0 completed; 2 rejected input (nothing written); 3 aborted by a fault, e.g. the loop
diverged (results written and marked ABORTED); 1 internal error.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from f18_sil import __version__, own_process

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_ABORTED = 0, 1, 2, 3


def _out_dir(path: str, overwrite: bool, command: str) -> Any:
    """The checked output folder of a command (f18_sil.core.safe_io.OutputDir), refused before anything runs."""
    from f18_sil.core.safe_io import OutputDir

    return OutputDir(path, "--out", overwrite=overwrite, kind=f"f18-sil {command}").check()


def _write_failed(command: str, out_dir: Any, exc: OSError) -> int:
    """A result that could not be written (a full disk, a file-size limit): one message, exit 3, nothing left
    half-written at DIR (the temporary folder is removed)."""
    print(f"f18-sil {command}: the run ended but its results could not be written to {str(out_dir.path)!r}: "
          f"{exc.strerror or exc}; nothing was written there", file=sys.stderr)
    return EXIT_ABORTED


def save_npz(path: Path, arrays: dict[str, Any]) -> None:
    """``arrays`` as a compressed ``.npz`` (what np.load reads), deflated on every core (f18_sil.npz)."""
    from f18_sil import npz

    npz.write(path, arrays)


#: how long a figures process not needed after all may take to finish its import before it is killed
FIGURES_GRACE_S = 5.0
#: the series the figures draw (f18_sil.plots), all that is sent to the process that draws them
FIGURE_SERIES = ("t_s", "x", "X1r_ft", "V_chi_gamma_r", "delta_rad")


def _draw_figures(receive: Any) -> list[str] | None:
    """In the figures' process: matplotlib imported now, while the parent still runs; then the job drawn."""
    from f18_sil.plots import plot_run

    job = receive()
    return None if job is None else [str(p) for p in plot_run(**job)]


def _figures_process() -> Any:
    """A forked process that imports matplotlib while this one runs the simulation, and draws the figures once
    sent the series (f18_sil.forked); None where this process cannot fork (the figures are then drawn here)."""
    from f18_sil import forked

    return forked.Forked(_draw_figures) if forked.can_fork() else None


def _write_outputs(out_dir: Any, scenario: Any, result: Any, metrics: dict[str, Any], plots: bool,
                   figures: Any = None) -> None:
    """The run's files; ``figures``: the :func:`_figures_process` that draws its figures (None: drawn here)."""
    from f18_sil import npz

    with out_dir as tmp:
        (tmp / "scenario.resolved.yaml").write_text(yaml.safe_dump(scenario.resolved, sort_keys=False))
        arrays = result.as_arrays()
        status = {"end_state": "ABORTED" if result.diverged else "COMPLETED",
                  "reason": f"diverged: {result.reason}" if result.diverged else result.reason,
                  "mode": result.mode}
        job = dict(out_dir=tmp, title=scenario.name, scenario=scenario.resolved,
                   end=(status["end_state"], status["reason"]))
        pending = npz.start(tmp / "timeseries.npz", arrays)  # deflated in threads while the figures are drawn
        try:
            if plots and figures is not None:
                figures.send(dict(job, series={k: arrays[k] for k in FIGURE_SERIES}))
            elif plots:
                from f18_sil.plots import plot_run

                plot_run(arrays, **job)
        finally:
            pending.result()
        if plots and figures is not None:
            figures.result()
        (tmp / "status.json").write_text(json.dumps(status, indent=2))
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2))


def _bar(total: float, label: str, unit: str, args: argparse.Namespace) -> Any:
    from f18_sil.progress import Progress

    return Progress(total, label, unit, quiet=getattr(args, "quiet", False))


def cmd_simulate(args: argparse.Namespace) -> int:
    figures = None if args.no_plots else _figures_process()  # first: it imports matplotlib while this one runs
    try:
        return _simulate(args, figures)
    finally:
        if figures is not None:  # done, or not needed (bad input, a failure): it ends once its import has
            figures.abort(grace_s=FIGURES_GRACE_S)


def _simulate(args: argparse.Namespace, figures: Any) -> int:
    from f18_sil.core import scenario as sc
    from f18_sil.core.closed_loop import check_continuous, simulate
    from f18_sil.core.errors import F18SilError, ScenarioError
    from f18_sil.core.metrics import PAPER_RESULTS, engine_verdict, metrics_of_run, metrics_table
    from f18_sil.core.preflight import check_reference

    try:
        out_dir = _out_dir(args.out, args.overwrite, "simulate")
        scen = sc.load(args.scenario, args.set, args.mode)
        check_reference(scen.config)  # condition (14) along the whole reference, before anything runs
        if scen.mode == "continuous":
            check_continuous(scen.config)
    except F18SilError as exc:
        print(f"f18-sil simulate: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        t0 = time.perf_counter()
        with _bar(1, "simulate", "steps", args) as bar:
            result = simulate(scen.config, scen.mode, args.engine, progress=bar.report)
        wall = time.perf_counter() - t0
    except ScenarioError as exc:
        print(f"f18-sil simulate: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    metrics = metrics_of_run(result)
    try:
        _write_outputs(out_dir, scen, result, metrics, plots=not args.no_plots, figures=figures)
    except OSError as exc:
        return _write_failed("simulate", out_dir, exc)
    paper = PAPER_RESULTS.get(scen.name)
    cols = {"paper": paper, f"ours ({scen.mode})": metrics} if paper else {f"ours ({scen.mode})": metrics}
    print(f"{scen.name}: {scen.mode}, {result.t_final_s:.2f} s simulated in {wall:.1f} s wall; {result.reason}")
    print(metrics_table(cols))
    if engine_verdict(metrics):
        print(engine_verdict(metrics))
    print(f"results in {out_dir.path}")
    return EXIT_ABORTED if result.diverged else EXIT_OK


def _campaign_csv(runs: list[dict[str, Any]], names: list[str]) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf)
    axes, surf = ("x", "y", "z"), ("a", "r", "e")
    w.writerow(["index", "end_state", "accepted"] + [f"factor_{n}" for n in names]
               + [f"max_abs_error_{a}_ft" for a in axes] + [f"final_abs_error_{a}_ft" for a in axes]
               + [f"max_abs_delta_{s}_deg" for s in surf] + ["max_thrust_lbf", "max_abs_beta_deg", "t_final_s",
                                                             "why"]
               + [f"max_abs_tracking_error_{a}_ft" for a in axes] + [f"chatter_{s}_deg_s" for s in surf]
               + ["max_thrust_s"])
    for r in runs:
        m = r["metrics"]
        nav = m.get("max_abs_tracking_error_ft")  # with sensors: the error as navigated (the realistic rule's)
        lim = m.get("thrust_limit_s")
        w.writerow([r["index"], r["end_state"], int(r["accepted"])]
                   + [str(v) if isinstance(v := r["factors"][n], int) else f"{v:.6f}" for n in names]
                   + [f"{v:.6g}" for v in m["max_abs_error_ft"] + m["final_abs_error_ft"]
                      + m["max_abs_deflection_deg"]]
                   + [f"{m['max_thrust_lbf']:.6g}", f"{m['max_abs_beta_deg']:.6g}", f"{m['t_final_s']:.4f}",
                      r["why"]]
                   + ([f"{v:.6g}" for v in nav] if nav else ["", "", ""])
                   + [f"{v:.6g}" for v in m["chatter_deg_per_s"]] + [f"{lim[1]:.6g}" if lim else ""])
    return buf.getvalue()


def _campaign_outputs(args: argparse.Namespace, scen: Any, rows: list[dict[str, Any]], s: dict[str, Any],
                      folder: Path) -> dict[str, str]:
    """A campaign's figures (written into ``folder``/figures unless --no-plots; the summary gains their influence
    ranking), then its files by name: the resolved scenario, campaign.csv, summary.json."""
    if not args.no_plots:
        from f18_sil.campaign_plots import campaign_figures

        s.update(campaign_figures(rows, s["coefficients"], folder / "figures", scen.name))
    return {"scenario.resolved.yaml": yaml.safe_dump(scen.resolved, sort_keys=False),
            "campaign.csv": _campaign_csv(rows, s["coefficients"]), "summary.json": json.dumps(s, indent=2)}


def _campaign_identity(args: argparse.Namespace, scen: Any, spec: Any, cf: Any = None) -> dict[str, Any]:
    """What makes two campaigns the same one (``--resume`` continues only that): the resolved scenario and the
    draw's definition."""
    if cf is not None:
        return {"scenario": scen.resolved, "runs": cf.runs, "seed": cf.seed, "sampling": cf.sampling,
                "dispersions": [d.__dict__ for d in cf.dims], "coefficients": [d.name for d in cf.dims]}
    names = list(spec.coefficients) or list(scen.resolved["uncertainty"]["coefficients"])
    return {"scenario": scen.resolved, "runs": spec.runs, "seed": spec.seed, "factor_range": list(spec.factor_range),
            "coefficients": names}


def _cluster_campaign(args: argparse.Namespace, scen: Any, spec: Any, cf: Any = None) -> int:
    """``campaign --cluster``: results streamed to DIR/results as they complete; ``--resume`` computes only the
    missing runs of the same campaign. DIR is new (or empty), or, with --resume, a campaign folder of ours."""
    from f18_sil.cluster import RESULTS, SPEC_FILE, ResultStore, design_task, file_task, run_on_cluster
    from f18_sil.core.campaign import summarize, summary_table
    from f18_sil.core.metrics import acceptance_of
    from f18_sil.core.errors import F18SilError
    from f18_sil.core.safe_io import OutputDir, _read_marker, check_path_text, files_below, write_marker

    ident = _campaign_identity(args, scen, spec, cf)
    names = tuple(ident["coefficients"])
    out = check_path_text(args.out, "--out")
    try:
        if args.resume:
            marker = _read_marker(out) if out.is_dir() else None
            if marker is None or marker.get("kind") != "f18-sil campaign" or not (out / SPEC_FILE).is_file():
                raise F18SilError(f"--out = {args.out!r} is not a campaign folder of f18-sil --cluster; --resume "
                                  "continues one")
            from f18_sil.core.safe_io import read_text_capped

            old = json.loads(read_text_capped(out / SPEC_FILE, f"--out/{SPEC_FILE}", 1 << 22))
            if old != json.loads(json.dumps(ident)):
                raise F18SilError(f"--resume: {args.out!r} holds another campaign (scenario, runs, seed, factor "
                                  "range or coefficients differ); give the same arguments, or a new --out")
            own = re.compile(rf"({re.escape(SPEC_FILE)}|{RESULTS}/part-\d{{5}}\.parquet(\.tmp)?)")
            from f18_sil.core.safe_io import MARKER

            foreign = sorted(f for f in files_below(out) - set(marker["files"]) - {MARKER} if not own.fullmatch(f))
            if foreign:
                raise F18SilError(f"--out = {args.out!r} holds files f18-sil did not write ({foreign[:5]}); "
                                  "refusing to resume there")
        else:
            OutputDir(args.out, "--out", overwrite=False, kind="f18-sil campaign").check()
            out.mkdir(parents=True, exist_ok=True)
            (out / SPEC_FILE).write_text(json.dumps(ident, indent=1))
            write_marker(out, "f18-sil campaign", [SPEC_FILE])
    except F18SilError as exc:
        print(f"f18-sil campaign: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    store = ResultStore(out, names)
    rule = acceptance_of(scen.resolved)

    def own_files() -> None:  # the marker lists every file of ours, so that --overwrite and --resume know them
        write_marker(out, "f18-sil campaign", sorted(f for f in files_below(out) if not f.endswith(".tmp")
                                                     and not f.startswith(".")))

    try:
        if cf is not None:
            from f18_sil.core.campaign import file_runs

            task, common = file_task, (scen.resolved, scen.config.truth, rule)
            items: list[tuple[int, Any]] = [(i, (values, over)) for i, values, over in file_runs(cf)]
        else:
            task, common = design_task, (scen.config, rule, spec.seed, names, spec.factor_range)
            items = [(i, None) for i in range(spec.runs)]
        with _bar(spec.runs, "campaign", "runs", args) as bar:
            info = run_on_cluster(task, common, items, spec.runs, args.cluster, store,
                                  lambda done, _total: bar.update(done), key=f"f18-run-{spec.seed}")
    except KeyboardInterrupt:
        own_files()
        print(f"f18-sil campaign: interrupted; {len(store.rows())} of {spec.runs} runs are in {out / RESULTS}: "
              f"continue with the same command and --resume", file=sys.stderr)
        return EXIT_ABORTED
    except (OSError, F18SilError, TimeoutError) as exc:
        own_files()
        print(f"f18-sil campaign: the cluster failed ({exc}); {len(store.rows())} of {spec.runs} runs are in "
              f"{out / RESULTS}: continue with --resume", file=sys.stderr)
        return EXIT_ABORTED
    rows = [r for _, r in sorted(store.rows().items())]
    s = summarize(rows, names, spec, info["workers"], info["wall_s"], 0.0, scen.config.duration_s, rule)
    if cf is not None:
        from f18_sil.core.campaign import file_summary

        s.update(file_summary(cf))
    s["cluster"] = {"address": args.cluster, "computed_now": info["computed"], "from_earlier": spec.runs -
                    info["computed"], "retried": info["retried"], "connect_s": info["t_connect_s"]}
    try:
        for name, text in _campaign_outputs(args, scen, rows, s, out).items():
            tmp = out / f".{name}.tmp"
            tmp.write_text(text)
            os.replace(tmp, out / name)
        own_files()
    except OSError as exc:
        return _write_failed("campaign", OutputDir(args.out, "--out"), exc)
    print(f"{scen.name}: campaign of {s['runs']} runs, seed {s['seed']}, on {args.cluster} "
          f"({info['computed']} computed now, {s['cluster']['from_earlier']} from before, {info['retried']} retried)")
    print(summary_table(s))
    print(f"results in {out}")
    return EXIT_OK


def cmd_campaign(args: argparse.Namespace) -> int:
    from f18_sil.core import scenario as sc
    from f18_sil.core.campaign import CampaignSpec, run_campaign, summary_table
    from f18_sil.core.metrics import acceptance_of
    from f18_sil.core.errors import F18SilError, ScenarioError

    cf = None
    try:
        # a cluster campaign streams into its folder and checks it itself (--resume continues one of ours)
        out_dir = None if args.cluster else _out_dir(args.out, args.overwrite, "campaign")
        if args.file:
            given = [o for o, v in (("SCENARIO", args.scenario), ("--runs", args.runs), ("--seed", args.seed),
                                    ("--set", args.set), ("--coefficients", args.coefficients),
                                    ("--factor-range", args.factor_range), ("--launch", args.launch)) if v]
            if given:
                raise ScenarioError(f"--file holds the campaign: {', '.join(given)} may not be given beside it")
            from f18_sil.core.dispersion import load_campaign_file

            cf, scen = load_campaign_file(args.file)
            args.seed = cf.seed
        else:
            if not args.scenario or args.runs is None:
                raise ScenarioError("SCENARIO and --runs are needed (or --file CAMPAIGN.yaml)")
            scen = sc.load(args.scenario, args.set, "multirate")
        from f18_sil.core.preflight import check_reference

        check_reference(scen.config)
        spec = CampaignSpec(runs=cf.runs if cf else args.runs, seed=cf.seed if cf else (args.seed or 1),
                            factor_range=tuple(args.factor_range or (0.3, 1.7)),
                            coefficients=tuple(args.coefficients or ()), workers=args.workers)
        bad = [c for c in spec.coefficients if c not in sc.AERO_COEFFICIENTS]
        if bad:
            raise ScenarioError(f"--coefficients {bad} are not coefficient names; allowed: "
                                f"{list(sc.AERO_COEFFICIENTS)}")
        if args.node and not args.launch:
            raise ScenarioError("--node needs --launch (the in-process campaign runs our laws; a node of yours runs "
                                "in the graph)")
        if args.launch:
            from f18_sil.ros.graph_campaign import check_node_specs

            check_node_specs(args.node)
        if args.resume and not args.cluster:
            raise ScenarioError("--resume needs --cluster (the results of a cluster campaign stream to DIR/results)")
        if args.cluster:
            from f18_sil.cluster import parse_cluster

            if args.launch:
                raise ScenarioError("--cluster and --launch exclude each other (a launch per run is this machine's)")
            parse_cluster(args.cluster)
    except F18SilError as exc:
        print(f"f18-sil campaign: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.cluster:
        return _cluster_campaign(args, scen, spec, cf)

    rule = acceptance_of(scen.resolved)
    names = tuple(scen.resolved["uncertainty"]["coefficients"])
    try:
        with out_dir as tmp:
            with _bar(spec.runs, "campaign", "runs", args) as bar:
                if args.launch:  # every run a launch of its own, its bag kept in DIR/bags
                    from f18_sil.ros.graph_campaign import run_graph_campaign

                    res = run_graph_campaign(args.scenario, args.set, args.node, rule, spec, names, tmp / "bags",
                                             scen.config.duration_s, lambda done, _total: bar.update(done))
                elif cf is not None:
                    from f18_sil.core.campaign import run_file_campaign

                    res = run_file_campaign(cf, scen, spec.workers, lambda done, _total: bar.update(done))
                else:
                    res = run_campaign(scen.config, rule, spec, names, lambda done, _total: bar.update(done))
            s = res["summary"]
            from f18_sil.cluster import SPEC_FILE

            (tmp / SPEC_FILE).write_text(json.dumps(_campaign_identity(args, scen, spec, cf), indent=1))
            for name, text in _campaign_outputs(args, scen, res["runs"], s, tmp).items():
                (tmp / name).write_text(text)
    except OSError as exc:
        return _write_failed("campaign", out_dir, exc)
    except F18SilError as exc:  # a launch of the campaign left no readable bag: nothing is written
        print(f"f18-sil campaign: {exc}; nothing was written to {str(out_dir.path)!r}", file=sys.stderr)
        return EXIT_ABORTED
    print(f"{scen.name}: campaign of {s['runs']} runs, seed {s['seed']}")
    print(summary_table(s))
    print(f"results in {out_dir.path}")
    return EXIT_OK


SCENARIO_HELP = ("a preset (paper-fc1-turn, ..., paper-fc2-helix; realistic-fc1-turn, ..., realistic-fc2-helix) or "
                 "a scenario YAML file (docs/SCENARIOS.md)")
SET_HELP = "override a dotted scenario key, e.g. outer.k_v0=3.0 or duration_s=20 (repeatable)"
BAG_HELP = "a bag folder (bags/<run-id>/) or its .mcap file"
EPILOG = """examples:
  f18-sil simulate paper-fc1-turn --out runs/fc1
  f18-sil simulate realistic-fc2-helix --set sensors.seed=3 --out runs/helix-s3
  f18-sil launch paper-fc1-turn --bag-dir bags
  f18-sil metrics bags/<run-id>
  f18-sil compare runs/fc1 runs/fc1-k1 --out runs/cmp   # a change (here a gain) against its baseline
  f18-sil launch paper-fc1-turn --real-time --foxglove   # watch it live in Foxglove (ws://127.0.0.1:8765)
  f18-sil campaign paper-fc1-turn --runs 100 --out runs/mc

exit codes: 0 COMPLETED; 2 REJECTED (bad input: one message naming the field and its allowed range, nothing
written); 3 ABORTED (a divergence, a fault, a node that died, SIGINT/SIGTERM: what ran is written and marked
ABORTED); 1 an internal error"""


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="f18-sil", description="F/A-18 robust trajectory control, software in the loop",
                                 epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                    help="print the version and exit")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND",
                            help="simulate, campaign, launch, metrics, compare, replay, plot (f18-sil COMMAND --help)")
    s = sub.add_parser("simulate", help="run a scenario in-process (no ROS)")
    s.add_argument("scenario", help=SCENARIO_HELP)
    s.add_argument("--mode", choices=("continuous", "multirate"), default=None,
                   help="override the scenario's mode")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=SET_HELP)
    s.add_argument("--out", required=True, help="output folder: a new or empty one, written when the run ends "
                                                "(a previous result of f18-sil only with --overwrite)")
    s.add_argument("--overwrite", action="store_true", help="replace --out if it holds a previous result of f18-sil "
                                                            "(and nothing else)")
    s.add_argument("--no-plots", action="store_true", help="skip the figures")
    s.add_argument("--engine", choices=("fast", "reference"), default="fast",
                   help="the loop compiled (default) or run as written in Python, in either mode; the results "
                        "are the same, bit for bit")
    s.add_argument("--quiet", action="store_true",
                   help="no progress bar on stderr (the continuous mode reports its steps)")
    s.set_defaults(func=cmd_simulate)

    ca = sub.add_parser("campaign", help="Monte-Carlo uncertainty campaign: N runs, each with its own design-model "
                                         "error (compiled kernel, one process per core)")
    ca.add_argument("scenario", nargs="?", default=None, help=SCENARIO_HELP + " (not with --file)")
    ca.add_argument("--file", default=None, metavar="CAMPAIGN.yaml",
                    help="a campaign file: the scenario, the keys that vary (dispersions) and the sampling "
                         "(monte_carlo, latin_hypercube, sobol); f18_sil/core/dispersion.py documents it")
    ca.add_argument("--runs", type=int, default=None, help="number of runs N")
    ca.add_argument("--seed", type=int, default=None, help="run i draws from default_rng([seed, i]) (default 1)")
    ca.add_argument("--factor-range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                    help="each coefficient's factor is uniform in [LO, HI] (default 0.3 1.7)")
    ca.add_argument("--coefficients", nargs="+", default=None,
                    help="coefficients to perturb (default: the scenario's uncertainty.coefficients)")
    ca.add_argument("--workers", type=int, default=0, help="worker processes (default 0: one per core)")
    ca.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=SET_HELP)
    ca.add_argument("--out", required=True, help="output folder: campaign.csv, summary.json (a new or empty one)")
    ca.add_argument("--overwrite", action="store_true", help="replace --out if it holds a previous result")
    ca.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    ca.add_argument("--no-plots", action="store_true",
                    help="skip the figures (DIR/figures: histograms, each input against the error, the failure "
                         "boundary in the two most influential inputs)")
    ca.add_argument("--launch", action="store_true",
                    help="run each draw through the ROS 2 graph (f18-sil launch, recorded: DIR/bags/), --workers "
                         "at a time (default 1); with our nodes the results are the in-process ones, bit for bit")
    ca.add_argument("--node", action="append", default=[], metavar="ROLE=PKG.MODULE:FUNCTION",
                    help="with --launch: ROLE run by your node in every run (docs/NODE_CONTRACT.md)")
    ca.add_argument("--cluster", default=None, metavar="local[:N]|tcp://HOST:PORT",
                    help="run on Dask: a local cluster of N worker processes, or a running scheduler; results "
                         "stream to DIR/results (Parquet) as they complete")
    ca.add_argument("--resume", action="store_true",
                    help="with --cluster: continue the campaign in --out, computing only the runs not on disk")
    ca.set_defaults(func=cmd_campaign)

    la = sub.add_parser("launch", help="run a scenario through the ROS 2 graph (one process per node), record it")
    la.add_argument("scenario", help=SCENARIO_HELP)
    la.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=SET_HELP)
    la.add_argument("--bag-dir", default="bags", help="bags go to BAG_DIR/<run-id>/ (default: bags)")
    la.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: a free one, 1..101)")
    la.add_argument("--composed", action="store_true",
                    help="all nodes in one process (one executor); the loop topics between them go within the "
                         "process, and to DDS for any reader outside it (docs/ECOSYSTEM.md)")
    la.add_argument("--composed-over-dds", action="store_true",
                    help="with --composed: the loop topics between the nodes over DDS, as between processes")
    la.add_argument("--group", default=None, metavar="ROLES",
                    help="controller nodes that share one process and executor, comma-separated (reference, outer, "
                         "inner), e.g. outer,inner: omega_v_cmd then stays in the process; the others keep theirs")
    la.add_argument("--compression", choices=("none", "zstd", "lz4"), default="none", help="MCAP chunk compression")
    la.add_argument("--timeout", type=float, default=3600.0, help="wall-clock limit for the whole run [s]")
    la.add_argument("--no-plots", action="store_true", help="skip the figures (BAG/figures/)")
    la.add_argument("--node-param", action="append", default=[], metavar="NAME=VALUE",
                    help="a node parameter outside the scenario: lockstep_timeout_s, start_timeout_s, max_held_steps, "
                         "inject_nan_state_at_step, inject_nan_command_at_step (repeatable)")
    la.add_argument("--engine", choices=("fast", "reference"), default="fast",
                    help="the nodes' arithmetic: compiled (default) or the readable reference steppers (same result)")
    la.add_argument("--real-time", nargs="?", type=float, const=1.0, default=None, metavar="FACTOR",
                    help="pace the plant against the wall clock (FACTOR sim s per wall s, default 1); commands are "
                         "held when late and missed deadlines counted")
    la.add_argument("--rt-priority", type=int, default=None, metavar="N",
                    help="run the loop's threads of the plant and controller processes (their main and Fast DDS "
                         "receive threads) at SCHED_FIFO priority N once they are set up (1..99; 0: time-shared); "
                         "default 50 with --real-time (as ros2_control), 1 in lockstep, where it keeps time-shared "
                         "threads from preempting the loop: the same results, a loop about a quarter shorter "
                         "(docs/PERFORMANCE.md); 0 with --composed, whose loop within one process gains nothing. "
                         "The recorder stays time-shared. Refused by the OS (no CAP_SYS_NICE "
                         "or RLIMIT_RTPRIO): the run goes on time-shared, with one line saying why if N was given "
                         "or in real time")
    la.add_argument("--foxglove", nargs="?", type=int, const=8765, default=None, metavar="PORT",
                    help="serve every topic live to Foxglove over its WebSocket protocol on 127.0.0.1:PORT (default "
                         "8765), from the recorder; with --real-time to watch at flight speed")
    la.add_argument("--foxglove-wait", action="store_true",
                    help="with --foxglove: start the run once a Foxglove client has subscribed (the plant waits "
                         "up to start_timeout_s, --node-param start_timeout_s=S)")
    la.add_argument("--quiet", action="store_true", help="no progress bar (simulated time) on stderr")
    la.add_argument("--node", action="append", default=[], metavar="ROLE=PKG.MODULE:FUNCTION",
                    help="run ROLE (reference, outer or inner) with your node: a Python entry point, started as "
                         "ros2 run starts a console script (docs/NODE_CONTRACT.md)")
    la.add_argument("--external", action="append", default=[], metavar="ROLE",
                    help="do not start ROLE: wait for the node you start yourself, on the domain and with the "
                         "parameters file the launcher prints")
    la.set_defaults(func=_cmd_launch)

    me = sub.add_parser("metrics", help="metrics of a recorded run, from the bag alone")
    me.add_argument("bag", help=BAG_HELP)
    me.add_argument("--json", action="store_true", help="print metrics.json instead of the table")
    me.set_defaults(func=cmd_metrics)

    rp = sub.add_parser("replay", help="publish a bag again with /clock (like ros2 bag play --clock)")
    rp.add_argument("bag", help=BAG_HELP)
    rp.add_argument("--rate", type=float, default=1.0, help="playback rate (0: as fast as possible)")
    rp.add_argument("--topics", nargs="+", default=None, help="only these topics")
    rp.add_argument("--wait-subscribers", type=float, default=0.0, metavar="SECONDS",
                    help="first wait until every topic has a subscriber (at most SECONDS)")
    rp.add_argument("--foxglove", nargs="?", type=int, const=8765, default=None, metavar="PORT",
                    help="also serve every message to Foxglove over its WebSocket protocol on 127.0.0.1:PORT "
                         "(default 8765); open ws://127.0.0.1:PORT in Foxglove, layout f18_sil/data/"
                         "foxglove_layout.json")
    rp.add_argument("--foxglove-wait", type=float, default=300.0, metavar="SECONDS",
                    help="with --foxglove: start playing once a Foxglove client subscribes, or after SECONDS "
                         "(default 300; 0: at once)")
    rp.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    rp.set_defaults(func=cmd_replay)

    co = sub.add_parser("compare", help="runs side by side against the first: what changed, every metric with its "
                        "difference, overlaid figures")
    co.add_argument("runs", nargs="+", metavar="RUN",
                    help="2 to 8 runs, the first the baseline: bag folders (or .mcap files) and simulate output "
                         "folders")
    co.add_argument("--out", default=None, help="also write compare.json and compare.png into this folder (a new or "
                    "empty one)")
    co.add_argument("--overwrite", action="store_true", help="replace --out if it holds a previous comparison")
    co.add_argument("--json", action="store_true", help="print the comparison as JSON instead of a table")
    co.set_defaults(func=cmd_compare)

    pl = sub.add_parser("plot", help="the figures of a recorded run")
    pl.add_argument("bag", help=BAG_HELP)
    pl.add_argument("--out", required=True, help="output folder of the figures (a new or empty one)")
    pl.add_argument("--overwrite", action="store_true", help="replace --out if it holds a previous result")
    pl.set_defaults(func=cmd_plot)
    return ap


def _cmd_launch(args: argparse.Namespace) -> int:
    from f18_sil.ros.launch import cmd_launch

    return cmd_launch(args)


def _read(bag: str, command: str):  # type: ignore[no-untyped-def]
    """The bag's contents, or None after one clear message (an unreadable bag is bad input: exit 2)."""
    from f18_sil.bag import BagError, read_bag

    try:
        contents = read_bag(bag)
    except BagError as exc:
        print(f"f18-sil {command}: {exc}", file=sys.stderr)
        return None
    if contents.kind == "TRUNCATED":
        print(f"f18-sil {command}: {contents.path}: TRUNCATED: {contents.kind_detail}; using the intact prefix",
              file=sys.stderr)
    return contents


def cmd_metrics(args: argparse.Namespace) -> int:
    from f18_sil.bag import bag_metrics
    from f18_sil.core.metrics import PAPER_RESULTS, engine_verdict, metrics_table

    from f18_sil.bag import BagError

    contents = _read(args.bag, "metrics")
    if contents is None:
        return EXIT_BAD_INPUT
    try:
        m = bag_metrics(contents)
        name = str((contents.scenario or {}).get("name", ""))
    except BagError as exc:
        print(f"f18-sil metrics: {contents.path}: CORRUPT: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    m["end_state"], m["end_reason"] = contents.end_state, contents.reason
    m["bag"] = {"kind": contents.kind, "detail": contents.kind_detail}
    m["message_counts"] = contents.counts
    m["loop_stats"] = contents.loop_stats
    code = EXIT_OK if contents.end_state == "COMPLETED" else EXIT_ABORTED
    if args.json:
        print(json.dumps(m, indent=2))
        return code
    paper = PAPER_RESULTS.get(name)
    print(f"{contents.path}: {name or '?'}, {contents.end_state} ({contents.reason})")
    print(metrics_table({"paper": paper, "bag": m} if paper else {"bag": m}))
    if engine_verdict(m):
        print(engine_verdict(m))
    for t, n in sorted(contents.counts.items()):
        print(f"  {t}: {n} messages")
    if contents.loop_stats:
        from f18_sil.ros.launch import format_loop_stats

        print(format_loop_stats(contents.loop_stats))
    return code


def cmd_replay(args: argparse.Namespace) -> int:
    from f18_sil.bag import BagError
    from f18_sil.ros.replay import replay

    try:
        with _bar(1, "replay", "msgs", args) as bar:
            counts = replay(args.bag, args.rate, args.topics, wait_subscribers_s=args.wait_subscribers,
                            foxglove_port=args.foxglove, foxglove_wait_s=args.foxglove_wait if args.foxglove else 0.0,
                            progress=bar.report)
    except BagError as exc:
        print(f"f18-sil replay: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for t, n in sorted(counts.items()):
        print(f"  {t}: {n} messages")
    return EXIT_OK


def cmd_compare(args: argparse.Namespace) -> int:
    from f18_sil.compare import comparison, figure, load_runs, text
    from f18_sil.core.errors import F18SilError

    try:
        out_dir = _out_dir(args.out, args.overwrite, "compare") if args.out else None
        runs = load_runs(args.runs)
    except F18SilError as exc:
        print(f"f18-sil compare: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    doc = comparison(runs)
    if out_dir is not None:
        try:
            with out_dir as tmp:
                (tmp / "compare.json").write_text(json.dumps(doc, indent=1))
                figure(runs, tmp / "compare.png")
        except OSError as exc:
            return _write_failed("compare", out_dir, exc)
    print(json.dumps(doc, indent=1) if args.json else text(doc))
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    from f18_sil.core.errors import F18SilError
    from f18_sil.plots import plot_run

    try:
        out_dir = _out_dir(args.out, args.overwrite, "plot")
    except F18SilError as exc:
        print(f"f18-sil plot: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    contents = _read(args.bag, "plot")
    if contents is None:
        return EXIT_BAD_INPUT
    try:
        with out_dir as tmp:
            names = [p.name for p in plot_run(contents.series, tmp, Path(contents.path).stem,
                                              scenario=contents.scenario, end=(contents.end_state, contents.reason))]
    except OSError as exc:
        return _write_failed("plot", out_dir, exc)
    for n in names:
        print(out_dir.path / n)
    return EXIT_OK


def _terminate(signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: list[str] | None = None) -> int:
    import signal

    if argv is None:  # the command's own process: SIGTERM unwinds as SIGINT does (temporary folders removed)
        signal.signal(signal.SIGTERM, _terminate)
        own_process()  # one BLAS thread, before numpy's import
    rest = sys.argv[1:] if argv is None else argv
    if rest[:2] == ["campaign", "rerun"]:  # one run of a campaign alone (f18_sil/rerun.py)
        from f18_sil.rerun import main as rerun_main

        return rerun_main(rest[2:])
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad usage, which is our bad-input code too
        return int(exc.code or 0)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("f18-sil: ABORTED: interrupted (SIGINT/SIGTERM); no result was written", file=sys.stderr)
        return EXIT_ABORTED
    except BrokenPipeError:
        # the reader of our output went away (`f18-sil metrics BAG --json | head`): the output was cut, by the
        # reader's choice; stdout is pointed at /dev/null so that the interpreter's final flush stays quiet
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:
        import errno

        if exc.errno not in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EROFS):
            raise
        # a write that no command's own handling met: numba's compiled-code cache (written on the first run after
        # an install or an edit); numba removes its own half-written file
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"f18-sil: ABORTED: a file could not be written{where}: {exc.strerror}; a full disk, a quota or a "
              "file-size limit", file=sys.stderr)
        return EXIT_ABORTED


if __name__ == "__main__":
    sys.exit(main())
