"""Publication-style figures of a run or fit: each function takes arrays and returns a Figure.

Heights and amplitudes are in mm, positions x in mm, wavelengths in mm, laps are the lab's
lap numbers (start lap + simulation step). Figures are drawn under :data:`STYLE`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from ..metrics.spectra import one_sided
from ..studies.sweep_plan import label

STYLE: dict[str, Any] = {
    "font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8, "xtick.labelsize": 8,
    "ytick.labelsize": 8, "lines.linewidth": 1.0, "axes.grid": True, "grid.alpha": 0.3, "savefig.dpi": 200,
    "figure.dpi": 100,
}
"""Matplotlib settings of every report figure (200 dpi PNGs)."""

MAX_PANELS = 8
"""Most profile panels in one figure; the laps shown are spread over the run."""


def pick_laps(laps: list[int], must: set[int], n: int = MAX_PANELS) -> list[int]:
    """At most ``n`` of ``laps`` (sorted): those in ``must``, then others spread evenly over the rest."""
    if len(laps) <= n:
        return list(laps)
    chosen = sorted(set(laps) & must)[:n]
    rest = [lap for lap in laps if lap not in chosen]
    spread = np.linspace(0, len(rest) - 1, n - len(chosen)).round().astype(int)
    return sorted(chosen + [rest[i] for i in spread])


def profiles_figure(x_mm: np.ndarray, laps: list[int], model: list[np.ndarray],
                    measured: list[np.ndarray | None]) -> Figure:
    """One panel per lap: the model's cut profile (mean removed) and the measurement where there is one."""
    fig = Figure(figsize=(7.5, 0.4 + 1.35 * len(laps)), layout="constrained")
    axes = fig.subplots(len(laps), 1, sharex=True, squeeze=False)[:, 0]
    for ax, lap, z, m in zip(axes, laps, model, measured):
        if m is not None:
            ax.plot(x_mm, m, color="0.35", lw=0.8, label="measured")
        ax.plot(x_mm, z - z.mean(), color="C0", lw=0.9, label="model")
        ax.set_ylabel("h (mm)")
        ax.text(0.01, 0.95, f"lap {lap}", transform=ax.transAxes, va="top", fontsize=8,
                bbox={"fc": "white", "ec": "none", "alpha": 0.8})
    axes[0].legend(loc="upper right", ncols=2)
    axes[-1].set_xlabel("x along the track (mm)")
    fig.suptitle("Cut profiles")
    return fig


def spectra_figure(dx_mm: float, laps: list[int], model: list[np.ndarray], measured: list[np.ndarray | None]) -> Figure:
    """One-sided amplitude spectra (mm m) against wavelength (mm), one panel per lap."""
    fig = Figure(figsize=(3.4 * len(laps) + 0.4, 3.2), layout="constrained")
    axes = fig.subplots(1, len(laps), squeeze=False, sharey=True)[0]
    for ax, lap, z, m in zip(axes, laps, model, measured):
        if m is not None:
            lam, s = one_sided(m, dx_mm)
            ax.loglog(lam, s, color="0.35", lw=0.8, label="measured")
        lam, s = one_sided(z - z.mean(), dx_mm)
        ax.loglog(lam, s, color="C0", lw=0.9, label="model")
        ax.set(xlabel="wavelength (mm)", title=f"lap {lap}")
    axes[0].set_ylabel("|FFT| dx (mm m)")
    axes[0].legend()
    return fig


def spacetime_figure(x_mm: np.ndarray, laps: np.ndarray, heights: np.ndarray) -> Figure:
    """Lap against position, colour = height (mm, mean of each lap removed), from the saved profiles."""
    z = heights - heights.mean(axis=1, keepdims=True)
    limit = float(np.percentile(np.abs(z), 99)) or 1.0
    fig = Figure(figsize=(7.5, 3.6), layout="constrained")
    ax = fig.subplots()
    mesh = ax.pcolormesh(x_mm, laps, z, shading="nearest", cmap="RdBu_r", norm=Normalize(-limit, limit),
                         rasterized=True)
    ax.set(xlabel="x along the track (mm)", ylabel="lap", title="Space-time diagram of the cut profile")
    ax.grid(False)
    fig.colorbar(mesh, ax=ax, label="height (mm)")
    return fig


