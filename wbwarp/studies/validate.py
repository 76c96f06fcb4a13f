"""Fits over the whole evolution: fit laps 10, 20 and 40 together, predict lap 80, never seen.

A lab folder's ``<speed>ms/laps/`` subfolders hold one run's profiles after laps 5, 10,
20, 40 and 80. For each speed with such a folder, each training objective and each model
variant (the fitted names, e.g. ``L0,b`` for L = L0 + b h), the protocol:

1. starts every member from the run's lap-5 profile and fits the variant to the training
   laps (the objective summed over laps 10, 20, 40), all speeds in one batch: with two
   fitted names by ``wbwarp fit``'s global default
   (:func:`wbwarp.studies.restarts.global_fits`), with more by lockstep PSO
   (:func:`wbwarp.studies.restarts.fit_swarms`) whose first particle starts from the
   nested smaller variant's fit (L0, b with c = 0 for the slope law); several seeds, the
   pure-creep check;
2. runs the fitted parameters, the thesis's parameters for that speed
   (:func:`wbwarp.fit.thesis.published_sets`) and pure creep (b = 0) on to the
   held-out lap (80), in one batched simulation, and scores each under every objective on
   the training laps and on the held-out lap, with the crest-to-trough amplitude
   (:func:`wbwarp.metrics.amplitude.crest_to_trough`) and dominant wavelength there.

The held-out cost is what the comparison is about: an objective or a model variant is
better when its fit predicts the unseen lap 80 better, not when it fits the training laps
better.

3. runs :data:`NEIGHBOURS` neighbours of every candidate too, within
   :data:`~wbwarp.fit.roughness.SHIFT` of its L0 and b (1e-3 cell, 1e-4 cell/mm), in the
   same batch, and reports their median and 10-90 % range of the training and held-out
   cost under the training objective. Above the onset the model is chaotic over these laps
   (:mod:`wbwarp.fit.roughness`): parameter sets that close are indistinguishable, yet
   their held-out costs spread by tens of percent. Two candidates' held-out costs differ
   meaningfully only where their neighbour ranges do not overlap.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import interrupts
from ..defaults import HELDOUT_LAP, PSO, TRAIN_LAPS, check_grid, resolve_cut_row
from ..defaults import THESIS as THESIS_PRESET
from ..errors import FieldError, InputError, ref
from ..fit.evaluator import Evaluator
from ..fit.problem import Problem
from ..fit.pso import SwarmObjective
from ..fit.replicas import FRESH_REPLICAS, ExpectedCost, Replicas, fresh_seed
from ..fit.roughness import neighbour_values
from ..fit.space import ParameterSpace
from ..fit.thesis import published_sets
from ..grid import Grid
from ..metrics.amplitude import crest_to_trough
from ..metrics.objectives import OBJECTIVES, uses_band
from ..metrics.spectra import dominant_wavelength
from ..params import PARAM_NAMES, ModelOptions, ModelParams, check_names
from .amplitude_growth import speed_of, speed_value
from .candidates import candidate_profiles, objective_costs
from .prediction import check_swarms, distinct_ints, write_tables_and_record
from .prediction_defaults import ITERS, PARTICLES, SEEDS, default_variants
from .restarts import RobustFit, fit_swarms, global_fits

if TYPE_CHECKING:
    from .inputs import RunInputs

ALL_OBJECTIVES = tuple(OBJECTIVES)
"""Every objective a candidate is scored under (direct, weighted, band, logpsd)."""

COLUMNS = ("speed", "speed_ms", "model", "objective", *PARAM_NAMES, "train_cost", "heldout_cost",
           *(f"train_{o}" for o in ALL_OBJECTIVES), *(f"heldout_{o}" for o in ALL_OBJECTIVES), "amplitude_data_mm",
           "amplitude_model_mm", "wavelength_data_mm", "wavelength_model_mm", "fit_source", "seed_spread",
           "neighbour_objective", "neighbour_train_median", "neighbour_heldout_median", "neighbour_heldout_q10",
           "neighbour_heldout_q90", "heldout_expected_cost", "heldout_expected_se")
"""Columns of ``validate.csv`` (the held-out expected cost is empty with ``--replicas 1``)."""

NEIGHBOURS = 16
"""Neighbours run per candidate (item 3 of the module docstring)."""

THESIS = "thesis"
PURE_CREEP = "pure creep"


@dataclass(frozen=True)
class EvolutionRun:
    """One speed's run: folder name (``2.08ms``), speed (m/s), initial file, training files by lap, held-out file."""

    name: str
    speed_ms: float
    initial: Path
    train: dict[int, Path]
    heldout: Path


