"""The posterior of the model's parameters by synthetic likelihood, sampled with emcee.

:func:`run_posterior` samples the log-posterior of :class:`~wbwarp.fit.synthetic_likelihood.LogPosterior`
(a flat prior plus Wood's synthetic log-likelihood) with emcee's affine-invariant ensemble
sampler, ``vectorize=True``: each half-step's walkers x K replicas are one batch of the
evaluator. The walkers start in a small normal ball about :attr:`PosteriorSetup.start`
(sd ``ball`` x the prior's width per parameter, redrawn inside the prior).

Stopping: every ``check_every`` steps the second half of the chain (the first half is
discarded as burn-in) is diagnosed by ArviZ, each walker taken as a chain: the
rank-normalised split R-hat (:func:`arviz.rhat`, which splits each walker's half-chain in
two) and the bulk effective sample size (:func:`arviz.ess`). The chain stops when every
parameter has R-hat < ``rhat_max`` and ESS >= ``ess_min``, or at ``max_steps``. Walkers of
one ensemble are not independent chains, so these are the usual, somewhat optimistic,
reading of an emcee run; emcee's integrated autocorrelation time is reported beside them.

Determinism and resume: emcee's generator is seeded from ``seed`` (a ``RandomState``
state carried in :class:`SamplerState`), the start ball from its own stream, and the
replicas of evaluation n from (``seed``, n) (:func:`~wbwarp.fit.synthetic_likelihood.call_seed`).
A run continued from its :class:`SamplerState` and chain (:func:`run_posterior` with
``previous``) gives the same chain, bit for bit, as one uninterrupted run.
"""

from __future__ import annotations

import io
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import interrupts
from ..errors import FieldError, InputError
from ..fit.problem import Problem
from ..fit.replicas import REPLICA_NOISE_MM
from ..fit.space import ParameterSpace
from ..fit.synthetic_likelihood import (
    FlatPrior,
    LogPosterior,
    SyntheticLikelihood,
    ensemble_checks,
    loglik_spread,
)
from ..metrics.statistics import SummaryStatistics
from ..output import write_bytes_atomic

_BALL_STREAM = 0x62616C6C
_CHECK_STREAM = 0x636865636B

QUANTILES = {"q05": 0.05, "q16": 0.16, "median": 0.5, "q84": 0.84, "q95": 0.95}
"""The reported quantiles of each parameter's marginal posterior."""

DIAGNOSTICS = ("ArviZ over the second half of the chain (first half discarded as burn-in), each emcee walker "
               "taken as a chain: arviz.rhat (rank-normalised split R-hat) and arviz.ess (bulk)")


MOVES = {"stretch": "emcee StretchMove (a = 2), emcee's default",
         "de": "emcee DEMove 80 % + DESnookerMove 20 % (differential evolution; for multimodal or sticky posteriors)"}
"""The proposal moves, by name."""


def _moves(name: str):
    import emcee

    if name == "de":
        return [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]
    return None


def _arviz():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz

    return arviz


