"""Fused transport kernels: pending landing, creep and saltation in one pass.

State of a batch between launches: a height buffer ``g[m, y, x]`` and a buffer of
*landing counts* ``n[m, y, x]`` holding the grains that have left their cells but whose
landing has not yet been added to ``g``. The height is ``g - Q + Q * n / UNIT`` when a
landing is pending, ``g`` otherwise.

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
"""


import functools

import warp as wp

#: Fixed-point resolution of ``linear`` landing: a grain is 2**44 units, so a cell can
#: receive up to 2**19 grains per step without overflow and fractions are kept to 6e-14.
FIXED_POINT_BITS = 44

_WARP_DTYPES = {"float32": wp.float32, "float64": wp.float64}


def count_dtype(landing: str) -> type:
    """Warp dtype of the landing counts for a landing mode."""
    return wp.int64 if landing == "linear" else wp.int32


@functools.cache
def get_kernels(dtype: str, landing: str, slope: bool = False) -> tuple[wp.Kernel, wp.Kernel]:
    """Return ``(transport_step, materialize)`` for a height dtype and landing mode.

    ``slope`` compiles the ``c s`` term of the jump length in (see the module docstring).
    """
    real = _WARP_DTYPES[dtype]
    count_t = count_dtype(landing)
    linear = landing == "linear"
    nearest = landing == "nearest"
    # Constants are built as values of the height type: a bare Python float in a
    # kernel would be a float32 literal.
    unit_inv = real(1.0 / float(1 << FIXED_POINT_BITS) if linear else 1.0)
    grain = real(float(1 << FIXED_POINT_BITS))
    grain_units = wp.int64(1 << FIXED_POINT_BITS)
    sixth = real(1.0 / 6.0)
    twelfth = real(1.0 / 12.0)
    half = real(0.5)
    zero = real(0.0)

    @wp.func
    def wrap(i: int, size: int):
        if i >= size:
            return i - size
        if i < 0:
            return i + size
        return i

    @wp.func
    def periodic_index(t: real, size: int):
        """Integer-valued ``t`` reduced modulo ``size`` (exact for |t| < 2**53 in float64)."""
        s = real(size)
        r = t - wp.floor(t / s) * s
        return wrap(int(r), size)

    @wp.func
    def flat_height(g: wp.array(dtype=real), n: wp.array(dtype=count_t), i: int, q: real, pending: int):
        """Height at flat index i, the pending landing ``n`` applied when ``pending``."""
        h = g[i]
        if pending != 0:
            h = h - q + q * (real(n[i]) * unit_inv)
        return h

    @wp.func
    def crept(g: wp.array(dtype=real), n: wp.array(dtype=count_t), i: int, x: int, y: int,
              nx: int, ny: int, q: real, d: real, pending: int):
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
        nn = flat_height(g, n, xp, q, pending) + flat_height(g, n, xm, q, pending)
        nn = nn + flat_height(g, n, i + dy_p, q, pending) + flat_height(g, n, i + dy_m, q, pending)
        nnn = flat_height(g, n, xp + dy_p, q, pending) + flat_height(g, n, xp + dy_m, q, pending)
        nnn = nnn + flat_height(g, n, xm + dy_p, q, pending) + flat_height(g, n, xm + dy_m, q, pending)
        return h + d * (-h + sixth * nn + twelfth * nnn)

    @wp.func
    def land(counts: wp.array(dtype=count_t), row: int, x: int, jump: real, nx: int):
        """Count the grain of cell x of the row starting at flat index ``row``."""
        if wp.static(linear):
            # split by the fraction of the jump itself, the same for every source cell
            whole = wp.floor(jump)
            upper = wp.int64(wp.rint((jump - whole) * grain))
            i0 = periodic_index(real(x) + whole, nx)
            wp.atomic_add(counts, row + i0, grain_units - upper)
            wp.atomic_add(counts, row + wrap(i0 + 1, nx), upper)
        else:
            target = real(x) + jump
            if wp.static(nearest):
                dest = wp.rint(target)
            else:
                dest = wp.floor(target)
            wp.atomic_add(counts, row + periodic_index(dest, nx), count_t(1))

    @wp.kernel(module="unique")
    def transport_step(
        g_in: wp.array(dtype=real),
        n_in: wp.array(dtype=count_t),
        g_out: wp.array(dtype=real),
        n_out: wp.array(dtype=count_t),
        n_clear: wp.array(dtype=count_t),
        L0: wp.array(dtype=real),
        b: wp.array(dtype=real),
        D: wp.array(dtype=real),
        Q: wp.array(dtype=real),
        c: wp.array(dtype=real),
        nx: int,
        ny: int,
        pending: int,
        do_creep: int,
        do_saltation: int,
        lift: int,
        clamp: int,
    ):
        """One launch over the flattened batch: i = (m * ny + y) * nx + x (32-bit)."""
        i = wp.tid()
        r = i / nx
        x = i - r * nx
        m = r / ny
        y = r - m * ny
        q = Q[m]
        if do_creep != 0:
            u = crept(g_in, n_in, i, x, y, nx, ny, q, D[m], pending)
        else:
            u = flat_height(g_in, n_in, i, q, pending)
        g_out[i] = u
        if do_saltation != 0:
            source = u
            if lift != 0:
                source = u - q
            jump = L0[m] + b[m] * source
            if wp.static(slope):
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
                if do_creep != 0:
                    up = crept(g_in, n_in, ip, xp, y, nx, ny, q, D[m], pending)
                    um = crept(g_in, n_in, im, xm, y, nx, ny, q, D[m], pending)
                else:
                    up = flat_height(g_in, n_in, ip, q, pending)
                    um = flat_height(g_in, n_in, im, q, pending)
                jump = jump + c[m] * (half * (up - um))
            if clamp != 0 and jump < zero:
                jump = zero
            land(n_out, i - x, x, jump, nx)
        n_clear[i] = count_t(0)

    @wp.kernel(module="unique")
    def materialize(
        g: wp.array(dtype=real),
        n: wp.array(dtype=count_t),
        Q: wp.array(dtype=real),
        pending: int,
        ny: int,
        row0: int,
        out: wp.array3d(dtype=real),
    ):
        """Heights of rows row0 .. row0 + out.shape[1] - 1 (pending landing applied)."""
        m, j, x = wp.tid()
        nx = out.shape[2]
        out[m, j, x] = flat_height(g, n, (m * ny + row0 + j) * nx + x, Q[m], pending)

    return transport_step, materialize
