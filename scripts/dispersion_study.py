"""The dispersion study of the four realistic presets (docs/RESULTS.md, "Dispersion study"): for each, a campaign file
(f18_sil/core/dispersion.py) run with `f18-sil campaign --file`, its summary and figures kept in docs/.

Each run disperses the design model's six coefficients, the inner loop's five control derivatives, the actuator lag,
the command delay, the aircraft's state at engagement (every state of Eqs. 1-5 but the horizontal position, with the
reference engaged on it: `initial.reference: aircraft`), the turbulence and the sensor noise. Acceptance is the
realistic rule (f18_sil.core.metrics.Acceptance): completed, max error as navigated <= 10 ft, never on maximum thrust,
chatter below 5 deg/s, deflections within the study's ranges.

    python scripts/dispersion_study.py --work DIR [--runs N] [--cluster local:2] [--write-doc]
    python scripts/dispersion_study.py --collect DIR --write-doc    # the campaigns already in DIR
    python scripts/dispersion_study.py --from-json --write-doc      # render docs/ again from docs/dispersion.json

DIR must be new or empty: the campaigns are written there (DIR/<case>/) and kept; with --write-doc the summaries go
to docs/dispersion.json, the figures to docs/figures/dispersion/ and the section into docs/RESULTS.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from f18_sil.core.safe_io import read_text_capped  # noqa: E402
from f18_sil.core.scenario import REALISTIC_PRESETS  # noqa: E402

RUNS = 2500
SEED = 1
SAMPLING = "latin_hypercube"
SETS = ["initial.reference=aircraft"]
#: the dispersions of every case (campaign-file items): the model, the command path, the state at engagement, the
#: air and the sensors
DISPERSIONS = [
    {"key": "uncertainty.factors", "range": [0.5, 1.5]},
    {"key": "uncertainty.inner_factors", "range": [0.8, 1.2]},
    {"key": "actuators.lag_s", "range": [0.03, 0.08]},
    {"key": "rates.command_delay_steps", "range": [0, 4]},
    {"key": "initial.dz_ft", "range": [-500.0, 500.0]},
    {"key": "initial.dV_ft_s", "range": [-30.0, 30.0]},
    {"key": "initial.dchi_deg", "range": [-10.0, 10.0]},
    {"key": "initial.dgamma_deg", "range": [-3.0, 3.0]},
    {"key": "initial.dmu_deg", "range": [-10.0, 10.0]},
    {"key": "initial.dalpha_deg", "range": [-2.0, 2.0]},
    {"key": "initial.dbeta_deg", "range": [-2.0, 2.0]},
    {"key": "initial.dp_deg_s", "range": [-5.0, 5.0]},
    {"key": "initial.dq_deg_s", "range": [-5.0, 5.0]},
    {"key": "initial.dr_deg_s", "range": [-5.0, 5.0]},
    {"key": "initial.dT_lbf", "range": [-1000.0, 1000.0]},
    {"key": "turbulence.seed", "seed": True},
    {"key": "sensors.seed", "seed": True},
]
FIGURES = ("boundary.png", "inputs.png")
#: the bounds of the realistic rule, as the start of each part of a run's ``why``
REASONS = ("diverged", "max error", "maximum thrust", "chatter", "range")
DOC_JSON = ROOT / "docs" / "dispersion.json"
FIG_DIR = ROOT / "docs" / "figures" / "dispersion"


def campaign_file(case: str, runs: int) -> dict:
    return {"scenario": case, "set": SETS, "runs": runs, "seed": SEED, "sampling": SAMPLING,
            "dispersions": DISPERSIONS}


def run_case(case: str, runs: int, work: Path, cluster: str | None) -> None:
    """One case's campaign through the CLI, as a user runs it, into ``work``/``case``."""
    d = work / case
    d.mkdir()
    f = d / "campaign-file.yaml"
    f.write_text(yaml.safe_dump(campaign_file(case, runs), sort_keys=False))
    cmd = [str(Path(sys.executable).with_name("f18-sil")), "campaign", "--file", str(f), "--out", str(d / "campaign"),
           "--quiet"]
    if cluster:
        cmd += ["--cluster", cluster]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{case}: f18-sil campaign exited {r.returncode}:\n{r.stderr[-2000:]}")


