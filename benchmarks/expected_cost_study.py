"""The expected-cost study of issue 18: per speed of a lab folder, the default fit
(:func:`wbwarp.studies.fitting.run_fit`, K = 16 search replicas, N = 256 fresh) for each
seed, then every seed's answer and the thesis's published sets scored on ONE common fresh
ensemble (so the comparison is paired), the lap-80 amplitude distribution of the model at
seed 0's answer against the measured one, and the wall time of each fit. With
``--heldout``, the same for fits trained on laps 10+20+40 and judged on lap 80.

    python benchmarks/expected_cost_study.py --lab ../shared/data/ibagon2023/density1740_mass1200 \
        --device cuda --seeds 0,1,2 --json expected_cost.json [--speeds 2.08ms] [--heldout]

Prints one row per speed (and per held-out series) and rewrites ``--json`` after each, so an
interrupted study keeps what it finished.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from wbwarp.defaults import default_bounds
from wbwarp.device import device_description
from wbwarp.fit.evaluator import Evaluator
from wbwarp.fit.problem import Problem
from wbwarp.fit.replicas import (
    FRESH_REPLICAS,
    REPLICA_NOISE_MM,
    SEARCH_REPLICAS,
    ExpectedCost,
    Replicas,
    fresh_seed,
)
from wbwarp.fit.space import ParameterSpace
from wbwarp.fit.strategy import GlobalSettings
from wbwarp.fit.thesis import published_sets
from wbwarp.metrics.amplitude import growth_table_metric
from wbwarp.output import write_json
from wbwarp.studies.fitting import FitSetup, run_fit

COMMON_SEED = 0xC0
"""Seed of the common fresh ensemble on which every answer and thesis set is compared."""


def _space(nx: int) -> ParameterSpace:
    b = default_bounds(nx)
    return ParameterSpace.build(("L0", "b"), {"L0": b["L0"], "b": b["b"]}, {"D": 1.2, "Q": 0.2, "c": 0.0}, nx)


def _score(problem: Problem, points: dict[str, dict[str, float]], space: ParameterSpace, common: Replicas,
           device: str) -> dict[str, dict]:
    ev = Evaluator(problem, device=device)
    names = list(points)
    pos = np.array([[points[n]["L0"], points[n]["b"]] for n in names])
    costs = ev.replica_costs(space.to_params(pos), 0, common)
    return {n: {**points[n], "expected_cost": ExpectedCost.of(c, common).as_dict()} for n, c in zip(names, costs)}


def _amplitudes(problem: Problem, best: dict[str, float], speed: str, common: Replicas, device: str) -> dict:
    metric = growth_table_metric(speed)
    ev = Evaluator(problem, device=device)
    space = _space(problem.grid.nx)
    z = ev.replica_profiles(space.to_params(np.array([[best["L0"], best["b"]]])), 0, common)[80][0]
    amps = np.array([metric(row) for row in z])
    measured = float(metric(problem.targets[-1].profile))
    return {"model_median_mm": float(np.nanmedian(amps)), "model_q10_mm": float(np.nanquantile(amps, 0.1)),
            "model_q90_mm": float(np.nanquantile(amps, 0.9)), "measured_mm": measured}


def _fits(problem: Problem, seeds: list[int], device: str, budget: dict) -> list[dict]:
    out = []
    for seed in seeds:
        setup = FitSetup(problem.with_replicas(Replicas(budget["replicas"], REPLICA_NOISE_MM, seed)),
                         _space(problem.grid.nx), settings=budget["settings"], seed=seed, device=device,
                         fresh_replicas=budget["fresh"], neighbours=False)
        t0 = time.perf_counter()
        o = run_fit(setup)
        out.append({"seed": seed, "wall_s": time.perf_counter() - t0, "best": {k: o.best[k] for k in ("L0", "b")},
                    "search_cost": o.chosen.search_cost, "expected_cost": o.expected.as_dict(),
                    "single_run_cost": o.single_run_cost, "region": o.region, "regime": o.regime.as_dict(),
                    "stage_wall_s": o.stage_wall_s, "stage_evaluations": o.stage_evaluations,
                    "clamp_fraction": o.clamp["clamp_fraction"]})
    return out


def _fmt(e: dict) -> str:
    return f"{e['mean']:.1f}+-{e['se']:.1f}"


def _lab(folder: Path, speed: str, laps: list[int]) -> Problem:
    d = folder / speed
    if laps == [80]:
        return Problem.from_lab(d / "lap05.txt", [(d / "lap80.txt", 80)], name=speed)
    return Problem.from_lab(d / "laps" / "lap05.txt", [(d / "laps" / f"lap{lap:02d}.txt", lap) for lap in laps],
                            name=speed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lab", type=Path, required=True)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--speeds", default=None, help="comma-separated speed folders (default all with lap05/lap80)")
    ap.add_argument("--heldout", action="store_true", help="also fit laps 10+20+40 and judge lap 80 (0.78, 1.29, 2.08)")
    ap.add_argument("--heldout-only", action="store_true")
    ap.add_argument("--json", type=Path, required=True)
    ap.add_argument("--replicas", type=int, default=SEARCH_REPLICAS, help="search replicas K (default: wbwarp fit's)")
    ap.add_argument("--fresh", type=int, default=FRESH_REPLICAS, help="fresh replicas N (default: wbwarp fit's)")
    ap.add_argument("--budget", default=None, metavar="NxM,BASINS,PARTICLES,ITERS",
                    help="a smaller global budget, for a smoke run (default: wbwarp fit's on the device)")
    args = ap.parse_args()
    settings = None
    if args.budget:
        grid, basins, particles, iters = args.budget.split(",")
        settings = GlobalSettings(coarse=tuple(int(v) for v in grid.split("x")), basins=int(basins),
                                  particles=int(particles), iters=int(iters))
    budget = {"replicas": args.replicas, "fresh": args.fresh, "settings": settings}
    seeds = [int(s) for s in args.seeds.split(",")]
    speeds = args.speeds.split(",") if args.speeds else sorted(
        p.name for p in args.lab.iterdir() if (p / "lap80.txt").exists())
    common = Replicas(args.fresh, REPLICA_NOISE_MM, fresh_seed(COMMON_SEED))
    out: dict = {"device": device_description(args.device), "seeds": seeds, "common_fresh": common.as_dict(),
                 "budget": {"replicas": args.replicas, "fresh": args.fresh, "global": args.budget or "default"},
                 "speeds": [], "heldout": []}
    print(f"device {out['device'].get('name', args.device)}", flush=True)
    print("speed  regime   " + "  ".join(f"seed{s}: L0 b fresh(own) common [s]" for s in seeds) + "  | thesis common",
          flush=True)
    for speed in ([] if args.heldout_only else speeds):
        problem = _lab(args.lab, speed, [80])
        fits = _fits(problem, seeds, args.device, budget)
        points = {f"seed {f['seed']}": f["best"] for f in fits} | published_sets(speed)
        scored = _score(problem, points, _space(problem.grid.nx), common, args.device)
        amps = _amplitudes(problem, fits[0]["best"], speed, common, args.device)
        out["speeds"].append({"speed": speed, "fits": fits, "common": scored, "amplitude_lap80": amps})
        write_json(args.json, out)
        own = {f"seed {f['seed']}": f for f in fits}
        row = "  ".join(f"{f['best']['L0']:8.1f} {f['best']['b']:5.1f} {_fmt(f['expected_cost'])} "
                        f"{_fmt(scored[k]['expected_cost'])} [{f['wall_s']:.1f}]" for k, f in own.items())
        thesis = ", ".join(f"{k} {_fmt(v['expected_cost'])}" for k, v in scored.items() if not k.startswith("seed"))
        print(f"{speed:6s} {fits[0]['regime']['name']:8s} {row} | {thesis}", flush=True)
    if args.heldout or args.heldout_only:
        for speed in ("0.78ms", "1.29ms", "2.08ms"):
            if not (args.lab / speed / "laps").is_dir():
                continue
            train = _lab(args.lab, speed, [10, 20, 40])
            test = _lab(args.lab, speed, [80])
            fits = _fits(train, seeds[:1], args.device, budget)
            points = {"fit 10+20+40": fits[0]["best"]} | published_sets(speed)
            scored = _score(test, points, _space(test.grid.nx), common, args.device)
            out["heldout"].append({"speed": speed, "fits": fits, "lap80": scored})
            write_json(args.json, out)
            cells = ", ".join(f"{k} {_fmt(v['expected_cost'])}" for k, v in scored.items())
            print(f"heldout {speed}: lap-80 expected cost {cells}  [fit {fits[0]['wall_s']:.1f} s]", flush=True)


if __name__ == "__main__":
    main()
