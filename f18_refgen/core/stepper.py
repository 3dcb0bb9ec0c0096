"""The reference as a discrete process on the plant grid: RK4 at the plant period (a step never straddles a command
jump: it uses the segment of its midpoint), read out at any step k."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from f18_refgen.core.reference import Reference, ReferenceGenerator

FloatArray = NDArray[np.float64]


class ReferenceStepper:
    def __init__(self, generator: ReferenceGenerator, dt_s: float, X1_0: Sequence[float]) -> None:
        self.gen = generator
        self.dt_s = dt_s
        self.k = 0
        self.r = generator.initial_state(X1_0)

    def advance(self) -> None:
        t, dt, f = self.k * self.dt_s, self.dt_s, self.gen.derivative_list
        seg = self.gen.profile.segment_index(t + 0.5 * dt)
        r = self.r
        k1 = np.array(f(t, r, seg))
        k2 = np.array(f(t + 0.5 * dt, r + 0.5 * dt * k1, seg))
        k3 = np.array(f(t + 0.5 * dt, r + 0.5 * dt * k2, seg))
        k4 = np.array(f(t + dt, r + dt * k3, seg))
        self.r = r + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self.k += 1

    def at(self, k: int) -> Reference:
        """The reference at step k (k >= the current step: the generator only runs forward)."""
        if k < self.k:
            raise ValueError(f"reference step {k} is behind the generator (at {self.k})")
        while self.k < k:
            self.advance()
        return self.gen.outputs(self.r)
