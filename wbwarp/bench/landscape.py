"""A full L0 x b landscape of the thesis problem, timed end to end (issue 12's second figure).

Every member is one (L0, b) point of a square grid over the fit bounds (L0 in [0, 4450)
cells, b in [0, 100] cells/mm), run from the 2.08 m/s lap-5 profile for 75 laps and
scored against lap 80 with the ``direct`` cost, in chunks of ``chunk`` members per
batched simulation. On CUDA the costs are computed on the device (only the costs come
back); on the CPU with pyFFTW.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .fits import thesis_objective


def grid_positions(members: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``n x n`` (L0, b) points with ``n = round(sqrt(members))``, L0 varying fastest."""
    n = max(1, int(round(np.sqrt(members))))
    L0 = np.linspace(lower[0], upper[0], n, endpoint=False)
    b = np.linspace(lower[1], upper[1], n)
    bb, ll = np.meshgrid(b, L0, indexing="ij")
    return np.column_stack([ll.ravel(), bb.ravel()])


def time_landscape(members: int, data_dir: Path | None, device: str, chunk: int | None = None) -> dict:
    """Wall time of the whole landscape, with the time split and the best point found."""
    objective, space, source = thesis_objective(data_dir, device)
    evaluator = objective.evaluator
    positions = grid_positions(members, space.lower, space.upper)
    total = positions.shape[0]
    chunk = min(total, chunk or 62_500)
    if total % chunk:
        chunk = next(c for c in range(chunk, 0, -1) if total % c == 0)
    objective(positions[:chunk])  # warm-up: compile kernels, allocate, plan FFTs
    evaluator.timings.__init__()
    costs = np.empty(total)
    t0 = time.perf_counter()
    for start in range(0, total, chunk):
        costs[start : start + chunk] = objective(positions[start : start + chunk])
    wall = time.perf_counter() - t0
    t = evaluator.timings
    best = int(np.argmin(costs))
    initial = evaluator.problems[0].initial
    site_updates = total * evaluator.steps * initial.size
    return {
        "members": total, "chunk": chunk, "laps": evaluator.steps, "nx": initial.shape[1], "data": source,
        "spectra": "device" if evaluator.spectra_on_device() else "host", "wall_s": wall,
        "site_updates_per_s": site_updates / wall, "members_per_s": total / wall,
        "best_cost": float(costs[best]), "best": {"L0": float(positions[best, 0]), "b": float(positions[best, 1])},
        "share": {"kernels": t.simulate_s / wall, "transfers": t.transfer_s / wall, "fft_objective": t.objective_s / wall,
                  "python": (wall - t.simulate_s - t.transfer_s - t.objective_s) / wall},
    }
