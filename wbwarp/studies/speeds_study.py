"""The speeds driver: a :class:`~wbwarp.studies.speeds.StudySetup` and a :class:`SpeedsSearch` in, every
speed's fit, its rows, table and record out (no argparse).

:func:`run_speeds` picks the path of :mod:`wbwarp.studies.speeds`: the expected-cost protocol
per speed (method ``global`` with K > 1 replicas), the plain global strategy (K = 1), or the
lockstep swarms of method ``pso``, whose swarms may run on a Dask ``client``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..defaults import PSO
from ..errors import InputError, ref
from ..fit.replicas import FRESH_REPLICAS
from .search import Search, check_protocol

if TYPE_CHECKING:
    from ..fit.strategy import GlobalSettings
    from ..records import SpeedsRecord
    from .speeds import StudyResult, StudySetup

COLUMNS = ("speed", "speed_ms", "L0", "L0_mod_nx", "b", "D", "Q", "c", "cost", "amplitude_data_mm", "amplitude_model_mm",
           "amplitude_table_mm", "wavelength_data_mm", "wavelength_model_mm", "evaluations", "method", "regime",
           "clamp_fraction", "L0_mod_nx_equivalent", "cost_pure_creep", "pure_creep_within_5pct", "cost_thesis",
           "best_basin", "conf5_L0_lo", "conf5_L0_hi", "conf5_b_lo", "conf5_b_hi", "cost_neighbours_median",
           "cost_neighbours_q10", "cost_neighbours_q90")
"""Columns of ``speeds.csv`` (and :data:`wbwarp.studies.speeds.EXPECTED_COLUMNS` after them)."""

AMPLITUDE_METRIC = ("thesis crest-to-trough per speed (cutoff 0.2 cycles/mm, 0.02 at 0.78 m/s; crests 200 mm apart); "
                    "amplitude_data_mm: measured lab profile; amplitude_model_mm: fitted model; amplitude_table_mm: "
                    "the thesis model's growth table (row target_lap - 5), not a measurement")

Bar = Callable[[int, str, str], Any]
"""``bar(total, description, unit)``: a tqdm-like progress bar (update, set_postfix, set_description, close)."""


@dataclass(frozen=True)
class SpeedsSearch(Search):
    """How every speed is fitted: the :class:`~wbwarp.studies.search.Search` (``method``, ``settings``,
    ``particles`` x ``iters`` and ``pso``: the swarms of ``pso``, ``seed``), then ``regime`` and
    ``fresh_replicas``: the expected-cost protocol's (:class:`~wbwarp.studies.fitting.FitSetup`'s)."""

    regime: str = "auto"
    fresh_replicas: int = FRESH_REPLICAS

    def __post_init__(self) -> None:
        super().__post_init__()
        check_protocol(self.regime, self.fresh_replicas)

    def expected(self, study: StudySetup) -> bool:
        """Whether the speeds are fitted by the expected-cost protocol (global, K > 1 replicas)."""
        return self.method == "global" and study.replicas.count > 1

    def global_settings(self, study: StudySetup) -> GlobalSettings:
        """The plain global strategy's settings (``settings``, else the device's default)."""
        from ..fit.strategy import GlobalSettings

        return self.settings or GlobalSettings.for_device(study.device)

    def members_per_iteration(self, study: StudySetup) -> int:
        """Members of one batched step: every speed's swarm (pso) or refinement swarms (plain global);
        0 for the expected-cost path (its stages batch differently)."""
        if self.method == "pso":
            return len(study.runs) * self.particles
        if not self.expected(study):
            settings = self.global_settings(study)
            return len(study.runs) * settings.basins * settings.particles
        return 0


@dataclass
class SpeedsOutcome:
    """The study's result, its rows (one per speed) and what a cluster did (None without one)."""

    study: StudySetup
    search: SpeedsSearch
    result: StudyResult
    rows: list[dict[str, Any]]
    cluster: dict[str, Any] | None = None

    def write_table(self, folder: Path) -> None:
        """``speeds.csv`` in ``folder`` (which must not hold one): one row per speed, :data:`COLUMNS` then
        :data:`~wbwarp.studies.speeds.EXPECTED_COLUMNS` (a missing value empty)."""
        from ..output import check_unwritten
        from ..tables import write_rows
        from .speeds import EXPECTED_COLUMNS

        write_rows(check_unwritten(folder, ("speeds.csv",)) / "speeds.csv", self.rows, COLUMNS + EXPECTED_COLUMNS)

    def summary_lines(self, folder: object) -> list[str]:
        """What the end of the study says: the table, then its state, size and where the results (``folder``) are."""
        result = self.result
        state = "interrupted" if result.interrupted else "done"
        return [format_table(self.rows),
                f"wbwarp speeds {state} ({result.method}): {len(self.rows)} speeds, {result.evaluations} evaluations "
                f"in {result.wall_s:.1f} s on {result.device}; results in {folder}/"]

    def record(self, *, options: dict[str, Any] | None = None, invocation: dict[str, Any] | None = None,
               scheduler: str | None = None) -> SpeedsRecord:
        """``speeds.json``; ``options``, ``invocation`` and the ``scheduler`` address are the caller's."""
        from ..device import device_description
        from ..records import SpeedsRecord, versions
        from .speeds import summary

        s, result = self.study, self.result
        cluster = None if self.cluster is None else {"scheduler": scheduler, **self.cluster}
        return SpeedsRecord(
            interrupted=result.interrupted, cluster=cluster, options=options or {},
            speeds=[{**row, "initial": r.run.initial, "target": r.run.target, "cost_history": r.fit.cost_history,
                     "final_positions": r.fit.last_positions, "final_costs": r.fit.last_costs, "clamp": r.clamp,
                     "thesis_costs": r.thesis_costs, "expected": r.expected, **_global_details(r)}
                    for row, r in zip(self.rows, result.results)],
            summary=summary(self.rows), fitted=list(s.space.names),
            bounds=s.space.bounds,
            fixed=s.space.fixed, start_lap=s.start_lap, target_lap=s.target_lap,
            grid={"nx": s.nx, "ny": s.ny, "dx_mm": s.dx_mm}, model_options=s.options.as_dict(),
            device=device_description(result.device), versions=versions(cluster=cluster is not None),
            members_per_iteration=self.search.members_per_iteration(s), evaluations=result.evaluations,
            wall_s=result.wall_s, evaluations_per_s=result.evaluations / result.wall_s if result.wall_s > 0 else None,
            timings_s={"simulate": result.timings.simulate_s, "transfer": result.timings.transfer_s,
                       "objective": result.timings.objective_s},
            invocation=invocation, method=result.method, amplitude_metric=AMPLITUDE_METRIC)


