"""The track kernel: every lap of a ``ny = 1`` member in one block's shared memory.

The fit workload is many short periodic tracks (ny = 1, nx = 4450, tens of laps). The
global-memory kernel (:mod:`.transport`) reads and writes every cell of the batch once
per lap; here one block per member loads the member's heights and pending landing counts
into shared-memory tiles once, runs all the requested laps there, and writes back only
the state after the last lap. One lap (launch ``k`` of the global kernel) is:

1. clear the count row this lap lands into (the pending counts of the lap before);
2. creep: each thread takes cells ``x = lane, lane + B, ...`` (``B`` = block_dim) and
   writes ``u = creep(h)``, ``h`` the height with the pending landing applied, into the
   other height row;
3. saltation: after the block has written ``u``, each thread lands the grains of its
   cells into the cleared count row with shared-memory integer atomics.

Warp exposes per-thread writes to a shared tile only as cooperative calls that end with
a block barrier (``wp.tile_scatter_masked``, ``wp.tile_scatter_add``), so a lap has
2 ceil(nx / B) barriers, plus nx / 4B + 1 for the clearing.

The arithmetic is that of the global kernel, from the same ``@wp.func`` s
(:mod:`.cells`): the same floating-point operations on the same values. The slope term
reads ``u[x +- 1]`` from the tile, the very values the global kernel recomputes.
Landings are integer counts (whole grains, or fixed-point fractions for ``linear``),
whose sums do not depend on the order of the atomics. So the kernel gives the global
kernel's bits for every landing, scheme, backward rule and dtype (tested).

Buffers: the kernel follows the global kernel's rotation, so the read-back paths of the
driver apply unchanged. Running launches ``k0 .. k1 - 1`` it reads heights ``g[k0 % 2]``
and pending counts ``n[k0 % 3]`` and leaves, as launch ``k1 - 1`` would, the heights in
``g[k1 % 2]`` and the counts in ``n[k1 % 3]`` (it has no use for the third count buffer,
which the global kernel clears for its next launch).

Shared memory per block: a (2, nx) height tile and a (2, nx) count tile,
(2 x 4|8 + 2 x 4|8) B per cell (:func:`shared_bytes`): 71 KB for a float32 track of 4450
cells, 107 KB in float64 (142 KB with ``linear`` landing's int64 counts); a block can
hold up to the device's opt-in limit per block (227 KB on an H100), Warp's CPU tiles
256 KiB. On the CPU Warp runs a block as one thread (``B = 1``) unless
``wp.config.enable_cpu_blocks`` is set, which the tests use to run the cooperative path.
"""

import functools
from typing import Any

import warp as wp

from .cells import cell_funcs
from .structs import model_struct, state_struct

#: Threads per block of the track kernel (one block per member). 1024: two blocks of a
#: float32 or float64 track of 4450 cells fill an H100 SM (2048 threads) within its shared
#: memory and 64 registers per thread (ptxas: no spills in float32, a few in float64);
#: 256 and 512 leave it at 512-768 threads. `wbwarp bench` times 128-1024.
BLOCK_DIM = 1024

#: Shared-memory bytes Warp's CPU tiles may use per block (its fixed CPU arena).
CPU_SHARED_BYTES = 256 * 1024


