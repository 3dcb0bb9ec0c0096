"""Fixed-step integration. Time is always ``t_s = k * dt_s`` from an integer step ``k``; never accumulated."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def rk4_step(f: Callable[[float, FloatArray], FloatArray], t_s: float, x: FloatArray, dt_s: float) -> FloatArray:
    """One classical Runge-Kutta step of x' = f(t, x)."""
    k1 = f(t_s, x)
    k2 = f(t_s + 0.5 * dt_s, x + (0.5 * dt_s) * k1)
    k3 = f(t_s + 0.5 * dt_s, x + (0.5 * dt_s) * k2)
    k4 = f(t_s + dt_s, x + dt_s * k3)
    return x + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
