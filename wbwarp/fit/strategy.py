"""The default fit: a coarse landscape over the whole bounds, then PSO in its best basins.

``global`` (the default of ``wbwarp fit`` and ``wbwarp speeds``), per problem:

1. **landscape**: the cost on a regular grid over the bounds (:class:`GlobalSettings`
   ``coarse`` counts per fitted parameter; by default one point per
   :data:`COARSE_STEP` of each parameter on the CPU, and per :data:`FINE_STEP` (one cell
   of L0) on CUDA, :meth:`GlobalSettings.for_device`). Deterministic: no seed.
2. **basins**: its ``basins`` lowest distinct local minima
   (:meth:`~wbwarp.fit.landscape.Landscape.basins`).
3. **refine**: one PSO swarm per basin, bounded to a box of ``box`` grid steps either
   side of the basin (clipped to the bounds), its first particle on the basin's grid
   point and the others drawn uniformly in the box from the seed; all swarms (of all
   problems) advance in lockstep, one batch per iteration.

The answer is the best point of both stages; with its first particle on the grid
point, refinement can only improve on the landscape. The stages' evaluation counts are
kept for the record. Several problems share one evaluator: each gets its own landscape,
basins and swarms, and its result equals fitting it alone.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..defaults import LANDSCAPE_MEMBERS, PSO, batch_members, check_coefficients
from ..errors import FieldError, InputError
from .landscape import Basin, Landscape, LandscapeAxes, compute_landscape
from .space import ParameterSpace

if TYPE_CHECKING:
    from .evaluator import Evaluator
    from .pso_results import FitResult

COARSE_STEP = {"L0": 50.0, "b": 5.0, "D": 0.15, "Q": 0.1, "c": 500.0}
"""Default spacing of the coarse landscape per parameter (cells, cells/mm, -, mm, cells)."""

FINE_STEP = {"L0": 1.0, "b": 1.0, "D": 0.01, "Q": 0.01, "c": 10.0}
"""Spacing of the fine (GPU) landscape per parameter: one cell of L0, 1 cell/mm of b."""

REPLICA_STEP = {
    "replica-coarse": {"L0": 100.0, "b": 10.0, "D": 0.3, "Q": 0.2, "c": 1000.0},
    "replica-fine": {"L0": 20.0, "b": 2.0, "D": 0.05, "Q": 0.05, "c": 100.0},
}
"""Spacing of the expected-cost landscape (K replicas a point) on the CPU (``replica-coarse``)
and on CUDA (``replica-fine``). The expected cost is smooth: its wells are tens of cells of
L0 wide (MODEL.md measured the eight lab speeds on a 20-cell x 2 cell/mm grid), so it needs
no one-cell grid, and each point costs K runs."""

REPLICA_REFINE = {"replica-coarse": (8, 8), "replica-fine": (12, 20)}
"""(particles, iterations) of each basin's swarm on the expected cost, CPU and CUDA."""

FINE_BUDGET = 1_000_000
"""Most points of a fine landscape; with more fitted parameters every step grows alike."""

CHUNK = 256
"""Members per batched simulation of the coarse (CPU) landscape stage."""