def shared_bytes(nx: int, dtype: str, landing: str, block_dim: int = BLOCK_DIM) -> int:
    """Shared memory one block needs: the (2, nx) height and count tiles (16-byte aligned)
    and Warp's per-thread allocation slots."""
    real = 4 if dtype == "float32" else 8
    count = 8 if landing == "linear" else 4

    def tile(bytes_per_cell: int) -> int:
        return -(-nx * bytes_per_cell // 16) * 16

    return tile(2 * real) + tile(2 * count) + 4 * block_dim


def shared_limit(device: str) -> int:
    """Shared-memory bytes a block may use on ``device``."""
    d = wp.get_device(device)
    return int(d.max_shared_memory_per_block) if d.is_cuda else CPU_SHARED_BYTES


@functools.cache
def lap_func(dtype: str, landing: str, slope: bool, nx: int, block_dim: int) -> Any:
    """``lap``: one lap of a member between shared-memory tile rows (see the module docstring)."""
    f = cell_funcs(dtype, landing, True)
    real, count_t, linear, grain_units = f.real, f.count_t, f.linear, f.grain_units
    wrap, launch_height, jump_length, with_slope, clamped = f.wrap, f.launch_height, f.jump_length, f.with_slope, f.clamped
    grain_cell, linear_split = f.grain_cell, f.linear_split
    NX = nx
    CHUNK = 4 * block_dim  # cells of a count row cleared per tile write
    TAIL = NX % CHUNK

    @wp.func
    def lap(g_s: Any, n_s: Any, g_d: Any, n_d: Any, lane: int, q: real, d: real, l0: real, bm: real, cm: real,
            pending: int, do_creep: int, lift: int, clamp: int):
        """One lap from heights ``g_s`` (pending counts ``n_s``) into ``g_d``, landing into ``n_d``.

        Every thread of the block calls it: the tile writes are cooperative (each ends with
        a block barrier), so the round loops run the same count on every thread. The count
        row is cleared in chunks of ``CHUNK`` cells (a few registers per thread, not a
        whole row's).
        """
        block = wp.block_dim()
        rounds = (NX + block - 1) / block
        for k in range(NX / CHUNK):
            wp.tile_assign(n_d, wp.tile_zeros(shape=(CHUNK,), dtype=count_t), offset=(k * CHUNK,))
        if wp.static(TAIL > 0):
            wp.tile_assign(n_d, wp.tile_zeros(shape=(TAIL,), dtype=count_t), offset=(NX - TAIL,))
        for r in range(rounds):
            x = r * block + lane
            live = x < NX
            u = real(0.0)
            if live:
                u = launch_height(g_s, n_s, x, x, 0, NX, 1, q, d, pending, do_creep)
            wp.tile_scatter_masked(g_d, x, u, live)
        for r in range(rounds):
            x = r * block + lane
            live = x < NX
            jump = real(0.0)
            if live:
                jump = jump_length(g_d[x], q, l0, bm, lift)
                if wp.static(slope):
                    jump = with_slope(jump, cm, g_d[wrap(x + 1, NX)], g_d[wrap(x - 1, NX)])
                jump = clamped(jump, clamp)
            if wp.static(linear):
                i0 = 0
                upper = wp.int64(0)
                if live:
                    i0, upper = linear_split(x, jump, NX)
                wp.tile_scatter_add(n_d, i0, grain_units - upper, live)
                wp.tile_scatter_add(n_d, wrap(i0 + 1, NX), upper, live)
            else:
                dest = 0
                if live:
                    dest = grain_cell(x, jump, NX)
                wp.tile_scatter_add(n_d, dest, count_t(1), live)

    return lap


@functools.cache
def get_track_kernel(dtype: str, landing: str, slope: bool, nx: int, block_dim: int = BLOCK_DIM) -> wp.Kernel:
    """The track kernel for a height dtype, landing mode, slope term, track length ``nx`` and block size.

    Tile shapes are compile-time constants, so each ``nx`` is its own kernel; the block
    size is compiled in as CUDA launch bounds (so the compiler keeps to the registers a
    block of that size may use). Launch it with
    ``wp.launch_tiled(kernel, dim=[M], block_dim=block_dim)`` on the states of (M, 1, nx)
    buffers (:mod:`.structs`).
    """
    f = cell_funcs(dtype, landing, True)
    real, count_t = f.real, f.count_t
    State, Model = state_struct(dtype, landing), model_struct(dtype)
    lap = lap_func(dtype, landing, slope, nx, block_dim)
    NX = nx

    @wp.kernel(module="unique", enable_backward=False, launch_bounds=block_dim)
    def track_laps(src: State, dst: State, model: Model, laps: int, pending: int, do_creep: int):
        """``laps`` >= 1 launches of the global kernel for member m, from ``src`` into ``dst``;
        the first with the flags ``pending`` and ``do_creep``, the rest with both set (as
        every launch after launch 0).

        Rows 0 and 1 of the (2, nx) height and count tiles alternate: lap j reads row
        j % 2 and writes row (j + 1) % 2. The laps are unrolled by two so that the rows and,
        after the first lap, the flags are compile-time constants in each copy.
        """
        m, lane = wp.tid()
        row = m * NX
        block = wp.block_dim()
        rounds = (NX + block - 1) / block
        g = wp.tile_zeros(shape=(2, NX), dtype=real, storage="shared")
        n = wp.tile_zeros(shape=(2, NX), dtype=count_t, storage="shared")
        for r in range(rounds):
            x = r * block + lane
            live = x < NX
            gv = real(0.0)
            nv = count_t(0)
            if live:
                gv = src.g[row + x]
                nv = src.n[row + x]
            wp.tile_scatter_masked(g, 0, x, gv, live)
            wp.tile_scatter_masked(n, 0, x, nv, live)
        q, d, l0, bm, cm = model.Q[m], model.D[m], model.L0[m], model.b[m], model.c[m]
        lift, clamp = model.lift, model.clamp
        lap(g[0], n[0], g[1], n[1], lane, q, d, l0, bm, cm, pending, do_creep, lift, clamp)
        for _ in range((laps - 1) / 2):
            lap(g[1], n[1], g[0], n[0], lane, q, d, l0, bm, cm, 1, 1, lift, clamp)
            lap(g[0], n[0], g[1], n[1], lane, q, d, l0, bm, cm, 1, 1, lift, clamp)
        if laps % 2 == 0:
            lap(g[1], n[1], g[0], n[0], lane, q, d, l0, bm, cm, 1, 1, lift, clamp)
        last = laps % 2
        for r in range(rounds):
            x = r * block + lane
            if x < NX:
                dst.g[row + x] = g[last, x]
                dst.n[row + x] = n[last, x]

    return track_laps
