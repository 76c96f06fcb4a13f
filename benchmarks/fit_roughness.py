"""How rough is the fit objective near its best point, and what does that mean for seeds?

Per speed: the direct cost at a centre point (the best of a ``fit_seeds.py`` record, seed 0)
under tiny shifts of L0 (1e-6, 1e-3 and 1 cell steps: is the cost continuous?), and on N
points drawn uniformly in a box around it (the region one refinement swarm searches). From
those N costs, by resampling: the expected seed-to-seed spread ``(max - min) / min`` of the
best of three independent searches of n evaluations each, i.e. the spread that a search of n
random evaluations in that box shows. Only n <= N / 10 is resampled: at larger n the draws
repeat the same few lowest costs and the spread is an artefact of the finite sample.

    python benchmarks/fit_roughness.py --lab ../shared/data/ibagon2023/density1740_mass1200 \
        --seeds-json fit_seeds_cpu.json --speeds 1.29ms,2.08ms --draws 4000 --json roughness.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from wbwarp.fit import Evaluator, ParameterSpace
from wbwarp.output import write_json
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.studies.speeds import StudySetup, build_problems, discover

SHIFT_STEPS = (1e-6, 1e-3, 1.0)
"""L0 steps (cells) of the continuity probe."""

BUDGETS = (10, 30, 100, 300, 1000, 3000)
"""Evaluations per search in the resampled seed spread (those <= draws / 10 are used)."""


def _costs(ev: Evaluator, L0: np.ndarray, b: np.ndarray, chunk: int = 512) -> np.ndarray:
    out = [ev.costs(ModelParams.broadcast(len(L0[i:i + chunk]), L0=L0[i:i + chunk], b=b[i:i + chunk], D=1.2, Q=0.2))
           for i in range(0, len(L0), chunk)]
    return np.concatenate(out)


def seed_spread(costs: np.ndarray, n: int, rng: np.random.Generator, trials: int = 4000) -> tuple[float, float]:
    """Median spread of the best of three searches of ``n`` draws, and P(spread <= 1 %)."""
    best = np.min(costs[rng.integers(0, costs.size, size=(trials, 3, n))], axis=2)
    spread = (best.max(axis=1) - best.min(axis=1)) / best.min(axis=1)
    return float(np.median(spread)), float(np.mean(spread <= 0.01))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lab", type=Path, required=True)
    ap.add_argument("--seeds-json", type=Path, required=True, help="fit_seeds.py output: the centre points")
    ap.add_argument("--speeds", required=True)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--draws", type=int, default=4000)
    ap.add_argument("--box", default="100,10", help="half-widths of the box in L0 (cells) and b (cells/mm)")
    ap.add_argument("--landing", default="nearest")
    ap.add_argument("--json", type=Path, required=True)
    args = ap.parse_args()

    records = json.loads(args.seeds_json.read_text())["records"]
    half = np.array([float(v) for v in args.box.split(",")])
    space = ParameterSpace.build(("L0", "b"), {}, {"D": 1.2, "Q": 0.2}, 4450)
    rng = np.random.default_rng(0)
    out = []
    print("speed   centre cost  shift 1e-6  shift 1e-3  shift 1   box: min   q05    median  | seed spread "
          + " ".join(f"n={n}" for n in BUDGETS if n <= args.draws // 10), flush=True)
    for name in args.speeds.split(","):
        rec = next(r for r in records if r["speed"] == name and r["seed"] == 0)
        centre = np.array([rec["best"]["L0"], rec["best"]["b"]])
        setup = StudySetup(discover(args.lab, 5, 80, [name]), 4450, 1, 1.0, 5, 80, space,
                           ModelOptions(landing=args.landing), "direct", None, args.device, None)
        ev = Evaluator(build_problems(setup)[0], device=args.device)
        shifts = {}
        for step in SHIFT_STEPS:
            c = _costs(ev, centre[0] + step * np.arange(101), np.full(101, centre[1]))
            shifts[step] = float(np.median(np.abs(np.diff(c)) / c[:-1]))
        lo = np.maximum(centre - half, space.lower)
        hi = np.minimum(centre + half, space.upper)
        pts = rng.uniform(lo, hi, size=(args.draws, 2))
        costs = _costs(ev, pts[:, 0], pts[:, 1])
        centre_cost = float(_costs(ev, centre[:1], centre[1:])[0])
        spreads = {n: seed_spread(costs, n, rng) for n in BUDGETS if n <= args.draws // 10}
        out.append({"speed": name, "centre": centre.tolist(), "centre_cost": centre_cost, "landing": args.landing,
                    "median_relative_step": {str(k): v for k, v in shifts.items()}, "box_lower": lo.tolist(),
                    "box_upper": hi.tolist(), "draws": args.draws, "box_min": float(costs.min()),
                    "box_quantiles": {q: float(np.quantile(costs, float(q))) for q in ("0.01", "0.05", "0.5")},
                    "seed_spread": {str(n): {"median": m, "p_within_1pct": p} for n, (m, p) in spreads.items()}})
        print(f"{name:7s} {centre_cost:10.3f}  " + "  ".join(f"{shifts[s]:9.1%}" for s in SHIFT_STEPS)
              + f"  {costs.min():8.2f} {np.quantile(costs, 0.05):7.2f} {np.median(costs):7.2f}  | "
              + " ".join(f"{m:.1%}({p:.0%})" for m, p in spreads.values()), flush=True)
        write_json(args.json, out)


if __name__ == "__main__":
    main()
