"""Score given parameter sets on several speeds at once: one batched evaluation, every objective.

A *candidate* is one full parameter set (a dict of ModelParams names). Speed s is problem
s of an :class:`~wbwarp.fit.evaluator.Evaluator` and has K candidates; the S x K members
run as one batch, speed-major (member ``s*K + k`` starts from speed s's surface), and the
cut profiles at the evaluator's laps come back as (S, K, nx) arrays.
:func:`objective_costs` then scores one speed's K profiles against its measured targets
under each named objective.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..fit.evaluator import Evaluator
from ..metrics.objectives import MultiTargetObjective, Target, uses_band
from ..params import PARAM_NAMES, ModelParams


def candidate_profiles(evaluator: Evaluator, candidates: Sequence[Sequence[Mapping[str, float]]]) -> dict[int, np.ndarray]:
    """Run every speed's candidates; {lap: cut profiles (S, K, nx) mm} at each of the evaluator's laps.

    ``candidates``: one list of K parameter dicts per problem of ``evaluator`` (names of
    :data:`~wbwarp.params.PARAM_NAMES`; a missing name takes the ModelParams default).
    """
    speeds, k = len(candidates), len(candidates[0])
    if speeds != len(evaluator.problems) or any(len(c) != k for c in candidates):
        raise ValueError(f"candidates: expected {len(evaluator.problems)} lists of equal length")
    names = [n for n in PARAM_NAMES if any(n in p for c in candidates for p in c)]
    values = {n: np.array([p[n] for c in candidates for p in c], dtype=np.float64) for n in names}
    params = ModelParams.broadcast(speeds * k, **values)
    profiles = evaluator.profiles(params, np.repeat(np.arange(speeds), k))
    return {lap: p.reshape(speeds, k, -1) for lap, p in profiles.items()}


def objective_costs(targets: Sequence[Target], profiles: Mapping[int, np.ndarray], objectives: Sequence[str],
                    dx_mm: float, band: tuple[float, float] | None = None) -> dict[str, np.ndarray]:
    """{objective: (K,) costs} of K simulated profiles per lap (``profiles[lap]`` (K, nx)) against ``targets``."""
    return {name: MultiTargetObjective(targets, name, dx_mm, band if uses_band(name) else None).cost(profiles)
            for name in objectives}
