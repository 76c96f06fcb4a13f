"""The table of a sweep, ``sweep.csv`` (header :data:`wbwarp.studies.sweep.CSV_HEADER`), read back."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, where
from ..params import PARAM_NAMES


@dataclass(frozen=True)
class SweepTable:
    """The columns of ``sweep.csv``: ``initial`` (names) and float arrays (empty cost -> NaN)."""

    initial: list[str]
    columns: dict[str, np.ndarray]

    @property
    def has_cost(self) -> bool:
        return bool(np.isfinite(self.columns["cost"]).any())


def read_table(path: Path) -> SweepTable:
    """Read ``sweep.csv`` (see :data:`wbwarp.studies.sweep.CSV_HEADER`)."""
    with Path(path).open(newline="") as f:
        rows = list(csv.DictReader(f))
    names = [*PARAM_NAMES, "cost", "wavelength_mm", "amplitude_mm", "rms_mm"]
    try:
        columns = {n: np.array([float(r[n]) if r[n] != "" else np.nan for r in rows]) for n in names}
    except (KeyError, ValueError, TypeError):
        raise InputError(f"{where(path)}: not a sweep table (columns member,initial,L0,b,D,Q,cost,...)") from None
    return SweepTable([r["initial"] for r in rows], columns)
