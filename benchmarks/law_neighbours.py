"""Is a law's onset answer robust? For each law of a ``wbwarp joint`` record: the lap-80
amplitude per speed at the law's fitted point and at 16 neighbours (a0 +-1e-3 cell, a1 +-1e-4,
b and c +-1e-4), the total cost, and whether each reproduces the onset (the joint's criterion).

    python benchmarks/law_neighbours.py ../shared/data/ibagon2023/density1740_mass1200 joint_b/joint.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from wbwarp.fit import Evaluator, ParameterSpace
from wbwarp.metrics.amplitude import crest_to_trough
from wbwarp.params import ModelOptions
from wbwarp.studies.candidates import candidate_profiles, objective_costs
from wbwarp.studies.joint import onset_answer
from wbwarp.studies.speeds import StudySetup, build_problems, discover

NEIGHBOURS = 16


def main() -> None:
    lab, record = Path(sys.argv[1]), json.loads(Path(sys.argv[2]).read_text())
    runs = discover(lab, record["start_lap"], record["target_lap"])
    v = np.array([r.speed_ms for r in runs])
    nx = record["grid"]["nx"]
    space = ParameterSpace.build(("L0", "b"), {}, {"D": 1.2, "Q": 0.2, "c": 0.0}, nx)
    setup = StudySetup(runs, nx, 1, 1.0, record["start_lap"], record["target_lap"], space, ModelOptions(), "direct",
                       None, "cpu", None)
    problems = build_problems(setup)
    evaluator = Evaluator(problems, device="cpu")
    measured = np.asarray(crest_to_trough(np.stack([p.targets[0].profile for p in problems]), 1.0))
    lap = record["target_lap"]
    for c in record["comparison"]:
        if "a0" not in c:
            continue
        row = record["rows"][0]
        shared = {n: row[f"{c['model']}_{n}"] for n in record["shared"]}
        rng = np.random.default_rng(0)
        sets = [(c["a0"], c["a1"], shared)] + [
            (c["a0"] + rng.uniform(-1e-3, 1e-3), c["a1"] + rng.uniform(-1e-4, 1e-4),
             {n: x + rng.uniform(-1e-4, 1e-4) for n, x in shared.items()}) for _ in range(NEIGHBOURS)]
        cands = [[{"L0": a0 + a1 * v[s] ** c["power"], "D": 1.2, "Q": 0.2, "c": 0.0, **sh} for a0, a1, sh in sets]
                 for s in range(len(runs))]
        prof = candidate_profiles(evaluator, cands)[lap]
        amp = np.array([crest_to_trough(prof[s], 1.0) for s in range(len(runs))])
        costs = np.array([objective_costs([problems[s].targets[0]], {lap: prof[s]}, ["direct"], 1.0)["direct"]
                          for s in range(len(runs))])
        ok = [onset_answer(v, {"data": measured, "law": amp[:, k]})["law"]["reproduces_onset"] for k in range(len(sets))]
        at = int(np.argmin(np.abs(v - 1.29)))
        print(f"{c['model']}: total cost {costs[:, 0].sum():.1f} (neighbours' median {np.median(costs.sum(0)[1:]):.1f}); "
              f"amplitude at {v[at]:.2f} m/s {amp[at, 0]:.2f} mm (neighbours {amp[at, 1:].min():.2f}-{amp[at, 1:].max():.2f}); "
              f"reproduces the onset: {ok[0]}, neighbours {sum(ok[1:])}/{NEIGHBOURS}")


if __name__ == "__main__":
    main()
