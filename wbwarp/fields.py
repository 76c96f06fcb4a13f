"""The height field every N laps in a Zarr store (``simulate --fields DIR.zarr --fields-every N``).

Layout of the store (Zarr format 3, layout :data:`VERSION`; readable with
``xarray.open_zarr`` and writable to netCDF with ``ds.to_netcdf``):

- ``height`` (lap, y, x): the surface in mm, in the run's dtype. Chunks are sized for the
  domain by :func:`chunk_plan`: where a frame holds at least :data:`TARGET_CHUNK_BYTES`
  (1 MiB, Zarr's guidance) each frame is one shard (one file) of square inner chunks of
  at least that size (a 16384^2 float32 frame: one file of 32 x 32 chunks of 512^2
  cells, 1 MiB each); smaller frames are gathered, several laps to a chunk, up to that
  size. Lossless by default: Blosc lz4 with byte shuffle (on a rippled field about 3.5
  times faster than zstd level 3 for the same ratio, 1.1 in float64 and 1.2 in float32:
  heights in their last bits are nearly incompressible). ``keepbits`` (``--fields-keepbits``)
  opts in to the lossy setting of climate stores: ``BitRound(keepbits)`` then Blosc zstd
  with bit shuffle; every height is then within ``max|h| * 2**-(keepbits + 1)`` mm of the
  simulated one (:func:`bitround_max_error`, recorded as ``max_abs_error_mm``).
- ``lap`` (lap), ``y``, ``x``: lap numbers (start lap + steps done, ``units: 1``) and cell
  positions (mm, ``axis: Y`` / ``X``).
- root attributes, flat and CF-style (text and numbers only, so netCDF takes them):
  ``Conventions``, ``title``, ``source``, the run's parameters, options and grid as
  ``params_L0``, ``options_dtype``, ``grid_nx``, ``versions_numpy``..., ``complete`` (1 or 0) and ``frames``,
  and :data:`MARK` (which tells a store wbwarp wrote, the only kind it will replace).

The store is written under a hidden temporary name (``.NAME.zarr.tmp-XXXX``) beside
``DIR.zarr``, while a lock (``.NAME.zarr.lock``) keeps other runs off the path, and renamed
when the run ends; an existing store it replaces is moved aside first and deleted after,
Ctrl-C held back for those renames. An interrupted run keeps the frames written, with
``complete: 0``; a run that fails removes it. A temporary store a killed run left at the
same path is removed (and said so) by the next run there, if it is a wbwarp store; anything
else is left alone. A store a killed replacement had moved aside is restored (or removed,
when the new one was already in place).

Frames leave the device asynchronously: :class:`FieldWriter` materialises the heights
into one of two device buffers on the run's stream, copies them to a pinned host twin on
a second stream (so the copy overlaps the next laps), and a background thread waits for
each copy, gathers a shard's frames and writes them. The stepping thread only waits
when both buffers are still in flight. On the CPU the same path runs, with synchronous
launches and copies.
"""

from __future__ import annotations

import json
import math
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

from .errors import FieldError, ref
from . import interrupts
from .output import StaleWords, _Claim, new_sibling

MARK = "wbwarp_fields"
"""Attribute naming the store's writer and layout version."""

VERSION = 2
"""Layout version: 2 = sharded chunks and flat CF-style attributes (1: nested attributes)."""

TARGET_CHUNK_BYTES = 1 << 20
"""Smallest chunk (bytes) where the domain allows: Zarr's guidance of about 1 MB."""

MIN_TILE = 256
"""Smallest side (cells) of an inner chunk of a sharded frame."""

CONVENTIONS = "CF-1.10"


