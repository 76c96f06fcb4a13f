"""The fit workload (many ny = 1 tracks, nx = 4450, runs of 75 laps) on both transport kernels.

A fit evaluates a batch of parameter sets by running the batch a few tens of laps and
reading the cut profiles; :func:`time_runs` times exactly that: repeated
``Simulation.run(laps)`` calls (one track-kernel launch each, or ``laps`` global-kernel
launches replayed as CUDA graphs), in site-updates per second. :func:`shared_memory_bound`
estimates the track kernel's physical limit on the card from its shared-memory traffic.
"""

from __future__ import annotations

import subprocess
import time

import numpy as np
import warp as wp

from ..params import ModelOptions, ModelParams
from ..simulation import Simulation

#: Laps per run of the fit workload (the thesis problem's target lap).
LAPS = 75


def time_runs(shape: tuple[int, int, int], dtype: str, device: str, kernel: str, seconds: float,
              laps: int = LAPS, block_dim: int | None = None, landing: str = "nearest") -> dict:
    """Site-updates/s of repeated ``run(laps)`` on ``shape`` (cellbedform, clamp), each waited
    for, after one warm-up run; ``kernel`` and ``block_dim`` as :class:`Simulation` takes them.

    The warm-up run of the track kernel is checked against the global kernel's
    (``same_bits_as_global``), so a launch that failed is not reported as a fast one.
    """
    m, _, nx = shape
    rng = np.random.default_rng(0)
    h = rng.normal(0.0, 0.5, size=(m, 1, nx)).astype(dtype)
    params = ModelParams.broadcast(m, L0=np.linspace(300, 400, m), b=50.0, D=1.2, Q=0.2)
    options = ModelOptions("cellbedform", landing, "clamp", dtype)
    sim = Simulation(h, params, options, device=device, kernel=kernel,
                     **({} if block_dim is None else {"track_block_dim": block_dim}))
    sim.run(laps)
    same_bits = None
    if sim.kernel_name == "track":  # a timed launch must be a correct one
        plain = Simulation(h, params, options, device=device, kernel="global")
        plain.run(laps)
        same_bits = bool(np.array_equal(sim.heights(), plain.heights()))
        del plain
    sim.synchronize()
    runs, elapsed = 0, 0.0
    t0 = time.perf_counter()
    while runs < 3 or elapsed < seconds:  # synchronised per run, as a fit waits for its profiles
        sim.run(laps)
        sim.synchronize()
        runs += 1
        elapsed = time.perf_counter() - t0
    lanes = sim.track_block_dim if wp.get_device(device).is_cuda or wp.config.enable_cpu_blocks else 1
    return {"shape": list(shape), "dtype": dtype, "landing": landing, "kernel": sim.kernel_name,
            "block_dim": lanes if sim.kernel_name == "track" else None, "laps_per_run": laps,
            "runs": runs, "seconds": elapsed, "site_updates_per_s": sim.site_count * laps * runs / elapsed,
            "same_bits_as_global": same_bits}


def shared_bytes_per_site(dtype: str, landing: str) -> int:
    """Shared-memory bytes one cell-lap of the track kernel moves (no slope term).

    Creep reads 3 heights and 3 pending counts and writes 1 height; the count tile is
    cleared (1 count); saltation reads 1 height and does 1 atomic read-modify-write of a
    count (2 for ``linear``): 5 heights + 6 counts (``linear``: 8 counts of 8 bytes).
    """
    real = 4 if dtype == "float32" else 8
    if landing == "linear":
        return 5 * real + 8 * 8
    return 5 * real + 6 * 4


def sm_clock_hz(device: str) -> float | None:
    """The card's maximum SM clock (nvidia-smi), None where it cannot be read."""
    ordinal = wp.get_device(device).ordinal
    try:
        done = subprocess.run(["nvidia-smi", "--query-gpu=clocks.max.sm", "--format=csv,noheader,nounits",
                               "-i", str(ordinal)], capture_output=True, text=True, timeout=20, check=False)
        return float(done.stdout.strip()) * 1e6 if done.returncode == 0 else None
    except (OSError, ValueError, subprocess.TimeoutExpired):
        return None


def shared_memory_bound(dtype: str, landing: str, device: str) -> dict | None:
    """Upper bound of the track kernel's site-updates/s from shared-memory bandwidth.

    Each SM serves 32 banks x 4 B = 128 B of shared memory per clock, so the card serves
    ``SMs x 128 B x max SM clock`` per second; divided by :func:`shared_bytes_per_site`.
    It ignores instruction issue, barriers and atomic conflicts, so it is a ceiling, not a
    prediction. None on the CPU or where the clock is unknown.
    """
    d = wp.get_device(device)
    clock = sm_clock_hz(device) if d.is_cuda else None
    if clock is None:
        return None
    per_site = shared_bytes_per_site(dtype, landing)
    rate = d.sm_count * 128 * clock / per_site
    return {"site_updates_per_s": rate, "sm_count": d.sm_count, "sm_clock_hz": clock, "bytes_per_site": per_site,
            "derivation": f"{d.sm_count} SMs x 128 B/clock x {clock / 1e9:.3f} GHz / {per_site} B of shared-memory "
                          "traffic per cell-lap"}


def configurations(is_cuda: bool) -> list[tuple[tuple[int, int, int], str, str, int | None]]:
    """``(shape, dtype, kernel, block_dim)`` the bench times: the fit workload in both dtypes on
    both kernels (the track kernel at several block sizes on CUDA), and a small batch."""
    big, small = ((1000, 1, 4450), (10, 1, 4450)) if is_cuda else ((10, 1, 4450), (1, 1, 4450))
    blocks = (128, 256, 512, 1024) if is_cuda else (None,)
    out = []
    for dtype in ("float32", "float64"):
        out.append((big, dtype, "global", None))
        out.extend((big, dtype, "track", block) for block in blocks)
    out.extend([(small, "float64", "global", None), (small, "float64", "track", None)])
    return out
