"""Scenarios are data: a YAML document, validated against the schema below, resolved into a ClosedLoopConfig.

Every key is optional except where a preset sets it; unknown keys are refused at every level. ``--set a.b=value``
overrides a dotted path (the value is parsed as YAML: numbers, booleans, lists). See docs/SCENARIOS.md.
"""

from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from f18_inner_ctrl.core.inner import OMEGA_V_DOT_SOURCES, InnerGains, SurfaceLimits
from f18_outer_ctrl.core.smc import OuterGains
from f18_refgen.core.reference import CommandProfile, CommandSegment
from f18_sil.core.closed_loop import ACCEL_SOURCES, MODES, ClosedLoopConfig, Rates
from f18_sil.core.errors import F18SilError, ScenarioError, out_of_range
from f18_sil.core.safe_io import read_text_capped
from f18_sim.core.derivation import derive_params
from f18_sim.core.eom import PlantOptions
from f18_sim.core.params import AERO_COEFFICIENTS, M_ALPHA_CHOICES, F18Params, load_params

PRESETS = ("paper-fc1-turn", "paper-fc1-helix", "paper-fc2-turn", "paper-fc2-helix")

#: The aerodynamic derivatives of Eq. (3) that the paper's design model gets wrong ("off-nominal values of the
#: aerodynamic derivatives"); the trim coefficients C_L0, C_D0 are fixed by the known trim (lift = weight).
DEFAULT_UNCERTAIN = ["C_Lalpha", "C_LV", "C_Dalpha", "C_DV", "C_Qbeta", "C_QV"]

# schema: key -> (type, range check or allowed values, default). Types: float, int, bool, str, list, dict.
_NUM = (float, int)


def _rng(lo: float | None = None, hi: float | None = None, lo_open: bool = True, hi_open: bool = False):
    def check(v: float) -> bool:
        ok = True
        if lo is not None:
            ok &= v > lo if lo_open else v >= lo
        if hi is not None:
            ok &= v < hi if hi_open else v <= hi
        return ok

    lb = "(" if lo_open else "["
    rb = ")" if hi_open else "]"
    desc = f"{lb}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{rb}"
    return check, desc


