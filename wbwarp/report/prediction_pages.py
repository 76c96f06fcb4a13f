"""Report pages of the prediction studies, ``wbwarp validate`` and ``wbwarp joint`` folders (used by :mod:`.build`).

- validate: ``heldout_profiles.png`` and ``heldout_spectra.png`` (the measured held-out
  lap against each model variant's prediction, trained with the first objective, and the
  thesis's parameters), ``costs.png`` (training and held-out cost per speed and
  candidate), ``objectives.png`` (the training objectives compared by held-out cost);
- joint: ``law.png`` (each law against wheel speed with the per-speed free fits as
  points, and the cost per speed), ``amplitude_speed.png`` (amplitude at the target lap:
  measured, free fits, laws, onset shaded), ``joint_profiles.png`` and
  ``joint_spectra.png`` (target lap, measured against the free fit and each law).

Both read the folder's record and its ``.npz`` of profiles; nothing is re-simulated.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..studies.joint import onset_answer
from ..studies.validate import ALL_OBJECTIVES, THESIS
from . import prediction_figures as figs
from .contents import Report, add_figure


def _npz(folder: Path, name: str) -> dict[str, np.ndarray]:
    path = folder / name
    if not path.is_file():
        raise InputError(f"{path}: missing (the folder's profiles; rerun the command that made {folder})")
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def validate_report(folder: Path, report: Report, out: Path, device: str) -> None:
    """Held-out comparison, costs and objectives of a ``wbwarp validate`` folder."""
    r = report.record
    rows: list[dict[str, Any]] = r["rows"]
    data = _npz(folder, "heldout.npz")
    speeds = [s["speed"] for s in r["speeds"]]
    lap, dx, nx = int(r["heldout_lap"]), float(r["grid"]["dx_mm"]), int(r["grid"]["nx"])
    first = r["objectives"][0]
    thesis = [m for m in dict.fromkeys(row["model"] for row in rows) if m.startswith(THESIS)]
    shown = [(v, first) for v in r["variants"]] + [(m, "") for m in thesis[:1]]
    predicted: dict[str, np.ndarray] = {}
    for model, objective in shown:
        z = np.full((len(speeds), nx), np.nan)
        for row in rows:
            if row["model"] == model and row["objective"] == objective:
                z[speeds.index(row["speed"])] = data["predicted"][speeds.index(row["speed"]), row["candidate"]]
        if np.isfinite(z).any():
            predicted[f"{model} ({objective})" if objective else model] = z
    x_mm = np.arange(nx) * dx
    add_figure(figs.heldout_profiles_figure(x_mm, speeds, lap, data["measured"], predicted), out, "heldout_profiles.png",
          f"Lap {lap}, never fitted: measured profile against the prediction of each model variant fitted to laps "
          f"{', '.join(map(str, r['train_laps']))} with the {first} objective, and of the thesis's parameters.", report)
    add_figure(figs.heldout_spectra_figure(dx, speeds, lap, data["measured"], predicted), out, "heldout_spectra.png",
          f"One-sided amplitude spectra of lap {lap}: measured and predicted.", report)
    labels = list(dict.fromkeys((row["model"], row["objective"]) for row in rows
                                if row["objective"] in ("", first)))
    train = np.full((len(speeds), len(labels)), np.nan)
    held = np.full_like(train, np.nan)
    for row in rows:
        key = (row["model"], row["objective"])
        if key in labels:
            s, k = speeds.index(row["speed"]), labels.index(key)
            train[s, k], held[s, k] = row[f"train_{first}"], row[f"heldout_{first}"]
    names = [f"{m} ({o})" if o else m for m, o in labels]
    add_figure(figs.cost_bars_figure(speeds, names, train, held, first), out, "costs.png",
          f"{first} cost on the training laps and on the held-out lap {lap}, per speed, for each fit, the thesis's "
          "parameters and pure creep (b = 0).", report)
    summary = r["objective_summary"]
    add_figure(figs.objectives_figure([f"{s['objective']} / {s['model']}" for s in summary],
                                 {o: np.array([s[f"heldout_{o}"] for s in summary]) for o in ALL_OBJECTIVES},
                                 np.array([s["amplitude_abs_error_mm"] for s in summary])),
          out, "objectives.png", f"Each (training objective / model) by its held-out lap-{lap} cost under every "
          "objective, summed over the speeds, and the mean absolute error of the predicted amplitude.", report)
    spread = [row["seed_spread"] for row in rows if row.get("seed_spread") is not None]
    if spread:
        report.notes.append(f"seed spread of the fits' best training costs: up to {100 * max(spread):.2g} % "
                            f"({len(r['fit_budget']['seeds'])} seeds)")
    creep = [row for row in rows if row.get("fit_source") == "pure creep"]
    if creep:
        report.notes.append("pure creep (b = 0) beat the PSO seeds for: " +
                            ", ".join(f"{row['speed']} {row['model']} ({row['objective']})" for row in creep))


def joint_report(folder: Path, report: Report, out: Path, device: str) -> None:
    """The law against speed, amplitudes and target-lap comparison of a ``wbwarp joint`` folder."""
    r = report.record
    rows: list[dict[str, Any]] = r["rows"]
    data = _npz(folder, "profiles.npz")
    models: list[str] = r["models"]
    speeds_ms = np.array([row["speed_ms"] for row in rows])
    names = ["L0", *r["shared"]]
    col = {m: {n: np.array([row.get(f"{m}_{n}", np.nan) for row in rows]) for n in names} for m in models}
    laws = [c for c in r["comparison"] if "a0" in c]
    grid = np.linspace(speeds_ms.min(), speeds_ms.max(), 200)
    curves = {c["model"]: (grid, c["a0"] + c["a1"] * grid ** c["power"]) for c in laws}
    costs = {m: np.array([row[f"{m}_cost"] for row in rows]) for m in models}
    add_figure(figs.law_figure(speeds_ms, col["free"], {c["model"]: col[c["model"]] for c in laws}, curves, costs),
          out, "law.png", "Each law against wheel speed (lines; L0 = a0 + a1 v^p, the other parameters shared) with "
          "the per-speed free fits as points, and the cost of each speed under each model.", report)
    lap = int(r["target_lap"])
    amps = {"measured": np.array([row["amplitude_data_mm"] for row in rows]),
            **{m: np.array([row[f"{m}_amplitude_mm"] for row in rows]) for m in models}}
    add_figure(figs.amplitude_speed_figure(speeds_ms, amps, lap), out, "amplitude_speed.png",
          f"Crest-to-trough amplitude (the thesis's metric) at lap {lap} against speed: measured, free fits and laws; "
          "the onset band shaded.", report)
    speeds = [row["speed"] for row in rows]
    predicted = {m: data["predicted"][:, j] for j, m in enumerate(models)}
    nx, dx = int(r["grid"]["nx"]), float(r["grid"]["dx_mm"])
    add_figure(figs.heldout_profiles_figure(np.arange(nx) * dx, speeds, lap, data["measured"], predicted), out,
          "joint_profiles.png", f"Lap {lap} per speed: measured against the free fit and each law.", report)
    add_figure(figs.heldout_spectra_figure(dx, speeds, lap, data["measured"], predicted), out, "joint_spectra.png",
          f"One-sided amplitude spectra at lap {lap}: measured, free fit and each law.", report)
    best = min(r["comparison"], key=lambda c: c["aic"])
    report.notes.append(f"lowest AIC: {best['model']} (k = {best['k']}); {r['likelihood']}")
    onset = onset_answer(speeds_ms, {"data": amps["measured"], **{m: amps[m] for m in models}})
    report.notes.append(f"onset criterion (recomputed from the amplitudes): {onset['criterion']}")
    for source, s in onset.items():
        if isinstance(s, dict) and "reproduces_onset" in s:
            report.notes.append(f"onset, {source}: amplitude {s['below_mm']:.3g} mm below, {s['above_mm']:.3g} mm "
                                f"above (measured {onset['data']['below_mm']:.3g} / {onset['data']['above_mm']:.3g}); "
                                f"reproduces the onset: {s['reproduces_onset']}")
