"""Configuration keys, each declared once: type, unit, range or choices, default and meaning.

The package that owns a parameter declares its keys (:data:`f18_outer_ctrl.core.smc.OUTER_KEYS`, ...). From that one
declaration come the dataclass defaults and their range checks, the scenario schema and its validation
(:mod:`f18_sil.core.scenario`), the ROS parameter descriptors (:mod:`f18_sil.ros.rosparams`) and the key table of
docs/SCENARIOS.md (``scripts/scenarios_doc.py``; a test checks that it is current).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from f18_sim.core.errors import ParameterError, out_of_range

#: the kinds of value a key holds
KINDS = ("number", "integer", "bool", "text", "choice", "names", "numbers", "segments")


@dataclass(frozen=True)
class Key:
    name: str  # within its section: the scenario key is "<section>.<name>"
    kind: str  # one of KINDS
    default: Any  # None: optional, not set
    doc: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = True  # (lo, ...] by default: most quantities must be > 0
    hi_open: bool = False
    choices: tuple = ()

    def range_text(self) -> str:
        """The range as docs and messages write it, e.g. ``(0.0, 3600.0]``."""
        lb, rb = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"{lb}{'-inf' if self.lo is None else self.lo}, {'inf' if self.hi is None else self.hi}{rb}"

    @property
    def has_range(self) -> bool:
        return self.lo is not None or self.hi is not None

    def in_range(self, v: float) -> bool:
        ok = True
        if self.lo is not None:
            ok &= v > self.lo if self.lo_open else v >= self.lo
        if self.hi is not None:
            ok &= v < self.hi if self.hi_open else v <= self.hi
        return bool(ok)

    def allowed(self) -> str:
        """What the key accepts, in words (the end of every message about it)."""
        if self.kind == "number":
            return "a finite number" + (f" in {self.range_text()}" if self.has_range else "")
        if self.kind == "integer":
            return "an integer" + (f" in {self.range_text()}" if self.has_range else "")
        if self.kind == "choice":
            return f"one of {list(self.choices)}"
        if self.kind == "numbers":
            return "a list of finite numbers" + (f", each in {self.range_text()}" if self.has_range else "")
        return {"bool": "a bool", "text": "a str", "names": "a list of names (strings)",
                "segments": "a list of segment mappings"}[self.kind]

    def check(self, value: Any, where: str, error: type[Exception] = ParameterError) -> Any:
        """``value`` if the key accepts it, else ``error`` naming ``where``, the value and what is allowed."""
        if self.kind == "number":
            ok = (not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
                  and self.in_range(value))
        elif self.kind == "integer":
            ok = not isinstance(value, bool) and isinstance(value, int) and self.in_range(value)
        elif self.kind == "bool":
            ok = isinstance(value, bool)
        elif self.kind == "choice":
            ok = value in self.choices
        elif self.kind == "numbers":
            ok = isinstance(value, (list, tuple)) and all(
                not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and self.in_range(v)
                for v in value)
        else:
            ok = True
        if not ok:
            raise error(out_of_range(where, value, self.allowed()))
        return value


def keyed(keys: tuple[Key, ...]) -> dict[str, Key]:
    """The keys of a section by name."""
    return {k.name: k for k in keys}
