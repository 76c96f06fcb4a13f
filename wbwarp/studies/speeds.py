"""The speed study: one fit per wheel speed, all speeds in one evaluator.

A lab folder holds one run per wheel speed, ``<speed>ms/`` with ``lapSS.txt`` (the
initial surface, lap ``start_lap``) and ``lapTT.txt`` (the target, lap ``target_lap``).
Each speed is one :class:`~wbwarp.fit.problem.Problem` of one
:class:`~wbwarp.fit.evaluator.Evaluator`, each member starting from its own speed's
initial surface and scored against its own target (the problem ``wbwarp fit`` builds).

- ``expected`` (:func:`run_expected_study`, the default with replicas): per speed the fit
  driver's protocol (:mod:`wbwarp.studies.fitting`: regime probe, expected cost over K
  replicas, fresh re-scoring, region), then the answer and the thesis's sets scored on
  one fresh ensemble per speed (paired), and the lap-``target`` amplitude distribution of
  the model over that ensemble against the measured amplitude.
- ``global`` (:func:`run_global_study`, with one replica): the strategy of
  :mod:`wbwarp.fit.strategy` per speed (its own landscape and basins); the refinement
  swarms of all speeds step in lockstep, one batch per iteration.
- ``pso`` (:func:`run_study`): S swarms of P particles in lockstep
  (:mod:`wbwarp.fit.lockstep`), one batch of S*P members per iteration, ordered
  speed-major (member ``s*P + p`` is particle p of speed s).

Either way speed s's result equals ``wbwarp fit`` on that speed alone with the same seed.

It answers: does the fitted saltation length L0 (cells), or its regime (is saltation
active at all, or clamped away), track the wheel speed, and does the model reproduce
the onset of washboarding between 1.03 and 1.29 m/s (crest-to-trough amplitude at the
target lap, measured against model)? Each fit is checked against the trivial solution
b = 0 (pure creep) and the thesis's published parameter sets.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

from .. import interrupts
from ..defaults import PSO, THESIS, check_count, check_grid, check_lap_after, resolve_cut_row
from ..errors import FieldError, InputError, ref
from ..fit.clamp import clamp_report
from ..fit.evaluator import Evaluator, Timings
from ..fit.lockstep import run_lockstep_pso
from ..fit.problem import Problem
from ..fit.pso import SwarmObjective
from ..fit.pso_results import FitResult
from ..fit.replicas import FRESH_REPLICAS, ExpectedCost, Replicas, fresh_seed
from ..fit.roughness import neighbourhood
from ..fit.space import ParameterSpace
from ..fit.strategy import GlobalFit, GlobalSettings, global_fit
from ..fit.thesis import published_sets
from ..grid import Grid
from ..metrics.amplitude import growth_table_metric
from ..metrics.spectra import dominant_wavelength
from ..params import PARAM_NAMES, ModelOptions, ModelParams
from ..profiles import load_profile
from .amplitude_growth import find_growth_table, load_growth_table, speed_value
from .inputs import RunInputs

ONSET_MS = (1.03, 1.29)
"""Wheel speeds (m/s) between which the lab runs start to form washboard."""


@dataclass(frozen=True)
class SpeedRun:
    """One wheel speed's measured run: its folder name (``2.08ms``), speed (m/s) and files."""

    name: str
    speed_ms: float
    initial: Path
    target: Path