def collect(work: Path) -> dict:
    """The study's record from the campaigns in ``work`` (one folder per case, as :func:`run_case` leaves them)."""
    cases = []
    for case in REALISTIC_PRESETS:
        d = work / case / "campaign"
        s = json.loads(read_text_capped(d / "summary.json", "summary.json", 1 << 26))
        per_axis = [s["worst_runs"].get(f"max_abs_tracking_error_ft[{a}]", []) for a in "xyz"]
        firsts = [lst[0] for lst in per_axis if lst]
        cases.append({"case": case, "dir": str(d), "summary": s, "reasons": reasons(d),
                      "worst": max(firsts, key=lambda w: w["value"]) if firsts else None,
                      "campaign_file": yaml.safe_load(read_text_capped(work / case / "campaign-file.yaml",
                                                                       "campaign-file.yaml", 1 << 20))})
    mtime = max((work / c / "campaign" / "summary.json").stat().st_mtime for c in REALISTIC_PRESETS)
    return {"date": datetime.date.fromtimestamp(mtime).isoformat(), "host_cpus": os.cpu_count(), "cases": cases}


def _pct_row(m: dict, key: str) -> str:
    comps = [m.get(f"{key}[{a}]") for a in "xyz"]
    if comps[0] is None:
        return ""
    worst = {q: max(c[q] for c in comps) for q in ("p50", "p95", "p99", "max")}
    return " / ".join(f"{worst[q]:.3g}" for q in ("p50", "p95", "p99", "max"))


def render(data: dict) -> str:
    """The RESULTS.md section from the study's record."""
    cases = data["cases"]
    total = sum(c["summary"]["runs"] for c in cases)
    L = ["## Dispersion study of the realistic presets", "",
         f"Measured by `scripts/dispersion_study.py` on {data['date']}: {total:,} runs, {cases[0]['summary']['runs']:,}"
         f" of each realistic preset (80 s, multirate, our compiled loop), {SAMPLING.replace('_', ' ')} sampling, "
         f"seed {SEED}, `{' '.join(SETS)}`, in {sum(c['summary']['wall_s'] for c in cases):.0f} s on "
         f"{cases[0]['summary']['workers']} worker processes. Each run disperses:", "",
         "| key | range |", "|---|---|"]
    for d in DISPERSIONS:
        rng = "its own seed" if d.get("seed") else "[{:g}, {:g}]".format(*d["range"])
        each = ", each coefficient" if d["key"].startswith("uncertainty.") else ""
        L.append(f"| `{d['key']}` | {rng}{each} |")
    L += ["", "The state at engagement is the trim plus the `initial.*` offsets, and the reference engages on it "
          "(position, V, chi, gamma as the aircraft measures them), so the loops start on the reference and its "
          "filters bring the aircraft to the maneuver's commands; the horizontal position is left out (with an "
          "engaged reference it only moves the whole run). A run is accepted by the realistic rule: "
          f"{cases[0]['summary']['acceptance'].split(': ', 1)[1]}.", "",
          "| case | completed | accepted (95% CI) | max error as navigated [ft]: p50 / p95 / p99 / max | "
          "most influential inputs (abs. Spearman rho against the error) |", "|---|---|---|---|---|"]
    for c in cases:
        s = c["summary"]
        lo, hi = s["accepted_ci95"]
        infl = ", ".join(f"`{k}` {v:.2f}" for k, v in list(s.get("influence", {}).items())[:3])
        L.append(f"| {c['case']} | {s['completed']:,} / {s['runs']:,} | {100 * s['accepted_fraction']:.1f}% "
                 f"[{100 * lo:.1f}, {100 * hi:.1f}] | {_pct_row(s['metrics'], 'max_abs_tracking_error_ft')} | {infl} |")
    L += ["", "Runs that failed each bound (a run can fail several):", "",
          "| case | " + " | ".join(REASONS) + " |", "|---|" + "---|" * len(REASONS)]
    for c in cases:
        L.append(f"| {c['case']} | " + " | ".join(f"{c['reasons'].get(k, 0):,}" for k in REASONS) + " |")
    L += ["", "The failure boundary of each case, the acceptance rate over the two most influential inputs with every "
          "run on it (`boundary.png` of its campaign), and each input against the error (`inputs.png`):", ""]
    for c in cases:
        a, b = c["summary"].get("boundary_inputs", ["", ""])
        L += [f"**{c['case']}** (boundary in `{a}` and `{b}`)", "",
              f"![{c['case']} failure boundary](figures/dispersion/{c['case']}_boundary.png)",
              f"![{c['case']} inputs](figures/dispersion/{c['case']}_inputs.png)", ""]
        w = c.get("worst")
        if w:
            L += [f"Its worst completed run by error as navigated, run {w['index']} ({w['value']:.3g} ft), again "
                  f"alone: `f18-sil campaign rerun DIR --run {w['index']} --out OUT`, or through the graph with a "
                  f"bag: `--launch`.", ""]
    L.append("Campaign files, summaries and the wall times: docs/dispersion.json. Each case's whole campaign "
             "(campaign.csv, the record to rerun any run) is in the `--work` folder the script was given.")
    return "\n".join(L)