@dataclass(frozen=True)
class ChunkPlan:
    """How ``height`` is cut: ``chunks`` (the unit of compression and of reading) and
    ``shards`` (the unit of a file; None: one file a chunk)."""

    chunks: tuple[int, int, int]
    shards: tuple[int, int, int] | None

    @property
    def laps_per_write(self) -> int:
        """Frames the writer gathers before it writes (a shard's, else a chunk's)."""
        return (self.shards or self.chunks)[0]

    def counts(self, frames: int, ny: int, nx: int) -> tuple[int, int]:
        """(chunks, files) of ``frames`` frames of (ny, nx)."""
        def cut(shape: tuple[int, int, int]) -> int:
            return math.ceil(frames / shape[0]) * math.ceil(ny / shape[1]) * math.ceil(nx / shape[2])

        return cut(self.chunks), cut(self.shards or self.chunks)


def chunk_plan(frames: int, ny: int, nx: int, itemsize: int) -> ChunkPlan:
    """Chunks of at least :data:`TARGET_CHUNK_BYTES` where the domain allows.

    A frame of that size or more: one shard per frame, of inner chunks of the smallest
    square power-of-two side >= :data:`MIN_TILE` that reaches the size (clipped to the
    grid); a smaller frame: no sharding, as many frames to a chunk as reach the size.
    """
    frame_bytes = ny * nx * itemsize
    if frame_bytes < TARGET_CHUNK_BYTES:
        laps = max(1, min(frames, math.ceil(TARGET_CHUNK_BYTES / frame_bytes)))
        return ChunkPlan((laps, ny, nx), None)
    side = MIN_TILE
    while min(side, ny) * min(side, nx) * itemsize < TARGET_CHUNK_BYTES:
        side *= 2
    cy, cx = min(side, ny), min(side, nx)
    return ChunkPlan((1, cy, cx), (1, math.ceil(ny / cy) * cy, math.ceil(nx / cx) * cx))


def bitround_max_error(keepbits: int, max_abs_height_mm: float) -> float:
    """Largest error (mm) BitRound with ``keepbits`` mantissa bits makes on heights up to
    ``max_abs_height_mm``: half a unit in the last kept bit, ``|h| * 2**-(keepbits + 1)``."""
    return float(max_abs_height_mm) * 2.0 ** -(keepbits + 1)


MANTISSA_BITS = {"float32": 23, "float64": 52}


def check_keepbits(keepbits: int | None, dtype: str) -> None:
    """Refuse ``--fields-keepbits`` outside 1 .. the dtype's mantissa bits."""
    if keepbits is not None and not 1 <= keepbits <= MANTISSA_BITS[dtype]:
        raise FieldError("fields_keepbits", keepbits, f"must lie in [1, {MANTISSA_BITS[dtype]}] for {ref('dtype')} {dtype}")


