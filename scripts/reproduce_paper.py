#!/usr/bin/env python3
"""Reproduce the paper's study and write docs/RESULTS.md (with figures in docs/figures/).

For each of the four paper cases, at the paper's uncertainty (design-model factor 0.3): the paper's numbers, and ours
in continuous and in multirate mode for three settings: the literal reading (sat boundary layer 0.001 on every outer
channel, the design model's acceleration in s1, Eq. 43 filter: ERRATA E11, E12); the boundary layers of ERRATA E13
(0.5 ft/s^2, Eq. 43 filter); and the project setting (the presets: 3 ft/s^2, measured acceleration without surface
forces, first-order hold, ERRATA E14). Then an uncertainty sweep (factor 0.3 to 1.7 in steps of 0.2) in multirate,
project setting, with both rate transitions; and a step-size check of the continuous mode.
Runs use both cores (one process per run). Takes about 35 minutes on the 2-core reference machine.

Usage: python scripts/reproduce_paper.py [--quick] [--jobs N] [--out docs]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from f18_sil.core import scenario as sc  # noqa: E402
from f18_sil.core.closed_loop import simulate  # noqa: E402
from f18_sil.core.metrics import PAPER_RESULTS, deflection_range_deg, metrics_of_run, metrics_table  # noqa: E402
from f18_sil.core.metrics import Acceptance, accepted as accept_metrics  # noqa: E402
from f18_sil.core.errors import F18SilError  # noqa: E402
from f18_sil.core.safe_io import OutputFiles, read_text_capped  # noqa: E402

CASES = ("paper-fc1-turn", "paper-fc1-helix", "paper-fc2-turn", "paper-fc2-helix")
FACTORS = (0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5, 1.7)

#: the reasoning at the top of RESULTS.md (the tables below it are measured)
PREAMBLE = """## How to read this

**Our plant is not the paper's.** The paper takes its coefficients from its Ref. 39, a table we do not have.
Ours are derived at trim from the public polynomial F/A-18 model (shared/params/README.md,
`f18_sim/core/derivation.py`). The structure (Eqs. 1-5) is the paper's, but the numbers differ. Our FC1 alpha0 is
0.0835 rad (the paper prints 0.0691). The public model has no speed derivatives. Its m_alpha = +2.0 1/s^2 makes the
bare airframe pitch-unstable at FC1. The deflection sign conventions may differ from Ref. 39's. So the paper's
figures cannot be matched digit for digit. What can be compared: the structure of the responses, the magnitudes,
and whether the paper's claim holds, i.e. that the two-layer controller tracks the climbing turn and the helix
with the design model 70% off.

**Settings compared, all at the paper's uncertainty** (design model = 0.3 x the aerodynamic force derivatives
C_Lalpha, C_LV, C_Dalpha, C_DV, C_Qbeta, C_QV; ERRATA E10, README "Readings"):

* *literal reading*: sgn replaced by sat with eps = 0.001 on every outer channel (as the paper does for the inner
  laws), the design model's own acceleration in s1 (E12), and the Eq. (43) filter. This is the paper read as
  printed, and it is the trap ERRATA E11/E12 describe.
* *ERRATA E13 eps*: boundary layers (0.5, 0.5, 0.5 ft/s^2, 0.1 rad), measured acceleration without surface forces,
  Eq. (43) filter.
* *project setting* (the presets): boundary layers (3, 3, 3 ft/s^2, 0.1 rad), measured acceleration without surface
  forces, and in multirate the first-order-hold rate transition (E14). The boundary layers and the acceleration
  source are what make the paper's claim hold in all four cases; with Eq. (43) discretised as ERRATA E15 says
  (the filter's output averaged over each inner period), the filter holds too (the sweep's "Eq. 43 filter" rows),
  and the first-order hold removes its ripple (FC1 turn: peak aileron and rudder 2.9 and 2.0 deg instead of 9.8
  and 7.2, chatter 0.1-0.4 deg/s instead of 13-20). Each is argued in the README, "Readings we had to choose".

"continuous" is the paper's setting: every law is evaluated at every RK4 stage, at 2 kHz (see the step-size table at
the end). "multirate" is the discrete law of the ROS 2 graph: outer 50 Hz, inner 500 Hz, plant 1 kHz.

**Acceptance**: bounded, max position error within 10 ft, final turn error below 0.01 ft, deflections
within |delta_a| <= 25 deg, |delta_r| <= 30 deg, delta_e in [-24, +10.5] deg (signed ranges, as the HARV limits),
no chattering. Chattering is stated as the total variation of each deflection per second (deg/s), computed on the
plant-rate samples.

