"""Score given parameter sets on several speeds at once: one batched simulation, every objective.

A *candidate* is one full parameter set (a dict of ModelParams names). Speed s has its own
initial surface and K candidates; the S x K members run as one batch, speed-major
(member ``s*K + k``), and the cut profiles at the requested laps come back as
(S, K, nx) arrays. :func:`objective_costs` then scores one speed's K profiles against its
measured targets under each named objective.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..fit.problem import Timings, cut_profiles_at_laps
from ..metrics.objectives import MultiTargetObjective, Target
from ..params import PARAM_NAMES, ModelOptions, ModelParams
from ..simulation import Simulation

BAND_OBJECTIVES = ("band", "logpsd")
"""The objectives that compare a wavelength band (``band`` applies only to them)."""


def candidate_profiles(initials: np.ndarray, candidates: Sequence[Sequence[Mapping[str, float]]], laps: set[int],
                       start_lap: int, options: ModelOptions, device: str = "auto",
                       cut_row: int | None = None) -> dict[int, np.ndarray]:
    """Run every speed's candidates from its initial surface; {lap: cut profiles (S, K, nx) mm}.

    ``initials``: (S, ny, nx) mm; ``candidates``: S lists of K parameter dicts (names of
    :data:`~wbwarp.params.PARAM_NAMES`; a missing name takes the ModelParams default).
    """
    speeds, k = len(candidates), len(candidates[0])
    if speeds != initials.shape[0] or any(len(c) != k for c in candidates):
        raise ValueError(f"candidates: expected {initials.shape[0]} lists of equal length")
    names = [n for n in PARAM_NAMES if any(n in p for c in candidates for p in c)]
    values = {n: np.array([p[n] for c in candidates for p in c], dtype=np.float64) for n in names}
    params = ModelParams.broadcast(speeds * k, **values)
    sim = Simulation(np.repeat(initials, k, axis=0), params, options, device=device)
    row = initials.shape[1] // 2 if cut_row is None else cut_row
    profiles = cut_profiles_at_laps(sim, laps, start_lap, row, Timings())
    return {lap: p.reshape(speeds, k, -1) for lap, p in profiles.items()}


def objective_costs(targets: Sequence[Target], profiles: Mapping[int, np.ndarray], objectives: Sequence[str],
                    dx_mm: float, band: tuple[float, float] | None = None) -> dict[str, np.ndarray]:
    """{objective: (K,) costs} of K simulated profiles per lap (``profiles[lap]`` (K, nx)) against ``targets``."""
    return {name: MultiTargetObjective(targets, name, dx_mm, band if name in BAND_OBJECTIVES else None).cost(profiles)
            for name in objectives}
