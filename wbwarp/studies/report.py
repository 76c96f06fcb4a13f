"""Reports of output folders: a few PNG figures and one self-contained ``report.html``.

The kind of folder comes from its record (:func:`wbwarp.records.load_record`):
``run.json`` (simulate), ``fit.json`` (fit) or ``sweep.json`` (sweep). The report goes to
``DIR/report/`` (written under a temporary name and renamed when complete, replacing an
earlier report that wbwarp wrote, unless that one holds figures the new one lacks: then
the new one is refused and the earlier one kept). ``DIR/report/report.json`` lists the
figures and notes. A record that names a lab file (initial profile, fit targets) which
is not found from here is an error: the report cannot re-simulate the run, and says
which file is missing. Records store absolute paths, so a report can be made from any
directory:

- simulate: ``profiles.png`` (the saved cut profiles, against the measured profile of
  the same lap when the run started from a lab file and ``lapNN.txt`` files of that run
  lie beside it or in ``laps/``; lap = start lap + step), ``spectra.png`` (first and last
  saved lap), ``spacetime.png`` (lap x position, colour = height, from ``profiles.csv``),
  ``amplitude.png`` (crest-to-trough amplitude every lap, re-simulated from
  ``initial.npy`` with the recorded parameters, against the thesis model's growth table's
  column of the speed named in the initial file's path, e.g. ``2.08ms``);
- fit: ``cost_history.png``, ``positions.png`` (final particles within the bounds) and,
  for fits to lab files, the best parameters re-simulated: ``profiles.png``,
  ``spectra.png`` and ``amplitude.png`` against the targets and growth table;
- sweep: the sweep's ``cost.png`` / ``amplitude.png`` / ``wavelength.png``.

``report.html`` embeds every PNG as base64 (it opens offline and can be mailed as one
file) and lists the record's parameters in a table.
"""

from __future__ import annotations

import base64
import csv
import datetime as _dt
import html
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from .. import surfaces
from ..defaults import resolve_cut_row
from ..errors import InputError
from ..metrics.amplitude import crest_to_trough
from ..input_files import read_surface_npy
from ..output import OutputDir, is_marked_json, write_record
from ..params import PARAM_NAMES, ModelOptions, ModelParams
from ..profiles import lap_files_beside, load_profile
from ..records import RECORD_FILES, FitRecord, RunRecord, SimulateRecord, SweepRecord, load_record
from ..simulation import Simulation
from . import report_figures as figs
from .prediction_report import joint_report, validate_report
from .amplitude_growth import (
    amplitude_development,
    find_growth_table,
    load_growth_table,
    measured_development,
    speed_of,
)
from .grid import SweepGrid
from .sweep_plots import FILES, METRICS, read_table, sweep_figure

REPORT_RECORD = "report.json"
"""The report folder's record: its figures and notes (and wbwarp's marker)."""

STUDY_RECORDS = {"validate.json": "validate", "joint.json": "joint"}
"""Record files of the prediction studies (read as plain JSON, once validated) -> kind of output folder."""


class StudyRecord(dict):
    """The plain-JSON record of a ``validate`` or ``joint`` folder, read like the typed records."""

    def to_dict(self) -> dict:
        return dict(self)

RERUN_MAX_UPDATES = 2e9
"""Largest re-simulation (cells x laps) the report runs for the amplitude of every lap."""


