"""The thesis's published parameter sets (1740 kg/m3, 1200 g wheel), as reference points.

:data:`GROWTH_TABLE_PARAMS` are the per-speed parameters (L0 cells, b cells/mm, with
D = 1.2, Q = 0.2) that reproduce the thesis's simulated growth table
``amplitude_growth.csv`` (see ``../shared/data/README.md``); :data:`BEST_2_08` is the
thesis log's best fit at 2.08 m/s (direct cost 139.536). A thesis parameter set is a
point to beat, not a global optimum: several were adjusted by hand.
"""

from __future__ import annotations

GROWTH_TABLE_PARAMS: dict[str, dict[str, float]] = {
    "0.78ms": {"L0": -70.89, "b": 68.99},
    "1.03ms": {"L0": -50.67, "b": 51.23},
    "1.29ms": {"L0": 352.81, "b": 47.50},
    "1.55ms": {"L0": 826.41, "b": 22.85},
    "2.08ms": {"L0": 4374.97, "b": 19.04},
    "2.61ms": {"L0": 4978.56, "b": 38.16},
    "3.15ms": {"L0": 1466.33, "b": 67.90},
}
"""Per wheel speed: the growth table's saltation parameters."""

BEST_2_08: dict[str, float] = {"L0": 4808.84625969, "b": 50.93852038}
"""The thesis log's best 2.08 m/s fit (lap 5 -> lap 80, direct cost 139.536)."""

PUBLISHED_RANGE = {"L0": (-70.89, 6794.85), "b": (10.0, 68.99)}
"""The span of every published thesis parameter set (both densities), cells and cells/mm."""


def published_sets(speed: str) -> dict[str, dict[str, float]]:
    """The thesis parameter sets for one speed folder (``"2.08ms"``), by a short label."""
    out = {}
    if speed in GROWTH_TABLE_PARAMS:
        out["growth table"] = GROWTH_TABLE_PARAMS[speed]
    if speed == "2.08ms":
        out["thesis best fit"] = BEST_2_08
    return out
