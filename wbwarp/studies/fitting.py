"""The fit driver: a :class:`FitSetup` of values in, a :class:`FitOutcome` out (no argparse).

The protocol (issue 18, MODEL.md's last section), for ``method="global"`` (the default):

1. **first pass**: the landscape of the plain (one-run) cost over the bounds;
2. **regime probe** (``regime="auto"``): K = :data:`~wbwarp.fit.replicas.PROBE_REPLICAS`
   replicas at the first pass's best point. Regular (sd / mean < 1e-3): the fit goes on with
   one run per point, refining the first pass's basins. Chaotic: the search is redone on the
   expected cost over the problem's K replicas (common random numbers from the seed):
   landscape, basins, one swarm per basin;
3. **fresh re-scoring**: the best point of every basin (its grid point and its swarm's best)
   on N fresh replicas from an independent seed; the answer is the lowest fresh expected
   cost. Then the answer moved by a quarter and half a landscape step along each parameter
   (:data:`REGION_OFFSETS`) is scored on the same fresh replicas, and its **region** holds
   every candidate within two combined standard errors of the best of all.

``method="pso"`` runs one swarm over the bounds instead (the first pass is the swarm's
initial positions, one run each), then re-scores its best and the distinct final positions.
A problem whose ensemble has one replica (``replicas=1``) is fitted on the plain cost, with
no probe. The search's own best cost stays in the outcome as ``search_cost`` (one draw of a
noisy function, or a mean of K: biased low either way); the single unperturbed run at the
answer is reported too, labelled as one draw.

Example (a small synthetic track, two fitted parameters)::

    >>> import numpy as np
    >>> from wbwarp.fit.problem import Problem
    >>> from wbwarp.fit.replicas import Replicas
    >>> from wbwarp.fit.space import ParameterSpace
    >>> from wbwarp.fit.strategy import GlobalSettings
    >>> from wbwarp.studies.fitting import FitSetup, run_fit
    >>> h0 = np.random.default_rng(0).normal(0.0, 1.0, (1, 128))
    >>> problem = Problem.synthetic(h0, {"L0": 20.0, "b": 4.0}, [30], device="cpu").with_replicas(Replicas(4))
    >>> space = ParameterSpace.build(("L0", "b"), {"L0": (5.0, 40.0), "b": (1.0, 8.0)},
    ...                              {"D": 1.2, "Q": 0.2, "c": 0.0}, 128)
    >>> setup = FitSetup(problem, space, settings=GlobalSettings(coarse=(8, 4), basins=1, particles=4, iters=2),
    ...                  device="cpu", neighbours=False)
    >>> outcome = run_fit(setup)
    >>> outcome.regime.name in ("regular", "chaotic"), sorted(outcome.best)
    (True, ['D', 'L0', 'Q', 'b', 'c'])
    >>> e = outcome.expected
    >>> e.q10 <= e.q90 and abs(e.se - e.sd / e.replicas ** 0.5) < 1e-12
    True
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import interrupts
from ..defaults import LANDSCAPE_BYTES, PSO, SYNTHETIC, check_count, resolve_cut_row
from ..errors import FieldError, ref
from ..fit.evaluator import Evaluator
from ..fit.expected import (
    Candidate,
    Regime,
    best_candidate,
    distinct,
    forced_regime,
    probe_regime,
    region,
    rescore,
)
from ..fit.replicas import (
    FRESH_REPLICAS,
    PROBE_REPLICAS,
    ExpectedCost,
    Replicas,
    fresh_seed,
)
from ..fit.strategy import GlobalSettings
from .search import Search, check_protocol

if TYPE_CHECKING:
    from ..fit.problem import Problem
    from ..fit.pso_results import FitResult
    from ..fit.space import ParameterSpace
    from ..fit.strategy import GlobalFit
    from ..records import FitRecord
    from .inputs import RunInputs

CANDIDATES_PER_PSO = 4
"""Distinct final positions of a plain PSO (besides its best) re-scored on fresh replicas."""

REGION_OFFSETS = (-0.5, -0.25, 0.25, 0.5)
"""Moves of the fresh answer along each fitted parameter, in landscape steps, re-scored too: they map how
far its region reaches (the points tied with it)."""

Progress = Callable[[str, int, int], None]
"""``on_progress(stage, done, total)`` in evaluations (runs) of that stage."""


@dataclass(frozen=True)
class FitSubject:
    """What a fit is about: ``problem``, what is fitted, with its search ensemble (``problem.replicas`` K,
    noise, and the seed of its noise); ``space``: fitted names, bounds (cells, cells/mm, -, mm, cells) and
    fixed values."""

    problem: Problem
    space: ParameterSpace


@dataclass(frozen=True)
class FitSetup(Search, FitSubject):
    """Everything a fit needs, as values, its fields in this order (the last base's come first):
    ``problem`` and ``space`` (:class:`FitSubject`); the search's (:class:`~wbwarp.studies.search.Search`:
    ``method``, ``settings``, whose ``None`` is :meth:`GlobalSettings.for_device` for the device and K,
    ``particles``, ``iters``, ``pso``, ``seed``); then ``device``; ``regime``: ``auto`` (probe),
    ``chaotic`` or ``regular``; ``fresh_replicas``: N of the fresh re-scoring; ``probe_replicas``:
    K of the probe; ``known``: the true parameters of a synthetic problem; ``neighbours``: also
    score 32 neighbours within 1e-3 cell of the answer (:func:`~wbwarp.fit.roughness.neighbourhood`).
    """

    device: str = "auto"
    regime: str = "auto"
    fresh_replicas: int = FRESH_REPLICAS
    probe_replicas: int = PROBE_REPLICAS
    known: dict[str, float] | None = None
    neighbours: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        check_protocol(self.regime, self.fresh_replicas)
        check_count("probe_replicas", self.probe_replicas)
        if self.probe_replicas < 2:
            raise FieldError("probe_replicas", self.probe_replicas, "must be >= 2 (a spread needs two runs)")

    @property
    def search_replicas(self) -> Replicas:
        """The search's ensemble (the problem's)."""
        return self.problem.ensemble

    def search_settings(self, chaotic: bool) -> GlobalSettings:
        """The global strategy's settings (``settings`` when given). Chaotic: the expected cost's
        grid and swarms for K replicas (:meth:`GlobalSettings.for_device`). Regular: the same
        grid (the first pass's) with the plain cost's swarms and chunks; with K = 1 the plain default."""
        if self.settings is not None:
            return self.settings
        noisy = GlobalSettings.for_device(self.device, self.problem.replicas)
        if chaotic:
            return noisy
        plain = GlobalSettings.for_device(self.device)
        if self.problem.replicas == 1:
            return plain
        return replace(noisy, particles=plain.particles, iters=plain.iters, chunk=plain.chunk)

    def fresh(self) -> Replicas:
        """The fresh ensemble: N replicas, the search's noise, an independent seed."""
        return self.search_replicas.fresh(self.fresh_replicas, fresh_seed(self.seed))

    def probe(self) -> Replicas:
        """The probe's ensemble: its own seed, the search's noise (at least 1e-3 mm when the search is plain)."""
        noise = self.search_replicas.noise_mm if self.search_replicas.noise_mm > 0 else 1e-3
        return Replicas(self.probe_replicas, noise, fresh_seed(self.seed + 1))

    def budget(self) -> dict[str, int]:
        """Evaluations (runs) of each stage at most, for a progress bar."""
        k = self.search_replicas.count
        if self.method == "global":
            regular = self.search_settings(False).evaluations(self.space)
            chaotic = self.search_settings(True).evaluations(self.space)
            candidates = 1 + 2 * self.search_settings(True).basins + len(REGION_OFFSETS) * self.space.dims
            out = {"first pass": regular["landscape"], "probe": self.probe_replicas if k > 1 and self.regime == "auto" else 0,
                   "landscape": chaotic["landscape"] * k if k > 1 else 0,
                   "refine": max(chaotic["refine"] * k, regular["refine"])}
        else:
            candidates = 1 + CANDIDATES_PER_PSO + len(REGION_OFFSETS) * self.space.dims
            out = {"first pass": self.particles, "probe": self.probe_replicas if k > 1 else 0,
                   "refine": self.particles * self.iters * k}
        out["fresh"] = candidates * (self.fresh_replicas if k > 1 else self.probe_replicas)
        return out



def strategy_settings(device: str, dims: int, replicas: int | None = None, coarse: tuple[int, ...] | None = None,
                      **budget: object) -> GlobalSettings:
    """The global strategy's settings on ``device`` for ``dims`` fitted parameters and K ``replicas``
    (None: :data:`~wbwarp.fit.replicas.SEARCH_REPLICAS`; :meth:`GlobalSettings.for_device`), with the
    ``coarse`` landscape points per parameter and the ``budget`` (``basins``, ``box``, ``particles``,
    ``iters``, ``pso``) where given."""
    from ..fit.replicas import SEARCH_REPLICAS
    from ..memory import check_host_memory

    replicas = SEARCH_REPLICAS if replicas is None else replicas

    if coarse is not None:
        if len(coarse) != dims:
            raise FieldError("coarse", "x".join(map(str, coarse)), f"give one count per fitted parameter ({dims})")
        check_host_memory(math.prod(coarse) * LANDSCAPE_BYTES, f"{ref('coarse')} {'x'.join(map(str, coarse))}")
    settings = GlobalSettings.for_device(device, replicas, coarse=coarse, **budget)
    settings.check()
    return settings


def fit_setup(inputs: RunInputs, fit: tuple[str, ...] = ("L0", "b"), bounds: dict[str, tuple[float, float]] | None = None,
              method: str | None = None, budget: dict[str, Any] | None = None, particles: int = PSO.particles,
              iters: int = PSO.iters, pso: dict[str, float] | None = None, regime: str = "auto",
              fresh_replicas: int = FRESH_REPLICAS) -> FitSetup:
    """The fit of ``fit`` within ``bounds`` over the problem of ``inputs``: its measured targets, or
    without ``initial`` and ``targets`` the synthetic self-check (a 'measurement' simulated from known
    parameters plus seeded noise: :data:`~wbwarp.defaults.SYNTHETIC`). ``method`` None: ``pso`` for
    the self-check and for three or more parameters, else ``global``; ``budget``: the global strategy's
    (the keywords of :func:`strategy_settings`: ``coarse``, ``basins``, ``box``, ``particles``, ``iters``,
    ``pso``), checked only where the method is global (None: chosen per regime by the driver).
    ``inputs.replicas`` None: K = :data:`~wbwarp.fit.replicas.SEARCH_REPLICAS`."""
    from ..fit.problem import Problem

    inputs = inputs.searched()
    inputs.checked_seed(pso=True)
    members = max(particles, 1) * inputs.replicas  # a swarm's batch: K surfaces per particle
    known = None
    if inputs.synthetic:
        case = inputs.synthetic_case(members)
        known = case.known
        problem = Problem.synthetic(case.initial, known, [case.start_lap + case.steps], start_lap=case.start_lap,
                                    noise_mm=SYNTHETIC.noise_mm, seed=inputs.seed, dx_mm=case.grid.dx_mm,
                                    objective=inputs.objective, band=inputs.band, options=inputs.options(),
                                    cut_row=resolve_cut_row(inputs.cut_row, case.grid.ny), device=inputs.device)
        problem = replace(problem, initial_source=case.initial_source,
                          start_lap_source=case.start_lap_source).with_replicas(inputs.replica_ensemble())
    else:
        problem = inputs.problem(members)
    space = inputs.problem_space(fit, bounds or {}, problem, known)
    method = method or ("pso" if known is not None or space.dims > 2 else "global")
    settings = strategy_settings(inputs.device, space.dims, problem.replicas, **budget) \
        if method == "global" and budget else None
    return FitSetup(problem, space, method, settings, particles, iters,
                    dict(PSO.coefficients) if pso is None else pso,
                    inputs.seed, inputs.device, regime, fresh_replicas, known=known)


@dataclass
class FitOutcome:
    """What a fit found.

    ``search``: the search's result (its ``best_cost`` is the search's own value);
    ``found``: the global strategy's stages (``None`` for PSO); ``regime``; ``candidates``:
    the fresh-scored points; ``chosen``: the one of lowest fresh expected cost (``None``
    when interrupted before the re-scoring); ``region``: the candidates tied with it;
    ``single_run_cost``: one unperturbed run at the answer (one draw); ``clamp`` and
    ``neighbourhood``: see :mod:`wbwarp.fit.clamp` and :mod:`wbwarp.fit.roughness`.
    """

    setup: FitSetup
    search: FitResult
    found: GlobalFit | None
    regime: Regime
    evaluator: Evaluator
    candidates: list[Candidate] = field(default_factory=list)
    chosen: Candidate | None = None
    region: dict[str, Any] | None = None
    single_run_cost: float | None = None
    clamp: dict[str, Any] | None = None
    neighbourhood: dict[str, Any] | None = None
    self_check: dict[str, Any] | None = None
    stage_wall_s: dict[str, float] = field(default_factory=dict)
    stage_evaluations: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    interrupted: bool = False

    @property
    def fitted(self) -> bool:
        """Whether the search found a finite cost."""
        return bool(np.isfinite(self.search.best_cost))

    @property
    def best(self) -> dict[str, float]:
        """The answer's parameters: the chosen candidate's, else the search's best."""
        return dict(self.chosen.position) if self.chosen is not None else self.search.best

    @property
    def expected(self) -> ExpectedCost | None:
        return None if self.chosen is None else self.chosen.expected

    @property
    def evaluations(self) -> int:
        return int(sum(self.stage_evaluations.values()))

    def stages(self) -> list[dict[str, Any]]:
        """What ran, stage by stage: runs (evaluations) and wall seconds (the record's ``stages``)."""
        walls, evals = self.stage_wall_s, self.stage_evaluations
        out = [{"stage": s, "evaluations": evals.get(s, 0), "wall_s": walls.get(s, 0.0)}
               for s in ("first pass", "probe") if s in evals]
        found = self.found
        if found is None:
            out.append({"stage": "pso", "evaluations": evals.get("refine", 0), "wall_s": walls.get("refine", 0.0)})
        else:
            out += [
                {"stage": "landscape", "evaluations": evals.get("landscape", 0), "wall_s": walls.get("landscape", 0.0),
                 "replicas": self.evaluator.replicas.count, "best_cost": float(np.nanmin(found.landscape.costs)),
                 "basins": [{"rank": b.rank, **b.position, "cost": b.cost} for b in found.basins]},
                {"stage": "refine", "evaluations": evals.get("refine", 0), "wall_s": walls.get("refine", 0.0),
                 "swarms": [{"basin": b.rank, "best_cost": f.best_cost, "best": f.best, "bounds": f.space.bounds}
                     for b, f in zip(found.basins, found.refinements)],
                 "best_basin": found.best_basin}]
        if "fresh" in evals:
            out.append({"stage": "fresh", "evaluations": evals["fresh"], "wall_s": walls["fresh"],
                        "candidates": len(self.candidates)})
        return out

    def summary_lines(self, folder: object, rrd: object = None) -> list[str]:
        """What the end of the fit says: the first line its state, runs, time, best point and where the
        results (``folder``) and recording (``rrd``) are; then the expected cost, region, regime,
        self-check, clamp and neighbourhood, where known."""
        from ..fit.expected import describe_region
        from ..fit.roughness import describe

        setup, names = self.setup, self.setup.space.names
        state = "interrupted" if self.interrupted else "done"
        best = ", ".join(f"{n}={self.best[n]:.6g}" for n in names) if self.fitted else "none"
        lines = [f"wbwarp fit {state} ({setup.method}, regime {self.regime.name}): {self.evaluations} runs in "
                 f"{self.wall_s:.1f} s; best {best}; results in {folder}/" + (f", recording in {rrd}" if rrd else "")]
        if self.expected is not None:
            lines.append(f"{self.expected.describe()}; one unperturbed run there scores {self.single_run_cost:.6g} "
                         f"(one draw); search cost {self.chosen.search_cost:.6g}")
            lines.append(f"region: {describe_region(self.region)}")
        lines.append(f"regime: {self.regime.reason}")
        if self.self_check is not None:
            errors = self.self_check["relative_errors"]
            lines.append("synthetic self-check: " + ", ".join(
                f"{n} known {setup.known[n]:g} recovered {self.best[n]:.4g} ({100 * errors[n]:.1f} % off)"
                for n in names) + f": {'PASS' if self.self_check['passed'] else 'FAIL'} "
                f"(tolerance {SYNTHETIC.tolerance_text(names)})")
        if self.clamp is not None and "L0" in names:
            lines.append(f"L0 {self.best['L0']:.6g}: {self.clamp['L0_mod_nx_note']}")
        if self.neighbourhood is not None:
            lines.append(f"around the best point: {describe(self.neighbourhood)}")
        return lines

    def record(self, *, band: str | None = None, invocation: dict[str, Any] | None = None, rrd: str | None = None,
               initial_file: str | None = None, synthetic: bool = False,
               versions: dict[str, str] | None = None) -> FitRecord:
        """The outcome as ``fit.json``'s :class:`~wbwarp.records.FitRecord`; the arguments are what
        only the caller knows (the band as given, the command line, the recording, the initial file)."""
        from ..device import device_description
        from ..records import FitRecord

        setup, result, ev = self.setup, self.search, self.evaluator
        problem, space = setup.problem, setup.space
        best = self.best if self.fitted else None
        chosen = self.chosen
        settings = setup.search_settings(self.regime.chaotic) if setup.method == "global" else None
        return FitRecord(
            interrupted=self.interrupted, synthetic=synthetic, known=setup.known, self_check=self.self_check,
            best=best, best_cost=(chosen.search_cost if chosen is not None else result.best_cost) if best else None,
            L0_mod_nx=float(np.mod(best["L0"], problem.grid.nx)) if best else None,
            cost_history=result.cost_history, iterations_done=len(result.cost_history), n_evaluations=self.evaluations,
            wall_s=self.wall_s, evaluations_per_s=self.evaluations / self.wall_s if self.wall_s > 0 else None,
            timings_s={"simulate": ev.timings.simulate_s, "transfer": ev.timings.transfer_s,
                       "objective": ev.timings.objective_s, **{f"stage {k}": v for k, v in self.stage_wall_s.items()}},
            fitted=list(space.names),
            bounds=space.bounds,
            fixed=space.fixed, pso=setup.pso, particles=setup.particles, iters=setup.iters,
            objective=problem.objective.objective, band=band, steps=problem.steps, start_lap=problem.start_lap,
            start_lap_source=problem.start_lap_source,
            targets=[{"file": f, "lap": t.lap} for f, t in zip(problem.target_sources, problem.targets)],
            initial=problem.initial_source, initial_file=initial_file, grid=vars(problem.grid),
            options=problem.options.as_dict(), seed=setup.seed, cut_row=int(problem.cut_row), rrd=rrd,
            device=device_description(ev.device_used), versions=versions or {},
            final_positions=result.last_positions, final_costs=result.last_costs, invocation=invocation,
            method=setup.method, stages=self.stages(), clamp=self.clamp, neighbourhood=self.neighbourhood,
            strategy=None if settings is None else {**vars(settings), "coarse": list(settings.counts(space))},
            replicas={**setup.search_replicas.as_dict(), "search": self.regime.search_replicas,
                      "fresh": setup.fresh().as_dict() if self.regime.chaotic else None},
            regime=self.regime.as_dict(), expected_cost=None if chosen is None else chosen.expected.as_dict(),
            single_run_cost=self.single_run_cost, region=self.region,
            candidates=[c.as_dict() for c in self.candidates],
        )


def _stage(outcome_walls: dict[str, float], evals: dict[str, int], name: str, t0: float, evaluations: int) -> None:
    outcome_walls[name] = outcome_walls.get(name, 0.0) + time.perf_counter() - t0
    evals[name] = evals.get(name, 0) + int(evaluations)


def _first_pass_global(setup: FitSetup, plain: Evaluator, tell: Progress):
    from ..defaults import LANDSCAPE_MEMBERS, batch_members
    from ..fit.landscape import LandscapeAxes, compute_landscape

    settings = setup.search_settings(False)
    grid = LandscapeAxes.over(setup.space, settings.counts(setup.space))
    size = settings.chunk or batch_members(setup.problem.initial.size, LANDSCAPE_MEMBERS)
    chunks = grid.chunk_count(size)
    return compute_landscape(plain, grid, size, 0, lambda k, _m: tell("first pass", k + 1, chunks))


def _global_search(setup: FitSetup, evaluator: Evaluator, tell: Progress, landscape=None):
    from ..fit.strategy import global_fit

    replicas = evaluator.replicas.count
    settings = setup.search_settings(replicas > 1)
    budget = settings.evaluations(setup.space)

    def on_progress(stage: str, done: int, total: int) -> None:
        tell(stage, round(budget[stage] * replicas * done / total), budget[stage] * replicas)

    return global_fit(evaluator, setup.space, settings, setup.seed, on_progress,
                      None if landscape is None else [landscape])[0]


def _pso_search(setup: FitSetup, evaluator: Evaluator, tell: Progress,
                on_iteration: Callable[[Any], None] | None) -> FitResult:
    from ..fit.pso import SwarmObjective, run_pso

    k = evaluator.replicas.count

    def each(rec: Any) -> None:
        tell("refine", rec.iteration * setup.particles * k, setup.iters * setup.particles * k)
        if on_iteration is not None:
            on_iteration(rec)

    return run_pso(SwarmObjective(evaluator, setup.space), setup.space, setup.particles, setup.iters, setup.pso,
                   setup.seed, each)


def _candidates_global(found: GlobalFit) -> list[tuple[str, np.ndarray, float]]:
    names = found.landscape.grid.names
    points = [("search best", found.result.best_position, found.result.best_cost)]
    for basin, swarm in zip(found.basins, found.refinements):
        points.append((f"basin {basin.rank} swarm", swarm.best_position, swarm.best_cost))
        points.append((f"basin {basin.rank} grid point", np.array([basin.position[n] for n in names]), basin.cost))
    if not found.refinements:
        points += [(f"basin {b.rank} grid point", np.array([b.position[n] for n in names]), b.cost)
                   for b in found.basins]
    return points


def _candidates_pso(result: FitResult) -> list[tuple[str, np.ndarray, float]]:
    points = [("search best", result.best_position, result.best_cost)]
    order = np.argsort(result.last_costs, kind="stable")
    points += [(f"final particle {int(i)}", result.last_positions[i], float(result.last_costs[i]))
               for i in order[: CANDIDATES_PER_PSO]]
    return points


def _around(centre: dict[str, float], space: ParameterSpace, steps: np.ndarray,
            taken: list[tuple[str, np.ndarray, float]]) -> list[tuple[str, np.ndarray, float]]:
    """The local cross of the answer: ``centre`` moved by each of :data:`REGION_OFFSETS` of ``steps[d]``
    along each fitted parameter d (within the bounds), minus the points already in ``taken``."""
    c = np.array([centre[n] for n in space.names])
    points = []
    for d, name in enumerate(space.names):
        for f in REGION_OFFSETS:
            p = c.copy()
            p[d] = np.clip(p[d] + f * steps[d], space.lower[d], space.upper[d])
            points.append((f"answer {name} {f:+g} step", p, float("nan")))
    found = distinct(taken + points, space)
    return found[len(distinct(taken, space)):]


def _region_steps(outcome: FitOutcome, space: ParameterSpace) -> np.ndarray:
    """The landscape's grid spacing per fitted parameter (a PSO: 2 % of each bound's span)."""
    if outcome.found is not None:
        return np.array([(a[-1] - a[0]) / max(a.size - 1, 1) for a in outcome.found.landscape.grid.axes])
    return 0.02 * (space.upper - space.lower)


@dataclass
class _Pass:
    """The first pass and the probe: the regime found, the first landscape, and the bookkeeping."""

    regime: Regime | None = None
    landscape: Any = None
    interrupted: bool = False
    walls: dict[str, float] = field(default_factory=dict)
    evals: dict[str, int] = field(default_factory=dict)


def _first_pass_and_probe(setup: FitSetup, plain: Evaluator, tell: Progress) -> _Pass:
    """Stages 1 and 2: the plain first pass and, with ``regime="auto"``, the probe at its best."""
    space, k = setup.space, setup.problem.replicas
    out = _Pass()
    if k == 1:
        out.regime = Regime("plain", None, 0, 0.0, 1, "one replica: the plain, unperturbed run is the cost (no probe)")
    elif setup.regime != "auto":
        out.regime = forced_regime(setup.regime, k)
    if out.regime is not None and (k == 1 or out.regime.chaotic):
        return out
    first_best: dict[str, float] | None = None
    t0 = time.perf_counter()
    if setup.method == "global":
        out.landscape = _first_pass_global(setup, plain, tell)
        out.interrupted = out.landscape.interrupted
        first_best = None if out.interrupted else out.landscape.best().position
        _stage(out.walls, out.evals, "first pass", t0, out.landscape.evaluations)
    else:
        start = np.random.default_rng([setup.seed, 0x6669727374]).uniform(space.lower, space.upper,
                                                                          (setup.particles, space.dims))
        try:
            costs = plain.costs(space.to_params(start))
            first_best = space.full(start[int(np.argmin(np.where(np.isfinite(costs), costs, np.inf)))])
            tell("first pass", setup.particles, setup.particles)
        except KeyboardInterrupt:
            out.interrupted = True
        _stage(out.walls, out.evals, "first pass", t0, setup.particles)
    if out.regime is None and first_best is not None:
        t0 = time.perf_counter()
        try:
            out.regime = probe_regime(plain, first_best, space, setup.probe(), k)
            tell("probe", setup.probe_replicas, setup.probe_replicas)
        except KeyboardInterrupt:
            out.interrupted = True
        _stage(out.walls, out.evals, "probe", t0, setup.probe_replicas)
    return out


def _search(setup: FitSetup, evaluator: Evaluator, first: _Pass, tell: Progress,
            on_iteration: Callable[[Any], None] | None) -> tuple[FitResult, GlobalFit | None]:
    """Stage 3: the global strategy (reusing a regular problem's first landscape) or one PSO swarm."""
    t0 = time.perf_counter()
    if setup.method == "pso":
        search = _pso_search(setup, evaluator, tell, on_iteration)
        first.evals["refine"] = search.n_evaluations * evaluator.replicas.count
        first.walls["refine"] = time.perf_counter() - t0
        return search, None
    found = _global_search(setup, evaluator, tell, None if first.regime.chaotic else first.landscape)
    for stage, n in found.stage_evaluations.items():
        first.evals[stage] = first.evals.get(stage, 0) + n * evaluator.replicas.count
        first.walls[stage] = first.walls.get(stage, 0.0) + found.stage_wall_s[stage]
    return found.result, found


def _first_pass_answer(setup: FitSetup, first: _Pass, wall: float) -> FitResult:
    """The answer so far when interrupted before the search: the first landscape's best, if any."""
    from ..fit.pso_results import FitResult

    space = setup.space
    pos, cost = np.full(space.dims, np.nan), float("inf")
    if first.landscape is not None and np.isfinite(first.landscape.costs).any():
        b = first.landscape.best()
        pos, cost = np.array([b.position[n] for n in space.names]), b.cost
    return FitResult(space, pos, cost, [cost], first.evals.get("first pass", 0), wall, True,
                     np.empty((0, space.dims)), np.empty(0))


def run_fit(setup: FitSetup, on_progress: Progress | None = None,
            on_iteration: Callable[[Any], None] | None = None,
            on_search: Callable[[FitOutcome], None] | None = None) -> FitOutcome:
    """Fit ``setup.problem`` by the protocol of the module docstring.

    ``on_progress(stage, done, total)``: evaluations finished in each stage (see
    :meth:`FitSetup.budget`); ``on_iteration``: each PSO iteration's record (``method="pso"``);
    ``on_search(outcome)``: the outcome as soon as the search ends, before the re-scoring
    (e.g. to write the record first). Ctrl-C ends the current stage (or, under
    :mod:`wbwarp.interrupts`, the next): the outcome keeps what finished and is ``interrupted``.
    """
    tell: Progress = on_progress or (lambda _s, _d, _t: None)
    problem = setup.problem
    t_start = time.perf_counter()
    plain = Evaluator(problem.with_replicas(Replicas(1, problem.replica_noise_mm, problem.replica_seed)),
                      device=setup.device)
    first = _first_pass_and_probe(setup, plain, tell)
    regime = first.regime or Regime("unknown", None, 0, 0.0, problem.replicas, "interrupted before the regime probe")
    first.regime = regime
    search_eval = Evaluator(problem, device=setup.device) if regime.chaotic else plain
    if not regime.chaotic:
        tell("landscape", 1, 1)  # the expected cost's landscape is not needed: the bar skips it
    search, found, interrupted = None, None, first.interrupted
    if not interrupted:
        search, found = _search(setup, search_eval, first, tell, on_iteration)
        interrupted = search.interrupted
    outcome = FitOutcome(setup, search or _first_pass_answer(setup, first, time.perf_counter() - t_start), found,
                         regime, search_eval, stage_wall_s=first.walls, stage_evaluations=first.evals,
                         interrupted=interrupted)
    if on_search is not None:
        on_search(outcome)
    if outcome.fitted and not interrupted and not interrupts.requested():
        try:
            _finish(setup, outcome, plain, tell)
        except KeyboardInterrupt:
            outcome.interrupted = True
    outcome.interrupted = outcome.interrupted or interrupts.requested()
    outcome.wall_s = time.perf_counter() - t_start
    if setup.known is not None and outcome.fitted:
        from ..defaults import SYNTHETIC

        outcome.self_check = SYNTHETIC.verdict(setup.known, outcome.best, setup.space.names)
    return outcome


def _finish(setup: FitSetup, outcome: FitOutcome, plain: Evaluator, tell: Progress) -> None:
    """Fresh re-scoring, region, single run, clamp and neighbourhood (each stage kept as it finishes)."""
    from ..fit.clamp import clamp_report
    from ..fit.roughness import neighbourhood

    space = setup.space
    t0 = time.perf_counter()
    if outcome.found is not None:
        points = _candidates_global(outcome.found)
    else:
        points = _candidates_pso(outcome.search)
    points = distinct(points, space)
    if outcome.regime.chaotic:
        fresh = setup.fresh()
    else:  # regular: the plain run is exact; the fresh ensemble only confirms it at the answer
        points = points[:1]
        fresh = setup.probe().fresh(setup.probe_replicas, fresh_seed(setup.seed))
    outcome.candidates = rescore(plain, points, space, fresh)
    tell("fresh", len(points) * fresh.count, setup.budget()["fresh"])
    runs = 0
    if outcome.regime.chaotic:
        around = _around(best_candidate(outcome.candidates).position, space, _region_steps(outcome, space), points)
        if around:  # their search cost too (on the search's replicas), so that every candidate has one
            costs = outcome.evaluator.costs(space.to_params(np.stack([p for _, p, _ in around])))
            around = [(source, p, float(c)) for (source, p, _), c in zip(around, costs)]
            runs = len(around) * outcome.evaluator.replicas.count
        outcome.candidates += rescore(plain, around, space, fresh)
        points = points + around
    tell("fresh", setup.budget()["fresh"], setup.budget()["fresh"])
    _stage(outcome.stage_wall_s, outcome.stage_evaluations, "fresh", t0, len(points) * fresh.count + runs)
    outcome.chosen = best_candidate(outcome.candidates)
    outcome.region = region(outcome.candidates, space.names)
    if interrupts.requested():
        return
    best = outcome.chosen.position
    params = space.to_params(np.array([[best[n] for n in space.names]]))
    outcome.single_run_cost = float(plain.costs(params)[0])
    outcome.clamp = clamp_report(setup.problem, best)
    if setup.neighbours and not interrupts.requested():
        outcome.neighbourhood = neighbourhood(outcome.evaluator, best, space.names, seed=setup.seed)
