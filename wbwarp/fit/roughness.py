"""How much the cost moves right around a fitted point: the precision a fit can claim.

The lattice model amplifies small differences over tens of laps. On the lab data
(``benchmarks/fit_roughness.py``, 1.03 to 3.15 m/s above the onset), shifting L0 by 1e-3
cell changes the lap-80 ``direct`` cost by a median of 15 to 18 %, about as much as a
shift of a whole cell. So a fit's best cost is the lowest of many values that vary like
noise below one cell, not the bottom of a smooth well. Another seed, or a larger budget,
finds another such point, with a cost that differs by about that much.

:func:`neighbourhood` scores ``points`` parameter sets drawn uniformly within
:data:`SHIFT` of the best one (deterministic, from ``seed``) and summarises them. A smooth
optimum gives neighbours at the best cost. A rough one gives a median well above it. The
median is then what a parameter set indistinguishable from the fitted one scores.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..params import ModelParams

SHIFT = {"L0": 1e-3, "b": 1e-4, "c": 1e-3, "D": 0.0, "Q": 0.0}
"""Half-width of the neighbourhood per parameter: cells (L0, c), cells/mm (b); D and Q stay."""

POINTS = 32
"""Neighbours scored by default."""


class Costs(Protocol):
    def costs(self, params: ModelParams, *assign: int) -> np.ndarray: ...


def neighbour_values(best: dict[str, float], shifted: tuple[str, ...] | list[str], points: int,
                     rng: np.random.Generator) -> dict[str, np.ndarray]:
    """``best`` (member 0) and ``points`` neighbours (members 1..): each name of ``shifted``
    moved uniformly within :data:`SHIFT` of it, the other names as in ``best``; (points + 1,) arrays."""
    values = {n: np.full(points + 1, float(v)) for n, v in best.items()}
    for n in shifted:
        values[n][1:] += rng.uniform(-SHIFT[n], SHIFT[n], size=points)
    return values


def neighbourhood(evaluator: Costs, best: dict[str, float], fitted: tuple[str, ...] | list[str],
                  points: int = POINTS, seed: int = 0, problem: int | None = None
                  ) -> dict[str, float | int | dict[str, float]]:
    """The cost at ``best`` and at ``points`` neighbours within :data:`SHIFT` of each fitted parameter
    (on problem ``problem`` of a several-problem evaluator).

    Returns the shifts used, the cost at the best point, the neighbours' median and 10 % /
    90 % quantiles, ``median_excess`` (median / best - 1) and the fraction of neighbours
    that score below the best point.
    """
    values = neighbour_values(best, fitted, points, np.random.default_rng([seed, 0x6E65696768]))
    shifts = {n: SHIFT[n] for n in fitted}
    params = ModelParams.broadcast(points + 1, **values)
    costs = np.asarray(evaluator.costs(params) if problem is None else evaluator.costs(params, problem),
                       dtype=np.float64)
    at_best, around = float(costs[0]), costs[1:]
    median = float(np.median(around))
    return {"points": points, "shift": shifts, "cost_at_best": at_best, "median": median,
            "q10": float(np.quantile(around, 0.1)), "q90": float(np.quantile(around, 0.9)),
            "median_excess": median / at_best - 1.0 if at_best > 0 else float("nan"),
            "below_best": float(np.mean(around < at_best))}


def describe(summary: dict) -> str:
    """One line for the terminal."""
    widths = ", ".join(f"{n} +-{w:g}" for n, w in summary["shift"].items() if w > 0)
    return (f"{summary['points']} neighbours ({widths}) score median {summary['median']:.6g} "
            f"(10-90 %: {summary['q10']:.6g}-{summary['q90']:.6g}), {summary['median_excess']:+.1%} on the best point")
