"""Replica ensembles: the expected cost of a model that is chaotic over the fitted laps.

Above the ripple onset one run's lap-80 cost is a random draw (MODEL.md, last section):
a perturbation of 1e-12 mm of the initial profile grows to the profile's own size within
75 laps. What is well posed there is the *expected* cost: the mean over K replicas whose
initial surface is the measured one plus independent Gaussian noise of sd ``noise_mm``
(mm), added on the grid cell by cell after the mean was removed.

A :class:`Replicas` names one such ensemble by its size, noise and seed. Its noise fields
are a pure function of ``(seed, shape)``, so within one search every candidate sees the
same K replicas (common random numbers: differences between candidates are paired), and
an ensemble drawn from another seed is independent of it (fresh re-scoring).
``count == 1`` is the plain, unperturbed run (exact, and the right answer below the
onset, where nothing is chaotic); ``noise_mm == 0`` makes every replica the plain run.

Example::

    >>> import numpy as np
    >>> from wbwarp.fit.replicas import ExpectedCost, Replicas, fresh_seed
    >>> search = Replicas(16, noise_mm=1e-3, seed=0)
    >>> bool(np.array_equal(search.noise((1, 8)), Replicas(16, 1e-3, 0).noise((1, 8))))  # common random numbers
    True
    >>> fresh = search.fresh(256, fresh_seed(0))  # an independent ensemble for re-scoring
    >>> fresh.count, fresh.seed != search.seed
    (256, True)
    >>> e = ExpectedCost.of(np.array([1.0, 2.0, 3.0, 4.0]), Replicas(4))
    >>> e.mean, e.se
    (2.5, 0.6454972243679028)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import FieldError

REPLICA_NOISE_MM = 1e-3
"""Default sd of the replicas' initial noise (mm): on the plateau 1e-4 .. 5e-2 mm where the
expectation does not depend on it; 1e-6 mm is too small to decorrelate replicas over 75 laps."""

SEARCH_REPLICAS = 16
"""Replicas per candidate during a search (the mean's noise is about 17 % / sqrt(K))."""

FRESH_REPLICAS = 256
"""Replicas of the fresh ensemble on which the best candidates are re-scored and chosen."""

PROBE_REPLICAS = 8
"""Replicas of the regime probe at the best point of the first pass."""

CHAOS_THRESHOLD = 1e-3
"""The probe's sd / mean below which the problem is regular (not chaotic): K = 1 is exact."""

REGIMES = ("auto", "chaotic", "regular")
"""``regime`` of a fit: ``auto`` (the probe decides), or forced chaotic (expected cost) / regular (one run)."""

_NOISE_STREAM = 0x7265706C69636173
"""Spawn key of the replica noise, so that it never coincides with another seeded stream."""


@dataclass(frozen=True)
class Replicas:
    """K replicas of an initial surface: ``count`` K >= 1, noise sd ``noise_mm`` (mm) >= 0, ``seed`` >= 0."""

    count: int = 1
    noise_mm: float = REPLICA_NOISE_MM
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.count, bool) or not isinstance(self.count, (int, np.integer)) or self.count < 1:
            raise FieldError("replicas", self.count, "must be an integer >= 1")
        if not (isinstance(self.noise_mm, (int, float, np.floating)) and math.isfinite(self.noise_mm)
                and self.noise_mm >= 0):
            raise FieldError("replica_noise_mm", self.noise_mm, "must be a finite number >= 0 (mm)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise FieldError("replica_seed", self.seed, "must be an integer >= 0")
        object.__setattr__(self, "count", int(self.count))
        object.__setattr__(self, "noise_mm", float(self.noise_mm))
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def plain(self) -> bool:
        """Whether every replica is the unperturbed run (K = 1, or no noise)."""
        return self.count == 1 or self.noise_mm == 0.0

    def noise(self, shape: tuple[int, int]) -> np.ndarray:
        """The K noise fields (K, ny, nx) in mm; zeros for a plain ensemble."""
        if self.plain:
            return np.zeros((self.count, *shape))
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, _NOISE_STREAM]))
        return rng.normal(0.0, self.noise_mm, size=(self.count, *shape))

    def surfaces(self, initial: np.ndarray) -> np.ndarray:
        """The K initial surfaces (K, ny, nx) mm of the replicas of ``initial`` (ny, nx) mm."""
        h = np.asarray(initial, dtype=np.float64)
        return h[None] + self.noise(h.shape)

    def fresh(self, count: int, seed: int) -> Replicas:
        """An ensemble of ``count`` replicas with the same noise from another ``seed``."""
        return Replicas(count, self.noise_mm, seed)

    def as_dict(self) -> dict[str, float | int]:
        return {"count": self.count, "noise_mm": self.noise_mm, "seed": self.seed}


def fresh_seed(seed: int) -> int:
    """The seed of the fresh re-scoring ensemble of a search with seed ``seed``: independent of it."""
    return int(np.random.SeedSequence([seed, 0x6672657368]).generate_state(1)[0])


@dataclass(frozen=True)
class ExpectedCost:
    """The summary of one candidate's costs over N replicas: mean, its standard error, sd, 10/90 % quantiles."""

    mean: float
    se: float
    sd: float
    q10: float
    q90: float
    replicas: int
    noise_mm: float
    seed: int

    @classmethod
    def of(cls, costs: np.ndarray, replicas: Replicas) -> ExpectedCost:
        """From the costs (N,) of the N replicas of ``replicas``."""
        c = np.asarray(costs, dtype=np.float64)
        n = c.size
        sd = float(np.std(c, ddof=1)) if n > 1 else 0.0
        return cls(float(np.mean(c)), sd / math.sqrt(n), sd, float(np.quantile(c, 0.1)), float(np.quantile(c, 0.9)),
                   n, replicas.noise_mm, replicas.seed)

    def as_dict(self) -> dict[str, float | int]:
        return {"mean": self.mean, "se": self.se, "sd": self.sd, "q10": self.q10, "q90": self.q90,
                "replicas": self.replicas, "noise_mm": self.noise_mm, "seed": self.seed}

    def tied_with(self, best: ExpectedCost, sigmas: float = 2.0) -> bool:
        """Whether this mean lies within ``sigmas`` combined standard errors of ``best``'s."""
        return self.mean - best.mean <= sigmas * math.hypot(self.se, best.se)

    def describe(self) -> str:
        """One phrase: ``expected cost 197.1 +- 2.3 (256 replicas: sd 36, 10-90 % 153-244)``."""
        return (f"expected cost {self.mean:.5g} +- {self.se:.2g} ({self.replicas} replicas: sd {self.sd:.3g}, "
                f"10-90 % {self.q10:.5g}-{self.q90:.5g})")