def _inference_data(**groups):
    """``arviz.from_dict`` of arrays (walkers, steps), without its warning that a short chain
    (fewer steps than walkers) may have its axes swapped: ours never are."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="More chains", category=UserWarning)
        return _arviz().from_dict(**groups)


@dataclass(frozen=True)
class PosteriorSetup:
    """What to sample and how.

    ``problem``: initial surface and targets; ``space``: the sampled parameters (names,
    bounds) and the fixed rest; ``start``: the ball's centre {name: value}; ``prior``:
    default flat over ``space``'s bounds; ``statistics``; ``replicas`` K per evaluation and
    their ``noise_mm`` (mm); ``walkers`` (even, >= 2 x parameters); ``max_steps`` (the step
    budget); ``check_every`` steps between convergence checks; ``rhat_max`` / ``ess_min``:
    the stop rule; ``ball``: start sd as a fraction of the prior's width; ``seed``;
    ``device``; ``check_repeats``: ensembles of K at the start point for the statistics'
    checks.
    """

    problem: Problem
    space: ParameterSpace
    start: dict[str, float]
    prior: FlatPrior | None = None
    statistics: SummaryStatistics = field(default_factory=SummaryStatistics)
    replicas: int = 32
    noise_mm: float = REPLICA_NOISE_MM
    walkers: int = 16
    max_steps: int = 2000
    check_every: int = 100
    rhat_max: float = 1.01
    ess_min: float = 400.0
    ball: float = 0.01
    seed: int = 0
    device: str = "auto"
    check_repeats: int = 8
    moves: str = "stretch"

    def __post_init__(self) -> None:
        if self.prior is None:
            object.__setattr__(self, "prior", FlatPrior.of(self.space))
        if self.moves not in MOVES:
            raise FieldError("moves", self.moves, f"must be one of {', '.join(MOVES)}")
        ndim = self.space.dims
        if self.walkers < 2 * ndim or self.walkers % 2:
            raise FieldError("walkers", self.walkers, f"must be even and >= {2 * ndim} (twice the sampled parameters)")
        for name, value, rule in (("replicas", self.replicas, self.replicas >= 2),
                                  ("max_steps", self.max_steps, self.max_steps >= 1),
                                  ("check_every", self.check_every, self.check_every >= 2),
                                  ("check_repeats", self.check_repeats, self.check_repeats >= 2),
                                  ("ball", self.ball, 0 < self.ball <= 1),
                                  ("rhat_max", self.rhat_max, self.rhat_max > 1),
                                  ("ess_min", self.ess_min, self.ess_min > 0)):
            if not rule:
                raise FieldError(name, value, {"replicas": "must be >= 2 (a covariance needs two replicas)",
                                               "max_steps": "must be >= 1", "check_every": "must be >= 2",
                                               "check_repeats": "must be >= 2", "ball": "must lie in (0, 1]",
                                               "rhat_max": "must be > 1", "ess_min": "must be > 0"}[name])
        missing = [n for n in self.space.names if n not in self.start]
        if missing:
            raise FieldError("start", None, f"no value for {', '.join(missing)}")
        centre = np.array([self.start[n] for n in self.space.names])
        if not self.prior.contains(centre[None])[0]:
            raise FieldError("start", ", ".join(f"{n}={self.start[n]:g}" for n in self.space.names),
                             f"lies outside the prior ({self.prior.as_dict()['bounds']})")

    def as_dict(self) -> dict[str, object]:
        """The sampler's settings, for the record."""
        return {"walkers": self.walkers, "max_steps": self.max_steps, "check_every": self.check_every,
                "rhat_max": self.rhat_max, "ess_min": self.ess_min, "ball": self.ball, "seed": self.seed,
                "replicas": {"count": self.replicas, "noise_mm": self.noise_mm,
                             "per_evaluation": "fresh: evaluation n uses seed SeedSequence([seed, stream, n])"},
                "check_repeats": self.check_repeats, "start": dict(self.start),
                "moves": MOVES[self.moves]}


