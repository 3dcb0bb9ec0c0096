"""The plant as a discrete process: RK4 over one plant period with held inputs; the state at step k is x(k dt).

The step, the accelerometer and the plant node's block of steps are plain functions of arrays and tuples, written
once: the readable engine runs them in Python, the compiled engine compiles these same functions
(:mod:`f18_sil.core.compiled`). :class:`PlantStepper` holds the state and calls them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from f18_sim.core.envelope import command_violation, state_violation
from f18_sim.core.eom import (ICHI, IGAMMA, IV, IZ, N_STATES, Plant, PlantOptions, gust_rhs, plant_coefficients,
                              turbulence_of, velocity_jacobian_times)
from f18_sim.core.turbulence import gust_at, unit_gusts

FloatArray = NDArray[np.float64]
ACCEL_SOURCES = ("design", "measured", "measured_no_surface", "observer")
#: columns of a state row (the bag's ``state`` block): t_s, k, the 13 states, the accelerometer's X1'' (or nan)
N_ROW_COLUMNS = 2 + N_STATES + 3


def rk4_plant(x, da: float, dr: float, de: float, thrust_rate: float, gust, c: tuple, dt: float, out) -> None:  # type: ignore[no-untyped-def]
    """x(k + 1) into ``out``: one classical Runge-Kutta step of Eqs. (1)-(5) with the inputs and the gust
    (u_g, v_g, w_g) held. ``out`` (not ``x`` itself) holds the stages' states first: no allocation per step."""
    n = x.shape[0]
    s = out
    ug, vg, wg = gust[0], gust[1], gust[2]
    k1 = gust_rhs(x, da, dr, de, thrust_rate, ug, vg, wg, c)
    for i1 in range(n):  # (compiled, this function is inlined: a name of its own for each loop)
        s[i1] = x[i1] + (0.5 * dt) * k1[i1]
    k2 = gust_rhs(s, da, dr, de, thrust_rate, ug, vg, wg, c)
    for i2 in range(n):
        s[i2] = x[i2] + (0.5 * dt) * k2[i2]
    k3 = gust_rhs(s, da, dr, de, thrust_rate, ug, vg, wg, c)
    for i3 in range(n):
        s[i3] = x[i3] + dt * k3[i3]
    k4 = gust_rhs(s, da, dr, de, thrust_rate, ug, vg, wg, c)
    for i4 in range(n):
        out[i4] = x[i4] + (dt / 6.0) * (k1[i4] + 2.0 * k2[i4] + 2.0 * k3[i4] + k4[i4])


def accel_ned(x, delta, gust, c: tuple, out) -> None:  # type: ignore[no-untyped-def]
    """The inertial acceleration X1'' = J1(X2) X2' [ft/s^2] at the deflections ``delta`` in the gust ``gust`` (T' =
    0) into ``out``: what the outer loop's s1 uses (ERRATA E12), on the airframe of the coefficient tuple ``c``."""
    d = gust_rhs(x, delta[0], delta[1], delta[2], 0.0, gust[0], gust[1], gust[2], c)
    a = velocity_jacobian_times(x, d[IV], d[ICHI], d[IGAMMA])
    for i in range(3):
        out[i] = a[i]


def state_row(x, k: int, dt: float, delta, gust, c_accel: tuple, use_accel: bool, env: tuple,  # type: ignore[no-untyped-def]
              inject_nan_k: int, row) -> int:
    """x(k) into a state row (t_s, k, x, the accelerometer's X1'' at the deflections ``delta`` in the gust
    ``gust``, or nan), with the fault injection (q = nan at step ``inject_nan_k``, -1: never; the one place it is
    done) and the state check. Returns the code of :func:`state_violation` (0: inside; only then is the
    accelerometer filled in)."""
    row[0] = k * dt
    row[1] = k
    for i in range(N_STATES):
        row[2 + i] = x[i]
    if k == inject_nan_k:
        row[2 + 10] = math.nan
    code = state_violation(row[2:2 + N_STATES], env)
    if code == 0 and use_accel:
        a = np.empty(3)
        accel_ned(row[2:2 + N_STATES], delta, gust, c_accel, a)
        row[15], row[16], row[17] = a[0], a[1], a[2]
    else:
        row[15] = row[16] = row[17] = math.nan
    return code


