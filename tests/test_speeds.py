"""The speed study: lockstep swarms, the batched multi-speed objective, and ``wbwarp speeds``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from wbwarp import surfaces
from wbwarp.cli import main as cli_main
from wbwarp.studies.speeds_study import COLUMNS
from wbwarp.errors import InputError
from wbwarp.fit.evaluator import Evaluator
from wbwarp.fit.problem import Problem
from wbwarp.fit.pso import SwarmObjective, run_pso
from wbwarp.fit.space import ParameterSpace
from wbwarp.metrics.objectives import MultiTargetObjective, Target
from wbwarp.params import ModelOptions
from wbwarp.profiles import load_profile
from wbwarp.fit.lockstep import run_lockstep_pso
from wbwarp.studies.speeds import EXPECTED_COLUMNS, StudySetup, discover, run_study

NX = 800


@pytest.fixture
def main(monkeypatch: pytest.MonkeyPatch):
    """``wbwarp.cli.main.main`` with ``speeds`` among the commands."""
    if "speeds" not in cli_main.COMMANDS:
        monkeypatch.setattr(cli_main, "COMMANDS", [*cli_main.COMMANDS, "speeds"])
    return cli_main.main


def _same(a, b) -> None:
    """Two FitResults agree bit for bit."""
    np.testing.assert_array_equal(a.best_position, b.best_position)
    assert a.best_cost == b.best_cost and a.cost_history == b.cost_history
    np.testing.assert_array_equal(a.last_positions, b.last_positions)
    np.testing.assert_array_equal(a.last_costs, b.last_costs)
    assert a.n_evaluations == b.n_evaluations


def test_lockstep_swarms_equal_separate_run_pso() -> None:
    space = ParameterSpace.build(("L0", "b"), {"L0": (0.0, 10.0), "b": (-5.0, 5.0)}, {}, 100)
    centres = np.array([[2.0, 1.0], [7.0, -3.0], [5.0, 4.0]])

    def bowl(c: np.ndarray):
        return lambda x: np.sum((x - c) ** 2, axis=-1)

    batched = run_lockstep_pso(lambda x: np.sum((x - centres[:, None, :]) ** 2, axis=-1), 3, space,
                               particles=5, iters=15, seed=11)
    for c, fit in zip(centres, batched):
        _same(fit, run_pso(bowl(c), space, particles=5, iters=15, seed=11))
    assert np.linalg.norm(batched[1].best_position - centres[1]) < 1.0


def test_each_speed_equals_its_own_fit(lab_dir: Path) -> None:
    """2 speeds x 3 particles as one batch give what `wbwarp fit` gives on each speed alone."""
    runs = discover(lab_dir, 5, 80, ["1.03", "2.08ms"])
    assert [r.name for r in runs] == ["1.03ms", "2.08ms"]
    space = ParameterSpace.build(("L0", "b"), {}, {"D": 1.2, "Q": 0.2}, NX)
    setup = StudySetup(runs, NX, 1, 1.0, 5, 80, space, ModelOptions(), "direct", None, "cpu", None)
    study = run_study(setup, particles=3, iters=3, pso={"c1": 0.5, "c2": 0.3, "w": 0.9}, seed=4)
    for run, result in zip(runs, study.results):
        h0 = surfaces.extrude(load_profile(run.initial, NX), 1)
        objective = MultiTargetObjective([Target(load_profile(run.target, NX), 80)], "direct", 1.0)
        alone = run_pso(SwarmObjective(Evaluator(Problem(h0, objective, 5), device="cpu"), space), space, 3, 3, seed=4)
        _same(result.fit, alone)
    assert study.evaluations == 2 * 3 * 3 and not study.interrupted


def test_discover_refuses_missing_runs(lab_dir: Path, tmp_path: Path) -> None:
    assert [r.name for r in discover(lab_dir, 5, 80)] == ["0.52ms", "0.78ms", "1.03ms", "1.29ms", "1.55ms", "2.08ms",
                                                          "2.61ms", "3.15ms"]
    with pytest.raises(InputError, match="9.99ms/lap05.txt: no such file"):
        discover(lab_dir, 5, 80, ["9.99"])
    with pytest.raises(InputError, match="lap40.txt: no such file"):
        discover(lab_dir, 5, 40, ["1.03"])
    with pytest.raises(InputError, match="no <speed>ms/ subfolders"):
        discover(tmp_path, 5, 80)
    with pytest.raises(InputError, match="no such folder"):
        discover(tmp_path / "absent", 5, 80)


def test_cli_writes_table_json_and_plot(lab_dir: Path, tmp_path: Path, main, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "sp"
    assert main(["speeds", "--replicas", "1", str(lab_dir), "--speeds", "1.03,1.29", "--method", "pso", "--particles", "3", "--iters", "2",
                 "--nx", str(NX),
                 "--device", "cpu", "--quiet", "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "1.03ms" in said and "1.29ms" in said and str(out) in said
    with (out / "speeds.csv").open(newline="") as f:
        table = list(csv.DictReader(f))
    assert tuple(table[0]) == COLUMNS + EXPECTED_COLUMNS and [r["speed"] for r in table] == ["1.03ms", "1.29ms"]
    assert all(r[c] == "" for r in table for c in EXPECTED_COLUMNS)  # one plain run: no expected cost
    cells = {c for r in table for c in r.values()}
    assert not cells & {"nan", "True", "False"} and cells & {"true", "false"}  # as sweep.csv: missing is ''

    for r in table:
        assert float(r["L0_mod_nx"]) == pytest.approx(float(r["L0"]) % NX)
        assert float(r["amplitude_data_mm"]) > 0 and float(r["amplitude_model_mm"]) >= 0
        assert float(r["amplitude_table_mm"]) > 0 and int(r["evaluations"]) == 6
    record = json.loads((out / "speeds.json").read_text())
    assert record["members_per_iteration"] == 6 and record["wall_s"] > 0 and record["evaluations"] == 12
    assert len(record["speeds"][0]["cost_history"]) == 2 and record["device"]["device"] == "cpu"
    assert record["summary"]["spearman_L0_vs_speed"] is None  # fewer than 3 speeds
    assert (out / "speeds.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("argv, message", [
    (["--speeds", "4.2"], "4.2ms/lap05.txt: no such file"),
    (["--target-lap", "5"], "--target-lap: lap 5 must come after the start lap 5 (--start-lap)"),
    (["--fit", "L0,X"], "unknown parameter 'X'"),
    (["--cut-row", "3"], "--cut-row 3"),
])
def test_cli_bad_input(lab_dir: Path, tmp_path: Path, main, capsys: pytest.CaptureFixture,
                       argv: list[str], message: str) -> None:
    assert main(["speeds", str(lab_dir), *argv, "--out", str(tmp_path / "o")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_cli_interrupted_keeps_the_iterations_done(lab_dir: Path, tmp_path: Path, main,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    evaluate = SwarmObjective.__call__
    calls = []

    def interrupt_second(self, positions: np.ndarray) -> np.ndarray:
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return evaluate(self, positions)

    monkeypatch.setattr(SwarmObjective, "__call__", interrupt_second)
    out = tmp_path / "sp"
    assert main(["speeds", "--replicas", "1", str(lab_dir), "--speeds", "1.29,2.08", "--method", "pso", "--particles", "2", "--iters", "5",
                 "--nx", str(NX),
                 "--device", "cpu", "--quiet", "--out", str(out)]) == 130
    record = json.loads((out / "speeds.json").read_text())
    assert record["interrupted"] and [len(s["cost_history"]) for s in record["speeds"]] == [1, 1]
    assert (out / "speeds.csv").is_file() and (out / "speeds.png").is_file()


def test_cli_global_method_beats_pure_creep_and_labels_amplitudes(lab_dir: Path, tmp_path: Path, main) -> None:
    """The default (global) method: its landscape includes b = 0, so no speed ends worse than
    pure creep; the record names which amplitude is measured and which is a model's."""
    out = tmp_path / "sp"
    assert main(["speeds", "--replicas", "1", str(lab_dir), "--speeds", "0.52,2.08", "--nx", str(NX), "--coarse", "5x3", "--basins", "1",
                 "--refine-particles", "2", "--refine-iters", "2", "--device", "cpu", "--quiet", "--out", str(out)]) == 0
    with (out / "speeds.csv").open(newline="") as f:
        table = list(csv.DictReader(f))
    for r in table:
        assert r["method"] == "global" and r["regime"] in ("none", "partial", "full")
        assert float(r["cost"]) <= float(r["cost_pure_creep"])
        assert int(r["evaluations"]) == 15 + 4
        assert float(r["cost_neighbours_q10"]) <= float(r["cost_neighbours_median"]) <= float(r["cost_neighbours_q90"])
    # no ripples at 0.52 m/s: the neighbours of b = 0 score the best cost itself
    assert float(table[0]["cost_neighbours_median"]) == pytest.approx(float(table[0]["cost"]), rel=1e-9)
    assert table[0]["regime"] == "none"  # 0.52 m/s: no ripples, b = 0 wins
    record = json.loads((out / "speeds.json").read_text())
    assert "not a measurement" in record["amplitude_metric"]
    assert record["speeds"][1]["thesis_costs"]["thesis best fit"] > 0
    assert record["speeds"][0]["stage_evaluations"] == {"landscape": 15, "refine": 4}