def reasons(campaign_dir: Path) -> dict[str, int]:
    """How many runs failed each bound (by the start of each reason in ``why``)."""
    import csv

    out = {k: 0 for k in REASONS}
    with open(campaign_dir / "campaign.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["accepted"] == "True":
                continue
            for part in row["why"].split("; "):
                for k in REASONS:
                    if k in part:
                        out[k] += 1
                        break
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", help="a new or empty folder for the four campaigns (kept)")
    ap.add_argument("--runs", type=int, default=RUNS, help=f"runs per case (default {RUNS})")
    ap.add_argument("--cluster", default=None, help="as f18-sil campaign --cluster (default: the process pool)")
    ap.add_argument("--write-doc", action="store_true", help="write docs/dispersion.json, docs/figures/dispersion/ "
                    "and the section of docs/RESULTS.md")
    ap.add_argument("--collect", metavar="DIR", help="no runs: the study of the campaigns a --work DIR holds")
    ap.add_argument("--from-json", action="store_true", help="render from docs/dispersion.json, no runs")
    args = ap.parse_args()
    if args.from_json:
        data = json.loads(read_text_capped(DOC_JSON, "dispersion.json", 1 << 26))
    elif args.collect:
        data = collect(Path(args.collect))
    else:
        if not args.work:
            ap.error("--work DIR is needed (or --collect DIR, or --from-json)")
        if not 1 <= args.runs <= 1_000_000:
            ap.error(f"--runs = {args.runs}; allowed: an integer in [1, 1000000]")
        work = Path(args.work)
        if work.exists() and (not work.is_dir() or any(work.iterdir())):
            ap.error(f"--work = {args.work!r} exists and is not an empty folder")
        work.mkdir(parents=True, exist_ok=True)
        for case in REALISTIC_PRESETS:
            run_case(case, args.runs, work, args.cluster)
            print(f"{case}: done", flush=True)
        data = collect(work)
    text = render(data)
    print(text)
    if args.write_doc:
        from docsection import replace_section

        if not args.from_json:  # the figures and the record, from the campaigns' folders
            FIG_DIR.mkdir(parents=True, exist_ok=True)
            for c in data["cases"]:
                for name in FIGURES:
                    shutil.copyfile(Path(c["dir"]) / "figures" / name, FIG_DIR / f"{c['case']}_{name}")
            record = {**data, "cases": [{k: v for k, v in c.items() if k != "dir"} for c in data["cases"]]}
            DOC_JSON.write_text(json.dumps(record, indent=1) + "\n")  # without this machine's folders
        replace_section(ROOT / "docs" / "RESULTS.md", "scripts/dispersion_study.py", text)
        print("wrote docs/dispersion.json, docs/figures/dispersion/ and the section of docs/RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