**Why the paper's errors are larger than ours.** The paper reports max errors of 4.6-11 ft and, in the helix, final
errors of several feet, which it attributes to f_omega* = 0. Ours are below 1 ft. Our inner loop is not the reason: it
also runs with f_omega* = 0 (E9). We cannot tell how much of the difference comes from Ref. 39's coefficients and
how much from the paper's (unstated) outer boundary layers and integration; we report what we measure.

**Beyond the paper.** The uncertainty sweep shows where the controller holds for design-model factors from 0.3
(70% low) to 1.7 (70% high), with both rate transitions. The paper's Assumption 1 (Eq. 17, ||Delta B_s B_s*^-1|| <
1) holds for the lift terms alone above a factor of about 0.5, but with our coefficient set the side-force term
dominates (the table below, at trim): it fails at every factor of the sweep but 1.0, and for an error of C_Qbeta
alone above about 1.7% at FC1 and 1.0% at FC2 (the norm is nearly linear in that error). So the paper's stability
argument covers none of the uncertain cases, and what holds there holds by margin, not by the proof.
"""


def assumption1_table() -> list[str]:
    """||Delta B_s B_s*^-1|| (2-norm) at trim, for the design-model factors of the sweep: the six force derivatives
    scaled together, the lift terms alone, and C_Qbeta alone with a small error (Assumption 1 needs < 1)."""
    import numpy as np

    from f18_outer_ctrl.core.smc import DesignModel
    from f18_sil.core import scenario as sc
    from f18_sim.core.eom import Plant

    rows = ["| condition | scaled | " + " | ".join(f"x{f:g}" for f in (0.3, 0.5, 0.7, 0.9, 1.1, 1.3)) + " | C_Qbeta "
            "+1% | C_Qbeta +2% |", "|---|---|" + "---|" * 8]
    for preset in ("paper-fc1-turn", "paper-fc2-turn"):
        truth = sc.load(preset).config.truth
        x = Plant(truth).trim_state()

        def B_s(params):  # type: ignore[no-untyped-def]
            _, _, B_jerk, _, B_beta = DesignModel(params).terms(x)
            return np.vstack([B_jerk, B_beta])

        def norm(params) -> str:  # type: ignore[no-untyped-def]
            Bn = B_s(params)
            return f"{np.linalg.norm((B_s(truth) - Bn) @ np.linalg.inv(Bn), 2):.3g}"

        for label, names in (("all six", sc.DEFAULT_UNCERTAIN), ("lift (C_Lalpha, C_LV)", ["C_Lalpha", "C_LV"])):
            cells = [norm(truth.scaled(f, names)) for f in (0.3, 0.5, 0.7, 0.9, 1.1, 1.3)]
            q = [norm(truth.scaled(1.0 + e, ["C_Qbeta"])) for e in (0.01, 0.02)] if label == "all six" else ["", ""]
            rows.append(f"| {truth.name} | {label} | " + " | ".join(cells + q) + " |")
    return ["Assumption 1 at trim, ||Delta B_s B_s*^-1|| (2-norm; it needs < 1):", ""] + rows


def run_one(job: tuple[str, list[str], str, bool, str]) -> dict:
    case, overrides, mode, keep_series, fig_dir = job
    scen = sc.load(case, overrides, mode)
    t0 = time.perf_counter()
    res = simulate(scen.config, scen.mode)
    wall = time.perf_counter() - t0
    m = metrics_of_run(res)
    out = {"case": case, "overrides": overrides, "mode": mode, "metrics": m, "wall_s": wall, "reason": res.reason,
           "delta_range_deg": deflection_range_deg(res.delta_rad)}
    if keep_series:
        from f18_sil.plots import plot_run

        end = ("ABORTED" if res.diverged else "COMPLETED", f"diverged: {res.reason}" if res.diverged else "")
        out["figures"] = [f"figures/{p.name}" for p in plot_run(res.as_arrays(), fig_dir, figure_tag(job),
                                                                 scenario=scen.resolved, end=end)]
    return out


def figure_tag(job: tuple) -> str:
    case, overrides, mode = job[0], job[1], job[2]
    return f"{case}_{mode}_{setting_tag(overrides)}"


def setting_tag(overrides: list[str]) -> str:
    """A short file-name tag for a run's setting."""
    ov = [o for o in overrides if not o.startswith(("duration_s", "rates.continuous_hz=2000"))]
    for label, s in (("literal", LITERAL), ("e13eps", E13), ("project", [])):
        if ov == s:
            return label
    return "_".join(f"{o.split('=')[0].split('.')[-1]}-{o.split('=', 1)[1]}" for o in ov)


def accepted(r: dict) -> tuple[bool, str]:
    return accept_metrics(r["metrics"], r["delta_range_deg"], Acceptance("paper", r["case"].endswith("turn")))


