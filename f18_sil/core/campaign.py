"""Monte-Carlo uncertainty campaigns: N runs of one scenario, each with its own draw of the design-model error.

Run ``i`` of a campaign with seed ``s`` scales each coefficient ``c`` of ``uncertainty.coefficients`` in the outer
loop's design model by a factor drawn uniformly from ``[lo, hi]`` with ``numpy.random.default_rng([s, i])``, so any
single run can be reproduced alone (``run_one(base, s, i, ...)``) and the campaign does not depend on the number of
workers. Runs use the compiled multirate kernel; the workers are processes (one per core by default).
"""

from __future__ import annotations

import math
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from multiprocessing import get_context
from typing import Any

import numpy as np

from f18_sil.core.closed_loop import ClosedLoopConfig, simulate_multirate
from f18_sil.core.loop import SeriesBuffer
from f18_sil.core.errors import ScenarioError, out_of_range
from f18_sil.core.metrics import Acceptance, accepted, acceptance_of, deflection_range_deg, metrics_of_run


@dataclass(frozen=True)
class CampaignSpec:
    runs: int
    seed: int = 1
    factor_range: tuple[float, float] = (0.3, 1.7)
    coefficients: tuple[str, ...] = ()  # empty: the scenario's uncertainty.coefficients
    workers: int = 0  # 0: one per core

    def __post_init__(self) -> None:
        if not isinstance(self.runs, int) or not 1 <= self.runs <= 1_000_000:
            raise ScenarioError(out_of_range("campaign.runs", self.runs, "an integer in [1, 1000000]"))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise ScenarioError(out_of_range("campaign.seed", self.seed, "an integer in [0, 2**63)"))
        lo, hi = self.factor_range
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi <= 10.0):
            raise ScenarioError(out_of_range("campaign.factor_range", self.factor_range, "0 < lo <= hi <= 10"))
        if not isinstance(self.workers, int) or not 0 <= self.workers <= 256:
            raise ScenarioError(out_of_range("campaign.workers", self.workers, "an integer in [0, 256] (0: cores)"))


def draw_factors(seed: int, index: int, names: tuple[str, ...], factor_range: tuple[float, float]
                 ) -> dict[str, float]:
    """The factors of run ``index``: independent uniform draws, one per coefficient, in ``names`` order."""
    rng = np.random.default_rng([seed, index])
    lo, hi = factor_range
    return {n: float(v) for n, v in zip(names, rng.uniform(lo, hi, size=len(names)))}


_LOCAL = threading.local()


def _buffer() -> SeriesBuffer:
    """This thread's series memory (a Dask worker runs tasks in several threads): a run's result is reduced to its
    row before the thread's next run."""
    if not hasattr(_LOCAL, "buffer"):
        _LOCAL.buffer = SeriesBuffer()
    return _LOCAL.buffer


def run_one(base: ClosedLoopConfig, rule: Acceptance, seed: int, index: int, names: tuple[str, ...],
            factor_range: tuple[float, float]) -> dict[str, Any]:
    """One campaign run: its factors, end state, metrics, deflection ranges and acceptance."""
    factors = draw_factors(seed, index, names, factor_range)
    cfg = replace(base, nominal_outer=base.truth.scaled_each(factors, f"*mc{index}"))
    t0 = time.perf_counter()
    res = simulate_multirate(cfg, "fast", _buffer())
    m = metrics_of_run(res)
    rng_deg = deflection_range_deg(res.delta_rad)
    ok, why = accepted(m, rng_deg, rule)
    return {"index": index, "factors": factors, "end_state": "ABORTED" if res.diverged else "COMPLETED",
            "reason": res.reason, "metrics": m, "delta_range_deg": rng_deg, "accepted": ok, "why": why,
            "wall_s": time.perf_counter() - t0}


