"""What a sweep varies (its :class:`SweepPlan`): parameter axes (``vary``), the mode, and the initial surfaces.

A sweep is a list of members, each a full parameter set (L0, b, D, Q) and the name of
its initial surface. Members are ordered initial-major: every initial surface (in the
order of ``--vary-initial``) runs the whole parameter set, and chunks of a batch never
mix two initial surfaces. Within one initial:

- grid mode (default): the full Cartesian product of the axes, in the order the
  ``--vary`` options were given, the last axis varying fastest;
- one-at-a-time: each axis alone, in order, the other parameters at the base values.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..defaults import check_D
from ..errors import FieldError, InputError, excerpt, ref
from ..memory import check_host_memory
from ..params import PARAM_NAMES

UNITS = {"L0": "cells", "b": "cells/mm", "D": "", "Q": "mm", "c": "cells"}
"""Units of each parameter, for labels."""

INITIALS = ("measured", "flat", "random")
"""Initial surfaces ``--vary-initial`` can name."""

MEMBER_BYTES = 2048
"""Host memory a member of a sweep holds (its parameters, its row, its share of the tables), bytes."""


def label(name: str) -> str:
    """Axis label of a parameter: ``"L0 (cells)"``, ``"D"``."""
    return f"{name} ({UNITS[name]})" if UNITS.get(name) else name


@dataclass(frozen=True)
class Axis:
    """One varied parameter: ``count`` values from ``lo`` to ``hi`` (numpy.linspace); ``field``: the
    setting that gave it, named by its errors (``vary`` of a sweep, ``x``/``y`` of a landscape), and
    ``text``: the axis as it was written, shown by them (None: ``NAME=lo:hi:count`` of the values)."""

    name: str
    lo: float
    hi: float
    count: int
    field: str = dataclasses.field(default="vary", compare=False, repr=False)
    text: str | None = dataclasses.field(default=None, compare=False, repr=False)

    @property
    def values(self) -> np.ndarray:
        return np.linspace(self.lo, self.hi, self.count)

    @property
    def shown(self) -> str:
        """The axis as written, else as ``NAME=lo:hi:count``, for messages."""
        return self.text if self.text is not None else f"{excerpt(self.name)}={self.lo:g}:{self.hi:g}:{self.count}"

    def __post_init__(self) -> None:
        if self.name not in PARAM_NAMES:
            raise FieldError(self.field, self.shown, f"unknown parameter {excerpt(self.name, quote=True)} "
                             f"(choose from {', '.join(PARAM_NAMES)})")
        if not (np.isfinite(self.lo) and np.isfinite(self.hi)):
            raise FieldError(self.field, self.shown, "lo and hi must be finite")
        if self.count < 1:
            raise FieldError(self.field, self.shown, "count must be >= 1")
        if self.lo > self.hi:
            raise FieldError(self.field, self.shown, "lo must be <= hi")
        if self.name == "D":
            check_D(self.lo, self.hi, self.field, self.shown)
        if self.name == "Q" and self.lo < 0:
            raise FieldError(self.field, self.shown, "Q must be >= 0 (mm)")

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "lo": self.lo, "hi": self.hi, "count": self.count, "values": self.values.tolist()}


@dataclass(frozen=True)
class Member:
    """One run of a sweep: its index, initial surface name and parameters."""

    index: int
    initial: str
    params: dict[str, float]


@dataclass(frozen=True)
class SweepPlan:
    """A sweep's members, as a plan: the varied axes, the mode, the base parameter values and the initial
    surfaces."""

    axes: tuple[Axis, ...]
    one_at_a_time: bool
    base: dict[str, float]
    initials: tuple[str, ...]

    def __post_init__(self) -> None:
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise FieldError("vary", None, f"a parameter is varied twice ({', '.join(names)})")
        if self.one_at_a_time and not self.axes:
            raise FieldError("one_at_a_time", None, f"name the parameters to vary with {ref('vary')} NAME=lo:hi:count")
        if not self.axes and len(self.initials) < 2:
            raise InputError(f"sweep: nothing varies; give {ref('vary')} NAME=lo:hi:count or {ref('vary_initial')}")
        what = f"{ref('vary')} " + " ".join(f"{a.name}={a.lo:g}:{a.hi:g}:{a.count}" for a in self.axes)
        check_host_memory(self.size * MEMBER_BYTES, f"{what}: {self.size} members")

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
        return math.prod(a.count for a in self.axes)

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
    def from_dict(cls, d: dict[str, Any]) -> SweepPlan:
        axes = tuple(Axis(a["name"], float(a["lo"]), float(a["hi"]), int(a["count"])) for a in d["axes"])
        return cls(axes, d["mode"] == "one-at-a-time", {k: float(v) for k, v in d["base"].items()}, tuple(d["initials"]))