def discover(folder: Path, start_lap: int, target_lap: int, names: list[str] | None = None) -> list[SpeedRun]:
    """The speed runs of ``folder`` (all ``<speed>ms/`` subfolders, or ``names``), slowest first."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder (expected a lab folder with <speed>ms/ subfolders)")
    if names is None:
        found = [p.name for p in folder.iterdir() if p.is_dir() and _is_speed(p.name)]
    else:
        found = [n if n.endswith("ms") else f"{n}ms" for n in names]
    if not found:
        raise InputError(f"{folder}: no <speed>ms/ subfolders (e.g. 2.08ms/)")
    runs = []
    for name in found:
        speed = speed_value(name)
        initial, target = folder / name / f"lap{start_lap:02d}.txt", folder / name / f"lap{target_lap:02d}.txt"
        for path in (initial, target):
            if not path.is_file():
                raise InputError(f"{path}: no such file (choose speeds with {ref('speeds')}, or laps with "
                                 f"{ref('start_lap')}/{ref('target_lap')})")
        runs.append(SpeedRun(name, speed, initial, target))
    if len({r.name for r in runs}) != len(runs):
        raise FieldError("speeds", None, "a speed is named twice")
    return sorted(runs, key=lambda r: r.speed_ms)


def _is_speed(name: str) -> bool:
    try:
        speed_value(name)
    except InputError:
        return False
    return True


@dataclass(frozen=True)
class StudySetup:
    """The speeds, grid, model and objective of a study."""

    runs: list[SpeedRun]
    nx: int
    ny: int
    dx_mm: float
    start_lap: int
    target_lap: int
    space: ParameterSpace
    options: ModelOptions
    objective: str
    band: tuple[float, float] | None
    device: str
    cut_row: int | None
    replicas: Replicas = field(default_factory=Replicas)
    """The ensemble whose mean cost every speed's problem scores (default: one plain run)."""

    def __post_init__(self) -> None:
        check_grid(self.nx, self.ny, self.dx_mm)
        check_lap_after("target_lap", self.target_lap, self.start_lap)
        resolve_cut_row(self.cut_row, self.ny)



def study_setup(inputs: RunInputs, folder: Path, target_lap: int, fit: tuple[str, ...] = ("L0", "b"),
                bounds: dict[str, tuple[float, float]] | None = None, speeds: list[str] | None = None,
                particles: int = PSO.particles, together: bool = False) -> StudySetup:
    """The study of the speeds of the lab folder ``folder`` (``speeds``: names such as ``2.08``; None:
    every ``<speed>ms/``), each fitted from its lap ``inputs.start_lap`` surface to ``target_lap``, with
    ``fit`` within ``bounds`` (the grid, L0 and b default to the lab's), the bounds' corners refused where they
    overflow (``inputs.replicas`` None: K = :data:`~wbwarp.fit.replicas.SEARCH_REPLICAS`). Its largest batch
    is refused before any allocation where it cannot fit: ``particles`` x K surfaces of every speed at once
    on the plain cost (K = 1) or with ``together`` (the joint study's swarms), of one speed at a time else."""
    check_count("particles", particles)
    inputs = inputs.lab().searched()
    start = inputs.start(THESIS.start_lap)[0]
    check_lap_after("target_lap", target_lap, start)
    inputs.checked_seed(pso=True)
    runs = discover(folder, start, target_lap, speeds)
    replicas = inputs.replica_ensemble()
    grid = inputs.grid(particles * (len(runs) if together or replicas.count == 1 else 1) * replicas.count)
    initials = np.stack([load_profile(r.initial, grid.nx, grid.dx_mm) for r in runs])
    space = inputs.bounded_space(fit, bounds or {}, inputs.lab_values(), grid.nx, initials, target_lap - start)
    return StudySetup(runs, grid.nx, grid.ny, grid.dx_mm, start, target_lap, space, inputs.options(),
                      inputs.objective, inputs.band, inputs.device, inputs.cut_row, replicas)


@dataclass(frozen=True)
class SpeedResult:
    """One speed's fit and what it says at the target lap.

    Amplitudes (mm) use the thesis's metric for that speed
    (:func:`~wbwarp.metrics.amplitude.growth_table_metric`): ``amplitude_data_mm`` of
    the measured lab profile, ``amplitude_model_mm`` of the fitted model, and
    ``amplitude_table_mm`` of the thesis's own model run (its growth table, row
    target lap - 5; NOT a measurement). ``clamp``: :func:`~wbwarp.fit.clamp.clamp_report`;
    ``regime``: :func:`regime`; ``cost_pure_creep``: the cost at b = 0 (no net
    saltation), the trivial solution every fit must beat or match (a fit within 5 % of it
    does not need saltation to explain the data); ``thesis_costs``:
    the published thesis sets scored on this problem; ``global_fit``: the stages of
    the global strategy (None for ``--method pso``); ``neighbourhood``: the costs around
    the best point (:func:`~wbwarp.fit.roughness.neighbourhood`).
    """

    run: SpeedRun
    fit: FitResult
    amplitude_data_mm: float
    amplitude_model_mm: float
    amplitude_table_mm: float
    wavelength_data_mm: float
    wavelength_model_mm: float
    clamp: dict[str, Any] = field(default_factory=dict)
    regime: str = ""
    cost_pure_creep: float = float("nan")
    thesis_costs: dict[str, float] = field(default_factory=dict)
    global_fit: GlobalFit | None = None
    neighbourhood: dict[str, Any] = field(default_factory=dict)
    expected: dict[str, Any] = field(default_factory=dict)
    """With replicas: ``fit`` (the fit driver's expected cost, region, regime), ``common``
    (the answer and the thesis sets on one fresh ensemble: ExpectedCost dicts by label) and
    ``amplitude_model_mm`` (median, q10, q90 of the model's amplitude over that ensemble)."""