SCHEMA: dict[str, Any] = {
    "name": (str, None, "custom"),
    "description": (str, None, ""),
    "duration_s": (_NUM, _rng(0.0, 3600.0), 80.0),
    "mode": (str, MODES, "multirate"),
    "flight_condition": {
        "preset": (str, None, "FC1"),
        "altitude_ft": (_NUM, _rng(0.0, 65617.0, lo_open=False), None),
        "mach": (_NUM, _rng(0.1, 0.95, lo_open=False), None),
    },
    "params": {
        "file": (str, None, None),
        "m_alpha": (str, M_ALPHA_CHOICES, "model"),
        "surface_forces": (bool, None, True),
        "extra_surface_forces": (bool, None, False),
    },
    "maneuver": {
        "type": (str, ("turn", "helix", "piecewise"), "turn"),
        "t_start_s": (_NUM, _rng(0.0, 3600.0, lo_open=False), 10.0),
        "dV_ft_s": (_NUM, _rng(-300.0, 300.0), 50.0),
        "chi_deg": (_NUM, _rng(-720.0, 720.0), 180.0),
        "gamma_deg": (_NUM, _rng(-80.0, 80.0, hi_open=True), 20.0),
        "chi_rate_deg_s": (_NUM, _rng(-30.0, 30.0), 6.0),
        "segments": (list, None, None),
    },
    "reference": {
        "lambda_V_per_s": (_NUM, _rng(0.0, 10.0), 0.2),
        "lambda_chi_per_s": (_NUM, _rng(0.0, 10.0), 0.2),
        "lambda_gamma_per_s": (_NUM, _rng(0.0, 10.0), 0.2),
    },
    "rates": {
        "plant_hz": (_NUM, _rng(1000.0, 100000.0, lo_open=False), 1000.0),
        "inner_hz": (_NUM, _rng(0.0, 100000.0), 500.0),
        "outer_hz": (_NUM, _rng(0.0, 100000.0), 50.0),
        "continuous_hz": (_NUM, _rng(100.0, 100000.0, lo_open=False), 2000.0),
        "command_delay_steps": (int, _rng(0, 1000, lo_open=False), 0),
    },
    "outer": {
        "k_v0": (_NUM, _rng(0.0), 3.375), "k_v1": (_NUM, _rng(0.0), 6.75), "k_v2": (_NUM, _rng(0.0), 4.5),
        "k_b0": (_NUM, _rng(0.0), 1.5), "K1": (_NUM, _rng(0.0, lo_open=False), 1.5), "K2": (_NUM, _rng(0.0), 1.5),
        "eps_x": (_NUM, _rng(0.0), 3.0), "eps_y": (_NUM, _rng(0.0), 3.0), "eps_z": (_NUM, _rng(0.0), 3.0),
        "eps_beta": (_NUM, _rng(0.0), 0.1),
        "accel_source": (str, ACCEL_SOURCES, "measured_no_surface"),
        "anti_windup": (bool, None, False),
    },
    "inner": {
        "l1": (_NUM, _rng(0.0), 1.0), "l2": (_NUM, _rng(0.0), 1.2), "l3": (_NUM, _rng(0.0), 1.3),
        "mu1": (_NUM, _rng(0.0, 1.0, hi_open=True), 6 / 7), "mu2": (_NUM, _rng(0.0, 1.0, hi_open=True), 6 / 7),
        "mu3": (_NUM, _rng(0.0, 1.0, hi_open=True), 6 / 7),
        "L_p": (_NUM, _rng(0.0), 0.2), "eps": (_NUM, _rng(0.0), 0.001), "tau_s": (_NUM, _rng(0.0), 0.005),
        "f_omega_nominal": (bool, None, False),
        "omega_v_dot_source": (str, OMEGA_V_DOT_SOURCES, "foh"),
    },
    "actuators": {
        "limits": (bool, None, True),
        "anti_windup": (bool, None, True),
        "lag_s": (_NUM, _rng(0.0, 1.0, lo_open=False), 0.0),
        "aileron_min_deg": (_NUM, _rng(-90.0, 90.0, lo_open=False), -25.0),
        "aileron_max_deg": (_NUM, _rng(-90.0, 90.0, lo_open=False), 42.0),
        "aileron_rate_deg_s": (_NUM, _rng(0.0, 10000.0), 100.0),
        "rudder_min_deg": (_NUM, _rng(-90.0, 90.0, lo_open=False), -30.0),
        "rudder_max_deg": (_NUM, _rng(-90.0, 90.0, lo_open=False), 30.0),
        "rudder_rate_deg_s": (_NUM, _rng(0.0, 10000.0), 82.0),
        "stabilator_min_deg": (_NUM, _rng(-90.0, 90.0, lo_open=False), -24.0),
        "stabilator_max_deg": (_NUM, _rng(-90.0, 90.0, lo_open=False), 10.5),
        "stabilator_rate_deg_s": (_NUM, _rng(0.0, 10000.0), 40.0),
    },
    "uncertainty": {
        "factor": (_NUM, _rng(0.0, 10.0), 0.3),
        "coefficients": (list, None, DEFAULT_UNCERTAIN),
        "inner_factor": (_NUM, _rng(0.0, 10.0), 1.0),
        "inner_coefficients": (list, None, ["l_delta_a", "l_delta_r", "m_delta_e", "n_delta_a", "n_delta_r"]),
    },
}

_SEGMENT_KEYS = {"t_start_s", "V_ft_s", "dV_ft_s", "chi_deg", "chi_rate_deg_s", "gamma_deg"}
#: ranges of a piecewise segment's keys (the same as the turn/helix keys of the maneuver section)
_SEGMENT_RANGES = {"t_start_s": _rng(0.0, 3600.0, lo_open=False), "V_ft_s": _rng(0.0, 3000.0),
                   "dV_ft_s": _rng(-300.0, 300.0), "chi_deg": _rng(-720.0, 720.0),
                   "chi_rate_deg_s": _rng(-30.0, 30.0), "gamma_deg": _rng(-80.0, 80.0, lo_open=True, hi_open=True)}
#: a scenario name is used in file and run names: letters, digits, '.', '_', '-'; no path separator
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
NAME_ALLOWED = "1-64 characters from [A-Za-z0-9._-], starting with a letter or digit"
MAX_SCENARIO_BYTES = 1 << 20
MAX_LIST_ITEMS = 10_000
MAX_TEXT_CHARS = 10_000


