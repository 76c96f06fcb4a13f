"""The library drivers of the commands, driven from Python with values (no argparse)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbwarp import surfaces
from wbwarp.errors import FieldError
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.studies.simulate import SimulateSetup, run_simulation

PARAMS = ModelParams.broadcast(1, L0=20.0, b=4.0, D=1.2, Q=0.2)


@pytest.mark.parametrize("field, value", [("steps", -1), ("save_every", 0), ("fields_every", 0), ("cut_row", 2)])
def test_simulate_setup_names_the_field_it_refuses(field: str, value: int, tmp_path: Path) -> None:
    h0 = surfaces.flat(64, 2, noise_mm=0.1, seed=0)
    extra = {"fields": tmp_path / "f.zarr"} if field.startswith("fields") else {}
    with pytest.raises(FieldError) as caught:
        SimulateSetup(h0, PARAMS, **extra, **{field: value})
    assert caught.value.field == field and caught.value.value == value


def test_a_simulation_from_python_writes_its_outputs_and_equals_two_halves(tmp_path: Path) -> None:
    h0 = surfaces.random(96, 2, amplitude_mm=1.0, seed=3)
    for name in ("whole", "a", "b"):
        (tmp_path / name).mkdir()
    whole = run_simulation(SimulateSetup(h0, PARAMS, ModelOptions(), steps=24, save_every=8, device="cpu"),
                           tmp_path / "whole")
    assert sorted(p.name for p in (tmp_path / "whole").iterdir()) == ["final.npy", "initial.npy", "profiles.csv"]
    assert sorted(whole.profiles) == [0, 8, 16, 24] and not whole.interrupted
    np.testing.assert_array_equal(np.load(tmp_path / "whole" / "final.npy"), whole.final)
    half = run_simulation(SimulateSetup(h0, PARAMS, steps=12, device="cpu"), tmp_path / "a")
    rest = run_simulation(SimulateSetup(half.final, PARAMS, steps=12, start_lap=12, device="cpu"), tmp_path / "b")
    np.testing.assert_array_equal(rest.final, whole.final)
    record = rest.record()
    assert record.steps_done == 12 and record.start_lap == 12
    header = (tmp_path / "b" / "profiles.csv").read_text().splitlines()[0].split(",")
    saved = sorted(int(c.split("_")[1]) for c in header if c.startswith("step_"))
    assert record.saved_steps == saved and saved[0] == 0 and saved[-1] == 12  # what the file holds, lap 0 to 12


def _small_landscape():
    from wbwarp.fit.landscape import LandscapeAxes
    from wbwarp.fit.problem import Problem
    from wbwarp.studies.landscape import LandscapeSetup

    h0 = surfaces.random(96, 1, amplitude_mm=1.0, seed=1)
    problem = Problem.synthetic(h0, {"L0": 20.0, "b": 4.0}, [10], device="cpu")
    grid = LandscapeAxes(("L0", "b"), (np.linspace(5.0, 40.0, 5), np.linspace(1.0, 8.0, 3)), {"D": 1.2, "Q": 0.2, "c": 0.0})
    return LandscapeSetup(problem, grid, chunk=4, basins=2, device="cpu")


@pytest.mark.parametrize("field, value", [("chunk", 0), ("basins", 0), ("separation", -1), ("margin", 1.0),
                                          ("fresh_replicas", 0)])
def test_landscape_setup_names_the_field_it_refuses(field: str, value: float) -> None:
    from dataclasses import replace

    with pytest.raises(FieldError) as caught:
        replace(_small_landscape(), **{field: value})
    assert caught.value.field == field


def test_a_landscape_on_a_dask_client_gives_the_bits_of_the_serial_one(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    from wbwarp.studies.landscape import run_landscape

    setup = _small_landscape()
    for name in ("here", "cluster"):
        (tmp_path / name).mkdir()
    here = run_landscape(setup, tmp_path / "here")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        there = run_landscape(setup, tmp_path / "cluster", client=client)
    assert np.isfinite(here.landscape.costs).all() and not there.interrupted
    np.testing.assert_array_equal(there.landscape.costs, here.landscape.costs)
    assert there.basins == here.basins and there.cluster is not None and here.cluster is None
    assert (tmp_path / "cluster" / "landscape.npy").read_bytes() == (tmp_path / "here" / "landscape.npy").read_bytes()


def test_run_inputs_from_python_give_the_bits_of_the_command_line(lab_dir: Path, tmp_path: Path) -> None:
    """A fit on lab profiles built from RunInputs in Python and the same `wbwarp fit` give the same best
    point, costs and history; so do a simulation and `wbwarp simulate`."""
    import json

    from wbwarp.cli.main import main
    from wbwarp.studies.fitting import fit_setup, run_fit
    from wbwarp.studies.inputs import RunInputs
    from wbwarp.studies.simulate import simulate_setup

    d = lab_dir / "2.08ms"
    argv = ["--initial", str(d / "lap05.txt"), "--target", f"{d / 'laps' / 'lap10.txt'}@10", "--nx", "400",
            "--replicas", "2", "--seed", "3", "--device", "cpu"]
    assert main(["fit", *argv, "--method", "pso", "--particles", "4", "--iters", "2", "--regime", "regular",
                 "--bounds", "L0=10:300,b=0:60", "--quiet", "--out", str(tmp_path / "fit")]) == 0
    inputs = RunInputs(initial=d / "lap05.txt", targets=((d / "laps" / "lap10.txt", 10),), nx=400, replicas=2, seed=3,
                       device="cpu")
    outcome = run_fit(fit_setup(inputs, ("L0", "b"), {"L0": (10.0, 300.0), "b": (0.0, 60.0)}, method="pso",
                                particles=4, iters=2, regime="regular"))
    cli = json.loads((tmp_path / "fit" / "fit.json").read_text())
    assert cli["best"] == {k: outcome.best[k] for k in cli["best"]}
    assert cli["best_cost"] == outcome.record().best_cost

    assert main(["simulate", "--initial", str(d / "lap05.txt"), "--nx", "400", "--ny", "3", "--steps", "6",
                 "--seed", "3", "--device", "cpu", "--quiet", "--out", str(tmp_path / "sim")]) == 0
    (tmp_path / "py").mkdir()
    run_simulation(simulate_setup(RunInputs(initial=d / "lap05.txt", nx=400, ny=3, steps=6, seed=3, device="cpu")),
                   tmp_path / "py")
    assert (tmp_path / "py" / "final.npy").read_bytes() == (tmp_path / "sim" / "final.npy").read_bytes()


def test_a_driver_replaces_no_file_and_needs_its_folder(tmp_path: Path) -> None:
    """A user's final.npy or basins.csv in the folder given to a driver is refused before the work, untouched;
    a folder that does not exist is refused before the work, not after it."""
    from wbwarp.errors import FieldError
    from wbwarp.studies.landscape import run_landscape

    mine = tmp_path / "final.npy"
    mine.write_bytes(b"the user's own")
    setup = SimulateSetup(surfaces.random(32, 1, amplitude_mm=1.0, seed=0), PARAMS, steps=2, device="cpu")
    with pytest.raises(FieldError, match=r"^folder .*: already holds final\.npy") as info:
        run_simulation(setup, tmp_path)
    assert info.value.field == "folder" and mine.read_bytes() == b"the user's own"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["final.npy"]
    with pytest.raises(FieldError, match="is not an existing folder"):
        run_simulation(setup, tmp_path / "missing")
    (tmp_path / "basins.csv").write_text("mine\n")
    with pytest.raises(FieldError, match="already holds basins.csv"):
        run_landscape(_small_landscape(), tmp_path)
    assert (tmp_path / "basins.csv").read_text() == "mine\n" and not (tmp_path / "landscape.npy").exists()


def test_builders_of_lab_studies_and_posteriors_take_the_command_line_defaults(lab_dir: Path) -> None:
    """From Python, as on the command line: a speeds study is on the lab's grid and fits with K =
    SEARCH_REPLICAS; a posterior's K is the inputs' replicas."""
    from wbwarp.defaults import THESIS
    from wbwarp.fit.replicas import SEARCH_REPLICAS
    from wbwarp.studies.inputs import RunInputs
    from wbwarp.studies.posterior_study import posterior_setup
    from wbwarp.studies.speeds import study_setup

    study = study_setup(RunInputs(device="cpu"), lab_dir, 80, speeds=["2.08"])
    assert (study.nx, study.ny, study.start_lap) == (THESIS.nx, THESIS.ny, THESIS.start_lap)
    assert study.replicas.count == SEARCH_REPLICAS
    setup, known, _ = posterior_setup(RunInputs(nx=64, steps=3, replicas=5, device="cpu"), walkers=4,
                                      check_repeats=2)
    assert setup.replicas == 5 and known is not None


def test_speeds_search_defaults_its_method_and_refuses_a_cluster_it_cannot_use(lab_dir: Path) -> None:
    """From Python: two fitted parameters are fitted by the global method; only method pso's lockstep
    swarms go to a cluster, said as the client in Python and as --scheduler on the command line."""
    from wbwarp.cli.flags import flag
    from wbwarp.errors import FieldError, InputError
    from wbwarp.studies.inputs import RunInputs
    from wbwarp.studies.speeds import study_setup
    from wbwarp.studies.speeds_study import speeds_search

    expected = study_setup(RunInputs(device="cpu"), lab_dir, 80, speeds=["2.08"])
    plain = study_setup(RunInputs(device="cpu", replicas=1), lab_dir, 80, speeds=["2.08"])
    search = speeds_search(plain)
    assert search.method == "global" and search.settings is not None and not search.expected(plain)
    assert speeds_search(expected).settings is None and speeds_search(expected).expected(expected)
    assert speeds_search(plain, "pso", on_cluster=True).method == "pso"
    for study, tail in ((expected, "the expected-cost fits run here (drop --scheduler)"),
                        (plain, "the global method runs here (drop --scheduler, or add --method pso)")):
        with pytest.raises(InputError) as info:
            speeds_search(study, on_cluster=True)
        assert str(info.value).startswith("client: runs the lockstep swarms of method pso")
        said = info.value.message(flag)
        assert said.startswith("--scheduler: runs the lockstep swarms of --method pso") and said.endswith(tail)
    with pytest.raises(FieldError) as bad:
        study_setup(RunInputs(device="cpu"), lab_dir, 80, speeds=["2.08"], particles=0)
    assert bad.value.field == "particles"
    distributed = pytest.importorskip("distributed")
    from wbwarp.studies.speeds_study import run_speeds

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as lc, \
            distributed.Client(lc) as client, pytest.raises(InputError) as given:  # the driver keeps the same rule
        run_speeds(plain, search, client=client)
    assert given.value.message(flag).endswith("the global method runs here (drop --scheduler, or add --method pso)")


@pytest.mark.parametrize("calls", [1, 2], ids=["after-the-costs", "before-the-region"])
def test_a_ctrl_c_after_the_costs_is_recorded_as_an_interruption(calls: int, tmp_path: Path) -> None:
    """A Ctrl-C that reaches the landscape once its costs are kept (held to the end of their block, or
    in the thesis or fresh-region stage) keeps the costs and records the run as interrupted."""
    from dataclasses import replace

    from wbwarp.fit.replicas import Replicas
    from wbwarp.studies.landscape import run_landscape

    small = _small_landscape()
    setup = replace(small, problem=small.problem.with_replicas(Replicas(2, seed=0)), fresh_replicas=2)
    records: list[dict] = []

    def keep(outcome) -> None:
        records.append(outcome.record())
        if len(records) == calls:
            raise KeyboardInterrupt

    outcome = run_landscape(setup, tmp_path, on_record=keep)
    assert outcome.interrupted and outcome.region is None and np.isfinite(outcome.landscape.costs).all()
    assert records[-1]["interrupted"] and len(records) == calls + 1
    assert (tmp_path / "landscape.npy").exists() and "interrupted" in outcome.summary_lines(tmp_path)[0]
    (tmp_path / "whole").mkdir()
    assert run_landscape(setup, tmp_path / "whole").region is not None  # uninterrupted, the region is scored