@dataclass(frozen=True)
class StudyResult:
    """Every speed's result, and the batched job's wall time (s), evaluations, device and timings."""

    results: list[SpeedResult]
    wall_s: float
    evaluations: int
    device: str
    timings: Timings
    interrupted: bool
    method: str = "pso"


def regime(best: dict[str, float], clamp_fraction: float) -> str:
    """Whether saltation acts in the fitted run: ``none`` (b = 0, or every jump clamped:
    pure creep), ``partial`` (the clamp cuts the jumps from the deepest cells, h < -L0/b)
    or ``full`` (no jump clamped)."""
    if best["b"] == 0.0 or clamp_fraction >= 0.999:
        return "none"
    return "partial" if clamp_fraction > 0 else "full"


def build_problems(setup: StudySetup) -> list[Problem]:
    """One :class:`Problem` per speed: its initial surface and target, resampled onto the grid."""
    grid = Grid(setup.nx, setup.ny, setup.dx_mm)
    return [Problem.from_lab(r.initial, [(r.target, setup.target_lap)], grid, start_lap=setup.start_lap,
                             objective=setup.objective, band=setup.band, options=setup.options, cut_row=setup.cut_row,
                             name=r.name, replicas=setup.replicas) for r in setup.runs]


def _table_amplitudes(setup: StudySetup) -> list[float]:
    """The growth table's (thesis model) amplitude (mm) at the target lap per speed (NaN where absent)."""
    path = find_growth_table(setup.runs[0].initial)
    if path is None:
        return [float("nan")] * len(setup.runs)
    table = load_growth_table(path)
    return [table.at_lap(r.name, setup.target_lap) for r in setup.runs]


SwarmCosts = Callable[[np.ndarray], np.ndarray]
"""Positions (S, P, dims) -> costs (S, P), swarm s against problem s."""


def run_study(setup: StudySetup, particles: int, iters: int, pso: dict[str, float], seed: int,
              on_iteration: Callable[[int, list[float]], None] | None = None,
              swarm_costs: Callable[[list[Problem]], SwarmCosts] | None = None) -> StudyResult:
    """Fit every speed by plain PSO (``--method pso``) in one batched job, then evaluate the results.

    ``swarm_costs(problems)`` gives the swarms' objective (default: one
    :class:`~wbwarp.fit.pso.SwarmObjective` batch here; ``--scheduler`` passes a cluster's).
    """
    problems = build_problems(setup)
    evaluator = Evaluator(problems, device=setup.device)
    objective = SwarmObjective(evaluator, setup.space) if swarm_costs is None else swarm_costs(problems)
    t0 = time.perf_counter()
    fits = run_lockstep_pso(objective, len(setup.runs), setup.space, particles, iters, pso, seed, on_iteration)
    wall = time.perf_counter() - t0
    return _finish(setup, problems, evaluator, fits, [None] * len(fits), wall, "pso")


def run_global_study(setup: StudySetup, settings: GlobalSettings, seed: int,
                     on_progress: Callable[[str, int, int], None] | None = None) -> StudyResult:
    """Fit every speed with the global strategy (:mod:`wbwarp.fit.strategy`), all speeds in one
    evaluator (each speed's result equals ``wbwarp fit`` on it alone), then evaluate the results."""
    problems = build_problems(setup)
    evaluator = Evaluator(problems, device=setup.device)
    t0 = time.perf_counter()
    found = global_fit(evaluator, setup.space, settings, seed, on_progress)
    wall = time.perf_counter() - t0
    return _finish(setup, problems, evaluator, [g.result for g in found], found, wall, "global")


