"""Named exceptions of f18-sil (the bottom layer: it imports no other module of the project). Each message names
the offending field, its value and what is allowed."""

from __future__ import annotations


class F18SilError(Exception):
    """Base class of every error this project raises on purpose."""


class ParameterError(F18SilError, ValueError):
    """A parameter set (aircraft coefficients, gains) is invalid."""


class ScenarioError(F18SilError, ValueError):
    """A scenario file or a --set override is invalid."""


class SingularInputMatrixError(F18SilError, ArithmeticError):
    """B_s or B_omega is singular or too ill-conditioned to invert."""


class DivergenceError(F18SilError, ArithmeticError):
    """A simulated state or command became non-finite or left the model's envelope."""


def out_of_range(field: str, value: object, allowed: str) -> str:
    """The one message format for a value outside its range: names field, value and allowed range."""
    return f"{field} = {value!r} is out of range; allowed: {allowed}"
