"""Fused transport kernels: pending landing, creep and saltation in one pass.

State of a batch between launches: a height buffer ``g[m, y, x]`` and a buffer of
*landing counts* ``n[m, y, x]`` holding the grains that have left their cells but whose
landing has not yet been added to ``g``. The height is ``g - Q + Q * n / UNIT`` when a
landing is pending, ``g`` otherwise. A kernel takes such a pair as one ``State`` struct
and the batch's parameters as one ``Model`` struct (:mod:`.structs`).

One launch of :func:`transport_step` (1-D over the flattened batch, with 32-bit index
arithmetic: batches are limited to 2**31 - 1 cells) does, for every cell:

1. read the height of the cell and its 8 neighbours with the pending landing applied;
2. creep: ``u = h + D (-h + 1/6 sum(nearest) + 1/12 sum(diagonal))`` (optional);
3. write ``u`` to the output height buffer;
4. saltation: jump length ``L = L0 + b (u - lift) + c s`` (``lift = Q`` for the paper
   scheme, 0 for the thesis code's), clamped at 0 unless backward jumps are allowed, and
   the landing counted at ``x + L`` with an integer atomic add;
5. clear a third count buffer so the next launch can count into it.

The slope ``s`` is the centred, periodic difference of the same field ``u`` along
travel, ``s = (u[x+1] - u[x-1]) / 2`` in mm per cell (mm/mm on the 1 mm lab grid; ``c``
in cells). Centred because it is second-order, vanishes at crests and troughs and is
extreme on the flanks without favouring one neighbour, so ``c`` measures an
up-slope/down-slope asymmetry and not a half-cell shift of the height term (which an
upwind difference would partly be). ``u`` at ``x +- 1`` is recomputed from the same
inputs by the same function as the neighbouring threads compute it, so the slope is
exactly that of the written field. The slope costs two more creep stencils per cell; it
is compiled only into the ``slope=True`` variant, which the driver picks when some
member has ``c != 0`` (with ``c = 0`` the kernel is the same as without the term).

Counts are integers, so the landing sum is independent of thread order: the same
inputs give the same bits on every run, on the CPU and on CUDA. ``nearest`` and
``floor`` count whole grains (int32, UNIT = 1); ``linear`` splits each grain between two
cells in fixed point (int64, UNIT = 2**FIXED_POINT_BITS). Counts of grains are exact, so
the total height is conserved up to the rounding of the final float update.

The per-cell arithmetic (pending landing, creep, jump, landing cells) lives in
:mod:`.cells`, shared with the shared-memory track kernel (:mod:`.track`).
"""


import functools
from typing import Any, NamedTuple

import warp as wp

from .cells import FIXED_POINT_BITS, cell_funcs, count_dtype
from .structs import model_struct, state_struct

__all__ = ["FIXED_POINT_BITS", "TransportKernels", "count_dtype", "get_kernels"]


class TransportKernels(NamedTuple):
    """The global-memory kernels of one height dtype and landing mode.

    ``transport_step``: one fused lap (creep, jump, landing scatter) of every member;
    ``materialize``: heights from the landing counts; ``cut_profile``: one row of each
    member into a (M, nx) buffer; ``apply_landing``: the separate landing pass of a
    variant that does not fuse it.
    """

    transport_step: wp.Kernel
    materialize: wp.Kernel
    cut_profile: wp.Kernel
    apply_landing: wp.Kernel


@functools.cache
def get_kernels(dtype: str, landing: str, slope: bool = False, thin: bool = False) -> TransportKernels:
    """The :class:`TransportKernels` of a height dtype and landing mode.

    ``slope`` compiles the ``c s`` term of the jump length in (see the module docstring).
    ``thin`` is the ``ny = 1`` specialisation (the fitting case): the 9-point creep
    stencil reads only 3 distinct cells there, so it reads each once and sums the same
    values in the same order as the 9-point code (the same bits, tested).
    """
    return TransportKernels(step_kernel(dtype, landing, slope, thin), *read_kernels(dtype, landing))