def _global_details(r: Any) -> dict[str, Any]:
    g = r.global_fit
    if g is None:
        return {}
    return {"stage_evaluations": g.stage_evaluations, "stage_wall_s": g.stage_wall_s,
            "basins": [{"rank": b.rank, **b.position, "cost": b.cost} for b in g.basins],
            "refined": [{"basin": b.rank, "best_cost": f.best_cost, "best": f.best} for b, f in zip(g.basins, g.refinements)],
            "confidence_region_5pct": g.landscape.confidence_region()}


def _quiet(total: int, desc: str, unit: str) -> Any:
    from ..progress import bar

    return bar(total, desc, unit, quiet=True)


def _pso(study: StudySetup, search: SpeedsSearch, client: Any, bar: Bar) -> tuple[StudyResult, dict | None]:
    """Every speed's swarm in lockstep, here or on ``client``'s workers."""
    from .speeds import run_study

    progress = bar(search.iters, "speeds", "iter")

    def on_iteration(i: int, best: list[float]) -> None:
        progress.set_postfix(best=f"{min(best):.4g}", refresh=False)
        progress.update(1)

    swarm_costs = watch = None
    if client is not None:
        from .cluster import ClusterSwarmObjective, WorkerWatch

        watch = WorkerWatch(client)
        workers = max(1, watch.started)
        progress.set_description(f"speeds on {workers} Dask worker{'s' if workers > 1 else ''}")

        def swarm_costs(problems):
            return ClusterSwarmObjective(client, problems, study.space, study.device, min(workers, len(problems)), watch)

    try:
        result = run_study(study, search.particles, search.iters, search.pso, search.seed, on_iteration, swarm_costs)
    finally:
        progress.close()
    return result, None if watch is None else watch.as_dict()