LITERAL = ["outer.eps_x=0.001", "outer.eps_y=0.001", "outer.eps_z=0.001", "outer.eps_beta=0.001",
           "outer.accel_source=design", "inner.omega_v_dot_source=filter"]
E13 = ["outer.eps_x=0.5", "outer.eps_y=0.5", "outer.eps_z=0.5", "inner.omega_v_dot_source=filter"]
SETTINGS = (("literal reading", LITERAL), ("ERRATA E13 eps", E13), ("project setting", []))
CONVERGENCE_HZ = (1000, 2000, 4000)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 s runs, for a smoke test of the script")
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (processes)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    ap.add_argument("--out", default=str(ROOT / "docs"),
                    help="folder of RESULTS.md, results.json and figures/ (files of a previous study in it are "
                         "replaced only with --overwrite; any other file of the same name is refused)")
    ap.add_argument("--overwrite", action="store_true", help="replace the files of a previous study in --out")
    ap.add_argument("--from-json", action="store_true", help="re-render RESULTS.md from OUT/results.json, no runs")
    args = ap.parse_args()
    try:
        return study(args)
    except F18SilError as exc:
        print(f"reproduce_paper: {exc}", file=sys.stderr)
        return 2


def study(args: argparse.Namespace) -> int:
    import shutil
    import tempfile

    out = OutputFiles(args.out, "--out", overwrite=args.overwrite, kind="reproduce_paper")
    if args.from_json:
        data = json.loads(read_text_capped(Path(args.out) / "results.json", "results.json", 1 << 26))
        out.check(["RESULTS.md"])
        with tempfile.TemporaryDirectory() as tmp:
            write_markdown(data["runs"], Path(tmp) / "RESULTS.md", data["elapsed_s"], data["quick"], Path(args.out))
            out.write_bytes("RESULTS.md", (Path(tmp) / "RESULTS.md").read_bytes())
        return 0
    base = ["duration_s=20"] if args.quick else []
    filt = ["inner.omega_v_dot_source=filter"]
    fig_tmp = tempfile.mkdtemp(prefix="f18-study-figures-")  # ours: the figures go to --out at the end
    jobs = []
    for hz in CONVERGENCE_HZ:  # the slowest first, so that the pool stays busy; 2 kHz is the regular run below
        if hz != 2000:
            jobs.append((CASES[0], base + [f"rates.continuous_hz={hz}"], "continuous", False, fig_tmp))
    for case in CASES:
        for _, ov in SETTINGS:
            for mode in ("continuous", "multirate"):
                # the project setting's continuous run names its rate, so that the step-size table finds it
                ov2 = ov if (ov or mode == "multirate") else ["rates.continuous_hz=2000"]
                jobs.append((case, base + ov2, mode, True, fig_tmp))
        for f in FACTORS:
            jobs.append((case, base + [f"uncertainty.factor={f}"], "multirate", False, fig_tmp))
            jobs.append((case, base + [f"uncertainty.factor={f}"] + filt, "multirate", False, fig_tmp))
    figures = [f"figures/{figure_tag(j)}_{page}.png" for j in jobs if j[3] for page in ("states", "controls")]
    try:
        out.check(["results.json", "RESULTS.md"] + figures)  # before any run: refused, nothing written
        t0 = time.time()
        from f18_sil.progress import Progress

        with ProcessPoolExecutor(max_workers=args.jobs) as pool, \
                Progress(len(jobs), "reproduce_paper", "runs", quiet=args.quiet) as bar:
            results = []
            for r in pool.map(run_one, jobs):  # in order: the bar moves as the earliest unfinished run ends
                results.append(r)
                bar.update(len(results))
        elapsed = time.time() - t0
        for name in figures:
            out.write_bytes(name, (Path(fig_tmp) / Path(name).name).read_bytes())
        out.write_text("results.json", json.dumps({"runs": results, "elapsed_s": elapsed, "quick": args.quick},
                                                  indent=1))
        md = Path(fig_tmp) / "RESULTS.md"
        write_markdown(results, md, elapsed, args.quick, Path(args.out))
        out.write_bytes("RESULTS.md", md.read_bytes())
    finally:
        shutil.rmtree(fig_tmp, ignore_errors=True)  # our own temporary folder (mkdtemp above)
    print(f"{len(results)} runs in {elapsed:.0f} s; wrote {out.folder / 'RESULTS.md'}")
    return 0


def _find(results, case, mode, overrides):
    for r in results:
        if r["case"] == case and r["mode"] == mode and [o for o in r["overrides"] if not o.startswith("duration")] \
                == overrides:
            return r
    return None


