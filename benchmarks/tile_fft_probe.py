"""Does ``wp.tile_fft`` serve nx = 4450 (= 2 x 5^2 x 89)? Compile, check against numpy, time.

Run: ``python benchmarks/tile_fft_probe.py [device]``; prints one line per (dtype, block_dim).
Evidence for the choice of the device spectrum path (benchmarks/NOTES.md).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import warp as wp

NX = 4450
MEMBERS = 1024


def _kernel(double: bool) -> wp.Kernel:

    if double:
        @wp.kernel(module="unique")
        def rows_fft64(x: wp.array2d(dtype=wp.vec2d), y: wp.array2d(dtype=wp.vec2d)):
            i = wp.tid()
            t = wp.tile_load(x, shape=(1, NX), offset=(i, 0), storage="register")
            wp.tile_fft(t)
            wp.tile_store(y, t, offset=(i, 0))

        return rows_fft64

    @wp.kernel(module="unique")
    def rows_fft32(x: wp.array2d(dtype=wp.vec2f), y: wp.array2d(dtype=wp.vec2f)):
        i = wp.tid()
        t = wp.tile_load(x, shape=(1, NX), offset=(i, 0), storage="register")
        wp.tile_fft(t)
        wp.tile_store(y, t, offset=(i, 0))

    return rows_fft32


def probe(device: str, vec: type, block_dim: int) -> str:
    rows_fft = _kernel(vec is wp.vec2d)

    rng = np.random.default_rng(0)
    z = rng.normal(size=(MEMBERS, NX))
    np_dtype = np.float64 if vec is wp.vec2d else np.float32
    data = np.zeros((MEMBERS, NX, 2), dtype=np_dtype)
    data[..., 0] = z
    x = wp.array(data, dtype=vec, device=device)
    y = wp.zeros_like(x)
    t0 = time.perf_counter()
    wp.launch_tiled(rows_fft, dim=[MEMBERS], inputs=[x, y], block_dim=block_dim, device=device)
    wp.synchronize_device(device)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(10):
        wp.launch_tiled(rows_fft, dim=[MEMBERS], inputs=[x, y], block_dim=block_dim, device=device)
    wp.synchronize_device(device)
    per = (time.perf_counter() - t0) / 10
    out = y.numpy()
    err = np.abs(out[..., 0] + 1j * out[..., 1] - np.fft.fft(z, axis=1)).max() / np.abs(np.fft.fft(z, axis=1)).max()
    return f"ok: compile+first {first:.1f} s, {per * 1e3:.3f} ms per {MEMBERS} rows, max rel error {err:.1e}"


def main() -> None:
    device = sys.argv[1] if len(sys.argv) > 1 else "cuda:0"
    wp.init()
    for name, vec in (("float64", wp.vec2d), ("float32", wp.vec2f)):
        for block_dim in ((1,) if device == "cpu" else (89, 178, 445)):
            try:
                result = probe(device, vec, block_dim)
            except Exception as exc:  # the probe reports whatever Warp raises, that is its finding
                result = f"fails: {type(exc).__name__}: " + " | ".join(line.strip() for line in str(exc).splitlines() if line.strip())[-300:]
            print(f"tile_fft nx={NX} {name} block_dim={block_dim} on {device}: {result}", flush=True)


if __name__ == "__main__":
    main()