def _plain_global(study: StudySetup, search: SpeedsSearch, bar: Bar) -> StudyResult:
    """Every speed by the global strategy on the plain cost, one bar over its stages."""
    from .speeds import run_global_study

    settings = search.global_settings(study)
    budget = settings.evaluations(study.space)
    progress = bar(len(study.runs) * (budget["landscape"] + budget["refine"]), "speeds (global)", "eval")
    seen = {"landscape": 0, "refine": 0}

    def on_progress(stage: str, done: int, of: int) -> None:
        now = round(len(study.runs) * budget[stage] * done / of)
        progress.update(now - seen[stage])
        seen[stage] = now
        progress.set_postfix(stage=stage, refresh=False)

    result = run_global_study(study, settings, search.seed, on_progress)
    progress.close()
    return result


def _expected(study: StudySetup, search: SpeedsSearch, bar: Bar) -> StudyResult:
    """Every speed by the expected-cost protocol, one bar over every speed's stages."""
    from .fitting import FitSetup
    from .speeds import build_problems, run_expected_study

    problem = build_problems(replace(study, runs=study.runs[:1]))[0]
    budget = FitSetup(problem, study.space, "global", search.settings, seed=search.seed, device=study.device,
                      regime=search.regime, fresh_replicas=search.fresh_replicas).budget()
    progress = bar(len(study.runs) * sum(budget.values()), "speeds (expected cost)", "run")
    seen: dict[tuple[int, str], int] = {}

    def on_progress(speed: int, stage: str, done: int, total: int) -> None:
        now = round(budget.get(stage, total) * done / max(total, 1))
        progress.update(max(0, now - seen.get((speed, stage), 0)))
        seen[(speed, stage)] = max(now, seen.get((speed, stage), 0))
        progress.set_postfix(speed=study.runs[speed].name, stage=stage, refresh=False)

    result = run_expected_study(study, search.seed, search.fresh_replicas, search.regime, search.settings, on_progress)
    progress.close()
    return result


def check_on_cluster(study: StudySetup, method: str) -> None:
    """Refuse a Dask client for any method but ``pso``: only its lockstep swarms run on a cluster."""
    if method == "pso":
        return
    which = (f"{ref('method')} pso {ref('replicas')} 1 on a cluster; the expected-cost fits run here"
             if study.replicas.count > 1 else f"{ref('method')} pso on a cluster; the global method runs here")
    raise InputError(f"{ref('client')}: runs the lockstep swarms of {which} (drop {ref('client')}"
                     + (")" if study.replicas.count > 1 else f", or add {ref('method')} pso)"))


def speeds_search(study: StudySetup, method: str | None = None, budget: dict[str, Any] | None = None,
                  particles: int = PSO.particles, iters: int = PSO.iters, pso: dict[str, float] | None = None,
                  seed: int = 0, regime: str = "auto", fresh_replicas: int = FRESH_REPLICAS,
                  on_cluster: bool = False) -> SpeedsSearch:
    """How every speed of ``study`` is fitted. ``method`` None: ``global`` for at most two fitted parameters,
    else ``pso``; ``budget``: the global strategy's (the keywords of
    :func:`~wbwarp.studies.fitting.strategy_settings`; None: its default on the plain cost, chosen per regime
    on the expected cost); ``on_cluster``: the swarms are to run on a Dask ``client``, which only the
    lockstep swarms of method ``pso`` do (refused otherwise, before a cluster is reached)."""
    from .fitting import strategy_settings

    method = method or ("global" if study.space.dims <= 2 else "pso")
    if on_cluster:
        check_on_cluster(study, method)
    settings = None
    if method == "global" and (study.replicas.count == 1 or budget):
        settings = strategy_settings(study.device, study.space.dims, study.replicas.count, **(budget or {}))
    return SpeedsSearch(method, settings, particles, iters, pso or dict(PSO.coefficients), seed, regime,
                        fresh_replicas)


