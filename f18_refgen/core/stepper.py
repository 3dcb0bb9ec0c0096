"""The reference as a discrete process on the plant grid: RK4 at the plant period (a step never straddles a command
jump: it uses the segment of its midpoint), read out at any step k."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from f18_refgen.core.reference import Reference, ReferenceGenerator
from f18_sim.core.integrate import rk4_step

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
        self.r = rk4_step(lambda tt, r: np.array(f(tt, r, seg)), t, self.r, dt)
        self.k += 1

    def at(self, k: int) -> Reference:
        """The reference at step k (k >= the current step: the generator only runs forward)."""
        if k < self.k:
            raise ValueError(f"reference step {k} is behind the generator (at {self.k})")
        while self.k < k:
            self.advance()
        return self.gen.outputs(self.r)
