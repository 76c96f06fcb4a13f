"""Fitting: the thesis's cost, batched objective vs single runs, PSO behaviour, the CLI."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wbwarp import surfaces
from wbwarp.cli.main import main
from wbwarp.errors import InputError
from wbwarp.fit import Evaluator, ParameterSpace, Problem, SwarmObjective, run_pso
from wbwarp.metrics.objectives import MultiTargetObjective, Target
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.simulation import Simulation


def thesis_args(lab_dir: Path) -> list[str]:
    d = lab_dir / "2.08ms"
    return ["--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--device", "cpu"]


def test_score_reproduces_thesis_best_cost(lab_dir: Path, capsys: pytest.CaptureFixture) -> None:
    argv = ["score", *thesis_args(lab_dir), "--L0", "4808.84625969", "--b", "50.93852038",
            "--scheme", "cellbedform", "--dtype", "float64", "--nx", "4450"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cost"] == pytest.approx(139.536, rel=1e-3)
    assert out["objective"] == "direct" and out["steps"] == 75
    assert out["L0_mod_nx"] == pytest.approx(358.84625969)
    assert out["targets"][0]["target_wavelength_mm"] > 0 and out["targets"][0]["model_wavelength_mm"] > 0


def small_problem(device: str, landing: str = "nearest", seed: int = 0) -> tuple[SwarmObjective, ParameterSpace, dict[str, float]]:
    """A synthetic measurement on a 256-cell track from known parameters."""
    nx = 256
    h0 = surfaces.random(nx, 1, 1.0, seed=seed)
    known = {"L0": 30.0, "b": 4.0, "D": 1.2, "Q": 0.2}
    options = ModelOptions(landing=landing)
    sim = Simulation(h0, ModelParams.broadcast(1, **known), options, device=device)
    sim.run(20)
    mid = sim.profiles(0)[0]
    sim.run(40)
    targets = [Target(mid - mid.mean(), 20), Target(sim.profiles(0)[0] - sim.profiles(0)[0].mean(), 60)]
    space = ParameterSpace.build(("L0", "b"), {"L0": (10.0, 80.0), "b": (1.0, 8.0)}, {"D": 1.2, "Q": 0.2}, nx)
    problem = Problem(h0, MultiTargetObjective(targets, "direct"), 0, options)
    return SwarmObjective(Evaluator(problem, device=device), space), space, known


def test_batched_objective_equals_loop_of_single_runs(device: str) -> None:
    objective, space, _ = small_problem(device)
    positions = np.random.default_rng(101).uniform(space.lower, space.upper, size=(7, 2))
    batched = objective(positions)
    single = np.array([objective(p[None])[0] for p in positions])
    # FFTW picks different codelets for a batch of 7 and a single row: last-bit differences.
    np.testing.assert_allclose(batched, single, rtol=1e-12, atol=0)
    together = objective.evaluator.profiles(space.to_params(positions))
    for k, p in enumerate(positions):
        alone = objective.evaluator.profiles(space.to_params(p[None]))
        for lap in (20, 60):
            np.testing.assert_array_equal(together[lap][k], alone[lap][0])
    assert objective.evaluator.steps == 60


def test_bounds_are_respected_and_seed_fixes_the_fit(device: str) -> None:
    objective, space, _ = small_problem(device)
    seen: list[np.ndarray] = []

    def recording(positions: np.ndarray) -> np.ndarray:
        seen.append(positions.copy())
        return objective(positions)

    first = run_pso(recording, space, particles=8, iters=12, seed=5)
    allpos = np.concatenate(seen)
    assert allpos.shape == (8 * 12, 2)
    assert np.all(allpos >= space.lower) and np.all(allpos <= space.upper)
    second = run_pso(objective, space, particles=8, iters=12, seed=5)
    assert first.cost_history == second.cost_history
    np.testing.assert_array_equal(first.best_position, second.best_position)
    assert first.cost_history == sorted(first.cost_history, reverse=True)
    assert first.n_evaluations == 96


def test_interrupted_fit_keeps_its_best(device: str) -> None:
    objective, space, _ = small_problem(device)
    costs_seen: list[np.ndarray] = []

    def interrupting(positions: np.ndarray) -> np.ndarray:
        if len(costs_seen) == 4:
            raise KeyboardInterrupt
        c = objective(positions)
        costs_seen.append(c)
        return c

    result = run_pso(interrupting, space, particles=6, iters=50, seed=1)
    assert result.interrupted
    assert len(result.cost_history) == 4
    assert result.best_cost == pytest.approx(float(np.min(np.concatenate(costs_seen))))
    assert objective(result.best_position[None])[0] == pytest.approx(result.best_cost, rel=1e-12)


@pytest.mark.slow
def test_synthetic_self_check_recovers_known_parameters(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """The built-in synthetic case: within 5 % on L0 and 15 % on b (nearest landing makes
    b weakly determined: nearby b give the same landings for most cells)."""
    assert main(["fit", "--out", str(tmp_path / "f"), "--quiet", "--device", "cpu"]) == 0
    said = capsys.readouterr().out
    assert "known 40 recovered" in said and ": PASS (tolerance L0 5 %, b 15 %)" in said
    fit = json.loads((tmp_path / "f" / "fit.json").read_text())
    assert fit["self_check"]["passed"] and fit["self_check"]["tolerance"] == {"L0": 0.05, "b": 0.15}
    assert fit["synthetic"] and not fit["interrupted"]
    assert fit["best"]["L0"] == pytest.approx(fit["known"]["L0"], rel=0.05)
    assert fit["best"]["b"] == pytest.approx(fit["known"]["b"], rel=0.15)
    assert len(fit["cost_history"]) == 100
    # the synthetic case is chaotic: a first pass of 10 runs, the probe's 8, 10 x 100 x 16 replicas, fresh re-scoring
    assert fit["regime"]["name"] == "chaotic" and fit["replicas"]["search"] == 16
    assert fit["n_evaluations"] == sum(s["evaluations"] for s in fit["stages"]) >= 10 + 8 + 1000 * 16 + 256
    for key in ("best_cost", "wall_s", "evaluations_per_s", "device", "L0_mod_nx", "pso", "bounds", "options"):
        assert key in fit
    for name in ("cost_history.png", "profile_lap105.png", "spectrum_lap105.png"):  # start lap 5 + 100
        assert (tmp_path / "f" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fit_on_lab_data_is_no_worse_than_the_thesis(lab_dir: Path, tmp_path: Path) -> None:
    """64 particles x 100 iterations, direct, cellbedform float64 on 4450 x 1: the thesis's
    best cost was 139.54 with 10 x 100 (on 4450 x 40, the same numbers)."""
    out = tmp_path / "fit"
    argv = ["fit", "--replicas", "1", *thesis_args(lab_dir), "--method", "pso", "--particles", "64", "--iters", "100", "--seed", "0",
            "--bounds", "L0=0:4450,b=0:100", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    fit = json.loads((out / "fit.json").read_text())
    assert fit["best_cost"] <= 139.54
    assert 0 <= fit["best"]["L0"] <= 4450 and 0 <= fit["best"]["b"] <= 100
    assert fit["L0_mod_nx"] == pytest.approx(fit["best"]["L0"] % 4450)
    assert (out / "profile_lap80.png").exists() and (out / "spectrum_lap80.png").exists()


def test_two_targets_at_one_lap_each_get_their_figures(lab_dir: Path, tmp_path: Path) -> None:
    d = lab_dir / "2.08ms"
    argv = ["fit", "--replicas", "1", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80",
            "--target", f"{d / 'laps' / 'lap80.txt'}@80", "--nx", "300", "--method", "pso", "--particles", "3",
            "--iters", "2", "--device", "cpu", "--quiet", "--out", str(tmp_path / "o")]
    assert main(argv) == 0
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [
        "cost_history.png", "fit.json", "profile_lap80.png", "profile_lap80_2.png", "spectrum_lap80.png",
        "spectrum_lap80_2.png"]


@pytest.mark.slow
def test_ctrl_c_writes_best_so_far(tmp_path: Path) -> None:
    out = tmp_path / "f"
    proc = subprocess.Popen([sys.executable, "-m", "wbwarp.cli.main", "fit", "--iters", "100000", "--quiet",
                             "--device", "cpu", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".f.tmp-*")) and time.monotonic() < deadline:  # the PSO has begun
        time.sleep(0.2)
    time.sleep(2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    fit = json.loads((out / "fit.json").read_text())
    assert fit["interrupted"] and 0 < fit["iterations_done"] < 100000
    assert fit["best_cost"] == min(fit["cost_history"])


def test_mismatched_grids_are_refused(device: str) -> None:
    objective, space, _ = small_problem(device)
    bad = MultiTargetObjective([Target(np.zeros(100), 10)], "direct")
    with pytest.raises(InputError, match="nx=256"):
        Problem(objective.evaluator.problems[0].initial, bad, 0, ModelOptions())


@pytest.mark.parametrize("extra,expected", [
    (["--fit", "L0,e"], "unknown parameter 'e'"),
    (["--bounds", "L0=0:10,zeta=1:2"], "unknown parameter 'zeta'"),
    (["--bounds", "L0=10:10"], "lo must be < hi"),
    (["--bounds", "L0=0:1,b=0:1,D=0:1.6", "--fit", "L0,b,D"], "D must stay in [0, 1.5)"),
    (["--bounds", "b=0:5", "--fit", "L0"], "b is not fitted"),
    (["--pso", "c1=x"], "--pso"),
    (["--particles", "0"], "--particles"),
])
def test_bad_fit_options(extra: list[str], expected: str, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "o"
    code = main(["fit", "--replicas", "1", "--nx", "64", "--steps", "5", "--iters", "2", "--quiet", "--device", "cpu", "--out", str(out), *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2 and expected in err and "\n" not in err
    assert not out.exists()


def test_target_lap_must_follow_start_lap(lab_dir: Path, capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    d = lab_dir / "2.08ms"
    code = main(["fit", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@5", "--out", str(tmp_path / "o")])
    assert code == 2 and "must come after the start lap 5" in capsys.readouterr().err


@pytest.mark.slow
def test_same_seed_same_fit_in_separate_processes(tmp_path: Path) -> None:
    """Determinism across processes (FFTW plans are chosen without timing)."""
    results = []
    for name in ("a", "b"):
        out = tmp_path / name
        subprocess.run([sys.executable, "-m", "wbwarp.cli.main", "fit", "--iters", "15", "--nx", "256", "--steps", "40",
                        "--device", "cpu", "--quiet", "--seed", "3", "--out", str(out)], check=True, capture_output=True, timeout=300)
        fit = json.loads((out / "fit.json").read_text())
        results.append((fit["best_cost"], fit["best"], fit["cost_history"]))
    assert results[0] == results[1]


def test_synthetic_case_keeps_given_fixed_values(tmp_path: Path) -> None:
    """--L0 0 is a value, not 'unset': the synthetic measurement and the fit both use it."""
    out = tmp_path / "f"
    assert main(["fit", "--replicas", "1", "--fit", "b", "--L0", "0", "--nx", "64", "--steps", "5", "--iters", "2", "--particles", "3",
                 "--quiet", "--device", "cpu", "--out", str(out)]) == 0
    fit = json.loads((out / "fit.json").read_text())
    assert fit["known"]["L0"] == 0.0 and fit["fixed"]["L0"] == 0.0 and fit["best"]["L0"] == 0.0


def test_the_one_pso_driver_follows_pyswarms_optimize_bit_for_bit() -> None:
    """run_pso (the lockstep driver with one swarm) visits exactly the positions that pyswarms's own
    GlobalBestPSO.optimize visits after the same seed, and finds the same best."""
    from wbwarp.fit.swarm_logging import GlobalBestPSO  # pyswarms's class, made without its report.log

    space = ParameterSpace.build(("L0", "b"), {"L0": (0.0, 10.0), "b": (-5.0, 5.0)}, {}, 100)

    def bowl(x: np.ndarray) -> np.ndarray:
        return np.sum((x - np.array([3.0, -1.0])) ** 2, axis=-1) + np.sin(5 * x[:, 0])

    seen: list[np.ndarray] = []

    def recorded(x: np.ndarray) -> np.ndarray:
        seen.append(x.copy())
        return bowl(x)

    np.random.seed(7)
    opt = GlobalBestPSO(n_particles=6, dimensions=2, options={"c1": 0.5, "c2": 0.3, "w": 0.9},
                        bounds=(space.lower, space.upper))
    best_cost, best_pos = opt.optimize(recorded, 20, verbose=False)
    ours = run_pso(bowl, space, particles=6, iters=20, seed=7)
    assert [r.positions.tolist() for r in ours.iterations] == [x.tolist() for x in seen]
    assert ours.best_cost == best_cost and ours.best_position.tolist() == list(best_pos)