def run_dispersed(resolved: dict[str, Any], truth: Any, rule: Acceptance, index: int, values: dict[str, Any],
                  over: dict[str, Any]) -> dict[str, Any]:
    """One run of a campaign file (f18_sil.core.dispersion): the base scenario with run ``index``'s keys
    ``over``; the row as run_one's, its dimension values under ``factors``."""
    from f18_sil.core.dispersion import scenario_of_run

    cfg = scenario_of_run(resolved, truth, over).config
    t0 = time.perf_counter()
    res = simulate_multirate(cfg, "fast", _buffer())
    m = metrics_of_run(res)
    rng_deg = deflection_range_deg(res.delta_rad)
    ok, why = accepted(m, rng_deg, rule)
    return {"index": index, "factors": values, "overrides": over,
            "end_state": "ABORTED" if res.diverged else "COMPLETED", "reason": res.reason, "metrics": m,
            "delta_range_deg": rng_deg, "accepted": ok, "why": why, "wall_s": time.perf_counter() - t0}


def file_runs(cf: Any) -> list[tuple[int, dict[str, Any], dict[str, Any]]]:
    """(index, dimension values, scenario keys) of every run of a campaign file."""
    from f18_sil.core.dispersion import overrides, run_values, samples

    u = samples(cf)
    out = []
    for i in range(cf.runs):
        values = run_values(cf, u[i], i)
        out.append((i, values, overrides(cf, values)))
    return out


def _init_file_worker(resolved: dict[str, Any], truth: Any, rule: Acceptance) -> None:
    from f18_sil.core.closed_loop import compiled_loop

    compiled_loop()
    _WORKER.update(resolved=resolved, truth=truth, rule=rule)


def _file_work(item: tuple[int, dict[str, Any], dict[str, Any]]) -> dict[str, Any]:
    w = _WORKER
    return run_dispersed(w["resolved"], w["truth"], w["rule"], item[0], item[1], item[2])


