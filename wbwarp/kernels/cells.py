"""Per-cell physics shared by the transport kernels: one definition, so the same bits.

:func:`cell_funcs` builds, for a height dtype and landing mode, the ``@wp.func`` s that
both the global-memory kernel (:mod:`.transport`, one thread per cell of the batch) and
the shared-memory track kernel (:mod:`.track`, one block per member) call: the height
with a pending landing applied, the creep stencil, the jump length and the landing
cell(s). ``flat_height`` and ``crept`` take their height and count buffers as generic
arguments, so the same code reads a Warp array (global memory) or a shared-memory tile:
the two kernels do the same floating-point operations in the same order on the same
values, and therefore produce the same bits.

Units: heights and Q in mm, L0 and c in cells, b in cells/mm, D dimensionless; a
landing count is in grains (``nearest``, ``floor``) or in 2**-FIXED_POINT_BITS of a
grain (``linear``).

Each factory below is cached per dtype (and mode), and builds its constants as values
of the height type: a bare Python float in a kernel would be a float32 literal.
"""


import functools
from typing import Any, NamedTuple

import warp as wp

#: Fixed-point resolution of ``linear`` landing: a grain is 2**44 units, so a cell can
#: receive up to 2**19 grains per step without overflow and fractions are kept to 6e-14.
FIXED_POINT_BITS = 44

WARP_DTYPES = {"float32": wp.float32, "float64": wp.float64}


def count_dtype(landing: str) -> type:
    """Warp dtype of the landing counts for a landing mode."""
    return wp.int64 if landing == "linear" else wp.int32


class CellFuncs(NamedTuple):
    """The per-cell ``@wp.func`` s and constants of one height dtype, landing mode and stencil."""

    real: type
    count_t: type
    linear: bool
    grain_units: Any
    wrap: Any
    flat_height: Any
    launch_height: Any
    jump_length: Any
    with_slope: Any
    clamped: Any
    grain_cell: Any
    linear_split: Any


@functools.cache
def cell_funcs(dtype: str, landing: str, thin: bool) -> CellFuncs:
    """The per-cell functions and constants for a height dtype, landing mode and stencil.

    ``thin`` is the ``ny = 1`` specialisation of the creep stencil: the 9-point stencil
    reads only 3 distinct cells there, so it reads each once and sums the same values in
    the same order as the 9-point code (the same bits, tested).
    """
    wrap = index_funcs(dtype)[0]
    flat_height = pending_height(dtype, landing)
    launch_height = launch_height_func(dtype, landing, thin)
    jump_length, with_slope, clamped = jump_funcs(dtype)
    grain_cell, linear_split = landing_funcs(dtype, landing)
    return CellFuncs(WARP_DTYPES[dtype], count_dtype(landing), landing == "linear",
                     wp.int64(1 << FIXED_POINT_BITS), wrap, flat_height, launch_height, jump_length,
                     with_slope, clamped, grain_cell, linear_split)


@functools.cache
def index_funcs(dtype: str) -> tuple[Any, Any]:
    """``wrap`` (an index one step outside [0, size) back in) and ``periodic_index``."""
    real = WARP_DTYPES[dtype]

    @wp.func
    def wrap(i: int, size: int):
        """``i`` in [-size, 2 size) moved into [0, size)."""
        if i >= size:
            return i - size
        if i < 0:
            return i + size
        return i

    @wp.func
    def periodic_index(t: real, size: int):
        """Integer-valued ``t`` reduced modulo ``size`` (exact for |t| < 2**53 in float64).

        Always in [0, size): a NaN, infinite or too large ``t`` (refused by the parameter
        checks) gives 0 rather than an index outside the row.
        """
        s = real(size)
        r = t - wp.floor(t / s) * s
        i = int(0)
        if r >= -s and r < s:  # false for NaN
            i = wrap(int(r), size)
        return i

    return wrap, periodic_index


@functools.cache
def pending_height(dtype: str, landing: str) -> Any:
    """``flat_height``: the height at a flat index with the pending landing applied."""
    real = WARP_DTYPES[dtype]
    unit_inv = real(1.0 / float(1 << FIXED_POINT_BITS) if landing == "linear" else 1.0)

    @wp.func
    def flat_height(g: Any, n: Any, i: int, q: real, pending: int):
        """Height at flat index i, the pending landing ``n`` applied when ``pending``."""
        h = g[i]
        if pending != 0:
            h = h - q + q * (real(n[i]) * unit_inv)
        return h

    return flat_height