def amplitude_figure(model: tuple[np.ndarray, np.ndarray] | None, saved: tuple[np.ndarray, np.ndarray],
                     table: tuple[np.ndarray, np.ndarray, str] | None,
                     measured: tuple[np.ndarray, np.ndarray] | None) -> Figure:
    """Crest-to-trough amplitude (mm) against lap.

    ``model``: (laps, amplitude) every lap; ``saved``: (laps, amplitude) of the saved
    profiles; ``table``: (laps, amplitude, speed) of the thesis model's growth table (simulated, not measured);
    ``measured``: (laps, amplitude) of measured profiles by the same metric.
    """
    fig = Figure(figsize=(6, 3.8), layout="constrained")
    ax = fig.subplots()
    if table is not None:
        ax.plot(table[0], table[1], color="0.45", lw=1.2, label=f"thesis model, growth table ({table[2]})")
    if measured is not None and measured[0].size:
        ax.plot(measured[0], measured[1], "s", color="0.2", ms=5, label="measured profiles, same metric")
    if model is not None:
        ax.plot(model[0], model[1], color="C0", lw=1.2, label="model, every lap")
    ax.plot(saved[0], saved[1], "o", color="C1", ms=4, mfc="none", label="model, saved profiles")
    ax.set(xlabel="lap", ylabel="crest-to-trough amplitude (mm)", title="Amplitude development")
    ax.legend()
    return fig


def cost_history_figure(history: list[float]) -> Figure:
    """Best cost after each PSO iteration."""
    fig = Figure(figsize=(5, 3.4), layout="constrained")
    ax = fig.subplots()
    ax.plot(np.arange(1, len(history) + 1), history, marker=".", color="C3")
    if history and min(history) > 0:
        ax.set_yscale("log")
    ax.set(xlabel="iteration", ylabel="best cost", title="PSO cost history")
    return fig


def positions_figure(names: list[str], bounds: dict[str, list[float]], positions: np.ndarray, costs: np.ndarray,
                     best: dict[str, float]) -> Figure:
    """The particles' final positions within the bounds, colour = cost; the best position starred.

    Two or more fitted parameters: one panel per pair; one: cost against the parameter.
    """
    pairs: list[tuple[int, int | None]] = [(i, j) for i in range(len(names)) for j in range(i + 1, len(names))]
    pairs = pairs or [(0, None)]
    ncols = min(3, len(pairs))
    nrows = -(-len(pairs) // ncols)
    fig = Figure(figsize=(3.6 * ncols + 0.8, 3.2 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    finite = np.isfinite(costs)
    norm = Normalize(*(np.min(costs[finite]), np.max(costs[finite]))) if finite.any() else Normalize(0, 1)
    for ax, (i, j) in zip(axes, pairs):
        xi = names[i]
        if j is None:
            ax.plot(positions[:, 0], costs, "o", ms=4)
            ax.plot(best[xi], np.min(costs[finite]) if finite.any() else np.nan, "*", ms=12, color="C3", label="best")
            ax.set(xlabel=label(xi), ylabel="final cost", xlim=bounds[xi])
            continue
        yj = names[j]
        points = ax.scatter(positions[:, i], positions[:, j], c=costs, cmap="viridis_r", norm=norm, s=18)
        ax.plot(best[xi], best[yj], "*", ms=13, color="C3", mec="black", label="best found")
        ax.set(xlabel=label(xi), ylabel=label(yj), xlim=bounds[xi], ylim=bounds[yj])
    for ax in axes[len(pairs):]:
        ax.set_visible(False)
    axes[0].legend(loc="upper right")
    if pairs[0][1] is not None:
        fig.colorbar(points, ax=list(axes[:len(pairs)]), label="final cost")
    fig.suptitle("Final particle positions")
    return fig
