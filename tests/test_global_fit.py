"""The global strategy, the landscape, default bounds and honest L0 reporting."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from wbwarp import surfaces
from wbwarp.cli.main import main
from wbwarp.errors import InputError
from wbwarp.fit import Evaluator, ParameterSpace, Problem
from wbwarp.fit.clamp import clamp_fraction, clamp_report
from wbwarp.fit.landscape import Landscape, LandscapeAxes, chunk_costs, compute_landscape
from wbwarp.fit.replicas import Replicas
from wbwarp.fit.strategy import GlobalSettings, global_fit
from wbwarp.fit.thesis import BEST_2_08, GROWTH_TABLE_PARAMS
from wbwarp.grid import Grid
from wbwarp.params import ModelParams
from wbwarp.studies.amplitude_growth import load_growth_table

WELL = np.array([5000.3, 31.7])
"""The analytic landscape's global minimum (cost 0), narrower than one coarse grid step."""


class AnalyticLandscape:
    """A known cost over (L0, b): a narrow global well (cost 0 at :data:`WELL`), a wide
    decoy basin (cost 0.3) that wins on the coarse grid, and ripples everywhere else."""

    problems = ("analytic",)
    replicas = Replicas()  # a deterministic cost: one plain "run" a point

    def __init__(self) -> None:
        self.evaluations = 0

    def costs(self, params: ModelParams, assign=None) -> np.ndarray:
        self.evaluations += params.members
        L0, b = params.L0, params.b
        well = np.exp(-((L0 - WELL[0]) / 40.0) ** 2 - ((b - WELL[1]) / 3.0) ** 2)
        decoy = 0.7 * np.exp(-((L0 - 1500.0) / 800.0) ** 2 - ((b - 70.0) / 30.0) ** 2)
        return 1.0 - np.maximum(well, decoy) + 0.02 * (1 + np.sin(L0 / 7.0) * np.cos(b / 3.0))


SPACE = ParameterSpace.build(("L0", "b"), {}, {"D": 1.2, "Q": 0.2}, 4450)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_default_strategy_finds_the_narrow_global_well(seed: int) -> None:
    landscape = AnalyticLandscape()
    fit = global_fit(landscape, SPACE, GlobalSettings(), seed=seed)[0]  # type: ignore[arg-type]
    coarse_best = fit.landscape.best()
    assert coarse_best.position["L0"] == pytest.approx(1500, abs=200)  # the decoy wins the coarse pass
    assert np.min(fit.landscape.costs) > 0.3
    assert fit.result.best_cost < 0.03
    assert abs(fit.result.best["L0"] - WELL[0]) < 8 and abs(fit.result.best["b"] - WELL[1]) < 0.6
    assert fit.best_basin != 1
    budget = GlobalSettings().evaluations(SPACE)
    assert fit.stage_evaluations == budget and landscape.evaluations == sum(budget.values())
    assert fit.result.n_evaluations == sum(budget.values())
    assert fit.result.cost_history == sorted(fit.result.cost_history, reverse=True)


def test_default_bounds_contain_every_thesis_set() -> None:
    lo, hi = SPACE.lower, SPACE.upper
    assert lo[0] < 0 and hi[0] > 4450 and lo[1] == 0
    for params in [*GROWTH_TABLE_PARAMS.values(), BEST_2_08, {"L0": 6794.85, "b": 10.0}]:
        assert lo[0] <= params["L0"] <= hi[0] and lo[1] <= params["b"] <= hi[1]


def _small_problem(nx: int = 300) -> Problem:
    h0 = surfaces.random(nx, 1, 1.0, seed=2)
    target = surfaces.random(nx, 1, 2.0, seed=3)[0]
    return Problem.from_lab(h0, [(target, 25)], Grid(nx, 1), start_lap=5)


