"""The speed study's figure: fitted L0 and b, amplitude at the target lap, and cost against wheel speed."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from ..studies.speeds import ONSET_MS

if TYPE_CHECKING:
    from ..studies.speeds_study import SpeedsOutcome


def _column(rows: list[dict], key: str) -> np.ndarray:
    """One column of the rows as floats."""
    return np.array([r[key] for r in rows], dtype=float)


def speeds_figure(rows: list[dict], nx: int, target_lap: int, wall_s: float) -> Figure:
    """Four panels against speed (m/s), the washboard onset (1.03-1.29 m/s) shaded.

    ``rows``: :func:`wbwarp.studies.speeds.result_rows`; ``wall_s``: the batched job's seconds.
    """
    speed = _column(rows, "speed_ms")
    fig = Figure(figsize=(10, 7), dpi=150, layout="constrained")
    (a, b), (c, d) = fig.subplots(2, 2, sharex=True)
    a.plot(speed, _column(rows, "L0"), "o-", label="L0")
    a.plot(speed, _column(rows, "L0_mod_nx"), "s--", label=f"L0 mod nx ({nx})")
    a.set(ylabel="saltation length L0 (cells)", title="fitted L0")
    a.legend(fontsize=8)
    b.plot(speed, _column(rows, "b"), "o-", color="C2")
    b.set(ylabel="b (cells/mm)", title="fitted b")
    c.plot(speed, _column(rows, "amplitude_data_mm"), "o-", label="measured profile")
    c.plot(speed, _column(rows, "amplitude_model_mm"), "s--", label="fitted model")
    table = _column(rows, "amplitude_table_mm")
    if np.isfinite(table).any():
        c.plot(speed, table, "^:", color="0.4", label="thesis model (growth table)")
    c.set(xlabel="wheel speed (m/s)", ylabel="crest-to-trough amplitude (mm)", title=f"amplitude at lap {target_lap}")
    c.legend(fontsize=8)
    cost = _column(rows, "cost")
    d.plot(speed, cost, "o-", color="C3")
    if np.all(cost[np.isfinite(cost)] > 0) and np.isfinite(cost).any():
        d.set_yscale("log")
    d.set(xlabel="wheel speed (m/s)", ylabel="best cost", title="cost per speed")
    for ax in (a, b, c, d):
        ax.axvspan(*ONSET_MS, color="0.9", zorder=0)
        ax.grid(alpha=0.3)
    fig.suptitle(f"Speed study: {len(rows)} speeds fitted in one batched job of {wall_s:.1f} s "
                 f"(shaded: onset {ONSET_MS[0]}-{ONSET_MS[1]} m/s)")
    return fig


def write_speeds_figure(folder: Path, outcome: SpeedsOutcome) -> None:
    """``speeds.png`` (:func:`speeds_figure`) in ``folder``, drawn under a hidden name and renamed; none when a
    speed has no finite cost."""
    from ..output import written_whole

    rows, study = outcome.rows, outcome.study
    if not all(np.isfinite(r["cost"]) for r in rows):
        return
    with written_whole(Path(folder) / "speeds.png") as part:
        speeds_figure(rows, study.nx, study.target_lap, outcome.result.wall_s).savefig(part)
