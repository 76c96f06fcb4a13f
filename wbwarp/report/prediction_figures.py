"""Figures of the prediction studies (``wbwarp validate`` and ``wbwarp joint`` folders): each function takes arrays and returns a Figure.

Heights in mm, positions in mm, wavelengths in mm, wheel speeds in m/s; drawn under
:data:`wbwarp.report.run_figures.STYLE` by the report.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from ..metrics.spectra import one_sided
from ..studies.speeds import ONSET_MS

MEASURED = {"color": "0.35", "lw": 0.8, "label": "measured"}


def _panels(n: int, width: float, height: float, sharex: bool = True) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(width, 0.5 + height * n), layout="constrained")
    return fig, fig.subplots(n, 1, sharex=sharex, squeeze=False)[:, 0]


def heldout_profiles_figure(x_mm: np.ndarray, speeds: Sequence[str], lap: int, measured: np.ndarray,
                            predicted: dict[str, np.ndarray]) -> Figure:
    """One panel per speed: the measured held-out profile and each prediction (label -> (S, nx))."""
    fig, axes = _panels(len(speeds), 7.5, 1.6)
    for s, (ax, name) in enumerate(zip(axes, speeds)):
        ax.plot(x_mm, measured[s], **MEASURED)
        for i, (label, z) in enumerate(predicted.items()):
            if np.all(np.isfinite(z[s])):
                ax.plot(x_mm, z[s] - z[s].mean(), color=f"C{i}", lw=0.8, label=label)
        ax.set_ylabel("h (mm)")
        ax.text(0.01, 0.95, f"{name}, lap {lap}", transform=ax.transAxes, va="top", fontsize=8,
                bbox={"fc": "white", "ec": "none", "alpha": 0.8})
    axes[0].legend(loc="upper right", ncols=min(4, 1 + len(predicted)))
    axes[-1].set_xlabel("x along the track (mm)")
    fig.suptitle(f"Held-out lap {lap}: measured and predicted (never fitted)")
    return fig


def heldout_spectra_figure(dx_mm: float, speeds: Sequence[str], lap: int, measured: np.ndarray,
                           predicted: dict[str, np.ndarray]) -> Figure:
    """One-sided amplitude spectra (mm m) of the held-out lap, one panel per speed."""
    fig = Figure(figsize=(3.4 * len(speeds) + 0.4, 3.2), layout="constrained")
    axes = fig.subplots(1, len(speeds), squeeze=False, sharey=True)[0]
    for s, (ax, name) in enumerate(zip(axes, speeds)):
        lam, amp = one_sided(measured[s], dx_mm)
        ax.loglog(lam, amp, **MEASURED)
        for i, (label, z) in enumerate(predicted.items()):
            if np.all(np.isfinite(z[s])):
                lam, amp = one_sided(z[s] - z[s].mean(), dx_mm)
                ax.loglog(lam, amp, color=f"C{i}", lw=0.8, label=label)
        ax.set(xlabel="wavelength (mm)", title=f"{name}, lap {lap}")
    axes[0].set_ylabel("|FFT| dx (mm m)")
    axes[0].legend(fontsize=7)
    return fig


def cost_bars_figure(speeds: Sequence[str], labels: Sequence[str], train: np.ndarray, heldout: np.ndarray,
                     objective: str) -> Figure:
    """Training and held-out cost (``objective``) per speed (groups) and candidate (bars); arrays (S, K)."""
    fig = Figure(figsize=(7.5, 5.2), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    x = np.arange(len(speeds))
    width = 0.8 / max(1, len(labels))
    for ax, values, what in zip(axes, (train, heldout), ("training laps", "held-out lap")):
        for k, label in enumerate(labels):
            ax.bar(x + (k - (len(labels) - 1) / 2) * width, values[:, k], width, label=label, color=f"C{k}")
        ax.set(ylabel=f"{objective} cost", title=f"cost on the {what}")
        if np.all(values[np.isfinite(values)] > 0):
            ax.set_yscale("log")
    axes[1].set_xticks(x, speeds)
    axes[0].legend(ncols=min(4, len(labels)), fontsize=7)
    return fig


def objectives_figure(labels: Sequence[str], heldout: dict[str, np.ndarray], amplitude_error: np.ndarray) -> Figure:
    """Per (training objective, model) label: held-out cost under each objective (summed over speeds), and the
    mean absolute amplitude error (mm)."""
    panels = [*heldout.items(), ("amplitude error (mm)", amplitude_error)]
    fig = Figure(figsize=(3.0 * len(panels) + 0.5, 3.6), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    y = np.arange(len(labels))
    for ax, (metric, values) in zip(axes, panels):
        best = int(np.nanargmin(values))
        ax.barh(y, values, color=["C3" if k == best else "C0" for k in range(len(labels))])
        ax.set_yticks(y, labels if ax is axes[0] else [""] * len(labels))
        ax.set(xlabel=metric if "error" in metric else f"held-out {metric}")
        ax.invert_yaxis()
    fig.suptitle("Training objectives compared by what they predict (red: best)")
    return fig


def law_figure(speeds_ms: np.ndarray, free: dict[str, np.ndarray], laws: dict[str, dict[str, np.ndarray]],
               curves: dict[str, tuple[np.ndarray, np.ndarray]], costs: dict[str, np.ndarray]) -> Figure:
    """The law against wheel speed: one panel per parameter (law as lines, free fits as points), then the cost.

    ``free``: name -> (S,) free-fit values; ``laws``: law -> name -> (S,) values at the speeds;
    ``curves``: law -> (v grid, L0 on it); ``costs``: model -> (S,) cost per speed.
    """
    names = list(free)
    fig, axes = _panels(len(names) + 1, 6.5, 2.2)
    for ax, name in zip(axes, names):
        ax.plot(speeds_ms, free[name], "o", color="0.2", label="free fit per speed")
        for i, (law, values) in enumerate(laws.items()):
            if name == "L0":
                ax.plot(*curves[law], color=f"C{i}", label=f"law: {law}")
            else:
                ax.plot(speeds_ms, values[name], color=f"C{i}", label=f"{law}: shared {name}")
        ax.set_ylabel(name + (" (cells)" if name == "L0" else ""))
        ax.axvspan(*ONSET_MS, color="0.92", zorder=0)
    axes[0].legend(fontsize=7)
    ax = axes[-1]
    for i, (model, c) in enumerate(costs.items()):
        ax.plot(speeds_ms, c, "o-" if model == "free" else "s--", color="0.2" if model == "free" else f"C{i - 1}",
                label=model)
    if all(np.all(c > 0) for c in costs.values()):
        ax.set_yscale("log")
    ax.set(xlabel="wheel speed v (m/s)", ylabel="cost per speed")
    ax.axvspan(*ONSET_MS, color="0.92", zorder=0)
    ax.legend(fontsize=7)
    fig.suptitle(f"One law across speeds against per-speed free fits (shaded: onset {ONSET_MS[0]}-{ONSET_MS[1]} m/s)")
    return fig


def amplitude_speed_figure(speeds_ms: np.ndarray, amplitudes: dict[str, np.ndarray], lap: int) -> Figure:
    """Crest-to-trough amplitude (mm) at ``lap`` against speed: measured, free fits and each law."""
    fig = Figure(figsize=(6, 3.8), layout="constrained")
    ax = fig.subplots()
    for i, (source, amp) in enumerate(amplitudes.items()):
        style = {"color": "0.2", "marker": "o", "lw": 1.5} if source == "measured" else {"marker": "s", "ls": "--"}
        ax.plot(speeds_ms, amp, label=source, **style)
    ax.axvspan(*ONSET_MS, color="0.92", zorder=0)
    ax.set(xlabel="wheel speed v (m/s)", ylabel="crest-to-trough amplitude (mm)",
           title=f"Amplitude at lap {lap}: does the model show the onset?")
    ax.legend(fontsize=8)
    return fig