def plant_rows(x, delta, thrust_rate: float, c: tuple, dt: float, c_accel: tuple, use_accel: bool, env: tuple,  # type: ignore[no-untyped-def]
               k: int, n: int, inject_nan_k: int, rows, r0: int, gusts) -> int:
    """Up to ``n`` plant steps from x(k) = ``x`` with the same commands, each into a state row (:func:`state_row`)
    of ``rows`` from ``rows[r0]`` on; ``x`` becomes the state reached. ``gusts`` is the run's unit gust series
    (:func:`~f18_sim.core.turbulence.gust_at`: one row of zeros without turbulence); each step holds the gust of
    its start, each row's accelerometer sees the gust of its own step.

    Each step checks x(k) and the commands first (:func:`state_violation`, :func:`command_violation`), then the new
    state. Returns 64 j + 16 s + c: j steps done; s = 0 when all n were done, 1 when the step after them was not
    taken (x(k + j) outside: c the code of :func:`state_violation`; a command outside: c = 8 + the code of
    :func:`command_violation`), 2 when it was taken and x(k + j + 1), in its row and in ``x``, is outside (c its
    code)."""
    xn = np.empty(N_STATES)
    gust = np.zeros(3)
    ct = turbulence_of(c)
    for j in range(n):
        code = state_violation(x, env)
        if code == 0:
            code = command_violation(delta, thrust_rate, env)
            if code:
                code += 8  # a command check
        if code:
            return 64 * j + 16 + code
        if ct[0] != 0.0:
            gust_at(-x[IZ], k + j, gusts, ct, gust)
        rk4_plant(x, delta[0], delta[1], delta[2], thrust_rate, gust, c, dt, xn)
        row = rows[r0 + j]
        if ct[0] != 0.0:
            gust_at(-xn[IZ], k + j + 1, gusts, ct, gust)
        code = state_row(xn, k + j + 1, dt, delta, gust, c_accel, use_accel, env, inject_nan_k, row)
        for i in range(N_STATES):
            x[i] = row[2 + i]
        if code:
            return 64 * j + 32 + code
    return 64 * n


def accel_coefficients(plant: Plant, accel_source: str) -> tuple:
    """The airframe the accelerometer of ``accel_source`` sees: the true one (``measured``, and the ``observer``'s
    accelerometers and INS), or the true one without the control-surface forces (``measured_no_surface``; ``design``
    uses the design model's own X1'')."""
    if accel_source in ("measured", "observer"):
        return plant.coefficients
    return plant_coefficients(plant.params, replace(plant.options, surface_forces=False, extra_surface_forces=False))


