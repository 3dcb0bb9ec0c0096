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

from f18_inner_ctrl.core.inner import ACTUATOR_KEYS, INNER_KEYS, InnerGains, SurfaceLimits
from f18_outer_ctrl.core.smc import OUTER_KEYS, OuterGains
from f18_refgen.core.reference import REFERENCE_KEYS, CommandProfile, CommandSegment
from f18_sil.core.closed_loop import MODES, RATES_KEYS, RUN_KEYS, ClosedLoopConfig, Rates
from f18_sil.core.errors import F18SilError, ScenarioError, out_of_range
from f18_sil.core.safe_io import read_text_capped
from f18_sim.core.config import Key, keyed
from f18_sim.core.derivation import derive_params
from f18_sim.core.engine import ENGINE_KEYS, EngineOptions, engine_constants, thrust_available
from f18_sim.core.sensors import SENSOR_KEYS, SensorOptions
from f18_sim.core.turbulence import TURBULENCE_KEYS
from f18_sim.core.eom import ATMOSPHERES, INITIAL_KEYS, PlantOptions, initial_offset
from f18_sim.core.params import AERO_COEFFICIENTS, M_ALPHA_CHOICES, F18Params, load_params

PAPER_PRESETS = ("paper-fc1-turn", "paper-fc1-helix", "paper-fc2-turn", "paper-fc2-helix")
#: every effect beyond the paper on (docs/REALISM.md), each on the nearest variant of the paper's maneuver that the
#: engines can fly
REALISTIC_PRESETS = ("realistic-fc1-turn", "realistic-fc1-helix", "realistic-fc2-turn", "realistic-fc2-helix")
PRESETS = PAPER_PRESETS + REALISTIC_PRESETS

#: The aerodynamic derivatives of Eq. (3) that the paper's design model gets wrong ("off-nominal values of the
#: aerodynamic derivatives"); the trim coefficients C_L0, C_D0 are fixed by the known trim (lift = weight).
DEFAULT_UNCERTAIN = ["C_Lalpha", "C_LV", "C_Dalpha", "C_DV", "C_Qbeta", "C_QV"]

#: a scenario name is used in file and run names: letters, digits, '.', '_', '-'; no path separator
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
NAME_ALLOWED = "1-64 characters from [A-Za-z0-9._-], starting with a letter or digit"
MAX_SCENARIO_BYTES = 1 << 20
MAX_LIST_ITEMS = 10_000
MAX_TEXT_CHARS = 10_000

