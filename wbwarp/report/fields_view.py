"""Reading a fields store (``simulate --fields``) for reports and recordings.

A window ``x=LO:HI,y=LO:HI`` (mm, half-open, either part optional) picks the cells shown;
only the chunks it touches are read. :func:`record_fields` writes a Rerun recording of
the window at full resolution for every stored lap; :func:`fields_figure` draws the
window at three laps beside the space-time diagram of one row at every stored lap.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..errors import FieldError, excerpt, ref
from ..fields import MARK, grid_of, is_wbwarp_store

MAX_PIXELS = 2048
"""Largest side (cells) of a field drawn in a figure; larger windows are drawn every k-th cell."""


def open_store(path: Path) -> Any:
    """The store as an ``xarray.Dataset`` (lazy), refusing anything wbwarp did not write."""
    path = Path(path)
    if not is_wbwarp_store(path):
        raise FieldError("fields", path, f"not a wbwarp fields store (made by `wbwarp simulate {ref('fields')}`)")
    import xarray as xr

    ds = xr.open_zarr(path, chunks=None)  # lazy without dask: no scheduler is involved
    if ds.attrs.get(MARK) not in (1, 2) or "height" not in ds:
        raise FieldError("fields", path, f"a fields store of another layout version ({ds.attrs.get(MARK)})")
    if ds.sizes["lap"] == 0:
        raise FieldError("fields", path, "holds no fields (the run was interrupted before its first)")
    return ds


@dataclass(frozen=True)
class Window:
    """Cell ranges [y0, y1) x [x0, x1) of a field."""

    y0: int
    y1: int
    x0: int
    x1: int

    @property
    def cells(self) -> int:
        return (self.y1 - self.y0) * (self.x1 - self.x0)


def parse_window(text: str | None, ny: int, nx: int, dx_mm: float) -> Window:
    """``"x=0:500,y=10:20"`` (mm) -> the cells whose positions lie in those half-open ranges."""
    bounds = {"y": (0, ny), "x": (0, nx)}
    if text:
        for item in text.split(","):
            name, sep, span = item.strip().partition("=")
            lo_s, colon, hi_s = span.partition(":")
            if name not in bounds or not sep or not colon:
                raise FieldError("window", text, "expected x=LO:HI,y=LO:HI in mm (either part)")
            try:
                lo, hi = float(lo_s), float(hi_s)
            except ValueError:
                raise FieldError("window", text, f"{name} bounds must be numbers (mm)") from None
            n = nx if name == "x" else ny
            if not (np.isfinite(lo) and np.isfinite(hi)):
                raise FieldError("window", excerpt(text), f"{name} bounds must be finite numbers (mm)")
            a, b = max(0, int(np.ceil(lo / dx_mm))), min(n, int(np.ceil(hi / dx_mm)))
            if b <= a:
                raise FieldError("window", text, f"{name}={lo_s}:{hi_s} mm holds no cell of the field "
                                 f"(0 to {n * dx_mm:g} mm)")
            bounds[name] = (a, b)
    return Window(*bounds["y"], *bounds["x"])


def window_of(ds: Any, text: str | None) -> Window:
    nx, ny, dx_mm = grid_of(ds.attrs)
    return parse_window(text, ny, nx, dx_mm)


def field_at(ds: Any, index: int, w: Window) -> np.ndarray:
    """The window (ny, nx) of the ``index``-th stored field, mm."""
    return np.asarray(ds.height[index, w.y0:w.y1, w.x0:w.x1].values)


def record_fields(ds: Any, w: Window, rrd: Path, cut_row: int | None = None) -> int:
    """A Rerun recording of the window at every stored lap, full resolution; returns the frames logged.

    ``cut_row`` (a row of the whole field) is the profile row when inside the window,
    else the window's middle row.
    """
    from ..viz import Recorder

    dx = grid_of(ds.attrs)[2]
    row = cut_row - w.y0 if cut_row is not None and w.y0 <= cut_row < w.y1 else (w.y1 - w.y0) // 2
    laps = ds.lap.values
    with Recorder(rrd, max_cells=max(1, w.cells), dx_mm=dx, start_lap=0, command="report") as recorder:
        for k, lap in enumerate(laps):
            recorder.log_surface_frame(int(lap), field_at(ds, k, w)[None], row)
    return len(laps)


def _exists(rrd: Path) -> FieldError:
    return FieldError("rrd", rrd, "exists (wbwarp report does not replace it)")


def check_new_recording(rrd: Path) -> None:
    """Refuse a recording path that is not a new ``.rrd`` file in an existing folder."""
    if rrd.suffix != ".rrd":
        raise FieldError("rrd", rrd, "the file name must end in .rrd")
    if rrd.exists() or rrd.is_symlink():
        raise _exists(rrd)
    if not rrd.parent.is_dir():
        raise FieldError("rrd", rrd, f"the folder {rrd.parent} does not exist")


def write_recording(store: Path, window: str | None, rrd: Path, cut_row: int | None = None) -> str:
    """Write the Rerun recording ``rrd`` of the stored fields in ``window`` (:func:`record_fields`), under a
    temporary name, then linked into place; a one-line summary. ``rrd`` must be new
    (:func:`check_new_recording`), and is never replaced: the link fails if anything appeared there meanwhile."""
    import os

    from ..output import new_sibling

    check_new_recording(Path(rrd))
    ds = open_store(store)
    w = window_of(ds, window)
    tmp = new_sibling(rrd, "tmp")
    try:
        frames = record_fields(ds, w, tmp, cut_row)
        try:
            os.link(tmp, rrd)
        except FileExistsError:
            raise _exists(rrd) from None
    finally:
        tmp.unlink(missing_ok=True)
    return f"{frames} fields of {w.y1 - w.y0} x {w.x1 - w.x0} cells at full resolution in {rrd}"


def fields_figure(ds: Any, w: Window, row: int) -> Figure:
    """The window at the first, middle and last stored lap, and row ``row`` at every stored lap."""
    dx = grid_of(ds.attrs)[2]
    laps = ds.lap.values
    picks = sorted({0, len(laps) // 2, len(laps) - 1})
    step = max(1, -(-max(w.y1 - w.y0, w.x1 - w.x0) // MAX_PIXELS))
    frames = [field_at(ds, k, w)[::step, ::step] for k in picks]
    lo = min(float(np.nanmin(f)) for f in frames)
    hi = max(float(np.nanmax(f)) for f in frames)
    fig = Figure(figsize=(3.2 * len(picks) + 3.6, 3.4), layout="constrained")
    axes = fig.subplots(1, len(picks) + 1, squeeze=False)[0]
    extent = (w.x0 * dx, w.x1 * dx, w.y1 * dx, w.y0 * dx)
    for ax, k, f in zip(axes, picks, frames):
        image = ax.imshow(f, extent=extent, vmin=lo, vmax=hi, cmap="viridis", aspect="auto", interpolation="nearest")
        ax.set_title(f"lap {int(laps[k])}")
        ax.set_xlabel("x (mm)")
        ax.grid(False)
    axes[0].set_ylabel("y (mm)")
    fig.colorbar(image, ax=axes[:len(picks)].tolist(), label="h (mm)", shrink=0.9)
    history = np.asarray(ds.height[:, row, w.x0:w.x1].values)
    ax = axes[-1]
    image = ax.imshow(history, extent=(w.x0 * dx, w.x1 * dx, float(laps[-1]), float(laps[0])), cmap="viridis",
                      aspect="auto", interpolation="nearest")
    ax.set_title(f"row y = {row * dx:g} mm, every stored lap")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("lap")
    ax.grid(False)
    fig.colorbar(image, ax=ax, label="h (mm)")
    step_note = f", every {step}th cell" if step > 1 else ""
    fig.suptitle(f"Stored height fields ({w.y1 - w.y0} x {w.x1 - w.x0} cells{step_note})")
    return fig
