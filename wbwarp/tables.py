"""The CSV tables of the speeds, validate and joint studies (``speeds.csv``, ``validate.csv``, ``joint.csv``)."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def csv_cell(value: Any) -> str:
    """One CSV cell: a missing value (None or NaN) as empty, a bool as ``true``/``false``, an integer
    or text as is, a float as its repr."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (str, int, np.integer)):
        return str(value)
    number = float(value)
    return "" if math.isnan(number) else repr(number)


def write_rows(path: Path, rows: list[dict], columns: Sequence[str] | None = None) -> None:
    """``rows`` as CSV: ``columns`` (default: every key, first seen first), cells by :func:`csv_cell`."""
    columns = list(columns) if columns is not None else list(dict.fromkeys(k for r in rows for k in r))
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([csv_cell(r.get(c)) for c in columns])