@functools.cache
def launch_height_func(dtype: str, landing: str, thin: bool) -> Any:
    """``launch_height``, the height a launch writes: crept (the creep stencil ``crept``) or only landed."""
    real = WARP_DTYPES[dtype]
    flat_height = pending_height(dtype, landing)
    sixth = real(1.0 / 6.0)
    twelfth = real(1.0 / 12.0)

    @wp.func
    def crept(g: Any, n: Any, i: int, x: int, y: int, nx: int, ny: int, q: real, d: real, pending: int):
        """Creep at flat index i = (m * ny + y) * nx + x, neighbours wrapped in x and y."""
        xp = i + 1
        if x == nx - 1:
            xp = i + 1 - nx
        xm = i - 1
        if x == 0:
            xm = i - 1 + nx
        dy_p = nx
        if y == ny - 1:
            dy_p = nx - ny * nx
        dy_m = -nx
        if y == 0:
            dy_m = ny * nx - nx
        h = flat_height(g, n, i, q, pending)
        if wp.static(thin):
            hp = flat_height(g, n, xp, q, pending)
            hm = flat_height(g, n, xm, q, pending)
            nn_thin = hp + hm + h + h
            nnn_thin = hp + hp + hm + hm
            return h + d * (-h + sixth * nn_thin + twelfth * nnn_thin)
        nn = flat_height(g, n, xp, q, pending) + flat_height(g, n, xm, q, pending)
        nn = nn + flat_height(g, n, i + dy_p, q, pending) + flat_height(g, n, i + dy_m, q, pending)
        nnn = flat_height(g, n, xp + dy_p, q, pending) + flat_height(g, n, xp + dy_m, q, pending)
        nnn = nnn + flat_height(g, n, xm + dy_p, q, pending) + flat_height(g, n, xm + dy_m, q, pending)
        return h + d * (-h + sixth * nn + twelfth * nnn)

    @wp.func
    def launch_height(g: Any, n: Any, i: int, x: int, y: int, nx: int, ny: int, q: real, d: real, pending: int,
                      do_creep: int):
        """The height a launch writes at flat index i: crept when ``do_creep``, else only the pending landing applied."""
        if do_creep != 0:
            return crept(g, n, i, x, y, nx, ny, q, d, pending)
        return flat_height(g, n, i, q, pending)

    return launch_height


@functools.cache
def jump_funcs(dtype: str) -> tuple[Any, Any, Any]:
    """``jump_length``, ``with_slope`` (the ``c s`` term) and ``clamped`` (the backward rule), in cells."""
    real = WARP_DTYPES[dtype]
    half = real(0.5)
    zero = real(0.0)

    @wp.func
    def jump_length(u: real, q: real, l0: real, bm: real, lift: int):
        """``L0 + b (u - lift)`` (cells), ``lift = Q`` for the paper scheme, 0 otherwise."""
        source = u
        if lift != 0:
            source = u - q
        return l0 + bm * source

    @wp.func
    def with_slope(jump: real, cm: real, up: real, um: real):
        """The jump plus ``c s``, ``s = (u[x+1] - u[x-1]) / 2`` the centred slope (mm per cell)."""
        return jump + cm * (half * (up - um))

    @wp.func
    def clamped(jump: real, clamp: int):
        """The jump, 0 where it is backward and backward jumps are clamped."""
        if clamp != 0 and jump < zero:
            return zero
        return jump

    return jump_length, with_slope, clamped


@functools.cache
def landing_funcs(dtype: str, landing: str) -> tuple[Any, Any]:
    """``grain_cell`` (``nearest``, ``floor``: the one landing cell) and ``linear_split`` (``linear``)."""
    real = WARP_DTYPES[dtype]
    nearest = landing == "nearest"
    grain = real(float(1 << FIXED_POINT_BITS))
    zero = real(0.0)
    periodic_index = index_funcs(dtype)[1]

    @wp.func
    def grain_cell(x: int, jump: real, nx: int):
        """Cell in [0, nx) where the whole grain of cell x lands (``nearest`` or ``floor``)."""
        target = real(x) + jump
        if wp.static(nearest):
            dest = wp.rint(target)
        else:
            dest = wp.floor(target)
        return periodic_index(dest, nx)

    @wp.func
    def linear_split(x: int, jump: real, nx: int):
        """``(i0, upper)``: ``linear`` landing puts ``2**FIXED_POINT_BITS - upper`` units in
        cell i0 and ``upper`` in cell i0 + 1 (wrapped), split by the fraction of the jump
        itself, the same for every source cell."""
        whole = wp.floor(jump)
        frac = jump - whole
        if not (frac >= zero and frac < real(1.0)):  # NaN or infinite jump
            frac = zero
        upper = wp.int64(wp.rint(frac * grain))
        return periodic_index(real(x) + whole, nx), upper

    return grain_cell, linear_split
