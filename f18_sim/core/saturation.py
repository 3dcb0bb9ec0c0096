"""The saturation function of both sliding-mode loops (the simulation section replaces sgn by sat)."""

from __future__ import annotations


def sat(v: float) -> float:
    """v clipped to [-1, 1]; a nan stays nan (it is never turned into a hard-over), +-inf gives +-1."""
    if v < -1.0:
        return -1.0
    if v > 1.0:
        return 1.0
    return v
