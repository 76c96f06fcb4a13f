"""``wbwarp validate``: fits of the evolution laps, scored on the held-out lap, on the lab data."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from wbwarp import reference, surfaces
from wbwarp.cli.main import main
from wbwarp.defaults import PSO
from wbwarp.fit.space import ParameterSpace
from wbwarp.metrics.objectives import MultiTargetObjective, Target
from wbwarp.params import ModelOptions, ModelParams
from wbwarp.profiles import load_profile
from wbwarp.studies.restarts import fit_swarms, pure_creep_position
from wbwarp.fit.thesis import GROWTH_TABLE_PARAMS
from wbwarp.studies.validate import (
    PURE_CREEP,
    THESIS,
    ValidateSetup,
    discover_evolutions,
    objective_summary,
    run_validate,
    table_objectives,
    table_per_speed,
)

NX = 400
GROWTH = f"{THESIS}: growth table"


def _setup(lab: Path, objectives: list[str], seeds: list[int], names: list[str] | None = None) -> ValidateSetup:
    runs = discover_evolutions(lab, names=names)
    return ValidateSetup(runs, NX, 1, 1.0, 5, (10, 20, 40), 80, [("L0", "b")], objectives,
                         {"L0": (-200.0, 800.0), "b": (0.0, 80.0)}, {"L0": 4808.85, "b": 50.94, "D": 1.2, "Q": 0.2},
                         ModelOptions(), None, "cpu", None, 4, 3, dict(PSO.coefficients), seeds)


def test_discover_finds_the_three_evolution_runs(lab_dir: Path) -> None:
    runs = discover_evolutions(lab_dir)
    assert [r.name for r in runs] == ["0.78ms", "1.29ms", "2.08ms"]
    assert all(r.initial.parent.name == "laps" and sorted(r.train) == [10, 20, 40] for r in runs)
    assert runs[0].heldout == lab_dir / "0.78ms" / "laps" / "lap80.txt"


def test_discover_refuses_bad_laps_and_missing_files(lab_dir: Path) -> None:
    from wbwarp.errors import InputError

    with pytest.raises(InputError, match="held-out lap must not be a training lap"):
        discover_evolutions(lab_dir, train_laps=(10, 80), heldout_lap=80)
    with pytest.raises(InputError, match="lap30.txt: no such file"):
        discover_evolutions(lab_dir, train_laps=(10, 30))
    with pytest.raises(InputError, match="0.52ms/laps/lap05.txt: no such file"):
        discover_evolutions(lab_dir, names=["0.52"])


@pytest.mark.slow
def test_validate_scores_match_the_fits_and_the_numpy_reference(lab_dir: Path) -> None:
    setup = _setup(lab_dir, ["direct", "logpsd"], [0, 1], names=["0.78", "2.08"])
    result = run_validate(setup)
    assert not result.interrupted
    rows = result.rows
    assert [(r["speed"], r["model"], r["objective"]) for r in rows] == [
        (s, m, o) for s in ("0.78ms", "2.08ms")
        for m, o in (("L0,b", "direct"), ("L0,b", "logpsd"), (GROWTH, ""),
                     *([("thesis: thesis best fit", "")] if s == "2.08ms" else []), (PURE_CREEP, ""))]
    fits = {(e.objective, s): f for e in result.fits for s, f in enumerate(e.fits)}
    for r in rows:
        if r["model"] == "L0,b":
            fit = fits[(r["objective"], ["0.78ms", "2.08ms"].index(r["speed"]))]
            # the training cost of the fit, re-scored in another batch, is the fit's own best cost
            assert r["train_cost"] == pytest.approx(fit.cost, rel=1e-12)
            assert len(fit.seed_costs) == 2 and fit.cost <= min(fit.seed_costs)
            assert fit.cost <= fit.pure_creep_cost
            assert r["train_cost"] == r[f"train_{r['objective']}"]
        if r["model"] == GROWTH:
            assert (r["L0"], r["b"], r["c"]) == (*GROWTH_TABLE_PARAMS[r["speed"]].values(), 0.0)
    # pure creep's held-out cost from a plain numpy run of the model (b = 0) to lap 80
    d = lab_dir / "2.08ms" / "laps"
    h = reference.run(surfaces.extrude(load_profile(d / "lap05.txt", NX), 1)[None],
                      ModelParams.broadcast(1, L0=0.0, b=0.0), ModelOptions(), 75)
    expected = MultiTargetObjective([Target(load_profile(d / "lap80.txt", NX), 80)], "direct").cost({80: h[:, 0, :]})
    creep = next(r for r in rows if r["speed"] == "2.08ms" and r["model"] == PURE_CREEP)
    assert creep["heldout_direct"] == pytest.approx(float(expected[0]), rel=1e-9)
    # pure creep's neighbours (|L| < 0.5 cell) land where pure creep does: the same held-out cost
    assert creep["neighbour_objective"] == "direct"
    assert creep["neighbour_heldout_median"] == creep["heldout_direct"]
    for r in rows:
        assert r["neighbour_heldout_q10"] <= r["neighbour_heldout_median"] <= r["neighbour_heldout_q90"]
        assert r["neighbour_objective"] == (r["objective"] or "direct")
    assert "held-out, 16 neighbours" in table_per_speed(rows, "direct")
    assert np.array_equal(result.measured[1], load_profile(d / "lap80.txt", NX))
    assert np.allclose(result.predicted[1, 4], h[0, 0], atol=1e-9)
    summary = objective_summary(rows)
    assert [(s["objective"], s["model"], s["speeds"]) for s in summary] == [
        ("direct", "L0,b", 2), ("logpsd", "L0,b", 2), ("-", GROWTH, 2), ("-", PURE_CREEP, 2),
        ("-", "thesis: thesis best fit", 1)]
    assert summary[2]["heldout_direct"] == pytest.approx(sum(r["heldout_direct"] for r in rows if r["model"] == GROWTH))
    assert "| 2.08ms | thesis: growth table | - |" in table_per_speed(rows, "direct")
    assert table_objectives(summary).count("\n") == 6


def _bowl(positions: np.ndarray) -> np.ndarray:
    """Costs (S, P): swarm s has its minimum at b = 0 (a corner PSO rarely hits), L0 = 3 s."""
    s = np.arange(positions.shape[0])[:, None]
    return (positions[..., 0] - 3.0 * s) ** 2 + 5.0 * positions[..., 1] + 1.0


def test_fit_swarms_keeps_the_best_seed_and_falls_back_to_pure_creep() -> None:
    space = ParameterSpace(("L0", "b"), np.array([-10.0, 0.0]), np.array([10.0, 4.0]), {})
    creep = pure_creep_position(space)
    assert creep is not None and list(creep) == [0.0, 0.0]
    fits = fit_swarms(_bowl, 2, space, 3, 2, dict(PSO.coefficients), [0, 1, 2])
    again = fit_swarms(_bowl, 2, space, 3, 2, dict(PSO.coefficients), [0, 1, 2])
    assert all(np.array_equal(a.position, b.position) and a.seed_costs == b.seed_costs for a, b in zip(fits, again))
    assert fits[0].source == "pure creep" and fits[0].cost == 1.0  # L0 = 0, b = 0 is swarm 0's minimum
    assert len(fits[1].seed_costs) == 3 and fits[1].cost <= min(fits[1].seed_costs)
    assert fits[1].pure_creep_cost == 10.0
    assert fits[1].source.startswith("seed") or fits[1].cost == 10.0
    assert pure_creep_position(ParameterSpace(("L0",), np.array([0.0]), np.array([1.0]), {})) is None


def test_validate_cli_writes_the_folder_and_refuses_bad_laps(lab_dir: Path, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "v"
    assert main(["validate", "--replicas", "1", str(lab_dir), "--speeds", "0.78", "--nx", str(NX), "--particles", "2", "--iters", "1",
                 "--seeds", "0", "--objectives", "band", "--bounds", "L0=-100:400,b=0:60", "--device", "cpu",
                 "--quiet", "--out", str(out)]) == 0
    assert "held-out lap cost (band)" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["heldout.npz", "tables.md", "validate.csv", "validate.json"]
    record = json.loads((out / "validate.json").read_text())
    assert record["command"] == "validate" and record["train_laps"] == [10, 20, 40]
    with (out / "validate.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["model"] for r in rows] == ["L0,b", "L0,b,c", GROWTH, PURE_CREEP]  # the slope law by default
    assert main(["validate", str(lab_dir), "--heldout-lap", "40", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "held-out lap must not be a training lap" in err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_the_slope_law_starts_from_the_plain_fit_and_is_never_worse(lab_dir: Path) -> None:
    runs = discover_evolutions(lab_dir, names=["1.29", "2.08"])
    setup = ValidateSetup(runs, NX, 1, 1.0, 5, (10, 20, 40), 80, [("L0", "b", "c"), ("L0", "b")], ["direct"],
                          {"L0": (-200.0, 800.0), "b": (0.0, 80.0), "c": (-100.0, 100.0)},
                          {"L0": 4808.85, "b": 50.94, "D": 1.2, "Q": 0.2, "c": 0.0}, ModelOptions(), None, "cpu",
                          None, 3, 2, dict(PSO.coefficients), [0])
    result = run_validate(setup)
    slope, plain = result.fits  # in the order asked for, though the plain variant is fitted first
    assert slope.variant == ("L0", "b", "c") and plain.variant == ("L0", "b")
    for s in range(2):
        assert plain.fits[s].source.startswith("global, seed 0")
        assert slope.fits[s].cost <= plain.fits[s].cost  # its first particle is the plain fit with c = 0