@functools.cache
def land_func(dtype: str, landing: str) -> Any:
    """``land``: the grain of one cell counted into global landing counts (integer atomics)."""
    f = cell_funcs(dtype, landing, False)
    real, count_t, linear, grain_units = f.real, f.count_t, f.linear, f.grain_units
    wrap, grain_cell, linear_split = f.wrap, f.grain_cell, f.linear_split

    @wp.func
    def land(counts: wp.array(dtype=count_t), row: int, x: int, jump: real, nx: int):
        """Count the grain of cell x of the row starting at flat index ``row``."""
        if wp.static(linear):
            i0, upper = linear_split(x, jump, nx)
            wp.atomic_add(counts, row + i0, grain_units - upper)
            wp.atomic_add(counts, row + wrap(i0 + 1, nx), upper)
        else:
            wp.atomic_add(counts, row + grain_cell(x, jump, nx), count_t(1))

    return land


@wp.func
def row_neighbours(i: int, x: int, nx: int):
    """``(ip, xp, im, xm)``: flat index and x of the cells after and before cell (i, x), wrapped along the row."""
    ip = i + 1
    xp = x + 1
    if x == nx - 1:
        ip = i + 1 - nx
        xp = 0
    im = i - 1
    xm = x - 1
    if x == 0:
        im = i - 1 + nx
        xm = nx - 1
    return ip, xp, im, xm


@functools.cache
def step_kernel(dtype: str, landing: str, slope: bool, thin: bool) -> wp.Kernel:
    """``transport_step``: one fused lap (pending landing, creep, jump, landing count) of every cell."""
    f = cell_funcs(dtype, landing, thin)
    count_t, launch_height = f.count_t, f.launch_height
    State, Model = state_struct(dtype, landing), model_struct(dtype)
    jump_length, with_slope, clamped = f.jump_length, f.with_slope, f.clamped
    land = land_func(dtype, landing)

    @wp.kernel(module="unique")
    def transport_step(
        src: State,
        dst: State,
        n_clear: wp.array(dtype=count_t),
        model: Model,
        nx: int,
        ny: int,
        pending: int,
        do_creep: int,
        do_saltation: int,
    ):
        """One launch over the flattened batch: i = (m * ny + y) * nx + x (32-bit), from ``src`` into ``dst``."""
        i = wp.tid()
        r = i / nx
        x = i - r * nx
        m = r / ny
        y = r - m * ny
        g_in, n_in = src.g, src.n
        q, d = model.Q[m], model.D[m]
        u = launch_height(g_in, n_in, i, x, y, nx, ny, q, d, pending, do_creep)
        dst.g[i] = u
        if do_saltation != 0:
            jump = jump_length(u, q, model.L0[m], model.b[m], model.lift)
            if wp.static(slope):
                ip, xp, im, xm = row_neighbours(i, x, nx)
                up = launch_height(g_in, n_in, ip, xp, y, nx, ny, q, d, pending, do_creep)
                um = launch_height(g_in, n_in, im, xm, y, nx, ny, q, d, pending, do_creep)
                jump = with_slope(jump, model.c[m], up, um)
            land(dst.n, i - x, x, clamped(jump, model.clamp), nx)
        n_clear[i] = count_t(0)

    return transport_step


@functools.cache
def read_kernels(dtype: str, landing: str) -> tuple[wp.Kernel, wp.Kernel, wp.Kernel]:
    """``materialize``, ``cut_profile`` and ``apply_landing``: heights with the pending landing applied."""
    f = cell_funcs(dtype, landing, False)
    real, flat_height = f.real, f.flat_height
    State, Model = state_struct(dtype, landing), model_struct(dtype)

    @wp.kernel(module="unique")
    def materialize(state: State, model: Model, pending: int, ny: int, row0: int, out: wp.array3d(dtype=real)):
        """Heights of rows row0 .. row0 + out.shape[1] - 1 (pending landing applied)."""
        m, j, x = wp.tid()
        nx = out.shape[2]
        out[m, j, x] = flat_height(state.g, state.n, (m * ny + row0 + j) * nx + x, model.Q[m], pending)

    @wp.kernel(module="unique")
    def cut_profile(state: State, model: Model, pending: int, ny: int, nx: int, row: int,
                    out: wp.array2d(dtype=wp.float64)):
        """out[m, x] = height of row ``row`` as float64 (``out`` may be wider and taller)."""
        m, x = wp.tid()
        out[m, x] = wp.float64(flat_height(state.g, state.n, (m * ny + row) * nx + x, model.Q[m], pending))

    @wp.kernel(module="unique")
    def apply_landing(state: State, model: Model, cells: int):
        """g[i] = height with the pending landing applied, in place (``cells`` per member)."""
        i = wp.tid()
        state.g[i] = flat_height(state.g, state.n, i, model.Q[i / cells], 1)

    return materialize, cut_profile, apply_landing
