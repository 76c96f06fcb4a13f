"""The fitted parameter space: which of L0, b, D, Q vary, their bounds, the fixed rest."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import check_D, default_bounds
from ..errors import FieldError, excerpt, ref
from ..params import PARAM_NAMES, ModelParams, check_names


def check_bounds(name: str, lo: float, hi: float) -> tuple[float, float]:
    """The fit bounds (lo, hi) of parameter ``name``: finite, lo < hi, within D's stable range
    and Q >= 0; the error names the field ``bounds``."""
    shown = f"{excerpt(name)}={lo:g}:{hi:g}"
    if name not in PARAM_NAMES:
        raise FieldError("bounds", shown, f"unknown parameter {excerpt(name, quote=True)} (choose from {', '.join(PARAM_NAMES)})")
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise FieldError("bounds", shown, "lo and hi must be finite")
    if lo >= hi:
        raise FieldError("bounds", shown, "lo must be < hi")
    if name == "D":
        check_D(lo, hi, "bounds", shown)
    if name == "Q" and lo < 0:
        raise FieldError("bounds", shown, "Q must be >= 0")
    return float(lo), float(hi)


@dataclass(frozen=True)
class ParameterSpace:
    """Fitted names with (lo, hi) bounds; the other parameters fixed at ``fixed``."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    fixed: dict[str, float]

    @classmethod
    def build(cls, names: tuple[str, ...], bounds: dict[str, tuple[float, float]], fixed: dict[str, float], nx: int) -> ParameterSpace:
        """The space of ``names`` (fitted, see :func:`~wbwarp.params.check_names`) within ``bounds``
        (:func:`check_bounds`; the others by :func:`~wbwarp.defaults.default_bounds` for ``nx``
        cells), the other parameters at ``fixed``."""
        names = check_names("fit", tuple(names), PARAM_NAMES, "parameter")
        extra = set(bounds) - set(names)
        if extra:
            raise FieldError("bounds", None,
                             f"{', '.join(sorted(extra))} is not fitted (add it to {ref('fit')} or drop its bounds)")
        full = default_bounds(nx) | {n: check_bounds(n, *b) for n, b in bounds.items()}
        lower = np.array([full[n][0] for n in names])
        upper = np.array([full[n][1] for n in names])
        ModelParams.broadcast(1, **fixed)
        return cls(names, lower, upper, dict(fixed))

    @property
    def bounds(self) -> dict[str, list[float]]:
        """The box as a record holds it: {name: [lo, hi]} in the parameters' units."""
        return {n: [float(lo), float(hi)] for n, lo, hi in zip(self.names, self.lower, self.upper)}

    @property
    def dims(self) -> int:
        return len(self.names)

    def to_params(self, positions: np.ndarray) -> ModelParams:
        """Positions (n, dims) -> ModelParams for n members (fixed values repeated)."""
        pos = np.atleast_2d(np.asarray(positions, dtype=np.float64))
        if pos.shape[1] != self.dims:
            raise ValueError(f"positions have {pos.shape[1]} columns, the space has {self.dims}")
        values: dict[str, float | np.ndarray] = dict(self.fixed)
        for j, n in enumerate(self.names):
            values[n] = pos[:, j]
        return ModelParams.broadcast(pos.shape[0], **values)

    def full(self, position: np.ndarray) -> dict[str, float]:
        """All four parameters at one position."""
        return self.to_params(np.asarray(position)[None]).as_dict(0)  # type: ignore[return-value]
