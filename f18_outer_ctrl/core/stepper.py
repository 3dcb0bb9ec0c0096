"""The outer law as a discrete process at its own period T_o: the integrals of Eq. (12) by forward Euler."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from f18_outer_ctrl.core.smc import OuterController, OuterOutput
from f18_refgen.core.reference import Reference

FloatArray = NDArray[np.float64]


class OuterStepper:
    def __init__(self, controller: OuterController, dt_s: float) -> None:
        self.ctrl = controller
        self.dt_s = dt_s
        self.integrals = np.zeros(4)  # int (X1 - X1r) dt [ft s], int beta dt [rad s]

    def update(self, x: FloatArray, ref: Reference, accel_ned: FloatArray | None) -> OuterOutput:
        out = self.ctrl.law(x, ref, self.integrals, accel_ned)
        self.integrals = self.integrals + self.dt_s * out.integrand
        return out
