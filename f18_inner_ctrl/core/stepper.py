"""The inner law as a discrete process at its period T_i, with the 50 Hz -> 500 Hz rate transition
(:func:`~f18_inner_ctrl.core.inner.inner_update` and the functions it calls, written once; ``jit`` compiles them).

``filter`` (paper): omega_v is held between outer samples and differentiated by Eq. (43), discretised exactly
(the output averaged over each inner period, ERRATA E15).
``foh`` (ERRATA E14): omega_v is ramped from the previous outer sample to the latest over one outer period and the
ramp's slope is fed forward as omega_v_dot; it costs one outer period of delay. xi and eta are updated by forward
Euler over T_i. Surface limits (:class:`~f18_inner_ctrl.core.inner.SurfaceLimits`) bound the command in rate and
position every inner period; with anti-windup, eta of an axis is held while a surface acting on it is limited."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from f18_inner_ctrl.core.inner import InnerConstants, inner_state, inner_update, on_outer_sample

FloatArray = NDArray[np.float64]


class InnerStepper:
    def __init__(self, constants: InnerConstants, c_nominal: tuple, jit: Callable = lambda f: f) -> None:  # type: ignore[type-arg]
        self.K = constants
        self.c_nominal = c_nominal  # the nominal plant's coefficients (f_omega*)
        self.S = inner_state()
        self._update, self._on_outer = jit(inner_update), jit(on_outer_sample)

    def on_outer(self, omega_v: FloatArray, t_s: float) -> None:
        """A new outer sample omega_v(t_s)."""
        self._on_outer(self.S, self.K, np.asarray(omega_v, dtype=float), float(t_s))

    def update(self, x: FloatArray, t_s: float) -> FloatArray:
        """The command sent at ``t_s`` (a copy of the state's ``delta``)."""
        self._update(self.S, self.K, self.c_nominal, np.asarray(x, dtype=float), float(t_s))
        return self.S.delta.copy()
