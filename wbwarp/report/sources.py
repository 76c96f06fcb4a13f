"""What a report reads from an output folder: its kind and record, the lab files and tables it names.

The kind comes from the folder's record (:func:`wbwarp.records.load_record`): ``run.json``
(simulate), ``fit.json`` (fit), ``sweep.json`` (sweep), or the plain JSON record of a
prediction study (:data:`STUDY_RECORDS`: ``validate.json``, ``joint.json``). Records store
absolute paths; a lab file they name that is not found from here is an error, since the
report cannot re-simulate the run without it.
"""

from __future__ import annotations

import csv
from collections.abc import Collection
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..records import RECORD_FILES, RunRecord, load_record
from ..studies.amplitude_growth import find_growth_table, load_growth_table, speed_of

STUDY_RECORDS = {"validate.json": "validate", "joint.json": "joint"}
"""Record files of the prediction studies (read as plain JSON, once validated) -> kind of output folder."""


class StudyRecord(dict):
    """The plain-JSON record of a ``validate`` or ``joint`` folder, read like the typed records."""

    def to_dict(self) -> dict:
        return dict(self)


def detect(folder: Path, kinds: Collection[str]) -> tuple[str, RunRecord | StudyRecord]:
    """The kind of output folder and its record; ``kinds``: the kinds of folder that have a report."""
    folder = Path(folder)
    for name, kind in STUDY_RECORDS.items():
        path = folder / name
        if path.is_file():
            return kind, StudyRecord(RECORD_FILES[name].from_json(path.read_bytes(), path).to_dict())
    record = load_record(folder)
    if record.COMMAND not in kinds:
        raise InputError(f"{folder}: a {record.COMMAND} folder has no report (its figures are in the folder itself); "
                         f"report takes a {', '.join(kinds)} folder")
    return record.COMMAND, record


def lab_initial(record: RunRecord) -> Path | None:
    """The lab file a run started from, None for a built-in surface.

    Raises :class:`InputError` when the record names a file that is not found from here.
    """
    text = getattr(record, "initial_file", None)
    return found(Path(text), "initial profile") if text else None


def found(path: Path, what: str) -> Path:
    """``path`` of a lab file (``what`` it is) named in the record; :class:`InputError` if it is not found from here."""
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


def fields_store(record: RunRecord, given: Path | None) -> Path | None:
    """The fields store of a simulate record: ``given``, else the one it wrote if still there."""
    if given is not None:
        return Path(given)
    path = (getattr(record, "fields", None) or {}).get("path")
    return Path(path) if path and Path(path).is_dir() else None