def run_speeds(study: StudySetup, search: SpeedsSearch, *, client: Any = None, bar: Bar | None = None) -> SpeedsOutcome:
    """Fit every speed of ``study`` by ``search``; ``client``: a ``distributed.Client`` for the swarms of
    method ``pso`` (a :class:`~wbwarp.errors.ClusterError` when the cluster cannot finish them);
    ``bar(total, description, unit)``: the progress bar of the path taken (default none shown)."""
    from .speeds import result_rows

    bar = bar or _quiet
    if client is not None:
        check_on_cluster(study, search.method)
    cluster = None
    if search.expected(study):
        result = _expected(study, search, bar)
    elif search.method == "pso":
        result, cluster = _pso(study, search, client, bar)
    else:
        result = _plain_global(study, search, bar)
    return SpeedsOutcome(study, search, result, result_rows(result, study.nx), cluster)


def format_table(rows: list[dict[str, Any]]) -> str:
    """The table as aligned text, for the terminal."""
    if rows and rows[0].get("dynamics"):
        return _format_expected(rows)
    head = (f"{'speed':>7} {'L0':>9} {'L0 mod nx':>9} {'b':>7} {'cost':>10} {'b=0 cost':>9} {'thesis':>9} "
            f"{'regime':>8} {'clamped':>8} {'amp meas':>8} {'amp model':>9} {'amp thesis':>10}")
    lines = [head + "   (cells, cells/mm, mm; amp thesis = the growth table, a model run)"]
    for r in rows:
        lines.append(f"{r['speed']:>7} {r['L0']:9.2f} {r['L0_mod_nx']:9.2f} {r['b']:7.3f} {r['cost']:10.4g} "
                     f"{r['cost_pure_creep']:9.4g} {r['cost_thesis']:9.4g} {r['regime']:>8} {r['clamp_fraction']:8.2%} "
                     f"{r['amplitude_data_mm']:8.2f} {r['amplitude_model_mm']:9.2f} {r['amplitude_table_mm']:10.2f}")
    return "\n".join(lines)


def _format_expected(rows: list[dict[str, Any]]) -> str:
    """The expected-cost study's table: fresh expected cost +- SE, region, thesis on the same replicas, amplitudes."""
    def cost(mean: object, se: object) -> str:
        return f"{mean:.4g} +- {se:.2g}" if isinstance(mean, float) else "-"

    head = (f"{'speed':>7} {'dynamics':>8} {'L0':>9} {'b':>6} {'expected cost':>16} {'region L0':>15} {'region b':>11} "
            f"{'thesis (same)':>16} {'amp meas':>8} {'amp model 10-50-90 %':>22}")
    lines = [head + "   (cells, cells/mm, mm)"]
    for r in rows:
        region_l0 = f"{r['region_L0_lo']:.0f}-{r['region_L0_hi']:.0f}" if r["region_L0_lo"] != "" else "-"
        region_b = f"{r['region_b_lo']:.1f}-{r['region_b_hi']:.1f}" if r["region_b_lo"] != "" else "-"
        amp = (f"{r['amplitude_model_q10_mm']:.2f}-{r['amplitude_model_median_mm']:.2f}-"
               f"{r['amplitude_model_q90_mm']:.2f}") if r["amplitude_model_median_mm"] != "" else "-"
        lines.append(f"{r['speed']:>7} {r['dynamics']:>8} {r['L0']:9.2f} {r['b']:6.2f} "
                     f"{cost(r['expected_cost'], r['expected_se']):>16} {region_l0:>15} {region_b:>11} "
                     f"{cost(r['thesis_expected_cost'], r['thesis_expected_se']):>16} {r['amplitude_data_mm']:8.2f} "
                     f"{amp:>22}")
    return "\n".join(lines)