#: The scenario's own keys (the top level and the sections that only the scenario reads), declared once.
SCENARIO_KEYS = (
    Key("name", "text", "custom", f"run name, {NAME_ALLOWED} (used in file and run names; picks the paper's "
        "numbers for the table)"),
    Key("description", "text", "", "free text"),
    Key("mode", "choice", "multirate", "multirate (the discrete law the graph runs) or continuous (the paper's "
        "setting, README)", choices=MODES),
)
FLIGHT_CONDITION_KEYS = (
    Key("preset", "text", None, "a condition of the parameter table (FC1: 30,000 ft M 0.7; FC2: 25,000 ft M 0.8); "
        "FC1 when neither this nor altitude_ft/mach is given; refused together with them"),
    Key("altitude_ft", "number", None, "with mach: derive the parameters at this trim (f18_sim.core.derivation)",
        "ft", lo=0.0, hi=65617.0, lo_open=False),
    Key("mach", "number", None, "with altitude_ft: the trim Mach number", "", lo=0.1, hi=0.95, lo_open=False),
)
PARAMS_KEYS = (
    Key("file", "text", None, "another parameter table (shared layout, or flat: condition -> F18Params fields); "
        "default: the bundled f18_params.json"),
    Key("m_alpha", "choice", "model", "reading of the public model's Cma (shared/params/README.md)",
        choices=M_ALPHA_CHOICES),
    Key("surface_forces", "bool", True, "C_Ldelta_e, C_Qdelta_r in the simulated plant (the design neglects them)"),
    Key("extra_surface_forces", "bool", False, "C_Ddelta_e, C_Qdelta_a (public model, not in the paper's Eq. 3)"),
    Key("atmosphere", "choice", "constant", "the simulated plant's air: constant (the paper: the trim density "
        "everywhere) or isa (US 1976 density at the aircraft's altitude); the design models keep the trim values",
        choices=ATMOSPHERES),
)
MANEUVER_KEYS = (
    Key("type", "choice", "turn", "turn, helix, or piecewise (maneuver.segments)",
        choices=("turn", "helix", "piecewise")),
    Key("t_start_s", "number", 10.0, "the commands are (V0, 0, 0) before this", "s", lo=0.0, hi=3600.0,
        lo_open=False),
    Key("dV_ft_s", "number", 50.0, "V* = V0 + dV after t_start (turn, helix)", "ft/s", lo=-300.0, hi=300.0),
    Key("chi_deg", "number", 180.0, "chi* after t_start (turn): the heading, absolute, from the trim heading 0 "
        "(north), positive to the right", "deg", lo=-720.0, hi=720.0),
    Key("gamma_deg", "number", 20.0, "gamma* after t_start: the flight-path angle, positive climbs", "deg", lo=-80.0,
        hi=80.0, hi_open=True),
    Key("chi_rate_deg_s", "number", 6.0, "chi* = rate (t - t_start) (helix)", "deg/s", lo=-30.0, hi=30.0),
    Key("segments", "segments", None, "piecewise: {t_start_s, V_ft_s or dV_ft_s, chi_deg, chi_rate_deg_s, "
        "gamma_deg} each; the first at 0"),
)
UNCERTAINTY_KEYS = (
    Key("factor", "number", 0.3, "design model = factor x the listed coefficients (ERRATA E10)", "", lo=0.0,
        hi=10.0),
    Key("coefficients", "names", DEFAULT_UNCERTAIN, "the design model's wrong coefficients (F18Params field "
        "names)"),
    Key("factors", "numbers", [], "per-coefficient factors of the design model, one per uncertainty.coefficients "
        "entry, in its order (empty: factor for each; a campaign run's draw, f18-sil campaign)", "", lo=0.0, hi=10.0),
    Key("inner_factor", "number", 1.0, "the inner loop's nominal B_omega* = inner_factor x the listed", "", lo=0.0,
        hi=10.0),
    Key("inner_coefficients", "names", ["l_delta_a", "l_delta_r", "m_delta_e", "n_delta_a", "n_delta_r"],
        "the inner loop's nominal control derivatives that are scaled"),
    Key("inner_factors", "numbers", [], "per-coefficient factors of the inner loop's nominal model, one per "
        "uncertainty.inner_coefficients entry (empty: inner_factor for each)", "", lo=0.0, hi=10.0),
)

#: section -> its keys, in the order docs/SCENARIOS.md lists them (None: the top level)
SECTIONS: tuple[tuple[str | None, tuple[Key, ...]], ...] = (
    (None, SCENARIO_KEYS[:2] + RUN_KEYS + SCENARIO_KEYS[2:]), ("flight_condition", FLIGHT_CONDITION_KEYS),
    ("params", PARAMS_KEYS), ("initial", INITIAL_KEYS), ("maneuver", MANEUVER_KEYS), ("reference", REFERENCE_KEYS),
    ("rates", RATES_KEYS),
    ("outer", OUTER_KEYS), ("inner", INNER_KEYS), ("actuators", ACTUATOR_KEYS), ("engine", ENGINE_KEYS),
    ("turbulence", TURBULENCE_KEYS), ("sensors", SENSOR_KEYS), ("uncertainty", UNCERTAINTY_KEYS))
SCHEMA: dict[str, Any] = {}
for _section, _keys in SECTIONS:
    (SCHEMA if _section is None else SCHEMA.setdefault(_section, {})).update(keyed(_keys))

#: the keys of a piecewise segment (the same ranges as the turn/helix keys of the maneuver section)
SEGMENT_KEYS = keyed(tuple(k for k in MANEUVER_KEYS if k.name in ("t_start_s", "dV_ft_s", "chi_deg",
                                                                "chi_rate_deg_s", "gamma_deg"))
                     + (Key("V_ft_s", "number", None, "V* of the segment", "ft/s", lo=0.0, hi=3000.0),))


def _number(where: str, v: Any, key: Key | None = None) -> float:
    """A finite number (int or float, not bool) within ``key``'s range, as a float; else a ScenarioError."""
    allowed = "a finite number" + (f" in {key.range_text()}" if key and key.has_range else "")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(out_of_range(where, v, allowed))
    try:
        f = float(v)
    except OverflowError:  # an integer of hundreds of digits
        raise ScenarioError(out_of_range(where, f"an integer of {len(str(abs(v)))} digits", allowed)) from None
    if not math.isfinite(f):
        raise ScenarioError(out_of_range(where, v, allowed))
    if key and not key.in_range(f):
        raise ScenarioError(out_of_range(where, v, key.range_text()))
    return f


