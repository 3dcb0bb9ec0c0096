"""The reference as a discrete process on the plant grid: RK4 at the plant period (a step never straddles a command
jump: it uses the segment of its midpoint), read out at any step k (:func:`~f18_refgen.core.reference.reference_rows`
and its step functions, written once; ``jit`` compiles them)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from f18_refgen.core.reference import N_ROW_COLUMNS, Reference, ReferenceGenerator, reference_rows

FloatArray = NDArray[np.float64]


class ReferenceStepper:
    def __init__(self, generator: ReferenceGenerator, dt_s: float, X1_0: Sequence[float],
                 jit: Callable = lambda f: f,  # type: ignore[type-arg]
                 V_chi_gamma_0: Sequence[float] | None = None) -> None:
        self.gen = generator
        self.dt_s = dt_s
        self.k = 0
        self.r = generator.initial_state(X1_0, V_chi_gamma_0)
        self._rows = jit(reference_rows)

    def next_rows(self, n: int) -> FloatArray:
        """The rows (t_s, k, X1r, X1r', X1r'', X1r''', V_r, chi_r, gamma_r) of the next ``n`` steps, shape (n, 17),
        from the current step on."""
        out = np.empty((n, N_ROW_COLUMNS))
        self._rows(self.r, self.k, self.dt_s, self.gen.segs, self.gen.lam, out)
        self.k += n
        return out

    def at(self, k: int) -> Reference:
        """The reference at step k (k >= the current step: the generator only runs forward)."""
        if k < self.k:
            raise ValueError(f"reference step {k} is behind the generator (at {self.k})")
        if self.k < k:
            self.next_rows(k - self.k)
        return self.gen.outputs(self.r)
