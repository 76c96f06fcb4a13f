"""Figures of a fit: profiles and spectra against the measurement, and the cost history.

Drawn on :class:`matplotlib.figure.Figure` objects, which need no pyplot and no backend
choice (importing this module leaves matplotlib's backend alone).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..metrics.spectra import one_sided
from .run_figures import cost_history_figure


def profile_figure(path: Path, x_mm: np.ndarray, measured: np.ndarray, fitted: np.ndarray, lap: int) -> None:
    """Measured vs fitted cut profile (mm) at one lap."""
    fig = Figure(figsize=(10, 3.2), dpi=120, layout="tight")
    ax = fig.subplots()
    ax.plot(x_mm, measured, lw=0.8, label="measured")
    ax.plot(x_mm, fitted - fitted.mean(), lw=0.8, label="fitted model")
    ax.set(xlabel="x (mm)", ylabel="height (mm)", title=f"Profile at lap {lap}")
    ax.legend(loc="upper right")
    fig.savefig(path)


def spectrum_figure(path: Path, measured: np.ndarray, fitted: np.ndarray, dx_mm: float, lap: int,
                    band: tuple[float, float] | None) -> None:
    """Measured vs fitted one-sided amplitude spectrum against wavelength, band shaded."""
    lam, s_meas = one_sided(measured, dx_mm)
    _, s_fit = one_sided(fitted - fitted.mean(), dx_mm)
    fig = Figure(figsize=(7, 4), dpi=120, layout="tight")
    ax = fig.subplots()
    ax.plot(lam, s_meas, lw=0.9, label="measured")
    ax.plot(lam, s_fit, lw=0.9, label="fitted model")
    if band is not None:
        ax.axvspan(*band, color="0.85", zorder=0, label=f"objective band {band[0]:.0f}-{band[1]:.0f} mm")
    ax.set_xscale("log")
    ax.set(xlabel="wavelength (mm)", ylabel="|FFT| dx (mm m)", title=f"Spectrum at lap {lap}")
    ax.legend()
    fig.savefig(path)


def cost_figure(path: Path, history: list[float]) -> None:
    """Best cost per iteration."""
    cost_history_figure(list(history)).savefig(path, dpi=120)


def landscape_figure(path: Path, landscape, basins: list[dict], thesis: list[dict]) -> None:
    """Log-colour heatmap of a 2-parameter :class:`~wbwarp.fit.landscape.Landscape`; the
    best basin (red star), the other basins (circles) and the thesis's points (crosses) marked."""
    from matplotlib.colors import LogNorm

    (x_name, y_name), (xs, ys) = landscape.grid.names, landscape.grid.axes
    c = np.where(np.isfinite(landscape.costs), landscape.costs, np.nan)
    positive = c[np.isfinite(c) & (c > 0)]
    norm = LogNorm(vmin=positive.min(), vmax=positive.max()) if positive.size and positive.min() < positive.max() else None
    fig = Figure(figsize=(10, 5), dpi=150, layout="tight")
    ax = fig.subplots()
    mesh = ax.pcolormesh(xs, ys, c.T, shading="nearest", norm=norm, cmap="viridis", rasterized=True)
    fig.colorbar(mesh, ax=ax, label="cost (log colour)")
    for b in basins[1:]:
        ax.plot(b[x_name], b[y_name], "o", mfc="none", mec="white", ms=6)
    if basins:
        ax.plot(basins[0][x_name], basins[0][y_name], "*", color="red", ms=14, label=f"best {basins[0]['cost']:.4g}")
    for t in thesis:
        ax.plot(t[x_name], t[y_name], "X", color="orange", ms=10, mec="black", label=f"thesis ({t['label']}) {t['cost']:.4g}")
    ax.set(xlabel=x_name, ylabel=y_name, title="Cost landscape (circles: other basins)")
    if basins or thesis:
        ax.legend(loc="upper right", fontsize=8)
    fig.savefig(path)
