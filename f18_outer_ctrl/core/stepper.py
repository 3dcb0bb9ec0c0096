"""The outer law as a discrete process at its own period T_o (:func:`~f18_outer_ctrl.core.smc.outer_update`: the
law, then the integrals of Eq. (12) by forward Euler); ``jit`` compiles it."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from f18_outer_ctrl.core.smc import MAX_CONDITION_B_S, OuterController, OuterOutput, outer_update, singular_message
from f18_refgen.core.reference import Reference
from f18_sim.core.errors import SingularInputMatrixError

FloatArray = NDArray[np.float64]


class OuterStepper:
    def __init__(self, controller: OuterController, dt_s: float, jit: Callable = lambda f: f) -> None:  # type: ignore[type-arg]
        self.ctrl = controller
        self.dt_s = dt_s
        self.K = controller.constants._replace(dt_s=float(dt_s))
        self.integrals = np.zeros(4)  # int (X1 - X1r) dt [ft s], int beta dt [rad s]
        self._update = jit(outer_update)

    def update(self, x: FloatArray, ref: Reference | FloatArray, accel_ned: FloatArray | None) -> OuterOutput:
        """The law at state ``x`` and reference ``ref`` (a :class:`Reference`, or its rows (4, 3)), with the
        measured X1'' ``accel_ned`` (None: the design model's); raises SingularInputMatrixError when B_s cannot be
        inverted."""
        R = ref if isinstance(ref, np.ndarray) else np.array([ref.X1r, ref.X1r_d, ref.X1r_dd, ref.X1r_ddd])
        x = np.asarray(x, dtype=float)
        use = accel_ned is not None
        a = np.asarray(accel_ned, dtype=float) if use else np.zeros(3)
        s1, f_s, integrand, B_s, u_c = np.zeros(4), np.empty(4), np.empty(4), np.empty((4, 4)), np.zeros(4)
        cond = self._update(x, R, a, use, self.K, self.integrals, s1, f_s, B_s, u_c, integrand)
        if not cond < MAX_CONDITION_B_S:
            raise SingularInputMatrixError(singular_message(cond, x))
        return OuterOutput(u_c, s1, integrand, float(cond))