def flat_attributes(values: dict[str, Any], prefix: str = "") -> dict[str, str | int | float]:
    """Nested run attributes as flat netCDF-able ones: ``{"grid": {"nx": 4}}`` -> ``grid_nx: 4``,
    booleans as 1/0, None as '' (lists of numbers are kept: netCDF takes 1-D attributes)."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flat_attributes(value, f"{name}_"))
        elif isinstance(value, bool):
            out[name] = int(value)
        elif value is None:
            out[name] = ""
        else:
            out[name] = value
    return json.loads(json.dumps(out))


def grid_of(attrs: dict[str, Any]) -> tuple[int, int, float]:
    """(nx, ny, dx_mm) of a store from its root attributes (either layout version)."""
    grid = attrs.get("grid")
    if isinstance(grid, dict):  # layout 1
        return int(grid["nx"]), int(grid["ny"]), float(grid["dx_mm"])
    return int(attrs["grid_nx"]), int(attrs["grid_ny"]), float(attrs["grid_dx_mm"])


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
        raise FieldError("fields", path, "the store's name must end in .zarr")
    if path.exists() or path.is_symlink():
        if not path.is_dir() or path.is_symlink():
            raise FieldError("fields", path, "exists and is not a folder (wbwarp will not replace it)")
        if any(path.iterdir()):
            if not is_wbwarp_store(path):
                raise FieldError("fields", path, "exists and is not a wbwarp fields store (wbwarp will not replace it)")
            if not overwrite:
                raise FieldError("fields", path, f"exists (pass {ref('overwrite')} to replace this wbwarp store)")
    if not path.parent.is_dir():
        raise FieldError("fields", path, f"the folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK):
        raise FieldError("fields", path, f"the folder {path.parent} is not writable")
    return path


STORE_LEFTOVERS = StaleWords("the unfinished fields store of a run that was killed",
                             "it looks like an unfinished fields store, but wbwarp did not write it",
                             "a fields store an interrupted run had replaced")


class FieldsClaim(_Claim):
    """The ``--fields`` path, checked and locked before the work (see :class:`wbwarp.output.OutputFile`);
    temporary stores a killed run left beside it are removed when they are wbwarp's."""

    def __init__(self, path: Path, overwrite: bool) -> None:
        if Path(path).suffix != ".zarr":
            raise FieldError("fields", path, "the store's name must end in .zarr")
        if not Path(path).parent.is_dir():
            raise FieldError("fields", path, f"the folder {Path(path).parent} does not exist")
        super().__init__(path, overwrite, ref("fields"), unique=False)

    def _check_existing(self, path: Path) -> None:
        check_destination(path, self.overwrite)

    def _clean_stale(self) -> None:
        self._clean_stale_folders(lambda stale: is_wbwarp_store(stale) or not any(stale.iterdir()), is_wbwarp_store,
                                  STORE_LEFTOVERS)


