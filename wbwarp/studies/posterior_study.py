"""The posterior driver: a :class:`~wbwarp.studies.posterior.PosteriorSetup` in, the chain, its record and
its corner plot out (no argparse).

:func:`run_posterior_study` samples (:func:`~wbwarp.studies.posterior.run_posterior`), checks a
synthetic problem's known values against their 90 % intervals, estimates the saltation
probability, writes ``chain.nc``, hands the outcome to the caller to record, then draws
``corner.png``. :func:`synthetic_measurement` is the self-check's problem (the 'measurement'
one replica of known parameters); :func:`corner_marks` are the points the corner plot marks;
:func:`previous_result` reads a posterior folder to continue.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import interrupts
from ..defaults import SHORTEST_BAND_MM, STATISTICS, resolve_cut_row
from ..errors import FieldError

if TYPE_CHECKING:
    from ..fit.problem import Problem
    from ..params import ModelOptions
    from ..records import PosteriorRecord
    from .inputs import RunInputs
    from .posterior import PosteriorResult, PosteriorSetup

DATA_STREAM = 0x64617461
"""Stream of the seed of the self-check's measured replica (beside the sampler's own)."""

LIKELIHOOD = {
    "method": "Wood (2010) synthetic likelihood: normal log-density of the measured statistics under the mean and "
              "covariance of K replicas' statistics",
    "covariance": "Ledoit-Wolf shrinkage of the replicas' correlation matrix towards the identity, rescaled by the "
                  "unbiased sd",
    "replicas": "fresh K replicas per evaluation; the estimate of the current state is kept (Price et al. 2018)"}

SAMPLER_PACKAGES = ("emcee", "arviz", "corner", "scipy")
"""Packages whose versions a posterior record names besides :data:`wbwarp.records.RECORDED_PACKAGES`."""


def synthetic_measurement(initial: np.ndarray, known: dict[str, float], laps: int, *, start_lap: int, dx_mm: float,
                          options: ModelOptions, cut_row: int, seed: int, noise_mm: float, device: str = "auto",
                          initial_source: str = "array", start_lap_source: str = "default") -> Problem:
    """The self-check's problem: ``laps`` laps from ``initial`` (ny, nx; mm) at the ``known`` parameters,
    the 'measurement' one replica of them (initial noise of sd ``noise_mm`` mm, seeded by ``seed``)."""
    from ..fit.problem import Problem
    from ..fit.replicas import Replicas

    data_seed = int(np.random.SeedSequence([seed, DATA_STREAM]).generate_state(1)[0])
    data_noise = Replicas(2, noise_mm, data_seed).noise(initial.shape)[0]
    problem = Problem.synthetic(initial + data_noise, known, [start_lap + laps], start_lap=start_lap, options=options,
                                dx_mm=dx_mm, cut_row=cut_row, device=device)
    return replace(problem, initial=initial, initial_source=initial_source, start_lap_source=start_lap_source,
                   target_sources=(f"synthetic: one replica (noise seed {data_seed}) of the known parameters",))



REPLICAS = 32
"""Replicas per evaluation with measured targets (10 statistics per lap on the lab track)."""

SELF_CHECK = {"replicas": 16, "max_steps": 400, "walkers": 16}
"""The self-check's size: 16 walkers x 16 replicas of the 512-cell, 100-lap synthetic track
(about 0.5 s a step on a 2-core CPU), at most 400 steps."""

MAX_STEPS = 2000
"""Step budget with measured targets."""
WALKERS = 16


def fit_best(folder: Path) -> dict[str, float]:
    """The best point of the wbwarp fit folder ``folder`` (its ``fit.json``; field ``from_fit``)."""
    import json

    path = Path(folder) / "fit.json"
    try:
        best = json.loads(path.read_text()).get("best")
    except (OSError, ValueError) as exc:
        raise FieldError("from_fit", folder, f"cannot read {path} ({exc})") from None
    if not isinstance(best, dict):
        raise FieldError("from_fit", folder, f"{path} has no best point (an interrupted or failed fit?)")
    return {k: float(v) for k, v in best.items()}


def start_point(names: tuple[str, ...], start: dict[str, float] | None, from_fit: Path | None,
                default: dict[str, float], synthetic: bool) -> tuple[dict[str, float], str]:
    """The centre of the walkers' start ball over ``names`` and where it came from: ``start``, else the
    best point of the fit folder ``from_fit``, else ``default`` (the known values of the self-check)."""
    if start is not None:
        return {n: float(start[n]) for n in names}, "start"
    if from_fit is not None:
        best = fit_best(from_fit)
        missing = [n for n in names if n not in best]
        if missing:
            raise FieldError("from_fit", from_fit, f"its best point has no {', '.join(missing)}")
        return {n: best[n] for n in names}, f"from_fit {Path(from_fit).resolve()}"
    return {n: float(default[n]) for n in names}, "known values (self-check)" if synthetic else \
        "L0/b (default: the thesis's 2.08 m/s set)"


def posterior_setup(inputs: RunInputs, sample: tuple[str, ...] = ("L0", "b"),
                    bounds: dict[str, tuple[float, float]] | None = None, *, start: dict[str, float] | None = None,
                    from_fit: Path | None = None, walkers: int | None = None,
                    max_steps: int | None = None, statistics: tuple[str, ...] = STATISTICS,
                    shortest_band_mm: float = SHORTEST_BAND_MM, check_repeats: int = 8,
                    **sampler: Any) -> tuple[PosteriorSetup, dict[str, float] | None, str]:
    """The posterior of ``sample`` within ``bounds`` (the flat prior's box) over the problem of ``inputs``
    (without ``initial`` and ``targets`` the self-check: the 'measurement' one replica of known
    parameters, :func:`synthetic_measurement`), the known values (None with measured targets) and
    where the start point came from (:func:`start_point`). ``None`` sizes (``inputs.replicas``, K per
    evaluation, among them) default to the self-check's
    (:data:`SELF_CHECK`) or to :data:`REPLICAS`, :data:`WALKERS`, :data:`MAX_STEPS`; ``sampler``: the
    rest of :class:`~.posterior.PosteriorSetup` (``check_every``, ``rhat_max``, ``ess_min``, ``ball``, ``moves``)."""
    from ..metrics.statistics import SummaryStatistics
    from .posterior import PosteriorSetup

    synthetic = inputs.synthetic
    replicas = inputs.replicas if inputs.replicas is not None else (SELF_CHECK["replicas"] if synthetic else REPLICAS)
    walkers = walkers if walkers is not None else WALKERS
    max_steps = max_steps if max_steps is not None else (SELF_CHECK["max_steps"] if synthetic else MAX_STEPS)
    members = max(1, walkers, check_repeats) * max(1, replicas)  # the largest batch: the start or the checks
    inputs = replace(inputs, replicas=replicas)
    known = None
    if synthetic:
        case = inputs.synthetic_case(members)
        known = case.known
        problem = synthetic_measurement(case.initial, known, case.steps, start_lap=case.start_lap,
                                        dx_mm=case.grid.dx_mm, options=inputs.options(),
                                        cut_row=resolve_cut_row(inputs.cut_row, case.grid.ny), seed=inputs.seed,
                                        noise_mm=inputs.replica_noise_mm, device=inputs.device,
                                        initial_source=case.initial_source, start_lap_source=case.start_lap_source)
    else:
        problem = inputs.problem(members)
    space = inputs.problem_space(sample, bounds or {}, problem, known)
    centre, source = start_point(space.names, start, from_fit, known if known is not None else inputs.model_values(),
                                 synthetic)
    setup = PosteriorSetup(problem, space, centre, statistics=SummaryStatistics(statistics, problem.grid.dx_mm,
                                                                                shortest_band_mm),
                           replicas=replicas, noise_mm=inputs.replica_noise_mm, walkers=walkers, max_steps=max_steps,
                           seed=inputs.checked_seed(), device=inputs.device, check_repeats=check_repeats, **sampler)
    return setup, known, source


def corner_marks(setup: PosteriorSetup, known: dict[str, float] | None, start_source: str
                 ) -> dict[str, dict[str, float]]:
    """The points (label -> parameter values) the corner plot marks: the ``known`` values of the
    self-check, else the thesis's 2.08 m/s best fit; then the walkers' start, labelled the
    expected-cost fit with a ``from_fit`` start (:func:`start_point`'s ``start_source``), left out in
    the self-check (where it is the known values)."""
    from ..fit.thesis import BEST_2_08

    marks = {"known": known} if known is not None else {"thesis 2.08 m/s best fit": BEST_2_08}
    if start_source.startswith("from_fit"):
        marks["expected-cost fit"] = setup.start
    elif known is None:
        marks["start"] = setup.start
    return marks


def previous_result(folder: Path, names: tuple[str, ...]) -> PosteriorResult:
    """The chain and sampler state of the posterior folder ``folder``, to continue (field ``resume``)."""
    from ..records import PosteriorRecord, load_record
    from .posterior import PosteriorResult, SamplerState, read_chain

    record = load_record(folder)
    if not isinstance(record, PosteriorRecord):
        raise FieldError("resume", folder, "not a wbwarp posterior folder (no posterior.json)")
    chain, lp = read_chain(folder / record.chain_file, names)
    if not record.sampler_state:
        raise FieldError("resume", folder, "posterior.json holds no sampler state")
    state = SamplerState.from_dict(record.sampler_state)
    if chain.shape[1] != record.steps:
        raise FieldError("resume", folder, f"{record.chain_file} holds {chain.shape[1]} steps, posterior.json "
                                           f"{record.steps}")
    return PosteriorResult(names, chain, lp, state, record.stop.get("reason", ""), record.checks, {},
                           record.statistics_check, float(record.wall_s or 0.0), record.evaluations)


def versions() -> dict[str, str]:
    """:func:`wbwarp.records.versions` with those of the sampler's packages."""
    from ..records import versions as recorded

    return recorded(extra=SAMPLER_PACKAGES)


def statistics_record(setup: PosteriorSetup) -> dict[str, Any]:
    """The statistics' names, band, labels and the measured values, for the record."""
    from ..metrics.statistics import statistics_of

    targets = setup.problem.targets
    labels = setup.statistics.labels(setup.problem.grid.nx)
    observed = statistics_of({t.lap: t.profile for t in targets}, [t.lap for t in targets], setup.statistics)
    return {"names": list(setup.statistics.names), "shortest_band_mm": setup.statistics.shortest_band_mm,
            "labels": [f"lap{t.lap}:{n}" for t in targets for n in labels], "observed": observed}


@dataclass
class PosteriorOutcome:
    """A sampled posterior: the result, the self-check (known values inside their 90 % intervals;
    None without ``known``), the saltation probability, the marks of the corner plot."""

    setup: PosteriorSetup
    result: PosteriorResult
    start_source: str
    marks: dict[str, dict[str, float]]
    known: dict[str, float] | None = None
    self_check: dict[str, Any] | None = None
    saltation: dict[str, Any] | None = None
    resumed_from: Path | None = None

    def summary_lines(self, folder: object) -> list[str]:
        """What the end of the sampling says: the self-check (if any), then a line of the state, steps,
        acceptance, each parameter's median, 90 % interval, R-hat and ESS, and where the results (``folder``) are."""
        result, lines = self.result, []
        if self.self_check is not None:
            lines.append("synthetic self-check: " + ", ".join(
                f"{n} known {self.known[n]:g} {'inside' if v else 'OUTSIDE'} its 90 % interval"
                for n, v in self.self_check["known_within_90pct"].items())
                + f": {'PASS' if self.self_check['passed'] else 'FAIL'}")
        parts = [f"{n} {s['median']:.5g} (90 %: {s['q05']:.5g}-{s['q95']:.5g}; R-hat {s['r_hat']:.3f}, "
                 f"ESS {s['ess']:.0f})" for n, s in result.summary.items()]
        state = "interrupted" if result.interrupted else f"done ({result.stop_reason})"
        acc = float(result.acceptance.mean()) if result.acceptance.size else float("nan")
        kept = "the finished work is kept" if result.interrupted else "results"
        lines.append(f"wbwarp posterior {state}: {result.steps} steps x {result.chain.shape[0]} walkers in "
                     f"{result.wall_s:.1f} s, acceptance {acc:.2f}; " + ("; ".join(parts) or "too short for a summary "
                     "(it needs 8 steps: 4 after burn-in)") + f"; {kept} in {folder}/")
        return lines

    def record(self, *, synthetic: bool = False, invocation: dict[str, Any] | None = None) -> PosteriorRecord:
        """``posterior.json``."""
        from ..device import device_description
        from ..records import PosteriorRecord
        from .posterior import DIAGNOSTICS

        setup, result = self.setup, self.result
        problem, space, acc = setup.problem, setup.space, result.acceptance
        return PosteriorRecord(
            interrupted=result.interrupted, synthetic=synthetic, known=self.known, self_check=self.self_check,
            parameters=result.summary, sampled=list(space.names), fixed=space.fixed, prior=setup.prior.as_dict(),
            start={"point": setup.start, "source": self.start_source}, steps=result.steps,
            stop={"reason": result.stop_reason, "rule": f"every R-hat < {setup.rhat_max:g} and bulk ESS >= "
                  f"{setup.ess_min:g}, checked every {setup.check_every} steps, else the budget of "
                  f"{setup.max_steps} steps", "diagnostics": DIAGNOSTICS, "burn_in_steps": result.steps // 2},
            acceptance_fraction={"mean": float(acc.mean()) if acc.size else None, "min": float(acc.min()),
                                 "max": float(acc.max())},
            likelihood=LIKELIHOOD, statistics=statistics_record(setup),
            statistics_check=result.statistics_check, sampler=setup.as_dict(), checks=result.checks,
            sampler_state=result.state.as_dict(), chain_file="chain.nc",
            resumed_from=str(self.resumed_from) if self.resumed_from else None, evaluations=result.evaluations,
            start_lap=problem.start_lap,
            targets=[{"file": f, "lap": t.lap} for f, t in zip(problem.target_sources, problem.targets)],
            initial=problem.initial_source, grid=vars(problem.grid), options=problem.options.as_dict(),
            seed=setup.seed, marks=self.marks, saltation=self.saltation, device=device_description(result.device),
            versions=versions(), wall_s=result.wall_s, invocation=invocation)


def run_posterior_study(setup: PosteriorSetup, folder: Path, *, previous: PosteriorResult | None = None,
                        known: dict[str, float] | None = None, marks: dict[str, dict[str, float]] | None = None,
                        start_source: str = "", resumed_from: Path | None = None,
                        on_step: Callable[[int, int, dict], None] | None = None,
                        on_record: Callable[[PosteriorOutcome], None] | None = None) -> PosteriorOutcome:
    """Sample ``setup`` (continuing ``previous``), write ``chain.nc`` into ``folder`` and call
    ``on_record(outcome)`` (e.g. to write the record); ``marks`` (label -> point; default
    :func:`corner_marks`) are kept for the corner plot (:func:`wbwarp.report.posterior_figures.corner_figure`).
    ``known``: the true values of a synthetic problem, checked against the 90 % intervals. A Ctrl-C ends
    the chain at its last step. ``folder`` must exist and hold no ``chain.nc``."""
    from ..output import check_unwritten
    from .posterior import run_posterior, saltation_probability, write_chain

    folder = check_unwritten(folder, ("chain.nc",))
    space = setup.space
    result = run_posterior(setup, previous, on_step)
    marks = corner_marks(setup, known, start_source) if marks is None else marks
    outcome = PosteriorOutcome(setup, result, start_source, marks, known, resumed_from=resumed_from)
    if known is not None and result.summary:
        inside = {n: bool(result.summary[n]["q05"] <= known[n] <= result.summary[n]["q95"]) for n in space.names}
        outcome.self_check = {"known_within_90pct": inside, "passed": all(inside.values())}
    if "L0" in space.names and result.steps >= 2 and not interrupts.requested():  # an extra: skipped after Ctrl-C
        try:
            outcome.saltation = saltation_probability(setup.problem, space, result.kept(), seed=setup.seed)
        except KeyboardInterrupt:
            result.stop_reason = "interrupted"
    with interrupts.held():  # the chain file and its record, kept whole before a Ctrl-C takes effect
        write_chain(folder / "chain.nc", result, {"command": "wbwarp posterior", "parameters": ",".join(space.names)})
        if on_record is not None:
            on_record(outcome)
    return outcome
