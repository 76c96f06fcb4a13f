"""How a fit searches for its minimum: the method, the global strategy's budget, the swarm and the seed.

:class:`Search` holds these fields and their checks once; the fit driver's
:class:`~wbwarp.studies.fitting.FitSetup` and the speeds study's
:class:`~wbwarp.studies.speeds_study.SpeedsSearch` derive from it.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..defaults import PSO, check_coefficients, check_count, check_swarm
from ..errors import FieldError

if TYPE_CHECKING:
    from ..fit.strategy import GlobalSettings

METHODS = ("global", "pso")
"""``global``: landscape, basins, one swarm per basin (:mod:`wbwarp.fit.strategy`); ``pso``: one swarm over
the bounds."""


@dataclass(frozen=True)
class Search:
    """``method`` (:data:`METHODS`); ``settings``: the global strategy's budget (``None``: the default for the
    device, the regime and the replicas); ``particles`` x ``iters`` and ``pso`` (c1, c2, w): the swarm of
    ``method="pso"``; ``seed``: every random choice of the search, in [0, 2^32 - 1] (pyswarms's generator)."""

    method: str = "global"
    settings: GlobalSettings | None = None
    particles: int = PSO.particles
    iters: int = PSO.iters
    pso: dict[str, float] = field(default_factory=lambda: dict(PSO.coefficients))
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise FieldError("method", self.method, f"must be one of {', '.join(METHODS)}")
        check_swarm(self.particles, self.iters)
        check_coefficients(self.pso)
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) or not 0 <= self.seed < 2**32:
            raise FieldError("seed", self.seed, "must be an integer in [0, 2^32 - 1] (pyswarms's generator)")
        if self.settings is not None:
            self.settings.check()


def check_protocol(regime: str, fresh_replicas: int) -> None:
    """The expected-cost protocol's choices: ``regime`` (``auto``, ``chaotic``, ``regular``) and
    ``fresh_replicas`` (N of the fresh re-scoring, >= 1), as a fit and a speeds study take them."""
    from ..fit.replicas import REGIMES

    if regime not in REGIMES:
        raise FieldError("regime", regime, f"must be one of {', '.join(REGIMES)}")
    check_count("fresh_replicas", fresh_replicas)
