"""Figures of a sweep table: heatmaps over two varied parameters, or curves over one.

- Grid mode with two or more varied parameters (count > 1): a heatmap over the first
  two (x: first ``--vary``, y: second), cell centres at the grid values; further varied
  parameters are held at the grid point of the lowest cost (without targets: their
  middle value), named in the title. One panel per initial surface, one colour scale.
- Grid mode with one varied parameter, and one-at-a-time mode (one panel per varied
  parameter): the metric against the parameter, one curve per initial surface.
- Only the initial surface varied: one bar per surface.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from ..studies.sweep_plan import SweepPlan, label
from ..studies.sweep_table import SweepTable

METRICS = {"cost": "cost", "amplitude_mm": "crest-to-trough amplitude (mm)", "wavelength_mm": "dominant wavelength (mm)"}
"""Plotted columns of ``sweep.csv`` and their labels."""

FILES = {"cost": "cost.png", "amplitude_mm": "amplitude.png", "wavelength_mm": "wavelength.png"}
"""File name of each metric's figure."""


def _grid_index(grid: SweepPlan, table: SweepTable) -> tuple[int, ...]:
    """Grid indices (one per axis) of the lowest-cost member, or the middle of each axis."""
    counts = [a.count for a in grid.axes]
    cost = table.columns["cost"]
    if not table.has_cost:
        return tuple(c // 2 for c in counts)
    best = int(np.nanargmin(cost)) % grid.points_per_initial
    return tuple(int(i) for i in np.unravel_index(best, counts))


def _norm(metric: str, z: np.ndarray) -> Normalize:
    """Colour scale of the finite values: logarithmic for costs spanning more than 100x."""
    finite = z[np.isfinite(z)]
    if finite.size == 0:
        return Normalize(0.0, 1.0)
    lo, hi = float(finite.min()), float(finite.max())
    if metric == "cost" and lo > 0 and hi / lo > 100:
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + 1.0)


def _set_ticks(ax: Axes, values: np.ndarray, which: str) -> None:
    """Ticks at the grid values themselves when there are few (``which``: "x" or "y")."""
    if values.size <= 12:
        getattr(ax, f"set_{which}ticks")(values, [f"{v:g}" for v in values])


def heatmap_figure(grid: SweepPlan, table: SweepTable, metric: str) -> Figure:
    """The metric over the first two varied parameters, one panel per initial surface."""
    plotted = [k for k, a in enumerate(grid.axes) if a.count > 1][:2]
    ax_x, ax_y = (grid.axes[k] for k in plotted)
    data = table.columns[metric].reshape(len(grid.initials), *(a.count for a in grid.axes))
    index = _grid_index(grid, table)
    select = tuple(slice(None) if k in plotted else index[k] for k in range(len(grid.axes)))
    z = data[(slice(None), *select)]
    held = [f"{a.name}={a.values[index[k]]:g}" for k, a in enumerate(grid.axes) if k not in plotted and a.count > 1]
    fig = Figure(figsize=(1.2 + 4.0 * len(grid.initials), 3.8), dpi=150, layout="constrained")
    axes = fig.subplots(1, len(grid.initials), squeeze=False)[0]
    norm = _norm(metric, z)
    for k, ax in enumerate(axes):
        mesh = ax.pcolormesh(ax_x.values, ax_y.values, np.ma.masked_invalid(z[k].T), shading="nearest",
                             norm=norm, cmap="viridis")
        if metric == "cost" and np.isfinite(z[k]).any():
            i, j = np.unravel_index(int(np.nanargmin(z[k])), z[k].shape)
            ax.plot(ax_x.values[i], ax_y.values[j], marker="*", ms=12, color="white", mec="black", ls="none",
                    label="lowest cost")
            ax.legend(loc="upper right", fontsize=8)
        ax.set(xlabel=label(ax_x.name), ylabel=label(ax_y.name))
        if len(grid.initials) > 1:
            ax.set_title(f"initial: {grid.initials[k]}")
        _set_ticks(ax, ax_x.values, "x")
        _set_ticks(ax, ax_y.values, "y")
    fig.colorbar(mesh, ax=list(axes), label=METRICS[metric])
    fig.suptitle(METRICS[metric] + (f" at {', '.join(held)}" if held else ""))
    return fig


def _panels(grid: SweepPlan, table: SweepTable, metric: str) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(parameter, values, metric (n_initials, count)) per curve panel."""
    per_initial = table.columns[metric].reshape(len(grid.initials), grid.points_per_initial)
    if grid.one_at_a_time:
        out, start = [], 0
        for a in grid.axes:
            out.append((a.name, a.values, per_initial[:, start:start + a.count]))
            start += a.count
        return out
    (a,) = [a for a in grid.axes if a.count > 1]
    return [(a.name, a.values, per_initial)]


def curves_figure(grid: SweepPlan, table: SweepTable, metric: str) -> Figure:
    """The metric against each varied parameter (one panel each), one curve per initial surface."""
    panels = _panels(grid, table, metric)
    fig = Figure(figsize=(0.6 + 4.2 * len(panels), 3.6), dpi=150, layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (name, values, ys) in zip(axes, panels):
        for initial, y in zip(grid.initials, ys):
            ax.plot(values, y, marker="o", ms=3, lw=1.2, label=f"initial: {initial}")
        ax.set(xlabel=label(name), ylabel=METRICS[metric])
        if metric == "cost" and np.all(ys[np.isfinite(ys)] > 0) and np.isfinite(ys).any():
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        if len(grid.initials) > 1:
            ax.legend(fontsize=8)
    return fig


def bars_figure(grid: SweepPlan, table: SweepTable, metric: str) -> Figure:
    """The metric of each initial surface (nothing else varied)."""
    fig = Figure(figsize=(4.5, 3.6), dpi=150, layout="constrained")
    ax = fig.subplots()
    ax.bar(list(grid.initials), table.columns[metric])
    ax.set(xlabel="initial surface", ylabel=METRICS[metric])
    return fig


def sweep_figure(grid: SweepPlan, table: SweepTable, metric: str) -> Figure:
    """The figure of one metric for this grid's layout (see the module docstring)."""
    plotted = [a for a in grid.axes if a.count > 1]
    if grid.one_at_a_time:
        return curves_figure(grid, table, metric)
    if len(plotted) >= 2:
        return heatmap_figure(grid, table, metric)
    if len(plotted) == 1:
        return curves_figure(grid, table, metric)
    return bars_figure(grid, table, metric)


def write_sweep_plots(folder: Path, grid: SweepPlan, table: SweepTable) -> list[Path]:
    """Write the cost (with targets), amplitude and wavelength figures; returns their paths."""
    paths = []
    for metric, name in FILES.items():
        if metric == "cost" and not table.has_cost:
            continue
        fig = sweep_figure(grid, table, metric)
        fig.savefig(Path(folder) / name)
        paths.append(Path(folder) / name)
    return paths
