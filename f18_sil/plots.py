"""Figures in the layout of the paper's Figures 1-8: two pages per run, the second with the 3-D path. Every panel
that has a reference draws it dashed beside the response; altitude is up (h = -z) in every panel; the title names
the scenario and its setting, and a run that did not complete says so, and when, on both pages."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from f18_sim.core.eom import euler_angles  # noqa: E402


def setting_text(resolved: dict[str, Any] | None) -> str:
    """One line of what a run's setting is: the design model's error, the mode, and what of the truth plant and the
    command path is switched on (the paper presets: all off)."""
    if not resolved:
        return ""
    g = resolved.get
    act, eng, turb, sens = g("actuators") or {}, g("engine") or {}, g("turbulence") or {}, g("sensors") or {}
    unc, params, outer = g("uncertainty") or {}, g("params") or {}, g("outer") or {}
    parts = [f"design model {unc.get('factor', '?')}x", f"{g('mode', 'multirate')}",
             f"s1 accel {outer.get('accel_source', '?')}", f"atmosphere {params.get('atmosphere', 'constant')}",
             f"engine {eng.get('model', 'none')}",
             "surface limits " + ("on" if act.get("limits") else "off")
             + (f", lag {act['lag_s']:g} s" if act.get("lag_s") else ""),
             f"turbulence {turb.get('severity', 'none')}", f"sensors {sens.get('model', 'none')}"]
    return "; ".join(parts)


def _header(fig: Any, title: str, page: str, setting: str, end: tuple[str, str] | None, t_end: float) -> str:
    """The figure's title lines (also the PNG's Description): the run and page, its setting, how it ended."""
    lines = [f"{title}: {page}"]
    if setting:
        lines.append(setting)
    if end is not None and end[0] != "COMPLETED":
        lines.append(f"{end[0]} at t = {t_end:.3f} s: {end[1][:110]}")
    aborted = end is not None and end[0] != "COMPLETED"
    fig.suptitle("\n".join(lines), fontsize=10, color="firebrick" if aborted else "black")
    return "\n".join(lines)


def _mark_end(axes: Any, t_end: float, end: tuple[str, str] | None) -> None:
    if end is None or end[0] == "COMPLETED":
        return
    for a in axes:
        a.axvline(t_end, color="firebrick", lw=1.0, ls=":")


#: min-max buckets per line: two points a bucket, about two per pixel column of a panel (11 in at 90 dpi, two
#: panels a row), so that every peak of the full series is drawn (chatter included) and nothing a screen cannot show
BUCKETS = 500
#: the 3-D path is a curve, not a signal: every k-th point
PATH_POINTS = 2000
#: pitch and roll are computed from the state row by row (Python): every k-th row, at least 100 Hz of an 80 s run,
#: well above the airframe's and the loops' frequencies; then each is drawn as its envelope
ATTITUDE_POINTS = 8000
# fixed margins in place of tight_layout (which measured every label of both figures twice: most of their time);
# the top margin leaves room for the title's lines
_MARGINS = dict(left=0.09, right=0.985, bottom=0.06, hspace=0.18, wspace=0.2)


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) cut to at most about 2 ``buckets`` points: in each of ``buckets`` equal runs of samples its minimum
    and its maximum, in time order, and the last sample. Every extreme of ``y`` over a run is kept."""
    n = len(y)
    if n <= 2 * buckets + 1:
        return t, y
    run = n // buckets
    m = run * buckets
    blocks = y[:m].reshape(buckets, run)
    base = np.arange(buckets) * run
    lo, hi = base + np.argmin(blocks, axis=1), base + np.argmax(blocks, axis=1)
    idx = np.concatenate([np.minimum(lo, hi), np.maximum(lo, hi)])
    idx = np.unique(np.concatenate([idx, [n - 1]]))  # sorted, and the end
    return t[idx], y[idx]


def _plot(ax: Any, t: np.ndarray, y: np.ndarray, *args: Any, **kw: Any) -> Any:
    line, = ax.plot(*envelope(t, np.asarray(y)), *args, **kw)
    return line


def _top(title: str) -> float:
    """The top margin under a figure title of these lines."""
    return 1.0 - (0.025 + 0.02 * len(title.splitlines()))


