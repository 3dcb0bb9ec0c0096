#!/usr/bin/env python3
"""Render the measured sections of docs/PERFORMANCE.md from the JSON that scripts/bench.py writes:

    python scripts/perf_doc.py [bench.json]
    python scripts/perf_doc.py --commands A.json B.json ...   # whole commands (and a launch's phases), a column each
    python scripts/perf_doc.py --cluster docs/bench_cluster.json          # campaigns: process pool against Dask

The reasoning around the sections is written by hand."""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def fmt(v):  # type: ignore[no-untyped-def]
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return ", ".join(f"{k} {fmt(x)}" for k, x in v.items())
    return str(v)


COMMAND_KEYS = (("wall_s", "whole process [s]"), ("loop_s_as_printed", "of which the loop [s]"),
                ("graph_run_s_as_printed", "of which the graph run [s]"))
PHASES = (("imports_s", "imports (the CLI, the core, numpy)"),
          ("scenario_and_preflight_s", "scenario, preflight (loads the compiled reference)"),
          ("loop_s", "the loop (its compiled code loaded)"), ("metrics_s", "metrics"),
          ("timeseries_npz_s", "timeseries.npz"), ("matplotlib_import_s", "matplotlib's import"),
          ("figures_s", "the two figures"))


def commands_section(paths: list[Path]) -> str:
    """One table of the whole-command rows of ``paths`` (``bench.py --commands`` JSONs, a column each in the order
    given; the rows are those of the first), and one of simulate's phases."""
    runs = [json.loads(p.read_text()) for p in paths]
    labels = [f"{r.get('version', p.stem)} ({r['date']})" for r, p in zip(runs, paths)]
    head = "| command | " + " | ".join(labels) + " | target |"
    L = ["## Whole commands", "",
         "What a user waits for (`python scripts/bench.py --commands`: each command a fresh process, on "
         f"{runs[0]['machine']}). The columns are runs of two versions alternated within minutes on this host "
         "(host steal: " + ", ".join("n/a" if r.get("host_steal_pct") is None else f"{r['host_steal_pct']:.1f}%"
                                    for r in runs) + "); compare a column "
         "with its neighbours, not with a figure from another day.", "", head,
         "|" + "---|" * (len(runs) + 2)]
    for i, row in enumerate(runs[0]["rows"]):
        if row["stage"].startswith(("command: simulate's phases", "command: launch's phases")):
            continue
        for key, what in COMMAND_KEYS:
            if key not in row:
                continue
            vals = [r["rows"][i].get(key) if i < len(r["rows"]) else None for r in runs]
            cells = " | ".join("-" if v is None else f"{v:.2f}" for v in vals)
            stage = row["stage"].removeprefix("command: ")
            L.append(f"| {stage}: {what} | {cells} | {row.get('target', '') if key == 'wall_s' else ''} |")
    L += ["", "Where the seconds of `f18-sil simulate` go (its phases timed one after the other in one process; "
          "the command itself, in versions that have `f18_sil.forked`, imports matplotlib in a forked process while "
          "the run computes and draws the two pages on two cores, so its whole is less than their sum):", "",
          "| phase | " + " | ".join(labels) + " |", "|" + "---|" * (len(runs) + 1)]
    phase_rows = [next((x for x in r["rows"] if x["stage"].startswith("command: simulate's phases")), {})
                  for r in runs]
    for key, what in PHASES:
        cells = " | ".join("-" if key not in p else f"{p[key]:.2f}" for p in phase_rows)
        L.append(f"| {what} | {cells} |")
    return "\n".join(L + launch_phases_tables(runs, labels))


