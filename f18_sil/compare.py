"""``f18-sil compare RUN_A RUN_B ...``: runs side by side, the way one change is checked against a baseline. A run
is a bag (a folder from ``f18-sil launch`` or its .mcap) or a ``f18-sil simulate`` output folder; the first is the
baseline. What is compared:

- the scenario keys that differ from the baseline (each run's resolved scenario: the bag's sealed manifest, or the
  output's ``scenario.resolved.yaml``), so that the table says what changed;
- every metric (the metrics.json keys), per component, with the difference to the baseline, absolute and relative;
- with ``--out DIR``: ``compare.json`` and ``compare.png``, the tracking errors, altitude with the reference, thrust
  and deflections of every run overlaid on one time axis, a run that diverged marked where it ended.

Every file read is checked first (a regular file, a size cap); a bag is read strictly (f18_sil.bag).
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from f18_sil.core.errors import F18SilError
from f18_sil.core.metrics import METRIC_KEYS, ROWS
from f18_sim.core.files import read_capped, read_text_capped

MAX_JSON_BYTES = 1 << 22
MAX_NPZ_BYTES = 1 << 31  # an 80 s run at 1 kHz is 30 MB
MAX_RUNS = 8
SIMULATE_FILES = ("metrics.json", "timeseries.npz", "scenario.resolved.yaml")


class CompareError(F18SilError, ValueError):
    """A RUN that is not a readable run, or a bad option; the message names it."""


@dataclass
class Run:
    label: str
    path: Path
    kind: str  # "bag" or "simulate"
    scenario: dict[str, Any]
    metrics: dict[str, Any]
    series: dict[str, np.ndarray]  # t_s, x (n, 13), X1r_ft (n, 3), delta_rad (n, 3)
    end_state: str
    reason: str


def _flat(doc: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(doc, dict):
        out: dict[str, Any] = {}
        for k, v in doc.items():
            out.update(_flat(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: doc}


def load_run(arg: str, field: str = "RUN") -> Run:
    """A bag or a ``simulate`` output folder; CompareError naming ``field`` and the path otherwise."""
    p = Path(arg)
    if p.is_dir() and all((p / f).exists() for f in SIMULATE_FILES):
        return _load_simulate(p, field)
    from f18_sil.bag import BagError, bag_metrics, read_bag

    try:
        c = read_bag(p)
    except BagError as exc:
        raise CompareError(f"{field} = {arg!r} is neither a bag nor a simulate output folder "
                           f"({', '.join(SIMULATE_FILES)}): {exc}") from None
    s = c.series
    series = {"t_s": np.asarray(s["t_s"]), "x": np.asarray(s["x"]), "X1r_ft": np.asarray(s["X1r_ft"]),
              "delta_rad": np.asarray(s["delta_rad"])}
    scenario = dict(c.scenario or {})
    swapped = _swapped_nodes(c.metadata)
    if swapped:  # a role run by a user's node is a change like a key's (launch --node/--external)
        scenario["nodes"] = swapped
    return Run(c.path.parent.name, p, "bag", scenario, bag_metrics(c), series, c.end_state, c.reason)


def _swapped_nodes(metadata: dict[str, dict[str, str]]) -> dict[str, str]:
    """The roles of a bag's run that were not ours (the run record's ``nodes_json``), role -> what ran it."""
    from f18_sil.bag import RUN_RECORD

    try:
        nodes = json.loads(metadata.get(RUN_RECORD, {}).get("nodes_json", "{}"))
    except ValueError:
        return {}
    if not isinstance(nodes, dict):
        return {}
    return {str(r): str(v) for r, v in nodes.items() if v != f"f18-{r}"}


def _load_simulate(p: Path, field: str) -> Run:
    where = f"{field} = {str(p)!r}"
    try:
        metrics = json.loads(read_text_capped(p / "metrics.json", f"{field}/metrics.json", MAX_JSON_BYTES,
                                              CompareError))
        scenario = yaml.safe_load(read_text_capped(p / "scenario.resolved.yaml", f"{field}/scenario.resolved.yaml",
                                                   MAX_JSON_BYTES, CompareError))
        raw = read_capped(p / "timeseries.npz", f"{field}/timeseries.npz", MAX_NPZ_BYTES, CompareError)
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            series = {k: np.asarray(z[k], dtype=float) for k in ("t_s", "x", "X1r_ft", "delta_rad")}
        status: dict[str, Any] = {}
        if (p / "status.json").exists():
            status = json.loads(read_text_capped(p / "status.json", f"{field}/status.json", MAX_JSON_BYTES,
                                                 CompareError))
    except (ValueError, KeyError, OSError, yaml.YAMLError) as exc:
        if isinstance(exc, CompareError):
            raise
        raise CompareError(f"{where}: not a readable simulate output: {str(exc)[:200]}") from None
    n = len(series["t_s"])
    if not (isinstance(metrics, dict) and isinstance(scenario, dict) and series["x"].shape == (n, 13)
            and series["X1r_ft"].shape == (n, 3) and series["delta_rad"].shape == (n, 3)):
        raise CompareError(f"{where}: not a readable simulate output: metrics, scenario or time series of the "
                           "wrong shape")
    return Run(p.name, p, "simulate", scenario, metrics, series, str(status.get("end_state", "?")),
               str(status.get("reason", "")))


def labels_unique(runs: list[Run]) -> None:
    """Letters in front of the names: A (the baseline), B, ... (two runs may have the same folder name)."""
    for i, r in enumerate(runs):
        r.label = f"{chr(ord('A') + i)}: {r.label}"


def scenario_changes(base: Run, other: Run) -> list[tuple[str, Any, Any]]:
    """(key, baseline value, this run's value) of every scenario key that differs."""
    a, b = _flat(base.scenario), _flat(other.scenario)
    return [(k, a.get(k), b.get(k)) for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]


def _components(key: str, v: Any) -> list[tuple[str, float | None]]:
    """A metric as (name, value) rows: 3-lists per axis or surface, [lo, hi] pairs per surface."""
    if v is None:
        return []
    if isinstance(v, bool):
        return [(key, float(v))]
    if isinstance(v, (int, float)):
        return [(key, float(v))]
    names = ("x", "y", "z") if "error" in key else ("idle", "max") if key == "thrust_limit_s" else ("a", "r", "e")
    out = []
    for n, c in zip(names, v):
        if isinstance(c, list):
            out += [(f"{key}[{n}].lo", float(c[0])), (f"{key}[{n}].hi", float(c[1]))]
        else:
            out.append((f"{key}[{n}]", None if c is None else float(c)))
    return out


def comparison(runs: list[Run]) -> dict[str, Any]:
    """The compare.json document: the runs, what changed, and every metric component with its differences."""
    base = runs[0]
    rows: dict[str, dict[str, Any]] = {}
    for key in METRIC_KEYS:
        for r in runs:
            for name, v in _components(key, r.metrics.get(key)):
                rows.setdefault(name, {})[r.label] = v
    table = []
    for name, vals in rows.items():
        b = vals.get(base.label)
        entry = {"metric": name, "values": {r.label: vals.get(r.label) for r in runs}, "difference": {},
                 "relative": {}}
        for r in runs[1:]:
            v = vals.get(r.label)
            if b is not None and v is not None:
                entry["difference"][r.label] = v - b
                entry["relative"][r.label] = (v - b) / abs(b) if b != 0 else None
        table.append(entry)
    return {"baseline": base.label,
            "runs": [{"label": r.label, "path": str(r.path), "kind": r.kind, "end_state": r.end_state,
                      "reason": r.reason, "scenario": r.scenario.get("name")} for r in runs],
            "changes": {r.label: [{"key": k, "baseline": a, "value": v} for k, a, v in scenario_changes(base, r)]
                        for r in runs[1:]},
            "metrics": table}


def _num(v: float | None) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.6g}"


