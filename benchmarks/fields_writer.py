"""Throughput of the fields writer against what the disk takes: what limits ``simulate --fields``.

Three numbers for frames of ``--nx`` x ``--ny`` cells (a rippled field: a sine of 40 mm
plus uniform noise, whose last bits are as incompressible as a simulated surface's):

1. disk: sequential writes of 64 MiB blocks to a file in ``--dir``, with ``fsync`` at the
   end (the bandwidth of the disk itself) and without (into the page cache);
2. codec: :class:`wbwarp.fields.FieldStore`'s chunking and codec writing into memory
   (``zarr.storage.MemoryStore``): compression alone, for each ``--threads`` count of
   Zarr's thread pool;
3. store: the same writes into a real store in ``--dir`` (the writer's path, without the
   GPU copies, which overlap the stepping), lossless and with ``--keepbits``.

Each figure is raw frame bytes per second (MB = 1e6 bytes). The writer cannot beat the
smaller of (1) and (2); the report says which one it meets. Prints a table, writes JSON.

Here (2 shared CPU cores, small)::

    PYTHONPATH=$PWD python benchmarks/fields_writer.py --nx 2048 --ny 2048 --frames 6 --threads 1,2 \\
        --json benchmarks/fields_writer_cpu.json

A GPU machine (16384^2 float32, 1 GiB a frame; --dir on the disk the run would write to)::

    PYTHONPATH=$PWD python benchmarks/fields_writer.py --nx 16384 --ny 16384 --dtype float32 --frames 4 \\
        --threads 1,4,16 --dir /tmp --json benchmarks/fields_writer_h100.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np


def rippled(ny: int, nx: int, dtype: str, seed: int = 0) -> np.ndarray:
    x = np.arange(nx) * 1.0
    rng = np.random.default_rng(seed)
    h = 5.0 * np.sin(2 * np.pi * x / 40.0)[None, :] + rng.uniform(-0.5, 0.5, size=(ny, nx))
    return h.astype(dtype)


def disk_bandwidth(folder: Path, megabytes: int) -> tuple[float, float]:
    """(MB/s with fsync, MB/s into the page cache) of sequential 64 MiB writes."""
    block = np.random.default_rng(1).bytes(64 << 20)
    blocks = max(1, (megabytes << 20) // len(block))
    path = folder / "disk.bin"
    out = []
    for sync in (True, False):
        t0 = time.perf_counter()
        with path.open("wb") as f:
            for _ in range(blocks):
                f.write(block)
            if sync:
                f.flush()
                os.fsync(f.fileno())
        out.append(blocks * len(block) / 1e6 / (time.perf_counter() - t0))
        path.unlink()
    return out[0], out[1]


def write_frames(frames: np.ndarray, folder: Path | None, keepbits: int | None, threads: int) -> float:
    """MB/s of raw frames written through FieldStore (into memory when ``folder`` is None)."""
    import zarr

    from wbwarp.fields import FieldStore, chunk_plan

    k, ny, nx = frames.shape
    with zarr.config.set({"threading.max_workers": threads}):
        if folder is None:
            import zarr.storage
            from zarr.codecs import BloscCodec, BloscShuffle

            plan = chunk_plan(k, ny, nx, frames.itemsize)
            group = zarr.open_group(zarr.storage.MemoryStore(), mode="w", zarr_format=3)
            filters, compressor = "auto", BloscCodec(cname="lz4", clevel=5, shuffle=BloscShuffle.shuffle)
            if keepbits is not None:
                from zarr.codecs.numcodecs import BitRound

                filters = [BitRound(keepbits=keepbits)]
                compressor = BloscCodec(cname="zstd", clevel=5, shuffle=BloscShuffle.bitshuffle)
            arr = group.create_array("height", shape=frames.shape, chunks=plan.chunks, shards=plan.shards,
                                     dtype=frames.dtype, filters=filters, compressors=compressor)
            t0 = time.perf_counter()
            for i in range(k):
                arr[i:i + 1] = frames[i:i + 1]
            return frames.nbytes / 1e6 / (time.perf_counter() - t0)
        store = FieldStore.create(folder / f"s{keepbits}-{threads}.zarr", list(range(k)), ny, nx, 1.0,
                                  str(frames.dtype), {"command": "bench"}, keepbits=keepbits)
        step = store.lap_chunk
        t0 = time.perf_counter()
        for i in range(0, k, step):
            store.write(i, frames[i:i + step])
        os.sync()
        rate = frames.nbytes / 1e6 / (time.perf_counter() - t0)
        store.abandon()
        return rate


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--nx", type=int, default=2048)
    p.add_argument("--ny", type=int, default=2048)
    p.add_argument("--dtype", default="float32")
    p.add_argument("--frames", type=int, default=6)
    p.add_argument("--threads", default="1,2", help="Zarr thread-pool sizes tried (comma-separated)")
    p.add_argument("--keepbits", type=int, default=16, help="the lossy setting measured besides lossless")
    p.add_argument("--disk-mb", type=int, default=512, help="MB written for the disk figure")
    p.add_argument("--dir", type=Path, default=None, help="folder on the disk to measure (default: a temporary one)")
    p.add_argument("--json", type=Path, required=True)
    args = p.parse_args()
    import warnings

    warnings.simplefilter("ignore")
    threads = [int(t) for t in args.threads.split(",")]
    folder = Path(tempfile.mkdtemp(prefix="wbwarp-writer-bench-", dir=args.dir))
    try:
        frames = np.stack([rippled(args.ny, args.nx, args.dtype, seed=s) for s in range(args.frames)])
        synced, cached = disk_bandwidth(folder, args.disk_mb)
        rows = []
        for keepbits in (None, args.keepbits):
            for t in threads:
                rows.append({"codec": "lossless" if keepbits is None else f"keepbits {keepbits}", "threads": t,
                             "memory_MB_s": write_frames(frames, None, keepbits, t),
                             "disk_store_MB_s": write_frames(frames, folder, keepbits, t)})
        report = {"nx": args.nx, "ny": args.ny, "dtype": args.dtype, "frames": args.frames,
                  "frame_MB": frames[0].nbytes / 1e6, "cpu_cores": len(os.sched_getaffinity(0)),
                  "disk_fsync_MB_s": synced, "disk_page_cache_MB_s": cached, "rows": rows}
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    print(f"{args.ny} x {args.nx} {args.dtype}, {args.frames} frames of {report['frame_MB']:.1f} MB; "
          f"{report['cpu_cores']} cores")
    print(f"disk: {synced:.0f} MB/s with fsync, {cached:.0f} MB/s into the page cache")
    print(f"{'codec':>12} {'threads':>7} {'codec only MB/s':>15} {'store MB/s':>10}  limit")
    for r in rows:
        limit = "codec" if r["memory_MB_s"] < synced else "disk"
        print(f"{r['codec']:>12} {r['threads']:>7} {r['memory_MB_s']:>15.0f} {r['disk_store_MB_s']:>10.0f}  {limit}")
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