@dataclass
class Report:
    """What a report shows: (file, caption) per figure, and notes on what was left out."""

    kind: str
    record: RunRecord
    figures: list[tuple[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def detect(folder: Path) -> tuple[str, RunRecord]:
    """The kind of output folder and its record."""
    folder = Path(folder)
    for name, kind in STUDY_RECORDS.items():
        path = folder / name
        if path.is_file():
            return kind, StudyRecord(RECORD_FILES[name].from_json(path.read_bytes(), path).to_dict())
    record = load_record(folder)
    if record.COMMAND not in BUILDERS:
        raise InputError(f"{folder}: a {record.COMMAND} folder has no report (its figures are in the folder itself); "
                         f"report takes a {', '.join(BUILDERS)} folder")
    return record.COMMAND, record


def lab_initial(record: RunRecord) -> Path | None:
    """The lab file a run started from, None for a built-in surface.

    Raises :class:`InputError` when the record names a file that is not found from here.
    """
    text = getattr(record, "initial_file", None)
    return _found(Path(text), "initial profile") if text else None


def _found(path: Path, what: str) -> Path:
    if not path.is_file():
        raise InputError(f"{path}: {what} named in the record not found from {Path.cwd()}; the report cannot "
                         "re-simulate the run (run it where the file is, or restore the file)")
    return path


def read_profiles(path: Path) -> tuple[np.ndarray, list[int], np.ndarray]:
    """``profiles.csv`` -> x (nx,) mm, the saved steps, heights (n_steps, nx) mm."""
    with Path(path).open(newline="") as f:
        rows = list(csv.reader(f))
    steps = [int(c.removeprefix("step_")) for c in rows[0][1:]]
    table = np.array(rows[1:], dtype=np.float64)
    return table[:, 0], steps, np.ascontiguousarray(table[:, 1:].T)


def growth_curve(initial: Path | None) -> tuple[np.ndarray, np.ndarray, str] | None:
    """(laps, amplitude mm, speed) of the growth table column for the initial file's speed: the thesis
    model's simulated amplitude (not a measurement), row n at lap 5 + n."""
    if initial is None:
        return None
    speed, path = speed_of(initial), find_growth_table(initial)
    if speed is None or path is None:
        return None
    table = load_growth_table(path)
    return (table.model_laps, table.column(speed), speed) if speed in table.speeds else None


def rerun(h0: np.ndarray, params: dict[str, float], options: dict[str, str], device: str, steps: int, row: int,
          dx_mm: float, keep: set[int]) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """Run one member from ``h0`` (ny, nx): steps 0..steps, amplitude (mm) at each, cut profiles at ``keep`` steps."""
    sim = Simulation(h0, ModelParams.broadcast(1, **{k: params[k] for k in PARAM_NAMES if k in params}),
                     ModelOptions(**options), device=device)
    amplitude = [float(crest_to_trough(h0[row], dx_mm))]
    kept: dict[int, np.ndarray] = {}
    for mark in sorted({s for s in keep if 0 < s <= steps} | {steps}):
        amplitude.extend(amplitude_development(sim, mark - sim.step, row, dx_mm).amplitude_mm[:, 0])
        kept[mark] = sim.profiles(row)[0].astype(np.float64)
    return np.arange(steps + 1), np.array(amplitude), kept


def _save(fig: Figure, out: Path, name: str, caption: str, report: Report) -> None:
    fig.savefig(out / name)
    report.figures.append((name, caption))


def _compare(report: Report, out: Path, initial: Path | None, x_mm: np.ndarray, dx_mm: float, laps: list[int],
             model: Mapping[int, np.ndarray], measured: Mapping[int, np.ndarray]) -> None:
    """Profiles of ``laps`` and spectra of the first and last against the measurements."""
    what = "measured (grey) where a lab profile of that lap exists" if initial else "no measurement (built-in surface)"
    _save(figs.profiles_figure(x_mm, laps, [model[lap] for lap in laps], [measured.get(lap) for lap in laps]),
          out, "profiles.png", f"Cut profiles of the model (mean removed) at lap {', '.join(map(str, laps))}; {what}.",
          report)
    ends = sorted({laps[0], laps[-1]})
    _save(figs.spectra_figure(dx_mm, ends, [model[lap] for lap in ends], [measured.get(lap) for lap in ends]),
          out, "spectra.png", f"One-sided amplitude spectra at lap {' and '.join(map(str, ends))}, model and measured.",
          report)


def _amplitude(report: Report, out: Path, initial: Path | None, model: tuple[np.ndarray, np.ndarray] | None,
               saved: tuple[np.ndarray, np.ndarray], nx: int, dx_mm: float) -> None:
    table = growth_curve(initial)
    laps = model[0] if model is not None else saved[0]
    span = list(range(int(laps.min()), int(laps.max()) + 1))
    measured = None if initial is None else measured_development(initial, span, nx, dx_mm)
    source = f", with the thesis model's growth table ({table[2]}), a simulation, not a measurement" if table else ""
    _save(figs.amplitude_figure(model, saved, table, measured), out, "amplitude.png",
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
    _save(figs.spacetime_figure(x_mm, np.array(laps), heights), out, "spacetime.png",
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
    _save(figs.cost_history_figure(history), out, "cost_history.png", "Best cost after each PSO iteration.", report)
    positions = np.asarray(r.final_positions, dtype=float)
    if r.best and positions.size:
        costs = np.array([np.inf if c is None else c for c in r.final_costs], dtype=float)
        _save(figs.positions_figure(r.fitted, r.bounds, positions, costs, r.best), out, "positions.png",
              "Particles' positions at the last iteration within the bounds (colour: cost); star: best found.", report)
    if r.synthetic or not r.best:
        report.notes.append("best fit not re-simulated: synthetic fit or no finite cost "
                            "(the fit folder has its own profile and spectrum figures)")
        return
    initial = lab_initial(r)
    targets = [(_found(p, "fit target"), lap) for p, lap in r.target_files()]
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
    grid = SweepGrid.from_dict(r.grid)
    table = read_table(folder / "sweep.csv")
    for metric, name in FILES.items():
        if metric == "cost" and not table.has_cost:
            continue
        _save(sweep_figure(grid, table, metric), out, name, f"{METRICS[metric].capitalize()} over the sweep.", report)
    if r.best:
        best = r.best
        report.notes.append("lowest cost: member " + str(best["member"]) + ", " +
                            ", ".join(f"{k}={best[k]:.6g}" for k in (*PARAM_NAMES, "cost") if k in best))


BUILDERS: dict[str, Callable[[Path, Report, Path, str], None]] = {
    "simulate": simulate_report, "fit": fit_report, "sweep": sweep_report, "validate": validate_report,
    "joint": joint_report}


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list) and value and all(isinstance(v, list) for v in value):
        return f"{len(value)} x {len(value[0])} array"
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) for v in value):
        if len(value) > 8:
            return f"{len(value)} values, {min(value):.6g} to {max(value):.6g}"
        return ", ".join(_cell(v) for v in value)
    return str(value)


def flatten(record: Any, prefix: str = "") -> list[tuple[str, str]]:
    """(dotted key, text) for every leaf of a record; long arrays summarised."""
    if isinstance(record, dict):
        return [row for k, v in record.items() for row in flatten(v, f"{prefix}{k}.")]
    if isinstance(record, list) and record and all(isinstance(v, dict) for v in record):
        return [row for i, v in enumerate(record) for row in flatten(v, f"{prefix}{i}.")]
    return [(prefix.rstrip("."), _cell(record))]


def render_html(report: Report, out: Path, source: Path) -> str:
    """The page: figures embedded as base64 PNGs, captions, notes and the parameter table."""
    title = f"wbwarp {report.kind} report: {source.name}"
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
             "figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.9em;color:#444}"
             "table{border-collapse:collapse;font-size:.85em}td{border:1px solid #ddd;padding:2px 8px;"
             "vertical-align:top}td:first-child{font-family:monospace}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>",
             f"<p>Folder <code>{html.escape(str(source))}</code>, report made "
             f"{_dt.datetime.now().isoformat(timespec='seconds')}.</p>"]
    for name, caption in report.figures:
        data = base64.b64encode((out / name).read_bytes()).decode("ascii")
        parts.append(f"<figure id=\"{html.escape(name)}\"><img alt=\"{html.escape(name)}\" "
                     f"src=\"data:image/png;base64,{data}\"><figcaption><b>{html.escape(name)}</b>: "
                     f"{html.escape(caption)}</figcaption></figure>")
    if report.notes:
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in report.notes) + "</ul>")
    parts.append("<h2>Parameters</h2><table>")
    parts.extend(f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>" for k, v in flatten(report.record.to_dict()))
    parts.append("</table></body></html>\n")
    return "\n".join(parts)


def earlier_figures(folder: Path) -> set[str]:
    """The figures of the report wbwarp wrote in ``folder`` before (empty if none)."""
    path = Path(folder) / REPORT_RECORD
    if not is_marked_json(path):
        return set()
    return {str(name) for name in json.loads(path.read_text()).get("figures", [])}


def fields_store(record: RunRecord, given: Path | None) -> Path | None:
    """The fields store of a simulate record: ``given``, else the one it wrote if still there."""
    if given is not None:
        return Path(given)
    path = (getattr(record, "fields", None) or {}).get("path")
    return Path(path) if path and Path(path).is_dir() else None


def fields_part(report: Report, out: Path, store: Path, ds: Any, w: Any) -> None:
    """``fields.png``: the stored fields ``ds`` in window ``w`` and the cut row at every stored lap."""
    from .fields_view import fields_figure

    row = int(getattr(report.record, "cut_row", ds.sizes["y"] // 2))
    row = row if w.y0 <= row < w.y1 else (w.y0 + w.y1) // 2
    state = "" if ds.attrs.get("complete") else " (incomplete: the run was interrupted)"
    _save(fields_figure(ds, w, row), out, "fields.png",
          f"Height fields from {store}{state}: {ds.sizes['lap']} laps stored every {ds.attrs['fields_every']}.", report)


def build_report(folder: Path, device: str = "auto", fields: Path | None = None, window: str | None = None) -> Report:
    """Write ``folder/report/`` (figures, ``report.html``, ``report.json``) and return what it holds.

    A simulate folder's report adds ``fields.png`` from its ``--fields`` store (or ``fields``),
    within ``window`` (``x=LO:HI,y=LO:HI`` mm).
    """
    folder = Path(folder)
    kind, record = detect(folder)
    report = Report(kind, record)
    store = fields_store(record, fields) if kind == "simulate" else None
    if fields is not None and kind != "simulate":
        raise InputError(f"--fields: only for simulate folders ({folder} is a {kind} folder)")
    if store is not None:
        from .fields_view import open_store, window_of

        ds = open_store(store)
        w = window_of(ds, window)
    style = matplotlib.rc_context(figs.STYLE)  # type: ignore[arg-type]
    dest = OutputDir(folder / "report", overwrite=True, option="report folder")
    before = earlier_figures(dest.path)
    with dest as tmp, style:
        BUILDERS[kind](folder, report, tmp, device)
        if store is not None:
            fields_part(report, tmp, store, ds, w)
        lost = before - {name for name, _ in report.figures}
        if lost:
            raise InputError(f"{dest.shown}: the earlier report has {', '.join(sorted(lost))}, which this one cannot "
                             f"make ({'; '.join(report.notes) or 'see the record'}); kept the earlier report")
        (tmp / "report.html").write_text(render_html(report, tmp, folder))
        write_record(tmp / REPORT_RECORD, {"command": "report", "kind": kind, "source": str(folder.resolve()),
                                           "figures": [name for name, _ in report.figures], "notes": report.notes})
    return report
