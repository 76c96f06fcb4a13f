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

from .errors import InputError

SCHEMES = ("paper", "cellbedform")
LANDINGS = ("nearest", "floor", "linear")
BACKWARDS = ("clamp", "allow")
DTYPES = ("float32", "float64")
PARAM_NAMES = ("L0", "b", "D", "Q", "c")
D_MAX = 1.5

#: The thesis's fixed values and its fitted saltation parameters for 2.08 m/s.
THESIS_D = 1.2
THESIS_Q = 0.2
THESIS_L0 = 4808.85
THESIS_B = 50.94


def parse_name_list(text: str, allowed: tuple[str, ...], option: str, noun: str) -> tuple[str, ...]:
    """``"a,b"`` -> ("a", "b"), refusing an empty list, unknown names and repeats."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise InputError(f"{option} {text!r}: name at least one of {', '.join(allowed)}")
    for n in names:
        if n not in allowed:
            raise InputError(f"{option} {text}: unknown {noun} {n!r} (choose from {', '.join(allowed)})")
    if len(set(names)) != len(names):
        raise InputError(f"{option} {text}: a {noun} is named twice")
    return names


def _choice(value: str, allowed: tuple[str, ...], option: str) -> str:
    if value not in allowed:
        raise InputError(f"{option} {value!r}: must be one of {', '.join(allowed)}")
    return value


@dataclass(frozen=True)
class ModelOptions:
    """How one step is computed (see MODEL.md).

    scheme: ``paper`` (saltation, then creep, as the thesis text writes it) or
        ``cellbedform`` (creep, then saltation from the crept field, as the thesis code).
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
        _choice(self.scheme, SCHEMES, "--scheme")
        _choice(self.landing, LANDINGS, "--landing")
        _choice(self.backward, BACKWARDS, "--backward")
        _choice(self.dtype, DTYPES, "--dtype")

    def as_dict(self) -> dict[str, str]:
        return {"scheme": self.scheme, "landing": self.landing, "backward": self.backward, "dtype": self.dtype}


def _as_member_array(name: str, value: float | np.ndarray, members: int | None) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=np.float64)).copy()
    if arr.ndim != 1:
        raise InputError(f"--{name}: expected a scalar or one value per member, got shape {arr.shape}")
    if members is not None and arr.size == 1:
        arr = np.full(members, arr[0])
    if not np.all(np.isfinite(arr)):
        raise InputError(f"--{name}: must be finite, got {arr[~np.isfinite(arr)][0]}")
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
            raise InputError(f"--D {bad_d[0]:g}: must lie in [0, {D_MAX}) (creep is unstable beyond)")
        bad_q = self.Q[self.Q < 0]
        if bad_q.size:
            raise InputError(f"--Q {bad_q[0]:g}: must be >= 0 (mm)")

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

    def member(self, k: int) -> ModelParams:
        """The parameters of member ``k`` alone (a batch of one)."""
        return ModelParams(*(getattr(self, n)[k : k + 1] for n in PARAM_NAMES))

    def as_dict(self, k: int | None = None) -> dict[str, float | list[float]]:
        """Plain floats for member ``k``, or lists for all members."""
        if k is None:
            return {n: getattr(self, n).tolist() for n in PARAM_NAMES}
        return {n: float(getattr(self, n)[k]) for n in PARAM_NAMES}