def text(doc: dict[str, Any]) -> str:
    """The comparison as a terminal table."""
    labels = [r["label"] for r in doc["runs"]]
    lines = [f"{r['label']}  {r['path']}  ({r['kind']}, {r['scenario']}, {r['end_state']})" for r in doc["runs"]]
    for label, changes in doc["changes"].items():
        if not changes:
            lines.append(f"{label[:1]} differs from A in no scenario key")
        for c in changes:
            lines.append(f"{label[:1]} differs from A: {c['key']} = {c['value']!r} (A: {c['baseline']!r})")
    human = {k: lbl for lbl, k in ROWS}

    def row_name(metric: str) -> str:
        key, _, rest = metric.partition("[")
        label = human.get(key, key)
        if not rest:
            return label
        comp, _, part = rest.partition("]")
        for group in ("(x, y, z)", "(a, r, e)", "(a; r; e)", "idle, max"):
            if group in label:
                label = label.replace(group, {"idle": "idle", "max": "max"}.get(comp, comp))
                break
        return label + (f" {part.lstrip('.')}" if part else "")
    header = ["metric"] + [lbl[:1] for lbl in labels] + [f"{lbl[:1]} - A" for lbl in labels[1:]]
    body = []
    for m in doc["metrics"]:
        if m["metric"] == "diverged":
            row = ["diverged"] + [{None: "-", 0.0: "no", 1.0: "yes"}[m["values"][lbl]] for lbl in labels]
            body.append(row + ["" for _ in labels[1:]])
            continue
        row = [row_name(m["metric"])] + [_num(m["values"][lbl]) for lbl in labels]
        for lbl in labels[1:]:
            d, rel = m["difference"].get(lbl), m["relative"].get(lbl)
            row.append("-" if d is None else f"{d:+.4g}" + (f" ({100 * rel:+.2f}%)" if rel is not None else ""))
        body.append(row)
    widths = [max(len(r[i]) for r in body + [header]) for i in range(len(header))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines += ["", fmt.format(*header), fmt.format(*["-" * w for w in widths])] + [fmt.format(*r) for r in body]
    return "\n".join(lines)


def figure(runs: list[Run], path: Path) -> Path:
    """Every run overlaid: the tracking errors, altitude with the baseline's reference, thrust, the deflections,
    each line its series' min-max envelope (f18_sil.plots.envelope: every peak drawn); the title says what each
    run changed."""
    from f18_sil.plots import envelope, plt

    fig, ax = plt.subplots(4, 2, figsize=(12, 11), sharex=True)
    panels = [(ax[0, 0], "E_rx [ft]"), (ax[1, 0], "E_ry [ft]"), (ax[2, 0], "E_rz [ft]"), (ax[3, 0], "altitude [ft]"),
              (ax[0, 1], "T_x [lbf]"), (ax[1, 1], "delta_a [deg]"), (ax[2, 1], "delta_r [deg]"),
              (ax[3, 1], "delta_e [deg]")]
    for i, r in enumerate(runs):
        s = r.series
        t, x, X1r, d = s["t_s"], s["x"], s["X1r_ft"], np.degrees(s["delta_rad"])
        err = x[:, 0:3] - X1r
        label = r.label + ("" if r.end_state == "COMPLETED" else f" ({r.end_state} at {s['t_s'][-1]:.2f} s)")
        ys = [err[:, 0], err[:, 1], err[:, 2], -x[:, 2], x[:, 12], d[:, 0], d[:, 1], d[:, 2]]
        for (a, _), y in zip(panels, ys):
            line, = a.plot(*envelope(t, y), lw=1.0, label=label)
            if r.end_state != "COMPLETED":
                a.plot(t[-1:], y[-1:], "x", color=line.get_color(), ms=9)
        if i == 0:
            ax[3, 0].plot(*envelope(t, -X1r[:, 2]), "k--", lw=0.8, label="reference (A)")
    for a, name in panels:
        a.set_ylabel(name)
        a.grid(True, alpha=0.3)
    ax[0, 0].legend(fontsize=8, loc="best")
    ax[3, 0].legend(fontsize=8, loc="best")
    for a in ax[3]:
        a.set_xlabel("t [s]")
    changed = []
    for r in runs[1:]:
        ch = scenario_changes(runs[0], r)
        what = ", ".join(f"{k} = {v!r}" for k, _, v in ch[:4]) + (f" (+{len(ch) - 4} more)" if len(ch) > 4 else "")
        changed.append(f"{r.label[:1]}: {what or 'the same scenario'}")
    fig.suptitle(f"compare, baseline {runs[0].label} ({runs[0].scenario.get('name', '?')})\n" + "; ".join(changed),
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def load_runs(args: list[str]) -> list[Run]:
    if not 2 <= len(args) <= MAX_RUNS:
        raise CompareError(f"RUN: {len(args)} runs given; allowed: 2 to {MAX_RUNS} (the first is the baseline)")
    runs = [load_run(a, f"RUN {chr(ord('A') + i)}") for i, a in enumerate(args)]
    labels_unique(runs)
    return runs