def launch_phases_tables(runs: list[dict], labels: list[str]) -> list[str]:
    """The traced launch of each column (scripts/launch_phases.py), phase by phase, and the last column's launch
    process by process."""
    traced = [next((x for x in r["rows"] if x["stage"].startswith("command: launch's phases")), {}) for r in runs]
    if not any("phases" in t for t in traced):
        return []
    names = list(next(t for t in traced if "phases" in t)["phases"])
    L = ["", "Where the seconds of `f18-sil launch` go (a 0.1 s run with its figures, one process per node, "
         "recorded; timed from outside by `scripts/launch_phases.py`, each phase a span of the command's wall "
         "time):", "", "| phase [s] | " + " | ".join(labels) + " |", "|" + "---|" * (len(runs) + 1)]
    for name in names:
        cells = " | ".join(f"{t['phases'][name]:.2f}" if name in t.get("phases", {}) else "-" for t in traced)
        L.append(f"| {name} | {cells} |")
    cells = " | ".join(f"{t['whole_s']:.2f}" if "whole_s" in t else "-" for t in traced)
    L.append(f"| **whole command** | {cells} |")
    last = next((i for i in range(len(traced) - 1, -1, -1) if "processes" in traced[i]), None)
    if last is None:
        return L
    L += ["", f"The same launch process by process ({labels[last]}; seconds after the launcher began; imports "
          "exclusive of the packages each imports in turn; the node processes start and load at once on two "
          "cores, so their wall time is their CPU time shared):", "",
          "| process | started | interpreter | imports | compiled code loaded | rclpy.init, nodes | set up at "
          "| exit at | CPU |", "|---|---|---|---|---|---|---|---|---|"]
    for p in traced[last]["processes"]:
        imp = sum(p["imports_s"].values())
        top = ", ".join(f"{k} {v:.2f}" for k, v in list(p["imports_s"].items())[:3])
        up = "" if p["set_up_at_s"] is None else f"{p['set_up_at_s']:.2f}"
        L.append(f"| {p['process']} | {p['started_s']:.2f} | {p['interpreter_s']:.2f} | {imp:.2f} ({top}) | "
                 f"{p['compiled_code_s']:.2f} | {p['ros_set_up_s']:.2f} | {up} | {p['exit_s']:.2f} | "
                 f"{p['cpu_s']:.2f} |")
    return L


def cluster_section(path: Path) -> str:
    """The campaign rows of ``bench.py --cluster``: the process pool against a local Dask cluster, the cost per run
    and per task, and what a 10^6-run campaign costs from them."""
    b = json.loads(path.read_text())
    pool, dask = b["rows"][0], b["rows"][1]
    per, proj = b["rows"][2], b["rows"][3]
    L = ["## Campaigns on Dask", "",
         f"`python scripts/bench.py --cluster` on {b['date']} ({b['machine']}, host steal {b['host_steal_pct']:.1f}%): "
         "the same runs on the process pool and on `--cluster local:2`, one after the other.", "",
         "| | wall [s] | runs per s | against the pool |", "|---|---|---|---|",
         f"| {pool['stage']} | {pool['wall_s']:.1f} | {pool['runs_per_s']:.2f} | 1 |",
         f"| {dask['stage']} | {dask['wall_s']:.1f} (of which {dask['of_which_cluster_start_s']:.1f} s to start "
         f"the cluster) | {dask['runs_per_s']:.2f} | {dask['throughput_vs_pool']:.3f} "
         f"({dask['throughput_vs_pool_after_start']:.3f} once started) |", "",
         f"Results equal the pool's, run by run: {dask['results_equal_the_pool']}. A run costs "
         f"{per['run_wall_s_mean']:.3f} s of a worker on average; the scheduler's overhead is "
         f"{1e3 * per['scheduler_overhead_per_task_s']:.2f} ms per task ({per['trivial_tasks']} trivial tasks "
         "through the same cluster).", "",
         "What 10^6 runs would take, from these two numbers (" + proj["assumes"] + "; the larger of the runs' "
         "time over the workers and the scheduler's time over the tasks):", "",
         "| workers | wall |", "|---|---|"]
    for n, t in proj["wall_s_by_workers"].items():
        L.append(f"| {n.split()[0]} | {t / 3600:.2f} h |")
    return "\n".join(L)


def main() -> int:
    if len(sys.argv) > 2 and sys.argv[1] == "--cluster":
        from docsection import replace_section

        replace_section(ROOT / "docs" / "PERFORMANCE.md", "scripts/perf_doc.py --cluster",
                        cluster_section(Path(sys.argv[2])))
        print("wrote the Dask section of docs/PERFORMANCE.md")
        return 0
    if len(sys.argv) > 2 and sys.argv[1] == "--commands":
        from docsection import replace_section

        replace_section(ROOT / "docs" / "PERFORMANCE.md", "scripts/perf_doc.py --commands",
                        commands_section([Path(a) for a in sys.argv[2:]]))
        print("wrote the whole-command section of docs/PERFORMANCE.md")
        return 0
    src = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "bench.json"
    b = json.loads(src.read_text())
    L = ["## Measured", "",
         f"Measured by `scripts/bench.py`{' --quick' if b['quick'] else ''} on {b['date']} ({b['machine']}); every "
         "row of one table comes from the same run, so that the ratios hold on any machine. The targets are those of "
         "scripts/bench.py.",
         ""]
    for r in b["rows"]:
        L.append(f"### {r['stage']}")
        L.append("")
        L += [f"- {k}: {fmt(v)}" for k, v in r.items() if k not in ("stage", "processes")]
        L.append("")
    from docsection import replace_section

    replace_section(ROOT / "docs" / "PERFORMANCE.md", "scripts/perf_doc.py", "\n".join(L))
    print("wrote the measured section of docs/PERFORMANCE.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
