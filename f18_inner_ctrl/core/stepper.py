"""The inner law as a discrete process at its period T_i, with the 50 Hz -> 500 Hz rate transition.

``filter`` (paper): omega_v is held between outer samples and differentiated by Eq. (43), discretised exactly.
``foh`` (ERRATA E14): omega_v is ramped from the previous outer sample to the latest over one outer period and the
ramp's slope is fed forward as omega_v_dot; it costs one outer period of delay.
xi and eta are updated by forward Euler over T_i."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from f18_inner_ctrl.core.inner import DerivativeFilter, InnerController, InnerOutput

FloatArray = NDArray[np.float64]


class InnerStepper:
    def __init__(self, controller: InnerController, dt_inner_s: float, dt_outer_s: float) -> None:
        self.ctrl = controller
        self.dt_s = dt_inner_s
        self.dt_outer_s = dt_outer_s
        self.foh = controller.gains.omega_v_dot_source == "foh"
        self.filter = DerivativeFilter(controller.gains.tau_s, dt_inner_s)
        self.xi = np.zeros(3)
        self.eta = np.zeros(3)
        self.z_filter = np.zeros(3)
        self.omega_v = np.zeros(3)
        self.omega_v_prev = np.zeros(3)
        self.slope = np.zeros(3)
        self.t_outer_s = 0.0
        self._have_outer = False

    def on_outer(self, omega_v: FloatArray, t_s: float) -> None:
        """A new outer sample omega_v(t_s)."""
        self.omega_v_prev = self.omega_v.copy() if self._have_outer else np.array(omega_v, dtype=float)
        self.omega_v = np.array(omega_v, dtype=float)
        self.slope = (self.omega_v - self.omega_v_prev) / self.dt_outer_s
        self.t_outer_s = t_s
        self._have_outer = True

    def update(self, x: FloatArray, t_s: float) -> InnerOutput:
        if self.foh:
            w_cmd = self.omega_v_prev + self.slope * (t_s - self.t_outer_s)
            w_dot = self.slope
        else:
            w_cmd = self.omega_v
            w_dot = self.filter.output(self.omega_v, self.z_filter)  # Eq. (43)
            self.z_filter = self.filter.next_state(self.omega_v, self.z_filter)
        out = self.ctrl.law(x, w_cmd, w_dot, self.xi, self.eta)
        self.xi = self.xi + self.dt_s * out.xi_dot
        self.eta = self.eta + self.dt_s * out.eta_dot
        return out
