"""Error metrics as the paper reports them, plus what it omits (RMS error, max |beta|, chattering).

Inputs are time histories (as from RunResult or a bag): t [s], position X1 and reference X1r [ft], thrust [lbf],
deflections [rad] (order a, r, e), beta [rad]. Chattering is the total variation of each deflection per second of
simulated time [deg/s] computed on the samples given (the plant rate in multirate runs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from f18_sim.core.engine import thrust_limits_series, time_at_limits_s

FloatArray = NDArray[np.float64]

METRIC_KEYS = ("max_abs_error_ft", "final_abs_error_ft", "rms_error_ft", "max_thrust_lbf", "max_abs_deflection_deg",
               "final_abs_deflection_deg", "chatter_deg_per_s", "max_abs_beta_deg", "saturated_fraction",
               "thrust_limit_s", "deflection_range_abs_deg", "surface_limits_abs_deg", "max_abs_tracking_error_ft",
               "final_abs_tracking_error_ft", "max_abs_nav_error_ft", "t_final_s", "diverged")

#: The seed paper's reported numbers (section "Simulation results"); None where it reports nothing.
PAPER_RESULTS: dict[str, dict[str, Any]] = {
    "paper-fc1-turn": {"max_abs_error_ft": [4.6127, 4.7879, 1.8943],
                       "final_abs_error_ft": [0.2316e-3, 0.6025e-3, 0.4294e-3], "max_thrust_lbf": 19206.0,
                       "max_abs_deflection_deg": [3.8127, 1.9190, 6.2162],
                       "final_abs_deflection_deg": [0.0009, 0.0003, 0.0097]},
    "paper-fc1-helix": {"max_abs_error_ft": [7.1885, 6.7945, 1.6778],
                        "final_abs_error_ft": [5.1728, 3.5841, 0.0004], "max_thrust_lbf": 23763.0,
                        "max_abs_deflection_deg": [2.5974, 1.3176, 7.0267],
                        "final_abs_deflection_deg": [0.5081, 0.2265, 6.1839]},
    "paper-fc2-turn": {"max_abs_error_ft": [6.9875, 7.2683, 2.5222],
                       "final_abs_error_ft": [0.2068e-3, 0.1960e-3, 0.5157e-3], "max_thrust_lbf": 16847.0,
                       "max_abs_deflection_deg": [2.9820, 0.7925, 5.1556],
                       "final_abs_deflection_deg": [0.0189, 0.0020, 0.8759]},
    "paper-fc2-helix": {"max_abs_error_ft": [11.3897, 10.9421, 2.2733],
                        "final_abs_error_ft": [8.0318, 6.4432, 0.0006], "max_thrust_lbf": 20432.0,
                        "max_abs_deflection_deg": [2.1193, 0.5700, 6.1582],
                        "final_abs_deflection_deg": [0.4879, 0.0947, 5.7843]},
}


def saturated_fraction(delta_rad: FloatArray, bounds: tuple) -> list[float]:
    """Per surface (a, r, e): the fraction of inner updates at which the command sat on a position limit or moved by
    the full rate limit. ``bounds`` = (lo, hi, max_step, n_inner) as the run applied them (perturbations [rad],
    [rad per inner period], plant steps per inner period); the series is sampled every n_inner plant steps."""
    lo, hi, step, n_inner = bounds
    d = np.asarray(delta_rad, dtype=float)[::int(n_inner)]
    if d.shape[0] == 0:
        return [0.0, 0.0, 0.0]
    at_pos = (np.abs(d - np.asarray(lo)) <= 1e-12) | (np.abs(d - np.asarray(hi)) <= 1e-12)
    moved = np.abs(np.diff(d, axis=0)) >= np.asarray(step, dtype=float) * (1.0 - 1e-9)
    at_rate = np.vstack([np.zeros((1, 3), dtype=bool), moved])
    return [float(v) for v in np.mean(at_pos | at_rate, axis=0)]


def thrust_limits(x: FloatArray, engine: tuple | None) -> tuple[FloatArray, FloatArray] | None:
    """(idle, maximum) thrust [lbf] along the states ``x`` (n, 13) with the engine constants ``engine`` (None or
    engine[0] = 0: the paper's free thrust, no limits)."""
    if engine is None or engine[0] == 0.0:
        return None
    return thrust_limits_series(-x[:, 2], x[:, 3], engine)


def columns(fill: Any, n: int) -> FloatArray:
    """An (n, 3) C-ordered float64 array whose column i ``fill(i, out)`` writes into ``out``, the column's view:
    the values numpy's whole-array expression gives, element for element, without its inner loop of 3 elements
    per row, which dominates the time of an expression on (n, 3) arrays and strided views of them."""
    out = np.empty((n, 3))
    for i in range(3):
        fill(i, out[:, i])
    return out


def column_max(cols: Any) -> list[float]:
    """The max of each of three columns (``a.T`` of an (n, 3) array ``a``, say): of values without a sign
    (magnitudes), where the order of the comparisons cannot matter, so a column at a time gives what a reduction
    over axis 0 does."""
    return [float(c.max()) for c in cols]


#: np.degrees(x) is x * (180 / pi), to the bit
RAD_TO_DEG = 180.0 / math.pi


def series_reductions(X1, X1r, delta, out) -> None:  # type: ignore[no-untyped-def]
    """The reductions of :func:`compute_metrics` over the rows of a run, in one pass, each as numpy forms it on
    (n, 3) C-ordered arrays. Into the rows of ``out`` (4, 3), per column: of E = |X1 - X1r| its max and the sum of
    E^2; of the deflections in degrees, d = delta * (180 / pi), max |d| and the sum of |d(k+1) - d(k)|. A sum adds
    one row after the other, as np.sum(axis=0) does on an (n, 3) C-ordered array (a column of its own would be
    summed pairwise: other bits); a max of magnitudes is nan when one of them is (np.max), and their order cannot
    matter otherwise. ``n`` >= 1; with one row the total variation is 0."""
    n = X1.shape[0]
    for i in range(3):
        e = abs(X1[0, i] - X1r[0, i])
        e_max, e_sq = e, e * e
        d_prev = delta[0, i] * RAD_TO_DEG
        d_max = abs(d_prev)
        tv = 0.0  # + the first |d(1) - d(0)| is that term itself (a magnitude is never -0)
        for k in range(1, n):
            e = abs(X1[k, i] - X1r[k, i])
            if e > e_max or e != e:
                e_max = e
            e_sq += e * e
            d = delta[k, i] * RAD_TO_DEG
            if abs(d) > d_max or d != d:
                d_max = abs(d)
            tv += abs(d - d_prev)
            d_prev = d
        out[0, i], out[1, i], out[2, i], out[3, i] = e_max, e_sq, d_max, tv


def compute_metrics(t_s: FloatArray, X1_ft: FloatArray, X1r_ft: FloatArray, thrust_lbf: FloatArray,
                    delta_rad: FloatArray, beta_rad: FloatArray, diverged: bool,
                    command_bounds: tuple | None = None,
                    thrust_limits_lbf: tuple[FloatArray, FloatArray] | None = None,
                    surfaces: tuple | None = None, position_error_ft: FloatArray | None = None) -> dict[str, Any]:
    """The metrics.json dictionary (keys :data:`METRIC_KEYS`; 3-lists in the order x, y, z or a, r, e).
    The position errors are the true position's (the total system error of navigation practice);
    ``position_error_ft`` (n, 3), the navigation solution's error with sensors (f18_sim.core.sensors), adds the
    tracking error the controller sees, |X1 + position error - X1r| (the flight technical error), and the
    navigation error itself; None: the controller sees the truth, and these are None.
    ``command_bounds``: the surface limits the run applied (see :func:`saturated_fraction`); None: no limits.
    ``thrust_limits_lbf``: the engines' (idle, maximum) thrust along the run (:func:`thrust_limits`); None: none.
    ``surfaces``: (trim deflections [rad], absolute limits [[lo, hi] deg] or None), for the absolute ranges; None:
    the ranges are not reported."""
    n = len(t_s)
    if n == 0:
        raise ValueError("no samples")
    from f18_sil.core.native import fast

    X1, X1r, delta = (np.ascontiguousarray(a, dtype=np.float64) for a in (X1_ft, X1r_ft, delta_rad))
    red = np.empty((4, 3))
    fast(series_reductions)(X1, X1r, delta, red)
    err_max, err_sq, d_max, tv = red
    duration = float(t_s[-1] - t_s[0])

    def lst(a: FloatArray) -> list[float]:
        return [float(v) for v in a]

    fte = nav = None
    if position_error_ft is not None:
        nav = np.asarray(position_error_ft, dtype=float)
        fte = columns(lambda i, out: np.absolute(np.subtract(np.add(X1[:, i], nav[:, i], out=out), X1r[:, i],
                                                             out=out), out=out), n)

    return {
        "max_abs_error_ft": lst(err_max),
        "final_abs_error_ft": lst(np.abs(X1[-1] - X1r[-1])),
        "rms_error_ft": lst(np.sqrt(err_sq / n)),  # np.mean: the sum over n
        "max_thrust_lbf": float(np.max(thrust_lbf)),
        "max_abs_deflection_deg": lst(d_max),
        "final_abs_deflection_deg": lst(np.abs(np.degrees(delta[-1]))),
        "chatter_deg_per_s": lst(tv / duration) if duration > 0 else [0.0, 0.0, 0.0],
        "max_abs_beta_deg": float(np.degrees(np.max(np.abs(beta_rad)))),
        "saturated_fraction": None if command_bounds is None else saturated_fraction(delta_rad, command_bounds),
        "thrust_limit_s": None if thrust_limits_lbf is None else list(time_at_limits_s(
            np.asarray(t_s), np.asarray(thrust_lbf), *thrust_limits_lbf)),
        "deflection_range_abs_deg": None if surfaces is None else deflection_range_deg(delta_rad, surfaces[0]),
        "surface_limits_abs_deg": None if surfaces is None else surfaces[1],
        "max_abs_tracking_error_ft": None if fte is None else column_max(fte.T),
        "final_abs_tracking_error_ft": None if fte is None else lst(fte[-1]),
        "max_abs_nav_error_ft": None if nav is None else column_max(np.abs(c) for c in nav.T),
        "t_final_s": float(t_s[-1]),
        "diverged": bool(diverged),
    }



#: The acceptance bounds of the paper study (docs/RESULTS.md): deflection ranges [deg] of the F/A-18 surfaces as
#: the study used them (a, r, e), max position error [ft], final error of a turn [ft].
ACCEPT_DEFLECTION_RANGE_DEG = {"delta_a": (-25.0, 25.0), "delta_r": (-30.0, 30.0), "delta_e": (-24.0, 10.5)}
ACCEPT_MAX_ERROR_FT = 10.0
ACCEPT_FINAL_TURN_ERROR_FT = 0.01


def deflection_range_deg(delta_rad: FloatArray, trim_rad: tuple = (0.0, 0.0, 0.0)) -> list[list[float]]:
    """[[min, max] per surface (a, r, e)] in degrees: of the perturbations, or with ``trim_rad`` the signed
    absolute deflections."""
    # of min(delta) and max(delta), not of every row: x -> degrees(x + trim) never decreases, so it maps the extremes
    # (nan included) onto the extremes, to the bit (tests/unit/test_metrics_columns.py)
    delta, trim = np.asarray(delta_rad), np.asarray(trim_rad)
    return [[float(np.degrees(delta[:, i].min() + trim[i])), float(np.degrees(delta[:, i].max() + trim[i]))]
            for i in range(3)]


#: The realistic presets' chatter bound [deg/s] (docs/REALISM.md, tests/unit/test_realistic.py): the total variation
#: of a deflection per second. Rejecting light turbulence with navigation sensors moves the realistic presets'
#: surfaces by a few deg/s at most; the chattering this excludes (the accelerometer in s1 passing the gusts on, or
#: an inner boundary layer that turns the sensor noise into a relay) runs far above it (docs/REALISM.md).
ACCEPT_MAX_CHATTER_DEG_S = 5.0


@dataclass(frozen=True)
class Acceptance:
    """When a run is accepted. ``paper``: the paper study's bounds (docs/RESULTS.md): bounded, the true position
    error within 10 ft, a turn's final error below 0.01 ft, the deflections within the study's ranges.
    ``realistic`` (a run in turbulence or with sensors, where a final error of 0.01 ft is below the gusts and the
    navigation error): bounded, the error as the aircraft navigates within 10 ft (the true one carries the GPS
    bias, which no controller sees), never on maximum thrust, chatter below 5 deg/s, the same deflection ranges."""

    kind: str  # "paper" or "realistic"
    is_turn: bool

    @property
    def text(self) -> str:
        """The rule in words (summary.json's ``acceptance``)."""
        ranges = ", ".join(f"{n} in [{lo:g}, {hi:g}] deg" for n, (lo, hi) in ACCEPT_DEFLECTION_RANGE_DEG.items())
        if self.kind == "paper":
            final = f", final error < {ACCEPT_FINAL_TURN_ERROR_FT:g} ft" if self.is_turn else ""
            return f"paper: completed, max true error <= {ACCEPT_MAX_ERROR_FT:g} ft{final}, {ranges}"
        return (f"realistic: completed, max error as navigated <= {ACCEPT_MAX_ERROR_FT:g} ft, 0 s at maximum "
                f"thrust, chatter < {ACCEPT_MAX_CHATTER_DEG_S:g} deg/s, {ranges}")


def navigated_error_ft(metrics: dict[str, Any]) -> list[float]:
    """The max position error the controller can act on, x, y, z [ft]: as the aircraft navigates with sensors
    (``max_abs_tracking_error_ft``), else the true one (they are the same)."""
    return metrics.get("max_abs_tracking_error_ft") or metrics["max_abs_error_ft"]


def acceptance_of(resolved: dict[str, Any]) -> Acceptance:
    """The rule for runs of the resolved scenario ``resolved``: ``realistic`` in turbulence or with sensors,
    else ``paper``."""
    noisy = resolved["turbulence"]["severity"] != "none" or resolved["sensors"]["model"] != "none"
    return Acceptance("realistic" if noisy else "paper", resolved["maneuver"]["type"] == "turn")


def accepted(metrics: dict[str, Any], delta_range_deg: list[list[float]], rule: Acceptance) -> tuple[bool, str]:
    """Whether a run's ``metrics`` and deflection ranges meet ``rule``. Returns (accepted, why)."""
    m = metrics
    why = []
    if m["diverged"]:
        why.append("diverged")
    if rule.kind == "realistic":
        err = navigated_error_ft(m)
        if max(err) > ACCEPT_MAX_ERROR_FT:
            why.append(f"max error as navigated {max(err):.3g} ft > {ACCEPT_MAX_ERROR_FT:g}")
        if m["thrust_limit_s"] and m["thrust_limit_s"][1] > 0.0:
            why.append(f"{m['thrust_limit_s'][1]:.3g} s at maximum thrust")
        if max(m["chatter_deg_per_s"]) >= ACCEPT_MAX_CHATTER_DEG_S:
            why.append(f"chatter {max(m['chatter_deg_per_s']):.3g} deg/s >= {ACCEPT_MAX_CHATTER_DEG_S:g}")
    else:
        if max(m["max_abs_error_ft"]) > ACCEPT_MAX_ERROR_FT:
            why.append(f"max error {max(m['max_abs_error_ft']):.3g} ft > {ACCEPT_MAX_ERROR_FT:g}")
        if rule.is_turn and max(m["final_abs_error_ft"]) >= ACCEPT_FINAL_TURN_ERROR_FT:
            why.append(f"final error {max(m['final_abs_error_ft']):.3g} ft >= {ACCEPT_FINAL_TURN_ERROR_FT:g}")
    for (name, (lo, hi)), (dmin, dmax) in zip(ACCEPT_DEFLECTION_RANGE_DEG.items(), delta_range_deg):
        if dmin < lo or dmax > hi:
            why.append(f"{name} range [{dmin:.3g}, {dmax:.3g}] beyond [{lo}, {hi}] deg")
    return (not why), "; ".join(why) or "meets all bounds"


def metrics_of_run(result: Any) -> dict[str, Any]:
    """Metrics of a :class:`f18_sil.core.closed_loop.RunResult`."""
    x = result.x
    return compute_metrics(result.t_s, x[:, 0:3], result.X1r_ft, x[:, 12], result.delta_rad, x[:, 8],
                           result.diverged, result.command_bounds, thrust_limits(x, result.engine), result.surfaces,
                           result.position_error_ft)


def engine_verdict(metrics: dict[str, Any]) -> str:
    """What the time at the thrust limits says of the maneuver ("" without an engine, or when it never sat on
    its maximum)."""
    lim = metrics.get("thrust_limit_s")
    if not lim or lim[1] <= 0.0:
        return ""
    return (f"the engines were at their maximum thrust for {lim[1]:.2f} s of {metrics['t_final_s']:.2f} s: the "
            "maneuver asks for more thrust than they give at this altitude and Mach number")


def _fmt3(v: list | None) -> str:
    if v is None:
        return "-"
    if v and isinstance(v[0], list):  # ranges: [lo, hi] per surface
        return "; ".join(f"[{lo:.3g}, {hi:.3g}]" for lo, hi in v)
    return ", ".join(_num(x) for x in v)


def _num(x: float) -> str:
    if not math.isfinite(x):
        return str(x)
    a = abs(x)
    return f"{x:.4g}" if (a >= 1e-3 or a == 0.0) else f"{x:.3e}"


ROWS = (("max |E_r| (x, y, z) [ft]", "max_abs_error_ft"), ("final |E_r| (x, y, z) [ft]", "final_abs_error_ft"),
        ("RMS |E_r| (x, y, z) [ft]", "rms_error_ft"), ("max T_x [lbf]", "max_thrust_lbf"),
        ("max |delta| (a, r, e) [deg]", "max_abs_deflection_deg"),
        ("final |delta| (a, r, e) [deg]", "final_abs_deflection_deg"),
        ("deflection range, absolute (a; r; e) [deg]", "deflection_range_abs_deg"),
        ("surface limits, absolute (a; r; e) [deg]", "surface_limits_abs_deg"),
        ("chatter (a, r, e) [deg/s]", "chatter_deg_per_s"), ("max |beta| [deg]", "max_abs_beta_deg"),
        ("saturated fraction (a, r, e)", "saturated_fraction"),
        ("time at idle, max thrust [s]", "thrust_limit_s"),
        ("max |E_r| as navigated (x, y, z) [ft]", "max_abs_tracking_error_ft"),
        ("final |E_r| as navigated (x, y, z) [ft]", "final_abs_tracking_error_ft"),
        ("max |navigation error| (x, y, z) [ft]", "max_abs_nav_error_ft"),
        ("t_final [s]", "t_final_s"), ("diverged", "diverged"))


def metrics_table(columns: dict[str, dict[str, Any] | None], markdown: bool = False) -> str:
    """A table with one row per metric and one column per run (e.g. {"paper": ..., "ours": ...}); a metric no
    column has (None everywhere: the navigation errors of a run without sensors) has no row."""
    header = ["metric"] + list(columns)
    rows = []
    for label, key in ROWS:
        if all(col is None or col.get(key) is None for col in columns.values()):
            continue
        row = [label]
        for col in columns.values():
            v = None if col is None else col.get(key)
            if v is None:
                row.append("-")
            elif isinstance(v, bool):
                row.append("yes" if v else "no")
            elif isinstance(v, list):
                row.append(_fmt3(v))
            else:
                row.append(_num(float(v)))
        rows.append(row)
    if markdown:
        esc = [[c.replace("|", "\\|") for c in r] for r in rows]  # |E_r| in a label must not split the cell
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in esc]
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([fmt.format(*header), fmt.format(*["-" * w for w in widths])] + [fmt.format(*r) for r in rows])
