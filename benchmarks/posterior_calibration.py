"""Simulation-based calibration of ``wbwarp posterior`` on the synthetic track (issue 19, item 4).

For data sets i = 0 .. N-1: draw (L0, b) from the flat prior of the self-check (L0 10-100
cells, b 1-10 cells/mm), simulate the 'measurement' as one replica of it (512 cells, 100
laps from a random surface, as the self-check), fit it as a user would (PSO on the expected
cost over 16 replicas, 10 particles x 20 iterations), start the sampler at the fit's best,
and record the 90 % interval's coverage and the rank of the true value among the kept
posterior draws (uniform on [0, 1] when calibrated).

Tolerance: under calibration the number of data sets whose 90 % interval holds the truth
is Binomial(N, 0.9) per parameter; the script reports the central 95 % range of that
distribution and whether the count lies in it (for N = 50: 41-49, i.e. 82-98 %).

    python benchmarks/posterior_calibration.py --sets 50 --device cuda --out sbc.json      # the GPU run
    python benchmarks/posterior_calibration.py --sets 4 --max-steps 150 --device cpu --out sbc_cpu.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.stats import binom

from wbwarp import surfaces
from wbwarp.defaults import SYNTHETIC
from wbwarp.fit.evaluator import Evaluator
from wbwarp.fit.problem import Problem
from wbwarp.fit.pso import SwarmObjective, run_pso
from wbwarp.fit.replicas import Replicas
from wbwarp.fit.space import ParameterSpace
from wbwarp.output import write_json
from wbwarp.studies.posterior import PosteriorSetup, run_posterior


def one_set(i: int, args: argparse.Namespace) -> dict:
    rng = np.random.default_rng(np.random.SeedSequence([args.seed, i]))
    lo = np.array([SYNTHETIC.bounds["L0"][0], SYNTHETIC.bounds["b"][0]])
    hi = np.array([SYNTHETIC.bounds["L0"][1], SYNTHETIC.bounds["b"][1]])
    truth = dict(zip(("L0", "b"), lo + (hi - lo) * rng.random(2)))
    known = {**truth, "D": 1.2, "Q": 0.2}
    h0 = surfaces.builtin_surface("random", SYNTHETIC.nx, 1, dx_mm=1.0, seed=args.seed + i, amplitude_mm=1.0)
    noise = Replicas(2, 1e-3, int(rng.integers(2**31))).noise(h0.shape)[0]
    data = Problem.synthetic(h0 + noise, known, [SYNTHETIC.steps], device=args.device)
    problem = replace(data, initial=h0)
    space = ParameterSpace.build(("L0", "b"), SYNTHETIC.bounds, {"D": 1.2, "Q": 0.2}, SYNTHETIC.nx)
    t0 = time.perf_counter()
    fitted = problem.with_replicas(Replicas(16, 1e-3, args.seed + i))
    fit = run_pso(SwarmObjective(Evaluator(fitted, device=args.device), space), space, 10, args.fit_iters,
                  seed=args.seed + i, keep_history=False)
    start = {n: float(fit.best[n]) for n in space.names}
    t1 = time.perf_counter()
    setup = PosteriorSetup(problem, space, start, replicas=args.replicas, walkers=args.walkers,
                           max_steps=args.max_steps, check_every=args.check_every, seed=args.seed + i,
                           device=args.device, check_repeats=2)
    result = run_posterior(setup)
    kept = result.kept()
    row = {"set": i, "truth": truth, "fit_start": start, "fit_s": t1 - t0, "posterior_s": time.perf_counter() - t1,
           "steps": result.steps, "stop": result.stop_reason, "acceptance": float(result.acceptance.mean())}
    for j, n in enumerate(space.names):
        s = result.summary[n]
        row[n] = {"covered": bool(s["q05"] <= truth[n] <= s["q95"]), "rank": float(np.mean(kept[:, j] < truth[n])),
                  "q05": s["q05"], "median": s["median"], "q95": s["q95"], "r_hat": s["r_hat"], "ess": s["ess"]}
    return row


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sets", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto")
    p.add_argument("--replicas", type=int, default=16)
    p.add_argument("--walkers", type=int, default=16)
    p.add_argument("--max-steps", type=int, default=1000)
    p.add_argument("--check-every", type=int, default=100)
    p.add_argument("--fit-iters", type=int, default=20)
    p.add_argument("--out", type=Path, required=True, help="JSON file of the rows and the coverage")
    args = p.parse_args()
    rows = []
    for i in range(args.sets):
        rows.append(one_set(i, args))
        r = rows[-1]
        print(f"set {i}: truth L0 {r['truth']['L0']:.2f} b {r['truth']['b']:.3f}; " + "; ".join(
            f"{n} 90 % [{r[n]['q05']:.4g}, {r[n]['q95']:.4g}] {'covers' if r[n]['covered'] else 'MISSES'} "
            f"(rank {r[n]['rank']:.2f}, R-hat {r[n]['r_hat']:.2f})" for n in ("L0", "b"))
            + f"; {r['fit_s']:.0f} + {r['posterior_s']:.0f} s", flush=True)
    n = len(rows)
    lo, hi = (int(v) for v in binom.interval(0.95, n, 0.9))
    coverage = {}
    for name in ("L0", "b"):
        k = sum(r[name]["covered"] for r in rows)
        coverage[name] = {"covered": k, "sets": n, "fraction": k / n, "binomial_95_range": [lo, hi],
                          "within_tolerance": lo <= k <= hi}
    write_json(args.out, {"settings": vars(args) | {"out": str(args.out)}, "coverage": coverage, "rows": rows})
    print(json.dumps(coverage))
    return 0


if __name__ == "__main__":
    sys.exit(main())
