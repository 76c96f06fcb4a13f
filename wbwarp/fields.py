"""The height field every N laps in a Zarr store (``simulate --fields DIR.zarr --fields-every N``).

Layout of the store (Zarr format 3, readable with ``xarray.open_zarr``):

- ``height`` (lap, y, x): the surface in mm, in the run's dtype, compressed with Blosc
  (lz4, byte shuffle: on a rippled 1024^2 field it compresses about 3.5 times faster than
  zstd level 3 for the same ratio, 1.1 in float64 and 1.2 in float32, so the writer keeps
  up better; heights in their last bits are nearly incompressible). Chunks are (``lap_chunk``, 256, 256) cells (clipped to the
  grid): a whole field at one lap reads ``ceil(ny/256) * ceil(nx/256)`` chunks, one
  cell at all laps ``ceil(frames / lap_chunk)``. ``lap_chunk`` is up to 16 frames, as
  many as :data:`BLOCK_BYTES` of host memory hold (one frame for fields of 1 GiB).
- ``lap`` (lap): lap numbers (start lap + steps done); ``y``, ``x``: cell positions in mm.
- attributes: the run's parameters, options and grid, ``complete`` and ``frames``,
  and :data:`MARK` (which tells a store wbwarp wrote, the only kind it will replace).

The store is written under a hidden temporary name beside ``DIR.zarr`` (a lock file
``.DIR.zarr.lock`` held meanwhile) and renamed when the run ends; an existing store it
replaces is moved aside first and deleted after, Ctrl-C held back for those renames. An
interrupted run keeps the frames written, with ``complete: false``; a run that fails
removes it. A temporary store that a killed run left beside ``DIR.zarr`` (a wbwarp store,
not complete) is removed by the next run there, which says so.

Frames leave the device asynchronously: :class:`FieldWriter` materialises the heights
into one of two device buffers on the run's stream, copies them to a pinned host twin on
a second stream (so the copy overlaps the next laps), and a background thread waits for
each copy, gathers ``lap_chunk`` frames and writes them. The stepping thread only waits
when both buffers are still in flight. On the CPU the same path runs, with synchronous
launches and copies.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import threading
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import warp as wp

from .errors import InputError
from . import interrupts
from .output import Lock, new_sibling, say, stale_siblings

MARK = "wbwarp_fields"
"""Attribute naming the store's writer and layout version."""

VERSION = 1
TILE = 256
"""Cells per chunk along y and x."""

MAX_LAP_CHUNK = 16
BLOCK_BYTES = 1 << 30
"""Host memory the writer may hold for one block of frames (bytes)."""


