"""Refusing, before anything is allocated, a run whose grid, memory or time cannot be had.

The grid of a run (:func:`checked_grid`), the surfaces of a batch of ``members`` members in
the device's and the host's memory (:func:`check_run_size`) and its laps in a sane time
(:func:`check_laps_time`); each refusal is one line naming the settings (:func:`wbwarp.errors.ref`).
Warp is imported only when a run's memory is checked.
"""

from __future__ import annotations

import math

from .defaults import check_grid
from .errors import FieldError, InputError, ref
from .grid import Grid
from .memory import check_host_memory, check_run_time
from .params import ModelOptions

MIN_NX = 2
"""Fewest cells along x: the spectra and the crest-to-trough filter need at least 2."""
SURFACE_COPIES = 6
"""Host copies of one (ny, nx) float64 surface a run makes besides its batch (building it, its
temporaries, the initial and final surfaces saved)."""


def checked_grid(nx: int, ny: int, dx_mm: float) -> Grid:
    """The grid of ``nx`` x ``ny`` cells of ``dx_mm`` mm, refused when too short or not a finite length."""
    if nx < MIN_NX:
        raise FieldError("nx", nx, f"must be >= {MIN_NX}")
    nx, ny, dx_mm = check_grid(nx, ny, dx_mm)
    if not math.isfinite(nx * dx_mm * 2):
        raise FieldError("dx_mm", f"{dx_mm:g}", f"the track, nx x dx = {nx} x {dx_mm:g} mm, is not a finite length")
    return Grid(nx, ny, dx_mm)


def check_run_size(grid: Grid, members: int, options: ModelOptions, device: str) -> None:
    """Refuse a run of ``members`` surfaces of ``grid`` on ``device`` (resolved, e.g. ``cpu``)
    that cannot fit: 32-bit indexing, the device's free memory and the host's."""
    from .simulation import (  # imports Warp: only when a run is checked
        check_fits,
        state_bytes,
    )

    shape = (int(members), grid.ny, grid.nx)
    what = f"{ref('nx')} {grid.nx} {ref('ny')} {grid.ny}" + (f" with {members} members" if members > 1 else "")
    try:
        check_fits(shape, options, device)
    except InputError as exc:
        raise InputError(f"{what}: {exc}") from None
    cells = grid.ny * grid.nx
    real = 4 if options.dtype == "float32" else 8
    host = cells * 8 * SURFACE_COPIES + members * cells * (8 + real)
    if device == "cpu":
        host += state_bytes(shape, options.dtype, options.landing)
    check_host_memory(host, what)


def check_laps_time(grid: Grid, members: int, laps: int, device: str, setting: str) -> None:
    """Refuse ``laps`` laps of ``members`` surfaces of ``grid`` that cannot end in a sane time
    (:func:`wbwarp.memory.check_run_time`); ``setting`` names what set the laps."""
    what = f"{setting} ({laps} laps of {members} x {grid.ny} x {grid.nx} cells)"
    check_run_time(float(laps) * members * grid.ny * grid.nx, device, what)
