"""Ripple amplitude over laps: simulated (every lap) and measured (table and profiles).

The amplitude is the thesis's crest-to-trough amplitude
(:func:`wbwarp.metrics.amplitude.crest_to_trough`, mm), with the RMS height (mm) beside
it. :func:`amplitude_development` records both for every member after every lap while
copying only the cut rows (M, nx) to the host, never the whole field (M, ny, nx): the
reduction to one row per member happens on the device.

The growth table ``amplitude_growth.csv`` is NOT a measurement: it is the thesis
model's own simulated amplitude (its Fig. 8 workbook). Its ``lap`` column counts model
steps n = 1..150 from the lap-5 surface, so row n is lap 5 + n
(:attr:`GrowthTable.model_laps`); there is one column of amplitude (mm) per wheel
speed, named like the speed folders (``2.08ms``). :func:`load_growth_table` reads it.
Measured amplitudes come from the lab profiles themselves (:func:`measured_development`).
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, where
from ..metrics.amplitude import crest_to_trough
from ..metrics.spectra import rms
from ..profiles import lap_files_beside, load_profile
from ..simulation import Simulation

GROWTH_TABLE = "amplitude_growth.csv"
"""File name of the measured growth table in a lab data folder."""

_SPEED = re.compile(r"^(\d+(?:\.\d+)?)ms$")


@dataclass(frozen=True)
class Development:
    """Amplitude and RMS (mm) of every member after each recorded lap.

    ``steps``: (n,) the simulation step after each record (1, 2, ... from where it began);
    ``amplitude_mm`` and ``rms_mm``: (n, M).
    """

    steps: np.ndarray
    amplitude_mm: np.ndarray
    rms_mm: np.ndarray


def amplitude_development(sim: Simulation, laps: int, row: int | None = None, dx_mm: float = 1.0) -> Development:
    """Step ``sim`` ``laps`` times, recording crest-to-trough amplitude and RMS after each lap.

    ``row``: the cut row (default ny // 2); ``dx_mm``: cell width (mm). Only the cut
    profiles (M, nx) leave the device, once per lap. Returns arrays of shape (laps, M).
    """
    if laps < 0:
        raise InputError(f"laps {laps}: must be >= 0")
    steps = np.empty(laps, dtype=np.int64)
    amplitude = np.empty((laps, sim.members))
    spread = np.empty((laps, sim.members))
    for i in range(laps):
        sim.run(1)
        cut = sim.profiles(row).astype(np.float64)
        steps[i] = sim.step
        amplitude[i] = crest_to_trough(cut, dx_mm)
        spread[i] = rms(cut)
    return Development(steps, amplitude, spread)


GROWTH_TABLE_START_LAP = 5
"""Lap of the surface the growth table's simulations start from (its step 0)."""


@dataclass(frozen=True)
class GrowthTable:
    """The thesis model's simulated amplitude (mm) per model step (rows) and speed (columns).

    ``laps``: the file's ``lap`` column, which counts model steps (1..150).
    """

    laps: np.ndarray
    speeds: tuple[str, ...]
    amplitude_mm: np.ndarray

    @property
    def model_laps(self) -> np.ndarray:
        """The lap each row describes: the start lap 5 plus the step count."""
        return GROWTH_TABLE_START_LAP + self.laps

    def at_lap(self, speed: str, lap: int) -> float:
        """The table's (model) amplitude (mm) of ``speed`` after lap ``lap`` (NaN if absent)."""
        rows = np.flatnonzero(self.model_laps == lap)
        return float(self.column(speed)[rows[0]]) if rows.size and speed in self.speeds else float("nan")

    def column(self, speed: str) -> np.ndarray:
        """The amplitudes (mm) of one speed (``"2.08ms"``), one per lap of :attr:`laps`."""
        if speed not in self.speeds:
            raise InputError(f"growth table: no column {speed!r} (it has {', '.join(self.speeds)})")
        return self.amplitude_mm[:, self.speeds.index(speed)]


def load_growth_table(path: str | Path) -> GrowthTable:
    """Read ``amplitude_growth.csv``: a ``lap`` (model step) column, then one amplitude column (mm) per speed."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows or not rows[0] or rows[0][0].strip() != "lap" or len(rows[0]) < 2:
        raise InputError(f"{where(path, 1)}: expected a header 'lap,<speed>ms,...'")
    speeds = tuple(s.strip() for s in rows[0][1:])
    laps: list[int] = []
    values: list[list[float]] = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(speeds) + 1:
            raise InputError(f"{where(path, lineno)}: expected {len(speeds) + 1} fields, got {len(row)}")
        try:
            laps.append(int(row[0]))
            values.append([float(v) for v in row[1:]])
        except ValueError:
            raise InputError(f"{where(path, lineno)}: expected a lap number and amplitudes in mm") from None
    if not laps:
        raise InputError(f"{path}: no data rows")
    return GrowthTable(np.array(laps), speeds, np.array(values))


def speed_of(path: str | Path) -> str | None:
    """The wheel speed folder named in ``path`` (``.../2.08ms/lap05.txt`` -> ``"2.08ms"``)."""
    for part in reversed(Path(path).parts):
        if _SPEED.match(part):
            return part
    return None


def speed_value(name: str) -> float:
    """``"2.08ms"`` -> 2.08 (m/s)."""
    match = _SPEED.match(name)
    if match is None:
        raise InputError(f"{name!r}: not a speed folder name like 2.08ms")
    return float(match.group(1))


def find_growth_table(profile: Path) -> Path | None:
    """The growth table of the lab folder holding ``profile`` (searched up to three levels up)."""
    for folder in list(Path(profile).parents)[:3]:
        if (folder / GROWTH_TABLE).is_file():
            return folder / GROWTH_TABLE
    return None


def measured_development(initial: Path, laps: list[int], nx: int, dx_mm: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Crest-to-trough amplitude (mm) of the measured profiles of ``laps`` that exist beside ``initial``.

    Each profile is resampled onto ``nx`` cells of ``dx_mm`` as the simulations are.
    Returns (laps found, amplitudes), both (n,).
    """
    beside = lap_files_beside(initial)
    found = [(lap, beside.get(lap)) for lap in laps]
    pairs = [(lap, float(crest_to_trough(load_profile(p, nx, dx_mm), dx_mm))) for lap, p in found if p is not None]
    return np.array([p[0] for p in pairs], dtype=np.int64), np.array([p[1] for p in pairs])
