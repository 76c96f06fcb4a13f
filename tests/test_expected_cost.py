"""The expected cost over replica ensembles (issue 18): pairing, fresh seeds, the regime
probe, the fit protocol and fit.json's expected_cost, on real Warp runs (CPU)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli.main import main
from wbwarp.errors import FieldError
from wbwarp.fit.evaluator import Evaluator
from wbwarp.fit.expected import probe_regime
from wbwarp.fit.problem import Problem
from wbwarp.fit.replicas import ExpectedCost, Replicas, fresh_seed
from wbwarp.fit.space import ParameterSpace
from wbwarp.fit.strategy import GlobalSettings
from wbwarp.params import ModelParams
from wbwarp.studies.fitting import FitSetup, run_fit

KNOWN = {"L0": 40.0, "b": 5.0}
"""The synthetic self-check's pair: chaotic over 60 laps on a random 256-cell track."""


def _track(seed: int = 3, nx: int = 256) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, 1.0, (1, nx))


def _space(nx: int = 256) -> ParameterSpace:
    return ParameterSpace.build(("L0", "b"), {"L0": (20.0, 60.0), "b": (1.0, 9.0)}, {"D": 1.2, "Q": 0.2, "c": 0.0}, nx)


def _chaotic_problem(replicas: Replicas = Replicas(8, 1e-3, 0)) -> Problem:
    """Data generated from one noisy replica of the known pair (not the plain run)."""
    h0 = _track()
    noisy = h0 + np.random.default_rng(99).normal(0.0, 1e-3, h0.shape)
    truth = Problem.synthetic(noisy, KNOWN, [60], device="cpu")
    return Problem(h0, truth.objective, start_lap=0).with_replicas(replicas)


def test_replicas_validate_their_fields() -> None:
    for bad in (dict(count=0), dict(count=2.5), dict(noise_mm=-1.0), dict(noise_mm=float("nan")), dict(seed=-1)):
        with pytest.raises(FieldError):
            Replicas(**bad)


def test_noise_is_a_function_of_the_seed_and_fresh_seeds_differ() -> None:
    a, b = Replicas(4, 1e-3, 7), Replicas(4, 1e-3, 7)
    np.testing.assert_array_equal(a.noise((2, 16)), b.noise((2, 16)))
    assert np.std(a.noise((2, 16))) == pytest.approx(1e-3, rel=0.5)
    fresh = a.fresh(4, fresh_seed(7))
    assert fresh.seed != a.seed and not np.array_equal(fresh.noise((2, 16)), a.noise((2, 16)))
    assert np.all(Replicas(1, 1e-3, 7).noise((2, 16)) == 0)  # one replica: the plain run


def test_replicas_are_paired_across_candidates_and_batches() -> None:
    """Every candidate of a search sees the same K replicas: a candidate's K costs do not depend on
    which other candidates share its batch."""
    problem = _chaotic_problem()
    ev = Evaluator(problem, device="cpu")
    both = ModelParams.broadcast(2, L0=np.array([40.0, 45.0]), b=5.0)
    together = ev.replica_costs(both)
    alone = Evaluator(problem, device="cpu").replica_costs(ModelParams.broadcast(1, L0=45.0, b=5.0))
    np.testing.assert_array_equal(together[1], alone[0])
    assert together.shape == (2, 8) and np.ptp(together[0]) > 0  # the replicas differ (chaos)
    np.testing.assert_allclose(ev.costs(both), together.mean(axis=1), rtol=0, atol=0)


def test_expected_cost_equals_the_plain_cost_without_noise() -> None:
    problem = _chaotic_problem(Replicas(6, 0.0, 0))
    params = ModelParams.broadcast(3, L0=np.array([30.0, 40.0, 50.0]), b=np.array([3.0, 5.0, 7.0]))
    plain = Evaluator(problem.with_replicas(Replicas(1)), device="cpu").costs(params)
    np.testing.assert_array_equal(Evaluator(problem, device="cpu").replica_costs(params), np.repeat(plain[:, None], 6, 1))


