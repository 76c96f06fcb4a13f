"""The cost over a grid of parameters: chunks of members, basins, confidence region.

A :class:`LandscapeAxes` holds the landscape's axes, the values of some fitted parameters
(the others fixed), whose points form a regular grid. Its members are split into chunks of ``chunk_size``; :func:`chunk_costs` turns
one chunk index into its costs with an :class:`~wbwarp.fit.evaluator.Evaluator`, and
depends on nothing else, so chunks can run in any order, in any process (a Dask task
per chunk needs only the problem, the grid, the chunk size and the index).
:func:`compute_landscape` runs every chunk here and keeps what it finished when
interrupted. A :class:`Landscape` then lists its distinct local minima (:meth:`basins`)
and the parameter ranges within a relative margin of the best cost
(:meth:`confidence_region`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import FieldError, InputError
from ..params import ModelParams
from .space import ParameterSpace

if TYPE_CHECKING:
    from .evaluator import Evaluator


@dataclass(frozen=True)
class LandscapeAxes:
    """The axes of a landscape: ``axes[d]`` holds the values of parameter ``names[d]``.

    Member ``k`` is the grid point ``np.unravel_index(k, shape)`` (the last axis
    fastest); the parameters not on the grid take ``fixed``.
    """

    names: tuple[str, ...]
    axes: tuple[np.ndarray, ...]
    fixed: dict[str, float]

    @classmethod
    def over(cls, space: ParameterSpace, counts: Sequence[int]) -> LandscapeAxes:
        """``counts[d]`` evenly spaced values over the bounds of each fitted parameter."""
        if len(counts) != space.dims:
            raise InputError(f"grid: {len(counts)} counts for {space.dims} fitted parameters ({', '.join(space.names)})")
        for n, c in zip(space.names, counts):
            if c < 1:
                raise InputError(f"grid: {n} needs at least 1 value, got {c}")
        axes = tuple(np.linspace(lo, hi, int(c)) for lo, hi, c in zip(space.lower, space.upper, counts))
        return cls(space.names, axes, dict(space.fixed))

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.size for a in self.axes)

    @property
    def members(self) -> int:
        return int(np.prod(self.shape))

    def positions(self, members: np.ndarray) -> np.ndarray:
        """Grid points (n, dims) of member indices (n,)."""
        idx = np.unravel_index(np.asarray(members, dtype=np.int64), self.shape)
        return np.stack([a[i] for a, i in zip(self.axes, idx)], axis=-1)

    def params(self, members: np.ndarray) -> ModelParams:
        """ModelParams of member indices (n,)."""
        pos = self.positions(members)
        values: dict[str, float | np.ndarray] = dict(self.fixed)
        for d, n in enumerate(self.names):
            values[n] = pos[:, d]
        return ModelParams.broadcast(pos.shape[0], **values)

    def chunk_count(self, chunk_size: int) -> int:
        if chunk_size < 1:
            raise FieldError("chunk", chunk_size, "must be >= 1")
        return -(-self.members // chunk_size)

    def chunk_members(self, chunk: int, chunk_size: int) -> np.ndarray:
        """Member indices of chunk ``chunk`` (0-based)."""
        if not 0 <= chunk < self.chunk_count(chunk_size):
            raise InputError(f"chunk {chunk}: out of range [0, {self.chunk_count(chunk_size) - 1}]")
        return np.arange(chunk * chunk_size, min((chunk + 1) * chunk_size, self.members))


def chunk_costs(evaluator: Evaluator, grid: LandscapeAxes, chunk: int, chunk_size: int, problem: int = 0) -> np.ndarray:
    """Costs of chunk ``chunk`` of ``grid`` against ``evaluator``'s problem ``problem``.

    A plain function of its arguments (no state beyond the evaluator's reused buffers):
    the unit of work a scheduler may distribute.
    """
    members = grid.chunk_members(chunk, chunk_size)
    costs = evaluator.costs(grid.params(members), problem)
    return np.where(np.isfinite(costs), costs, np.inf)


@dataclass(frozen=True)
class Basin:
    """A distinct local minimum of a landscape: grid index, parameters, cost, rank (1 = best)."""

    rank: int
    index: tuple[int, ...]
    position: dict[str, float]
    cost: float


@dataclass(frozen=True)
class Landscape:
    """Costs on a grid (``grid.shape``; NaN where not computed)."""

    grid: LandscapeAxes
    costs: np.ndarray
    interrupted: bool = False

    @property
    def evaluations(self) -> int:
        return int(np.count_nonzero(~np.isnan(self.costs)))

    def best(self) -> Basin:
        return self.basins(1)[0]

    def basins(self, count: int = 10, separation: int = 2) -> list[Basin]:
        """Up to ``count`` distinct local minima, lowest cost first.

        A grid point is a local minimum when no neighbour (3^dims box) is lower. Minima
        are taken in order of cost; each accepted one suppresses every point within
        ``separation`` grid steps of it (Chebyshev distance) and its whole plateau (the
        connected points of the same cost to 1e-9, e.g. the flat pure-creep region), so a noisy
        basin counts once.
        """
        from scipy import ndimage

        c = np.where(np.isnan(self.costs), np.inf, self.costs)
        if not np.isfinite(c).any():
            return []
        local = c <= ndimage.minimum_filter(c, size=3, mode="nearest")
        taken = np.zeros(c.shape, dtype=bool)
        out: list[Basin] = []
        for flat in np.argsort(c, axis=None, kind="stable"):
            idx = np.unravel_index(flat, c.shape)
            if taken[idx] or not local[idx] or not np.isfinite(c[idx]):
                continue
            box = tuple(slice(max(0, i - separation), i + separation + 1) for i in idx)
            taken[box] = True
            plateau, _ = ndimage.label(np.isclose(c, c[idx], rtol=1e-9, atol=0.0))
            taken |= plateau == plateau[idx]
            pos = self.grid.positions(np.array([flat]))[0]
            out.append(Basin(len(out) + 1, tuple(int(i) for i in idx),
                             {n: float(v) for n, v in zip(self.grid.names, pos)}, float(c[idx])))
            if len(out) == count:
                break
        return out

    def confidence_region(self, margin: float = 0.05) -> dict[str, object]:
        """The points whose cost is within ``margin`` (relative) of the best: per parameter
        the range (lo, hi) they span, how many points, and in how many connected pieces."""
        from scipy import ndimage

        c = np.where(np.isnan(self.costs), np.inf, self.costs)
        best = float(np.min(c))
        inside = c <= best * (1.0 + margin) if best >= 0 else c <= best * (1.0 - margin)
        pieces = int(ndimage.label(inside)[1])
        where = np.nonzero(inside)
        ranges = {n: (float(a[i].min()), float(a[i].max())) for n, a, i in zip(self.grid.names, self.grid.axes, where)}
        return {"margin": margin, "best_cost": best, "points": int(inside.sum()), "pieces": pieces, "ranges": ranges}


def compute_landscape(
    evaluator: Evaluator,
    grid: LandscapeAxes,
    chunk_size: int,
    problem: int = 0,
    on_chunk: Callable[[int, np.ndarray], None] | None = None,
    costs: np.ndarray | None = None,
) -> Landscape:
    """Every chunk of ``grid`` in order (skipping chunks already filled in ``costs``).

    ``on_chunk(chunk, members)`` is told each finished chunk. Ctrl-C stops after the
    last finished chunk: the landscape keeps it, NaN elsewhere, ``interrupted`` set.
    """
    flat = np.full(grid.members, np.nan) if costs is None else np.array(costs, dtype=np.float64).ravel()
    interrupted = False
    try:
        for k in range(grid.chunk_count(chunk_size)):
            members = grid.chunk_members(k, chunk_size)
            if not np.isnan(flat[members]).any():
                continue
            flat[members] = chunk_costs(evaluator, grid, k, chunk_size, problem)
            if on_chunk is not None:
                on_chunk(k, members)
    except KeyboardInterrupt:
        interrupted = True
    return Landscape(grid, flat.reshape(grid.shape), interrupted)
