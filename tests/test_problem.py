"""The library layer: Problem built from values, and the one Evaluator over batches."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbwarp import surfaces
from wbwarp.errors import InputError
from wbwarp.fit import Evaluator, ParameterSpace, Problem, SwarmObjective
from wbwarp.grid import Grid
from wbwarp.metrics.objectives import MultiTargetObjective, Target
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.profiles import load_profile
from wbwarp.simulation import Simulation

NX = 256


def _problem(seed: int, laps: tuple[int, ...] = (15, 30)) -> Problem:
    rng = np.random.default_rng(seed)
    h0 = surfaces.random(NX, 1, 1.0, seed=seed)
    targets = [(rng.normal(0.0, 1.0, NX), lap) for lap in laps]
    return Problem.from_lab(h0, targets, Grid(NX, 1), start_lap=5, name=f"p{seed}")


def _params(members: int, seed: int) -> ModelParams:
    rng = np.random.default_rng(seed)
    return ModelParams.broadcast(members, L0=rng.uniform(-20, 120, members), b=rng.uniform(0, 10, members))


def test_several_problems_in_one_batch_equal_each_alone() -> None:
    problems = [_problem(1), _problem(2, (20, 30)), _problem(3)]
    together = Evaluator(problems, device="cpu")
    assign = np.array([0, 1, 2, 1, 0, 2, 2])
    params = _params(assign.size, 7)
    both = together.evaluate(params, assign)
    assert together.laps == (15, 20, 30) and together.steps == 25
    for k, a in enumerate(assign):
        alone = Evaluator(problems[a], device="cpu").evaluate(params.member(k))
        for lap in problems[a].laps:
            np.testing.assert_array_equal(both.profiles[lap][k], alone.profiles[lap][0])
        # FFTW's codelets differ with the batch size: last-bit differences only.
        assert both.costs[k] == pytest.approx(alone.costs[0], rel=1e-12)
    assert together.timings.evaluations == assign.size


def test_per_member_initial_surfaces() -> None:
    problem = _problem(4)
    params = _params(3, 8)
    initial = np.stack([surfaces.random(NX, 1, 1.0 + k, seed=10 + k) for k in range(3)])
    evaluator = Evaluator(problem, device="cpu")
    got = evaluator.profiles(params, initial=initial)
    for k in range(3):
        sim = Simulation(initial[k], params.member(k), ModelOptions(), device="cpu")
        sim.run(10)
        np.testing.assert_array_equal(got[15][k], sim.profiles(0)[0])
    again = evaluator.profiles(params)  # back to the problem's own surface on the same buffers
    sim = Simulation(problem.initial, params, ModelOptions(), device="cpu")
    sim.run(25)
    np.testing.assert_array_equal(again[30], sim.profiles(0))
    with pytest.raises(InputError, match="per-member surfaces"):
        evaluator.profiles(params, initial=initial[:2])


def test_swarm_objective_shapes() -> None:
    problems = [_problem(5), _problem(6)]
    space = ParameterSpace.build(("L0", "b"), {"L0": (-50.0, 200.0), "b": (0.0, 10.0)}, {"D": 1.2, "Q": 0.2}, NX)
    objective = SwarmObjective(Evaluator(problems, device="cpu"), space)
    pos = np.random.default_rng(9).uniform(space.lower, space.upper, (2, 3, 2))
    lockstep = objective(pos)
    assert lockstep.shape == (2, 3)
    single = SwarmObjective(Evaluator(problems[1], device="cpu"), space)(pos[1])
    np.testing.assert_allclose(lockstep[1], single, rtol=1e-12)


def test_from_lab_files_equal_arrays(lab_dir: Path) -> None:
    d = lab_dir / "2.08ms"
    grid = Grid(800, 2)
    from_files = Problem.from_lab(d / "lap05.txt", [(d / "lap80.txt", 80)], grid)
    arrays = Problem.from_lab(load_profile(d / "lap05.txt", 800), [(load_profile(d / "lap80.txt", 800), 80)], grid)
    np.testing.assert_array_equal(from_files.initial, arrays.initial)
    np.testing.assert_array_equal(from_files.targets[0].profile, arrays.targets[0].profile)
    assert from_files.initial.shape == (2, 800) and from_files.cut_row == 1 and from_files.steps == 75
    assert from_files.target_sources == (str((d / "lap80.txt").resolve()),) and from_files.initial_source.startswith("file ")


def test_synthetic_measurement_is_the_simulation_plus_noise() -> None:
    h0 = surfaces.random(NX, 1, 1.0, seed=3)
    known = {"L0": 30.0, "b": 4.0, "D": 1.2, "Q": 0.2}
    problem = Problem.synthetic(h0, known, [12], start_lap=2, noise_mm=0.05, seed=4, device="cpu")
    sim = Simulation(h0, ModelParams.broadcast(1, **known), device="cpu")
    sim.run(10)
    z = sim.profiles(0)[0] + np.random.default_rng(4).normal(0.0, 0.05, NX)
    np.testing.assert_array_equal(problem.targets[0].profile, z - z.mean())
    assert problem.laps == (12,) and problem.start_lap == 2


@pytest.mark.parametrize("make, message", [
    (lambda: Problem(np.zeros((1, 64)), MultiTargetObjective([Target(np.ones(32), 9)]), 5), "nx=64"),
    (lambda: Problem(np.zeros((1, 64)), MultiTargetObjective([Target(np.ones(64), 5)]), 5), "after the start lap 5"),
    (lambda: Problem(np.zeros((2, 64)), MultiTargetObjective([Target(np.ones(64), 9)]), 5, cut_row=2), "cut_row 2"),
    (lambda: Problem.from_lab(np.zeros(64), [], Grid(64, 1)), "at least one"),
    (lambda: Evaluator([_problem(1), Problem(np.zeros((1, NX)), MultiTargetObjective([Target(np.ones(NX), 9)]), 4)]),
     "start lap"),
])
def test_bad_problems_are_refused(make, message: str) -> None:
    with pytest.raises(InputError, match=message):
        make()
