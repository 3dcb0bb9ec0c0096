"""The plant as a discrete process: RK4 over one plant period with held inputs; the state at step k is x(k dt)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from f18_sim.core.eom import ICHI, IGAMMA, IV, Plant, PlantOptions, velocity_jacobian_times
from f18_sim.core.integrate import rk4_step

FloatArray = NDArray[np.float64]
ACCEL_SOURCES = ("design", "measured", "measured_no_surface")


class PlantStepper:
    def __init__(self, plant: Plant, dt_s: float, accel_source: str = "measured_no_surface") -> None:
        if accel_source not in ACCEL_SOURCES:
            raise ValueError(f"accel_source = {accel_source!r}; allowed: {ACCEL_SOURCES}")
        self.plant = plant
        self.dt_s = dt_s
        self.accel_source = accel_source
        # the accelerometer of "measured_no_surface": the true airframe without the control-surface forces
        self._plant_no_surface = Plant(plant.params, PlantOptions(surface_forces=False, extra_surface_forces=False))
        self.k = 0
        self.x = plant.trim_state()

    def advance(self, delta_rad: FloatArray, thrust_rate_lbf_s: float) -> FloatArray:
        """x(k+1) from x(k) with the inputs held over [k dt, (k+1) dt]."""
        f = self.plant.derivative_list
        da, dr, de = float(delta_rad[0]), float(delta_rad[1]), float(delta_rad[2])
        td = thrust_rate_lbf_s
        self.x = rk4_step(lambda _t, s: np.array(f(s, da, dr, de, td)), self.k * self.dt_s, self.x, self.dt_s)
        self.k += 1
        return self.x

    def measured_accel(self, delta_rad: FloatArray) -> FloatArray | None:
        """X1'' [ft/s^2] at the current state for the outer loop's s1 (ERRATA E12), or None (design model's own)."""
        return self.accel_at(self.x, delta_rad)

    def accel_at(self, x: FloatArray, delta_rad: FloatArray) -> FloatArray | None:
        if self.accel_source == "design":
            return None
        plant = self.plant if self.accel_source == "measured" else self._plant_no_surface
        d = plant.derivative_list(x, float(delta_rad[0]), float(delta_rad[1]), float(delta_rad[2]), 0.0)
        return velocity_jacobian_times(x, d[IV], d[ICHI], d[IGAMMA])
