"""``f18-sil campaign ... --launch [--node ROLE=PKG.MODULE:FUNCTION]``: the campaign's runs through the ROS 2 graph,
each a ``f18-sil launch`` of its own (one process per node, its own ROS domain, recorded), with a user's node in a
role if asked. Run i is the scenario with run i's draw as ``uncertainty.coefficients`` and ``uncertainty.factors``
(the same design model as the in-process campaign's run i, f18_sil.core.campaign.run_one), so that with our nodes
its metrics are the in-process run's, bit for bit; its bag stays in the campaign's folder (``bags/``), where a worst
case can be opened in Foxglove or compared.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from f18_sil.core.campaign import CampaignSpec, draw_factors, summarize
from f18_sil.core.errors import ScenarioError
from f18_sil.core.metrics import Acceptance


def run_overrides(names: tuple[str, ...], factors: dict[str, float]) -> list[str]:
    """The ``--set`` items of one run: its coefficients and their factors, in order."""
    from f18_sil.core.dispersion import set_items

    return set_items({"uncertainty.coefficients": list(names), "uncertainty.factors": [factors[n] for n in names]})


def launch_run(scenario: str, sets: list[str], node_specs: list[str], bag_root: Path, index: int,
               names: tuple[str, ...], spec: CampaignSpec, rule: Acceptance, timeout_s: float) -> dict[str, Any]:
    """Run ``index`` through the graph; its row (as run_one's, with the bag's folder)."""
    from f18_sil.bag import BagError, bag_metrics, read_bag
    from f18_sil.core.metrics import accepted, deflection_range_deg

    factors = draw_factors(spec.seed, index, names, spec.factor_range)
    cmd = [sys.executable, "-m", "f18_sil.cli", "launch", scenario, "--bag-dir", str(bag_root), "--no-plots",
           "--quiet", "--timeout", str(timeout_s)]
    for s in [*sets, *run_overrides(names, factors)]:
        cmd += ["--set", s]
    for n in node_specs:
        cmd += ["--node", n]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s + 120)
    m = re.search(r"^bag: (.+)$", r.stdout, re.M)
    row: dict[str, Any] = {"index": index, "factors": factors, "wall_s": time.perf_counter() - t0,
                           "exit_code": r.returncode}
    try:
        if m is None:
            raise BagError(f"no bag (exit {r.returncode}): {(r.stderr or r.stdout)[-400:]}")
        c = read_bag(m.group(1))
    except BagError as exc:
        raise ScenarioError(f"campaign run {index}: the launch left no readable bag: {exc}") from None
    metrics = bag_metrics(c)
    rng_deg = deflection_range_deg(c.series["delta_rad"])
    ok, why = accepted(metrics, rng_deg, rule)
    row.update(end_state=c.end_state, reason=c.reason, metrics=metrics, delta_range_deg=rng_deg, accepted=ok,
               why=why, bag=str(Path(m.group(1)).relative_to(bag_root.parent)))
    return row


def run_graph_campaign(scenario: str, sets: list[str], node_specs: list[str], rule: Acceptance, spec: CampaignSpec,
                       default_names: tuple[str, ...], bag_root: Path, duration_s: float,
                       progress: Any = None) -> dict[str, Any]:
    """Every run of ``spec`` as a launch, ``spec.workers`` at a time (default 1: a launch is five processes);
    returns {"runs": [...] in index order, "summary": {...}} as the in-process campaign does."""
    names = tuple(spec.coefficients) or tuple(default_names)
    if not names:
        raise ScenarioError("campaign: no coefficients to perturb (uncertainty.coefficients is empty)")
    workers = spec.workers or 1
    timeout_s = max(600.0, 60.0 * duration_s)
    bag_root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(launch_run, scenario, sets, node_specs, bag_root, i, names, spec, rule, timeout_s)
                   for i in range(spec.runs)]
        for f in futures:
            results.append(f.result())
            if progress:
                progress(len(results), spec.runs)
    s = summarize(results, names, spec, workers, time.perf_counter() - t0, 0.0, duration_s, rule)
    s["through"] = "the ROS 2 graph (f18-sil launch per run)"
    s["nodes"] = {n.partition("=")[0]: n.partition("=")[2] for n in node_specs}
    return {"runs": results, "summary": s}


def check_node_specs(node_specs: list[str]) -> None:
    """``--node`` of a graph campaign, checked as ``launch`` checks it (before any run starts)."""
    from f18_sil.ros.launch import parse_swaps

    parse_swaps(node_specs, [], os.getcwd())
