"""What a sweep varies: parameter axes (``--vary``), the mode, and the initial surfaces.

A sweep is a list of members, each a full parameter set (L0, b, D, Q) and the name of
its initial surface. Members are ordered initial-major: every initial surface (in the
order of ``--vary-initial``) runs the whole parameter set, and chunks of a batch never
mix two initial surfaces. Within one initial:

- grid mode (default): the full Cartesian product of the axes, in the order the
  ``--vary`` options were given, the last axis varying fastest;
- one-at-a-time: each axis alone, in order, the other parameters at the base values.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..params import D_MAX, PARAM_NAMES, parse_name_list

UNITS = {"L0": "cells", "b": "cells/mm", "D": "", "Q": "mm", "c": "cells"}
"""Units of each parameter, for labels."""

INITIALS = ("measured", "flat", "random")
"""Initial surfaces ``--vary-initial`` can name."""


def label(name: str) -> str:
    """Axis label of a parameter: ``"L0 (cells)"``, ``"D"``."""
    return f"{name} ({UNITS[name]})" if UNITS.get(name) else name


@dataclass(frozen=True)
class Axis:
    """One varied parameter: ``count`` values from ``lo`` to ``hi`` (numpy.linspace)."""

    name: str
    lo: float
    hi: float
    count: int

    @property
    def values(self) -> np.ndarray:
        return np.linspace(self.lo, self.hi, self.count)

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "lo": self.lo, "hi": self.hi, "count": self.count, "values": self.values.tolist()}


def parse_vary(text: str) -> Axis:
    """``"L0=100:4400:64"`` -> Axis (``--vary NAME=lo:hi:count``)."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep:
        raise InputError(f"--vary {text}: expected NAME=lo:hi:count (e.g. L0=100:4400:64)")
    if name not in PARAM_NAMES:
        raise InputError(f"--vary {text}: unknown parameter {name!r} (choose from {', '.join(PARAM_NAMES)})")
    fields = spec.split(":")
    if len(fields) != 3:
        raise InputError(f"--vary {text}: expected NAME=lo:hi:count (e.g. {name}=1:10:5)")
    try:
        lo, hi = float(fields[0]), float(fields[1])
    except ValueError:
        raise InputError(f"--vary {text}: lo and hi must be numbers") from None
    try:
        count = int(fields[2])
    except ValueError:
        raise InputError(f"--vary {text}: count {fields[2]!r} is not an integer") from None
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InputError(f"--vary {text}: lo and hi must be finite")
    if count < 1:
        raise InputError(f"--vary {text}: count must be >= 1")
    if lo > hi:
        raise InputError(f"--vary {text}: lo must be <= hi")
    if name == "D" and (lo < 0 or hi >= D_MAX):
        raise InputError(f"--vary {text}: D must stay in [0, {D_MAX}) (creep is unstable beyond)")
    if name == "Q" and lo < 0:
        raise InputError(f"--vary {text}: Q must be >= 0 (mm)")
    return Axis(name, lo, hi, count)


def parse_initials(text: str) -> tuple[str, ...]:
    """``"measured,flat,random"`` -> names (``--vary-initial``)."""
    return parse_name_list(text, INITIALS, "--vary-initial", "surface")


@dataclass(frozen=True)
class Member:
    """One run of a sweep: its index, initial surface name and parameters."""

    index: int
    initial: str
    params: dict[str, float]


@dataclass(frozen=True)
class SweepGrid:
    """The varied axes, the mode, the base parameter values and the initial surfaces."""

    axes: tuple[Axis, ...]
    one_at_a_time: bool
    base: dict[str, float]
    initials: tuple[str, ...]

    def __post_init__(self) -> None:
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise InputError(f"--vary: a parameter is varied twice ({', '.join(names)})")
        if self.one_at_a_time and not self.axes:
            raise InputError("--one-at-a-time: name the parameters to vary with --vary NAME=lo:hi:count")
        if not self.axes and len(self.initials) < 2:
            raise InputError("sweep: nothing varies; give --vary NAME=lo:hi:count or --vary-initial")

    def _points(self) -> list[dict[str, float]]:
        if self.one_at_a_time:
            return [self.base | {a.name: float(v)} for a in self.axes for v in a.values]
        combos = itertools.product(*(a.values for a in self.axes))
        return [self.base | {a.name: float(v) for a, v in zip(self.axes, combo)} for combo in combos]

    @property
    def points_per_initial(self) -> int:
        """Parameter sets run from each initial surface."""
        if self.one_at_a_time:
            return sum(a.count for a in self.axes)
        return int(np.prod([a.count for a in self.axes], dtype=np.int64))

    @property
    def size(self) -> int:
        """Members of the whole sweep."""
        return self.points_per_initial * len(self.initials)

    def members(self) -> list[Member]:
        points = self._points()
        return [Member(i * len(points) + j, initial, p)
                for i, initial in enumerate(self.initials) for j, p in enumerate(points)]

    def as_dict(self) -> dict[str, Any]:
        return {"mode": "one-at-a-time" if self.one_at_a_time else "grid", "axes": [a.as_dict() for a in self.axes],
                "base": self.base, "initials": list(self.initials), "members": self.size}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SweepGrid:
        axes = tuple(Axis(a["name"], float(a["lo"]), float(a["hi"]), int(a["count"])) for a in d["axes"])
        return cls(axes, d["mode"] == "one-at-a-time", {k: float(v) for k, v in d["base"].items()}, tuple(d["initials"]))
