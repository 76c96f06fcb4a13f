"""The kernels' struct arguments: the model of a batch and a state of its surfaces.

Every transport kernel takes the batch's :func:`model_struct` (the per-member parameter
arrays and the scheme's switches) as one ``model`` argument, and each surface state it
reads or writes as one :func:`state_struct` (heights and the landing counts pending on
them), the way Warp's own examples hand a kernel its model and state. A struct type holds
typed arrays, so there is one per height dtype (and count dtype), each built once.

A struct is passed to a launch by value: its array fields are pointers, and a captured
CUDA graph keeps the pointers it was captured with. The driver
(:class:`wbwarp.simulation.Simulation`) therefore builds its structs once, from arrays
it allocates once and afterwards only overwrites in place.
"""

import functools
from typing import Any

import warp as wp

from .cells import WARP_DTYPES, count_dtype


@functools.cache
def model_struct(dtype: str) -> Any:
    """``Model``: the Warp struct of a batch's parameters in height dtype ``dtype``."""
    real = WARP_DTYPES[dtype]

    @wp.struct
    class Model:
        """Per-member ``L0`` (cells), ``b`` (cells/mm), ``D`` (-), ``Q`` (mm) and ``c`` (cells),
        arrays of M; ``lift`` 1 when the jump length reads ``u - Q`` (paper scheme), 0 when
        it reads ``u``; ``clamp`` 1 when backward jumps are clamped at 0, else 0."""

        L0: wp.array(dtype=real)
        b: wp.array(dtype=real)
        D: wp.array(dtype=real)
        Q: wp.array(dtype=real)
        c: wp.array(dtype=real)
        lift: int
        clamp: int

    return Model


@functools.cache
def state_struct(dtype: str, landing: str) -> Any:
    """``State``: the Warp struct of a surface state in height dtype ``dtype`` for a landing mode."""
    real, count_t = WARP_DTYPES[dtype], count_dtype(landing)

    @wp.struct
    class State:
        """Heights ``g`` (mm) and landing counts ``n`` (grains, or 2**-FIXED_POINT_BITS grains
        for ``linear``), flattened over ``(m, y, x)``: the height is ``g - Q + Q n / UNIT``
        while the landing ``n`` is pending, ``g`` otherwise."""

        g: wp.array(dtype=real)
        n: wp.array(dtype=count_t)

    return State


def batch_model(dtype: str, L0: wp.array, b: wp.array, D: wp.array, Q: wp.array, c: wp.array, lift: bool,
                clamp: bool) -> Any:
    """A :func:`model_struct` instance pointing at the given (M,) parameter arrays (not copies)."""
    model = model_struct(dtype)()
    model.L0, model.b, model.D, model.Q, model.c = L0, b, D, Q, c
    model.lift, model.clamp = int(lift), int(clamp)
    return model


def surface_state(dtype: str, landing: str, g: wp.array, n: wp.array) -> Any:
    """A :func:`state_struct` instance pointing at flat heights ``g`` and counts ``n`` (not copies)."""
    state = state_struct(dtype, landing)()
    state.g, state.n = g, n
    return state