@dataclass
class SamplerState:
    """What continuing a chain needs beyond the chain itself: emcee's generator state (a
    ``RandomState.get_state()`` tuple), the evaluations made and each walker's accepted moves."""

    random_state: tuple
    calls: int
    accepted: np.ndarray

    def as_dict(self) -> dict[str, object]:
        name, key, pos, has_gauss, cached = self.random_state
        return {"random_state": {"bit_generator": name, "key": np.asarray(key).tolist(), "pos": int(pos),
                                 "has_gauss": int(has_gauss), "cached_gaussian": float(cached)},
                "calls": self.calls, "accepted": np.asarray(self.accepted).tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> SamplerState:
        rs = data["random_state"]
        state = (rs["bit_generator"], np.asarray(rs["key"], dtype=np.uint32), int(rs["pos"]), int(rs["has_gauss"]),
                 float(rs["cached_gaussian"]))
        return cls(state, int(data["calls"]), np.asarray(data["accepted"], dtype=np.int64))


@dataclass
class PosteriorResult:
    """A chain (walkers, steps, ndim), its log-posterior (walkers, steps), the state to
    continue it, why it stopped, the convergence checks made, and the summary."""

    names: tuple[str, ...]
    chain: np.ndarray
    log_prob: np.ndarray
    state: SamplerState
    stop_reason: str
    checks: list[dict] = field(default_factory=list)
    summary: dict[str, dict[str, float]] = field(default_factory=dict)
    statistics_check: dict | None = None
    wall_s: float = 0.0
    evaluations: int = 0
    """Model runs (members: positions x replicas), the start point's checks included."""
    device: str = "cpu"

    @property
    def steps(self) -> int:
        return int(self.chain.shape[1])

    @property
    def acceptance(self) -> np.ndarray:
        """Accepted fraction of each walker's moves."""
        return self.state.accepted / max(self.steps, 1)

    @property
    def interrupted(self) -> bool:
        return self.stop_reason == "interrupted"

    def kept(self) -> np.ndarray:
        """The samples after burn-in (the second half), flattened: (walkers * (steps - steps // 2), ndim)."""
        return self.chain[:, self.steps // 2:].reshape(-1, self.chain.shape[2])


def diagnose(chain: np.ndarray, names: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """Per parameter, over the second half of ``chain`` (walkers, steps, ndim): the quantiles of
    :data:`QUANTILES`, ArviZ's R-hat and bulk ESS, and emcee's integrated autocorrelation time (steps)."""
    import emcee

    az = _arviz()
    half = chain[:, chain.shape[1] // 2:]
    out: dict[str, dict[str, float]] = {}
    if half.shape[1] < 4:
        return out
    idata = _inference_data(posterior={n: half[:, :, j] for j, n in enumerate(names)})
    rhat = az.rhat(idata)
    ess = az.ess(idata, method="bulk")
    with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tau = emcee.autocorr.integrated_time(np.swapaxes(half, 0, 1), tol=0)
    for j, n in enumerate(names):
        values = half[:, :, j].ravel()
        out[n] = {q: float(np.quantile(values, p)) for q, p in QUANTILES.items()}
        out[n].update(mean=float(values.mean()), sd=float(values.std(ddof=1)), r_hat=float(rhat[n].item()),
                      ess=float(ess[n].item()), autocorr_steps=float(tau[j]))
    return out


def converged(summary: dict[str, dict[str, float]], rhat_max: float, ess_min: float) -> bool:
    """Whether every parameter has R-hat < ``rhat_max`` and ESS >= ``ess_min``."""
    return bool(summary) and all(v["r_hat"] is not None and v["ess"] is not None and np.isfinite(v["r_hat"])
                                 and v["r_hat"] < rhat_max and v["ess"] >= ess_min for v in summary.values())


def start_ball(setup: PosteriorSetup) -> np.ndarray:
    """Walker positions (walkers, ndim): normal about the start, sd ``ball`` x prior width, redrawn until inside."""
    prior = setup.prior
    centre = np.array([setup.start[n] for n in setup.space.names], dtype=np.float64)
    sd = setup.ball * (prior.upper - prior.lower)
    rng = np.random.default_rng(np.random.SeedSequence([setup.seed, _BALL_STREAM]))
    out = np.empty((setup.walkers, centre.size))
    for w in range(setup.walkers):
        for _ in range(1000):
            p = centre + sd * rng.standard_normal(centre.size)
            if prior.contains(p[None])[0]:
                break
        else:
            p = np.clip(centre, prior.lower, prior.upper)
        out[w] = p
    return out


def likelihood_of(setup: PosteriorSetup, calls: int = 0) -> SyntheticLikelihood:
    return SyntheticLikelihood(setup.problem, setup.space, setup.statistics, setup.replicas, setup.noise_mm,
                               setup.seed, setup.device, calls=calls)


def check_statistics(setup: PosteriorSetup, likelihood: SyntheticLikelihood) -> dict:
    """:func:`~wbwarp.fit.synthetic_likelihood.ensemble_checks` at the start point, on
    ``check_repeats`` ensembles of K replicas from their own seed (one batch)."""
    seed = int(np.random.SeedSequence([setup.seed, _CHECK_STREAM]).generate_state(1)[0])
    centre = [setup.start[n] for n in setup.space.names]
    sims, ll = loglik_spread(likelihood, centre, setup.check_repeats, seed)
    out = ensemble_checks(sims, ll, likelihood.labels(), setup.replicas)
    out["at"] = dict(setup.start)
    return out


def run_posterior(setup: PosteriorSetup, previous: PosteriorResult | None = None,
                  on_step: Callable[[int, int, dict], None] | None = None) -> PosteriorResult:
    """Sample the posterior of ``setup`` (see the module docstring), or continue ``previous``.

    ``on_step(done, budget, info)`` is called after every step (``info``: acceptance so far
    and the last check). Ctrl-C (``KeyboardInterrupt``) ends the chain at its last complete
    step with stop reason ``interrupted``.
    """
    import emcee

    names = setup.space.names
    ndim = len(names)
    t0 = time.perf_counter()
    likelihood = likelihood_of(setup, previous.state.calls if previous else 0)
    log_post = LogPosterior(setup.prior, likelihood)
    statistics_check = previous.statistics_check if previous else check_statistics(setup, likelihood)
    sampler = emcee.EnsembleSampler(setup.walkers, ndim, log_post, moves=_moves(setup.moves), vectorize=True)
    if previous is not None:
        if previous.chain.shape[0] != setup.walkers or previous.chain.shape[2] != ndim:
            raise FieldError("resume", None, f"the chain has {previous.chain.shape[0]} walkers of {previous.chain.shape[2]} "
                             f"parameters, this run {setup.walkers} of {ndim}")
        state = emcee.State(previous.chain[:, -1].copy(), log_prob=previous.log_prob[:, -1].copy(),
                            random_state=previous.state.random_state)
        chain, lp = [previous.chain], [previous.log_prob]
        accepted0 = previous.state.accepted.copy()
        checks = list(previous.checks)
        done = previous.steps
    else:
        seed32 = int(np.random.SeedSequence([setup.seed]).generate_state(1)[0])
        state = emcee.State(start_ball(setup), random_state=np.random.RandomState(seed32).get_state())
        chain, lp, accepted0, checks, done = [], [], np.zeros(setup.walkers, dtype=np.int64), [], 0
    last = SamplerState(state.random_state, likelihood.calls, accepted0.copy())
    steps_c, lp_c = [], []
    reason = "step budget"
    summary: dict[str, dict[str, float]] = checks[-1]["summary"] if checks else {}
    if previous is not None and converged(summary, setup.rhat_max, setup.ess_min):
        reason = "converged"
    remaining = 0 if reason == "converged" else setup.max_steps - done
    try:
        if remaining > 0:
            it = sampler.sample(state, iterations=remaining, skip_initial_state_check=previous is not None)
            for st in it:
                steps_c.append(st.coords.copy())
                lp_c.append(st.log_prob.copy())
                done += 1
                last = SamplerState(st.random_state, likelihood.calls,
                                    accepted0 + np.asarray(sampler.backend.accepted, dtype=np.int64))
                if done % setup.check_every == 0:
                    full = np.concatenate(chain + [np.stack(steps_c, axis=1)], axis=1)
                    summary = diagnose(full, names)
                    checks.append({"step": done, "summary": summary})
                    if converged(summary, setup.rhat_max, setup.ess_min):
                        reason = "converged"
                if on_step is not None:
                    on_step(done, setup.max_steps, {"acceptance": float(np.mean(last.accepted) / max(done, 1)),
                                                    "check": checks[-1] if checks else None})
                if reason == "converged":
                    break
                if interrupts.requested():  # a Ctrl-C held during the step's likelihood: the step is whole
                    reason = "interrupted"
                    break
    except KeyboardInterrupt:
        reason = "interrupted"
    with interrupts.held(reraise=False):  # the chain is finished: a Ctrl-C now only marks it interrupted
        if steps_c:
            chain.append(np.stack(steps_c, axis=1))
            lp.append(np.stack(lp_c, axis=1))
        full = np.concatenate(chain, axis=1) if chain else np.empty((setup.walkers, 0, ndim))
        full_lp = np.concatenate(lp, axis=1) if lp else np.empty((setup.walkers, 0))
        result = PosteriorResult(names, full, full_lp, last, reason, checks, {}, statistics_check,
                                 (previous.wall_s if previous else 0.0) + time.perf_counter() - t0,
                                 (previous.evaluations if previous else 0) + likelihood.members,
                                 likelihood.evaluator.device_used)
        result.summary = diagnose(full, names)
    if interrupts.requested():
        result.stop_reason = "interrupted"
    return result


def write_chain(path: Path, result: PosteriorResult, attrs: dict[str, str | float | int]) -> None:
    """The chain as an ArviZ InferenceData netCDF file: group ``posterior`` (chain = walker,
    draw = step) and ``sample_stats`` (``lp``: the log-posterior; the log-likelihood
    estimate plus the log prior). Made in memory, then written whole
    (:func:`~wbwarp.output.write_bytes_atomic`): HDF5 does not survive a write that fails on
    disk (a full disk or ``ulimit -f`` ended the process in a segmentation fault)."""
    idata = _inference_data(posterior={n: result.chain[:, :, j] for j, n in enumerate(result.names)},
                            sample_stats={"lp": result.log_prob}, attrs=dict(attrs))
    write_bytes_atomic(path, _netcdf_bytes(idata))


def _netcdf_bytes(idata) -> bytes:
    """``idata`` laid out as ``InferenceData.to_netcdf`` lays it out (its attributes at the root, each
    group zlib-compressed), in memory."""
    import xarray as xr

    buffer = io.BytesIO()
    mode = "w"
    if idata.attrs:
        xr.Dataset(attrs=idata.attrs).to_netcdf(buffer, mode=mode, engine="h5netcdf", group="/")
        mode = "a"
    for group in idata.groups():
        data = idata[group]
        encoding = {name: {"zlib": True} for name, values in data.variables.items() if values.dtype.kind in "biufcS"}
        data.to_netcdf(buffer, mode=mode, engine="h5netcdf", group=f"/{group}", encoding=encoding)
        mode = "a"
    return buffer.getvalue()


def read_chain(path: Path, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(chain (walkers, steps, ndim), log_prob (walkers, steps)) from :func:`write_chain`'s file."""
    az = _arviz()
    try:
        idata = az.from_netcdf(str(path))
        chain = np.stack([idata.posterior[n].values for n in names], axis=-1)
        lp = idata.sample_stats["lp"].values
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the chain ({exc})") from None
    return np.asarray(chain, dtype=np.float64), np.asarray(lp, dtype=np.float64)


SALTATION_RULE = ("share of posterior draws whose clamp cuts fewer than half of the jumps (wbwarp.fit.clamp: "
                  "jumps L = L0 + b h < 0 over every cell and lap of the unperturbed run)")


def saltation_probability(problem: Problem, space: ParameterSpace, samples: np.ndarray, draws: int = 64,
                          seed: int = 0) -> dict[str, object]:
    """The posterior probability that saltation is active, from ``draws`` samples (n, ndim)
    drawn without replacement (seeded): see :data:`SALTATION_RULE`."""
    from ..fit.clamp import clamp_fraction

    if samples.shape[0] == 0:
        return {"probability": None, "draws": 0, "rule": SALTATION_RULE}
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x73616C74]))
    pick = rng.choice(samples.shape[0], size=min(draws, samples.shape[0]), replace=False)
    fraction = clamp_fraction(problem, space.to_params(samples[pick]))
    return {"probability": float(np.mean(fraction < 0.5)), "draws": int(pick.size),
            "clamp_fraction_median": float(np.median(fraction)),
            "clamp_fraction_q05_q95": [float(np.quantile(fraction, 0.05)), float(np.quantile(fraction, 0.95))],
            "rule": SALTATION_RULE}
