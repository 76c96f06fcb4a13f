"""Model parameters and scheme options.

Units (the lab track has 1 mm cells, so cells and mm coincide there):

- ``L0``: base saltation length, cells.
- ``b``: growth of the saltation length with height, cells per mm of height.
- ``D``: creep (relaxation) rate, dimensionless, in [0, 1.5) for stability.
- ``Q``: height of grains each cell ejects per step, mm.
- ``c``: growth of the saltation length with the local slope along travel, cells per
  unit slope (mm of height per cell; mm/mm on the 1 mm lab grid). Default 0: the thesis's
  ``L = L0 + b h``; otherwise ``L = L0 + b h + c s`` with ``s = (h[x+1] - h[x-1]) / 2``
  of the field whose height enters L (see :mod:`wbwarp.kernels.transport`).

A batch of M members holds one value of each parameter per member.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .defaults import D_MAX, THESIS, check_D
from .errors import FieldError, InputError, ref

SCHEMES = ("paper", "cellbedform")
#: Names that say what the schemes do; ModelOptions stores the canonical name.
SCHEME_ALIASES = {"saltation-first": "paper", "creep-first": "cellbedform"}
LANDINGS = ("nearest", "floor", "linear")
BACKWARDS = ("clamp", "allow")
DTYPES = ("float32", "float64")
PARAM_NAMES = ("L0", "b", "D", "Q", "c")
PARAM_UNITS = {"L0": "cells", "b": "cells/mm", "D": "1", "Q": "mm", "c": "cells"}
"""Units of each model parameter (``1``: dimensionless), for self-describing outputs."""

#: The thesis's fixed values and its fitted saltation parameters for 2.08 m/s.
THESIS_D = THESIS.D
THESIS_Q = THESIS.Q
THESIS_L0 = THESIS.L0
THESIS_B = THESIS.b


def check_names(field: str, names: tuple[str, ...], allowed: tuple[str, ...], noun: str,
                shown: str | None = None) -> tuple[str, ...]:
    """``names`` (at least one, each of ``allowed``, none twice); the error names ``field`` and
    shows the value as ``shown`` (default the names joined by commas)."""
    shown = ",".join(names) if shown is None else shown
    if not names:
        raise FieldError(field, repr(shown), f"name at least one of {', '.join(allowed)}")
    for n in names:
        if n not in allowed:
            raise FieldError(field, shown, f"unknown {noun} {n!r} (choose from {', '.join(allowed)})")
    if len(set(names)) != len(names):
        raise FieldError(field, shown, f"a {noun} is named twice")
    return tuple(names)


def _choice(value: str, allowed: tuple[str, ...], field: str) -> str:
    if value not in allowed:
        raise FieldError(field, repr(value), f"must be one of {', '.join(allowed)}")
    return value


@dataclass(frozen=True)
class ModelOptions:
    """How one step is computed (see MODEL.md).

    scheme: ``paper`` (saltation, then creep, as the thesis text writes it) or
        ``cellbedform`` (creep, then saltation from the crept field, as the thesis code);
        ``saltation-first`` and ``creep-first`` are accepted for them and stored as
        ``paper`` and ``cellbedform``.
    landing: ``nearest`` (round half to even), ``floor``, or ``linear`` (Q split between
        the two neighbouring cells by the fractional part of the jump).
    backward: ``clamp`` (jump lengths below 0 become 0) or ``allow`` (wrap backwards).
    dtype: ``float32`` or ``float64`` for heights and parameters on the device.
    """

    scheme: str = "cellbedform"
    landing: str = "nearest"
    backward: str = "clamp"
    dtype: str = "float64"

    def __post_init__(self) -> None:
        object.__setattr__(self, "scheme", SCHEME_ALIASES.get(self.scheme, self.scheme))
        _choice(self.scheme, SCHEMES, "scheme")
        _choice(self.landing, LANDINGS, "landing")
        _choice(self.backward, BACKWARDS, "backward")
        _choice(self.dtype, DTYPES, "dtype")

    def as_dict(self) -> dict[str, str]:
        return {"scheme": self.scheme, "landing": self.landing, "backward": self.backward, "dtype": self.dtype}


def _as_member_array(name: str, value: float | np.ndarray, members: int | None) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64)).copy()
    if arr.ndim != 1:
        raise FieldError(name, None, f"expected a scalar or one value per member, got shape {arr.shape}")
    if members is not None and arr.size == 1:
        arr = np.full(members, arr[0])
    if not np.all(np.isfinite(arr)):
        raise FieldError(name, None, f"must be finite, got {arr[~np.isfinite(arr)][0]}")
    return arr


@dataclass(frozen=True)
class ModelParams:
    """Per-member parameters of a batch, each a float64 array of length M."""

    L0: np.ndarray
    b: np.ndarray
    D: np.ndarray
    Q: np.ndarray
    c: np.ndarray = field(default_factory=lambda: np.zeros(1))
    members: int = field(init=False)

    def __post_init__(self) -> None:
        arrays = {n: _as_member_array(n, getattr(self, n), None) for n in PARAM_NAMES}
        sizes = {a.size for a in arrays.values()}
        m = max(sizes)
        if sizes - {1, m}:
            raise InputError(f"parameters have different member counts: { {n: a.size for n, a in arrays.items()} }")
        for n, a in arrays.items():
            object.__setattr__(self, n, np.full(m, a[0]) if a.size == 1 else a)
        object.__setattr__(self, "members", m)
        bad_d = self.D[(self.D < 0) | (self.D >= D_MAX)]
        if bad_d.size:
            check_D(float(bad_d[0]), float(bad_d[0]), value=f"{bad_d[0]:g}")
        bad_q = self.Q[self.Q < 0]
        if bad_q.size:
            raise FieldError("Q", f"{bad_q[0]:g}", "must be >= 0 (mm)")

    @classmethod
    def broadcast(
        cls,
        members: int,
        L0: float | np.ndarray = THESIS_L0,
        b: float | np.ndarray = THESIS_B,
        D: float | np.ndarray = THESIS_D,
        Q: float | np.ndarray = THESIS_Q,
        c: float | np.ndarray = 0.0,
    ) -> ModelParams:
        """Parameters for ``members`` members; scalars are repeated for every member."""
        return cls(*(_as_member_array(n, v, members) for n, v in zip(PARAM_NAMES, (L0, b, D, Q, c))))

    @property
    def has_slope(self) -> bool:
        """Whether some member's jump length depends on the slope (``c != 0``)."""
        return bool(np.any(self.c != 0))

    def repeat(self, count: int) -> ModelParams:
        """Each member ``count`` times in a row: member ``m * count + r`` is member ``m`` (replica ``r``)."""
        return ModelParams(*(np.repeat(getattr(self, n), count) for n in PARAM_NAMES))

    def member(self, k: int) -> ModelParams:
        """The parameters of member ``k`` alone (a batch of one)."""
        return ModelParams(*(getattr(self, n)[k : k + 1] for n in PARAM_NAMES))

    def as_dict(self, k: int | None = None) -> dict[str, float | list[float]]:
        """Plain floats for member ``k``, or lists for all members."""
        if k is None:
            return {n: getattr(self, n).tolist() for n in PARAM_NAMES}
        return {n: float(getattr(self, n)[k]) for n in PARAM_NAMES}


