"""ROS parameters derived from the scenario schema (f18_sil.core.scenario.SCHEMA): one parameter per scenario key,
dotted names (``outer.k_v0``), declared with a descriptor (description, range). A node rebuilds the scenario document
from its parameters and validates it with the core (``scenario.build``): a bad value is refused at start-up with the
core's message, which names the key and its allowed range.

Keys without a value in the scenario (``flight_condition.altitude_ft``...) are declared with a sentinel: ``nan`` for
numbers, ``""`` for strings. ``maneuver.segments`` (a list of mappings) travels as the YAML string
``maneuver.segments_yaml``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from f18_sil.core import scenario as sc
from f18_sim.core.config import Key

if TYPE_CHECKING:  # the nodes' side; the launcher writes the parameters file without importing rclpy
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.node import Node

#: Which scenario sections each node declares (the rest of a document takes the schema defaults there).
NODE_SECTIONS = {
    "plant": ("name", "duration_s", "flight_condition", "params", "rates", "outer.accel_source", "engine",
              "turbulence", "sensors", "initial"),  # sensors: nav/odom, the navigation solution
    "reference": ("name", "duration_s", "flight_condition", "params", "rates", "maneuver", "reference", "sensors",
                  "initial"),  # initial: where the reference starts
    "outer": ("name", "duration_s", "flight_condition", "params", "rates", "uncertainty", "outer", "engine",
              "sensors"),
    "inner": ("name", "duration_s", "flight_condition", "params", "rates", "uncertainty", "inner", "actuators",
              "sensors"),
    "recorder": ("name", "duration_s", "rates"),
}

def _leaves(schema: dict[str, Any], prefix: str = "") -> list[tuple[str, Key]]:
    out = []
    for k, v in schema.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out += _leaves(v, name + ".")
        else:
            out.append((name, v))
    return out


LEAVES = dict(_leaves(sc.SCHEMA))


def _wanted(name: str, sections: tuple[str, ...]) -> bool:
    return any(name == s or name.startswith(s + ".") for s in sections)


def _to_ros(name: str, key: Key, value: Any) -> tuple[str, Any]:
    if name == "maneuver.segments":
        return "maneuver.segments_yaml", "" if value is None else yaml.safe_dump(value)
    if value is None:
        return name, float("nan") if key.kind == "number" else ""
    if key.kind == "number":
        return name, float(value)
    if key.kind == "names":
        return name, [str(v) for v in value]
    if key.kind == "numbers":
        return name, [float(v) for v in value]
    return name, value


def flatten(resolved: dict[str, Any], sections: tuple[str, ...]) -> dict[str, Any]:
    """ROS parameter name -> value for one node, from a resolved scenario."""
    out = {}
    for name, key in LEAVES.items():
        if not _wanted(name, sections):
            continue
        node: Any = resolved
        for part in name.split("."):
            node = node[part]
        rname, v = _to_ros(name, key, node)
        out[rname] = v
    return out


def descriptor(name: str, key: Key) -> ParameterDescriptor:
    """The read-only descriptor of scenario key ``name``: its meaning and unit, its range (inclusive bounds in the
    descriptor; open ends are enforced exactly by the core's validation of the rebuilt scenario)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    unit = f" [{key.unit}]" if key.unit else ""
    # read-only: a node reads its parameters once, at start-up, so `ros2 param set` is refused rather than
    # accepted and ignored
    d = ParameterDescriptor(description=f"{key.doc}{unit} (scenario key '{name}', docs/SCENARIOS.md)",
                            read_only=True)
    if key.kind == "integer":
        d.additional_constraints = key.allowed()
        if key.lo is not None and key.hi is not None:
            d.integer_range = [IntegerRange(from_value=int(key.lo), to_value=int(key.hi), step=1)]
    elif key.kind == "number" and key.has_range:
        d.additional_constraints = (f"range {key.range_text()}; nan = not set" if key.default is None
                                    else f"range {key.range_text()}")
        if key.default is not None and key.lo is not None and key.hi is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(key.lo), to_value=float(key.hi), step=0.0)]
    elif key.kind == "choice":
        d.additional_constraints = key.allowed()
    return d


