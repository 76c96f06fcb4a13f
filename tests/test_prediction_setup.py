"""The setups of ``wbwarp validate`` and ``wbwarp joint`` built from plain Python values, and their checks.

:func:`wbwarp.studies.validate.validate_setup` and :func:`wbwarp.studies.joint.joint_setup` take what
the command line parses (tuples of names, dicts of bounds, lists of laps and seeds) and refuse a bad
value with a :class:`~wbwarp.errors.FieldError` naming its field; the CLI says it with the option.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from wbwarp.cli.flags import flag
from wbwarp.defaults import PSO, THESIS
from wbwarp.errors import FieldError
from wbwarp.fit.replicas import SEARCH_REPLICAS
from wbwarp.studies.inputs import RunInputs
from wbwarp.studies.joint import joint_setup
from wbwarp.studies.validate import validate_setup

NX = 400
SMALL = RunInputs(nx=NX, device="cpu", replicas=1)


def test_validate_setup_from_plain_values(lab_dir: Path) -> None:
    setup = validate_setup(SMALL, lab_dir, speeds=["2.08", "0.78"], train_laps=[40, 10, 20], heldout_lap=80,
                           variants=[("L0", "b"), ("L0", "b", "c"), ("L0", "b")], objectives=("direct", "band"),
                           bounds={"L0": (-200.0, 800.0), "c": (-50.0, 50.0)}, particles=4, iters=3, seeds=[7, 1])
    assert [r.name for r in setup.runs] == ["0.78ms", "2.08ms"]  # slowest first
    assert setup.train_laps == (10, 20, 40) and setup.heldout_lap == 80 and setup.start_lap == THESIS.start_lap
    assert setup.variants == [("L0", "b"), ("L0", "b", "c")]  # each variant once, in the order given
    assert setup.objectives == ["direct", "band"] and setup.seeds == [7, 1]
    assert (setup.nx, setup.ny, setup.dx_mm) == (NX, THESIS.ny, THESIS.dx_mm)
    assert setup.fixed == {"L0": THESIS.L0, "b": THESIS.b, "D": THESIS.D, "Q": THESIS.Q, "c": 0.0}
    assert setup.space(("L0", "b")).bounds["L0"] == [-200.0, 800.0]
    assert setup.space(("L0", "b", "c")).bounds["c"] == [-50.0, 50.0]
    assert setup.pso == dict(PSO.coefficients) and (setup.particles, setup.iters) == (4, 3)
    assert setup.replicas.count == 1 and setup.replicas.seed == 7  # the replicas' noise: the first seed
    assert setup.iterations == 2 * 2 * 2 * 3


def test_validate_setup_defaults(lab_dir: Path) -> None:
    setup = validate_setup(RunInputs(device="cpu"), lab_dir)
    assert [r.name for r in setup.runs] == ["0.78ms", "1.29ms", "2.08ms"]
    assert setup.variants == [("L0", "b"), ("L0", "b", "c")] and setup.objectives == ["direct", "weighted", "band",
                                                                                       "logpsd"]
    assert (setup.particles, setup.iters, setup.seeds) == (20, 60, [0, 1, 2])
    assert (setup.nx, setup.replicas.count, setup.replicas.seed) == (THESIS.nx, SEARCH_REPLICAS, 0)


def test_joint_setup_from_plain_values(lab_dir: Path) -> None:
    setup = joint_setup(SMALL, lab_dir, 80, speeds=["0.78", "1.03", "1.29"], shared=("b",), laws=("linear",),
                        bounds={"L0": (-200.0, 600.0)}, particles=2, iters=1, seeds=[5, 0])
    study = setup.study
    assert [r.name for r in study.runs] == ["0.78ms", "1.03ms", "1.29ms"]
    assert (study.start_lap, study.target_lap, study.nx) == (THESIS.start_lap, 80, NX)
    assert study.space.names == ("L0", "b") and study.space.bounds["L0"] == [-200.0, 600.0]
    assert setup.laws == ["linear"] and setup.seeds == [5, 0] and (setup.particles, setup.iters) == (2, 1)
    assert study.replicas.count == 1 and study.replicas.seed == 5  # the replicas' noise: the first seed
    assert list(setup.speeds_ms) == [0.78, 1.03, 1.29] and setup.iterations == 2 * 2 * 1


def test_joint_setup_defaults(lab_dir: Path) -> None:
    setup = joint_setup(RunInputs(device="cpu"), lab_dir)
    assert setup.study.space.names == ("L0", "b", "c") and setup.laws == ["linear", "kinetic"]
    assert (setup.particles, setup.iters, setup.seeds) == (20, 60, [0, 1, 2])
    assert setup.study.replicas.count == SEARCH_REPLICAS and setup.study.target_lap == 80


VALIDATE_CASES = {
    "seeds.range": ({"seeds": [0, 2**32]}, "seeds", "seed 4294967296 must lie in 0 .. 2**32 - 1"),
    "seeds.negative": ({"seeds": [-1]}, "seeds", "seed -1 must lie in 0 .. 2**32 - 1"),
    "seeds.repeated": ({"seeds": [1, 1]}, "seeds", "give at least one value, none twice"),
    "seeds.none": ({"seeds": []}, "seeds", "give at least one value, none twice"),
    "train_laps.repeated": ({"train_laps": [10, 20, 10]}, "train_laps", "give at least one value, none twice"),
    "train_laps.none": ({"train_laps": ()}, "train_laps", "give at least one value, none twice"),
    "variants.none": ({"variants": []}, "variants", "name at least one model variant"),
    "variants.unknown": ({"variants": [("L0", "x")]}, "variants", "unknown parameter 'x'"),
    "bounds.unfitted": ({"variants": [("L0", "b")], "bounds": {"c": (0.0, 1.0)}}, "bounds",
                        "c is not fitted by any variant (variants)"),
}


JOINT_CASES = {
    "speeds.two": ({"speeds": ["0.78", "2.08"]}, "speeds", "a law of two coefficients needs at least 3 speeds, got 2"),
    "shared.L0": ({"shared": ("L0",)}, "shared", "L0 follows the law of the speed; share any of b, D, Q, c"),
    "shared.repeated": ({"shared": ("b", "b")}, "shared", "a parameter is named twice"),
    "bounds.unshared": ({"shared": ("b",), "bounds": {"c": (0.0, 1.0)}}, "bounds", "c is neither L0 nor a shared name"),
    "seeds.range": ({"seeds": [2**32]}, "seeds", "seed 4294967296 must lie in 0 .. 2**32 - 1"),
    "seeds.repeated": ({"seeds": [0, 0]}, "seeds", "give at least one value, none twice"),
    "laws.unknown": ({"laws": ("cubic",)}, "laws", "unknown law 'cubic'"),
}


BUILDERS = {"validate_setup": (validate_setup, VALIDATE_CASES), "joint_setup": (joint_setup, JOINT_CASES)}


@pytest.mark.parametrize(("builder", "case"), [(b, c) for b, (_, cases) in BUILDERS.items() for c in sorted(cases)])
def test_a_prediction_setup_refuses_a_bad_value_by_its_field(lab_dir: Path, builder: str, case: str) -> None:
    build, cases = BUILDERS[builder]
    given, field, problem = cases[case]
    with pytest.raises(FieldError) as info:
        build(SMALL, lab_dir, **given)
    assert info.value.field == field and problem in str(info.value), info.value
    assert info.value.message(flag).startswith(flag(field))


def test_the_cli_says_the_variants_field_as_fit(lab_dir: Path) -> None:
    with pytest.raises(FieldError) as info:
        validate_setup(SMALL, lab_dir, **VALIDATE_CASES["bounds.unfitted"][0])
    assert info.value.message(flag) == "--bounds: c is not fitted by any variant (--fit)"
