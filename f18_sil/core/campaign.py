"""Monte-Carlo uncertainty campaigns: N runs of one scenario, each with its own draw of the design-model error.

Run ``i`` of a campaign with seed ``s`` scales each coefficient ``c`` of ``uncertainty.coefficients`` in the outer
loop's design model by a factor drawn uniformly from ``[lo, hi]`` with ``numpy.random.default_rng([s, i])``, so any
single run can be reproduced alone (``run_one(base, s, i, ...)``) and the campaign does not depend on the number of
workers. Runs use the compiled multirate kernel; the workers are processes (one per core by default).
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from multiprocessing import get_context
from typing import Any

import numpy as np

from f18_sil.core.closed_loop import ClosedLoopConfig, simulate
from f18_sil.core.errors import ScenarioError, out_of_range
from f18_sil.core.metrics import accepted, deflection_range_deg, metrics_of_run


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


def run_one(base: ClosedLoopConfig, is_turn: bool, seed: int, index: int, names: tuple[str, ...],
            factor_range: tuple[float, float]) -> dict[str, Any]:
    """One campaign run: its factors, end state, metrics, deflection ranges and acceptance."""
    factors = draw_factors(seed, index, names, factor_range)
    cfg = replace(base, nominal_outer=base.truth.scaled_each(factors, f"*mc{index}"))
    t0 = time.perf_counter()
    res = simulate(cfg, "multirate", "fast")
    m = metrics_of_run(res)
    rng_deg = deflection_range_deg(res.delta_rad)
    ok, why = accepted(m, rng_deg, is_turn)
    return {"index": index, "factors": factors, "end_state": "ABORTED" if res.diverged else "COMPLETED",
            "reason": res.reason, "metrics": m, "delta_range_deg": rng_deg, "accepted": ok, "why": why,
            "wall_s": time.perf_counter() - t0}


_WORKER: dict[str, Any] = {}


def _init_worker(base: ClosedLoopConfig, is_turn: bool, seed: int, names: tuple[str, ...],
                 factor_range: tuple[float, float]) -> None:
    from f18_sil.core.closed_loop import compiled_loop

    compiled_loop()  # load the compiled loop once per worker (from the cache the parent filled)
    _WORKER.update(base=base, is_turn=is_turn, seed=seed, names=names, factor_range=factor_range)


def _work(index: int) -> dict[str, Any]:
    w = _WORKER
    return run_one(w["base"], w["is_turn"], w["seed"], index, w["names"], w["factor_range"])


def run_campaign(base: ClosedLoopConfig, is_turn: bool, spec: CampaignSpec, default_names: tuple[str, ...],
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
            results.append(run_one(base, is_turn, spec.seed, i, names, spec.factor_range))
            if progress:
                progress(len(results), spec.runs)
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_init_worker,
                                 initargs=(base, is_turn, spec.seed, names, spec.factor_range)) as pool:
            chunk = max(1, min(16, spec.runs // (4 * workers)))
            for r in pool.map(_work, range(spec.runs), chunksize=chunk):
                results.append(r)
                if progress:
                    progress(len(results), spec.runs)
    wall = time.perf_counter() - t1
    return {"runs": results, "summary": summarize(results, names, spec, workers, wall, t_compile, base.duration_s)}


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else math.nan


def summarize(results: list[dict[str, Any]], names: tuple[str, ...], spec: CampaignSpec, workers: int,
              wall_s: float, compile_s: float, duration_s: float) -> dict[str, Any]:
    n = len(results)
    completed = [r for r in results if r["end_state"] == "COMPLETED"]
    acc = [r for r in results if r["accepted"]]
    err = [max(r["metrics"]["max_abs_error_ft"]) for r in completed]
    defl = [max(r["metrics"]["max_abs_deflection_deg"]) for r in completed]
    worst = max(completed, key=lambda r: max(r["metrics"]["max_abs_error_ft"]), default=None)
    return {
        "runs": n, "seed": spec.seed, "factor_range": list(spec.factor_range), "coefficients": list(names),
        "completed": len(completed), "accepted": len(acc), "accepted_fraction": len(acc) / n if n else math.nan,
        "max_error_ft": {"p50": _pct(err, 50), "p95": _pct(err, 95), "max": max(err, default=math.nan)},
        "max_deflection_deg": {"p50": _pct(defl, 50), "p95": _pct(defl, 95), "max": max(defl, default=math.nan)},
        "worst_run": None if worst is None else {"index": worst["index"], "factors": worst["factors"]},
        "not_accepted": [{"index": r["index"], "why": r["why"]} for r in results if not r["accepted"]][:50],
        "workers": workers, "wall_s": wall_s, "compile_or_load_s": compile_s,
        "runs_per_min": 60.0 * n / wall_s if wall_s > 0 else math.nan,
        "simulated_s_per_wall_s": n * duration_s / wall_s if wall_s > 0 else math.nan,
    }


def summary_table(s: dict[str, Any]) -> str:
    rows = [
        ("runs (completed / accepted)", f"{s['runs']} ({s['completed']} / {s['accepted']}, "
                                        f"{100 * s['accepted_fraction']:.1f}% accepted)"),
        ("factor range, coefficients", f"[{s['factor_range'][0]:g}, {s['factor_range'][1]:g}] on "
                                       f"{', '.join(s['coefficients'])}"),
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
