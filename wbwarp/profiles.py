"""Measured track profiles: reading the lab files and resampling onto the model grid.

A profile file holds an optional header line, then two columns per line: the
position ``x`` in metres and the surface height in millimetres, separated by a tab,
a comma or whitespace. The thesis code removes the mean height and interpolates the
profile linearly onto a uniform grid starting at the first sample; so does
:func:`resample_profile`, in the same order of floating-point operations.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .defaults import check_cells, check_dx
from .errors import InputError, excerpt, ref, where
from .input_files import read_regular_file

#: A profile file is at most this large (the lab's are about 100 KiB)...
MAX_PROFILE_BYTES = 64 * 2**20
#: ... and its lines at most this long (the lab's are under 30 characters).
MAX_LINE_CHARS = 1000
#: A track longer than this (m) means the positions are not in metres.
MAX_SPAN_M = 1000.0
#: Samples sparser than this many grid cells mean the positions are not in metres.
MAX_SPACING_CELLS = 50.0


@dataclass(frozen=True)
class MeasuredProfile:
    """A profile as read from a file.

    Attributes:
        path: the file it came from (for error messages).
        x_m: sample positions in metres, strictly increasing, float64.
        z_mm: surface heights in millimetres, float64, same length as ``x_m``.
    """

    path: Path
    x_m: np.ndarray
    z_mm: np.ndarray

    @property
    def span_mm(self) -> float:
        """Distance from the first to the last sample, in millimetres."""
        return float(self.x_m[-1] * 1000 - self.x_m[0] * 1000)


def _read_text(path: Path) -> str:
    """Return the file's text with line endings normalised to ``\\n`` (at most
    :data:`MAX_PROFILE_BYTES`, regular files only)."""
    data = read_regular_file(path, MAX_PROFILE_BYTES, "profile file")
    text = data.decode("utf-8-sig", errors="replace")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _split_numbers(line: str) -> tuple[float, float] | None:
    """Parse ``"x<sep>z"`` (tab, comma or whitespace); ``None`` if not two numbers."""
    fields = line.replace(",", " ").split()
    if len(fields) != 2:
        return None
    try:
        return float(fields[0]), float(fields[1])
    except ValueError:
        return None


def _has_number(line: str) -> bool:
    """Whether any field of ``line`` is a number (then it is data, not a header)."""
    for field in line.replace(",", " ").replace(";", " ").split():
        try:
            float(field)
            return True
        except ValueError:
            continue
    return False


def _parse_rows(path: Path, lines: list[str]) -> tuple[list[float], list[float]]:
    """Parse the lines into x (m) and z (mm) lists; a non-numeric first line is a header."""
    xs: list[float] = []
    zs: list[float] = []
    for lineno, line in enumerate(lines, start=1):
        if len(line) > MAX_LINE_CHARS:
            raise InputError(f"{where(path, lineno)}: line of {len(line)} characters, more than a profile line "
                             f"can be ({MAX_LINE_CHARS}): {excerpt(line)}")
        pair = _split_numbers(line)
        if pair is None:
            if lineno == 1 and not _has_number(line):
                continue  # header line
            raise InputError(
                f"{where(path, lineno)}: expected 2 numbers (x in m, height in mm), got {excerpt(line.strip(), quote=True)}"
            )
        if not (math.isfinite(pair[0]) and math.isfinite(pair[1])):
            raise InputError(f"{where(path, lineno)}: value is not finite, got {excerpt(line.strip(), quote=True)}")
        xs.append(pair[0])
        zs.append(pair[1])
    return xs, zs


def _check_increasing(path: Path, x_m: np.ndarray, first_data_line: int) -> None:
    """Refuse positions that do not strictly increase, naming the offending line."""
    bad = np.flatnonzero(np.diff(x_m) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise InputError(
            f"{where(path, first_data_line + i)}: x must increase strictly, "
            f"got {float(x_m[i])!r} m after {float(x_m[i - 1])!r} m"
        )


def read_profile(path: str | Path) -> MeasuredProfile:
    """Read a two-column profile file (x in m, height in mm).

    The first line may be a text header. Windows line endings and blank lines at the
    end are accepted. Any problem raises :class:`InputError` naming ``path:line``.
    """
    path = Path(path)
    lines = _read_text(path).split("\n")  # not splitlines(): keeps line numbers exact
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise InputError(f"{path}: file is empty")
    xs, zs = _parse_rows(path, lines)
    if len(xs) < 2:
        raise InputError(f"{path}: need at least 2 data points, got {len(xs)}")
    x_m = np.array(xs, dtype=np.float64)
    header_lines = len(lines) - len(xs)  # 1 with a header line, else 0
    _check_increasing(path, x_m, first_data_line=header_lines + 1)
    span_m = float(x_m[-1] - x_m[0])
    if not span_m <= MAX_SPAN_M:
        raise InputError(f"{path}: x spans {span_m:.6g} m, implausible for a track: x must be in metres "
                         "(is it in mm?)")
    return MeasuredProfile(path=path, x_m=x_m, z_mm=np.array(zs, dtype=np.float64))


def _largest_nx(span_mm: float, dx_mm: float) -> int:
    """The largest number of cells of ``dx_mm`` whose grid fits in ``span_mm``."""
    n = int(span_mm // dx_mm) + 1
    while n > 1 and (n - 1) * dx_mm > span_mm:
        n -= 1
    return n


def resample_profile(profile: MeasuredProfile, nx: int, dx_mm: float = 1.0) -> np.ndarray:
    """Return the mean-removed heights (mm) at ``x = k*dx_mm``, k = 0..nx-1, shape (nx,).

    Exactly the thesis code's steps: subtract the mean of the raw heights, shift x
    (converted to mm) to start at 0, and interpolate linearly. A profile shorter
    than the grid is refused rather than extrapolated, and so is one sampled more than
    :data:`MAX_SPACING_CELLS` cells apart (its x is not in metres).
    """
    check_cells(nx)
    check_dx(dx_mm)
    with np.errstate(over="ignore", invalid="ignore"):
        z = profile.z_mm - np.mean(profile.z_mm)
    if not np.all(np.isfinite(z)):
        raise InputError(f"{profile.path}: heights too large (the mean-removed heights overflow float64)")
    x_mm = profile.x_m * 1000 - np.min(profile.x_m) * 1000
    need_mm = (nx - 1) * dx_mm
    if need_mm > x_mm[-1]:
        raise InputError(
            f"{profile.path}: profile covers {x_mm[-1]:.1f} mm but a grid of nx={nx} cells "
            f"of {dx_mm:g} mm needs {need_mm:.1f} mm; use {ref('nx')} {_largest_nx(x_mm[-1], dx_mm)} or less"
        )
    spacing_mm = float(np.median(np.diff(x_mm)))
    if nx > 1 and spacing_mm > MAX_SPACING_CELLS * dx_mm:
        raise InputError(f"{profile.path}: a sample every {spacing_mm:.4g} mm for a grid of {dx_mm:g} mm cells: "
                         "x must be in metres (is it in mm?)")
    grid = np.arange(nx, dtype=np.float64) * dx_mm
    return np.interp(grid, x_mm, z).astype(np.float64, copy=False)


def load_profile(path: str | Path, nx: int, dx_mm: float = 1.0) -> np.ndarray:
    """Read a profile file and resample it onto ``nx`` cells of ``dx_mm`` mm (heights in mm)."""
    return resample_profile(read_profile(path), nx, dx_mm)


_LAP_FILE = re.compile(r"^lap(\d+)\.txt$")
_LAP_NAME = re.compile(r"^(?:lap|vuelta)[ _-]?(\d{1,6})$", re.IGNORECASE)


def lap_from_name(path: str | Path) -> int | None:
    """The lap a measured profile was taken at, from its name: ``lap20.txt``, ``Vuelta_05.csv``
    -> 20, 5; None when the name does not say."""
    m = _LAP_NAME.match(Path(path).stem)
    return int(m.group(1)) if m else None


def lap_files_beside(path: str | Path) -> dict[int, Path]:
    """Measured profiles of the same run as ``path``, by lap: ``lapNN.txt`` files in the
    folder of ``path`` and in its ``laps/`` subfolder (the lab data's layout)."""
    folder = Path(path).parent
    found: dict[int, Path] = {}
    for place in (folder, folder / "laps"):
        if place.is_dir():
            for f in sorted(place.iterdir()):
                m = _LAP_FILE.match(f.name)
                if m:
                    found.setdefault(int(m.group(1)), f)
    return found