def _defaults(schema: dict[str, Any]) -> dict[str, Any]:
    return {k: _defaults(v) if isinstance(v, dict) else copy.deepcopy(v.default) for k, v in schema.items()}


def _validate(doc: Any, schema: dict[str, Any], path: str) -> None:
    if not isinstance(doc, dict):
        raise ScenarioError(f"{path or 'scenario'} must be a mapping, got {type(doc).__name__}")
    for k, v in doc.items():
        where = f"{path}.{k}" if path else str(k)
        if k not in schema:
            raise ScenarioError(f"unknown scenario key {where!r}; allowed here: {sorted(schema)}")
        key = schema[k]
        if isinstance(key, dict):
            _validate(v, key, where)
            continue
        if v is None:
            if key.default is None:  # an optional key: null means "not set"
                continue
            raise ScenarioError(out_of_range(where, None, f"a value ({key.allowed()}); null only for the "
                                                          "optional keys"))
        if key.kind == "number":
            _number(where, v, key)
        elif key.kind == "integer":
            if isinstance(v, bool) or not isinstance(v, int) or not key.in_range(v):
                raise ScenarioError(out_of_range(where, _short(v), key.allowed()))
        elif key.kind == "bool" and not isinstance(v, bool):
            raise ScenarioError(out_of_range(where, _short(v), "a bool"))
        elif key.kind in ("text", "choice") and not isinstance(v, str):
            raise ScenarioError(out_of_range(where, _short(v), "a str"))
        elif key.kind == "choice" and v not in key.choices:
            raise ScenarioError(out_of_range(where, _short(v), key.allowed()))
        elif key.kind == "text" and len(v) > MAX_TEXT_CHARS:
            raise ScenarioError(out_of_range(where, _short(v), f"at most {MAX_TEXT_CHARS} characters"))
        elif key.kind in ("names", "numbers", "segments"):
            if not isinstance(v, list):
                raise ScenarioError(out_of_range(where, _short(v), "a list"))
            if len(v) > MAX_LIST_ITEMS:
                raise ScenarioError(out_of_range(where, f"a list of {len(v)} items", f"at most {MAX_LIST_ITEMS}"))
            if key.kind == "names" and not all(isinstance(item, str) for item in v):
                raise ScenarioError(out_of_range(where, _short(v), "a list of names (strings)"))
            if key.kind == "numbers":
                for i, item in enumerate(v):
                    _number(f"{where}[{i}]", item, key)
        if where == "name" and not NAME_PATTERN.fullmatch(v):
            raise ScenarioError(out_of_range(where, _short(v), NAME_ALLOWED))


def _short(v: Any, n: int = 80) -> Any:
    """A value as a message shows it: long ones cut."""
    r = repr(v)
    return v if len(r) <= n else f"{r[:n]}... ({len(r)} characters)"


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
            raise ScenarioError(f"--set {key!r}: the value is empty; allowed: {node_schema.allowed()}")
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
        if fc["preset"] is not None:
            raise ScenarioError(f"flight_condition.preset = {fc['preset']!r} together with altitude_ft/mach: give "
                                "one of the two (a preset, or a trim derived at altitude_ft and mach)")
        if pr["file"] is not None:
            raise ScenarioError("params.file with flight_condition.altitude_ft/mach: a file holds its own trims; "
                                "use flight_condition.preset to pick one")
        return derive_params(float(fc["altitude_ft"]), float(fc["mach"]), pr["m_alpha"])
    return load_params(pr["file"], fc["preset"] or "FC1", pr["m_alpha"])


def _profile(r: dict[str, Any], V0: float) -> CommandProfile:
    m = r["maneuver"]
    t0 = float(m["t_start_s"])
    if m["type"] == "piecewise":
        segs = m["segments"]
        if not segs:
            raise ScenarioError("maneuver.segments: a piecewise maneuver needs at least one segment")
        out = []
        for i, s in enumerate(segs):
            if not isinstance(s, dict) or set(s) - set(SEGMENT_KEYS):
                raise ScenarioError(f"maneuver.segments[{i}]: a mapping with keys from {sorted(SEGMENT_KEYS)}")
            if ("V_ft_s" in s) == ("dV_ft_s" in s):
                raise ScenarioError(f"maneuver.segments[{i}]: give exactly one of V_ft_s, dV_ft_s")
            v = {k: _number(f"maneuver.segments[{i}].{k}", s[k], SEGMENT_KEYS[k]) for k in s}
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