@dataclass
class FieldStore:
    """A fields store being written in ``tmp``, renamed to ``path`` by :meth:`finish`."""

    path: Path
    tmp: Path
    group: Any
    laps: np.ndarray
    plan: ChunkPlan
    claim: FieldsClaim
    keepbits: int | None = None

    @classmethod
    def create(cls, path: Path, laps: list[int], ny: int, nx: int, dx_mm: float, dtype: str,
               attributes: dict[str, Any], overwrite: bool = False, keepbits: int | None = None,
               claim: FieldsClaim | None = None) -> FieldStore:
        """An empty store for ``laps`` (lap numbers) of (ny, nx) fields; ``attributes`` (JSON,
        nested allowed) are flattened (:func:`flat_attributes`); ``keepbits``: the lossy codec.
        ``claim``: the path claimed before the work (else it is claimed here). The store is made
        whole or not at all: on a failure or a Ctrl-C meanwhile nothing is left and the claim is released."""
        check_keepbits(keepbits, dtype)
        if claim is None:
            claim = FieldsClaim(path, overwrite)
        tmp = None
        try:
            path = check_destination(claim.path, overwrite)
            tmp = new_sibling(path, "tmp", directory=True)
            return cls._build(path, tmp, claim, laps, ny, nx, dx_mm, dtype, attributes, keepbits)
        except BaseException:  # a failed write or a Ctrl-C while the store is made: nothing is left
            with interrupts.held():
                if tmp is not None:
                    shutil.rmtree(tmp, ignore_errors=True)
                claim.release()
            raise

    @classmethod
    def _build(cls, path: Path, tmp: Path, claim: FieldsClaim, laps: list[int], ny: int, nx: int, dx_mm: float,
               dtype: str, attributes: dict[str, Any], keepbits: int | None) -> FieldStore:
        import zarr
        from zarr.codecs import BloscCodec, BloscShuffle

        from . import __version__

        plan = chunk_plan(len(laps), ny, nx, np.dtype(dtype).itemsize)
        codec = {"fields_codec": "blosc-lz4-shuffle" if keepbits is None else "bitround+blosc-zstd-bitshuffle"}
        if keepbits is not None:
            codec["fields_keepbits"] = keepbits
        attrs = {"Conventions": CONVENTIONS, "title": "wbwarp simulate: height fields",
                 "source": f"wbwarp {__version__}", **flat_attributes(attributes), **codec,
                 MARK: VERSION, "complete": 0, "frames": 0}
        group = zarr.open_group(tmp, mode="w", zarr_format=3, attributes=attrs)
        if keepbits is None:
            filters: Any = "auto"
            compressor = BloscCodec(cname="lz4", clevel=5, shuffle=BloscShuffle.shuffle)
        else:
            from zarr.codecs.numcodecs import BitRound

            filters = [BitRound(keepbits=keepbits)]
            compressor = BloscCodec(cname="zstd", clevel=5, shuffle=BloscShuffle.bitshuffle)
        with warnings.catch_warnings():  # numcodecs' codecs in Zarr 3 are not yet in the spec
            warnings.simplefilter("ignore")
            group.create_array("height", shape=(len(laps), ny, nx), chunks=plan.chunks, shards=plan.shards,
                               dtype=dtype, fill_value=np.nan, filters=filters, compressors=compressor,
                               dimension_names=("lap", "y", "x"),
                               attributes={"units": "mm", "long_name": "surface height"})
        group.create_array("lap", shape=(len(laps),), chunks=(max(1, len(laps)),), dtype="int64",
                           dimension_names=("lap",),
                           attributes={"units": "1", "long_name": "lap number (passes of the wheel)"})
        for name, n in (("y", ny), ("x", nx)):
            group.create_array(name, shape=(n,), chunks=(n,), dtype="float64", dimension_names=(name,),
                               attributes={"units": "mm", "long_name": f"cell position along {name}",
                                           "axis": name.upper()})
            group[name][:] = np.arange(n) * dx_mm
        return cls(path, tmp, group, np.asarray(laps, dtype=np.int64), plan, claim, keepbits)

    @property
    def lap_chunk(self) -> int:
        """Frames written together (one shard's, or one chunk's)."""
        return self.plan.laps_per_write

    @property
    def chunks(self) -> tuple[int, int, int]:
        return self.plan.chunks

    def write(self, start: int, frames: np.ndarray) -> None:
        """Frames (k, ny, nx) as ``height[start : start + k]``."""
        self.group["height"][start:start + len(frames)] = frames
        self.group["lap"][start:start + len(frames)] = self.laps[start:start + len(frames)]

    def finish(self, frames: int, overwrite: bool, extra: dict[str, Any] | None = None) -> None:
        """Keep the first ``frames`` frames, mark the store (complete when all came), add the
        flat attributes ``extra`` and rename it."""
        import zarr

        complete = frames == len(self.laps)
        if not complete:
            for name in ("height", "lap"):
                arr = self.group[name]
                arr.resize((frames, *arr.shape[1:]))
        self.group.attrs.update({**(extra or {}), "complete": int(complete), "frames": frames})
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
            self.claim.release()

    def abandon(self) -> None:
        """Remove the temporary store (the run failed)."""
        with interrupts.held():
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.claim.release()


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
        self.max_abs_height_mm = 0.0
        """Largest |height| (mm) written, for the lossy codec's error bound."""
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="wbwarp-fields", daemon=True)
        self._thread.start()

    def capture(self) -> None:
        """Queue the current field of member 0 as the next frame."""
        self._raise_error()
        if self.captured == len(self.store.laps):
            raise FieldError("fields", None, f"more frames than the {len(self.store.laps)} laps planned")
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

    def max_abs_error_mm(self) -> float | None:
        """The largest error of a stored height (mm): 0 lossless, the BitRound bound with ``keepbits``."""
        if self.store.keepbits is None:
            return 0.0
        return bitround_max_error(self.store.keepbits, self.max_abs_height_mm)

    def _flush(self) -> None:
        if self._filled:
            if self.store.keepbits is not None:
                self.max_abs_height_mm = max(self.max_abs_height_mm, float(np.abs(self._block[:self._filled]).max()))
            self.store.write(self.written, self._block[:self._filled])
            self.written += self._filled
            self._filled = 0