def run_expected_study(setup: StudySetup, seed: int, fresh_replicas: int = FRESH_REPLICAS,
                       regime_choice: str = "auto", settings: GlobalSettings | None = None,
                       on_progress: Callable[[int, str, int, int], None] | None = None) -> StudyResult:
    """Fit every speed by the expected-cost protocol (:func:`wbwarp.studies.fitting.run_fit`,
    the same as ``wbwarp fit`` on that speed alone with ``seed``), then evaluate the results.

    ``setup.replicas``: the search ensemble; ``on_progress(speed, stage, done, total)`` is told
    each speed's stages. Ctrl-C keeps the speeds finished.
    """
    from .fitting import FitSetup, run_fit

    problems = build_problems(setup)
    t0 = time.perf_counter()
    outcomes = []
    for s, problem in enumerate(problems):
        fit_setup = FitSetup(problem, setup.space, "global", settings, seed=seed, device=setup.device,
                             regime=regime_choice, fresh_replicas=fresh_replicas)
        outcomes.append(run_fit(fit_setup, None if on_progress is None else
                                (lambda stage, done, total, s=s: on_progress(s, stage, done, total))))
        if outcomes[-1].interrupted:
            break
    wall = time.perf_counter() - t0
    evaluator = Evaluator(problems, device=setup.device)
    fits = [_as_answer(o) for o in outcomes]
    fits += [FitResult(setup.space, np.full(setup.space.dims, np.nan), float("inf"), [], 0, 0.0, True,
                       np.empty((0, setup.space.dims)), np.empty(0))] * (len(problems) - len(outcomes))
    result = _finish(setup, problems, evaluator, fits, [o.found for o in outcomes] + [None] * (len(problems) - len(outcomes)),
                     wall, "expected")
    common = setup.replicas.fresh(fresh_replicas, fresh_seed(seed))
    for s, (r, o) in enumerate(zip(result.results, outcomes)):
        if o.chosen is None:
            continue
        r.expected.update(_expected_details(setup, evaluator, s, o, common))
    evaluations = sum(o.evaluations for o in outcomes)
    return replace(result, evaluations=evaluations, interrupted=result.interrupted or any(o.interrupted for o in outcomes))


def _as_answer(outcome: Any) -> FitResult:
    """The fit driver's answer as a FitResult: the chosen point and the search's cost there."""
    search = outcome.search
    if outcome.chosen is None:
        return search
    pos = np.array([outcome.chosen.position[n] for n in search.space.names])
    return replace(search, best_position=pos, best_cost=outcome.chosen.search_cost)


def _expected_details(setup: StudySetup, evaluator: Evaluator, s: int, outcome: Any, common: Replicas) -> dict:
    """The answer and the thesis sets on the ``common`` fresh ensemble, and the model's amplitude spread there."""
    labels = ["fit", *published_sets(setup.runs[s].name)]
    sets = published_sets(setup.runs[s].name)
    base = {**setup.space.fixed, **outcome.best}
    points = [base] + [{**base, "L0": v["L0"], "b": v["b"], "c": 0.0} for v in sets.values()]
    params = ModelParams.broadcast(len(points), **{n: np.array([p[n] for p in points]) for n in PARAM_NAMES})
    profiles = evaluator.replica_profiles(params, s, common)
    flat = {lap: z.reshape(-1, z.shape[-1]) for lap, z in profiles.items()}
    costs = evaluator.score(flat, s).reshape(len(points), common.count)
    metric = growth_table_metric(setup.runs[s].name)
    amps = np.array([metric(z, setup.dx_mm) for z in profiles[setup.target_lap][0]])
    return {"fit": {"expected_cost": outcome.expected.as_dict(), "single_run_cost": outcome.single_run_cost,
                    "region": outcome.region, "regime": outcome.regime.as_dict(),
                    "candidates": [c.as_dict() for c in outcome.candidates]},
            "common": {k: ExpectedCost.of(c, common).as_dict() for k, c in zip(labels, costs)},
            "amplitude_model_mm": {"median": float(np.nanmedian(amps)), "q10": float(np.nanquantile(amps, 0.1)),
                                   "q90": float(np.nanquantile(amps, 0.9))}}


