"""Step throughput and the memory-bandwidth bound of the fused transport kernel.

Bytes each step must move, at minimum, per site: read the height once, write it once,
and one landing (a 4-byte count read and written) -> 16 B in float32 (24 B in float64),
the figure of the issue. The fused kernel itself moves per site: height read + write
(2 x 4|8 B), pending counts read (4 B), landing counts read-modify-write by atomics
(8 B) and the third count buffer cleared (4 B): 24 B in float32 (32 B in float64);
``linear`` landing uses int64 counts (+12 B).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
import warp as wp

from .. import reference
from ..params import ModelOptions, ModelParams
from ..simulation import Simulation, state_bytes

LADDER = [(1, 1, 4450), (10, 1, 4450), (1000, 1, 4450), (10, 40, 4450), (4, 4096, 4096), (1, 16384, 16384), (1, 32768, 32768)]
#: The shapes issue 12's table needs, for a short GPU campaign (``--ladder issue12``).
ISSUE12_LADDER = [(10, 1, 4450), (1000, 1, 4450), (4, 4096, 4096), (1, 16384, 16384)]
CPU_LADDER = [(1, 1, 4450), (10, 1, 4450), (1, 512, 512), (10, 40, 4450)]


BIG = 5e7  # cells above which the ladder times float32 nearest/linear only (allocation is slow)


def wanted(shape: tuple[int, int, int], dtype: str, landing: str) -> bool:
    """Whether the ladder times this configuration."""
    return int(np.prod(shape)) <= BIG or (dtype == "float32" and landing != "floor")


def minimum_bytes(dtype: str) -> int:
    real = 4 if dtype == "float32" else 8
    return 2 * real + 8


@dataclass
class StepResult:
    shape: tuple[int, int, int]
    dtype: str
    scheme: str
    landing: str
    steps: int
    seconds: float
    site_updates_per_s: float
    achieved_GBps: float
    bound_fraction: float | None
    state_bytes: int
    peak_mempool_bytes: int | None
    stencil: str = "auto"
    landing_pass: bool = False
    kernel: str = "global"


def copy_bandwidth(device: str, nbytes: int = 1 << 31, repeats: int = 20) -> float:
    """Device-to-device copy bandwidth, bytes/s (read + write counted)."""
    if not wp.get_device(device).is_cuda:
        a = np.ones(nbytes // 8)
        b = np.ones_like(a)
        t0 = time.perf_counter()
        for _ in range(3):
            np.copyto(b, a)
        return 2 * a.nbytes * 3 / (time.perf_counter() - t0)
    a = wp.ones(nbytes // 4, dtype=wp.float32, device=device)
    b = wp.empty_like(a)
    wp.copy(b, a)
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(repeats):
        wp.copy(b, a)
    wp.synchronize_device(device)
    return 2 * nbytes * repeats / (time.perf_counter() - t0)


def time_steps(shape: tuple[int, int, int], options: ModelOptions, device: str, seconds: float = 1.0,
               copy_Bps: float | None = None, stencil: str = "auto", landing_pass: bool = False,
               kernel: str = "auto") -> StepResult:
    """Median-free simple timing: warm up, then run enough steps to fill ``seconds`` (one
    ``run``: a single launch on the track kernel, graph replays on the global kernel)."""
    m, ny, nx = shape
    rng = np.random.default_rng(0)
    row = rng.normal(0, 0.5, size=nx).astype(options.dtype)
    col = rng.normal(0, 0.5, size=ny).astype(options.dtype)
    h = (row[None, :] + col[:, None])[None]  # cheap to build at 1e9 cells, still 2-D
    params = ModelParams.broadcast(m, L0=np.linspace(300, 400, m), b=50.0, D=1.2, Q=0.2)
    sim = Simulation(np.broadcast_to(h, shape), params, options, device=device, stencil=stencil,
                     landing_pass=landing_pass, kernel=kernel)
    del h
    sim.run(13)
    sim.synchronize()
    t0 = time.perf_counter()
    sim.run(12)
    sim.synchronize()
    per = max((time.perf_counter() - t0) / 12, 1e-7)
    steps = int(max(12, min(5000, seconds / per)))
    t0 = time.perf_counter()
    sim.run(steps)
    sim.synchronize()
    dt = time.perf_counter() - t0
    rate = sim.site_count * steps / dt
    gbps = rate * minimum_bytes(options.dtype) / 1e9
    peak = None
    if wp.get_device(device).is_cuda and wp.is_mempool_enabled(device):
        peak = int(wp.get_mempool_used_mem_high(device))
    result = StepResult(shape, options.dtype, options.scheme, options.landing, steps, dt, rate, gbps,
                        rate * minimum_bytes(options.dtype) / copy_Bps if copy_Bps else None,
                        state_bytes(shape, options.dtype, options.landing), peak, stencil, landing_pass,
                        sim.kernel_name)
    del sim
    return result


def time_reference(shape: tuple[int, int, int], steps: int = 5) -> float:
    """numpy float64 reference site-updates per second (cellbedform, nearest)."""
    m, ny, nx = shape
    rng = np.random.default_rng(0)
    h = rng.normal(0, 0.5, size=shape)
    params = ModelParams.broadcast(m, L0=350.0, b=50.0, D=1.2, Q=0.2)
    t0 = time.perf_counter()
    reference.run(h, params, ModelOptions(), steps)
    return h.size * steps / (time.perf_counter() - t0)


def as_row(r: StepResult) -> dict:
    return asdict(r)


def breakdown(shape: tuple[int, int, int], dtype: str, device: str, steps: int = 50) -> dict[str, float]:
    """Seconds per launch of the fused kernel, of creep alone and of saltation alone."""
    m, ny, nx = shape
    sim = Simulation(np.zeros((ny, nx), dtype=dtype) + np.arange(nx, dtype=dtype) % 7 * 0.1,
                     ModelParams.broadcast(m, L0=350.0, b=50.0), ModelOptions(dtype=dtype), device=device)
    out = {}
    variants = {name: (flags, 256) for name, flags in
                {"fused": (1, 1, 1), "creep_only": (1, 1, 0), "saltation_only": (1, 0, 1), "copy_only": (0, 0, 0)}.items()}
    variants |= {f"fused_block{block}": ((1, 1, 1), block) for block in (128, 512, 1024)}
    for name, (flags, block) in variants.items():
        sim.launch(1, flags, block)
        sim.synchronize()
        t0 = time.perf_counter()
        for _ in range(steps):
            sim.launch(1, flags, block)
        sim.synchronize()
        out[name] = (time.perf_counter() - t0) / steps
    return out
