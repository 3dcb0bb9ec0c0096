"""f18_sil.core.metrics computes its (n, 3) expressions a column at a time (f18_sil.core.metrics.columns): the
metrics, bit for bit (signed zeros and NaN included), those of the whole-array numpy expressions they replace,
which are kept here as the reference, on runs of several presets (sensors: the navigation error; surface limits:
the saturated fraction; engines: the time at the limits) and on series with NaN, inf and signed zeros."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from f18_sil.core import scenario as sc
from f18_sil.core.closed_loop import simulate
from f18_sil.core.metrics import (compute_metrics, deflection_range_deg, saturated_fraction, thrust_limits,
                                  time_at_limits_s)

FloatArray = np.ndarray


def reference_range_deg(delta_rad: FloatArray, trim_rad: tuple = (0.0, 0.0, 0.0)) -> list[list[float]]:
    d = np.degrees(np.asarray(delta_rad) + np.asarray(trim_rad))
    return [[float(d[:, i].min()), float(d[:, i].max())] for i in range(3)]


def reference_metrics(t_s: FloatArray, X1_ft: FloatArray, X1r_ft: FloatArray, thrust_lbf: FloatArray,
                    delta_rad: FloatArray, beta_rad: FloatArray, diverged: bool,
                    command_bounds: tuple | None = None,
                    thrust_limits_lbf: tuple[FloatArray, FloatArray] | None = None,
                    surfaces: tuple | None = None, position_error_ft: FloatArray | None = None) -> dict[str, Any]:
    """f18_sil.core.metrics.compute_metrics as it was written with whole-array numpy expressions."""
    n = len(t_s)
    if n == 0:
        raise ValueError("no samples")
    err = np.abs(np.asarray(X1_ft) - np.asarray(X1r_ft))
    d_deg = np.degrees(np.asarray(delta_rad))
    duration = float(t_s[-1] - t_s[0])
    tv = np.sum(np.abs(np.diff(d_deg, axis=0)), axis=0) if n > 1 else np.zeros(3)

    def lst(a: FloatArray) -> list[float]:
        return [float(v) for v in a]

    fte = nav = None
    if position_error_ft is not None:
        nav = np.asarray(position_error_ft, dtype=float)
        fte = np.abs(np.asarray(X1_ft) + nav - np.asarray(X1r_ft))

    return {
        "max_abs_error_ft": lst(err.max(axis=0)),
        "final_abs_error_ft": lst(err[-1]),
        "rms_error_ft": lst(np.sqrt(np.mean(err ** 2, axis=0))),
        "max_thrust_lbf": float(np.max(thrust_lbf)),
        "max_abs_deflection_deg": lst(np.abs(d_deg).max(axis=0)),
        "final_abs_deflection_deg": lst(np.abs(d_deg[-1])),
        "chatter_deg_per_s": lst(tv / duration) if duration > 0 else [0.0, 0.0, 0.0],
        "max_abs_beta_deg": float(np.degrees(np.max(np.abs(beta_rad)))),
        "saturated_fraction": None if command_bounds is None else saturated_fraction(delta_rad, command_bounds),
        "thrust_limit_s": None if thrust_limits_lbf is None else list(time_at_limits_s(
            np.asarray(t_s), np.asarray(thrust_lbf), *thrust_limits_lbf)),
        "deflection_range_abs_deg": None if surfaces is None else reference_range_deg(delta_rad, surfaces[0]),
        "surface_limits_abs_deg": None if surfaces is None else surfaces[1],
        "max_abs_tracking_error_ft": None if fte is None else lst(fte.max(axis=0)),
        "final_abs_tracking_error_ft": None if fte is None else lst(fte[-1]),
        "max_abs_nav_error_ft": None if nav is None else lst(np.abs(nav).max(axis=0)),
        "t_final_s": float(t_s[-1]),
        "diverged": bool(diverged),
    }



def same(a: Any, b: Any) -> bool:
    """Equal to the bit: repr of every float (NaN == NaN, -0.0 != 0.0)."""
    return json.dumps(a, default=repr, allow_nan=True) == json.dumps(b, default=repr, allow_nan=True) and \
        repr(a) == repr(b)


def arguments(res: Any) -> tuple:
    x = res.x
    return (res.t_s, x[:, 0:3], res.X1r_ft, x[:, 12], res.delta_rad, x[:, 8], res.diverged, res.command_bounds,
            thrust_limits(x, res.engine), res.surfaces, res.position_error_ft)


@pytest.mark.parametrize("case", [("paper-fc1-turn", ["duration_s=20"]),
                                  ("realistic-fc2-helix", ["duration_s=10"]),
                                  ("paper-fc1-helix", ["duration_s=10", "actuators.limits=true"]),
                                  ("paper-fc2-turn", ["duration_s=10", "engine.model=f404"])],
                         ids=lambda c: c[0])
def test_a_runs_metrics_equal_the_whole_array_expressions(case: tuple) -> None:
    res = simulate(sc.load(case[0], case[1]).config, "multirate")
    args = arguments(res)
    got, want = compute_metrics(*args), reference_metrics(*args)
    assert same(got, want)
    assert same(deflection_range_deg(res.delta_rad), reference_range_deg(res.delta_rad))


def test_nan_inf_and_signed_zeros_come_out_as_before() -> None:
    rng = np.random.default_rng(4)
    n = 500
    t = np.arange(n) * 0.01
    X1, X1r, delta = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 0.1
    nav = rng.normal(size=(n, 3))
    X1r[:, 1] = X1[:, 1]  # exact zeros of the error in a column
    delta[:, 0] = -0.0  # a column of negative zeros: its min and max keep their sign
    delta[:, 1] = 0.0  # a column of zeros of both signs: which one a min or max returns depends on the order
    delta[1::3, 1] = -0.0
    delta[7, 2] = np.nan
    X1[100, 0] = np.inf
    nav[3, 2] = np.nan
    beta = rng.normal(size=n) * 0.01
    thrust = 1e4 + rng.normal(size=n)
    for args in [(t, X1, X1r, thrust, delta, beta, False, None, None, ((0.0, -0.0, -0.05), None), nav),
                 (t[:1], X1[:1], X1r[:1], thrust[:1], delta[:1], beta[:1], True, None, None, None, None),
                 (t, X1, X1r, thrust, -delta, beta, False, None, None, ((-0.0, 0.0, 0.0), [[-25, 25]] * 3), None)]:
        assert same(compute_metrics(*args), reference_metrics(*args))
        d = args[4]
        for trim in ((0.0, 0.0, 0.0), (-0.0, -0.0, -0.0), (0.01, -0.0, 0.0)):
            assert same(deflection_range_deg(d, trim), reference_range_deg(d, trim))