def _finish(setup: StudySetup, problems: list[Problem], evaluator: Evaluator, fits: list[FitResult],
            found: list[GlobalFit | None], wall: float, method: str) -> StudyResult:
    """Amplitudes of data and best model, clamp and regime, b = 0 and thesis costs per speed."""
    evaluations = sum(f.n_evaluations for f in fits)
    interrupted = any(f.interrupted for f in fits) or interrupts.requested()
    nan = float("nan")
    bare = [SpeedResult(r, f, nan, nan, nan, nan, nan, {}, "", nan, {}, g, {})
            for r, f, g in zip(setup.runs, fits, found)]
    if interrupted:  # the fits are what is finished: keep them, skip the evaluation
        return StudyResult(bare, wall, evaluations, evaluator.device_used, evaluator.timings, True, method)
    try:
        results = _evaluate(setup, problems, evaluator, fits, found)
    except KeyboardInterrupt:
        return StudyResult(bare, wall, evaluations, evaluator.device_used, evaluator.timings, True, method)
    return StudyResult(results, wall, evaluations, evaluator.device_used, evaluator.timings, False, method)


def _evaluate(setup: StudySetup, problems: list[Problem], evaluator: Evaluator, fits: list[FitResult],
              found: list[GlobalFit | None]) -> list[SpeedResult]:
    """Each speed's fit evaluated: amplitudes, wavelengths, clamp, regime, b = 0, thesis and neighbour costs."""
    metrics = [growth_table_metric(r.name) for r in setup.runs]
    data = np.stack([p.targets[0].profile for p in problems])
    n = len(problems)
    best = np.stack([f.best_position for f in fits]) if len(fits) == n else np.full((n, setup.space.dims), np.nan)
    if np.all(np.isfinite(best)):
        model = evaluator.profiles(setup.space.to_params(best), np.arange(n))[setup.target_lap]
        amp_model = [float(m(z, setup.dx_mm)) for m, z in zip(metrics, model)]
        wl_model = np.asarray(dominant_wavelength(model - model.mean(axis=1, keepdims=True), setup.dx_mm)[0])
    else:
        amp_model, wl_model = [float("nan")] * n, np.full(n, np.nan)
    amp_data = [float(m(z, setup.dx_mm)) for m, z in zip(metrics, data)]
    wl_data = np.asarray(dominant_wavelength(data, setup.dx_mm)[0])
    creep = ModelParams.broadcast(n, **{**setup.space.fixed, **setup.space.full(setup.space.lower), "b": 0.0})
    cost_creep = evaluator.costs(creep, np.arange(n))
    results = []
    for s, (r, f, table) in enumerate(zip(setup.runs, fits, _table_amplitudes(setup))):
        ok = np.isfinite(f.best_cost)
        clamp = clamp_report(problems[s], f.best) if ok else {}
        sets = published_sets(r.name)
        thesis = {}
        if sets:
            values = {**setup.space.fixed, **f.best, "L0": np.array([v["L0"] for v in sets.values()]),
                      "b": np.array([v["b"] for v in sets.values()]), "c": 0.0}  # the thesis model has no slope term
            params = ModelParams.broadcast(len(sets), **values)
            thesis = dict(zip(sets, (float(c) for c in evaluator.costs(params, s))))
        around = neighbourhood(evaluator, f.best, setup.space.names, problem=s) if ok else {}
        results.append(SpeedResult(r, f, amp_data[s], amp_model[s], table, float(wl_data[s]), float(wl_model[s]), clamp,
                                   regime(f.best, clamp["clamp_fraction"]) if ok else "", float(cost_creep[s]), thesis,
                                   found[s], around))
    return results