def test_negative_L0_exercises_the_clamp() -> None:
    """All jumps clamped at L0 = -1000 (b h < 1000 everywhere): exactly pure creep (b = 0);
    at L0 = -5 some are and some are not, counted as the numpy reference says."""
    problem = _small_problem()
    evaluator = Evaluator(problem, device="cpu")
    params = ModelParams.broadcast(3, L0=[-1000.0, 0.0, -5.0], b=[50.0, 0.0, 20.0])
    profiles = evaluator.profiles(params)
    np.testing.assert_array_equal(profiles[25][0], profiles[25][1])
    fractions = clamp_fraction(problem, params)
    assert fractions[0] == 1.0 and fractions[1] == 0.0 and 0 < fractions[2] < 1
    h = problem.initial[None].copy()
    from wbwarp import reference

    cut = 0
    one = params.member(2)
    for _ in range(problem.steps):
        crept = reference.creep(h, one.D)
        cut += np.count_nonzero(-5.0 + 20.0 * crept < 0)
        h = reference.step(h, one, problem.options)
    assert fractions[2] == cut / (problem.steps * 300)


def test_clamp_fraction_of_the_thesis_fit(lab_dir: Path) -> None:
    d = lab_dir / "2.08ms"
    problem = Problem.from_lab(d / "lap05.txt", [(d / "lap80.txt", 80)])
    thesis = clamp_report(problem, {"L0": 4808.85, "b": 50.94, "D": 1.2, "Q": 0.2})
    assert thesis["clamp_fraction"] == 0.0 and thesis["clamp_fraction_L0_mod_nx"] > 0
    assert not thesis["L0_mod_nx_equivalent"] and "NOT equivalent" in thesis["L0_mod_nx_note"]
    shifted = clamp_fraction(problem, ModelParams.broadcast(1, L0=358.85, b=50.94))[0]
    assert shifted == thesis["clamp_fraction_L0_mod_nx"] > 0


def test_growth_table_rows_are_laps_5_plus_n(lab_dir: Path) -> None:
    table = load_growth_table(lab_dir / "amplitude_growth.csv")
    assert table.model_laps[0] == 6 and table.model_laps[-1] == 155
    assert table.at_lap("2.08ms", 80) == table.column("2.08ms")[74]  # row n = 75
    assert np.isnan(table.at_lap("2.08ms", 5))


def test_landscape_chunks_are_independent() -> None:
    """Chunks in any order, in fresh evaluators, give the same costs as one pass; an
    interrupted pass keeps its chunks and resumes."""
    problem = _small_problem(200)
    space = ParameterSpace.build(("L0", "b"), {"L0": (-50.0, 250.0), "b": (0.0, 10.0)}, {"D": 1.2, "Q": 0.2}, 200)
    grid = LandscapeAxes.over(space, (7, 3))
    whole = compute_landscape(Evaluator(problem, device="cpu"), grid, 4)
    assert grid.chunk_count(4) == 6 and whole.evaluations == 21 and not whole.interrupted
    for k in (5, 2, 0):
        got = chunk_costs(Evaluator(problem, device="cpu"), grid, k, 4)
        np.testing.assert_allclose(got, whole.costs.ravel()[grid.chunk_members(k, 4)], rtol=1e-12)
    partial = whole.costs.ravel().copy()
    partial[8:] = np.nan
    resumed = compute_landscape(Evaluator(problem, device="cpu"), grid, 4, costs=partial)
    np.testing.assert_array_equal(resumed.costs.ravel()[:8], whole.costs.ravel()[:8])
    np.testing.assert_allclose(resumed.costs, whole.costs, rtol=1e-12)


def test_basins_and_confidence_region() -> None:
    x = np.linspace(0, 10, 11)
    grid = LandscapeAxes(("L0", "b"), (x, x[:5]), {})
    costs = np.full((11, 5), 10.0)
    costs[2, 1], costs[8, 3], costs[9, 3], costs[5, 0] = 1.0, 1.04, 1.2, 3.0
    basins = Landscape(grid, costs).basins(5, separation=1)
    assert [(b.index, b.cost) for b in basins] == [((2, 1), 1.0), ((8, 3), 1.04), ((5, 0), 3.0), ((0, 0), 10.0)]
    region = Landscape(grid, costs).confidence_region(0.05)
    assert region["points"] == 2 and region["pieces"] == 2 and region["ranges"]["L0"] == (2.0, 8.0)


