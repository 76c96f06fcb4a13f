"""Fits that can be trusted more than one PSO run: several seeds, and the pure-creep check.

:func:`global_fits` does the same with ``wbwarp fit``'s global default (a landscape, then
swarms in its best basins) for spaces of at most two fitted names.

A PSO run with a small budget depends on its seed (the trustworthy-fits issue measured a
factor of two between seeds). :func:`fit_swarms` runs S lockstep swarms (one batch of
S x P members per iteration, :mod:`wbwarp.fit.lockstep`) once per seed, keeps each
swarm's best over the seeds, and then scores the pure-creep point (b = 0, exactly no
ripple growth for any L0; MODEL.md) when it lies inside the bounds: where a swarm's best
is worse than pure creep, the optimiser missed the trivial solution and the pure-creep
point is the answer. Every seed's best cost is kept, so the spread between seeds is
reported next to the result.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..fit.space import ParameterSpace
from ..fit.lockstep import first_particle_at, run_lockstep_pso

if TYPE_CHECKING:
    from ..fit.evaluator import Evaluator


@dataclass(frozen=True)
class RobustFit:
    """One swarm's answer: best position and cost, every seed's best cost, and where it came from.

    ``source`` is ``"seed <k>"`` (the seed whose PSO found the best) or ``"pure creep"``.
    """

    position: np.ndarray
    cost: float
    seed_costs: list[float]
    pure_creep_cost: float | None
    source: str
    evaluations: int
    interrupted: bool
    expected: dict[str, Any] | None = None
    """With a noisy replica ensemble: the answer's fresh expected cost (``ExpectedCost.as_dict``);
    ``cost`` is then its mean, and ``seed_costs`` every seed's fresh mean."""

    @property
    def seed_spread(self) -> float:
        """(worst - best) / best of the seeds' best costs (0 for one seed)."""
        finite = [c for c in self.seed_costs if np.isfinite(c)]
        if len(finite) < 2 or min(finite) <= 0:
            return 0.0
        return (max(finite) - min(finite)) / min(finite)


def pure_creep_position(space: ParameterSpace) -> np.ndarray | None:
    """The position with b = 0 (other parameters at the centre of their bounds), or None
    when b is not fitted or 0 lies outside its bounds."""
    if "b" not in space.names:
        return None
    j = space.names.index("b")
    if not space.lower[j] <= 0.0 <= space.upper[j]:
        return None
    position = 0.5 * (space.lower + space.upper)
    position[j] = 0.0
    return position


def fit_swarms(
    evaluate: Callable[[np.ndarray], np.ndarray],
    swarms: int,
    space: ParameterSpace,
    particles: int,
    iters: int,
    pso: dict[str, float],
    seeds: list[int],
    on_iteration: Callable[[int, list[float]], None] | None = None,
    starts: Sequence[np.ndarray | None] | None = None,
) -> list[RobustFit]:
    """Minimise ``swarms`` objectives over ``space``: one lockstep PSO per seed, then the pure-creep check.

    ``evaluate``: positions (swarms, particles, dims) -> costs (swarms, particles).
    ``starts``: per swarm a position (dims,) given to the first particle of every seed's
    swarm (e.g. a nested model's fit), the others drawn uniformly from the seed.
    ``on_iteration(i, best)`` counts iterations over all seeds (1 .. len(seeds) * iters).
    Ctrl-C stops after the last finished iteration; the results say ``interrupted``.
    """
    best_pos = np.full((swarms, space.dims), np.nan)
    best_cost = np.full(swarms, np.inf)
    seed_costs: list[list[float]] = [[] for _ in range(swarms)]
    source = ["none"] * swarms
    evaluations = 0
    interrupted = False
    for k, seed in enumerate(seeds):
        def counted(i: int, best: list[float], offset: int = k * iters) -> None:
            if on_iteration is not None:
                on_iteration(offset + i, best)

        init = None if starts is None else [
            None if start is None else first_particle_at(space, start, particles, np.random.default_rng([seed, s, 0x7374]))
            for s, start in enumerate(starts)]
        fits = run_lockstep_pso(evaluate, swarms, space, particles, iters, pso, seed, counted, init)
        for s, f in enumerate(fits):
            seed_costs[s].append(f.best_cost)
            evaluations += f.n_evaluations
            if f.best_cost < best_cost[s]:
                best_cost[s], best_pos[s], source[s] = f.best_cost, f.best_position, f"seed {seed}"
        if fits[0].interrupted:
            interrupted = True
            break
    creep = pure_creep_position(space)
    creep_costs: list[float | None] = [None] * swarms
    if creep is not None and not interrupted:
        costs = np.asarray(evaluate(np.broadcast_to(creep, (swarms, 1, space.dims)).copy()), dtype=np.float64)[:, 0]
        evaluations += swarms
        for s in range(swarms):
            creep_costs[s] = float(costs[s])
            if costs[s] < best_cost[s]:
                best_cost[s], best_pos[s], source[s] = float(costs[s]), creep.copy(), "pure creep"
    return [RobustFit(best_pos[s], float(best_cost[s]), seed_costs[s], creep_costs[s], source[s], evaluations // swarms,
                      interrupted) for s in range(swarms)]