def test_regime_probe_regular_for_creep_chaotic_above_the_onset() -> None:
    problem = _chaotic_problem()
    ev = Evaluator(problem, device="cpu")
    space = _space()
    probe = Replicas(8, 1e-3, 5)
    creep = probe_regime(ev, {"L0": 20.0, "b": 0.0}, space, probe, 16)  # b = 0: no height feedback, pure transport
    assert creep.name == "regular" and creep.search_replicas == 1 and creep.spread_over_mean < 1e-3
    chaos = probe_regime(ev, KNOWN, space, probe, 16)
    assert chaos.name == "chaotic" and chaos.search_replicas == 16 and chaos.spread_over_mean > 1e-2


def test_expected_cost_summary_is_consistent() -> None:
    costs = np.random.default_rng(0).gamma(4.0, 10.0, 256)
    e = ExpectedCost.of(costs, Replicas(256, 1e-3, 1))
    assert e.se == pytest.approx(e.sd / math.sqrt(256)) and e.q10 <= e.mean <= e.q90
    assert e.tied_with(e) and not ExpectedCost.of(costs + 10 * e.sd, Replicas(256)).tied_with(e)


def _fit(seed: int) -> tuple:
    settings = GlobalSettings(coarse=(9, 5), basins=2, particles=6, iters=4)
    setup = FitSetup(_chaotic_problem(Replicas(8, 1e-3, seed)), _space(), settings=settings, seed=seed, device="cpu",
                     fresh_replicas=64, neighbours=False)
    return setup, run_fit(setup)


@pytest.mark.slow
def test_chaotic_fit_recovers_the_known_pair_within_its_statistical_precision() -> None:
    """Across seeds: each fit is chaotic, chooses by fresh replicas, and the known pair scored on the
    same fresh replicas is tied with (or worse than) the answer within 2 combined SE; the seeds agree."""
    answers = []
    for seed in (0, 1):
        setup, outcome = _fit(seed)
        assert outcome.regime.name == "chaotic" and not outcome.interrupted
        e = outcome.expected
        assert e.replicas == 64 and e.seed == setup.fresh().seed != seed
        assert outcome.chosen.expected.mean == min(c.expected.mean for c in outcome.candidates)
        known = Evaluator(setup.problem, device="cpu").replica_costs(
            setup.space.to_params(np.array([[KNOWN["L0"], KNOWN["b"]]])), 0, setup.fresh())[0]
        k = ExpectedCost.of(known, setup.fresh())
        assert e.mean <= k.mean + 2 * math.hypot(e.se, k.se), (seed, e, k)
        assert outcome.region["candidates"] >= 1
        answers.append(e)
    assert answers[0].tied_with(answers[1], 3.0) or answers[1].tied_with(answers[0], 3.0)


