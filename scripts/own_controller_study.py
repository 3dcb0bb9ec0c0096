#!/usr/bin/env python3
"""Your own controller in the loop, measured: the example inner loop (examples/ndi_inner.py, NDI of the rate dynamics)
against the paper's inner loop on the four paper cases, through the full ROS 2 graph, recorded.

Each case runs three times through ``f18-sil launch`` (one process per node): the paper's inner node, the example
started by the launcher (``--node inner=examples.ndi_inner:main``) and the example started by this script as an
external node (``--external inner``, on the domain and with the parameters file the launcher prints). The two runs of
the example must be bit for bit the same; ``f18-sil compare`` puts each against the paper's inner loop.

    python scripts/own_controller_study.py --out runs/own-controller [--cases paper-fc1-turn] \\
        [--write docs/OWN_CONTROLLER.md [--overwrite]]

About 3 x 4 launches of 80 s (minutes each on two shared cores).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CASES = ("paper-fc1-turn", "paper-fc1-helix", "paper-fc2-turn", "paper-fc2-helix")
EXAMPLE = "examples.ndi_inner:main"
ROWS = (("max |E_r| (x, y, z) [ft]", "max_abs_error_ft"), ("RMS |E_r| (x, y, z) [ft]", "rms_error_ft"),
        ("max |delta| (a, r, e) [deg]", "max_abs_deflection_deg"), ("chatter (a, r, e) [deg/s]", "chatter_deg_per_s"),
        ("max T_x [lbf]", "max_thrust_lbf"))
RUNS = (("paper inner", [], False), ("NDI, --node", ["--node", f"inner={EXAMPLE}"], False),
        ("NDI, --external", ["--external", "inner"], True))


def launch(case: str, bag_root: Path, extra: list[str], external: bool = False,
           timeout_s: float = 1800.0) -> tuple[int, str, Path | None]:
    """One ``f18-sil launch``; with ``external``, the example started here as the external inner node. Returns
    (exit code, output, bag folder)."""
    from f18_sil.ros.launch import parse_external_instructions

    cmd = [sys.executable, "-m", "f18_sil.cli", "launch", case, "--bag-dir", str(bag_root), "--no-plots", "--quiet",
           *extra]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out, node = [], None
    assert proc.stdout is not None
    t_end = time.monotonic() + timeout_s
    for line in proc.stdout:
        out.append(line)
        got = parse_external_instructions(line) if external and node is None else None
        if got is not None:
            env, ros_args = got
            node = subprocess.Popen([sys.executable, "-m", "f18_sil.ros.entry", "user", "inner", EXAMPLE, *ros_args],
                                    cwd=ROOT, env=dict(os.environ, **env), stdout=subprocess.DEVNULL,
                                    stderr=subprocess.STDOUT)
        if time.monotonic() > t_end:
            proc.kill()
    rc = proc.wait()
    if node is not None:
        try:
            node.wait(timeout=30)  # it exits on the run's end state
        except subprocess.TimeoutExpired:
            node.terminate()
            node.wait()
    text = "".join(out)
    m = re.search(r"^bag: (.+)$", text, re.M)
    return rc, text, Path(m.group(1)) if m else None


def study(cases: tuple[str, ...], out: Path) -> dict:
    import numpy as np

    from f18_sil.bag import bag_metrics, read_bag
    from f18_sil.compare import comparison, load_runs, text

    results = {}
    for case in cases:
        runs = {}
        for name, extra, external in RUNS:
            t0 = time.perf_counter()
            rc, log, bag = launch(case, out / "bags", extra, external)
            if bag is None:
                raise SystemExit(f"{case} ({name}): no bag (exit {rc}):\n{log[-3000:]}")
            c = read_bag(bag)
            runs[name] = {"bag": bag, "rc": rc, "wall_s": time.perf_counter() - t0, "end_state": c.end_state,
                          "reason": c.reason, "metrics": bag_metrics(c), "x": c.series["x"],
                          "delta": c.series["delta_rad"]}
            print(f"{case}: {name}: {c.end_state} in {runs[name]['wall_s']:.0f} s", flush=True)
        a, b = runs["NDI, --node"], runs["NDI, --external"]
        same = a["x"].shape == b["x"].shape and bool(np.array_equal(a["x"], b["x"])
                                                     and np.array_equal(a["delta"], b["delta"]))
        doc = comparison(load_runs([str(runs["paper inner"]["bag"]), str(a["bag"])]))
        (out / f"compare-{case}.txt").write_text(text(doc))
        results[case] = {"runs": {n: {k: (str(v) if isinstance(v, Path) else v) for k, v in r.items()
                                      if k not in ("x", "delta")} for n, r in runs.items()},
                         "node_equals_external": same, "compare": text(doc)}
    return results


def _fmt(v) -> str:  # type: ignore[no-untyped-def]
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(c) for c in v)
    if isinstance(v, bool) or v is None:
        return str(v)
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def render(results: dict) -> str:
    diffs = [(max(abs(a - b) for a, b in zip(r["runs"]["paper inner"]["metrics"]["max_abs_error_ft"],
                                              r["runs"]["NDI, --node"]["metrics"]["max_abs_error_ft"])), case)
             for case, r in results.items()]
    worst_diff, worst_case = max(diffs)
    lines = ["# Your own controller in the loop: the example inner loop against the paper's", "",
             "Generated by `scripts/own_controller_study.py` (each case three times through `f18-sil launch`, one "
             "process per node, recorded). The example, `examples/ndi_inner.py`, is nonlinear dynamic inversion of "
             "the rate dynamics on the nominal (design) model with a first-order rate command (tau = 0.05 s) and "
             "no robust term; the paper's inner loop is Eqs. (31)-(43). The outer loop, the reference and the plant "
             "are ours in every run. How to write such a node: docs/NODE_CONTRACT.md.", "",
             f"Over the {len(results)} cases the two inner loops' maximum tracking errors differ by at most "
             f"{worst_diff:.3g} ft per axis ({worst_case}); every run of the example started with `--external` is "
             f"{'bit for bit' if all(r['node_equals_external'] for r in results.values()) else 'NOT always'} its "
             "run started with `--node`.", ""]
    for case, r in results.items():
        runs = r["runs"]
        lines += [f"## {case}", "", "| metric | paper inner (f18-inner) | NDI (`--node inner=...`) |", "|---|---|---|"]
        for label, key in ROWS:
            lines.append(f"| {label.replace('|', chr(92) + '|')} | {_fmt(runs['paper inner']['metrics'].get(key))} | "
                         f"{_fmt(runs['NDI, --node']['metrics'].get(key))} |")
        lines.append(f"| end state | {runs['paper inner']['end_state']} | {runs['NDI, --node']['end_state']} |")
        same = "bit for bit the run of `--node`" if r["node_equals_external"] else "NOT equal to the run of `--node`"
        lines += ["", f"The same example started as `--external inner` (by the study, from the command the launcher "
                  f"printed): {runs['NDI, --external']['end_state']}, {same}.", "",
                  "`f18-sil compare` (A: the paper's inner loop, B: the example):", "", "```",
                  re.sub(r"(?<=\s)/\S*/(bags/)", r"\1", r["compare"].rstrip()), "```", ""]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=None, help="a new folder for the bags and the compare outputs")
    ap.add_argument("--render", default=None, metavar="JSON",
                    help="render the document again from a study's own_controller.json (no runs)")
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    ap.add_argument("--write", default=None, metavar="FILE", help="write the document into FILE")
    ap.add_argument("--overwrite", action="store_true", help="replace FILE if this script wrote it before")
    args = ap.parse_args()
    from f18_sil.core.errors import F18SilError
    from f18_sil.core.safe_io import OutputFiles

    if args.render:
        results = json.loads(Path(args.render).read_text())
    else:
        if not args.out:
            ap.error("--out is needed (or --render JSON)")
        out = Path(args.out)
        try:
            out.mkdir(parents=True)
        except OSError as exc:
            ap.error(f"--out = {args.out!r}: a new folder is needed ({exc.strerror})")
        results = study(tuple(args.cases), out)
        (out / "own_controller.json").write_text(json.dumps(results, indent=2, default=str))
    doc = render(results)
    if not args.write:
        sys.stdout.write(doc)
        return 0
    try:
        files, name = OutputFiles.for_file(args.write, "--write", args.overwrite, "own_controller_study")
        files.write_text(name, doc)
    except F18SilError as exc:
        ap.error(str(exc))
    print(f"wrote {args.write}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
