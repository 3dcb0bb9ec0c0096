"""Figures in the layout of the paper's Figures 1-8: two pages per run, the second with the 3-D path."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from f18_sim.core.eom import euler_angles  # noqa: E402


def plot_run(series: dict[str, Any], out_dir: str | Path, title: str, max_points: int = 8000) -> list[Path]:
    """Write ``<title>_states.png`` (paper Figs. 1/3/5/7) and ``<title>_controls.png`` (Figs. 2/4/6/8)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = np.asarray(series["t_s"])
    step = max(1, len(t) // max_points)
    t = t[::step]
    x = np.asarray(series["x"])[::step]
    X1r = np.asarray(series["X1r_ft"])[::step]
    d = np.degrees(np.asarray(series["delta_rad"])[::step])
    deg = np.degrees
    err = x[:, 0:3] - X1r
    th_ph = np.array([euler_angles(r[4], r[5], r[6], r[7], r[8]) for r in x])

    fig, ax = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    ax[0, 0].plot(t, x[:, 0], label="x")
    ax[0, 0].plot(t, x[:, 1], label="y")
    ax[0, 0].plot(t, x[:, 2], label="z")
    ax[0, 0].set_ylabel("position [ft]")
    ax[1, 0].plot(t, x[:, 3])
    ax[1, 0].set_ylabel("V [ft/s]")
    for i, n in enumerate("pqr"):
        ax[2, 0].plot(t, deg(x[:, 9 + i]), label=n)
    ax[2, 0].set_ylabel("rates [deg/s]")
    ax[0, 1].plot(t, deg(x[:, 4]), label="chi")
    ax[0, 1].plot(t, deg(x[:, 5]), label="gamma")
    ax[0, 1].set_ylabel("[deg]")
    ax[1, 1].plot(t, deg(x[:, 6]), label="mu")
    ax[1, 1].plot(t, deg(x[:, 7]), label="alpha")
    ax[1, 1].set_ylabel("[deg]")
    for i, n in enumerate(("E_rx", "E_ry", "E_rz")):
        ax[2, 1].plot(t, err[:, i], label=n)
    ax[2, 1].set_ylabel("tracking error [ft]")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)
    for a in ax[2]:
        a.set_xlabel("t [s]")
    fig.suptitle(f"{title}: states and tracking error")
    fig.tight_layout()
    p1 = out / f"{title}_states.png"
    fig.savefig(p1, dpi=90)
    plt.close(fig)

    fig = plt.figure(figsize=(11, 9))
    a1 = fig.add_subplot(3, 2, 1)
    a1.plot(t, x[:, 12])
    a1.set_ylabel("T_x [lbf]")
    a2 = fig.add_subplot(3, 2, 3)
    a2.plot(t, deg(x[:, 8]))
    a2.set_ylabel("beta [deg]")
    a3 = fig.add_subplot(3, 2, 5)
    for i, n in enumerate(("delta_a", "delta_r", "delta_e")):
        a3.plot(t, d[:, i], label=n)
    a3.set_ylabel("deflection [deg]")
    a3.set_xlabel("t [s]")
    a4 = fig.add_subplot(3, 2, 2)
    a4.plot(t, deg(x[:, 7]))
    a4.set_ylabel("alpha [deg]")
    a5 = fig.add_subplot(3, 2, 4)
    a5.plot(t, deg(th_ph[:, 1]), label="phi")
    a5.plot(t, deg(th_ph[:, 0]), label="theta")
    a5.set_ylabel("[deg]")
    a6 = fig.add_subplot(3, 2, 6, projection="3d")
    a6.plot(x[:, 0], x[:, 1], -x[:, 2], label="aircraft")
    a6.plot(X1r[:, 0], X1r[:, 1], -X1r[:, 2], "--", label="reference")
    a6.set_xlabel("x [ft]")
    a6.set_ylabel("y [ft]")
    a6.set_zlabel("altitude [ft]")
    for a in (a1, a2, a3, a4, a5):
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)
    a6.legend(fontsize=8)
    fig.suptitle(f"{title}: thrust, sideslip, deflections, attitude, 3-D path")
    fig.tight_layout()
    p2 = out / f"{title}_controls.png"
    fig.savefig(p2, dpi=90)
    plt.close(fig)
    return [p1, p2]