def result_rows(result: StudyResult, nx: int) -> list[dict[str, Any]]:
    """One table row per speed: fitted parameters, L0 mod nx, cost, amplitudes and wavelengths (mm)."""
    rows = []
    for r in result.results:
        best = r.fit.best if np.isfinite(r.fit.best_cost) else dict.fromkeys(PARAM_NAMES, float("nan"))
        g = r.global_fit
        conf = g.landscape.confidence_region() if g is not None else None
        rows.append({"speed": r.run.name, "speed_ms": r.run.speed_ms, **best, "L0_mod_nx": float(np.mod(best["L0"], nx)),
                     "cost": r.fit.best_cost, "amplitude_data_mm": r.amplitude_data_mm,
                     "amplitude_model_mm": r.amplitude_model_mm, "amplitude_table_mm": r.amplitude_table_mm,
                     "wavelength_data_mm": r.wavelength_data_mm, "wavelength_model_mm": r.wavelength_model_mm,
                     "evaluations": r.fit.n_evaluations, "method": result.method, "regime": r.regime,
                     "clamp_fraction": r.clamp.get("clamp_fraction", float("nan")),
                     "L0_mod_nx_equivalent": r.clamp.get("L0_mod_nx_equivalent", ""),
                     "cost_pure_creep": r.cost_pure_creep,
                     "pure_creep_within_5pct": bool(r.cost_pure_creep <= 1.05 * r.fit.best_cost),
                     "cost_thesis": min(r.thesis_costs.values()) if r.thesis_costs else float("nan"),
                     "best_basin": "" if g is None else (g.best_basin or ""),
                     **{f"cost_neighbours_{k}": r.neighbourhood.get(k, float("nan")) for k in ("median", "q10", "q90")},
                     **{f"conf5_{n}_{end}": (float("nan") if conf is None or result.method == "expected"
                                            else conf["ranges"][n][k])
                        for n in ("L0", "b") for k, end in ((0, "lo"), (1, "hi"))},
                     **_expected_columns(r)})
    return rows


EXPECTED_COLUMNS = ("dynamics", "expected_cost", "expected_se", "expected_sd", "expected_q10", "expected_q90",
                    "single_run_cost", "region_L0_lo", "region_L0_hi", "region_b_lo", "region_b_hi",
                    "region_candidates", "thesis_expected_cost", "thesis_expected_se", "amplitude_model_median_mm",
                    "amplitude_model_q10_mm", "amplitude_model_q90_mm")
"""The columns of an expected-cost study (empty without replicas): the fit's fresh expected cost,
region and regime (``dynamics``: chaotic or regular), the best thesis set on the same fresh ensemble,
and the model's amplitude distribution there."""


def _expected_columns(r: SpeedResult) -> dict[str, Any]:
    e = r.expected
    if not e:
        return dict.fromkeys(EXPECTED_COLUMNS, "")
    fit, common = e["fit"], e["common"]
    thesis = [v for k, v in common.items() if k != "fit"]
    best_thesis = min(thesis, key=lambda v: v["mean"]) if thesis else None
    reg = fit["region"]["ranges"]
    out = {"dynamics": fit["regime"]["name"], "expected_cost": common["fit"]["mean"], "expected_se": common["fit"]["se"],
           "expected_sd": common["fit"]["sd"], "expected_q10": common["fit"]["q10"], "expected_q90": common["fit"]["q90"],
           "single_run_cost": fit["single_run_cost"], "region_candidates": fit["region"]["candidates"],
           "thesis_expected_cost": "" if best_thesis is None else best_thesis["mean"],
           "thesis_expected_se": "" if best_thesis is None else best_thesis["se"],
           **{f"amplitude_model_{k}_mm": v for k, v in e["amplitude_model_mm"].items()}}
    for n in ("L0", "b"):
        lo, hi = reg.get(n, ("", ""))
        out[f"region_{n}_lo"], out[f"region_{n}_hi"] = lo, hi
    return out


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Answers in numbers: rank correlation of L0, L0 mod nx and b with speed (None below 3 speeds),
    the mean amplitude (mm) of the measured profiles (data), the fitted model and the thesis model's growth
    table (table) below (<= 1.03 m/s) and above (>= 1.29 m/s) the onset, and the saltation regime per speed."""
    speed = np.array([r["speed_ms"] for r in rows], dtype=float)
    out: dict[str, Any] = {"regime": {r["speed"]: r.get("regime", "") for r in rows},
                           "pure_creep_within_5pct": {r["speed"]: r.get("pure_creep_within_5pct") for r in rows}}
    for key in ("L0", "L0_mod_nx", "b"):
        values = np.array([r[key] for r in rows], dtype=float)
        ok = len(rows) >= 3 and np.all(np.isfinite(values)) and np.ptp(values) > 0
        out[f"spearman_{key}_vs_speed"] = float(spearmanr(speed, values).statistic) if ok else None
    for side, mask in (("below", speed <= ONSET_MS[0]), ("above", speed >= ONSET_MS[1])):
        for source in ("data", "model", "table"):
            values = np.array([r[f"amplitude_{source}_mm"] for r in rows], dtype=float)[mask]
            values = values[np.isfinite(values)]
            out[f"amplitude_{source}_{side}_onset_mm"] = float(np.mean(values)) if values.size else None
    return out
