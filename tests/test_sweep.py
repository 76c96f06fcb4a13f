"""``wbwarp sweep``: grid definition, rows equal to single runs, plots, interruption and resume."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wbwarp import ModelParams, Simulation, surfaces
from wbwarp.cli import sweep as cli_sweep
from wbwarp.cli.main import main
from wbwarp.cli.syntax import parse_axis
from wbwarp.fit.evaluator import Evaluator
from wbwarp.fit.problem import Problem
from wbwarp.metrics.amplitude import crest_to_trough
from wbwarp.metrics.objectives import MultiTargetObjective, Target
from wbwarp.metrics.spectra import DETERMINISTIC, dominant_wavelength, rms
from wbwarp.output import OutputDir
from wbwarp.params import PARAM_NAMES, ModelOptions
from wbwarp.profiles import load_profile
from wbwarp.report.sweep_figures import curves_figure, heatmap_figure
from wbwarp.studies.inputs import RunInputs
from wbwarp.studies.sweep import CSV_HEADER
from wbwarp.studies.sweep_plan import Axis, SweepPlan
from wbwarp.studies.sweep_study import finish_sweep, run_sweep, sweep_definition, sweep_setup
from wbwarp.studies.sweep_table import read_table
from wbwarp.studies.workfolder import WorkFolder

from support import InterruptAfterFirstChunk, profile_file

SMALL = ["sweep", "--nx", "200", "--ny", "2", "--steps", "30", "--device", "cpu", "--quiet"]


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def single_run(h0: np.ndarray, row: dict[str, str], steps: int) -> np.ndarray:
    """The cut profile (nx,) of one member run alone."""
    params = ModelParams.broadcast(1, **{n: float(row[n]) for n in PARAM_NAMES})
    sim = Simulation(h0, params, device="cpu")
    sim.run(steps)
    return sim.profiles()[0].astype(np.float64)


# --- the grid --------------------------------------------------------------------------


def test_vary_is_a_linspace() -> None:
    axis = parse_axis("L0=100:4400:64", "--vary")
    assert axis == Axis("L0", 100.0, 4400.0, 64)
    np.testing.assert_array_equal(axis.values, np.linspace(100, 4400, 64))
    np.testing.assert_array_equal(parse_axis("D=0.5:0.5:1", "--vary").values, [0.5])


def test_grid_and_one_at_a_time_members() -> None:
    base = {"L0": 40.0, "b": 5.0, "D": 1.2, "Q": 0.2}
    axes = (parse_axis("L0=10:30:3", "--vary"), parse_axis("b=1:2:2", "--vary"))
    grid = SweepPlan(axes, False, base, ("random", "flat"))
    members = grid.members()
    assert grid.size == len(members) == 12
    assert [m.index for m in members] == list(range(12))
    assert [(m.params["L0"], m.params["b"]) for m in members[:6]] == [
        (10, 1), (10, 2), (20, 1), (20, 2), (30, 1), (30, 2)]
    assert {m.initial for m in members[:6]} == {"random"} and {m.initial for m in members[6:]} == {"flat"}
    oat = SweepPlan(axes, True, base, ("random",)).members()
    assert [(m.params["L0"], m.params["b"]) for m in oat] == [(10, 5), (20, 5), (30, 5), (40, 1), (40, 2)]
    assert SweepPlan.from_dict(grid.as_dict()) == grid


@pytest.mark.parametrize("argv, message", [
    (["--vary", "L0"], "--vary L0: expected NAME=lo:hi:count"),
    (["--vary", "L0=1:2"], "--vary L0=1:2: expected NAME=lo:hi:count"),
    (["--vary", "X=1:2:3"], "unknown parameter 'X'"),
    (["--vary", "L0=1:2:0"], "count must be >= 1"),
    (["--vary", "L0=1:2:x"], "count 'x' is not an integer"),
    (["--vary", "L0=a:2:3"], "lo and hi must be numbers"),
    (["--vary", "L0=5:1:3"], "lo must be <= hi"),
    (["--vary", "D=0:1.5:3"], "D must stay in"),
    (["--vary", "D=-0.1:1:3"], "D must stay in"),
    (["--vary", "Q=-1:1:3"], "Q must be >= 0"),
    (["--vary", "L0=1:2:2", "--vary", "L0=3:4:2"], "varied twice"),
    (["--one-at-a-time"], "--one-at-a-time"),
    ([], "nothing varies"),
    (["--vary-initial", "flat,bumpy"], "unknown surface 'bumpy'"),
    (["--vary-initial", "measured,flat"], "--vary-initial measured: needs --initial"),
    (["--vary", "L0=1:2:2", "--chunk", "0"], "--chunk 0"),
])
def test_bad_options_are_input_errors(argv: list[str], message: str, tmp_path: Path,
                                      capsys: pytest.CaptureFixture) -> None:
    assert main([*SMALL, *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists() and not (tmp_path / "o.partial").exists()


def test_resume_needs_the_folder(capsys: pytest.CaptureFixture) -> None:
    assert main([*SMALL, "--vary", "L0=1:2:2", "--resume"]) == 2
    assert "--resume: give --out" in capsys.readouterr().err


# --- rows equal single runs -------------------------------------------------------------


def test_rows_equal_single_runs_and_do_not_depend_on_the_chunk(tmp_path: Path) -> None:
    vary = ["--vary", "L0=15:45:3", "--vary", "b=2:6:3"]
    assert main([*SMALL, *vary, "--chunk", "4", "--out", str(tmp_path / "a")]) == 0
    assert main([*SMALL, *vary, "--out", str(tmp_path / "b")]) == 0
    text = (tmp_path / "a" / "sweep.csv").read_text()
    assert text == (tmp_path / "b" / "sweep.csv").read_text()
    assert text.split("\n", 1)[0] == CSV_HEADER
    table = rows(tmp_path / "a" / "sweep.csv")
    assert len(table) == 9 and all(r["cost"] == "" and r["initial"] == "random" for r in table)
    h0 = surfaces.random(200, 2, amplitude_mm=1.0, seed=0)
    for r in (table[0], table[5], table[8]):
        z = single_run(h0, r, 30)
        assert float(r["amplitude_mm"]) == crest_to_trough(z)
        assert float(r["rms_mm"]) == rms(z)
        assert float(r["wavelength_mm"]) == dominant_wavelength(z - z.mean(), 1.0, DETERMINISTIC)[0]
    record = json.loads((tmp_path / "a" / "sweep.json").read_text())
    assert record["members"] == 9 and record["chunk"] == 4 and record["device"]["device"] == "cpu"
    assert record["grid"]["axes"][0]["values"] == [15.0, 30.0, 45.0]
    for key in ("options", "versions", "wall_s", "definition"):
        assert key in record
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["amplitude.png", "sweep.csv", "sweep.json",
                                                                    "wavelength.png"]


def test_costs_equal_single_scores(lab_dir: Path, tmp_path: Path) -> None:
    initial, target = lab_dir / "2.08ms" / "lap05.txt", lab_dir / "2.08ms" / "lap80.txt"
    lab = ["--initial", str(initial), "--target", f"{target}@80", "--nx", "600", "--device", "cpu"]
    argv = ["sweep", *lab, "--vary", "L0=200:600:3", "--vary", "b=20:60:2", "--chunk", "4", "--quiet"]
    assert main([*argv, "--vary-initial", "measured,flat,random", "--out", str(tmp_path / "s")]) == 0
    table = rows(tmp_path / "s" / "sweep.csv")
    assert [r["initial"] for r in table] == ["measured"] * 6 + ["flat"] * 6 + ["random"] * 6
    h0 = surfaces.extrude(load_profile(initial, 600), 1)
    objective = MultiTargetObjective([Target(load_profile(target, 600), 80)], "direct", 1.0, planner=DETERMINISTIC)
    evaluator = Evaluator(Problem(h0, objective, 5, ModelOptions()), device="cpu")
    spectrum = np.abs(np.fft.fft(load_profile(target, 600))) / 1000
    for r in table[:6]:
        params = ModelParams.broadcast(1, **{n: float(r[n]) for n in PARAM_NAMES})
        assert float(r["cost"]) == evaluator.costs(params)[0]
        z = evaluator.profiles(params)[80][0]
        assert float(r["amplitude_mm"]) == crest_to_trough(z)
        thesis_direct = np.sum((spectrum - np.abs(np.fft.fft(z - z.mean())) / 1000) ** 2)
        assert float(r["cost"]) == pytest.approx(thesis_direct, rel=1e-10)
    flat = table[6:12]
    assert all(r["amplitude_mm"] == "nan" and float(r["rms_mm"]) == 0.0 for r in flat)
    assert len({r["cost"] for r in flat}) == 1
    assert (tmp_path / "s" / "cost.png").is_file()


def test_random_initial_has_the_measured_rms(lab_dir: Path, tmp_path: Path) -> None:
    initial = lab_dir / "1.29ms" / "lap05.txt"
    assert main(["sweep", "--initial", str(initial), "--nx", "800", "--steps", "0", "--vary-initial", "measured,random",
                 "--device", "cpu", "--quiet", "--out", str(tmp_path / "s")]) == 0
    measured, random = rows(tmp_path / "s" / "sweep.csv")
    assert float(random["rms_mm"]) == pytest.approx(float(measured["rms_mm"]), rel=1e-12)
    assert float(measured["rms_mm"]) == rms(load_profile(initial, 800))


# --- plots ----------------------------------------------------------------------------------


def test_heatmap_axes_match_the_grid(tmp_path: Path) -> None:
    out = tmp_path / "s"
    assert main([*SMALL, "--vary", "L0=10:50:5", "--vary", "b=1:7:4", "--vary", "D=1.0:1.2:2", "--out", str(out)]) == 0
    grid = SweepPlan.from_dict(json.loads((out / "sweep.json").read_text())["grid"])
    table = read_table(out / "sweep.csv")
    fig = heatmap_figure(grid, table, "amplitude_mm")
    ax = fig.axes[0]
    edges = ax.collections[0].get_coordinates()
    np.testing.assert_allclose((edges[0, :-1, 0] + edges[0, 1:, 0]) / 2, np.linspace(10, 50, 5))
    np.testing.assert_allclose((edges[:-1, 0, 1] + edges[1:, 0, 1]) / 2, np.linspace(1, 7, 4))
    assert ax.get_xlabel() == "L0 (cells)" and ax.get_ylabel() == "b (cells/mm)"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["10", "20", "30", "40", "50"]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["1", "3", "5", "7"]
    assert "D=1.2" in fig._suptitle.get_text()  # without targets: the middle of the other axes
    shown = np.ma.getdata(ax.collections[0].get_array()).reshape(4, 5)
    np.testing.assert_array_equal(shown, table.columns["amplitude_mm"].reshape(5, 4, 2)[:, :, 1].T)


def test_one_at_a_time_curves(tmp_path: Path) -> None:
    out = tmp_path / "s"
    assert main([*SMALL, "--vary", "L0=10:50:5", "--vary", "b=1:7:3", "--one-at-a-time", "--out", str(out)]) == 0
    grid = SweepPlan.from_dict(json.loads((out / "sweep.json").read_text())["grid"])
    table = read_table(out / "sweep.csv")
    assert grid.one_at_a_time and len(table.initial) == 8
    fig = curves_figure(grid, table, "wavelength_mm")
    (l0_line,), (b_line,) = fig.axes[0].get_lines(), fig.axes[1].get_lines()
    np.testing.assert_array_equal(l0_line.get_xdata(), np.linspace(10, 50, 5))
    np.testing.assert_array_equal(b_line.get_ydata(), table.columns["wavelength_mm"][5:])
    assert np.all(table.columns["b"][:5] == 5.0) and np.all(table.columns["L0"][5:] == 40.0)
    assert fig.axes[1].get_xlabel() == "b (cells/mm)"


# --- interruption and resume --------------------------------------------------------------


def _interrupt_then_resume(argv: list[str], out: Path, monkeypatch: pytest.MonkeyPatch,
                           capsys: pytest.CaptureFixture, chunk: int, in_subprocess: bool) -> None:
    with monkeypatch.context() as m:
        m.setattr(cli_sweep, "bar", InterruptAfterFirstChunk)
        assert main([*argv, "--out", str(out)]) == 130
    assert "--resume" in capsys.readouterr().err
    partial = out.with_name(out.name + ".partial")
    assert not out.exists() and sorted(p.name for p in partial.iterdir()) == ["state.json", "sweep.csv"]
    assert len(rows(partial / "sweep.csv")) == chunk
    assert main([*argv, "--out", str(out)]) == 2
    assert "an interrupted sweep is in" in capsys.readouterr().err
    if in_subprocess:
        done = subprocess.run([sys.executable, "-m", "wbwarp.cli.main", *argv, "--out", str(out), "--resume"],
                              capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    else:
        assert main([*argv, "--out", str(out), "--resume"]) == 0
    assert not partial.exists()
    assert json.loads((out / "sweep.json").read_text())["sessions"] == 2


def test_resume_gives_the_same_csv(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    argv = [*SMALL, "--vary", "L0=15:45:4", "--vary", "b=2:6:2", "--chunk", "3"]
    assert main([*argv, "--out", str(tmp_path / "whole")]) == 0
    _interrupt_then_resume(argv, tmp_path / "resumed", monkeypatch, capsys, chunk=3, in_subprocess=False)
    assert (tmp_path / "resumed" / "sweep.csv").read_bytes() == (tmp_path / "whole" / "sweep.csv").read_bytes()


def test_resume_in_another_process_gives_the_same_csv(lab_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture) -> None:
    """With targets: the resumed rows' costs come from another process's FFTs. (With pyFFTW's
    FFTW_MEASURE plans instead of the deterministic spectra this failed in 2 of 4 runs:
    one-row plans of 512 points round differently from process to process.)"""
    d = lab_dir / "2.08ms"
    argv = ["sweep", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--nx", "512",
            "--vary", "L0=100:400:4", "--vary", "b=20:50:2", "--chunk", "1", "--device", "cpu", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "whole")]) == 0
    _interrupt_then_resume(argv, tmp_path / "resumed", monkeypatch, capsys, chunk=1, in_subprocess=True)
    assert (tmp_path / "resumed" / "sweep.csv").read_bytes() == (tmp_path / "whole" / "sweep.csv").read_bytes()


def test_resume_refuses_a_changed_sweep(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture) -> None:
    argv = [*SMALL, "--vary", "L0=15:45:4", "--chunk", "3", "--out", str(tmp_path / "s")]
    with monkeypatch.context() as m:
        m.setattr(cli_sweep, "bar", InterruptAfterFirstChunk)
        assert main(argv) == 130
    assert main([*argv, "--resume", "--vary", "b=1:2:2"]) == 2
    assert "--resume: grid.axes[1] differs from the interrupted sweep" in capsys.readouterr().err
    assert main([*argv, "--overwrite"]) == 0
    assert len(rows(tmp_path / "s" / "sweep.csv")) == 4 and not (tmp_path / "s.partial").exists()


# --- the driver from Python ---------------------------------------------------------------


def scored_sweep(tmp_path: Path) -> tuple[RunInputs, tuple[Axis, ...], list[str]]:
    """A sweep of L0 from lap 5 scored against lap 8 with the band objective: the inputs, the axes
    and the same sweep's command line."""
    initial, target = profile_file(tmp_path / "lap05.txt", 0.0), profile_file(tmp_path / "lap08.txt", 0.5)
    inputs = RunInputs(initial=initial, targets=((target, 8),), objective="band", band=(4.0, 16.0), nx=64,
                       device="cpu")
    argv = ["sweep", "--initial", str(initial), "--target", f"{target}@8", "--objective", "band", "--band",
            "4.0:16.0", "--nx", "64", "--device", "cpu", "--vary", "L0=15:45:3", "--quiet"]
    return inputs, (Axis("L0", 15.0, 45.0, 3),), argv


