"""Where ``simulate --continue-from`` starts: a stored lap of a fields store, or a run's final surface.

``STORE.zarr[@LAP]`` takes the field of a wbwarp fields store at lap LAP (default: the
last stored lap); ``DIR`` (a ``simulate`` output folder) takes its ``final.npy`` at the
lap its record reached. Either way the surface, its lap and the run's grid, parameters
and options come with it, so that continuing a run for N more laps gives, bit for bit,
the surface of one run of all the laps (the model keeps no state besides the heights).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FieldError, InputError, excerpt, ref
from .records import SimulateRecord, load_record, split_store_lap


@dataclass(frozen=True)
class ContinuePoint:
    """A surface to continue from: heights (ny, nx) mm, its lap, and the run that made it."""

    heights: np.ndarray
    lap: int
    grid: dict[str, Any]
    params: dict[str, float]
    options: dict[str, str]
    source: str


def _split(text: str) -> tuple[Path, int | None]:
    """``STORE.zarr@LAP`` -> (path, lap); a path without ``@`` -> (path, None)."""
    path, lap = split_store_lap(text)
    if lap is None:
        return Path(path), None
    try:
        return Path(path), int(lap)
    except ValueError:
        raise FieldError("continue_from", excerpt(text, 80), "the lap after @ must be an integer") from None


def _from_store(path: Path, lap: int | None, given: str) -> ContinuePoint:
    import zarr

    from .fields import MARK, grid_of, is_wbwarp_store

    if not is_wbwarp_store(path):
        raise FieldError("continue_from", given, f"not a wbwarp fields store (made by `wbwarp simulate {ref('fields')}`)")
    group = zarr.open_group(path, mode="r")
    attrs = dict(group.attrs)
    if attrs.get(MARK) != 2:
        raise FieldError("continue_from", given, f"a fields store of layout {attrs.get(MARK)}; continuing needs "
                         "layout 2 (its parameters as flat attributes): write it again with this wbwarp")
    laps = np.asarray(group["lap"][:], dtype=np.int64)
    if laps.size == 0:
        raise FieldError("continue_from", given, "holds no fields (the run was interrupted before its first)")
    if lap is None:
        lap = int(laps[-1])
    where = np.flatnonzero(laps == lap)
    if where.size == 0:
        raise FieldError("continue_from", given, f"lap {lap} is not stored (stored: {laps[0]} to {laps[-1]} "
                         f"every {attrs.get('fields_every')})")
    if attrs.get("fields_codec", "").startswith("bitround"):
        raise FieldError("continue_from", given, f"the store is lossy ({ref('fields_keepbits')} "
                         f"{attrs.get('fields_keepbits')}); continue from a lossless store or a run folder")
    nx, ny, dx_mm = grid_of(attrs)
    heights = np.asarray(group["height"][int(where[0])])
    params = {k.removeprefix("params_"): float(v) for k, v in attrs.items() if k.startswith("params_")}
    options = {k.removeprefix("options_"): str(v) for k, v in attrs.items() if k.startswith("options_")}
    return ContinuePoint(heights, lap, {"nx": nx, "ny": ny, "dx_mm": dx_mm}, params, options,
                         f"continued from {path.resolve()} at lap {lap}")


def _from_folder(folder: Path, given: str) -> ContinuePoint:
    record = load_record(folder)
    if not isinstance(record, SimulateRecord):
        raise FieldError("continue_from", given, f"a {record.COMMAND} folder; give a simulate folder or a fields store")
    final = folder / "final.npy"
    try:
        heights = np.load(final, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InputError(f"{final}: cannot read the final surface ({excerpt(exc, 80)})") from None
    grid = record.grid or {}
    shape = (grid.get("ny"), grid.get("nx"))
    if heights.shape != shape:
        raise InputError(f"{final}: shape {heights.shape}, but the record's grid is {shape}")
    lap = int(record.start_lap) + int(record.steps_done)
    return ContinuePoint(heights, lap, dict(grid), dict(record.params), dict(record.options),
                         f"continued from {final.resolve()} at lap {lap}")


def load_continue_point(text: str) -> ContinuePoint:
    """The surface ``--continue-from TEXT`` names (see the module docstring)."""
    path, lap = _split(text)
    if path.suffix == ".zarr":
        return _from_store(path, lap, text)
    if path.is_dir() and (path / "run.json").is_file():
        return _from_folder(path, text)
    if not path.exists():
        raise FieldError("continue_from", excerpt(text, 80), "no such store or folder")
    raise FieldError("continue_from", excerpt(text, 80), "neither a fields store (DIR.zarr[@LAP]) nor a simulate "
                     "output folder (with run.json)")


def mismatches(point: ContinuePoint, params: dict[str, float], options: dict[str, str]) -> list[str]:
    """The parameters and options of this run that differ from the run continued, each as its
    setting (:func:`~wbwarp.errors.ref`), the value continued and this run's, for an error message."""
    said = []
    for name, value in point.params.items():
        if name in params and float(params[name]) != float(value):
            said.append(f"{ref(name)} {value:g} (this command: {float(params[name]):g})")
    for name, value in point.options.items():
        if name in options and str(options[name]) != str(value):
            said.append(f"{ref(name)} {value} (this command: {options[name]})")
    return said


def check_same_grid(point: ContinuePoint, nx: int | None, ny: int | None, dx_mm: float,
                    start_lap: int | None) -> None:
    """Refuse a grid or start lap given for a continued run (None: not given) that is not the run's."""
    for name, given in (("nx", nx), ("ny", ny)):
        if given is not None and given != point.grid[name]:
            raise FieldError(name, given, f"the run continued has {name} {point.grid[name]} (drop {ref(name)})")
    if dx_mm != point.grid["dx_mm"]:
        raise FieldError("dx_mm", f"{dx_mm:g}", f"the run continued has dx_mm {point.grid['dx_mm']:g} "
                         f"(give {ref('dx_mm')} {point.grid['dx_mm']:g})")
    if start_lap is not None and start_lap != point.lap:
        raise FieldError("start_lap", start_lap, f"the surface continued from is lap {point.lap} (drop {ref('start_lap')})")


def check_same_model(point: ContinuePoint, params: dict[str, float], options: dict[str, str]) -> None:
    """Refuse continuing with other parameters or options than the run continued (:func:`mismatches`)."""
    differ = mismatches(point, params, options)
    if differ:
        raise InputError(f"{ref('continue_from')}: the run continued ({point.source}) used {', '.join(differ)}; give "
                         f"the same model options to continue it (or {ref('initial')} for a new run)")