@pytest.mark.slow
def test_fit_json_reports_the_expected_cost(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "f"
    assert main(["fit", "--out", str(out), "--quiet", "--device", "cpu", "--nx", "256", "--steps", "40",
                 "--particles", "6", "--iters", "5", "--replicas", "4", "--fresh-replicas", "32"]) == 0
    said = capsys.readouterr().out
    fit = json.loads((out / "fit.json").read_text())
    e = fit["expected_cost"]
    assert set(e) >= {"mean", "se", "sd", "q10", "q90", "replicas", "noise_mm"}
    assert e["replicas"] == (32 if fit["regime"]["name"] == "chaotic" else 8) and e["noise_mm"] == 1e-3
    assert e["se"] == pytest.approx(e["sd"] / math.sqrt(e["replicas"])) and e["q10"] <= e["q90"]
    assert fit["single_run_cost"] is not None and fit["region"]["candidates"] >= 1
    assert fit["best"]["L0"] == fit["candidates"][[c["expected_cost"]["mean"] for c in fit["candidates"]].index(
        min(c["expected_cost"]["mean"] for c in fit["candidates"]))]["L0"]
    assert "expected cost" in said and "(one draw)" in said and "region:" in said


@pytest.mark.slow
def test_speed_study_on_the_expected_cost_equals_each_fit_alone(lab_dir: Path) -> None:
    """Each speed of the expected-cost study is `run_fit` on that speed alone; its answer and the thesis sets
    are scored on one common fresh ensemble, with the model's amplitude spread there."""
    from wbwarp.params import ModelOptions
    from wbwarp.studies.speeds import EXPECTED_COLUMNS, StudySetup, build_problems, discover, result_rows, \
        run_expected_study

    nx = 800
    runs = discover(lab_dir, 5, 80, ["1.03", "2.08ms"])
    space = ParameterSpace.build(("L0", "b"), {"L0": (-200.0, 1200.0), "b": (0.0, 60.0)}, {"D": 1.2, "Q": 0.2}, nx)
    settings = GlobalSettings(coarse=(5, 4), basins=1, particles=3, iters=2)
    setup = StudySetup(runs, nx, 1, 1.0, 5, 80, space, ModelOptions(), "direct", None, "cpu", None,
                       Replicas(4, 1e-3, 2))  # as `wbwarp speeds --seed 2`: the replicas' noise from the seed too
    study = run_expected_study(setup, seed=2, fresh_replicas=16, settings=settings)
    rows = result_rows(study, nx)
    for problem, result, row in zip(build_problems(setup), study.results, rows):
        alone = run_fit(FitSetup(problem, space, settings=settings, seed=2, device="cpu", fresh_replicas=16))
        assert result.expected["fit"]["expected_cost"] == alone.expected.as_dict()
        assert (row["L0"], row["b"]) == (alone.best["L0"], alone.best["b"])
        assert set(EXPECTED_COLUMNS) <= set(row) and row["dynamics"] == alone.regime.name
        common = result.expected["common"]
        assert "fit" in common and len(common) == 1 + (result.run.name in ("1.03ms", "2.08ms")) * (
            2 if result.run.name == "2.08ms" else 1)
        assert all(v["replicas"] == 16 for v in common.values())
        amp = result.expected["amplitude_model_mm"]
        assert amp["q10"] <= amp["median"] <= amp["q90"]


def test_replica_costs_on_the_test_device_agree_with_host_spectra_and_are_deterministic(device: str) -> None:
    """On the test device (``WBWARP_TEST_DEVICE``), the replicas' costs computed where the profiles are
    (device spectra) equal pyFFTW's on the host, and a second call gives the same bits."""
    problem = _chaotic_problem(Replicas(6, 1e-3, 4))
    params = ModelParams.broadcast(3, L0=np.array([30.0, 40.0, 50.0]), b=np.array([3.0, 5.0, 7.0]))
    on_device = Evaluator(problem, device=device, spectra="device")
    first = on_device.replica_costs(params)
    np.testing.assert_array_equal(first, on_device.replica_costs(params))
    host = Evaluator(problem, device=device, spectra="host").replica_costs(params)
    np.testing.assert_allclose(first, host, rtol=1e-9, atol=1e-12)
    plain = Evaluator(problem.with_replicas(Replicas(1)), device=device).costs(params)
    assert not np.allclose(first.mean(axis=1), plain)  # above the onset the replicas' mean is not one run


@pytest.mark.slow
def test_validate_and_joint_fit_the_expected_cost_by_default(lab_dir: Path, tmp_path: Path) -> None:
    """With replicas (the default) validate's fits are re-scored on fresh replicas and every candidate gets a
    held-out expected cost with its SE; joint's fits carry the expected cost too."""
    import csv

    small = ["--nx", "600", "--particles", "2", "--iters", "1", "--seeds", "0", "--device", "cpu", "--quiet",
             "--replicas", "2"]
    assert main(["validate", str(lab_dir), "--speeds", "2.08", "--objectives", "direct", "--fit", "L0,b",
                 "--bounds", "L0=0:600,b=0:60", *small, "--out", str(tmp_path / "v")]) == 0
    with (tmp_path / "v" / "validate.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert rows and all(float(r["heldout_expected_se"]) > 0 and float(r["heldout_expected_cost"]) > 0 for r in rows)
    fit = json.loads((tmp_path / "v" / "validate.json").read_text())
    assert fit["command"] == "validate"
    assert main(["joint", str(lab_dir), "--speeds", "0.78,1.03,1.29", "--shared", "b", "--laws", "linear",
                 "--bounds", "L0=-200:600,b=0:60", *small, "--out", str(tmp_path / "j")]) == 0
    record = json.loads((tmp_path / "j" / "joint.json").read_text())
    assert record["models"] == ["free", "linear"]
