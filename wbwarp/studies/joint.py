"""One law across speeds: a joint fit of every speed of a lab folder with a law L0(v).

Per-speed free fits give every speed its own L0 and shared-law names (b, and c where the
model has the slope term): S x (1 + len(shared)) fitted parameters. With L0 and b only,
they are ``wbwarp fit``'s global default (a landscape, then swarms in its best basins), the
fits the speed study reports; with c as well, lockstep PSO as for the laws. A *law* instead
shares b (and c) across speeds and gives the saltation length by the wheel speed v (m/s):

- ``linear``: L0 = a0 + a1 v (a0 in cells, a1 in cells per m/s);
- ``kinetic``: L0 = a0 + a1 v^2, as a kinetic-energy argument would suggest (a1 in cells per (m/s)^2);

2 + len(shared) fitted parameters. The law is searched through the L0 it gives at the
slowest and at the fastest speed (both within the L0 bounds; a monotone law then keeps
every speed's L0 within them), so PSO works in a box of the same scale as the free fits.
All speeds are members of one batch: a particle of the law swarm is S members, one per
speed, each from its own initial surface, and its cost is the sum of the speeds' costs.

Comparison by an information criterion, assuming each speed's spectral residuals at its
n_s independent bins (nx // 2 + 1 one-sided bins per target for direct and weighted,
the band's bins for band and logpsd) are independent Gaussian with an unknown variance of
that speed (maximised out): -2 ln L = sum_s n_s ln(RSS_s / n_s) + const, RSS_s the
speed's sum of squared residuals (the cost itself for direct and weighted, the cost times
n_s for the band means), AIC = -2 ln L + 2 k, BIC = -2 ln L + k ln N with N = sum_s n_s.
The S variances are the same in every model and left out of k.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import interrupts
from ..defaults import PSO, THESIS_TARGET_LAP
from ..errors import FieldError, ref
from ..fit.evaluator import Evaluator
from ..fit.pso import SwarmObjective
from ..fit.space import ParameterSpace
from ..metrics.amplitude import crest_to_trough
from ..metrics.objectives import default_band, uses_band
from ..metrics.spectra import wavelengths_mm
from ..params import check_names
from .candidates import candidate_profiles
from .prediction import check_swarms, write_tables_and_record
from .prediction_defaults import ITERS, LAWS, PARTICLES, SEEDS, SHAREABLE, shared_names
from .restarts import RobustFit, fit_swarms, global_fits
from .speeds import ONSET_MS, StudySetup, build_problems, study_setup

if TYPE_CHECKING:
    from .inputs import RunInputs

FREE = "free"

JUMP_FACTOR = 2.0
"""How many times the largest amplitude below the onset the smallest one above must reach."""


@dataclass(frozen=True)
class LawSpace:
    """A law's search box: L0 at the slowest and at the fastest speed, then the shared names."""

    law: str
    speeds_ms: np.ndarray
    base: ParameterSpace  # names ("L0", *shared), the per-speed space

    @property
    def power(self) -> int:
        return LAWS[self.law]

    @property
    def space(self) -> ParameterSpace:
        """The PSO space: ``L0@slowest``, ``L0@fastest``, then the shared names with their bounds."""
        names = ("L0@slowest", "L0@fastest", *self.base.names[1:])
        lower = np.concatenate([[self.base.lower[0]] * 2, self.base.lower[1:]])
        upper = np.concatenate([[self.base.upper[0]] * 2, self.base.upper[1:]])
        return ParameterSpace(names, lower, upper, self.base.fixed)

    def coefficients(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a0, a1) of each position (P, dims) of :attr:`space`."""
        pos = np.atleast_2d(positions)
        lo, hi = self.speeds_ms.min() ** self.power, self.speeds_ms.max() ** self.power
        a1 = (pos[:, 1] - pos[:, 0]) / (hi - lo)
        return pos[:, 0] - a1 * lo, a1

    def per_speed(self, positions: np.ndarray) -> np.ndarray:
        """Positions (P, dims) of the law -> positions (S, P, 1 + shared) of :attr:`base`, one per speed."""
        pos = np.atleast_2d(positions)
        a0, a1 = self.coefficients(pos)
        l0 = a0[None, :] + a1[None, :] * self.speeds_ms[:, None] ** self.power
        shared = np.broadcast_to(pos[None, :, 2:], (len(self.speeds_ms), *pos[:, 2:].shape))
        return np.concatenate([l0[..., None], shared], axis=-1)


@dataclass(frozen=True)
class JointSetup:
    """The speeds, grid and model of the study, the shared names, the laws and the fit budget."""

    study: StudySetup  # its space: ("L0", *shared), the per-speed free fit
    laws: list[str]
    particles: int
    iters: int
    pso: dict[str, float]
    seeds: list[int]

    def __post_init__(self) -> None:
        check_names("laws", tuple(self.laws), tuple(LAWS), "law")
        check_swarms(self.particles, self.iters, self.pso, self.seeds)

    @property
    def speeds_ms(self) -> np.ndarray:
        return np.array([r.speed_ms for r in self.study.runs])

    @property
    def iterations(self) -> int:
        return (1 + len(self.laws)) * len(self.seeds) * self.iters


MIN_SPEEDS = 3
"""Speeds a law of two coefficients needs (it fits any two speeds' L0 exactly: two would test nothing)."""


def joint_setup(inputs: RunInputs, folder: Path, target_lap: int = THESIS_TARGET_LAP, speeds: list[str] | None = None,
                shared: Sequence[str] | None = None, laws: Sequence[str] = tuple(LAWS),
                bounds: dict[str, tuple[float, float]] | None = None, particles: int = PARTICLES,
                iters: int = ITERS, pso: dict[str, float] | None = None, seeds: Sequence[int] = SEEDS) -> JointSetup:
    """The joint study of the speeds of the lab folder ``folder`` (``speeds``: names such as ``2.08``; None:
    every ``<speed>ms/``, at least :data:`MIN_SPEEDS`), each from its lap ``inputs.start_lap`` surface to
    ``target_lap``: free fits of L0 and the ``shared`` names (None: :func:`~.prediction_defaults.shared_names`)
    within ``bounds``, then each of ``laws``, by swarms of ``particles`` for ``iters`` iterations per seed of
    ``seeds`` (``pso``: their coefficients, default the thesis's). The grid, L0 and b default to the lab's,
    ``inputs.replicas`` None to :data:`~wbwarp.fit.replicas.SEARCH_REPLICAS`; the replicas' noise is seeded by
    the first seed. Every value is checked before the work: the names, swarms and seeds first, then the
    bounds' corners and the largest batch, every speed's ``particles`` x K replicas at once
    (:func:`~.speeds.study_setup` ``together``)."""
    pso = dict(PSO.coefficients) if pso is None else pso
    seeds = check_swarms(particles, iters, pso, seeds)
    check_names("laws", tuple(laws), tuple(LAWS), "law")
    shared = tuple(shared_names() if shared is None else shared)
    if "L0" in shared:
        raise FieldError("shared", "L0", f"L0 follows the law of the speed; share any of {', '.join(SHAREABLE)}")
    shared = check_names("shared", shared, SHAREABLE, "parameter")
    fitted = ("L0", *shared)
    extra = set(bounds or {}) - set(fitted)
    if extra:
        raise FieldError("bounds", None, f"{', '.join(sorted(extra))} is neither L0 nor a {ref('shared')} name")
    study = study_setup(replace(inputs, seed=seeds[0]), folder, target_lap, fitted, bounds, speeds, particles,
                        together=True)
    if len(study.runs) < MIN_SPEEDS:
        raise FieldError("speeds", None, f"a law of two coefficients needs at least {MIN_SPEEDS} speeds, "
                                         f"got {len(study.runs)}")
    return JointSetup(study, list(laws), particles, iters, pso, seeds)


@dataclass
class ModelFit:
    """One model's answer: per speed its parameters and cost, and the fitted-parameter count k."""

    model: str
    k: int
    params: list[dict[str, float]]
    costs: np.ndarray  # (S,)
    fits: list[RobustFit]
    coefficients: dict[str, float] = field(default_factory=dict)


@dataclass
class JointResult:
    models: list[ModelFit]
    rows: list[dict[str, Any]]
    comparison: list[dict[str, Any]]
    onset: dict[str, Any]
    measured: np.ndarray  # (S, nx) target profiles
    predicted: np.ndarray  # (S, models, nx) at the target lap
    interrupted: bool
    evaluations: int


def data_points(objective: str, measured: np.ndarray, dx_mm: float, band: tuple[float, float] | None) -> int:
    """Independent spectral values one target contributes (n_s of the likelihood)."""
    nx = measured.shape[-1]
    if not uses_band(objective):
        return nx // 2 + 1
    lo, hi = band if band is not None else default_band(measured, dx_mm)
    lam = wavelengths_mm(nx, dx_mm)
    return int(np.count_nonzero((lam >= lo) & (lam <= hi)))


def information(costs: np.ndarray, n: np.ndarray, k: int, objective: str) -> dict[str, float]:
    """-2 ln L, AIC and BIC of per-speed costs (S,) with n (S,) data points and k fitted parameters."""
    rss = costs * n if uses_band(objective) else costs
    m2ll = float(np.sum(n * np.log(rss / n)))
    total = int(np.sum(n))
    return {"minus_2_log_likelihood": m2ll, "aic": m2ll + 2 * k, "bic": m2ll + k * np.log(total), "n": total}


def onset_answer(speeds_ms: np.ndarray, amplitudes: dict[str, np.ndarray]) -> dict[str, Any]:
    """Does each source show the onset between 1.03 and 1.29 m/s?

    Per source (``data``, ``free``, each law): the mean amplitude (mm) at or below 1.03 and
    at or above 1.29 m/s, their ratio, and ``jump``: the smallest amplitude above is at
    least :data:`JUMP_FACTOR` times the largest one below (a step, not any increase). A
    model *reproduces* the onset when it has the jump and its ratio is at least half the
    measured ratio.
    """
    below, above = speeds_ms <= ONSET_MS[0], speeds_ms >= ONSET_MS[1]
    out: dict[str, Any] = {"criterion": f"the smallest amplitude above the onset is at least {JUMP_FACTOR:g} times the "
                                        "largest below, and the ratio mean(above)/mean(below) is at least half the "
                                        "measured one"}
    for source, amp in amplitudes.items():
        ok = below.any() and above.any() and np.all(np.isfinite(amp))
        lo = float(np.mean(amp[below])) if ok else float("nan")
        hi = float(np.mean(amp[above])) if ok else float("nan")
        out[source] = {"below_mm": lo, "above_mm": hi, "ratio": hi / lo if ok and lo > 0 else float("nan"),
                       "jump": bool(ok and amp[above].min() >= JUMP_FACTOR * amp[below].max())}
    measured = out.get("data", {}).get("ratio", float("nan"))
    for source in amplitudes:
        if source != "data":
            s = out[source]
            s["reproduces_onset"] = bool(s["jump"] and np.isfinite(measured) and s["ratio"] >= 0.5 * measured)
    return out


def run_joint(setup: JointSetup, on_iteration: Callable[[int, list[float]], None] | None = None) -> JointResult:
    """Free per-speed fits (the global default of ``wbwarp fit`` for L0, b; :func:`fit_swarms` with more
    fitted names) and every law (:func:`fit_swarms`); then costs, information criteria and amplitudes."""
    study = setup.study
    problems = build_problems(study)
    evaluator = Evaluator(problems, device=study.device)
    objective = SwarmObjective(evaluator, study.space)
    speeds = setup.speeds_ms
    s_count = len(study.runs)
    done = 0

    def progress(offset: int) -> Callable[[int, list[float]], None]:
        return lambda i, best: on_iteration(offset + i, best) if on_iteration is not None else None

    if study.space.dims <= 2:
        free = global_fits(evaluator, study.space, setup.seeds, setup.iters, progress(done))
    else:
        free = fit_swarms(objective, s_count, study.space, setup.particles, setup.iters, setup.pso, setup.seeds,
                          progress(done))
    done += len(setup.seeds) * setup.iters
    models = [ModelFit(FREE, s_count * study.space.dims, [study.space.full(f.position) for f in free],
                       np.array([f.cost for f in free]), free)]
    interrupted = free[0].interrupted
    for law in setup.laws:
        if interrupted:
            break
        ls = LawSpace(law, speeds, study.space)

        def evaluate(positions: np.ndarray, ls: LawSpace = ls) -> np.ndarray:
            return objective(ls.per_speed(positions[0])).sum(axis=0)[None, :]

        fit = fit_swarms(evaluate, 1, ls.space, setup.particles, setup.iters, setup.pso, setup.seeds, progress(done))[0]
        done += len(setup.seeds) * setup.iters
        interrupted = fit.interrupted
        per = ls.per_speed(fit.position[None])  # (S, 1, dims)
        costs = objective(per)[:, 0]
        a0, a1 = ls.coefficients(fit.position[None])
        models.append(ModelFit(law, ls.space.dims, [study.space.full(p[0]) for p in per], costs, [fit],
                               {"a0": float(a0[0]), "a1": float(a1[0]), "power": ls.power}))
    measured = np.stack([p.targets[0].profile for p in problems])
    predicted = np.full((s_count, len(models), measured.shape[1]), np.nan)
    if not (interrupted or interrupts.requested()):  # interrupted: the fits are kept, nothing more is run
        try:
            profiles = candidate_profiles(evaluator, [[m.params[s] for m in models] for s in range(s_count)])
            predicted = profiles[study.target_lap]
        except KeyboardInterrupt:
            interrupted = True
    amp_data = np.asarray(crest_to_trough(measured, study.dx_mm))
    amp = {m.model: np.asarray(crest_to_trough(predicted[:, j], study.dx_mm)) for j, m in enumerate(models)}
    n = np.array([data_points(study.objective, measured[s], study.dx_mm, study.band) for s in range(s_count)])
    comparison = [{"model": m.model, "k": m.k, "total_cost": float(m.costs.sum()), **m.coefficients,
                   **information(m.costs, n, m.k, study.objective)} for m in models]
    best_aic = min(c["aic"] for c in comparison)
    best_bic = min(c["bic"] for c in comparison)
    for c in comparison:
        c["delta_aic"], c["delta_bic"] = c["aic"] - best_aic, c["bic"] - best_bic
    rows = []
    for s, run in enumerate(study.runs):
        row: dict[str, Any] = {"speed": run.name, "speed_ms": run.speed_ms, "amplitude_data_mm": float(amp_data[s]),
                               "data_points": int(n[s])}
        for m in models:
            row |= {f"{m.model}_{k}": v for k, v in m.params[s].items() if k in study.space.names}
            row |= {f"{m.model}_cost": float(m.costs[s]), f"{m.model}_amplitude_mm": float(amp[m.model][s])}
        rows.append(row)
    onset = onset_answer(speeds, {"data": amp_data, **amp})
    evaluations = sum(f.evaluations for m in models for f in m.fits)
    return JointResult(models, rows, comparison, onset, measured, predicted, interrupted, evaluations)


def _fmt(v: float) -> str:
    return f"{v:.4g}" if np.isfinite(v) else "-"


def table_models(result: JointResult, objective: str) -> str:
    """Table (c), markdown: free fits against each law by total cost, k, AIC and BIC; then the onset."""
    lines = [f"| model | k | total cost ({objective}) | N | -2 ln L | AIC | dAIC | BIC | dBIC | law |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for c in result.comparison:
        law = (f"L0 = {c['a0']:.4g} + {c['a1']:.4g} v^{c['power']}" if "a0" in c else "each speed its own")
        lines.append(f"| {c['model']} | {c['k']} | {_fmt(c['total_cost'])} | {c['n']} | "
                     f"{_fmt(c['minus_2_log_likelihood'])} | {_fmt(c['aic'])} | {_fmt(c['delta_aic'])} | "
                     f"{_fmt(c['bic'])} | {_fmt(c['delta_bic'])} | {law} |")
    lines += ["", f"Onset ({ONSET_MS[0]}-{ONSET_MS[1]} m/s), crest-to-trough amplitude at the target lap: "
              + result.onset["criterion"] + ".", "",
              "| source | mean below (mm) | mean above (mm) | ratio | jump | reproduces onset |", "|---|---|---|---|---|---|"]
    for source, s in result.onset.items():
        if isinstance(s, dict):
            lines.append(f"| {source} | {_fmt(s['below_mm'])} | {_fmt(s['above_mm'])} | {_fmt(s['ratio'])} | "
                         f"{s['jump']} | {s.get('reproduces_onset', '-')} |")
    return "\n".join(lines)


def table_speeds(result: JointResult) -> str:
    """Per speed, markdown: the free fit and each law's L0, b, cost and amplitude, against the data's amplitude."""
    models = [m.model for m in result.models]
    head = " | ".join(f"{m} L0 | {m} b | {m} cost | {m} amp" for m in models)
    lines = [f"| speed | data amp (mm) | {head} |", "|---" * (2 + 4 * len(models)) + "|"]
    for r in result.rows:
        cells = " | ".join(f"{_fmt(r[f'{m}_L0'])} | {_fmt(r.get(f'{m}_b', np.nan))} | {_fmt(r[f'{m}_cost'])} | "
                           f"{_fmt(r[f'{m}_amplitude_mm'])}" for m in models)
        lines.append(f"| {r['speed']} | {_fmt(r['amplitude_data_mm'])} | {cells} |")
    return "\n".join(lines)


def joint_tables(setup: JointSetup, result: JointResult) -> str:
    """``tables.md``: the models compared, then the per-speed table."""
    s = setup.study
    return (f"### Per-speed free fits against laws across speeds (lap {s.start_lap} -> {s.target_lap}, "
            f"objective {s.objective})\n\n{table_models(result, s.objective)}\n\n### Per speed\n\n"
            f"{table_speeds(result)}\n")


def joint_record(setup: JointSetup, result: JointResult, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """``joint.json`` (without what every record adds: versions, evaluations, wall time, invocation)."""
    from ..device import device_description, resolve_device

    s = setup.study
    return {
        "command": "joint",
        "interrupted": result.interrupted,
        "options": options or {},
        "speeds": [{"speed": r.name, "speed_ms": r.speed_ms, "initial": r.initial, "target": r.target} for r in s.runs],
        "start_lap": s.start_lap,
        "target_lap": s.target_lap,
        "objective": s.objective,
        "shared": list(s.space.names[1:]),
        "laws": setup.laws,
        "models": [m.model for m in result.models],
        "bounds": s.space.bounds,
        "fixed": s.space.fixed,
        "fit_budget": {"particles": setup.particles, "iters": setup.iters, "seeds": setup.seeds, "pso": setup.pso,
                       "strategy": "laws: lockstep PSO per seed, best of seeds, then the pure-creep point b = 0",
                       "free": ("the global default of wbwarp fit per seed (landscape, then swarms in its best basins), "
                                "best of seeds" if s.space.dims <= 2 else "as the laws")},
        "fits": {m.model: [{"source": f.source, "seed_costs": f.seed_costs, "pure_creep_cost": f.pure_creep_cost}
                           for f in m.fits] for m in result.models},
        "grid": {"nx": s.nx, "ny": s.ny, "dx_mm": s.dx_mm},
        "model_options": s.options.as_dict(),
        "rows": result.rows,
        "comparison": result.comparison,
        "likelihood": "per speed, independent Gaussian residuals at each independent spectral bin with that speed's "
                      "own unknown variance (maximised out): -2 ln L = sum_s n_s ln(RSS_s / n_s); AIC = -2 ln L + 2k, "
                      "BIC = -2 ln L + k ln N, N = sum_s n_s; k counts fitted model parameters only",
        "onset": result.onset,
        "device": device_description(resolve_device(s.device)),
    }


def write_joint(folder: Path, setup: JointSetup, result: JointResult, wall_s: float,
                options: dict[str, Any] | None = None, invocation: dict[str, Any] | None = None
                ) -> tuple[str, dict[str, Any]]:
    """``joint.csv``, ``models.csv``, ``profiles.npz`` and ``tables.md`` into ``folder``; the tables' text and
    the record, stamped (:func:`~.prediction.write_tables_and_record`: ``wall_s`` in s, the command line's
    ``options`` and ``invocation``), for the caller to write as ``joint.json``; ``folder`` must exist and hold none of the four."""
    from ..output import check_unwritten
    from ..tables import write_rows

    folder = check_unwritten(folder, ("joint.csv", "models.csv", "profiles.npz", "tables.md"))
    tables = joint_tables(setup, result)
    with interrupts.held():  # the files whole before a Ctrl-C takes effect
        write_rows(folder / "joint.csv", result.rows)
        write_rows(folder / "models.csv", result.comparison)
        np.savez(folder / "profiles.npz", measured=result.measured, predicted=result.predicted)
        return tables, write_tables_and_record(folder, tables, joint_record(setup, result, options),
                                               result.evaluations, wall_s, invocation)