def write_markdown(results: list[dict], path: Path, elapsed: float, quick: bool, out: Path) -> None:
    """RESULTS.md at ``path``; the realism ladder comes from ``out``/realism.json (scripts/realism.py)."""
    L = ["# Results: the paper's study reproduced", "",
         f"Generated by `scripts/reproduce_paper.py` on {time.strftime('%Y-%m-%d')} ({platform.machine()}, "
         f"{platform.python_version()}, {len(results)} runs in {elapsed:.0f} s on 2 processes)"
         + (" -- QUICK 20 s RUNS, not the study" if quick else "") + ".", "",
         "Every number below was measured by that script; rerun it to regenerate this file.", ""]
    L += PREAMBLE.splitlines() + [""] + assumption1_table() + [""]
    for case in CASES:
        L += [f"## {case}", ""]
        cols = {"paper": PAPER_RESULTS[case]}
        rows = []
        for label, ov in SETTINGS:
            for mode in ("continuous", "multirate"):
                ov2 = ov if (ov or mode == "multirate") else ["rates.continuous_hz=2000"]
                rows.append((f"{label}, {mode}", _find(results, case, mode, ov2)))
        for label, r in rows:
            if r:
                cols[label] = r["metrics"]
        L += [metrics_table(cols, markdown=True), ""]
        for label, r in rows:
            if r:
                ok, why = accepted(r)
                L.append(f"- {label}: {'ACCEPTED' if ok else 'not accepted'} ({why}); end: {r['reason'][:160]}; "
                         f"wall {r['wall_s']:.1f} s")
        L.append("")
        for label, r in rows:
            if r and r.get("figures"):
                L.append(f"{label}: " + " ".join(f"[{Path(f).name}](figures/{Path(f).name})" for f in r["figures"]))
        L += ["", f"### Uncertainty sweep, {case} (multirate)", "",
              "| factor | rate transition | diverged | max error x, y, z [ft] | final error x, y, z [ft] | "
              "peak deflection a, r, e [deg] | chatter a, r, e [deg/s] | accepted |",
              "|---|---|---|---|---|---|---|---|"]
        for f in FACTORS:
            for tr, ov in (("FOH", [f"uncertainty.factor={f}"]),
                       ("Eq. 43 filter", [f"uncertainty.factor={f}", "inner.omega_v_dot_source=filter"])):
                r = _find(results, case, "multirate", ov)
                if not r:
                    continue
                m = r["metrics"]
                ok, why = accepted(r)
                L.append(f"| {f} | {tr} | {'yes at %.2f s' % m['t_final_s'] if m['diverged'] else 'no'} | "
                         + " | ".join(", ".join(f"{v:.3g}" for v in m[k]) for k in
                                      ("max_abs_error_ft", "final_abs_error_ft", "max_abs_deflection_deg",
                                       "chatter_deg_per_s"))
                         + f" | {'yes' if ok else 'no: ' + why} |")
        holding = [f for f in FACTORS if accepted(_find(results, case, "multirate",
                                                        [f"uncertainty.factor={f}"]))[0]]
        L += ["", f"Factors accepted with FOH: {holding or 'none'}; smallest (largest uncertainty): "
              f"{min(holding) if holding else 'none'}.", ""]
    L += ["## Step size of the continuous mode", "",
          f"{CASES[0]}, project setting, RK4 with the laws at every stage:", "",
          "| rate [Hz] | max error x, y, z [ft] | final error x, y, z [ft] | peak deflection a, r, e [deg] |",
          "|---|---|---|---|"]
    for hz in CONVERGENCE_HZ:
        r = _find(results, CASES[0], "continuous", [f"rates.continuous_hz={hz}"])
        if r:
            m = r["metrics"]
            L.append(f"| {hz} | " + " | ".join(", ".join(f"{v:.6g}" for v in m[k]) for k in
                                               ("max_abs_error_ft", "final_abs_error_ft", "max_abs_deflection_deg"))
                     + " |")
    L += ["", *generated_section(out, "realism.py", "realism.json", "ladder_markdown", "Realism ladder"), "",
          *generated_section(out, "dispersion_study.py", "dispersion.json", "render",
                             "Dispersion study of the realistic presets")]
    path.write_text("\n".join(L) + "\n")


def generated_section(out: Path, script: str, data_file: str, render: str, title: str) -> list[str]:
    """The section ``script`` generates in RESULTS.md, between its markers, rendered by its function ``render`` from
    ``out``/``data_file``, so that RESULTS.md keeps it when this script writes the file again."""
    import importlib.util

    from docsection import markers

    path = Path(__file__).with_name(script)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    src = out / data_file
    body = (getattr(module, render)(json.loads(read_text_capped(src, data_file, 1 << 26))) if src.is_file()
            else f"## {title}\n\nNot measured yet: see `python scripts/{script} --help`.")
    begin, end = markers(f"scripts/{script}")
    return [begin, "", body, "", end]


if __name__ == "__main__":
    sys.exit(main())
