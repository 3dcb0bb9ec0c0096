"""A campaign file: a scenario, the scenario keys that vary from run to run (the dispersions), how they are
sampled, and run i's values (as scenario keys, so that any run can be run again alone, in-process or through the
graph, with ``--set``).

    scenario: realistic-fc1-turn        # a preset or a scenario file (relative to the campaign file)
    set: [duration_s=60]                # optional, as --set
    runs: 1000
    seed: 1
    sampling: latin_hypercube           # monte_carlo (default), latin_hypercube or sobol (scipy.stats.qmc)
    dispersions:
      - {key: uncertainty.factors, range: [0.3, 1.7]}        # per coefficient of uncertainty.coefficients
      - {key: uncertainty.inner_factors, range: [0.8, 1.2]}  # per coefficient of uncertainty.inner_coefficients
      - {key: actuators.lag_s, range: [0.0, 0.08]}           # any number or integer key of the scenario
      - {key: rates.command_delay_steps, range: [0, 3]}      # an integer: uniform over lo..hi
      - {key: turbulence.seed, seed: true}                   # each run its own seed (also sensors.seed)

Each dimension maps a sample u in [0, 1) to its range (an integer key: floor(lo + u (hi - lo + 1))). Monte Carlo
draws run i from ``default_rng([seed, i])`` (run i does not depend on the number of runs); the Latin hypercube and
Sobol designs (scrambled, seeded) are drawn for all runs at once. A seed key gets ``default_rng([seed, i, j])``'s
integer in [0, 2**31). The keys that define the plant's parameter table (``params.*``, ``flight_condition.*``)
cannot vary: every run shares the base scenario's trim.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from f18_sil.core.errors import ScenarioError, out_of_range

SAMPLERS = ("monte_carlo", "latin_hypercube", "sobol")
LIST_KEYS = {"uncertainty.factors": "uncertainty.coefficients", "uncertainty.inner_factors":
             "uncertainty.inner_coefficients"}
FIXED_SECTIONS = ("params", "flight_condition")
MAX_FILE_BYTES = 1 << 20
FILE_KEYS = ("scenario", "set", "runs", "seed", "sampling", "dispersions")


@dataclass(frozen=True)
class Dimension:
    key: str  # the scenario key
    name: str  # the column: the key, or key[coefficient] for a list key
    lo: float = 0.0
    hi: float = 1.0
    integer: bool = False
    seed: bool = False


@dataclass(frozen=True)
class CampaignFile:
    scenario: str
    sets: tuple[str, ...]
    runs: int
    seed: int
    sampling: str
    dims: tuple[Dimension, ...]
    path: str = ""


def _get(doc: dict[str, Any], dotted: str) -> Any:
    node: Any = doc
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(dotted)
        node = node[part]
    return node


def _set(doc: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = doc
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value


def load_campaign_file(path: str) -> tuple[CampaignFile, Any]:
    """The campaign file at ``path`` and its base scenario (loaded with ``set``); ScenarioError naming the field."""
    import yaml

    from f18_sil.core import scenario as sc
    from f18_sil.core.safe_io import read_text_capped

    text = read_text_capped(path, "--file", MAX_FILE_BYTES, ScenarioError)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"--file {path!r}: not YAML ({str(exc)[:200]})") from None
    if not isinstance(doc, dict):
        raise ScenarioError(f"--file {path!r}: a mapping with {list(FILE_KEYS)} is needed")
    unknown = sorted(set(doc) - set(FILE_KEYS))
    if unknown:
        raise ScenarioError(f"campaign file: unknown key(s) {unknown}; allowed: {list(FILE_KEYS)}")
    scen_arg = doc.get("scenario")
    if not isinstance(scen_arg, str) or not scen_arg:
        raise ScenarioError(out_of_range("campaign file: scenario", scen_arg, "a preset name or a scenario file"))
    rel = Path(path).parent / scen_arg
    if scen_arg.endswith((".yaml", ".yml")) and not Path(scen_arg).is_absolute() and rel.exists():
        scen_arg = str(rel)
    sets = doc.get("set", []) or []
    if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
        raise ScenarioError(out_of_range("campaign file: set", sets, "a list of KEY=VALUE strings"))
    runs, seed = doc.get("runs"), doc.get("seed", 1)
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= 10_000_000:
        raise ScenarioError(out_of_range("campaign file: runs", runs, "an integer in [1, 10000000]"))
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ScenarioError(out_of_range("campaign file: seed", seed, "an integer in [0, 2**63)"))
    sampling = doc.get("sampling", "monte_carlo")
    if sampling not in SAMPLERS:
        raise ScenarioError(out_of_range("campaign file: sampling", sampling, f"one of {list(SAMPLERS)}"))
    scen = sc.load(scen_arg, list(sets), "multirate")
    dims = _dimensions(doc.get("dispersions"), scen.resolved)
    return CampaignFile(scen_arg, tuple(sets), runs, seed, sampling, dims, str(path)), scen


def _dimensions(items: Any, resolved: dict[str, Any]) -> tuple[Dimension, ...]:
    from f18_sil.core import scenario as sc

    if not isinstance(items, list) or not items:
        raise ScenarioError(out_of_range("campaign file: dispersions", items, "a non-empty list of {key, range} "
                                         "or {key, seed: true}"))
    dims: list[Dimension] = []
    for j, it in enumerate(items):
        where = f"campaign file: dispersions[{j}]"
        if not isinstance(it, dict) or not isinstance(it.get("key"), str) or set(it) - {"key", "range", "seed"}:
            raise ScenarioError(out_of_range(where, it, "{key: KEY, range: [LO, HI]} or {key: KEY, seed: true}"))
        key = it["key"]
        section, _, leaf = key.partition(".")
        schema = sc.SCHEMA.get(section)
        spec = schema.get(leaf) if isinstance(schema, dict) else None
        if spec is None or isinstance(spec, dict):
            raise ScenarioError(out_of_range(f"{where}.key", key, "a scenario key (docs/SCENARIOS.md)"))
        if section in FIXED_SECTIONS:
            raise ScenarioError(out_of_range(f"{where}.key", key, "a key outside params.* and flight_condition.* "
                                             "(every run shares the base scenario's trim)"))
        if it.get("seed") is True:
            if leaf != "seed" or spec.kind != "integer":
                raise ScenarioError(out_of_range(f"{where}.seed", key, "a seed key (turbulence.seed, sensors.seed)"))
            dims.append(Dimension(key, key, seed=True))
            continue
        rng = it.get("range")
        if (not isinstance(rng, list) or len(rng) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, float))
                                                               or not math.isfinite(v) for v in rng)
                or not rng[0] <= rng[1]):
            raise ScenarioError(out_of_range(f"{where}.range", rng, "[LO, HI], finite, LO <= HI"))
        lo, hi = float(rng[0]), float(rng[1])
        if key in LIST_KEYS:
            for v in (lo, hi):
                spec.check([v], f"{where}.range", ScenarioError)
            for c in _get(resolved, LIST_KEYS[key]):
                dims.append(Dimension(key, f"{key}[{c}]", lo, hi))
            continue
        if spec.kind not in ("number", "integer"):
            raise ScenarioError(out_of_range(f"{where}.key", key, "a number or integer key, a per-coefficient list "
                                             f"key ({list(LIST_KEYS)}) or a seed"))
        integer = spec.kind == "integer"
        if integer and not (float(lo).is_integer() and float(hi).is_integer()):
            raise ScenarioError(out_of_range(f"{where}.range", rng, "integers, for an integer key"))
        for v in (lo, hi):
            spec.check(int(v) if integer else v, f"{where}.range", ScenarioError)
        dims.append(Dimension(key, key, lo, hi, integer=integer))
    names = [d.name for d in dims]
    if len(set(names)) != len(names):
        raise ScenarioError(out_of_range("campaign file: dispersions", names, "each key once"))
    return tuple(dims)


def samples(cf: CampaignFile) -> np.ndarray:
    """The unit samples of every run, (runs, dimensions), in [0, 1)."""
    d = len(cf.dims)
    if cf.sampling == "monte_carlo":
        return np.array([np.random.default_rng([cf.seed, i]).random(d) for i in range(cf.runs)]).reshape(cf.runs, d)
    from scipy.stats import qmc

    if cf.sampling == "latin_hypercube":
        return qmc.LatinHypercube(d=d, seed=np.random.default_rng([cf.seed])).random(cf.runs)
    return qmc.Sobol(d=d, scramble=True, seed=np.random.default_rng([cf.seed])).random(cf.runs)


def run_values(cf: CampaignFile, u: np.ndarray, index: int) -> dict[str, Any]:
    """Run ``index``'s value of every dimension (by column name) from its unit sample ``u``."""
    out: dict[str, Any] = {}
    for j, (dim, uj) in enumerate(zip(cf.dims, u)):
        if dim.seed:
            out[dim.name] = int(np.random.default_rng([cf.seed, index, j]).integers(0, 2**31))
        elif dim.integer:
            out[dim.name] = int(min(dim.hi, math.floor(dim.lo + float(uj) * (dim.hi - dim.lo + 1.0))))
        else:
            out[dim.name] = float(dim.lo + float(uj) * (dim.hi - dim.lo))
    return out


def overrides(cf: CampaignFile, values: dict[str, Any]) -> dict[str, Any]:
    """The scenario keys of one run: scalar keys as they are, a list key assembled in its coefficients' order."""
    out: dict[str, Any] = {}
    for dim in cf.dims:
        if dim.key in LIST_KEYS:
            out.setdefault(dim.key, []).append(values[dim.name])
        else:
            out[dim.key] = values[dim.name]
    return out


def set_items(over: dict[str, Any]) -> list[str]:
    """``--set`` items of overrides that YAML reads back exactly (floats positional, shortest round trip)."""
    def text(v: Any) -> str:
        if isinstance(v, list):
            return "[" + ", ".join(text(x) for x in v) + "]"
        if isinstance(v, float):
            return np.format_float_positional(v, unique=True, trim="0")
        return str(v)

    return [f"{k}={text(v)}" for k, v in over.items()]


def scenario_of_run(resolved: dict[str, Any], truth: Any, over: dict[str, Any]) -> Any:
    """The base scenario with one run's keys (its truth kept: the same trim for every run)."""
    from f18_sil.core import scenario as sc

    doc = copy.deepcopy(resolved)
    for k, v in over.items():
        _set(doc, k, v)
    return sc.build(doc, truth)