class PlantStepper:
    """The plant's state and step counter; ``jit`` compiles the step functions (identity: the readable engine).
    ``gusts``: the run's unit gust series (:func:`gust_series`; None: still air); ``x0``: the state at step 0
    (None: the trim)."""

    def __init__(self, plant: Plant, dt_s: float, accel_source: str = "measured_no_surface",
                 jit: Callable = lambda f: f, gusts: FloatArray | None = None,  # type: ignore[type-arg]
                 x0: FloatArray | None = None) -> None:
        if accel_source not in ACCEL_SOURCES:
            raise ValueError(f"accel_source = {accel_source!r}; allowed: {ACCEL_SOURCES}")
        self.plant = plant
        self.dt_s = dt_s
        self.accel_source = accel_source
        self.c_accel = accel_coefficients(plant, accel_source)
        self._rk4, self._accel, self._rows = jit(rk4_plant), jit(accel_ned), jit(plant_rows)
        self._state_row = jit(state_row)
        self._gust_at = jit(gust_at)
        self.gusts = np.zeros((1, 3)) if gusts is None else np.ascontiguousarray(gusts, dtype=float)
        self.k = 0
        self.x = plant.trim_state() if x0 is None else np.array(x0, dtype=float)

    def gust(self, k: int, x: FloatArray) -> FloatArray:
        """The gust (u_g, v_g, w_g) [ft/s] at step ``k`` and state ``x``."""
        g = np.empty(3)
        self._gust_at(float(-x[IZ]), k, self.gusts, turbulence_of(self.plant.coefficients), g)
        return g

    def advance(self, delta_rad: FloatArray, thrust_rate_lbf_s: float) -> FloatArray:
        """x(k+1) from x(k) with the inputs held over [k dt, (k+1) dt]."""
        out = np.empty(N_STATES)
        self._rk4(self.x, float(delta_rad[0]), float(delta_rad[1]), float(delta_rad[2]), float(thrust_rate_lbf_s),
                  self.gust(self.k, self.x), self.plant.coefficients, self.dt_s, out)
        self.x = out
        self.k += 1
        return self.x

    def accel_at(self, x: FloatArray, delta_rad: FloatArray) -> FloatArray | None:
        """X1'' [ft/s^2] at ``x`` in still air for the outer loop's s1 (ERRATA E12), or None (the design model's
        own)."""
        if self.accel_source == "design":
            return None
        out = np.empty(3)
        self._accel(np.asarray(x, dtype=float), np.asarray(delta_rad, dtype=float), np.zeros(3), self.c_accel, out)
        return out

    def true_accel_ned(self, x: FloatArray, delta_rad: FloatArray, k: int) -> FloatArray:
        """X1'' [ft/s^2] of the true airframe at the state ``x`` of step ``k`` in that step's gust, with the
        deflections ``delta_rad`` (what an ideal accelerometer and INS give; the loops' own is :meth:`accel_at`)."""
        out = np.empty(3)
        x = np.asarray(x, dtype=float)
        self._accel(x, np.asarray(delta_rad, dtype=float), self.gust(k, x), self.plant.coefficients, out)
        return out

    def step_rows(self, delta_rad: FloatArray, thrust_rate_lbf_s: float, env: tuple, inject_nan_k: int,
                  rows: FloatArray, r0: int, n: int) -> tuple[int, int, int]:
        """Up to ``n`` steps with the same commands (:func:`plant_rows`), rows from ``rows[r0]`` on. Returns (steps
        done, status, check code): status 0 when all were done, 1 when the next step was refused (x or a command
        outside; code: 1-6 a state check, 9-11 a command check), 2 when the next step's new state is outside (its
        row written, not counted as done, the stepper at that state; code: the state check)."""
        x = self.x.copy()
        code = self._rows(x, np.asarray(delta_rad, dtype=float), float(thrust_rate_lbf_s), self.plant.coefficients,
                          self.dt_s, self.c_accel, self.accel_source != "design", env, self.k, n, inject_nan_k, rows,
                          r0, self.gusts)
        j, status, check = code // 64, (code // 16) % 4, code % 16
        if j or status == 2:
            self.x = x
            self.k += j + (status == 2)
        return j, status, check

    def first_row(self, env: tuple, inject_nan_k: int, row: FloatArray) -> int:
        """The state row of the current step (:func:`state_row`, at trim deflections); its state check's code."""
        return self._state_row(self.x, self.k, self.dt_s, np.zeros(3), self.gust(self.k, self.x), self.c_accel,
                               self.accel_source != "design", env, inject_nan_k, row)


def gust_series(options: PlantOptions, n_steps: int, dt_s: float, V0_ft_s: float) -> FloatArray:
    """The unit gust series of a run of ``n_steps`` plant steps (:func:`~f18_sim.core.turbulence.unit_gusts` at
    the trim speed, seeded by ``options.turbulence_seed``), or one row of zeros without turbulence."""
    if options.turbulence == "none":
        return np.zeros((1, 3))
    return unit_gusts(n_steps, dt_s, V0_ft_s, options.turbulence_seed)