def test_global_study_equals_each_speed_alone(lab_dir: Path) -> None:
    from wbwarp.fit.strategy import GlobalSettings, global_fit
    from wbwarp.studies.speeds import build_problems, run_global_study

    runs = discover(lab_dir, 5, 80, ["1.29", "2.08"])
    space = ParameterSpace.build(("L0", "b"), {}, {"D": 1.2, "Q": 0.2}, NX)
    setup = StudySetup(runs, NX, 1, 1.0, 5, 80, space, ModelOptions(), "direct", None, "cpu", None)
    settings = GlobalSettings(coarse=(5, 3), basins=2, particles=2, iters=2)
    study = run_global_study(setup, settings, seed=3)
    for problem, result in zip(build_problems(setup), study.results):
        alone = global_fit(Evaluator(problem, device="cpu"), space, settings, seed=3)[0]
        _same(result.fit, alone.result)
        np.testing.assert_array_equal(result.global_fit.landscape.costs, alone.landscape.costs)


def test_lockstep_refuses_an_untested_pyswarms(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.metadata

    from wbwarp.fit import lockstep

    lockstep.check_pyswarms_version()  # the installed one is tested
    monkeypatch.setattr(importlib.metadata, "version", lambda name: "1.4.0")
    space = ParameterSpace.build(("L0",), {"L0": (0.0, 1.0)}, {"b": 1.0, "D": 1.2, "Q": 0.2}, 10)
    with pytest.raises(RuntimeError, match=r"pyswarms 1\.4\.0: the lockstep speed study follows"):
        run_lockstep_pso(lambda x: x.sum(axis=-1), 1, space, particles=2, iters=1)


def test_csv_cells_are_written_one_way() -> None:
    from wbwarp.tables import csv_cell

    assert [csv_cell(v) for v in (None, float("nan"), np.float32("nan"), True, np.bool_(False), 3, np.int64(4),
                                  "x", 0.1, np.float64(2.5), float("inf"))] == [
        "", "", "", "true", "false", "3", "4", "x", "0.1", "2.5", "inf"]
