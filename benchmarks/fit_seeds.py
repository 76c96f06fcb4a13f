"""Seed study of the global fit: per speed of a lab folder, the landscape once (it has no
seed), then the refinement for each seed; with the thesis sets' costs, the b = 0 cost, the
clamp fraction, the regime, the 5 % confidence region and the lap-80 amplitudes (the thesis's
metric, model and measurement), and the wall time of each stage.

    python benchmarks/fit_seeds.py --lab ../shared/data/ibagon2023/density1740_mass1200 \
        --device cpu --seeds 0,1,2 --json fit_seeds.json [--coarse 166x21] [--speeds 2.08ms,...]

``--coarse`` etc. are those of ``wbwarp fit`` (default: its global default on that device).
Prints one table row per speed and writes every record to ``--json`` (rewritten after each
speed, so an interrupted study keeps what it finished).
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from wbwarp.fit import Evaluator, ParameterSpace
from wbwarp.fit.clamp import clamp_report
from wbwarp.fit.landscape import Landscape
from wbwarp.fit.strategy import GlobalSettings, global_fit
from wbwarp.fit.thesis import published_sets
from wbwarp.metrics.amplitude import growth_table_metric
from wbwarp.output import write_json
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.studies.amplitude_growth import load_growth_table
from wbwarp.studies.speeds import StudySetup, build_problems, discover, regime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lab", type=Path, required=True)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--speeds", default=None, help="comma-separated speed folders (default all)")
    ap.add_argument("--coarse", default=None, help="landscape counts, e.g. 8233x101 (default: the device's default)")
    ap.add_argument("--refine", default=None,
                    help="refinement budgets BASINSxPARTICLESxITERS, comma-separated, each run on the same landscape "
                         "(default: the device's default, 4x12x40)")
    ap.add_argument("--json", type=Path, required=True)
    args = ap.parse_args()

    seeds = [int(s) for s in args.seeds.split(",")]
    space = ParameterSpace.build(("L0", "b"), {}, {"D": 1.2, "Q": 0.2}, 4450)
    base = GlobalSettings.for_device(args.device)
    settings = replace(base, coarse=tuple(int(v) for v in args.coarse.split("x")) if args.coarse else None)
    budgets = [tuple(int(v) for v in r.split("x")) for r in args.refine.split(",")] if args.refine else \
        [(base.basins, base.particles, base.iters)]
    table = load_growth_table(args.lab / "amplitude_growth.csv")
    names = args.speeds.split(",") if args.speeds else [r.name for r in discover(args.lab, 5, 80)]
    records: list[dict] = []
    print(f"device {args.device}; grid {'x'.join(map(str, settings.counts(space)))}", flush=True)
    print("speed  seed refine         cost   L0        b      landscape_s refine_s  total_s  regime", flush=True)
    for name in names:
        setup = StudySetup(discover(args.lab, 5, 80, [name]), 4450, 1, 1.0, 5, 80, space, ModelOptions(), "direct",
                           None, args.device, None)
        problem = build_problems(setup)[0]
        ev = Evaluator(problem, device=args.device)
        ev.costs(ModelParams.broadcast(1, L0=0.0, b=0.0))  # compile and allocate outside the timings
        landscape: Landscape | None = None
        for seed, (basins, particles, iters) in ((s, b) for b in budgets for s in seeds):
            run = replace(settings, basins=basins, particles=particles, iters=iters)
            t0 = time.perf_counter()
            g = global_fit(ev, space, run, seed, landscapes=None if landscape is None else [landscape])[0]
            wall = time.perf_counter() - t0
            first = landscape is None
            landscape = g.landscape
            best = g.result.best
            clamp = clamp_report(problem, best)
            z = ev.profiles(ModelParams.broadcast(1, **best))[80][0]
            rec = {"speed": name, "seed": seed, "refine": [basins, particles, iters], "device": args.device, "best": best, "cost": g.result.best_cost,
                   "wall_s": wall, "landscape_computed": first, "stage_evaluations": g.stage_evaluations,
                   "stage_wall_s": g.stage_wall_s, "landscape_best": float(np.nanmin(landscape.costs)),
                   "clamp_fraction": clamp["clamp_fraction"], "regime": regime(best, clamp["clamp_fraction"]),
                   "basins": [{"rank": b.rank, **b.position, "cost": b.cost} for b in g.basins],
                   "refined": [f.best_cost for f in g.refinements],
                   "confidence_region_5pct": landscape.confidence_region(),
                   "cost_b0": float(ev.costs(ModelParams.broadcast(1, L0=0.0, b=0.0))[0]),
                   "thesis": {k: {**v, "cost": float(ev.costs(ModelParams.broadcast(1, **v))[0])}
                              for k, v in published_sets(name).items()},
                   "amplitude_model_mm": float(growth_table_metric(name)(z)),
                   "amplitude_measured_mm": float(growth_table_metric(name)(problem.targets[0].profile)),
                   "amplitude_growth_table_lap80_mm": table.at_lap(name, 80), "load_average": os.getloadavg()}
            records.append(rec)
            write_json(args.json, {"settings": {**vars(settings), "coarse": list(settings.counts(space))},
                                   "records": records})
            print(f"{name:6s} {seed:4d} {basins:>2d}x{particles:>3d}x{iters:>3d} {g.result.best_cost:10.4f} {best['L0']:9.2f} {best['b']:6.2f} "
                  f"{g.stage_wall_s['landscape']:11.2f} {g.stage_wall_s['refine']:8.2f} {wall:8.2f}  {rec['regime']}",
                  flush=True)


if __name__ == "__main__":
    main()
