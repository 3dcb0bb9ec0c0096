"""A campaign's figures (``DIR/figures``): the metrics' histograms, each varied input against the tracking error, and
the failure boundary in the two most influential inputs (the acceptance rate over a grid of them, with every run).

Influence is the absolute Spearman rank correlation between an input and the run's largest tracking error (as the
aircraft navigates, with sensors: the error the controller acts on; the runs that did not complete count as the
worst): a monotone measure that needs no model of the response.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from f18_sil.core.metrics import navigated_error_ft


def _worst_error(r: dict[str, Any]) -> float:
    if r["end_state"] != "COMPLETED":
        return np.inf
    return float(max(navigated_error_ft(r["metrics"])))


def influence(rows: list[dict[str, Any]], names: tuple[str, ...] | list[str]) -> dict[str, float]:
    """|Spearman rho| of each input against the largest tracking error, largest first (nan for a constant input)."""
    from scipy.stats import spearmanr

    err = np.array([_worst_error(r) for r in rows])
    fin = np.isfinite(err)
    err[~fin] = (err[fin].max() * 10.0 + 1.0) if fin.any() else 1.0  # a run that did not complete: the worst
    out = {}
    for n in names:
        x = np.array([float(r["factors"][n]) for r in rows])
        out[n] = float(abs(spearmanr(x, err).statistic)) if np.ptp(x) > 0 and np.ptp(err) > 0 else float("nan")
    return dict(sorted(out.items(), key=lambda kv: -np.nan_to_num(kv[1], nan=-1.0)))


def campaign_figures(rows: list[dict[str, Any]], names: tuple[str, ...] | list[str], out_dir: Path,
                     title: str) -> dict[str, Any]:
    """Write histograms.png, inputs.png and boundary.png into ``out_dir``; returns the influence ranking and the
    two inputs of the boundary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    ok = np.array([bool(r["accepted"]) for r in rows])
    done = [r for r in rows if r["end_state"] == "COMPLETED"]
    # histograms
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    nav = bool(done) and done[0]["metrics"].get("max_abs_tracking_error_ft") is not None
    panels = [(navigated_error_ft, i, f"max |E_r| {a} [ft]{' (as navigated)' if nav else ''}")
              for i, a in enumerate("xyz")]
    panels += [(lambda m: m["max_abs_deflection_deg"], i, f"max |delta_{a}| [deg]") for i, a in enumerate("are")]
    for ax, (of, i, label) in zip(axes.ravel(), panels):
        v = [of(r["metrics"])[i] for r in done]
        ax.hist(v, bins=min(50, max(5, len(v) // 5)), color="tab:blue")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    fig.suptitle(f"{title}: {len(rows)} runs, {len(done)} completed, {int(ok.sum())} accepted")
    fig.tight_layout()
    fig.savefig(out_dir / "histograms.png", dpi=90)
    plt.close(fig)
    # each input against the largest error
    rank = influence(rows, names)
    shown = list(rank)[:12]
    err = np.array([_worst_error(r) for r in rows])
    shown_err = err[np.isfinite(err) & (err > 0)]
    log_axis = shown_err.size > 1 and shown_err.max() > 100.0 * shown_err.min()  # errors over decades
    cols = 4
    nrow = max(1, -(-len(shown) // cols))
    fig, axes = plt.subplots(nrow, cols, figsize=(13, 3.0 * nrow), squeeze=False)
    for ax in axes.ravel()[len(shown):]:
        ax.axis("off")
    for ax, n in zip(axes.ravel(), shown):
        x = np.array([float(r["factors"][n]) for r in rows])
        fin = np.isfinite(err)
        ax.scatter(x[fin & ok], err[fin & ok], s=6, c="tab:green", label="accepted")
        ax.scatter(x[fin & ~ok], err[fin & ~ok], s=6, c="tab:red", label="not accepted")
        if (~fin).any():
            ax.scatter(x[~fin], np.full((~fin).sum(), np.nanmax(err[fin]) if fin.any() else 1.0), s=12, marker="x",
                       c="k", label="diverged")
        ax.set_xlabel(n, fontsize=8)
        ax.set_ylabel("max |E_r| [ft]", fontsize=8)
        if log_axis:
            ax.set_yscale("log")
        ax.set_title(f"|rho| = {rank[n]:.2f}", fontsize=8)
    axes.ravel()[0].legend(fontsize=7)
    fig.suptitle(f"{title}: each input against the largest tracking error (most influential first)")
    fig.tight_layout()
    fig.savefig(out_dir / "inputs.png", dpi=90)
    plt.close(fig)
    # the failure boundary in the two most influential inputs
    if len(rank) < 2:
        return {"influence": rank, "boundary_inputs": []}
    a, b = list(rank)[:2]
    xa = np.array([float(r["factors"][a]) for r in rows])
    xb = np.array([float(r["factors"][b]) for r in rows])
    bins = max(3, min(12, int(np.sqrt(len(rows) / 4))))
    ea, eb = np.linspace(xa.min(), xa.max() + 1e-12, bins + 1), np.linspace(xb.min(), xb.max() + 1e-12, bins + 1)
    n_all, _, _ = np.histogram2d(xa, xb, [ea, eb])
    n_ok, _, _ = np.histogram2d(xa[ok], xb[ok], [ea, eb])
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(n_all > 0, n_ok / n_all, np.nan)
    fig, ax = plt.subplots(figsize=(7.5, 6))
    im = ax.pcolormesh(ea, eb, rate.T, cmap="RdYlGn", vmin=0.0, vmax=1.0, shading="flat")
    fig.colorbar(im, ax=ax, label="accepted fraction")
    ax.scatter(xa[ok], xb[ok], s=5, c="k", marker=".", label="accepted")
    ax.scatter(xa[~ok], xb[~ok], s=9, c="k", marker="x", label="not accepted")
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(f"{title}: acceptance over the two most influential inputs")
    fig.tight_layout()
    fig.savefig(out_dir / "boundary.png", dpi=90)
    plt.close(fig)
    return {"influence": rank, "boundary_inputs": [a, b]}
