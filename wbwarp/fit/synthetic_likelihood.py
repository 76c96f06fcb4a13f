"""The synthetic likelihood of measured profiles under the model (Wood 2010, Nature 466).

The likelihood of a chaotic model's raw profile is as jagged as its single-run cost. Wood's
synthetic likelihood reduces data and simulations to phase-insensitive statistics s
(:mod:`wbwarp.metrics.statistics`): at parameters theta, K replicas (the measured initial
surface plus independent noise, :mod:`wbwarp.fit.replicas`) are run, their statistics'
mean mu and covariance Sigma estimated, and the log synthetic likelihood is the normal
log-density of the measured s under (mu, Sigma).

- **Covariance.** With K replicas of d statistics the sample covariance is noisy (and
  singular for K <= d). Sigma is shrunk by Ledoit and Wolf (2004): the replicas are
  standardised (each statistic by its mean and sd), their correlation matrix R is shrunk
  towards the identity, R* = (1 - lambda) R + lambda I with lambda the Ledoit-Wolf
  intensity (:func:`ledoit_wolf`), and Sigma = diag(sd) R* diag(sd) with the unbiased sd.
  This always gives a positive definite Sigma when every sd > 0.
- **Fresh replicas per evaluation.** Each call draws its K noise fields from a seed that
  is a pure function of (``seed``, call number), so the estimate at theta is a random
  draw, as in Price et al. (2018, "Bayesian synthetic likelihood"); an MCMC keeps the
  estimate of its current state. Common random numbers (one ensemble for every theta)
  would make the surface deterministic but tie the posterior to one noise draw.
- **Degenerate points.** Where a replica's statistic is not finite (a flat profile has no
  crest; a band without power) or a statistic does not vary across replicas, the
  log-likelihood is -inf.
- **Prior.** :class:`FlatPrior` is uniform over a box (default: the fit's default bounds,
  :func:`wbwarp.defaults.default_bounds`); outside it the log-posterior is -inf and nothing
  is simulated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .. import interrupts
from ..metrics.statistics import SummaryStatistics, statistics_of
from .evaluator import Evaluator
from .problem import Problem
from .replicas import Replicas
from .space import ParameterSpace

_CALL_STREAM = 0x73796E6C696B
"""Spawn key of the per-call replica seeds."""


def ledoit_wolf(y: np.ndarray) -> np.ndarray:
    """Ledoit-Wolf shrinkage intensities (...,) in [0, 1] of samples y (..., K, d), each
    centred over K: lambda = min(beta, delta) / delta with S = y^T y / K,
    m = tr S / d, delta = ||S - m I||_F^2 / d, beta = (sum_i ||y_i||^4 - K ||S||_F^2) / (K^2 d)."""
    k, d = y.shape[-2], y.shape[-1]
    s = np.einsum("...ki,...kj->...ij", y, y) / k
    m = np.trace(s, axis1=-2, axis2=-1) / d
    eye = np.eye(d)
    delta = np.sum((s - m[..., None, None] * eye) ** 2, axis=(-2, -1)) / d
    norms = np.sum(y ** 2, axis=-1)
    beta = (np.sum(norms ** 2, axis=-1) - k * np.sum(s ** 2, axis=(-2, -1))) / (k ** 2 * d)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.where(delta > 0, np.minimum(beta, delta) / delta, 1.0)
    return np.clip(lam, 0.0, 1.0)


@dataclass(frozen=True)
class Moments:
    """Mean (..., d), shrunk covariance (..., d, d) and shrinkage intensity (...) of K replicas' statistics."""

    mean: np.ndarray
    cov: np.ndarray
    shrinkage: np.ndarray

    @classmethod
    def of(cls, sims: np.ndarray, shrink: bool = True) -> Moments:
        """From statistics (..., K, d) of K >= 2 replicas (see the module docstring)."""
        x = np.asarray(sims, dtype=np.float64)
        mean = x.mean(axis=-2)
        sd = x.std(axis=-2, ddof=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            y = (x - mean[..., None, :]) / x.std(axis=-2, ddof=0)[..., None, :]
        k, d = x.shape[-2], x.shape[-1]
        r = np.einsum("...ki,...kj->...ij", y, y) / k
        lam = ledoit_wolf(y) if shrink else np.zeros(x.shape[:-2])
        r = (1.0 - lam[..., None, None]) * r + lam[..., None, None] * np.eye(d)
        return cls(mean, sd[..., :, None] * r * sd[..., None, :], lam)

    def log_density(self, s: np.ndarray) -> np.ndarray:
        """Normal log-density (...) of observed statistics ``s`` (d,); -inf where Sigma is
        not positive definite or not finite."""
        d = self.mean.shape[-1]
        out = np.full(self.mean.shape[:-1], -np.inf)
        ok = np.all(np.isfinite(self.cov), axis=(-2, -1)) & np.all(np.isfinite(self.mean), axis=-1)
        for idx in zip(*np.nonzero(ok)) if ok.ndim else ([()] if ok else []):
            try:
                chol = np.linalg.cholesky(self.cov[idx])
            except np.linalg.LinAlgError:
                continue
            r = np.linalg.solve(chol, s - self.mean[idx])
            out[idx] = -0.5 * (r @ r) - np.log(np.diag(chol)).sum() - 0.5 * d * np.log(2 * np.pi)
        return out


@dataclass(frozen=True)
class FlatPrior:
    """Uniform over the box ``lower`` .. ``upper`` (ndim,) of the parameters ``names``."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def of(cls, space: ParameterSpace) -> FlatPrior:
        return cls(space.names, np.asarray(space.lower, float), np.asarray(space.upper, float))

    def contains(self, positions: np.ndarray) -> np.ndarray:
        """Whether each position (n, ndim) lies inside the box (closed)."""
        p = np.atleast_2d(positions)
        return np.all((p >= self.lower) & (p <= self.upper) & np.isfinite(p), axis=1)

    def log_prob(self, positions: np.ndarray) -> np.ndarray:
        """log prior (n,): -log(volume) inside, -inf outside."""
        return np.where(self.contains(positions), -np.sum(np.log(self.upper - self.lower)), -np.inf)

    def as_dict(self) -> dict[str, object]:
        return {"kind": "flat", "bounds": {n: [float(lo), float(hi)] for n, lo, hi in
                                           zip(self.names, self.lower, self.upper)}}


def call_seed(seed: int, call: int) -> int:
    """Seed of the replica noise of evaluation number ``call`` of a sampler seeded ``seed``."""
    return int(np.random.SeedSequence([seed, _CALL_STREAM, call]).generate_state(1)[0])


@dataclass
class SyntheticLikelihood:
    """Log synthetic likelihood of ``problem``'s targets at positions of ``space``.

    ``statistics``: the summary statistics; ``replicas`` K >= 2 and ``noise_mm`` (mm): the
    ensemble per evaluation; ``seed``: the stream of the per-call ensembles (call ``n``
    uses :func:`call_seed`); ``calls``: evaluations made so far (restored on resume);
    ``members``: model runs made by this object. All n positions x K replicas of a call
    run as one batch of the evaluator.
    """

    problem: Problem
    space: ParameterSpace
    statistics: SummaryStatistics
    replicas: int = 32
    noise_mm: float = 1e-3
    seed: int = 0
    device: str = "auto"
    shrink: bool = True
    calls: int = 0
    members: int = 0
    evaluator: Evaluator = field(init=False)
    observed: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        Replicas(self.replicas, self.noise_mm, self.seed)
        if self.replicas < 2:
            from ..errors import FieldError

            raise FieldError("replicas", self.replicas, "must be >= 2 (a covariance needs two replicas)")
        self.evaluator = Evaluator(self.problem, device=self.device, spectra="host")
        self.observed = statistics_of({t.lap: t.profile for t in self.problem.targets}, self.laps, self.statistics)

    @property
    def laps(self) -> tuple[int, ...]:
        return tuple(t.lap for t in self.problem.targets)

    def labels(self) -> list[str]:
        """One label per statistic value: ``lap80:log_rms``."""
        names = self.statistics.labels(self.problem.grid.nx)
        return [f"lap{lap}:{n}" for lap in self.laps for n in names]

    def simulate(self, positions: np.ndarray, replicas: Replicas) -> np.ndarray:
        """Statistics (n, K, d) of the K replicas at each position (n, ndim), one batch."""
        profiles = self.evaluator.replica_profiles(self.space.to_params(positions), replicas=replicas)
        self.members += len(positions) * replicas.count
        return statistics_of(profiles, self.laps, self.statistics)

    def log_likelihood(self, sims: np.ndarray) -> np.ndarray:
        """Log synthetic likelihood (n,) of the observed statistics from replicas' statistics (n, K, d)."""
        bad = ~np.all(np.isfinite(sims), axis=(-2, -1)) | np.any(np.std(sims, axis=-2) == 0, axis=-1)
        sims = np.where(bad[:, None, None], 0.0, sims)
        out = Moments.of(sims, self.shrink).log_density(self.observed)
        return np.where(bad, -np.inf, out)

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        """Log-likelihood (n,) at positions (n, ndim) on this call's fresh ensemble; advances :attr:`calls`."""
        replicas = Replicas(self.replicas, self.noise_mm, call_seed(self.seed, self.calls))
        self.calls += 1
        return self.log_likelihood(self.simulate(np.atleast_2d(positions), replicas))


@dataclass
class LogPosterior:
    """log prior + log synthetic likelihood of positions (n, ndim), for ``emcee`` with
    ``vectorize=True``: positions outside the prior get -inf and are not simulated."""

    prior: FlatPrior
    likelihood: SyntheticLikelihood

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        """Log-posterior (n,); a Ctrl-C during the call is held until it ends (emcee would print a
        traceback of any exception raised here), so the step completes and the sampler's loop
        stops at its :func:`wbwarp.interrupts.requested` check."""
        with interrupts.held(reraise=False):
            return self._log_posterior(positions)

    def _log_posterior(self, positions: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(positions, dtype=np.float64))
        out = self.prior.log_prob(p)
        inside = np.isfinite(out)
        if inside.any():
            out[inside] += self.likelihood(p[inside])
        else:
            self.likelihood.calls += 1
        return out


def loglik_spread(likelihood: SyntheticLikelihood, position: Sequence[float], repeats: int, seed: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Statistics (repeats * K, d) of ``repeats`` independent ensembles at one position (one
    batch) and the log-likelihood (repeats,) of each ensemble of K: the noise of the estimate."""
    k = likelihood.replicas
    sims = likelihood.simulate(np.asarray(position, float)[None], Replicas(repeats * k, likelihood.noise_mm, seed))[0]
    return sims, likelihood.log_likelihood(sims.reshape(repeats, k, -1))


NORMAL_SKEW = 1.0
"""Largest |skewness| of a statistic across replicas still called near normal."""

NORMAL_P = 0.01
"""Smallest p-value of the Mahalanobis-distance check still called near normal."""

WELL_CONDITIONED = 1e3
"""Largest condition number of the (shrunk) correlation matrix at K replicas called well conditioned."""


def ensemble_checks(sims: np.ndarray, logliks: np.ndarray, labels: Sequence[str], k: int, shrink: bool = True
                    ) -> dict[str, object]:
    """Near-normality and conditioning of the statistics of N replicas at one point.

    ``sims``: statistics (N, d) of N = R K replicas; ``logliks``: the log-likelihood of each
    of the R ensembles of K. Normality: per statistic, skewness, excess kurtosis and the
    Shapiro-Wilk p-value over the N replicas; jointly, the squared Mahalanobis distances of
    the N replicas from their mean (sample covariance of all N) against chi2(d), by a
    Kolmogorov-Smirnov test (approximate: the moments are estimated from the same N).
    Conditioning: the condition numbers of the correlation matrix of each ensemble of K,
    raw and shrunk (median over the R ensembles), and the shrinkage intensity.
    """
    from scipy import stats

    x = np.asarray(sims, dtype=np.float64)
    n, d = x.shape
    finite = bool(np.all(np.isfinite(x)))
    out: dict[str, object] = {"replicas": n, "ensembles": int(logliks.size), "K": k, "finite": finite}
    loglik = np.asarray(logliks, dtype=np.float64)
    out["loglik"] = {"values": loglik, "mean": float(np.mean(loglik)), "sd": float(np.std(loglik, ddof=1))
                     if loglik.size > 1 else None}
    if not finite or np.any(np.std(x, axis=0) == 0):
        out.update(near_normal=False, well_conditioned=False,
                   note="a statistic is not finite or does not vary across replicas at this point")
        return out
    per = {}
    for j, label in enumerate(labels):
        col = x[:, j]
        per[label] = {"skewness": float(stats.skew(col)), "excess_kurtosis": float(stats.kurtosis(col)),
                      "shapiro_p": float(stats.shapiro(col).pvalue) if n >= 3 else None}
    out["per_statistic"] = per
    if n > d + 1:
        centred = x - x.mean(axis=0)
        cov = centred.T @ centred / (n - 1)
        d2 = np.einsum("ij,ij->i", centred, np.linalg.solve(cov, centred.T).T)
        ks = stats.kstest(d2, stats.chi2(d).cdf)
        out["mahalanobis"] = {"mean_d2": float(d2.mean()), "expected_mean": d, "ks_statistic": float(ks.statistic),
                              "ks_p": float(ks.pvalue), "test": "Kolmogorov-Smirnov of d^2 against chi2(d)"}
    groups = x[: (n // k) * k].reshape(-1, k, d)

    def cond_of(cov: np.ndarray) -> float:
        sd = np.sqrt(np.diag(cov))
        return float(np.linalg.cond(cov / np.outer(sd, sd)))

    raw = [cond_of(np.cov(g, rowvar=False)) for g in groups]
    moments = Moments.of(groups, shrink)
    shrunk = [cond_of(c) for c in moments.cov]
    out["conditioning"] = {"raw_condition_median": float(np.median(raw)), "raw_condition_max": float(np.max(raw)),
                           "shrunk_condition_median": float(np.median(shrunk)),
                           "shrunk_condition_max": float(np.max(shrunk)),
                           "shrinkage_median": float(np.median(moments.shrinkage)),
                           "statistics": d, "K": k}
    skew_ok = all(abs(v["skewness"]) <= NORMAL_SKEW for v in per.values())
    out["near_normal"] = bool(skew_ok and out.get("mahalanobis", {}).get("ks_p", 1.0) >= NORMAL_P)
    out["well_conditioned"] = bool(np.max(shrunk) <= WELL_CONDITIONED)
    out["criteria"] = {"near_normal": f"every |skewness| <= {NORMAL_SKEW:g} and Mahalanobis KS p >= {NORMAL_P:g}",
                       "well_conditioned": f"largest shrunk correlation condition number at K = {k} <= "
                                           f"{WELL_CONDITIONED:g}"}
    return out