class _Run:
    """What both pages draw, computed once from a run's series."""

    def __init__(self, series: dict[str, Any], out_dir: str | Path, title: str, scenario: dict[str, Any] | None,
                 end: tuple[str, str] | None) -> None:
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.title, self.end = title, end
        self.t = t = np.asarray(series["t_s"])
        self.t_end = float(t[-1]) if len(t) else 0.0
        self.x = x = np.asarray(series["x"])
        self.X1r = np.asarray(series["X1r_ft"])
        vcg = series.get("V_chi_gamma_r")
        self.vcg = None if vcg is None else np.asarray(vcg)
        self.d = np.degrees(np.asarray(series["delta_rad"]))
        self.err = x[:, 0:3] - self.X1r
        self.step = max(1, len(t) // PATH_POINTS)
        step_att = max(1, len(t) // ATTITUDE_POINTS)
        self.t_att = t[::step_att]
        self.th_ph = np.array([euler_angles(*r) for r in x[::step_att, 4:9].tolist()]).reshape(-1, 2)
        self.setting = setting_text(scenario)


def _states_page(r: _Run) -> Path:
    """Paper Figs. 1/3/5/7: position, speed, rates, angles, tracking error."""
    t, x, X1r, vcg, err, deg = r.t, r.x, r.X1r, r.vcg, r.err, np.degrees
    fig, ax = plt.subplots(3, 2, figsize=(11, 9.5), sharex=True)
    for i, (n, sign) in enumerate((("x", 1), ("y", 1), ("h = -z", -1))):
        line = _plot(ax[0, 0], t, sign * x[:, i], label=n)
        _plot(ax[0, 0], t, sign * X1r[:, i], "--", color=line.get_color(), lw=0.8)
    ax[0, 0].set_ylabel("position [ft] (dashed: reference)")
    line = _plot(ax[1, 0], t, x[:, 3], label="V")
    if vcg is not None:
        _plot(ax[1, 0], t, vcg[:, 0], "--", color=line.get_color(), lw=0.8, label="V_r")
    ax[1, 0].set_ylabel("V [ft/s]")
    for i, n in enumerate("pqr"):
        _plot(ax[2, 0], t, deg(x[:, 9 + i]), label=n)
    ax[2, 0].set_ylabel("rates [deg/s]")
    for i, n in ((4, "chi"), (5, "gamma")):
        line = _plot(ax[0, 1], t, deg(x[:, i]), label=n)
        if vcg is not None:
            _plot(ax[0, 1], t, deg(vcg[:, i - 3]), "--", color=line.get_color(), lw=0.8, label=f"{n}_r")
    ax[0, 1].set_ylabel("[deg]")
    _plot(ax[1, 1], t, deg(x[:, 6]), label="mu")
    _plot(ax[1, 1], t, deg(x[:, 7]), label="alpha")
    ax[1, 1].set_ylabel("[deg]")
    for i, n in enumerate(("E_rx", "E_ry", "E_rz")):
        _plot(ax[2, 1], t, err[:, i], label=n)
    ax[2, 1].set_ylabel("tracking error X1 - X1r [ft]")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8, loc="best")
    for a in ax[2]:
        a.set_xlabel("t [s]")
    _mark_end(ax.flat, r.t_end, r.end)
    head = _header(fig, r.title, "states and tracking error", r.setting, r.end, r.t_end)
    fig.subplots_adjust(top=_top(head), **_MARGINS)
    path = r.out / f"{r.title}_states.png"
    fig.savefig(path, dpi=90, metadata={"Title": r.title, "Description": head})
    plt.close(fig)
    return path


def _controls_page(r: _Run) -> Path:
    """Paper Figs. 2/4/6/8: thrust, sideslip, deflections, attitude, the 3-D path."""
    t, x, X1r, d, end, deg = r.t, r.x, r.X1r, r.d, r.end, np.degrees
    fig = plt.figure(figsize=(11, 9.5))
    a1 = fig.add_subplot(3, 2, 1)
    _plot(a1, t, x[:, 12], label="T_x")
    a1.set_ylabel("T_x [lbf]")
    a2 = fig.add_subplot(3, 2, 3)
    _plot(a2, t, deg(x[:, 8]), label="beta")
    a2.axhline(0.0, color="k", ls="--", lw=0.8, label="beta_r = 0")
    a2.set_ylabel("beta [deg]")
    a3 = fig.add_subplot(3, 2, 5)
    for i, n in enumerate(("delta_a", "delta_r", "delta_e")):
        _plot(a3, t, d[:, i], label=n)
    a3.set_ylabel("deflection from trim [deg]")
    a3.set_xlabel("t [s]")
    a4 = fig.add_subplot(3, 2, 2)
    _plot(a4, t, deg(x[:, 7]), label="alpha")
    a4.set_ylabel("alpha [deg]")
    a5 = fig.add_subplot(3, 2, 4)
    _plot(a5, r.t_att, deg(r.th_ph[:, 1]), label="phi")
    _plot(a5, r.t_att, deg(r.th_ph[:, 0]), label="theta")
    a5.set_ylabel("[deg]")
    a5.set_xlabel("t [s]")
    a6 = fig.add_subplot(3, 2, 6, projection="3d")
    xp, rp = np.vstack([x[::r.step, :3], x[-1:, :3]]), np.vstack([X1r[::r.step], X1r[-1:]])
    a6.plot(xp[:, 0], xp[:, 1], -xp[:, 2], label="aircraft")
    a6.plot(rp[:, 0], rp[:, 1], -rp[:, 2], "--", label="reference")
    if end is not None and end[0] != "COMPLETED" and len(x):
        a6.scatter([x[-1, 0]], [x[-1, 1]], [-x[-1, 2]], color="firebrick", marker="x", s=40, label=end[0])
    a6.set_xlabel("x (north) [ft]")
    a6.set_ylabel("y (east) [ft]")
    a6.set_zlabel("h = -z [ft]")
    for a in (a1, a2, a3, a4, a5):
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8, loc="best")
    a6.legend(fontsize=8)
    _mark_end((a1, a2, a3, a4, a5), r.t_end, end)
    head = _header(fig, r.title, "thrust, sideslip, deflections, attitude, 3-D path", r.setting, end, r.t_end)
    fig.subplots_adjust(top=_top(head), **_MARGINS)
    path = r.out / f"{r.title}_controls.png"
    fig.savefig(path, dpi=90, metadata={"Title": r.title, "Description": head})
    plt.close(fig)
    return path