def lap_chunk(frames: int, ny: int, nx: int, itemsize: int) -> int:
    """Frames per chunk along ``lap``: up to :data:`MAX_LAP_CHUNK`, within :data:`BLOCK_BYTES`."""
    return max(1, min(MAX_LAP_CHUNK, frames, BLOCK_BYTES // (ny * nx * itemsize)))


def is_wbwarp_store(path: Path) -> bool:
    """Whether ``path`` is a fields store wbwarp wrote (its root metadata carries :data:`MARK`)."""
    meta = Path(path) / "zarr.json"
    try:
        return MARK in json.loads(meta.read_text()).get("attributes", {})
    except (OSError, ValueError, AttributeError):
        return False


def check_destination(path: Path, overwrite: bool) -> Path:
    """Refuse a ``--fields`` path that is not ``*.zarr``, or that exists and is not ours to replace."""
    path = Path(path)
    if path.suffix != ".zarr":
        raise InputError(f"--fields {path}: the store's name must end in .zarr")
    if path.exists() or path.is_symlink():
        if not path.is_dir() or path.is_symlink():
            raise InputError(f"--fields {path}: exists and is not a folder (wbwarp will not replace it)")
        if any(path.iterdir()):
            if not is_wbwarp_store(path):
                raise InputError(f"--fields {path}: exists and is not a wbwarp fields store (wbwarp will not replace it)")
            if not overwrite:
                raise InputError(f"--fields {path}: exists (pass --overwrite to replace this wbwarp store)")
    if not path.parent.is_dir():
        raise InputError(f"--fields {path}: the folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK):
        raise InputError(f"--fields {path}: the folder {path.parent} is not writable")
    return path


@dataclass
class FieldStore:
    """A fields store being written in ``tmp``, renamed to ``path`` by :meth:`finish`."""

    path: Path
    tmp: Path
    group: Any
    laps: np.ndarray
    chunks: tuple[int, int, int]
    lock: Lock

    @classmethod
    def create(cls, path: Path, laps: list[int], ny: int, nx: int, dx_mm: float, dtype: str,
               attributes: dict[str, Any], overwrite: bool = False) -> FieldStore:
        """An empty store for ``laps`` (lap numbers) of (ny, nx) fields; ``attributes`` must be JSON."""
        path = check_destination(path, overwrite)
        lock = Lock(path, "--fields")
        if not lock.acquire():
            raise InputError(f"--fields {path}: another wbwarp run is writing it (lock {lock.path})")
        tmp = None
        try:
            _remove_stale(path)
            tmp = new_sibling(path, "tmp", directory=True)
            return cls._build(path, tmp, lock, laps, ny, nx, dx_mm, dtype, attributes)
        except BaseException:  # a failed write or a Ctrl-C while the store is made: nothing is left
            with interrupts.held():
                if tmp is not None:
                    shutil.rmtree(tmp, ignore_errors=True)
                lock.release()
            raise

    @classmethod
    def _build(cls, path: Path, tmp: Path, lock: Lock, laps: list[int], ny: int, nx: int, dx_mm: float, dtype: str,
               attributes: dict[str, Any]) -> FieldStore:
        import zarr
        from zarr.codecs import BloscCodec, BloscShuffle

        itemsize = np.dtype(dtype).itemsize
        attrs = json.loads(json.dumps({**attributes, MARK: VERSION, "complete": False, "frames": 0}))
        group = zarr.open_group(tmp, mode="w", zarr_format=3, attributes=attrs)
        chunks = (lap_chunk(len(laps), ny, nx, itemsize), min(TILE, ny), min(TILE, nx))
        group.create_array("height", shape=(len(laps), ny, nx), chunks=chunks, dtype=dtype, fill_value=np.nan,
                           compressors=BloscCodec(cname="lz4", clevel=5, shuffle=BloscShuffle.shuffle),
                           dimension_names=("lap", "y", "x"),
                           attributes={"units": "mm", "long_name": "surface height"})
        group.create_array("lap", shape=(len(laps),), chunks=(max(1, len(laps)),), dtype="int64",
                           dimension_names=("lap",), attributes={"long_name": "lap number"})
        for name, n in (("y", ny), ("x", nx)):
            group.create_array(name, shape=(n,), chunks=(n,), dtype="float64", dimension_names=(name,),
                               attributes={"units": "mm", "long_name": f"cell position along {name}"})
            group[name][:] = np.arange(n) * dx_mm
        return cls(path, tmp, group, np.asarray(laps, dtype=np.int64), chunks, lock)

    @property
    def lap_chunk(self) -> int:
        return self.chunks[0]

    def write(self, start: int, frames: np.ndarray) -> None:
        """Frames (k, ny, nx) as ``height[start : start + k]``."""
        self.group["height"][start:start + len(frames)] = frames
        self.group["lap"][start:start + len(frames)] = self.laps[start:start + len(frames)]

    def finish(self, frames: int, overwrite: bool) -> None:
        """Keep the first ``frames`` frames, mark the store (complete when all came) and rename it."""
        import zarr

        complete = frames == len(self.laps)
        if not complete:
            for name in ("height", "lap"):
                arr = self.group[name]
                arr.resize((frames, *arr.shape[1:]))
        self.group.attrs.update({"complete": complete, "frames": frames})
        with warnings.catch_warnings():  # consolidated metadata is not yet in the v3 spec; xarray reads it
            warnings.simplefilter("ignore", UserWarning)
            zarr.consolidate_metadata(self.tmp)
        check_destination(self.path, overwrite)
        with interrupts.held():
            old = None
            if os.path.lexists(self.path):
                old = new_sibling(self.path, "old", directory=True)
                os.replace(self.path, old)
            os.replace(self.tmp, self.path)
            if old is not None:
                shutil.rmtree(old)
        self.lock.release()

    def abandon(self) -> None:
        """Remove the temporary store (the run failed)."""
        with interrupts.held():
            shutil.rmtree(self.tmp, ignore_errors=True)
        self.lock.release()


def _remove_stale(path: Path) -> None:
    """Remove the temporary stores that killed runs left beside ``path`` (wbwarp's, not complete)."""
    for stale in stale_siblings(path, "tmp"):
        if stale.is_dir() and not stale.is_symlink() and (is_wbwarp_store(stale) or not any(stale.iterdir())):
            shutil.rmtree(stale)
            say(f"removed {stale}, the unfinished fields store of an interrupted run")
        else:
            say(f"left {stale} in place: it looks like an interrupted run's fields store, but wbwarp cannot tell")
    for old in stale_siblings(path, "old"):
        if old.is_dir() and not old.is_symlink() and is_wbwarp_store(old):
            if os.path.lexists(path):
                shutil.rmtree(old)
                say(f"removed {old}, a fields store an interrupted run had replaced")
            else:
                os.replace(old, path)
                say(f"restored {path} from {old}, which an interrupted run had moved aside")


@dataclass
class _Slot:
    """A device buffer (1, ny, nx), its pinned host twin (CUDA only) and the event of its copy."""

    device: wp.array
    host: wp.array | None
    copied: Any = None


class FieldWriter:
    """Writes frames of one member of a :class:`~wbwarp.simulation.Simulation` from a background thread.

    :meth:`capture` queues the current heights and returns at once (unless both
    buffers are still being copied or written); :meth:`close` waits for the queue,
    writes the last partial block and returns the number of frames written.
    """

    SLOTS = 2

    def __init__(self, store: FieldStore, sim: Any) -> None:
        self.store = store
        self.sim = sim
        self.cuda = wp.get_device(sim.device).is_cuda
        shape = (1, sim.shape[1], sim.shape[2])
        dtype = wp.float64 if sim.options.dtype == "float64" else wp.float32
        self._slots: queue.Queue[_Slot] = queue.Queue()
        for _ in range(self.SLOTS):
            dev = wp.empty(shape, dtype=dtype, device=sim.device)
            host = wp.empty(shape, dtype=dtype, device="cpu", pinned=True) if self.cuda else None
            self._slots.put(_Slot(dev, host))
        self._copy_stream = wp.Stream(sim.device) if self.cuda else None
        self._todo: queue.Queue[_Slot | None] = queue.Queue()
        self._block = np.empty((store.lap_chunk, *shape[1:]), dtype=sim.options.dtype)
        self._filled = 0
        self.written = 0
        self.captured = 0
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="wbwarp-fields", daemon=True)
        self._thread.start()

    def capture(self) -> None:
        """Queue the current field of member 0 as the next frame."""
        self._raise_error()
        if self.captured == len(self.store.laps):
            raise InputError(f"--fields: more frames than the {len(self.store.laps)} laps planned")
        slot = self._slots.get()
        if self.cuda:
            self.sim.materialize(slot.device)
            ready = wp.get_stream(self.sim.device).record_event()
            self._copy_stream.wait_event(ready)
            wp.copy(slot.host, slot.device, stream=self._copy_stream)
            slot.copied = self._copy_stream.record_event()
        else:
            self.sim.materialize(slot.device)
        self.captured += 1
        self._todo.put(slot)

    def close(self) -> int:
        """Write every captured frame; the frames written."""
        self._todo.put(None)
        self._thread.join()
        self._raise_error()
        return self.written

    def _raise_error(self) -> None:
        if self._error is not None:
            raise self._error

    def _work(self) -> None:
        with wp.ScopedDevice(self.sim.device):  # this thread's CUDA context, for the event waits
            self._drain()

    def _drain(self) -> None:
        ended = False
        try:
            while (slot := self._todo.get()) is not None:
                if slot.copied is not None:
                    wp.synchronize_event(slot.copied)
                self._block[self._filled] = (slot.host if self.cuda else slot.device).numpy()[0]
                self._slots.put(slot)
                self._filled += 1
                if self._filled == len(self._block):
                    self._flush()
            ended = True
            self._flush()
        except BaseException as exc:  # handed to the stepping thread by capture/close
            self._error = exc
            while not ended and (slot := self._todo.get()) is not None:  # let capture() and close() return
                self._slots.put(slot)

    def _flush(self) -> None:
        if self._filled:
            self.store.write(self.written, self._block[:self._filled])
            self.written += self._filled
            self._filled = 0