#: Largest integer below which every integer is exact: landing cells stay exact below it.
EXACT_INTEGER = {"float32": 2.0**24, "float64": 2.0**53}


def reachable_height_mm(initial_abs_max_mm: float, q_max_mm: float, nx: int, laps: int) -> float:
    """A bound (mm) on the heights ``laps`` laps of saltation can reach: the initial
    surface's largest |h| plus, every lap, the whole row's grains (``nx * Q``) piled onto
    one cell (creep, which damps the surface for ``0 <= D < 1.5``, is left out)."""
    return float(initial_abs_max_mm) + max(int(laps), 1) * nx * float(q_max_mm) + float(q_max_mm)


def check_representable(params: ModelParams, dtype: str, initial: np.ndarray, steps: int,
                        sources: dict[str, str] | None = None, surface: str = "initial surface") -> None:
    """Refuse parameters whose run would overflow or land grains in the wrong cell in ``dtype``.

    - every parameter and initial height must be finite in ``dtype`` (float32 overflows
      above 3.4e38);
    - the heights ``steps`` laps can reach (:func:`reachable_height_mm`) must keep the
      surface's sum of squares, and every jump ``L0 + b * h``, finite;
    - ``x + L0 + b * h`` over the heights of the first lap must stay below
      :data:`EXACT_INTEGER` (2**53 in float64, 2**24 in float32), where landing cells are
      still exact integers (1e16 in float64 would land every grain on a multiple of 2).

    The errors are :class:`~wbwarp.errors.FieldError` of the parameter's field (``L0``), or
    of the field in ``sources`` that set it (``{"L0": "vary"}``: ``vary L0 ...``);
    ``initial`` holds the heights (mm) the run starts from, shape (..., nx), and
    ``surface`` says where they came from (a file name) for the messages.
    """
    h = np.asarray(initial)
    h_max = float(np.max(np.abs(h))) if h.size else 0.0
    check_reach(params, dtype, h_max, int(h.size), int(h.shape[-1]), steps, sources, surface)