def _number(where: str, v: Any, check: Any = None) -> float:
    """A finite number (int or float, not bool) within ``check``, as a float; else a ScenarioError naming it."""
    allowed = "a finite number" + (f" in {check[1]}" if check else "")
    if isinstance(v, bool) or not isinstance(v, _NUM):
        raise ScenarioError(out_of_range(where, v, allowed))
    try:
        f = float(v)
    except OverflowError:  # an integer of hundreds of digits
        raise ScenarioError(out_of_range(where, f"an integer of {len(str(abs(v)))} digits", allowed)) from None
    if not math.isfinite(f):
        raise ScenarioError(out_of_range(where, v, allowed))
    if check and not check[0](f):
        raise ScenarioError(out_of_range(where, v, check[1]))
    return f


def _defaults(schema: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in schema.items():
        out[k] = _defaults(v) if isinstance(v, dict) else copy.deepcopy(v[2])
    return out


def _validate(doc: Any, schema: dict[str, Any], path: str) -> None:
    if not isinstance(doc, dict):
        raise ScenarioError(f"{path or 'scenario'} must be a mapping, got {type(doc).__name__}")
    for k, v in doc.items():
        where = f"{path}.{k}" if path else str(k)
        if k not in schema:
            raise ScenarioError(f"unknown scenario key {where!r}; allowed here: {sorted(schema)}")
        spec = schema[k]
        if isinstance(spec, dict):
            _validate(v, spec, where)
            continue
        typ, check, default = spec
        if v is None:
            if default is None:  # an optional key: null means "not set"
                continue
            raise ScenarioError(out_of_range(where, None, f"a value ({_kind(typ, check)}); null only for the "
                                                          "optional keys"))
        if typ is _NUM:
            _number(where, v, check)
        elif typ is int:
            if isinstance(v, bool) or not isinstance(v, int) or (check and not check[0](v)):
                raise ScenarioError(out_of_range(where, _short(v), "an integer" + (f" in {check[1]}" if check else "")))
        elif not isinstance(v, typ):
            raise ScenarioError(out_of_range(where, _short(v), f"a {typ.__name__}"))
        elif isinstance(check, tuple) and v not in check:
            raise ScenarioError(out_of_range(where, _short(v), f"one of {list(check)}"))
        elif typ is str and len(v) > MAX_TEXT_CHARS:
            raise ScenarioError(out_of_range(where, _short(v), f"at most {MAX_TEXT_CHARS} characters"))
        elif typ is list:
            if len(v) > MAX_LIST_ITEMS:
                raise ScenarioError(out_of_range(where, f"a list of {len(v)} items", f"at most {MAX_LIST_ITEMS}"))
            if k != "segments" and not all(isinstance(item, str) for item in v):
                raise ScenarioError(out_of_range(where, _short(v), "a list of names (strings)"))
        if where == "name" and not NAME_PATTERN.fullmatch(v):
            raise ScenarioError(out_of_range(where, _short(v), NAME_ALLOWED))


def _short(v: Any, n: int = 80) -> Any:
    """A value as a message shows it: long ones cut."""
    r = repr(v)
    return v if len(r) <= n else f"{r[:n]}... ({len(r)} characters)"


def _kind(typ: Any, check: Any) -> str:
    if typ is _NUM:
        return "a finite number" + (f" in {check[1]}" if check else "")
    if typ is int:
        return "an integer" + (f" in {check[1]}" if check else "")
    if isinstance(check, tuple):
        return f"one of {list(check)}"
    return f"a {typ.__name__}"


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def preset_path(name: str) -> Path:
    return Path(str(resources.files("f18_sil") / "scenarios" / f"{name}.yaml"))


def read_scenario(source: str) -> dict[str, Any]:
    """A preset name or a YAML file path -> the raw (validated, unresolved) document."""
    path = preset_path(source) if source in PRESETS else Path(source)
    if not source:
        raise ScenarioError(f"scenario is empty; allowed: a preset ({', '.join(PRESETS)}) or a YAML file")
    if not path.exists() and not path.is_symlink():
        raise ScenarioError(f"scenario {source!r} is neither a preset ({', '.join(PRESETS)}) nor a readable file")
    text = read_text_capped(path, "scenario", MAX_SCENARIO_BYTES, ScenarioError)
    doc = parse_yaml(text, f"scenario file {str(path)!r}")
    if not isinstance(doc, dict) or not doc:
        raise ScenarioError(f"scenario file {str(path)!r} must be a non-empty mapping of scenario keys, got "
                            f"{_short(doc)!r}; docs/SCENARIOS.md lists the keys")
    _validate(doc, SCHEMA, "")
    return doc


def parse_yaml(text: str, what: str) -> Any:
    """YAML text -> document; any parser failure (syntax, nesting too deep for the parser) is a ScenarioError."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = " ".join(str(getattr(exc, "problem", None) or exc).split())[:200]
        raise ScenarioError(f"{what} is not valid YAML: {problem}{where}") from None
    except RecursionError:
        raise ScenarioError(f"{what} is nested too deeply; a scenario has at most 3 levels") from None
    except (ValueError, OverflowError, TypeError) as exc:  # e.g. a timestamp or number the constructor refuses
        raise ScenarioError(f"{what} holds a value YAML cannot build: {str(exc)[:200]}") from None


def apply_overrides(doc: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``key.path=value`` strings (value parsed as YAML)."""
    out = copy.deepcopy(doc)
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set {item!r}: expected key.path=value")
        key, raw = item.split("=", 1)
        parts = key.strip().split(".")
        node_schema: Any = SCHEMA
        node = out
        for i, part in enumerate(parts):
            if not isinstance(node_schema, dict) or part not in node_schema:
                allowed = sorted(node_schema) if isinstance(node_schema, dict) else []
                raise ScenarioError(f"--set {key!r}: unknown key {'.'.join(parts[:i + 1])!r}; allowed: {allowed}")
            node_schema = node_schema[part]
            if i < len(parts) - 1:
                node = node.setdefault(part, {})
        if isinstance(node_schema, dict):
            raise ScenarioError(f"--set {key!r}: is a section; set one of its keys {sorted(node_schema)}")
        if not isinstance(node, dict):
            raise ScenarioError(f"--set {key!r}: {'.'.join(parts[:-1])!r} is not a mapping in this scenario")
        if not raw.strip():
            raise ScenarioError(f"--set {key!r}: the value is empty; allowed: {_kind(node_schema[0], node_schema[1])}")
        node[parts[-1]] = parse_yaml(raw, f"--set {key!r}: value {_short(raw)!r}")
    _validate(out, SCHEMA, "")
    return out


def resolve(doc: dict[str, Any]) -> dict[str, Any]:
    """The document with every default filled in (what actually runs; written beside every result)."""
    _validate(doc, SCHEMA, "")
    return _merge(_defaults(SCHEMA), doc)


@dataclass(frozen=True)
class Scenario:
    name: str
    mode: str
    resolved: dict[str, Any]
    config: ClosedLoopConfig
    flight_condition: str  # FC1, FC2 or a derived name


def _truth_params(r: dict[str, Any]) -> F18Params:
    fc, pr = r["flight_condition"], r["params"]
    if fc["altitude_ft"] is not None or fc["mach"] is not None:
        if fc["altitude_ft"] is None or fc["mach"] is None:
            raise ScenarioError("flight_condition: give both altitude_ft and mach, or a preset")
        if pr["file"] is not None:
            raise ScenarioError("params.file with flight_condition.altitude_ft/mach: a file holds its own trims; "
                                "use flight_condition.preset to pick one")
        return derive_params(float(fc["altitude_ft"]), float(fc["mach"]), pr["m_alpha"])
    return load_params(pr["file"], fc["preset"], pr["m_alpha"])


def _profile(r: dict[str, Any], V0: float) -> CommandProfile:
    m = r["maneuver"]
    t0 = float(m["t_start_s"])
    if m["type"] == "piecewise":
        segs = m["segments"]
        if not segs:
            raise ScenarioError("maneuver.segments: a piecewise maneuver needs at least one segment")
        out = []
        for i, s in enumerate(segs):
            if not isinstance(s, dict) or set(s) - _SEGMENT_KEYS:
                raise ScenarioError(f"maneuver.segments[{i}]: a mapping with keys from {sorted(_SEGMENT_KEYS)}")
            if ("V_ft_s" in s) == ("dV_ft_s" in s):
                raise ScenarioError(f"maneuver.segments[{i}]: give exactly one of V_ft_s, dV_ft_s")
            v = {k: _number(f"maneuver.segments[{i}].{k}", s[k], _SEGMENT_RANGES[k]) for k in s}
            V = v["V_ft_s"] if "V_ft_s" in v else V0 + v["dV_ft_s"]
            if not V > 0.0:
                raise ScenarioError(out_of_range(f"maneuver.segments[{i}].dV_ft_s", s["dV_ft_s"],
                                                 f"> {-V0:g} (a positive speed)"))
            out.append(CommandSegment(v.get("t_start_s", 0.0), V, math.radians(v.get("chi_deg", 0.0)),
                                      math.radians(v.get("chi_rate_deg_s", 0.0)),
                                      math.radians(v.get("gamma_deg", 0.0))))
        return CommandProfile(out)
    first = CommandSegment(0.0, V0, 0.0, 0.0, 0.0)
    g = math.radians(float(m["gamma_deg"]))
    if m["type"] == "turn":
        second = CommandSegment(t0, V0 + float(m["dV_ft_s"]), math.radians(float(m["chi_deg"])), 0.0, g)
    else:
        second = CommandSegment(t0, V0 + float(m["dV_ft_s"]), 0.0, math.radians(float(m["chi_rate_deg_s"])), g)
    return CommandProfile([first, second] if t0 > 0.0 else [second])


def build(doc: dict[str, Any], truth: F18Params | None = None) -> Scenario:
    """Resolve and turn a scenario document into a runnable configuration; every error is a ScenarioError.
    ``truth``: the plant's parameter table as recorded (a bag's manifest), instead of reading it from the
    document's flight condition or ``params.file``."""
    r = resolve(doc)
    try:
        truth = truth if truth is not None else _truth_params(r)
        u = r["uncertainty"]
        for k in ("coefficients", "inner_coefficients"):
            bad = [c for c in u[k] if c not in AERO_COEFFICIENTS]
            if bad:
                raise ScenarioError(out_of_range(f"uncertainty.{k}", bad, f"names from {list(AERO_COEFFICIENTS)}"))
        nominal_outer = truth.scaled(float(u["factor"]), u["coefficients"])
        nominal_inner = truth.scaled(float(u["inner_factor"]), u["inner_coefficients"])
        o, i = r["outer"], r["inner"]
        outer = OuterGains(k_v0=float(o["k_v0"]), k_v1=float(o["k_v1"]), k_v2=float(o["k_v2"]),
                           k_b0=float(o["k_b0"]), K1=float(o["K1"]), K2=float(o["K2"]),
                           eps=(float(o["eps_x"]), float(o["eps_y"]), float(o["eps_z"]), float(o["eps_beta"])),
                           anti_windup=bool(o["anti_windup"]))
        inner = InnerGains(l=(float(i["l1"]), float(i["l2"]), float(i["l3"])),
                           mu=(float(i["mu1"]), float(i["mu2"]), float(i["mu3"])), L_p=float(i["L_p"]),
                           eps=float(i["eps"]), tau_s=float(i["tau_s"]), f_omega_nominal=bool(i["f_omega_nominal"]),
                           omega_v_dot_source=i["omega_v_dot_source"])
        a = r["actuators"]
        surf = ("aileron", "rudder", "stabilator")
        limits = SurfaceLimits(enabled=bool(a["limits"]), anti_windup=bool(a["anti_windup"]), lag_s=float(a["lag_s"]),
                               min_deg=tuple(float(a[f"{s}_min_deg"]) for s in surf),
                               max_deg=tuple(float(a[f"{s}_max_deg"]) for s in surf),
                               rate_deg_s=tuple(float(a[f"{s}_rate_deg_s"]) for s in surf))
        ra = r["rates"]
        rates = Rates(float(ra["plant_hz"]), float(ra["inner_hz"]), float(ra["outer_hz"]), float(ra["continuous_hz"]),
                      int(ra["command_delay_steps"]))
        ref = r["reference"]
        cfg = ClosedLoopConfig(
            truth=truth, nominal_outer=nominal_outer, nominal_inner=nominal_inner,
            profile=_profile(r, truth.V0_ft_s), duration_s=float(r["duration_s"]), outer=outer, inner=inner,
            rates=rates,
            ref_lambdas_per_s=(float(ref["lambda_V_per_s"]), float(ref["lambda_chi_per_s"]),
                               float(ref["lambda_gamma_per_s"])),
            plant_options=PlantOptions(bool(r["params"]["surface_forces"]), bool(r["params"]["extra_surface_forces"])),
            accel_source=o["accel_source"], surface_limits=limits)
    except ScenarioError:
        raise
    except F18SilError as exc:  # ParameterError from a dataclass: same message, scenario error class
        raise ScenarioError(str(exc)) from exc
    return Scenario(r["name"], r["mode"], r, cfg, truth.name)


def load(source: str, overrides: list[str] | None = None, mode: str | None = None) -> Scenario:
    doc = apply_overrides(read_scenario(source), overrides or [])
    if mode is not None:
        doc = apply_overrides(doc, [f"mode={mode}"])
    return build(doc)