def _engine(e: dict[str, Any], truth: F18Params) -> EngineOptions:
    """The engine section; refused when the trim thrust is outside what the engines give at the trim."""
    opts = EngineOptions(e["model"], int(e["count"]), float(e["thrust_sls_lbf"]), float(e["throttle_ratio"]),
                         float(e["idle_fraction"]), float(e["spool_s"]), bool(e["anti_windup"]),
                         bool(e["reallocate"]))
    if opts.on:
        idle, _, top = thrust_available(truth.H_ft, truth.V0_ft_s, engine_constants(opts, False, truth.H_ft))
        if not idle <= truth.thrust_trim_lbf <= top:
            raise ScenarioError(out_of_range("engine.thrust_sls_lbf", opts.thrust_sls_lbf,
                                             f"a value whose thrust range at the trim, [{idle:.0f}, {top:.0f}] lbf, "
                                             f"contains the trim thrust {truth.thrust_trim_lbf:.0f} lbf"))
    return opts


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
        for fk, ck in (("factors", "coefficients"), ("inner_factors", "inner_coefficients")):
            if u[fk] and len(u[fk]) != len(u[ck]):  # one factor per coefficient (a campaign run's draw)
                raise ScenarioError(out_of_range(f"uncertainty.{fk}", f"{len(u[fk])} factors",
                                                 f"one per uncertainty.{ck} entry ({len(u[ck])})"))
        if u["factors"]:
            nominal_outer = truth.scaled_each({c: float(f) for c, f in zip(u["coefficients"], u["factors"])})
        else:
            nominal_outer = truth.scaled(float(u["factor"]), u["coefficients"])
        if u["inner_factors"]:
            nominal_inner = truth.scaled_each({c: float(f) for c, f in zip(u["inner_coefficients"],
                                                                            u["inner_factors"])})
        else:
            nominal_inner = truth.scaled(float(u["inner_factor"]), u["inner_coefficients"])
        o, i = r["outer"], r["inner"]
        outer = OuterGains(k_v0=float(o["k_v0"]), k_v1=float(o["k_v1"]), k_v2=float(o["k_v2"]),
                           k_b0=float(o["k_b0"]), K1=float(o["K1"]), K2=float(o["K2"]),
                           eps=(float(o["eps_x"]), float(o["eps_y"]), float(o["eps_z"]), float(o["eps_beta"])),
                           anti_windup=bool(o["anti_windup"]))
        inner = InnerGains(l=(float(i["l1"]), float(i["l2"]), float(i["l3"])),
                           mu=(float(i["mu1"]), float(i["mu2"]), float(i["mu3"])), L_p=float(i["L_p"]),
                           eps=float(i["eps"]), tau_s=float(i["tau_s"]), f_omega_nominal=bool(i["f_omega_nominal"]),
                           omega_v_dot_source=i["omega_v_dot_source"],
                           command_filter_hz=float(i["command_filter_hz"]),
                           command_filter_zeta=float(i["command_filter_zeta"]))
        a = r["actuators"]
        surf = ("aileron", "rudder", "stabilator")
        limits = SurfaceLimits(enabled=bool(a["limits"]), anti_windup=bool(a["anti_windup"]), lag_s=float(a["lag_s"]),
                               phase_compensation_s=float(a["phase_compensation_s"]),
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
            plant_options=PlantOptions(bool(r["params"]["surface_forces"]), bool(r["params"]["extra_surface_forces"]),
                                       r["params"]["atmosphere"], _engine(r["engine"], truth),
                                       r["turbulence"]["severity"], int(r["turbulence"]["seed"])),
            accel_source=o["accel_source"], accel_observer_s=float(o["accel_observer_s"]),
            air_data_filter_s=float(o["air_data_filter_s"]), surface_limits=limits,
            sensors=SensorOptions.of(r["sensors"]), initial_offset=initial_offset(r["initial"]),
            reference_start=r["initial"]["reference"])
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
