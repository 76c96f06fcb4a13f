"""``wbwarp joint``: laws of L0 across speeds against free fits, the information criteria and the onset answer."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli.main import main
from wbwarp.fit.evaluator import Evaluator
from wbwarp.defaults import PSO
from wbwarp.fit.space import ParameterSpace
from wbwarp.params import ModelOptions
from wbwarp.records import load_record
from wbwarp.studies.joint import JointSetup, LawSpace, data_points, information, onset_answer, run_joint
from wbwarp.studies.speeds import StudySetup, build_problems, discover

NX = 400


def test_law_space_maps_its_box_to_a_law_of_speed() -> None:
    speeds = np.array([0.5, 1.0, 2.0])
    base = ParameterSpace(("L0", "b"), np.array([-100.0, 0.0]), np.array([900.0, 80.0]), {"D": 1.2, "Q": 0.2})
    positions = np.array([[100.0, 700.0, 30.0], [-50.0, -50.0, 5.0]])
    for law, power in (("linear", 1), ("kinetic", 2)):
        ls = LawSpace(law, speeds, base)
        assert ls.space.names == ("L0@slowest", "L0@fastest", "b")
        assert list(ls.space.lower) == [-100.0, -100.0, 0.0] and list(ls.space.upper) == [900.0, 900.0, 80.0]
        per = ls.per_speed(positions)
        assert per.shape == (3, 2, 2)
        a0, a1 = ls.coefficients(positions)
        assert np.allclose(per[:, :, 0], a0[None] + a1[None] * speeds[:, None] ** power)
        assert np.allclose(per[0, :, 0], positions[:, 0]) and np.allclose(per[-1, :, 0], positions[:, 1])
        assert np.all(per[:, :, 1] == positions[None, :, 2])
    # the middle speed: a quarter of the way in v^2 (0.25 .. 4), a third in v
    assert per[1, 0, 0] == pytest.approx(100.0 + 600.0 * (1.0 - 0.25) / (4.0 - 0.25))


def test_information_criteria_follow_their_definition() -> None:
    costs, n = np.array([2.0, 8.0]), np.array([100, 50])
    info = information(costs, n, 3, "direct")
    m2ll = 100 * np.log(2.0 / 100) + 50 * np.log(8.0 / 50)
    assert info["minus_2_log_likelihood"] == pytest.approx(m2ll)
    assert info["aic"] == pytest.approx(m2ll + 6) and info["bic"] == pytest.approx(m2ll + 3 * np.log(150))
    # band means: RSS = mean x n, so the same sums of squares give the same likelihood
    assert information(costs / n, n, 3, "band")["aic"] == pytest.approx(info["aic"])
    z = np.sin(2 * np.pi * np.arange(NX) / 50.0)
    assert data_points("direct", z, 1.0, None) == NX // 2 + 1
    assert data_points("logpsd", z, 1.0, (25.0, 100.0)) == np.count_nonzero(
        (NX / np.arange(1, NX // 2 + 1) >= 25) & (NX / np.arange(1, NX // 2 + 1) <= 100))


def test_onset_answer() -> None:
    speeds = np.array([0.5, 1.0, 1.3, 2.0])
    answer = onset_answer(speeds, {"data": np.array([1.0, 2.0, 10.0, 12.0]), "good": np.array([1.0, 1.5, 6.0, 9.0]),
                                   "late": np.array([1.0, 1.1, 1.2, 20.0]), "crossed": np.array([1.0, 8.0, 6.0, 9.0])})
    assert answer["data"]["ratio"] == pytest.approx(11.0 / 1.5) and answer["data"]["jump"]
    assert answer["good"]["jump"] and answer["good"]["reproduces_onset"]
    # a large mean ratio from the fastest speed alone is not a step at the onset: 1.2 < 2 x 1.1
    assert answer["late"]["ratio"] > 7 and not answer["late"]["jump"] and not answer["late"]["reproduces_onset"]
    assert not answer["crossed"]["jump"] and not answer["crossed"]["reproduces_onset"]


@pytest.mark.slow
def test_joint_costs_are_the_batch_costs_of_each_speed(lab_dir: Path) -> None:
    runs = discover(lab_dir, 5, 80, ["0.78", "1.29", "2.08"])
    space = ParameterSpace.build(("L0", "b"), {"L0": (-200.0, 600.0), "b": (0.0, 80.0)},
                                 {"D": 1.2, "Q": 0.2, "c": 0.0}, NX)
    study = StudySetup(runs, NX, 1, 1.0, 5, 80, space, ModelOptions(), "direct", None, "cpu", None)
    result = run_joint(JointSetup(study, ["linear", "kinetic"], 4, 3, dict(PSO.coefficients), [0, 1]))
    free, linear, kinetic = result.models
    assert (free.model, free.k, linear.k, kinetic.k) == ("free", 6, 3, 3)
    evaluator = Evaluator(build_problems(study), device="cpu")
    for m in result.models:
        # each speed's cost of the model's parameters, evaluated alone, is the cost the study reports
        for s, params in enumerate(m.params):
            alone = evaluator.costs(space.to_params(np.array([[params["L0"], params["b"]]])), s)
            assert m.costs[s] == pytest.approx(float(alone[0]), rel=1e-12)
    assert linear.fits[0].cost == pytest.approx(linear.costs.sum(), rel=1e-12)
    assert np.allclose([p["L0"] for p in linear.params],
                       linear.coefficients["a0"] + linear.coefficients["a1"] * np.array([0.78, 1.29, 2.08]))
    assert len({p["b"] for p in kinetic.params}) == 1
    assert all(f.cost <= min(f.seed_costs) for f in free.fits)
    # with L0 and b only, the free fits are the global default's, the same as fitting each speed alone
    assert all(f.source.startswith("global, seed ") and len(f.seed_costs) == 2 for f in free.fits)
    from wbwarp.fit.strategy import GlobalSettings, global_fit
    alone = global_fit(Evaluator(build_problems(study)[1:2], device="cpu"), space, GlobalSettings(), 0)[0]
    assert free.fits[1].seed_costs[0] == pytest.approx(alone.result.best_cost, rel=1e-12)
    by_model = {c["model"]: c for c in result.comparison}
    assert by_model["free"]["n"] == 3 * (NX // 2 + 1)
    assert min(c["delta_aic"] for c in result.comparison) == 0.0
    assert result.predicted.shape == (3, 3, NX)


def test_joint_cli_refuses_two_speeds_and_unknown_laws(lab_dir: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    assert main(["joint", str(lab_dir), "--speeds", "0.78,2.08", "--out", str(tmp_path / "a")]) == 2
    assert "needs at least 3 speeds" in capsys.readouterr().err
    assert main(["joint", str(lab_dir), "--laws", "cubic", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown law 'cubic'" in err
    assert main(["joint", str(lab_dir), "--shared", "L0", "--out", str(tmp_path / "c")]) == 2
    assert "unknown parameter 'L0'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_joint_cli_writes_its_record(lab_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "j"
    assert main(["joint", "--replicas", "1", str(lab_dir), "--speeds", "0.78,1.03,1.29", "--shared", "b", "--laws", "linear", "--nx",
                 str(NX), "--particles", "2", "--iters", "1", "--seeds", "0", "--device", "cpu", "--quiet",
                 "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["joint.csv", "joint.json", "models.csv", "profiles.npz",
                                                     "tables.md"]
    record = json.loads((out / "joint.json").read_text())
    assert load_record(out).to_dict() == record  # the record validates and reads back whole
    assert set(load_record(out).extra) == {"written_by", "contents"}  # every other key a declared field
    assert record["models"] == ["free", "linear"] and record["shared"] == ["b"]
    assert "AIC = -2 ln L + 2k" in record["likelihood"] and set(record["onset"]) >= {"data", "free", "linear"}
