"""Figures of the posterior: the corner plot of one ``wbwarp posterior`` run, and the intervals per wheel speed."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from ..studies.speeds import ONSET_MS

if TYPE_CHECKING:
    from ..studies.posterior import PosteriorResult
    from ..studies.posterior_study import PosteriorOutcome


def write_corner(folder: Path, outcome: PosteriorOutcome) -> None:
    """``corner.png``, drawn under a hidden name and renamed; a Ctrl-C while drawing leaves it out
    (the chain and its record are kept)."""
    from ..output import written_whole

    try:
        with written_whole(folder / "corner.png") as part:
            corner_figure(part, outcome.result, outcome.marks)
    except KeyboardInterrupt:
        outcome.result.stop_reason = "interrupted"


def corner_figure(path: Path, result: PosteriorResult, marks: dict[str, dict[str, float]]) -> None:
    """Corner plot of the kept samples (``corner``), with each of ``marks`` {label: {name: value}}
    drawn as a point (and lines) in its own colour."""
    import corner
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samples = result.kept()
    root = logging.getLogger()  # corner warns on the root logger of sparse contours: not the command's news
    level = root.level
    root.setLevel(logging.ERROR)
    try:
        fig = corner.corner(samples, labels=list(result.names), quantiles=[0.05, 0.5, 0.95], show_titles=True,
                            title_fmt=".4g")
    finally:
        root.setLevel(level)
    colours = ["tab:red", "tab:blue", "tab:green", "tab:purple"]
    handles = []
    for (label, point), colour in zip(marks.items(), colours):
        values = [point.get(n) for n in result.names]
        if any(v is None for v in values):
            continue
        corner.overplot_lines(fig, values, color=colour, linestyle="--")
        corner.overplot_points(fig, [values], marker="s", color=colour)
        handles.append(plt.Line2D([], [], color=colour, marker="s", linestyle="--", label=label))
    if handles:
        fig.legend(handles=handles, loc="upper right")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def intervals_figure(rows: list[dict[str, Any]], names: tuple[str, ...] = ("L0", "b")) -> Figure:
    """Per parameter, median (dot), 16-84 % (thick) and 5-95 % (thin) against speed; last panel: P(saltation)."""
    speed = np.array([r["speed_ms"] for r in rows], dtype=float)
    fig = Figure(figsize=(4 * (len(names) + 1), 3.6), dpi=150, layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(names) + 1, sharex=True))
    for ax, name in zip(axes, names):
        col = {k: np.array([r.get(f"{name}_{k}") for r in rows], dtype=float) for k in ("median", "q05", "q16", "q84", "q95")}
        ax.vlines(speed, col["q05"], col["q95"], color="C0", linewidth=1, label="5-95 %")
        ax.vlines(speed, col["q16"], col["q84"], color="C0", linewidth=4, label="16-84 %")
        ax.plot(speed, col["median"], "o", color="k", markersize=4, label="median")
        ax.set(ylabel=name, title=f"posterior of {name}")
        ax.legend(fontsize=7)
    p = np.array([r.get("saltation_probability") for r in rows], dtype=float)
    axes[-1].plot(speed, p, "s-", color="C3")
    axes[-1].set(ylim=(-0.05, 1.05), ylabel="P(saltation active)", title="clamp cuts < half the jumps")
    for ax in axes:
        ax.axvspan(*ONSET_MS, color="0.9", zorder=0)
        ax.set_xlabel("wheel speed (m/s)")
    return fig