@dataclass(frozen=True)
class GlobalSettings:
    """Budget of the global strategy (see the module docstring).

    ``coarse``: grid counts per fitted parameter (``None``: by the steps of
    ``resolution``, ``coarse`` :data:`COARSE_STEP` or ``fine`` :data:`FINE_STEP`);
    ``basins``: swarms refined per problem; ``separation``: grid steps between two
    distinct basins; ``box``: half-width of a swarm's bounds in grid steps;
    ``particles`` x ``iters``: each swarm's PSO; ``pso``: its c1, c2, w; ``chunk``: grid points per
    landscape batch (``None``: as ``wbwarp landscape`` batches, :func:`~wbwarp.defaults.batch_members`
    with at most :data:`~wbwarp.defaults.LANDSCAPE_MEMBERS` members, the default on CUDA; with K
    replicas a point is K members, so the default holds K times fewer points);
    ``resolution``: ``coarse``, ``fine``, or the expected cost's ``replica-coarse`` / ``replica-fine``
    (:data:`REPLICA_STEP`).
    """

    coarse: tuple[int, ...] | None = None
    basins: int = 4
    separation: int = 2
    box: float = 2.0
    particles: int = 12
    iters: int = 40
    pso: dict[str, float] = field(default_factory=lambda: dict(PSO.coefficients))
    chunk: int | None = CHUNK
    resolution: str = "coarse"

    @classmethod
    def for_device(cls, device: str, replicas: int = 1, **overrides: object) -> GlobalSettings:
        """The default on ``device`` (``auto`` resolved): the fine landscape on CUDA, else coarse;
        for an expected cost over ``replicas`` > 1 replicas, the replica resolution and swarms
        of :data:`REPLICA_STEP` and :data:`REPLICA_REFINE`. ``overrides`` that are ``None`` keep the default."""
        from ..device import resolve_device

        cuda = resolve_device(device).startswith("cuda")
        given = {k: v for k, v in overrides.items() if v is not None}
        if replicas > 1:
            resolution = "replica-fine" if cuda else "replica-coarse"
            particles, iters = REPLICA_REFINE[resolution]
            base: dict[str, object] = {"resolution": resolution, "particles": particles, "iters": iters,
                                       "chunk": None if cuda else max(1, CHUNK // replicas)}
        else:
            base = {"resolution": "fine", "chunk": None} if cuda else {}
        return cls(**{**base, **given})

    def counts(self, space: ParameterSpace) -> tuple[int, ...]:
        if self.coarse is not None:
            return tuple(self.coarse)
        step = REPLICA_STEP.get(self.resolution) or (FINE_STEP if self.resolution == "fine" else COARSE_STEP)
        spans = [hi - lo for lo, hi in zip(space.lower, space.upper)]
        counts = [int(math.ceil(w / step[n])) + 1 for n, w in zip(space.names, spans)]
        if self.resolution == "fine" and math.prod(counts) > FINE_BUDGET:  # coarsen every axis alike
            grow = (math.prod(counts) / FINE_BUDGET) ** (1.0 / len(counts))
            while True:
                counts = [max(2, int(math.ceil(w / (step[n] * grow))) + 1) for n, w in zip(space.names, spans)]
                if math.prod(counts) <= FINE_BUDGET:
                    break
                grow *= 1.01
        return tuple(counts)

    def evaluations(self, space: ParameterSpace) -> dict[str, int]:
        """Evaluations per problem of each stage."""
        return {"landscape": int(np.prod(self.counts(space))), "refine": self.basins * self.particles * self.iters}

    def check(self) -> None:
        """Refuse a bad budget; the errors name fields as ``settings.NAME`` (:attr:`FitSetup.settings
        <wbwarp.studies.fitting.FitSetup>`)."""
        for name in ("basins", "particles", "iters", "chunk"):
            if getattr(self, name) is not None and getattr(self, name) < 1:
                raise FieldError(f"settings.{name}", getattr(self, name), "must be >= 1")
        if self.box <= 0:
            raise FieldError("settings.box", self.box, "must be > 0 (grid steps)")
        if self.resolution not in ("coarse", "fine", *REPLICA_STEP):
            raise FieldError("settings.resolution", repr(self.resolution),
                             f"must be coarse, fine, {' or '.join(REPLICA_STEP)}")
        if self.coarse is not None and min(self.coarse) < 2:
            raise FieldError("settings.coarse", "x".join(map(str, self.coarse)), "every axis needs at least 2 values")
        check_coefficients(self.pso, "settings.pso")


@dataclass
class GlobalFit:
    """One problem's global fit: the overall best as a :class:`FitResult`, and its stages."""

    result: FitResult
    landscape: Landscape
    basins: list[Basin]
    refinements: list[FitResult]
    stage_evaluations: dict[str, int]
    stage_wall_s: dict[str, float]

    @property
    def best_basin(self) -> int | None:
        """Rank of the basin whose swarm (or grid point) gave the best point."""
        for basin, fit in zip(self.basins, self.refinements):
            if fit.best_cost <= self.result.best_cost:
                return basin.rank
        return None


def _box(space: ParameterSpace, grid: LandscapeAxes, basin: Basin, half_steps: float) -> ParameterSpace:
    """``space`` narrowed to ``half_steps`` grid steps either side of the basin."""
    lower, upper = space.lower.copy(), space.upper.copy()
    for d, (axis, i) in enumerate(zip(grid.axes, basin.index)):
        step = (axis[-1] - axis[0]) / max(axis.size - 1, 1)
        centre = axis[i]
        lower[d] = max(space.lower[d], centre - half_steps * step)
        upper[d] = min(space.upper[d], centre + half_steps * step)
        if upper[d] <= lower[d]:
            upper[d] = lower[d] + 1e-9 * max(1.0, abs(lower[d]))
    return ParameterSpace(space.names, lower, upper, dict(space.fixed))


def global_fit(
    evaluator: Evaluator,
    space: ParameterSpace,
    settings: GlobalSettings = GlobalSettings(),
    seed: int = 0,
    on_progress: Callable[[str, int, int], None] | None = None,
    landscapes: Sequence[Landscape] | None = None,
) -> list[GlobalFit]:
    """The global fit of every problem of ``evaluator`` over ``space``; one per problem.

    ``on_progress(stage, done, total)`` is told each finished landscape chunk and
    refinement iteration. ``landscapes``: stage 1 already computed (one per problem,
    e.g. by ``wbwarp landscape`` or for a second seed), reused as they are.
    Ctrl-C stops the current stage; the results keep the best found and are marked
    ``interrupted``.
    """
    from .lockstep import first_particle_at, run_lockstep_pso
    from .pso import SwarmObjective

    settings.check()
    problems = len(evaluator.problems)
    grid = LandscapeAxes.over(space, settings.counts(space))
    t0 = time.perf_counter()
    done: list[Landscape] = []
    k = evaluator.replicas.count
    sizes = [settings.chunk or max(1, batch_members(problem.initial.size, LANDSCAPE_MEMBERS) // k)
             for problem in evaluator.problems]
    for p in range(problems):
        chunks = grid.chunk_count(sizes[p])
        if landscapes is not None:
            if landscapes[p].grid.shape != grid.shape:
                raise InputError(f"landscape of problem {p}: grid {landscapes[p].grid.shape} differs from {grid.shape}")
            done.append(landscapes[p])
            continue

        def tick(chunk: int, _members: np.ndarray, p: int = p, chunks: int = chunks) -> None:
            if on_progress is not None:
                on_progress("landscape", p * chunks + chunk + 1, problems * chunks)

        done.append(compute_landscape(evaluator, grid, sizes[p], p, tick))
        if done[-1].interrupted:
            break
    landscape_wall = time.perf_counter() - t0
    interrupted = any(ls.interrupted for ls in done)
    basins = [ls.basins(settings.basins, settings.separation) for ls in done]
    refinements: list[list[FitResult]] = [[] for _ in done]
    t1 = time.perf_counter()
    if not interrupted and all(basins):
        swarm_problem, boxes, seeds, starts = [], [], [], []
        for p, found in enumerate(basins):
            for k, basin in enumerate(found):
                box = _box(space, grid, basin, settings.box)
                swarm_problem.append(p)
                boxes.append(box)
                seeds.append(int(np.random.SeedSequence([seed, k]).generate_state(1)[0]))
                starts.append(first_particle_at(box, np.array([basin.position[n] for n in space.names]),
                                                settings.particles, np.random.default_rng([seed, k])))
        objective = SwarmObjective(evaluator, space, tuple(swarm_problem))
        fits = run_lockstep_pso(objective, len(boxes), boxes, settings.particles, settings.iters, settings.pso, seeds,
                                None if on_progress is None else lambda i, _b: on_progress("refine", i, settings.iters),
                                starts)
        for p, fit in zip(swarm_problem, fits):
            refinements[p].append(fit)
        interrupted = any(f.interrupted for f in fits)
    refine_wall = time.perf_counter() - t1
    return [_combine(space, ls, found, fits, landscape_wall / max(len(done), 1), refine_wall / max(len(done), 1),
                     interrupted) for ls, found, fits in zip(done, basins, refinements)]


def _combine(space: ParameterSpace, landscape: Landscape, basins: list[Basin], fits: list[FitResult],
             landscape_s: float, refine_s: float, interrupted: bool) -> GlobalFit:
    """The best of the landscape and every swarm, with a history: landscape best, then per iteration."""
    from .pso_results import FitResult

    finite = np.isfinite(landscape.costs)
    best_cost = float(np.min(landscape.costs[finite])) if finite.any() else float("inf")
    best_pos = (landscape.grid.positions(np.array([int(np.nanargmin(np.where(finite, landscape.costs, np.nan)))]))[0]
                if finite.any() else np.full(space.dims, np.nan))
    history = [best_cost]
    for i in range(max((len(f.cost_history) for f in fits), default=0)):
        history.append(min([history[0], *(f.cost_history[min(i, len(f.cost_history) - 1)] for f in fits)]))
    for f in fits:
        if f.best_cost < best_cost:
            best_cost, best_pos = f.best_cost, f.best_position
    refine_evals = sum(f.n_evaluations for f in fits)
    last_pos = np.concatenate([f.last_positions for f in fits]) if fits else np.empty((0, space.dims))
    last_cost = np.concatenate([f.last_costs for f in fits]) if fits else np.empty(0)
    result = FitResult(space, np.asarray(best_pos, dtype=np.float64), float(best_cost), history,
                       landscape.evaluations + refine_evals, landscape_s + refine_s, interrupted, last_pos, last_cost)
    return GlobalFit(result, landscape, basins, fits, {"landscape": landscape.evaluations, "refine": refine_evals},
                     {"landscape": landscape_s, "refine": refine_s})