#: Node parameters outside the scenario: name -> (type, lowest, highest, default, roles, meaning). The launcher
#: checks ``--node-param`` against this table before anything starts; each node declares its own read-only, with
#: the range in the descriptor.
NODE_PARAMS: dict[str, tuple[type, float, float, Any, tuple[str, ...], str]] = {
    "lockstep_timeout_s": (float, 0.01, 3600.0, 10.0, ("plant",),
                           "lockstep watchdog: a command missing this long (steady clock) ends the run ABORTED [s]"),
    "start_timeout_s": (float, 0.1, 3600.0, 60.0, ("plant",),
                        "start-up: the graph not connected within this long ends the run ABORTED [s]"),
    "max_held_steps": (int, 1, 1_000_000, 100, ("plant",),
                       "real time: plant steps a late command may be held before the run ends ABORTED"),
    "inject_nan_state_at_step": (int, -1, 1_000_000_000, -1, ("plant",),
                                 "fault injection: a nan in the plant state at this step (-1: never)"),
    "inject_nan_command_at_step": (int, -1, 1_000_000_000, -1, ("inner",),
                                   "fault injection: a nan surface command at this step (-1: never)"),
    "max_foreign_messages": (int, 0, 1_000_000_000, 100, ("plant",),
                             "loop messages from publishers not announced in this run's ready handshake: past this "
                             "many (refused by the plant, or seen on a loop topic) the run ends ABORTED"),
}


def node_param_value(name: str, raw: Any) -> Any:
    """A node parameter's value, checked against :data:`NODE_PARAMS`; ScenarioError naming it and its range."""
    if name not in NODE_PARAMS:
        raise sc.ScenarioError(f"--node-param {name!r}: unknown name; allowed: {sorted(NODE_PARAMS)}")
    typ, lo, hi, _, _, _ = NODE_PARAMS[name]
    allowed = f"{'an integer' if typ is int else 'a number'} in [{lo:g}, {hi:g}]"
    try:
        v = typ(raw)
    except (ValueError, TypeError, OverflowError):
        raise sc.ScenarioError(f"--node-param {name} = {str(raw)[:40]!r} is out of range; allowed: {allowed}") from None
    if isinstance(v, float) and not math.isfinite(v) or not lo <= v <= hi:
        raise sc.ScenarioError(f"--node-param {name} = {str(raw)[:40]!r} is out of range; allowed: {allowed}")
    return v


def declare_node_params(node: Node, role: str) -> dict[str, Any]:
    """Declare the node parameters of ``role`` (read-only, ranged) and return their values, checked."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    out = {}
    for name, (typ, lo, hi, default, roles, meaning) in NODE_PARAMS.items():
        if role not in roles:
            continue
        d = ParameterDescriptor(description=meaning, read_only=True)
        if typ is int:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        node.declare_parameter(name, default, d)
        out[name] = node_param_value(name, node.get_parameter(name).value)
    return out


def declare(node: Node, role: str) -> None:
    from rclpy.parameter import Parameter

    for name, key in LEAVES.items():
        if not _wanted(name, NODE_SECTIONS[role]):
            continue
        rname, default = _to_ros(name, key, key.default)
        if key.kind == "numbers" and not default:  # an empty list has no ROS type: declared typed, unset
            default = Parameter.Type.DOUBLE_ARRAY
        node.declare_parameter(rname, default, descriptor(name, key))


def document(node: Node, role: str) -> dict[str, Any]:
    """The scenario document a node's parameters describe (unset keys omitted: the schema defaults apply)."""
    from rclpy.exceptions import ParameterUninitializedException

    doc: dict[str, Any] = {}
    for name, key in LEAVES.items():
        if not _wanted(name, NODE_SECTIONS[role]):
            continue
        rname = "maneuver.segments_yaml" if name == "maneuver.segments" else name
        try:
            v = node.get_parameter(rname).value
        except ParameterUninitializedException:  # a typed key left unset (an empty list of numbers)
            continue
        if name == "maneuver.segments":
            v = yaml.safe_load(v) if v else None
        elif isinstance(v, float) and math.isnan(v):
            v = None
        elif v == "" and key.default is None:
            v = None
        elif key.kind in ("names", "numbers"):
            v = list(v)
        if v is None:
            continue
        parts = name.split(".")
        d = doc
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return doc


def write_params_file(resolved: dict[str, Any], path: Path, extra: dict[str, Any] | None = None) -> Path:
    """One ROS 2 parameters file for all nodes (``/**`` matches every node), as ``--params-file`` reads it.
    ``extra``: node parameters outside the scenario (``engine``)."""
    all_sections = tuple(sorted({s for v in NODE_SECTIONS.values() for s in v}))
    # unset keys (nan, "") are left out: each node declares them with that sentinel as its default
    flat = {k: v for k, v in flatten(resolved, all_sections).items()
            if not (isinstance(v, float) and math.isnan(v)) and v != "" and v != []}
    flat.update(extra or {})
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": flat}}, sort_keys=True))
    return path