def run_file_campaign(cf: Any, scen: Any, workers: int = 0, progress: Any = None) -> dict[str, Any]:
    """Every run of a campaign file on a process pool of this machine; {"runs": [...], "summary": {...}}."""
    from f18_sil.core.closed_loop import compiled_loop

    rule = acceptance_of(scen.resolved)
    items = file_runs(cf)
    workers = workers or (os.cpu_count() or 1)
    t0 = time.perf_counter()
    compiled_loop()
    t_compile = time.perf_counter() - t0
    results: list[dict[str, Any]] = []
    t1 = time.perf_counter()
    if workers == 1:
        for it in items:
            results.append(run_dispersed(scen.resolved, scen.config.truth, rule, *it))
            if progress:
                progress(len(results), cf.runs)
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_init_file_worker,
                                 initargs=(scen.resolved, scen.config.truth, rule)) as pool:
            for r in pool.map(_file_work, items, chunksize=max(1, min(16, cf.runs // (4 * workers)))):
                results.append(r)
                if progress:
                    progress(len(results), cf.runs)
    spec = CampaignSpec(runs=cf.runs, seed=cf.seed, workers=workers)
    s = summarize(results, tuple(d.name for d in cf.dims), spec, workers, time.perf_counter() - t1, t_compile,
                  scen.config.duration_s, rule)
    s.update(file_summary(cf))
    return {"runs": results, "summary": s}


def file_summary(cf: Any) -> dict[str, Any]:
    """What a campaign file's summary says instead of a factor range: its sampling and its dispersions."""
    return {"sampling": cf.sampling, "factor_range": None, "dispersions": [d.__dict__ for d in cf.dims]}


_WORKER: dict[str, Any] = {}


def _init_worker(base: ClosedLoopConfig, rule: Acceptance, seed: int, names: tuple[str, ...],
                 factor_range: tuple[float, float]) -> None:
    from f18_sil.core.closed_loop import compiled_loop

    compiled_loop()  # load the compiled loop once per worker (from the cache the parent filled)
    _WORKER.update(base=base, rule=rule, seed=seed, names=names, factor_range=factor_range)


def _work(index: int) -> dict[str, Any]:
    w = _WORKER
    return run_one(w["base"], w["rule"], w["seed"], index, w["names"], w["factor_range"])


def run_campaign(base: ClosedLoopConfig, rule: Acceptance, spec: CampaignSpec, default_names: tuple[str, ...],
                 progress: Any = None) -> dict[str, Any]:
    """All runs of ``spec``; returns {"runs": [...] in index order, "summary": {...}}."""
    from f18_sil.core.closed_loop import compiled_loop

    names = tuple(spec.coefficients) or tuple(default_names)
    if not names:
        raise ScenarioError("campaign: no coefficients to perturb (uncertainty.coefficients is empty)")
    workers = spec.workers or (os.cpu_count() or 1)
    t0 = time.perf_counter()
    compiled_loop()  # compile (or load) in the parent first, so that the workers only load the cache
    t_compile = time.perf_counter() - t0
    results: list[dict[str, Any]] = []
    t1 = time.perf_counter()
    if workers == 1:
        for i in range(spec.runs):
            results.append(run_one(base, rule, spec.seed, i, names, spec.factor_range))
            if progress:
                progress(len(results), spec.runs)
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_init_worker,
                                 initargs=(base, rule, spec.seed, names, spec.factor_range)) as pool:
            chunk = max(1, min(16, spec.runs // (4 * workers)))
            for r in pool.map(_work, range(spec.runs), chunksize=chunk):
                results.append(r)
                if progress:
                    progress(len(results), spec.runs)
    wall = time.perf_counter() - t1
    return {"runs": results, "summary": summarize(results, names, spec, workers, wall, t_compile, base.duration_s,
                                                       rule)}


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else math.nan


def summarize(results: list[dict[str, Any]], names: tuple[str, ...], spec: CampaignSpec, workers: int,
              wall_s: float, compile_s: float, duration_s: float, rule: Acceptance) -> dict[str, Any]:
    n = len(results)
    completed = [r for r in results if r["end_state"] == "COMPLETED"]
    acc = [r for r in results if r["accepted"]]
    err = [max(r["metrics"]["max_abs_error_ft"]) for r in completed]
    defl = [max(r["metrics"]["max_abs_deflection_deg"]) for r in completed]
    worst = max(completed, key=lambda r: max(r["metrics"]["max_abs_error_ft"]), default=None)
    return {
        "runs": n, "seed": spec.seed, "factor_range": list(spec.factor_range), "coefficients": list(names),
        "completed": len(completed), "accepted": len(acc), "accepted_fraction": len(acc) / n if n else math.nan,
        "acceptance": rule.text,
        "max_error_ft": {"p50": _pct(err, 50), "p95": _pct(err, 95), "max": max(err, default=math.nan)},
        "max_deflection_deg": {"p50": _pct(defl, 50), "p95": _pct(defl, 95), "max": max(defl, default=math.nan)},
        "worst_run": None if worst is None else {"index": worst["index"], "factors": worst["factors"]},
        "not_accepted": [{"index": r["index"], "why": r["why"]} for r in results if not r["accepted"]][:50],
        "accepted_ci95": clopper_pearson(len(acc), n),
        "metrics": metric_percentiles(completed),
        "worst_runs": worst_runs(completed),
        "workers": workers, "wall_s": wall_s, "compile_or_load_s": compile_s,
        "runs_per_min": 60.0 * n / wall_s if wall_s > 0 else math.nan,
        "simulated_s_per_wall_s": n * duration_s / wall_s if wall_s > 0 else math.nan,
    }


def clopper_pearson(k: int, n: int, level: float = 0.95) -> list[float]:
    """The exact (Clopper-Pearson) two-sided confidence interval of a proportion k / n, [lo, hi]."""
    if n == 0:
        return [math.nan, math.nan]
    from scipy.stats import beta

    a = (1.0 - level) / 2.0
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - a, k + 1, n - k))
    return [lo, hi]


#: the metrics a campaign summarizes, with their components
SUMMARY_METRICS = (("max_abs_error_ft", "xyz"), ("final_abs_error_ft", "xyz"), ("rms_error_ft", "xyz"),
                   ("max_abs_deflection_deg", "are"), ("chatter_deg_per_s", "are"), ("max_thrust_lbf", ""),
                   ("max_abs_beta_deg", ""), ("saturated_fraction", ""), ("max_abs_tracking_error_ft", "xyz"),
                   ("final_abs_tracking_error_ft", "xyz"), ("max_abs_nav_error_ft", "xyz"))


def _components(r: dict[str, Any], key: str, comps: str) -> list[tuple[str, float]]:
    v = r["metrics"].get(key)
    if v is None:
        return []
    if comps:
        return [(f"{key}[{c}]", float(x)) for c, x in zip(comps, v) if x is not None]
    return [(key, float(v))] if isinstance(v, (int, float)) and not isinstance(v, bool) else []


def metric_percentiles(completed: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """p5, p50, p95, p99 and max of every metric component over the completed runs."""
    cols: dict[str, list[float]] = {}
    for r in completed:
        for key, comps in SUMMARY_METRICS:
            for name, v in _components(r, key, comps):
                cols.setdefault(name, []).append(v)
    return {name: {f"p{q}": _pct(v, q) for q in (5, 50, 95, 99)} | {"max": max(v)} for name, v in cols.items()}


def worst_runs(completed: list[dict[str, Any]], n: int = 5) -> dict[str, list[dict[str, Any]]]:
    """The ``n`` runs with the largest value of each metric component (index and value), worst first."""
    out: dict[str, list[dict[str, Any]]] = {}
    for key, comps in SUMMARY_METRICS:
        vals: dict[str, list[tuple[float, int]]] = {}
        for r in completed:
            for name, v in _components(r, key, comps):
                vals.setdefault(name, []).append((v, r["index"]))
        for name, v in vals.items():
            out[name] = [{"index": i, "value": x} for x, i in sorted(v, key=lambda t: (-t[0], t[1]))[:n]]
    return out


def summary_table(s: dict[str, Any]) -> str:
    lo, hi = s.get("accepted_ci95") or (math.nan, math.nan)
    if s.get("dispersions"):
        what = ("dispersions (sampling)", f"{len(s['dispersions'])} keys ({s.get('sampling')}): "
                                          + ", ".join(d["name"] for d in s["dispersions"][:8])
                + (" ..." if len(s["dispersions"]) > 8 else ""))
    else:
        what = ("factor range, coefficients", f"[{s['factor_range'][0]:g}, {s['factor_range'][1]:g}] on "
                                              f"{', '.join(s['coefficients'])}")
    rows = [
        ("runs (completed / accepted)", f"{s['runs']} ({s['completed']} / {s['accepted']}, "
                                        f"{100 * s['accepted_fraction']:.1f}% accepted, 95% CI "
                                        f"[{100 * lo:.1f}, {100 * hi:.1f}]%)"),
        what,
        ("max |E_r| over x, y, z [ft]: p50 / p95 / max",
         "{p50:.4g} / {p95:.4g} / {max:.4g}".format(**s["max_error_ft"])),
        ("max |delta| over a, r, e [deg]: p50 / p95 / max",
         "{p50:.4g} / {p95:.4g} / {max:.4g}".format(**s["max_deflection_deg"])),
        ("wall [s] (workers)", f"{s['wall_s']:.1f} ({s['workers']}), plus {s['compile_or_load_s']:.1f} s to "
                               "compile or load the kernel"),
        ("runs per minute", f"{s['runs_per_min']:.0f}"),
        ("simulated s per wall s", f"{s['simulated_s_per_wall_s']:.0f}"),
    ]
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"{a:<{w}}  {b}" for a, b in rows)