def global_fits(evaluator: Evaluator, space: ParameterSpace, seeds: list[int], units: int,
                on_iteration: Callable[[int, list[float]], None] | None = None) -> list[RobustFit]:
    """One fit per problem of ``evaluator`` by the global default of ``wbwarp fit``
    (:func:`~wbwarp.fit.strategy.global_fit`, its settings on the evaluator's device), once
    per seed on the same landscape; each problem keeps its best seed. The pure-creep cost
    is scored as in :func:`fit_swarms` (b = 0 lies on the landscape's grid, so it never wins).
    With a noisy replica ensemble (the expected cost) every seed's answer and pure creep are
    re-scored on :data:`~wbwarp.fit.replicas.FRESH_REPLICAS` fresh replicas (a seed independent
    of the search's), and the lowest fresh mean is kept: the best of several noisy means is biased low.

    Progress is told in ``units`` steps per seed, as for a PSO of ``units`` iterations.
    """
    from ..fit.strategy import GlobalSettings, global_fit

    settings = GlobalSettings.for_device(evaluator.device, evaluator.replicas.count)
    budget = settings.evaluations(space)
    share = budget["landscape"] / (budget["landscape"] + budget["refine"])
    landscapes = None
    results: list[list[Any]] = []
    for k, seed in enumerate(seeds):
        first = share if landscapes is None else 0.0

        def tell(stage: str, done: int, total: int, k: int = k, first: float = first) -> None:
            part = first * done / total if stage == "landscape" else first + (1.0 - first) * done / total
            if on_iteration is not None:
                on_iteration(k * units + int(units * part), [])

        fits = global_fit(evaluator, space, settings, seed, tell, landscapes)
        landscapes = [f.landscape for f in fits]
        results.append(fits)
        if any(f.result.interrupted for f in fits):
            break
    interrupted = any(f.result.interrupted for r in results for f in r)
    creep = pure_creep_position(space)
    creep_costs: list[float | None] = [None] * len(evaluator.problems)
    if creep is not None and not interrupted:
        params = space.to_params(np.broadcast_to(creep, (len(evaluator.problems), space.dims)))
        costs = np.asarray(evaluator.costs(params, np.arange(len(evaluator.problems))), dtype=np.float64)
        creep_costs = [float(c) for c in costs]
    if not evaluator.replicas.plain and not interrupted:
        return _rescored(evaluator, space, seeds, results, creep)
    out = []
    for p in range(len(evaluator.problems)):
        runs = [r[p] for r in results]
        best = min(range(len(runs)), key=lambda i: runs[i].result.best_cost)
        fit = runs[best].result
        position = np.array(fit.best_position, dtype=np.float64)  # NaN where an interrupt came before any point
        evaluations = sum(r.stage_evaluations["refine"] for r in runs) + runs[0].stage_evaluations["landscape"]
        cost, source = fit.best_cost, f"global, seed {seeds[best]}"
        if creep_costs[p] is not None and creep_costs[p] < cost:
            position, cost, source = creep.copy(), creep_costs[p], "pure creep"
        out.append(RobustFit(position, cost, [r.result.best_cost for r in runs], creep_costs[p], source,
                             evaluations + (creep_costs[p] is not None), interrupted))
    return out


def _rescored(evaluator: Evaluator, space: ParameterSpace, seeds: list[int], results: list[list[Any]],
              creep: np.ndarray | None) -> list[RobustFit]:
    """Per problem: every seed's answer (and pure creep) on one fresh ensemble; the lowest fresh mean wins."""
    from ..fit.replicas import FRESH_REPLICAS, ExpectedCost, fresh_seed

    fresh = evaluator.replicas.fresh(FRESH_REPLICAS, fresh_seed(seeds[0]))
    out = []
    for p in range(len(evaluator.problems)):
        runs = [r[p] for r in results]
        points = [np.array([f.result.best[n] for n in space.names]) for f in runs]
        labels = [f"global, seed {s}" for s in seeds[: len(runs)]]
        if creep is not None:
            points.append(creep.copy())
            labels.append("pure creep")
        costs = evaluator.replica_costs(space.to_params(np.stack(points)), p, fresh)
        expected = [ExpectedCost.of(c, fresh) for c in costs]
        k = min(range(len(points)), key=lambda i: expected[i].mean)
        evaluations = sum(r.stage_evaluations["refine"] for r in runs) + runs[0].stage_evaluations["landscape"]
        out.append(RobustFit(points[k], expected[k].mean, [e.mean for e in expected[: len(runs)]],
                             expected[-1].mean if creep is not None else None, labels[k],
                             evaluations * evaluator.replicas.count + len(points) * fresh.count, False,
                             expected[k].as_dict()))
    return out