def check_reach(params: ModelParams, dtype: str, h_max: float, cells: int, nx: int, steps: int,
                sources: dict[str, str] | None = None, surface: str = "initial surface") -> None:
    """:func:`check_representable` of a surface of ``cells`` cells, ``nx`` along the track,
    whose largest |height| is ``h_max`` (mm)."""
    sources = sources or {}

    def said(n: str) -> tuple[str, str]:
        """(field, value as shown) of parameter ``n``'s largest value."""
        return (sources[n], f"{n} {big[n]:g}") if n in sources else (n, f"{big[n]:g}")

    finfo = np.finfo(dtype)
    top = float(finfo.max)
    big = {n: float(np.max(np.abs(getattr(params, n)))) for n in PARAM_NAMES}
    hint = f"; use {ref('dtype')} float64" if dtype == "float32" else ""
    for n in PARAM_NAMES:
        if big[n] > top:
            raise FieldError(*said(n), f"overflows {dtype} (largest {top:.3g}){hint}")
    if h_max > top:
        raise InputError(f"{surface}: heights up to {h_max:g} mm overflow {dtype}{hint}")
    reach = reachable_height_mm(h_max, big["Q"], nx, steps)
    limit = float(np.sqrt(top / max(cells, 1)))
    if not h_max < limit:
        raise InputError(f"{surface}: heights up to {h_max:g} mm, beyond {limit:.3g} mm where {dtype} statistics "
                         "of the surface overflow")
    if not reach < limit:
        raise FieldError(*said("Q"), f"heights could reach {reach:.3g} mm in {steps} laps "
                         f"of {nx} cells, beyond {limit:.3g} mm where {dtype} statistics of the surface overflow")
    for laps, bound in ((steps, top), (1, EXACT_INTEGER[dtype])):
        reach = reachable_height_mm(h_max, big["Q"], nx, laps)
        # |s| = |h[x+1] - h[x-1]| / 2 <= reach, so the slope term adds at most |c| * reach
        terms = {"L0": big["L0"], "b": big["b"] * reach, "c": big["c"] * reach}
        jump = sum(terms.values()) + nx
        if not jump < bound:
            worst = max(terms, key=terms.__getitem__)
            why = (f"overflows {dtype}" if bound == top else
                   f"is beyond 2**{int(np.log2(bound))} = {bound:.3g}, where {dtype} cannot represent the "
                   "landing cell exactly")
            problem = f"the jump L0 + b*h + c*s (up to {jump:.3g} cells) {why}{hint}"
            field, value = said(worst)
            if worst != "L0" and h_max * max(abs(big[worst]), 1.0) >= bound / 4:  # the heights, not the factor
                raise InputError(f"{surface}: heights up to {h_max:g} mm (times {ref(field)} {value}): {problem}")
            raise FieldError(field, value, problem)
