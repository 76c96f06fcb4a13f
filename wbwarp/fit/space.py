"""The fitted parameter space: which of L0, b, D, Q vary, their bounds, the fixed rest."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..params import D_MAX, PARAM_NAMES, ModelParams, parse_name_list


def parse_names(text: str) -> tuple[str, ...]:
    """``"L0,b"`` -> ("L0", "b"), refusing unknown or repeated names (``--fit``)."""
    return parse_name_list(text, PARAM_NAMES, "--fit", "parameter")


def parse_bounds(text: str | None) -> dict[str, tuple[float, float]]:
    """``"L0=0:4450,b=0:80"`` -> {"L0": (0, 4450), "b": (0, 80)} (``--bounds``)."""
    out: dict[str, tuple[float, float]] = {}
    if not text:
        return out
    for item in text.split(","):
        name, sep, rng = item.partition("=")
        name = name.strip()
        if not sep or ":" not in rng:
            raise InputError(f"--bounds {item!r}: expected NAME=lo:hi")
        if name not in PARAM_NAMES:
            raise InputError(f"--bounds {item!r}: unknown parameter {name!r} (choose from {', '.join(PARAM_NAMES)})")
        lo_s, hi_s = rng.split(":", 1)
        try:
            lo, hi = float(lo_s), float(hi_s)
        except ValueError:
            raise InputError(f"--bounds {item!r}: lo and hi must be numbers") from None
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise InputError(f"--bounds {item!r}: lo and hi must be finite")
        if lo >= hi:
            raise InputError(f"--bounds {item!r}: lo must be < hi")
        out[name] = (lo, hi)
    return out


L0_BOUNDS_TRACKS = (-0.25, 1.6)
"""Default L0 bounds in track lengths: from -nx/4 (no saltation: L = L0 + b h < 0 is
clamped to 0 wherever h < -L0/b) to 1.6 nx (beyond the track, where L0 and L0 - nx differ
once the clamp acts); -1112.5 to 7120 cells on the 4450-cell lab track."""

B_BOUNDS = (0.0, 100.0)
"""Default b bounds (cells/mm): from 0 (pure creep) up."""


def default_bounds(nx: int) -> dict[str, tuple[float, float]]:
    """Bounds when none are given: L0 from -nx/4 to 1.6 nx, b 0 to 100 cells/mm, D 0 to
    1.49, Q 0 to 1 mm, c -nx to nx (cells per unit slope). They contain every published thesis parameter set on the lab
    track (L0 -70.89 ... 6794.85, b 10 ... 68.99)."""
    lo, hi = L0_BOUNDS_TRACKS
    return {"L0": (lo * nx, hi * nx), "b": B_BOUNDS, "D": (0.0, 1.49), "Q": (0.0, 1.0), "c": (-float(nx), float(nx))}


@dataclass(frozen=True)
class ParameterSpace:
    """Fitted names with (lo, hi) bounds; the other parameters fixed at ``fixed``."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    fixed: dict[str, float]

    @classmethod
    def build(cls, names: tuple[str, ...], bounds: dict[str, tuple[float, float]], fixed: dict[str, float], nx: int) -> ParameterSpace:
        extra = set(bounds) - set(names)
        if extra:
            raise InputError(f"--bounds: {', '.join(sorted(extra))} is not fitted (add it to --fit or drop its bounds)")
        full = default_bounds(nx) | bounds
        lower = np.array([full[n][0] for n in names])
        upper = np.array([full[n][1] for n in names])
        if "D" in names:
            lo, hi = full["D"]
            if lo < 0 or hi >= D_MAX:
                raise InputError(f"--bounds D={lo:g}:{hi:g}: D must stay in [0, {D_MAX}) (creep is unstable beyond)")
        if "Q" in names and full["Q"][0] < 0:
            raise InputError(f"--bounds Q={full['Q'][0]:g}:{full['Q'][1]:g}: Q must be >= 0")
        ModelParams.broadcast(1, **fixed)
        return cls(names, lower, upper, dict(fixed))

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
