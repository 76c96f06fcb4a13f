"""The thesis's published per-speed parameter sets (1740 kg/m3, 1200 g wheel).

From ``../shared/data/README.md`` (the parameters that reproduce the thesis's
amplitude-growth table), D = 1.2 and Q = 0.2 fixed; L0 in cells (1 mm), b in cells/mm.
A thesis set is a reference point to beat, not an optimum (see MODEL.md).
"""

from __future__ import annotations

THESIS_SETS: dict[str, dict[str, float]] = {
    "0.78ms": {"L0": -70.89, "b": 68.99},
    "1.03ms": {"L0": -50.67, "b": 51.23},
    "1.29ms": {"L0": 352.81, "b": 47.50},
    "1.55ms": {"L0": 826.41, "b": 22.85},
    "2.08ms": {"L0": 4374.97, "b": 19.04},
    "2.61ms": {"L0": 4978.56, "b": 38.16},
    "3.15ms": {"L0": 1466.33, "b": 67.90},
}
"""Speed folder name -> the thesis's L0 and b for that speed."""
