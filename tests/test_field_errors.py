"""Every public setup field refuses a bad value with a FieldError naming that field, never an option.

One case per field of ModelOptions, ModelParams, Simulation, Replicas, Problem, ParameterSpace,
GlobalSettings, FitSetup, SpeedsSearch, StudySetup (speeds), ValidateSetup, JointSetup, PosteriorSetup, Axis,
SummaryStatistics and RunInputs (through what it builds, and the setup builders that take it); each builds
the object from good values with one field bad. No simulation runs
longer than a lap. The CLI says the same error with the field's option (:mod:`wbwarp.cli.flags`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli.flags import flag
from wbwarp.defaults import PSO
from wbwarp.errors import FieldError, InputError, ref
from wbwarp.fit.problem import Problem
from wbwarp.fit.replicas import Replicas
from wbwarp.fit.space import ParameterSpace
from wbwarp.fit.strategy import GlobalSettings
from wbwarp.grid import Grid
from wbwarp.metrics.objectives import MultiTargetObjective, Target
from wbwarp.metrics.statistics import SummaryStatistics
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.studies.inputs import RunInputs
from wbwarp.studies.sweep_plan import Axis

NX = 32
GOOD_PARAMS = {"L0": 10.0, "b": 2.0, "D": 1.2, "Q": 0.2, "c": 0.0}


def _space(**bounds: tuple[float, float]) -> ParameterSpace:
    return ParameterSpace.build(("L0", "b"), bounds, {"D": 1.2, "Q": 0.2}, NX)


def _problem(**fields: object) -> Problem:
    base = {"initial": np.zeros((1, NX)), "objective": MultiTargetObjective([Target(np.ones(NX), 9)]), "start_lap": 5}
    return Problem(**(base | fields))


def _simulation(heights: np.ndarray | None = None, dtype: str = "float64", **params: float):
    from wbwarp.simulation import Simulation

    h0 = np.zeros((1, NX)) if heights is None else heights
    return Simulation(h0, ModelParams.broadcast(1, **(GOOD_PARAMS | params)), ModelOptions(dtype=dtype), device="cpu")


def _fit_setup(**fields: object):
    from wbwarp.studies.fitting import FitSetup

    return FitSetup(_problem(), _space(), **fields)


def _speeds_search(**fields: object):
    from wbwarp.studies.speeds_study import SpeedsSearch

    return SpeedsSearch(**fields)


def _study(**fields: object):
    from wbwarp.studies.speeds import StudySetup

    base = {"runs": [], "nx": NX, "ny": 1, "dx_mm": 1.0, "start_lap": 5, "target_lap": 80, "space": _space(),
            "options": ModelOptions(), "objective": "direct", "band": None, "device": "cpu", "cut_row": None}
    return StudySetup(**(base | fields))


def _validate(**fields: object):
    from wbwarp.studies.validate import ValidateSetup

    base = {"runs": [], "nx": NX, "ny": 1, "dx_mm": 1.0, "start_lap": 5, "train_laps": (10, 20), "heldout_lap": 80,
            "variants": [("L0", "b")], "objectives": ["direct"], "bounds": {}, "fixed": {"D": 1.2, "Q": 0.2},
            "options": ModelOptions(), "band": None, "device": "cpu", "cut_row": None, "particles": 4, "iters": 3,
            "pso": dict(PSO.coefficients), "seeds": [0]}
    return ValidateSetup(**(base | fields))


def _joint(**fields: object):
    from wbwarp.studies.joint import JointSetup

    base = {"study": _study(), "laws": ["linear"], "particles": 4, "iters": 3, "pso": dict(PSO.coefficients),
            "seeds": [0]}
    return JointSetup(**(base | fields))


def _posterior(**fields: object):
    from wbwarp.studies.posterior import PosteriorSetup

    base = {"problem": _problem(), "space": _space(), "start": {"L0": 10.0, "b": 2.0}}
    return PosteriorSetup(**(base | fields))


def _inputs(**fields: object) -> RunInputs:
    """Small synthetic inputs on the CPU, ``fields`` replacing them."""
    return RunInputs(**({"nx": NX, "ny": 1, "steps": 2, "device": "cpu"} | fields))


def _builder(builder: str) -> Callable[..., object]:
    """The setup builder ``builder`` of :mod:`wbwarp.studies` (``fitting.fit_setup``)."""
    import importlib

    module, name = builder.split(".")
    return getattr(importlib.import_module(f"wbwarp.studies.{module}"), name)


def _built(builder: str, *args: object, **fields: object) -> object:
    """``builder`` of :mod:`wbwarp.studies` (``fitting.fit_setup``) over ``_inputs(**fields)``."""
    return _builder(builder)(_inputs(**fields), *args)


def _prediction(builder: str, **given: object) -> object:
    """``builder`` (``validate.validate_setup``) over small inputs and a lab folder that does not exist,
    ``given`` its own values: a bad one is refused before the folder is read."""
    return _builder(builder)(_inputs(), Path("no-such-lab"), **given)


def _settings(**fields: object) -> None:
    GlobalSettings(**fields).check()


CASES: dict[str, tuple[Callable[[], object], str]] = {
    # ModelOptions
    "options.scheme": (lambda: ModelOptions(scheme="upwind"), "scheme"),
    "options.landing": (lambda: ModelOptions(landing="ceil"), "landing"),
    "options.backward": (lambda: ModelOptions(backward="wrap"), "backward"),
    "options.dtype": (lambda: ModelOptions(dtype="float16"), "dtype"),
    # ModelParams
    **{f"params.{n}.nan": (lambda n=n: ModelParams.broadcast(1, **(GOOD_PARAMS | {n: float("nan")})), n)
       for n in GOOD_PARAMS},
    "params.D.unstable": (lambda: ModelParams.broadcast(1, **(GOOD_PARAMS | {"D": 1.5})), "D"),
    "params.Q.negative": (lambda: ModelParams.broadcast(1, **(GOOD_PARAMS | {"Q": -0.1})), "Q"),
    "params.L0.shape": (lambda: ModelParams(np.zeros((2, 2)), 1.0, 1.0, 0.2), "L0"),
    # Simulation: values its dtype cannot represent, laps, the cut row
    **{f"simulation.{n}.float32": (lambda n=n: _simulation(dtype="float32", **{n: 1e39}), n) for n in ("L0", "b", "c")},
    "simulation.Q.float32": (lambda: _simulation(dtype="float32", Q=1e39), "Q"),
    "simulation.L0.exact": (lambda: _simulation(dtype="float32", L0=2.0**24), "L0"),
    "simulation.steps.negative": (lambda: _simulation().run(-1), "steps"),
    "simulation.steps.too_many": (lambda: _simulation().run(2**31), "steps"),
    "simulation.steps.overflow": (lambda: _simulation(dtype="float32", b=1e30).run(10**9), "b"),
    "simulation.cut_row": (lambda: _simulation().profiles(row=1), "cut_row"),
    # Replicas
    "replicas.count": (lambda: Replicas(0), "replicas"),
    "replicas.noise_mm": (lambda: Replicas(2, noise_mm=-1.0), "replica_noise_mm"),
    "replicas.seed": (lambda: Replicas(2, seed=-1), "replica_seed"),
    # Problem
    "problem.start_lap": (lambda: _problem(start_lap=-1), "start_lap"),
    "problem.targets.lap": (lambda: _problem(start_lap=9), "targets"),
    "problem.targets.cells": (lambda: _problem(objective=MultiTargetObjective([Target(np.ones(NX + 1), 9)])), "targets"),
    "problem.targets.none": (lambda: Problem.from_lab(np.zeros(NX), [], Grid(NX, 1)), "targets"),
    "problem.cut_row": (lambda: _problem(cut_row=1), "cut_row"),
    "problem.replicas": (lambda: _problem(replicas=0), "replicas"),
    "problem.objective": (lambda: MultiTargetObjective([Target(np.ones(NX), 9)], "nope"), "objective"),
    "problem.band": (lambda: MultiTargetObjective([Target(np.ones(NX), 9)], "direct", band=(1.0, 2.0)), "band"),
    "problem.laps": (lambda: Problem.synthetic(np.zeros((1, NX)), GOOD_PARAMS, [0], device="cpu"), "laps"),
    # ParameterSpace
    "space.fit": (lambda: ParameterSpace.build(("L0", "L0"), {}, {}, NX), "fit"),
    "space.bounds.order": (lambda: _space(L0=(5.0, 1.0)), "bounds"),
    "space.bounds.finite": (lambda: _space(L0=(0.0, float("inf"))), "bounds"),
    "space.bounds.unfitted": (lambda: _space(D=(0.0, 1.0)), "bounds"),
    "space.bounds.name": (lambda: _space(X=(0.0, 1.0)), "bounds"),
    "space.fixed": (lambda: ParameterSpace.build(("L0",), {}, {"b": 1.0, "D": 1.2, "Q": -1.0}, NX), "Q"),
    # GlobalSettings (FitSetup.settings)
    **{f"settings.{n}": (lambda n=n: _settings(**{n: 0}), f"settings.{n}") for n in ("basins", "particles", "iters",
                                                                                      "chunk")},
    "settings.box": (lambda: _settings(box=0.0), "settings.box"),
    "settings.coarse": (lambda: _settings(coarse=(1, 4)), "settings.coarse"),
    "settings.resolution": (lambda: _settings(resolution="medium"), "settings.resolution"),
    "settings.pso": (lambda: _settings(pso={"c1": -1.0, "c2": 0.3, "w": 0.9}), "settings.pso"),
    # FitSetup
    "fit.method": (lambda: _fit_setup(method="newton"), "method"),
    "fit.regime": (lambda: _fit_setup(regime="calm"), "regime"),
    "fit.particles": (lambda: _fit_setup(particles=0), "particles"),
    "fit.iters": (lambda: _fit_setup(iters=1.5), "iters"),
    "fit.pso": (lambda: _fit_setup(pso={"c1": 0.5}), "pso"),
    "fit.seed": (lambda: _fit_setup(seed=-1), "seed"),
    "fit.fresh_replicas": (lambda: _fit_setup(fresh_replicas=0), "fresh_replicas"),
    "fit.probe_replicas": (lambda: _fit_setup(probe_replicas=1), "probe_replicas"),
    "fit.settings": (lambda: _fit_setup(settings=GlobalSettings(basins=0)), "settings.basins"),
    # StudySetup (speeds, joint)
    "speeds.nx": (lambda: _study(nx=0), "nx"),
    "speeds.dx_mm": (lambda: _study(dx_mm=0.0), "dx_mm"),
    "speeds.target_lap": (lambda: _study(target_lap=5), "target_lap"),
    "speeds.cut_row": (lambda: _study(cut_row=1), "cut_row"),
    # SpeedsSearch (the Search of FitSetup)
    "speeds.method": (lambda: _speeds_search(method="newton"), "method"),
    "speeds.particles": (lambda: _speeds_search(particles=0), "particles"),
    "speeds.iters": (lambda: _speeds_search(iters=0), "iters"),
    "speeds.pso": (lambda: _speeds_search(pso={"c1": 0.5}), "pso"),
    "speeds.seed": (lambda: _speeds_search(seed=2**32), "seed"),
    "speeds.settings": (lambda: _speeds_search(settings=GlobalSettings(basins=0)), "settings.basins"),
    "speeds.regime": (lambda: _speeds_search(regime="calm"), "regime"),
    "speeds.fresh_replicas": (lambda: _speeds_search(fresh_replicas=0), "fresh_replicas"),
    # ValidateSetup
    "validate.ny": (lambda: _validate(ny=0), "ny"),
    "validate.objectives": (lambda: _validate(objectives=["nope"]), "objectives"),
    "validate.cut_row": (lambda: _validate(cut_row=3), "cut_row"),
    "validate.particles": (lambda: _validate(particles=0), "particles"),
    "validate.iters": (lambda: _validate(iters=0), "iters"),
    "validate.pso": (lambda: _validate(pso={"c1": 0.5, "c2": 0.3, "w": float("nan")}), "pso"),
    "validate.seeds": (lambda: _validate(seeds=[]), "seeds"),
    # JointSetup
    "joint.laws": (lambda: _joint(laws=["cubic"]), "laws"),
    "joint.particles": (lambda: _joint(particles=0), "particles"),
    "joint.iters": (lambda: _joint(iters=0), "iters"),
    "joint.pso": (lambda: _joint(pso={}), "pso"),
    "joint.seeds": (lambda: _joint(seeds=[]), "seeds"),
    # PosteriorSetup
    "posterior.walkers": (lambda: _posterior(walkers=3), "walkers"),
    "posterior.moves": (lambda: _posterior(moves="hop"), "moves"),
    "posterior.max_steps": (lambda: _posterior(max_steps=0), "max_steps"),
    "posterior.ball": (lambda: _posterior(ball=2.0), "ball"),
    "posterior.start.missing": (lambda: _posterior(start={"L0": 10.0}), "start"),
    "posterior.start.outside": (lambda: _posterior(start={"L0": 10.0, "b": 1e6}), "start"),
    # sweep axis, summary statistics
    "axis.name": (lambda: Axis("X", 0.0, 1.0, 2), "vary"),
    "axis.count": (lambda: Axis("L0", 0.0, 1.0, 0), "vary"),
    "axis.order": (lambda: Axis("L0", 2.0, 1.0, 2), "vary"),
    "axis.D": (lambda: Axis("D", 0.0, 1.5, 2), "vary"),
    "axis.Q": (lambda: Axis("Q", -1.0, 1.0, 2), "vary"),
    "statistics.names": (lambda: SummaryStatistics(("rms", "rms")), "statistics"),
    "statistics.dx_mm": (lambda: SummaryStatistics(dx_mm=0.0), "dx_mm"),
    "statistics.shortest_band_mm": (lambda: SummaryStatistics(shortest_band_mm=-1.0), "shortest_band_mm"),
    # RunInputs, through what it builds
    "inputs.seed": (lambda: _inputs(seed=-1).grid(), "seed"),
    "inputs.seed.pso": (lambda: _inputs(seed=2**32).checked_seed(pso=True), "seed"),
    "inputs.nx": (lambda: _inputs(nx=0).grid(), "nx"),
    "inputs.ny": (lambda: _inputs(ny=0).grid(), "ny"),
    "inputs.dx_mm": (lambda: _inputs(dx_mm=0.0).grid(), "dx_mm"),
    "inputs.start_lap": (lambda: _inputs(start_lap=-1).start(0), "start_lap"),
    "inputs.steps": (lambda: _inputs(steps=0).synthetic_case(1), "steps"),
    "inputs.surface": (lambda: _inputs(surface="hill").initial_surface(Grid(NX, 1)), "surface"),
    "inputs.amplitude_mm": (lambda: _inputs(surface="random", amplitude_mm=-1.0).initial_surface(Grid(NX, 1)),
                            "amplitude_mm"),
    "inputs.wavelength_mm": (lambda: _inputs(surface="sine", wavelength_mm=0.0).initial_surface(Grid(NX, 1)),
                             "wavelength_mm"),
    "inputs.noise_mm": (lambda: _inputs(surface="flat", noise_mm=float("nan")).initial_surface(Grid(NX, 1)), "noise_mm"),
    "inputs.L0": (lambda: _inputs(L0=float("nan")).synthetic_case(1), "L0"),
    "inputs.b": (lambda: _inputs(b=float("inf")).synthetic_case(1), "b"),
    "inputs.D": (lambda: _inputs(D=1.5).synthetic_case(1), "D"),
    "inputs.Q": (lambda: _inputs(Q=-0.2).synthetic_case(1), "Q"),
    "inputs.c": (lambda: _inputs(dtype="float32", c=1e39).synthetic_case(1), "c"),
    "inputs.scheme": (lambda: _inputs(scheme="upwind").options(), "scheme"),
    "inputs.landing": (lambda: _inputs(landing="ceil").options(), "landing"),
    "inputs.backward": (lambda: _inputs(backward="wrap").options(), "backward"),
    "inputs.dtype": (lambda: _inputs(dtype="float16").options(), "dtype"),
    "inputs.targets": (lambda: _inputs(initial="lap05.txt").problem(), "targets"),
    "inputs.initial": (lambda: _inputs(targets=(("lap80.txt", 80),)).problem(), "initial"),
    "inputs.targets.none": (lambda: _inputs().problem(), "targets"),
    "inputs.replicas": (lambda: _inputs(replicas=0).replica_ensemble(), "replicas"),
    "inputs.replica_noise_mm": (lambda: _inputs(replicas=2, replica_noise_mm=-1.0).replica_ensemble(),
                                "replica_noise_mm"),
    # the setup builders: a field of RunInputs, or one of their own
    "fit_setup.cut_row": (lambda: _built("fitting.fit_setup", cut_row=1), "cut_row"),
    "fit_setup.objective": (lambda: _built("fitting.fit_setup", objective="nope"), "objective"),
    "fit_setup.band": (lambda: _built("fitting.fit_setup", band=(1.0, 2.0)), "band"),
    "fit_setup.device": (lambda: _built("fitting.fit_setup", device="tpu"), "device"),
    "fit_setup.coarse": (lambda: _built("fitting.fit_setup", ("L0", "b"), {}, "global", {"coarse": (3, 3, 3)}),
                         "coarse"),
    "simulate_setup.fields_every": (lambda: _built("simulate.simulate_setup", None, None, 2), "fields_every"),
    "simulate_setup.continue_from": (lambda: _built("simulate.simulate_setup", None, None, None, None, "x.zarr",
                                                    surface="flat"), "continue_from"),
    "landscape_setup.initial": (lambda: _built("landscape.landscape_setup", targets=(("lap80.txt", 80),)), "initial"),
    # an axis of a landscape is named x or y, whatever its own field
    "landscape_setup.x": (lambda: _built("landscape.landscape_setup", Axis("L0", 5.0, 5.0, 3)), "x"),
    "landscape_setup.y": (lambda: _built("landscape.landscape_setup", None, Axis("b", 0.0, 10.0, 1)), "y"),
    "landscape_setup.x.count": (lambda: _built("landscape.landscape_setup", Axis("L0", 0.0, 1.0, 10**8)), "x"),
    "axis.field": (lambda: Axis("h", 0.0, 1.0, 3, field="y"), "y"),
    "sweep_setup.chunk": (lambda: _built("sweep_study.sweep_setup", (Axis("L0", 10.0, 20.0, 2),), False, None, 0), "chunk"),
    "sweep_setup.vary_initial": (lambda: _built("sweep_study.sweep_setup", (Axis("L0", 10.0, 20.0, 2),), False,
                                                     ("measured",)), "vary_initial"),
    "validate_setup.seeds": (lambda: _prediction("validate.validate_setup", seeds=[2**32]), "seeds"),
    "validate_setup.train_laps": (lambda: _prediction("validate.validate_setup", train_laps=[10, 10]), "train_laps"),
    "validate_setup.variants": (lambda: _prediction("validate.validate_setup", variants=[]), "variants"),
    "validate_setup.bounds": (lambda: _prediction("validate.validate_setup", variants=[("L0", "b")],
                                             bounds={"D": (0.0, 1.0)}), "bounds"),
    "joint_setup.seeds": (lambda: _prediction("joint.joint_setup", seeds=[-1]), "seeds"),
    "joint_setup.shared": (lambda: _prediction("joint.joint_setup", shared=("L0",)), "shared"),
    "joint_setup.bounds": (lambda: _prediction("joint.joint_setup", shared=("b",), bounds={"c": (0.0, 1.0)}),
                           "bounds"),
    "posterior_setup.from_fit": (lambda: __import__("wbwarp.studies.posterior_study", fromlist=["x"]).fit_best(
        Path("no-such-fit")), "from_fit"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_bad_setup_field_raises_a_field_error_naming_it(case: str) -> None:
    make, field = CASES[case]
    with pytest.raises(FieldError) as info:
        make()
    error = info.value
    assert error.field == field
    assert str(error).startswith(f"{field}") and "--" not in str(error) and "\ue000" not in str(error)
    assert error.message(flag).startswith(flag(field))


def test_mentions_of_other_settings_are_fields_in_the_library_and_options_in_the_cli() -> None:
    error = FieldError("cut_row", 4, f"must lie in [0, 3] for {ref('ny')} 4")
    assert str(error) == "cut_row 4: must lie in [0, 3] for ny 4"
    assert error.message(flag) == "--cut-row 4: must lie in [0, 3] for --ny 4"
    plain = InputError(f"a.txt: use {ref('overwrite')} to start again")
    assert str(plain) == "a.txt: use overwrite to start again" and plain.message(flag).endswith("--overwrite to start again")
    assert flag("settings.particles") == "--refine-particles" and flag("settings.box") == "--box"
    assert flag("targets") == "--target" and flag("replica_noise_mm") == "--replica-noise-mm"


def test_a_field_error_survives_pickling() -> None:
    """Errors raised in Dask workers reach the client pickled."""
    import pickle

    error = pickle.loads(pickle.dumps(FieldError("steps", -1, "must be >= 0")))
    assert (error.field, error.value, str(error)) == ("steps", -1, "steps -1: must be >= 0")


def test_the_library_speaks_no_option() -> None:
    """No library module (outside wbwarp/cli) writes an option into a message."""
    import re

    import wbwarp

    root = Path(wbwarp.__file__).parent
    found = []
    for path in root.rglob("*.py"):
        if "cli" in path.relative_to(root).parts:
            continue
        for no, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if re.search(r'(Error|raise)\b.*["\'][^"\']*(?<![\w-])--[A-Za-z]', code) or re.search(r'^\s*f?"[^"]*(?<![\w`-])--[a-z]', code):
                found.append(f"{path.relative_to(root)}:{no}: {line.strip()}")
    assert not found, "\n".join(found)


def test_replace_keeps_the_checks() -> None:
    """A setup changed with dataclasses.replace is checked again."""
    with pytest.raises(FieldError) as info:
        replace(_problem(), cut_row=2)
    assert info.value.field == "cut_row"


@pytest.mark.parametrize("argv,start", [
    (["fit", "--nx", "64", "--steps", "3", "--dtype", "float32", "--bounds", "L0=0:1e39"], "--bounds L0 1e+39: "),
    (["sweep", "--nx", "64", "--ny", "2", "--steps", "3", "--dtype", "float32", "--vary", "L0=0:1e39:2"], "--vary "),
], ids=["fit-bounds", "sweep-vary"])
def test_a_parameter_set_by_an_option_item_is_named_by_that_option(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                                    argv: list[str], start: str) -> None:
    """A bound or sweep value that overflows the dtype is named by its option, with no mention marks left."""
    from wbwarp.cli.main import main

    assert main([*argv, "--device", "cpu", "--out", str(tmp_path / "o")]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith(f"wbwarp: error: {start}") and "overflows float32" in line, line
    assert not any("\ue000" <= ch <= "\uf8ff" for ch in line), ascii(line)


def test_a_refused_reset_leaves_the_run_as_it_was() -> None:
    """``Simulation.reset`` checks new parameters before it touches anything: a refused reset keeps the
    surface, the lap and the parameters of the run."""
    from wbwarp import Simulation, surfaces

    sim = Simulation(surfaces.random(64, 2, seed=1), ModelParams.broadcast(1, L0=30.0, b=4.0),
                     ModelOptions(dtype="float32"), device="cpu")
    sim.run(6)
    heights, params = sim.heights().copy(), sim.params
    with pytest.raises(FieldError, match="overflows float32"):
        sim.reset(params=ModelParams.broadcast(1, L0=1e39, b=4.0))
    assert sim.step == 6 and sim.params is params
    np.testing.assert_array_equal(sim.heights(), heights)