def test_landscape_cli(lab_dir: Path, tmp_path: Path) -> None:
    d = lab_dir / "2.08ms"
    out = tmp_path / "ls"
    assert main(["landscape", "--replicas", "1", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80",
                 "--x", "L0=4700:4900:5", "--y", "b=40:60:3", "--device", "cpu", "--quiet", "--chunk", "4",
                 "--out", str(out), "--rrd", str(tmp_path / "ls.rrd")]) == 0
    costs = np.load(out / "landscape.npy")
    assert costs.shape == (5, 3) and np.all(np.isfinite(costs))
    with (out / "basins.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[0]["cost"]) == costs.min() and [float(r["cost"]) for r in rows] == sorted(float(r["cost"]) for r in rows)
    record = json.loads((out / "landscape.json").read_text())
    assert record["chunks"] == 4 and record["evaluations"] == 15
    thesis = {t["label"]: t["cost"] for t in record["thesis_points"]}
    assert thesis["thesis best fit"] == pytest.approx(139.536, rel=1e-4)
    assert record["confidence_region"]["best_cost"] == costs.min()
    assert (out / "landscape.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "ls.rrd").stat().st_size > 0


def test_fine_resolution_is_one_cell_of_L0_within_the_budget() -> None:
    from wbwarp.device import cuda_count
    from wbwarp.fit.strategy import FINE_BUDGET

    assert GlobalSettings().counts(SPACE) == (166, 21)
    assert GlobalSettings(resolution="fine").counts(SPACE) == (8234, 101)  # -1112.5..7120 by 1 cell, b 0..100 by 1
    grid = LandscapeAxes.over(SPACE, (8234, 101))
    assert np.diff(grid.axes[0]).max() <= 1.0 and np.diff(grid.axes[1]).max() <= 1.0
    space3 = ParameterSpace.build(("L0", "b", "c"), {}, {"D": 1.2, "Q": 0.2}, 4450)
    counts = GlobalSettings(resolution="fine").counts(space3)
    assert int(np.prod(counts)) <= FINE_BUDGET and min(counts) >= 2
    assert int(np.prod(counts)) > 0.9 * FINE_BUDGET  # the budget is used, not wasted
    expected = "fine" if cuda_count() else "coarse"
    assert GlobalSettings.for_device("auto").resolution == expected
    assert GlobalSettings.for_device("cpu") == GlobalSettings()
    with pytest.raises(InputError, match="resolution"):
        GlobalSettings(resolution="medium").check()


def test_fine_landscape_lands_in_the_narrow_well_before_refining() -> None:
    landscape = AnalyticLandscape()
    fit = global_fit(landscape, SPACE, GlobalSettings(resolution="fine", chunk=65536), seed=0)[0]  # type: ignore[arg-type]
    best = fit.landscape.best().position
    assert abs(best["L0"] - WELL[0]) <= 1.0 and abs(best["b"] - WELL[1]) <= 1.0
    assert fit.stage_evaluations["landscape"] == 8234 * 101
    assert fit.result.best_cost <= float(np.min(fit.landscape.costs))


def test_fit_help_states_the_default_bounds(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    said = " ".join(capsys.readouterr().out.split())
    assert "-1112.5:7120" in said and "b=0:100" in said and "--method" in said


@pytest.mark.slow
def test_fit_default_is_global_and_says_so(lab_dir: Path, tmp_path: Path) -> None:
    d = lab_dir / "1.29ms"
    out = tmp_path / "f"
    assert main(["fit", "--replicas", "1", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--nx", "1500",
                 "--coarse", "9x5", "--basins", "2", "--refine-particles", "4", "--refine-iters", "3",
                 "--device", "cpu", "--quiet", "--out", str(out)]) == 0
    fit = json.loads((out / "fit.json").read_text())
    assert fit["method"] == "global"
    stages = {s["stage"]: s for s in fit["stages"]}
    assert stages["landscape"]["evaluations"] == 45 and stages["refine"]["evaluations"] == 2 * 4 * 3
    assert stages["fresh"]["evaluations"] == 8  # one replica: the answer on the probe's 8 fresh replicas
    assert fit["n_evaluations"] == 45 + 24 + 8 and fit["regime"]["name"] == "plain"
    assert fit["best_cost"] <= stages["landscape"]["best_cost"]
    assert fit["bounds"]["L0"] == [-375.0, 2400.0]
    assert set(fit["clamp"]) >= {"clamp_fraction", "clamp_fraction_L0_mod_nx", "L0_mod_nx_equivalent"}
    around = fit["neighbourhood"]
    assert around["points"] == 32 and around["cost_at_best"] == pytest.approx(fit["best_cost"], rel=1e-12)