class RunFigures:
    """A run's two pages: the second drawn at once in a forked copy of this process (:mod:`f18_sil.forked`; when
    this process has no other thread), the first by :meth:`finish` here; so a caller can start work of its own
    threads in between."""

    def __init__(self, series: dict[str, Any], out_dir: str | Path, title: str,
                 scenario: dict[str, Any] | None = None, end: tuple[str, str] | None = None,
                 parallel: bool = True) -> None:
        from f18_sil import forked

        self._run = r = _Run(series, out_dir, title, scenario, end)
        self._child = forked.Forked(lambda _: str(_controls_page(r))) if parallel and forked.can_fork() else None

    def finish(self) -> list[Path]:
        r = self._run
        try:
            states = _states_page(r)
            if self._child is None:
                return [states, _controls_page(r)]
            return [states, Path(self._child.result())]
        finally:
            self.abort()

    def abort(self) -> None:
        """Stop the second page's process if it still runs (the caller failed before :meth:`finish`)."""
        if self._child is not None:
            self._child.abort()


def plot_run(series: dict[str, Any], out_dir: str | Path, title: str,
             scenario: dict[str, Any] | None = None, end: tuple[str, str] | None = None,
             parallel: bool = True) -> list[Path]:
    """Write ``<title>_states.png`` (paper Figs. 1/3/5/7) and ``<title>_controls.png`` (Figs. 2/4/6/8).
    ``scenario``: the resolved scenario (its setting goes in the title); ``end``: (end state, reason), marked on
    every panel when it is not COMPLETED. Each line is its series' min-max :func:`envelope`. ``parallel``: the two
    pages on two cores (:class:`RunFigures`)."""
    return RunFigures(series, out_dir, title, scenario, end, parallel).finish()