def check_evolution_laps(start_lap: int, train_laps: tuple[int, ...], heldout_lap: int) -> None:
    """Training and held-out laps after the start lap (>= 0), the held-out lap not a training lap."""
    if (start_lap < 0 or not train_laps or heldout_lap in train_laps or min(train_laps) <= start_lap
            or heldout_lap <= start_lap):
        raise InputError(f"{ref('train_laps')} {','.join(map(str, train_laps))} / {ref('heldout_lap')} {heldout_lap}: "
                         f"laps must come after {ref('start_lap')} {start_lap}, and the held-out lap must not be a "
                         "training lap")


def discover_evolutions(folder: Path, start_lap: int = THESIS_PRESET.start_lap, train_laps: tuple[int, ...] = TRAIN_LAPS,
                        heldout_lap: int = HELDOUT_LAP, names: list[str] | None = None) -> list[EvolutionRun]:
    """The ``<speed>ms/laps/`` runs of ``folder`` (every one, or ``names``), slowest first."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder (expected a lab folder with <speed>ms/laps/ subfolders)")
    check_evolution_laps(start_lap, train_laps, heldout_lap)
    if names is None:
        found = sorted(p.name for p in folder.iterdir() if (p / "laps").is_dir() and speed_of(p / "laps") == p.name)
    else:
        found = [n if n.endswith("ms") else f"{n}ms" for n in names]
    if not found:
        raise InputError(f"{folder}: no <speed>ms/laps/ subfolders (the runs with the evolution laps 5..80)")
    if len(set(found)) != len(found):
        raise FieldError("speeds", None, "a speed is named twice")
    runs = []
    for name in found:
        laps = folder / name / "laps"
        files = {lap: laps / f"lap{lap:02d}.txt" for lap in (start_lap, *train_laps, heldout_lap)}
        for path in files.values():
            if not path.is_file():
                raise InputError(f"{path}: no such file (choose speeds with {ref('speeds')}, or laps with {ref('start_lap')}, "
                                 f"{ref('train_laps')} and {ref('heldout_lap')})")
        runs.append(EvolutionRun(name, speed_value(name), files[start_lap], {lap: files[lap] for lap in train_laps},
                                 files[heldout_lap]))
    return sorted(runs, key=lambda r: r.speed_ms)


@dataclass(frozen=True)
class ValidateSetup:
    """Speeds, grid, laps, model variants, objectives and fit budget of one validation."""

    runs: list[EvolutionRun]
    nx: int
    ny: int
    dx_mm: float
    start_lap: int
    train_laps: tuple[int, ...]
    heldout_lap: int
    variants: list[tuple[str, ...]]
    objectives: list[str]
    bounds: dict[str, tuple[float, float]]
    fixed: dict[str, float]
    options: ModelOptions
    band: tuple[float, float] | None
    device: str
    cut_row: int | None
    particles: int
    iters: int
    pso: dict[str, float]
    seeds: list[int]
    replicas: Replicas = field(default_factory=Replicas)
    """The ensemble whose mean cost the fits minimise (default: one plain run)."""

    def __post_init__(self) -> None:
        check_grid(self.nx, self.ny, self.dx_mm)
        check_evolution_laps(self.start_lap, self.train_laps, self.heldout_lap)
        check_names("objectives", tuple(self.objectives), OBJECTIVES, "objective")
        resolve_cut_row(self.cut_row, self.ny)
        check_swarms(self.particles, self.iters, self.pso, self.seeds)

    def space(self, variant: tuple[str, ...]) -> ParameterSpace:
        """The fitted space of one variant: its names within the bounds, the rest at ``fixed``."""
        return ParameterSpace.build(variant, {n: b for n, b in self.bounds.items() if n in variant},
                                    {n: v for n, v in self.fixed.items() if n not in variant}, self.nx)

    @property
    def iterations(self) -> int:
        """PSO iterations of the whole protocol (every objective, variant and seed)."""
        return len(self.objectives) * len(self.variants) * len(self.seeds) * self.iters


def validate_setup(inputs: RunInputs, folder: Path, speeds: list[str] | None = None,
                   train_laps: Sequence[int] = TRAIN_LAPS, heldout_lap: int = HELDOUT_LAP,
                   variants: Sequence[tuple[str, ...]] | None = None, objectives: Sequence[str] = ALL_OBJECTIVES,
                   bounds: dict[str, tuple[float, float]] | None = None, particles: int = PARTICLES,
                   iters: int = ITERS, pso: dict[str, float] | None = None, seeds: Sequence[int] = SEEDS
                   ) -> ValidateSetup:
    """The validation of the ``<speed>ms/laps/`` runs of the lab folder ``folder`` (``speeds``: names such
    as ``2.08``; None: every one).

    Each model variant (its fitted names; None: :func:`~.prediction_defaults.default_variants`) is fitted
    with each of ``objectives`` to the laps ``train_laps`` from the lap ``inputs.start_lap`` surface,
    within ``bounds`` (of fitted names only; the others those of ``wbwarp fit``), the other parameters at
    the lab's values, by swarms of ``particles`` for ``iters`` iterations per seed of ``seeds`` (``pso``:
    their coefficients, default the thesis's), then predicts ``heldout_lap``. The grid, L0 and b default
    to the lab's, ``inputs.replicas`` None to :data:`~wbwarp.fit.replicas.SEARCH_REPLICAS`; the replicas'
    noise is seeded by the first seed. Every value is checked before the work: the swarms, laps, names
    and bounds first, then the runs found, every variant's bounds' corners and, where a variant of more
    than two names is fitted by swarms, the largest batch (every speed's ``particles`` x K replicas).
    """
    pso = dict(PSO.coefficients) if pso is None else pso
    seeds = check_swarms(particles, iters, pso, seeds)
    inputs = inputs.lab().searched()
    start = inputs.start(THESIS_PRESET.start_lap)[0]
    train = tuple(sorted(distinct_ints("train_laps", train_laps)))
    check_evolution_laps(start, train, heldout_lap)
    check_names("objectives", tuple(objectives), OBJECTIVES, "objective")
    variants = [tuple(v.split(",")) for v in default_variants()] if variants is None else variants
    if not variants:
        raise FieldError("variants", None, "name at least one model variant")
    variants = list(dict.fromkeys(check_names("variants", tuple(v), PARAM_NAMES, "parameter") for v in variants))
    bounds = dict(bounds or {})
    extra = set(bounds) - {n for v in variants for n in v}
    if extra:
        raise FieldError("bounds", None, f"{', '.join(sorted(extra))} is not fitted by any variant ({ref('variants')})")
    runs = discover_evolutions(folder, start, train, heldout_lap, speeds)
    swarms = any(len(v) > 2 for v in variants)  # lockstep swarms of every speed (two names: the global strategy's chunks)
    replicas = inputs.replica_ensemble(seeds[0])
    grid = inputs.grid(particles * len(runs) * replicas.count if swarms else 1)
    setup = ValidateSetup(runs, grid.nx, grid.ny, grid.dx_mm, start, train, heldout_lap, variants, list(objectives),
                          bounds, inputs.lab_values(), inputs.options(), inputs.band, inputs.device, inputs.cut_row,
                          particles, iters, pso, seeds, replicas)
    for v in variants:
        setup.space(v)  # every variant's bounds checked before the work
    return setup


@dataclass(frozen=True)
class FitEntry:
    """The fit of one (training objective, variant): per speed its robust fit and full parameters."""

    objective: str
    variant: tuple[str, ...]
    fits: list[RobustFit]
    params: list[dict[str, float]]


@dataclass
class ValidateResult:
    """The fits, one row per (speed, candidate), the measured and predicted held-out profiles."""

    fits: list[FitEntry]
    rows: list[dict[str, Any]]
    measured: np.ndarray  # (S, nx) mm, held-out lap
    predicted: np.ndarray  # (S, K, nx) mm, held-out lap, candidates in row order
    interrupted: bool
    evaluations: int = 0
    notes: list[str] = field(default_factory=list)


def problems(setup: ValidateSetup, objective: str, laps: tuple[int, ...]) -> list[Problem]:
    """One problem per speed: its lap-5 surface and its profiles of ``laps`` as targets under ``objective``."""
    grid = Grid(setup.nx, setup.ny, setup.dx_mm)
    return [Problem.from_lab(r.initial, [(r.train.get(lap, r.heldout), lap) for lap in laps], grid,
                             start_lap=setup.start_lap, objective=objective,
                             band=setup.band if uses_band(objective) else None, options=setup.options,
                             cut_row=setup.cut_row, name=r.name, replicas=setup.replicas) for r in setup.runs]


def fit_all(setup: ValidateSetup, on_iteration: Callable[[int, list[float]], None] | None = None
            ) -> tuple[list[FitEntry], bool]:
    """Every (objective, variant) fitted to the training laps; stops at Ctrl-C (second value True)."""
    entries: list[FitEntry] = []
    done = 0
    for objective in setup.objectives:
        evaluator = Evaluator(problems(setup, objective, setup.train_laps), device=setup.device)
        fitted: dict[tuple[str, ...], FitEntry] = {}
        for variant in sorted(setup.variants, key=len):
            space = setup.space(variant)

            def progress(i: int, best: list[float], offset: int = done) -> None:
                if on_iteration is not None:
                    on_iteration(offset + i, best)

            if space.dims <= 2:
                fits = global_fits(evaluator, space, setup.seeds, setup.iters, progress)
            else:
                fits = fit_swarms(SwarmObjective(evaluator, space), len(setup.runs), space, setup.particles,
                                  setup.iters, setup.pso, setup.seeds, progress, _nested_starts(space, fitted))
            done += len(setup.seeds) * setup.iters
            if all(np.all(np.isfinite(f.position)) for f in fits):
                fitted[variant] = FitEntry(objective, variant, fits, [space.full(f.position) for f in fits])
            if fits[0].interrupted:
                break
        entries += [fitted[v] for v in setup.variants if v in fitted]
        if fits[0].interrupted:
            return entries, True
    return entries, False


def _nested_starts(space: ParameterSpace, fitted: dict[tuple[str, ...], FitEntry]) -> list[np.ndarray | None] | None:
    """Per speed, the best fit of the largest already fitted variant nested in ``space`` (its names a
    subset), as a position of ``space`` with the other names at their fixed values (c = 0): the
    larger model's swarms then start from the smaller model's answer, so its fit is never worse."""
    nested = [e for v, e in fitted.items() if set(v) < set(space.names)]
    if not nested:
        return None
    best = max(nested, key=lambda e: len(e.variant))
    return [np.array([params[n] for n in space.names]) for params in best.params]


def candidates_of(setup: ValidateSetup, entries: list[FitEntry]) -> list[list[tuple[str, str, dict[str, float]]]]:
    """Per speed: (model, training objective, parameters) of every fit, the thesis's published
    sets for that speed (model ``thesis: <label>``) and pure creep."""
    def full(values: dict[str, float]) -> dict[str, float]:
        return ModelParams.broadcast(1, **(setup.fixed | values)).as_dict(0)  # type: ignore[return-value]

    out = []
    for s, run in enumerate(setup.runs):
        rows = [(",".join(e.variant), e.objective, full(e.params[s])) for e in entries]
        for label, values in published_sets(run.name).items():
            rows.append((f"{THESIS}: {label}", "", full(values | {"c": 0.0})))
        rows.append((PURE_CREEP, "", full({"L0": 0.0, "b": 0.0, "c": 0.0})))
        out.append(rows)
    return out


def run_validate(setup: ValidateSetup, on_iteration: Callable[[int, list[float]], None] | None = None) -> ValidateResult:
    """Fit every (objective, variant) on the training laps, then score every candidate on the held-out lap."""
    entries, interrupted = fit_all(setup, on_iteration)
    if interrupted or interrupts.requested():  # the fits are what is finished: keep them, score nothing more
        return _fits_only(setup, entries)
    try:
        return _score(setup, entries)
    except KeyboardInterrupt:
        return _fits_only(setup, entries)


def _fits_only(setup: ValidateSetup, entries: list[FitEntry]) -> ValidateResult:
    """The result of an interrupted run: one row per finished fit (training cost only, the rest NaN)."""
    nan = float("nan")
    rows = []
    for s, run in enumerate(setup.runs):
        for j, e in enumerate(entries):
            fit = e.fits[s]
            params = ModelParams.broadcast(1, **(setup.fixed | e.params[s])).as_dict(0)
            rows.append({"speed": run.name, "speed_ms": run.speed_ms, "model": ",".join(e.variant),
                         "objective": e.objective, **params, "train_cost": fit.cost, "heldout_cost": None,
                         **{f"train_{o}": fit.cost if o == e.objective else nan for o in ALL_OBJECTIVES},
                         **{f"heldout_{o}": nan for o in ALL_OBJECTIVES},
                         "amplitude_data_mm": nan, "amplitude_model_mm": nan, "wavelength_data_mm": nan,
                         "wavelength_model_mm": nan, "fit_source": fit.source, "seed_costs": fit.seed_costs,
                         "seed_spread": fit.seed_spread, "pure_creep_train_cost": fit.pure_creep_cost, "candidate": j})
    evaluations = sum(f.evaluations for e in entries for f in e.fits)
    return ValidateResult(entries, rows, np.full((len(setup.runs), 0), np.nan),
                          np.full((len(setup.runs), 0, setup.nx), np.nan), True, evaluations)


def _score(setup: ValidateSetup, entries: list[FitEntry]) -> ValidateResult:
    """Every fit, the thesis's sets and pure creep scored on the training and held-out laps."""
    cands = candidates_of(setup, entries)
    width = max(len(c) for c in cands)
    padded = [[p for _, _, p in c] + [c[-1][2]] * (width - len(c)) for c in cands]
    every = problems(setup, "direct", (*setup.train_laps, setup.heldout_lap))
    with_neighbours = [[q for j, p in enumerate(row) for q in _neighbours(p, s, j)] for s, row in enumerate(padded)]
    runs = candidate_profiles(Evaluator(every, device=setup.device), with_neighbours)
    group = NEIGHBOURS + 1
    profiles = {lap: p[:, ::group] for lap, p in runs.items()}
    around = {lap: p.reshape(p.shape[0], width, group, -1)[:, :, 1:] for lap, p in runs.items()}
    train = [list(p.targets[:-1]) for p in every]
    heldout = [p.targets[-1] for p in every]
    measured = np.stack([t.profile for t in heldout])
    amp_data = np.asarray(crest_to_trough(measured, setup.dx_mm))
    wl_data = np.asarray(dominant_wavelength(measured, setup.dx_mm)[0])
    rows: list[dict[str, Any]] = []
    predicted = []
    fit_by_key = {(",".join(e.variant), e.objective): e for e in entries}
    for s, (run, cand) in enumerate(zip(setup.runs, cands)):
        k = len(cand)
        train_costs = objective_costs(train[s], {lap: profiles[lap][s, :k] for lap in setup.train_laps},
                                      ALL_OBJECTIVES, setup.dx_mm, setup.band)
        last = profiles[setup.heldout_lap][s, :k]
        held_costs = objective_costs([heldout[s]], {setup.heldout_lap: last}, ALL_OBJECTIVES, setup.dx_mm, setup.band)
        spread = _neighbour_costs(train[s], heldout[s], {lap: around[lap][s, :k] for lap in around},
                                  [objective or "direct" for _, objective, _ in cand], setup)
        amp = np.asarray(crest_to_trough(last, setup.dx_mm))
        wl = np.asarray(dominant_wavelength(last - last.mean(axis=1, keepdims=True), setup.dx_mm)[0])
        predicted.append(np.concatenate([last, np.full((width - k, setup.nx), np.nan)]))
        for j, (model, objective, params) in enumerate(cand):
            entry = fit_by_key.get((model, objective))
            fit = entry.fits[s] if entry is not None else None
            rows.append({
                "speed": run.name, "speed_ms": run.speed_ms, "model": model, "objective": objective, **params,
                "train_cost": float(train_costs[objective][j]) if objective else None,
                "heldout_cost": float(held_costs[objective][j]) if objective else None,
                **{f"train_{o}": float(train_costs[o][j]) for o in ALL_OBJECTIVES},
                **{f"heldout_{o}": float(held_costs[o][j]) for o in ALL_OBJECTIVES},
                "amplitude_data_mm": float(amp_data[s]), "amplitude_model_mm": float(amp[j]),
                "wavelength_data_mm": float(wl_data[s]), "wavelength_model_mm": float(wl[j]),
                "fit_source": fit.source if fit else None, "seed_costs": fit.seed_costs if fit else None,
                "seed_spread": fit.seed_spread if fit else None,
                "pure_creep_train_cost": fit.pure_creep_cost if fit else None,
                "candidate": j, **spread[j],
            })
    if not setup.replicas.plain and not interrupts.requested():
        expected = _heldout_expected(setup, cands)
        for row in rows:
            e = expected[(row["speed"], row["candidate"])]
            row["heldout_expected_cost"], row["heldout_expected_se"] = e.mean, e.se
    evaluations = sum(f.evaluations for e in entries for f in e.fits)
    return ValidateResult(entries, rows, measured, np.stack(predicted), False, evaluations)


def _heldout_expected(setup: ValidateSetup, cands: list[list[tuple[str, str, dict[str, float]]]]
                      ) -> dict[tuple[str, int], ExpectedCost]:
    """Every candidate's expected held-out cost (its training objective; ``direct`` for thesis and
    pure creep) on one fresh ensemble of :data:`~wbwarp.fit.replicas.FRESH_REPLICAS` replicas."""
    fresh = setup.replicas.fresh(FRESH_REPLICAS, fresh_seed(setup.seeds[0]))
    groups: dict[str, list[tuple[int, int, dict[str, float]]]] = {}
    for s, cand in enumerate(cands):
        for j, (_, objective, params) in enumerate(cand):
            groups.setdefault(objective or "direct", []).append((s, j, params))
    out: dict[tuple[str, int], ExpectedCost] = {}
    for objective, items in groups.items():
        evaluator = Evaluator(problems(setup, objective, (setup.heldout_lap,)), device=setup.device)
        params = ModelParams.broadcast(len(items), **{n: np.array([p[n] for _, _, p in items])
                                                       for n in ("L0", "b", "D", "Q", "c")})
        costs = evaluator.replica_costs(params, np.array([s for s, _, _ in items]), fresh)
        for (s, j, _), c in zip(items, costs):
            out[(setup.runs[s].name, j)] = ExpectedCost.of(c, fresh)
    return out


def _neighbours(params: dict[str, float], speed: int, candidate: int) -> list[dict[str, float]]:
    """``params`` and its :data:`NEIGHBOURS` neighbours (:func:`~wbwarp.fit.roughness.neighbour_values`,
    L0 and b shifted), seeded by the candidate's position in the batch."""
    values = neighbour_values(params, ("L0", "b"), NEIGHBOURS, np.random.default_rng([speed, candidate, 0x6E62]))
    return [{n: float(v[i]) for n, v in values.items()} for i in range(NEIGHBOURS + 1)]


def _neighbour_costs(train: list, heldout: object, around: dict[int, np.ndarray], objectives: list[str],
                     setup: ValidateSetup) -> list[dict[str, float]]:
    """Per candidate: median and 10/90 % quantiles of its neighbours' training and held-out cost
    (under the candidate's training objective; ``direct`` for thesis and pure creep)."""
    out = []
    for j, objective in enumerate(objectives):
        tr = objective_costs(train, {lap: around[lap][j] for lap in setup.train_laps}, [objective], setup.dx_mm,
                             setup.band)[objective]
        ho = objective_costs([heldout], {setup.heldout_lap: around[setup.heldout_lap][j]}, [objective], setup.dx_mm,
                             setup.band)[objective]
        out.append({"neighbour_objective": objective, "neighbour_train_median": float(np.median(tr)),
                    "neighbour_heldout_median": float(np.median(ho)), "neighbour_heldout_q10": float(np.quantile(ho, 0.1)),
                    "neighbour_heldout_q90": float(np.quantile(ho, 0.9))})
    return out


def _fmt(value: float | None) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{value:.4g}"


def table_per_speed(rows: list[dict[str, Any]], objective: str) -> str:
    """Table (a), markdown: per speed, every model's training and held-out cost under ``objective``."""
    lines = [f"| speed | model | trained with | train cost ({objective}) | held-out lap cost ({objective}) | "
             f"held-out, {NEIGHBOURS} neighbours: median [10-90 %] | amplitude model / data (mm) | params |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["objective"] not in ("", objective):
            continue
        params = ", ".join(f"{n}={r[n]:.4g}" for n in ("L0", "b", "c") if n in r)
        lines.append(f"| {r['speed']} | {r['model']} | {r['objective'] or '-'} | {_fmt(r[f'train_{objective}'])} | "
                     f"{_fmt(r[f'heldout_{objective}'])} | {_neighbour_cell(r, objective)} | {_fmt(r['amplitude_model_mm'])} / "
                     f"{_fmt(r['amplitude_data_mm'])} | {params} |")
    return "\n".join(lines)


def _neighbour_cell(row: dict[str, Any], objective: str) -> str:
    if row.get("neighbour_objective") != objective:
        return "-"
    return (f"{_fmt(row['neighbour_heldout_median'])} [{_fmt(row['neighbour_heldout_q10'])}-"
            f"{_fmt(row['neighbour_heldout_q90'])}]")


def objective_summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (training objective, model), summed over speeds: held-out cost under every objective,
    and the mean absolute error of the held-out amplitude and wavelength (mm); thesis and pure creep too."""
    keys = list(dict.fromkeys((r["objective"], r["model"]) for r in rows))
    out = []
    for objective, model in keys:
        sel = [r for r in rows if r["objective"] == objective and r["model"] == model]
        out.append({"objective": objective or "-", "model": model, "speeds": len(sel),
                    **{f"heldout_{o}": float(sum(r[f"heldout_{o}"] for r in sel)) for o in ALL_OBJECTIVES},
                    "amplitude_abs_error_mm": float(np.mean([abs(r["amplitude_model_mm"] - r["amplitude_data_mm"])
                                                             for r in sel])),
                    "wavelength_abs_error_mm": float(np.mean([abs(r["wavelength_model_mm"] - r["wavelength_data_mm"])
                                                              for r in sel]))})
    return out


def table_objectives(summary: list[dict[str, Any]]) -> str:
    """Table (b), markdown: the training objectives compared by what their fits predict on the held-out lap."""
    head = " | ".join(f"held-out {o} (sum)" for o in ALL_OBJECTIVES)
    lines = [f"| trained with | model | speeds | {head} | amplitude error (mm) | wavelength error (mm) |",
             "|---" * (5 + len(ALL_OBJECTIVES)) + "|"]
    for r in summary:
        cells = " | ".join(_fmt(r[f"heldout_{o}"]) for o in ALL_OBJECTIVES)
        lines.append(f"| {r['objective']} | {r['model']} | {r['speeds']} | {cells} | {_fmt(r['amplitude_abs_error_mm'])} | "
                     f"{_fmt(r['wavelength_abs_error_mm'])} |")
    return "\n".join(lines)


def validate_tables(setup: ValidateSetup, result: ValidateResult) -> str:
    """``tables.md``: table (a) for each objective, then table (b)."""
    parts = []
    for objective in setup.objectives:
        parts.append(f"### Training laps {','.join(map(str, setup.train_laps))}, held-out lap {setup.heldout_lap}: "
                     f"objective {objective}\n\n{table_per_speed(result.rows, objective)}\n")
    parts.append(f"### Objectives compared by held-out cost (lap {setup.heldout_lap}, summed over "
                 f"{len(setup.runs)} speeds)\n\n{table_objectives(objective_summary(result.rows))}\n")
    return "\n".join(parts)


def validate_record(setup: ValidateSetup, result: ValidateResult, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """``validate.json`` (without what every record adds: versions, evaluations, wall time, invocation)."""
    from ..device import device_description, resolve_device

    return {
        "command": "validate",
        "interrupted": result.interrupted,
        "options": options or {},
        "speeds": [{"speed": r.name, "speed_ms": r.speed_ms, "initial": r.initial, "heldout": r.heldout,
                    "train": {str(k): v for k, v in r.train.items()}} for r in setup.runs],
        "start_lap": setup.start_lap,
        "train_laps": list(setup.train_laps),
        "heldout_lap": setup.heldout_lap,
        "variants": [",".join(v) for v in setup.variants],
        "objectives": setup.objectives,
        "fixed": setup.fixed,
        "bounds": {",".join(v): setup.space(v).bounds for v in setup.variants},
        "fit_budget": {"particles": setup.particles, "iters": setup.iters, "seeds": setup.seeds, "pso": setup.pso,
                       "strategy": "lockstep PSO per seed, best of seeds, then the pure-creep point b = 0"},
        "grid": {"nx": setup.nx, "ny": setup.ny, "dx_mm": setup.dx_mm},
        "model_options": setup.options.as_dict(),
        "rows": result.rows,
        "objective_summary": objective_summary(result.rows),
        "device": device_description(resolve_device(setup.device)),
    }


def write_validate(folder: Path, setup: ValidateSetup, result: ValidateResult, wall_s: float,
                   options: dict[str, Any] | None = None, invocation: dict[str, Any] | None = None
                   ) -> tuple[str, dict[str, Any]]:
    """``validate.csv``, ``heldout.npz`` and ``tables.md`` into ``folder``; the tables' text and the record,
    stamped (:func:`~.prediction.write_tables_and_record`: ``wall_s`` in s, the command line's ``options``
    and ``invocation``), for the caller to write as ``validate.json``; ``folder`` must exist and hold none of the three."""
    from ..output import check_unwritten
    from ..tables import write_rows

    folder = check_unwritten(folder, ("validate.csv", "heldout.npz", "tables.md"))
    tables = validate_tables(setup, result)
    with interrupts.held():  # the files whole before a Ctrl-C takes effect
        write_rows(folder / "validate.csv", result.rows, COLUMNS)
        np.savez(folder / "heldout.npz", measured=result.measured, predicted=result.predicted)
        return tables, write_tables_and_record(folder, tables, validate_record(setup, result, options),
                                               result.evaluations, wall_s, invocation)
