"""The expected-cost protocol's parts: regime probe, fresh re-scoring, statistical region.

- :func:`probe_regime`: K replicas at one point (the best of a cheap first pass). Where
  their costs' sd / mean is below :data:`~wbwarp.fit.replicas.CHAOS_THRESHOLD` the
  problem is regular: one unperturbed run is its cost (K = 1, exact and K times cheaper).
  Otherwise it is chaotic and a fit must compare expected costs.
- :func:`rescore`: candidates scored on a fresh ensemble (another seed than the search's),
  every candidate on the same fresh replicas, so the best of many noisy search means,
  which is biased low, is judged by an unbiased estimate.
- :func:`region`: every re-scored candidate whose expected cost lies within two combined
  standard errors of the best one's, with the parameter ranges they span: the points a
  fit cannot tell apart from its answer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .replicas import CHAOS_THRESHOLD, ExpectedCost, Replicas

if TYPE_CHECKING:
    from .evaluator import Evaluator
    from .space import ParameterSpace

REGION_SIGMAS = 2.0
"""Combined standard errors within which a candidate is tied with the best."""


@dataclass(frozen=True)
class Regime:
    """The probe's verdict: ``chaotic`` or ``regular``, the evidence, and the search's K."""

    name: str
    spread_over_mean: float | None
    probe_replicas: int
    threshold: float
    search_replicas: int
    reason: str
    at: dict[str, float] | None = None

    @property
    def chaotic(self) -> bool:
        return self.name == "chaotic"

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "spread_over_mean": self.spread_over_mean, "probe_replicas": self.probe_replicas,
                "threshold": self.threshold, "search_replicas": self.search_replicas, "reason": self.reason,
                "at": self.at}


def probe_regime(evaluator: Evaluator, point: dict[str, float], space: ParameterSpace, replicas: Replicas,
                 search_replicas: int, problem: int = 0, threshold: float = CHAOS_THRESHOLD) -> Regime:
    """The regime at ``point`` from the costs of the ``replicas`` ensemble (sd / mean vs ``threshold``).

    ``search_replicas``: the K a chaotic problem is searched with (a regular one gets 1).
    """
    position = np.array([[point[n] for n in space.names]])
    costs = evaluator.replica_costs(space.to_params(position), problem, replicas)[0]
    mean = float(np.mean(costs))
    sd = float(np.std(costs, ddof=1)) if costs.size > 1 else 0.0
    ratio = sd / abs(mean) if mean != 0 else (0.0 if sd == 0 else float("inf"))
    at = {n: float(point[n]) for n in space.names}
    if ratio < threshold:
        return Regime("regular", ratio, replicas.count, threshold, 1,
                      f"{replicas.count} replicas (noise {replicas.noise_mm:g} mm) differ by sd/mean {ratio:.2g} < "
                      f"{threshold:g} at the first pass's best: one unperturbed run is the cost", at)
    return Regime("chaotic", ratio, replicas.count, threshold, search_replicas,
                  f"{replicas.count} replicas (noise {replicas.noise_mm:g} mm) differ by sd/mean {ratio:.2g} >= "
                  f"{threshold:g} at the first pass's best: the cost is the mean over {search_replicas} replicas", at)


def forced_regime(name: str, search_replicas: int) -> Regime:
    """The regime the user chose (no probe)."""
    return Regime(name, None, 0, CHAOS_THRESHOLD, search_replicas if name == "chaotic" else 1,
                  f"chosen by the user (regime {name})")


@dataclass(frozen=True)
class Candidate:
    """A re-scored point: where it came from, its parameters, its search cost and its fresh expected cost."""

    source: str
    position: dict[str, float]
    search_cost: float
    expected: ExpectedCost

    def as_dict(self) -> dict[str, object]:
        return {"source": self.source, **self.position, "search_cost": self.search_cost,
                "expected_cost": self.expected.as_dict()}


def distinct(points: Sequence[tuple[str, np.ndarray, float]], space: ParameterSpace,
             tolerance: float = 1e-9) -> list[tuple[str, np.ndarray, float]]:
    """``points`` (source, position, search cost) without repeats (within ``tolerance`` of the bounds' span)."""
    span = np.maximum(space.upper - space.lower, 1e-300)
    out: list[tuple[str, np.ndarray, float]] = []
    for source, pos, cost in points:
        p = np.asarray(pos, dtype=np.float64)
        if not np.all(np.isfinite(p)):
            continue
        if any(np.all(np.abs((p - q) / span) <= tolerance) for _, q, _ in out):
            continue
        out.append((source, p, float(cost)))
    return out


def rescore(evaluator: Evaluator, points: Sequence[tuple[str, np.ndarray, float]], space: ParameterSpace,
            replicas: Replicas, problem: int = 0) -> list[Candidate]:
    """Every point (source, position, search cost) on the ``replicas`` ensemble, all in one batch."""
    if not points:
        return []
    positions = np.stack([p for _, p, _ in points])
    costs = evaluator.replica_costs(space.to_params(positions), problem, replicas)
    return [Candidate(source, space.full(pos), cost, ExpectedCost.of(row, replicas))
            for (source, pos, cost), row in zip(points, costs)]


def best_candidate(candidates: Sequence[Candidate]) -> Candidate:
    """The candidate of lowest fresh expected cost (the first of equals)."""
    return min(candidates, key=lambda c: c.expected.mean)


def region(candidates: Sequence[Candidate], names: Sequence[str], sigmas: float = REGION_SIGMAS) -> dict[str, object]:
    """The candidates tied with the best (within ``sigmas`` combined SE) and the ranges of ``names`` they span."""
    best = best_candidate(candidates)
    tied = [c for c in candidates if c.expected.tied_with(best.expected, sigmas)]
    ranges = {n: [min(c.position[n] for c in tied), max(c.position[n] for c in tied)] for n in names}
    return {"rule": f"fresh expected cost within {sigmas:g} combined standard errors of the best",
            "sigmas": sigmas, "candidates": len(tied), "of": len(candidates), "ranges": ranges,
            "members": [c.source for c in tied]}


def describe_region(reg: dict) -> str:
    """``L0 4756-4798, b 43.0-45.5 within 2 SE (3 of 9 candidates)``."""
    parts = ", ".join(f"{n} {lo:.5g}-{hi:.5g}" for n, (lo, hi) in reg["ranges"].items())
    return f"{parts} within {reg['sigmas']:g} SE ({reg['candidates']} of {reg['of']} candidates)"