def test_the_definition_from_python_is_the_one_an_interrupted_sweep_stored(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    inputs, axes, argv = scored_sweep(tmp_path)
    with monkeypatch.context() as m:
        m.setattr(cli_sweep, "bar", InterruptAfterFirstChunk)
        assert main([*argv, "--chunk", "2", "--out", str(tmp_path / "s")]) == 130
    stored = json.loads((tmp_path / "s.partial" / "state.json").read_text())["definition"]
    setup, grid, _, _ = sweep_setup(inputs, axes, chunk=2)
    definition = sweep_definition(setup, inputs, grid)
    assert json.loads(json.dumps(definition, default=str)) == stored
    assert stored["targets"] == [f"{tmp_path / 'lap08.txt'}@8"] and stored["band"] == "4.0:16.0"
    written = sweep_definition(setup, inputs, grid, targets=[f"{tmp_path / 'lap08.txt'}@08"], band="4:16")
    assert (written["targets"], written["band"]) == ([f"{tmp_path / 'lap08.txt'}@08"], "4:16")  # kept as written


def test_a_sweep_from_python_finishes_as_the_command_line_does(tmp_path: Path) -> None:
    inputs, axes, argv = scored_sweep(tmp_path)
    assert main([*argv, "--out", str(tmp_path / "cli")]) == 0
    setup, grid, sources, chunk = sweep_setup(inputs, axes)
    folder = WorkFolder.open(OutputDir(tmp_path / "py"), CSV_HEADER, sweep_definition(setup, inputs, grid), False)
    chunk, cluster = run_sweep(setup, folder, chunk)
    record, best = finish_sweep(setup, folder, chunk, cluster=cluster, sources=sources)
    assert sorted(p.name for p in (tmp_path / "py").iterdir()) == ["sweep.csv", "sweep.json"]  # no draw, no plots
    assert not (tmp_path / "py.partial").exists()
    text = (tmp_path / "py" / "sweep.csv").read_text()
    assert text == (tmp_path / "cli" / "sweep.csv").read_text()
    costs = [float(r["cost"]) for r in rows(tmp_path / "py" / "sweep.csv")]
    assert best is not None and best["member"] == int(np.argmin(costs)) and best["cost"] == min(costs)
    stored = json.loads((tmp_path / "py" / "sweep.json").read_text())
    assert stored == {**json.loads(json.dumps(record.to_dict(), default=str)), "written_by": "wbwarp",
                      "contents": ["sweep.csv", "sweep.json"]}
    assert stored["plots"] == []
    cli = json.loads((tmp_path / "cli" / "sweep.json").read_text())
    assert stored["definition"] == cli["definition"] and stored["best"] == cli["best"]
    assert cli["plots"] == ["cost.png", "amplitude.png", "wavelength.png"]
