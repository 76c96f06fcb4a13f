"""Report pages of ``wbwarp simulate``, ``fit`` and ``sweep`` folders: the figures of each kind.

- simulate: ``profiles.png`` (the saved cut profiles, against the measured profile of
  the same lap when the run started from a lab file and ``lapNN.txt`` files of that run
  lie beside it or in ``laps/``; lap = start lap + step), ``spectra.png`` (first and last
  saved lap), ``spacetime.png`` (lap x position, colour = height, from ``profiles.csv``),
  ``amplitude.png`` (crest-to-trough amplitude every lap, re-simulated from
  ``initial.npy`` with the recorded parameters, against the thesis model's growth table's
  column of the speed named in the initial file's path, e.g. ``2.08ms``), and
  ``fields.png`` from its fields store (:func:`fields_part`);
- fit: ``cost_history.png``, ``positions.png`` (final particles within the bounds) and,
  for fits to lab files, the best parameters re-simulated: ``profiles.png``,
  ``spectra.png`` and ``amplitude.png`` against the targets and growth table;
- sweep: the sweep's ``cost.png`` / ``amplitude.png`` / ``wavelength.png``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .. import surfaces
from ..defaults import resolve_cut_row
from ..input_files import read_surface_npy
from ..metrics.amplitude import crest_to_trough
from ..params import PARAM_NAMES
from ..profiles import lap_files_beside, load_profile
from ..records import FitRecord, SimulateRecord, SweepRecord
from ..studies.amplitude_growth import measured_development
from ..studies.sweep_plan import SweepPlan
from ..studies.sweep_table import read_table
from . import run_figures as figs
from .contents import Report, add_figure
from .resimulation import RERUN_MAX_UPDATES, rerun
from .sources import found, growth_curve, lab_initial, read_profiles
from .sweep_figures import FILES, METRICS, sweep_figure


def _compare(report: Report, out: Path, initial: Path | None, x_mm: np.ndarray, dx_mm: float, laps: list[int],
             model: Mapping[int, np.ndarray], measured: Mapping[int, np.ndarray]) -> None:
    """Profiles of ``laps`` and spectra of the first and last against the measurements."""
    what = "measured (grey) where a lab profile of that lap exists" if initial else "no measurement (built-in surface)"
    add_figure(figs.profiles_figure(x_mm, laps, [model[lap] for lap in laps], [measured.get(lap) for lap in laps]),
          out, "profiles.png", f"Cut profiles of the model (mean removed) at lap {', '.join(map(str, laps))}; {what}.",
          report)
    ends = sorted({laps[0], laps[-1]})
    add_figure(figs.spectra_figure(dx_mm, ends, [model[lap] for lap in ends], [measured.get(lap) for lap in ends]),
          out, "spectra.png", f"One-sided amplitude spectra at lap {' and '.join(map(str, ends))}, model and measured.",
          report)


def _amplitude(report: Report, out: Path, initial: Path | None, model: tuple[np.ndarray, np.ndarray] | None,
               saved: tuple[np.ndarray, np.ndarray], nx: int, dx_mm: float) -> None:
    table = growth_curve(initial)
    laps = model[0] if model is not None else saved[0]
    span = list(range(int(laps.min()), int(laps.max()) + 1))
    measured = None if initial is None else measured_development(initial, span, nx, dx_mm)
    source = f", with the thesis model's growth table ({table[2]}), a simulation, not a measurement" if table else ""
    add_figure(figs.amplitude_figure(model, saved, table, measured), out, "amplitude.png",
          f"Crest-to-trough amplitude (the thesis's metric) against lap{source}.", report)


def simulate_report(folder: Path, report: Report, out: Path, device: str) -> None:
    """Profiles, spectra, space-time diagram and amplitude of a ``wbwarp simulate`` folder."""
    r = report.record
    assert isinstance(r, SimulateRecord)
    x_mm, steps, heights = read_profiles(folder / "profiles.csv")
    nx, ny, dx = r.grid["nx"], r.grid["ny"], r.grid["dx_mm"]
    start, row = int(r.start_lap), int(r.cut_row)
    initial = lab_initial(r)
    laps = [start + s for s in steps]
    model = dict(zip(laps, heights))
    beside = lap_files_beside(initial) if initial else {}
    measured = {lap: load_profile(beside[lap], nx, dx) for lap in laps if lap in beside}
    _compare(report, out, initial, x_mm, dx, figs.pick_laps(laps, set(measured)), model, measured)
    add_figure(figs.spacetime_figure(x_mm, np.array(laps), heights), out, "spacetime.png",
          f"Space-time diagram of the {len(laps)} saved cut profiles (row {row}).", report)
    every = None
    if nx * ny * r.steps_done <= RERUN_MAX_UPDATES:
        h0 = read_surface_npy(folder / "initial.npy")
        s, amp, _ = rerun(h0, r.params, r.options, device, int(r.steps_done), row, dx, set())
        every = (start + s, amp)
    else:
        report.notes.append(f"amplitude of every lap not re-simulated ({nx} x {ny} x {r.steps_done} "
                            f"cell-laps > {RERUN_MAX_UPDATES:.0e}); saved laps only")
    _amplitude(report, out, initial, every, (np.array(laps), np.asarray(crest_to_trough(heights, dx))), nx, dx)


def fit_report(folder: Path, report: Report, out: Path, device: str) -> None:
    """Cost history and final particles of a ``wbwarp fit`` folder; the best fit re-simulated for lab fits."""
    r = report.record
    assert isinstance(r, FitRecord)
    history = [np.inf if c is None else float(c) for c in r.cost_history]
    add_figure(figs.cost_history_figure(history), out, "cost_history.png", "Best cost after each PSO iteration.", report)
    positions = np.asarray(r.final_positions, dtype=float)
    if r.best and positions.size:
        costs = np.array([np.inf if c is None else c for c in r.final_costs], dtype=float)
        add_figure(figs.positions_figure(r.fitted, r.bounds, positions, costs, r.best), out, "positions.png",
              "Particles' positions at the last iteration within the bounds (colour: cost); star: best found.", report)
    if r.synthetic or not r.best:
        report.notes.append("best fit not re-simulated: synthetic fit or no finite cost "
                            "(the fit folder has its own profile and spectrum figures)")
        return
    initial = lab_initial(r)
    targets = [(found(p, "fit target"), lap) for p, lap in r.target_files()]
    if initial is None:
        report.notes.append("best fit not re-simulated: the fit started from a built-in surface")
        return
    nx, ny, dx = r.grid["nx"], r.grid["ny"], r.grid["dx_mm"]
    start, row = int(r.start_lap), resolve_cut_row(r.cut_row, ny)
    h0 = surfaces.extrude(load_profile(initial, nx, dx), ny)
    s, amp, kept = rerun(h0, r.best, r.options, device, int(r.steps), row, dx, {lap - start for _, lap in targets})
    laps = sorted({lap for _, lap in targets})
    model = {lap: kept[lap - start] for lap in laps}
    measured = {lap: load_profile(p, nx, dx) for p, lap in targets}
    _compare(report, out, initial, np.arange(nx) * dx, dx, laps, model, measured)
    _amplitude(report, out, initial, (start + s, amp),
               (np.array(laps), np.array([crest_to_trough(model[lap], dx) for lap in laps])), nx, dx)


def sweep_report(folder: Path, report: Report, out: Path, device: str) -> None:
    """The sweep's heatmaps or curves, redrawn in the report's style, and its lowest-cost member."""
    r = report.record
    assert isinstance(r, SweepRecord)
    grid = SweepPlan.from_dict(r.grid)
    table = read_table(folder / "sweep.csv")
    for metric, name in FILES.items():
        if metric == "cost" and not table.has_cost:
            continue
        add_figure(sweep_figure(grid, table, metric), out, name, f"{METRICS[metric].capitalize()} over the sweep.", report)
    if r.best:
        best = r.best
        report.notes.append("lowest cost: member " + str(best["member"]) + ", " +
                            ", ".join(f"{k}={best[k]:.6g}" for k in (*PARAM_NAMES, "cost") if k in best))


def fields_part(report: Report, out: Path, store: Path, ds: Any, w: Any) -> None:
    """``fields.png``: the stored fields ``ds`` in window ``w`` and the cut row at every stored lap."""
    from .fields_view import fields_figure

    row = int(getattr(report.record, "cut_row", ds.sizes["y"] // 2))
    row = row if w.y0 <= row < w.y1 else (w.y0 + w.y1) // 2
    state = "" if ds.attrs.get("complete") else " (incomplete: the run was interrupted)"
    add_figure(fields_figure(ds, w, row), out, "fields.png",
          f"Height fields from {store}{state}: {ds.sizes['lap']} laps stored every {ds.attrs['fields_every']}.", report)
