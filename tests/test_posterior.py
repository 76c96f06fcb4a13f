"""``wbwarp posterior``: the synthetic-likelihood posterior on small synthetic problems (CPU).

Real Warp runs, real emcee chains, real netCDF files read back with ArviZ.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from support import profile_file

from wbwarp import surfaces
from wbwarp.cli.main import main
from wbwarp.fit.problem import Problem
from wbwarp.fit.replicas import Replicas
from wbwarp.fit.space import ParameterSpace
from wbwarp.fit.synthetic_likelihood import FlatPrior, LogPosterior
from wbwarp.fit.thesis import BEST_2_08
from wbwarp.output import json_text
from wbwarp.records import load_record
from wbwarp.studies.inputs import RunInputs
from wbwarp.studies.posterior import (
    PosteriorSetup,
    likelihood_of,
    read_chain,
    run_posterior,
)
from wbwarp.studies.posterior_study import corner_marks, posterior_setup

pytest.importorskip("emcee")
with warnings.catch_warnings():
    warnings.simplefilter("ignore", FutureWarning)
    az = pytest.importorskip("arviz")

KNOWN = {"L0": 40.0, "b": 5.0, "D": 1.2, "Q": 0.2}
SMALL = ["--nx", "128", "--steps", "30", "--walkers", "4", "--replicas", "6", "--check-repeats", "2", "--quiet",
         "--device", "cpu"]


def _setup(seed: int, **kw) -> PosteriorSetup:
    """Data: one replica (its own noise seed) of KNOWN on a random 128-cell track, 30 laps."""
    h0 = surfaces.builtin_surface("random", 128, 1, dx_mm=1.0, seed=seed, amplitude_mm=1.0)
    data = Problem.synthetic(h0 + Replicas(2, 1e-3, 1000 + seed).noise(h0.shape)[0], KNOWN, [30], device="cpu")
    space = ParameterSpace.build(("L0", "b"), {"L0": (10.0, 100.0), "b": (1.0, 10.0)}, {"D": 1.2, "Q": 0.2}, 128)
    settings = {"replicas": 8, "walkers": 6, "max_steps": 24, "check_every": 12, "seed": seed, "device": "cpu",
                "check_repeats": 2}
    return PosteriorSetup(replace(data, initial=h0), space, {"L0": 40.0, "b": 5.0}, **(settings | kw))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_90_percent_interval_holds_the_true_parameters(seed: int) -> None:
    """Started where a fit would put it, the chain's 90 % interval contains the truth and is
    much narrower than the prior (the data carry information)."""
    result = run_posterior(_setup(seed))
    for name, width in (("L0", 90.0), ("b", 9.0)):
        s = result.summary[name]
        assert s["q05"] <= KNOWN[name] <= s["q95"], (name, s)
        assert s["q95"] - s["q05"] < 0.25 * width
    assert result.stop_reason == "step budget" and result.chain.shape == (6, 24, 2)


def test_outside_the_prior_nothing_is_simulated() -> None:
    setup = _setup(0)
    likelihood = likelihood_of(setup)
    post = LogPosterior(FlatPrior.of(setup.space), likelihood)
    lp = post(np.array([[5.0, 5.0], [40.0, 11.0]]))
    assert np.all(np.isneginf(lp)) and likelihood.members == 0
    lp = post(np.array([[5.0, 5.0], [40.0, 5.0]]))
    assert np.isneginf(lp[0]) and np.isfinite(lp[1]) and likelihood.members == setup.replicas


def test_an_interrupted_chain_resumed_is_the_uninterrupted_chain() -> None:
    whole = run_posterior(_setup(4, max_steps=14, check_every=6))

    def stop_at_5(done: int, budget: int, info: dict) -> None:
        if done == 5:
            raise KeyboardInterrupt

    part = run_posterior(_setup(4, max_steps=14, check_every=6), on_step=stop_at_5)
    assert part.interrupted and part.steps == 5
    np.testing.assert_array_equal(part.chain, whole.chain[:, :5])
    resumed = run_posterior(_setup(4, max_steps=14, check_every=6), previous=part)
    np.testing.assert_array_equal(resumed.chain, whole.chain)
    np.testing.assert_array_equal(resumed.log_prob, whole.log_prob)
    np.testing.assert_array_equal(resumed.state.accepted, whole.state.accepted)
    assert json_text(resumed.checks) == json_text(whole.checks) and resumed.state.calls == whole.state.calls


def test_cli_record_chain_file_and_arviz_diagnostics(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "p"
    assert main(["posterior", *SMALL, "--max-steps", "10", "--check-every", "5", "--out", str(out)]) == 0
    assert "synthetic self-check" in capsys.readouterr().out
    rec = json.loads((out / "posterior.json").read_text())
    assert load_record(out).to_dict() == rec  # the record validates and reads back whole
    assert {"chain.nc", "posterior.json", "corner.png"} <= {p.name for p in out.iterdir()}
    for name in ("L0", "b"):
        assert set(rec["parameters"][name]) >= {"median", "q05", "q16", "q84", "q95", "r_hat", "ess"}
    for key in ("acceptance_fraction", "stop", "prior", "statistics", "statistics_check", "versions", "seed",
                "invocation", "known", "sampler_state", "saltation"):
        assert rec[key] is not None, key
    assert rec["stop"]["reason"] == "step budget" and rec["steps"] == 10
    assert rec["prior"]["bounds"] == {"L0": [10.0, 100.0], "b": [1.0, 10.0]}
    assert len(rec["statistics"]["labels"]) == len(rec["statistics"]["observed"]) == 5   # 2 bands + 3
    assert "near_normal" in rec["statistics_check"] and "conditioning" in rec["statistics_check"]
    idata = az.from_netcdf(str(out / "chain.nc"))
    assert idata.posterior["L0"].shape == (4, 10) and idata.sample_stats["lp"].shape == (4, 10)
    half = idata.sel(draw=slice(5, None))
    for name in ("L0", "b"):
        assert rec["parameters"][name]["r_hat"] == pytest.approx(float(az.rhat(half)[name]), rel=1e-12)
        assert rec["parameters"][name]["ess"] == pytest.approx(float(az.ess(half, method="bulk")[name]), rel=1e-12)
        values = half.posterior[name].values.ravel()
        assert rec["parameters"][name]["q05"] == pytest.approx(np.quantile(values, 0.05), rel=1e-12)
    assert main(["rerun", str(out), "--quiet", "--out", str(tmp_path / "again")]) == 0   # same seed, same chain
    np.testing.assert_array_equal(read_chain(tmp_path / "again" / "chain.nc", ("L0", "b"))[0],
                                  read_chain(out / "chain.nc", ("L0", "b"))[0])


@pytest.mark.slow
def test_ctrl_c_keeps_the_chain_and_resume_continues_it(tmp_path: Path) -> None:
    """A real SIGINT mid-run: the record and chain so far are published; --resume to N steps
    gives the chain of an uninterrupted N-step run, bit for bit."""
    cut = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "wbwarp.cli.main", "posterior", *SMALL, "--max-steps", "100000",
                             "--check-every", "4", "--out", str(cut)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".cut.tmp-*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(4)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    rec = json.loads((cut / "posterior.json").read_text())
    assert rec["interrupted"] and rec["stop"]["reason"] == "interrupted" and rec["steps"] >= 1
    n = rec["steps"] + 3
    assert main(["posterior", "--resume", str(cut), "--max-steps", str(n), "--quiet", "--out",
                 str(tmp_path / "resumed")]) == 0
    assert main(["posterior", *SMALL, "--max-steps", str(n), "--check-every", "4", "--out",
                 str(tmp_path / "whole")]) == 0
    names = ("L0", "b")
    chain, lp = read_chain(tmp_path / "resumed" / "chain.nc", names)
    whole, whole_lp = read_chain(tmp_path / "whole" / "chain.nc", names)
    assert chain.shape == (4, n, 2)
    np.testing.assert_array_equal(chain, whole)
    np.testing.assert_array_equal(lp, whole_lp)
    resumed = json.loads((tmp_path / "resumed" / "posterior.json").read_text())
    assert resumed["resumed_from"] == str(cut.resolve())


def test_bad_options_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for extra, expected in ((["--walkers", "3"], "--walkers"), (["--start", "L0=500,b=5"], "outside the prior"),
                            (["--statistics", "wavelet"], "--statistics"), (["--replicas", "1"], "--replicas"),
                            (["--from-fit", str(tmp_path)], "--from-fit")):
        assert main(["posterior", *SMALL, "--out", str(tmp_path / "o"), *extra]) == 2
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_per_speed_table_and_saltation_on_lab_data(lab_dir: Path, tmp_path: Path) -> None:
    """Two speeds, started at the thesis's sets: at 0.78 m/s the clamp cuts most jumps (creep only,
    P(saltation) small), at 2.08 m/s none (P 1); the table and figure are written."""
    from wbwarp.report.posterior_speeds import main as table_main

    starts = {"0.78ms": "L0=-70.89,b=68.99", "2.08ms": "L0=4808.85,b=50.94"}
    for speed, start in starts.items():
        d = lab_dir / speed
        assert main(["posterior", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80",
                     "--start", start, "--walkers", "4", "--replicas", "3", "--check-repeats", "2", "--max-steps", "8",
                     "--check-every", "4", "--device", "cpu", "--quiet", "--out", str(tmp_path / speed)]) == 0
    assert table_main([str(tmp_path / "table"), *(str(tmp_path / s) for s in starts)]) == 0
    rows = (tmp_path / "table" / "posterior_speeds.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[1].startswith("0.78,") and rows[2].startswith("2.08,")
    assert (tmp_path / "table" / "posterior_speeds.png").stat().st_size > 10_000
    salt = {s: json.loads((tmp_path / s / "posterior.json").read_text())["saltation"] for s in starts}
    assert salt["0.78ms"]["probability"] < 0.25 and salt["2.08ms"]["probability"] == 1.0


def test_walkers_start_from_a_fit_folder(tmp_path: Path) -> None:
    assert main(["fit", "--nx", "128", "--steps", "30", "--particles", "4", "--iters", "2", "--method", "pso",
                 "--quiet", "--device", "cpu", "--out", str(tmp_path / "fit")]) == 0
    best = json.loads((tmp_path / "fit" / "fit.json").read_text())["best"]
    assert main(["posterior", *SMALL, "--max-steps", "2", "--from-fit", str(tmp_path / "fit"),
                 "--out", str(tmp_path / "p")]) == 0
    rec = json.loads((tmp_path / "p" / "posterior.json").read_text())
    assert rec["start"]["point"] == {"L0": best["L0"], "b": best["b"]}
    assert rec["start"]["source"].startswith("from_fit") and "expected-cost fit" in rec["marks"]
    chain, _ = read_chain(tmp_path / "p" / "chain.nc", ("L0", "b"))
    assert np.all(np.abs(chain[:, 0, 0] - best["L0"]) < 5 * 0.01 * 90)   # the ball: sd 1 % of the prior width


def test_measured_targets_take_the_default_replicas(lab_dir: Path, tmp_path: Path) -> None:
    """Without --replicas a posterior on measured targets runs with K = REPLICAS (it once refused
    its own default: the problem's ensemble got K None)."""
    from wbwarp.studies.posterior_study import REPLICAS

    d = lab_dir / "2.08ms"
    assert main(["posterior", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80",
                 "--walkers", "4", "--check-repeats", "2", "--max-steps", "2", "--check-every", "2",
                 "--device", "cpu", "--quiet", "--out", str(tmp_path / "p")]) == 0
    rec = json.loads((tmp_path / "p" / "posterior.json").read_text())
    assert rec["sampler"]["replicas"]["count"] == REPLICAS


def test_corner_marks_of_the_self_check_and_of_measured_targets(tmp_path: Path) -> None:
    """The self-check marks its known values (its start is them), measured targets the thesis's 2.08 m/s
    fit and the start; a start from a fit folder is marked as the expected-cost fit in both."""
    (tmp_path / "fit").mkdir()
    (tmp_path / "fit" / "fit.json").write_text(json.dumps({"best": {"L0": 30.0, "b": 3.0, "D": 1.2, "Q": 0.2}}))
    self_check = RunInputs(nx=128, steps=30, device="cpu")
    setup, known, source = posterior_setup(self_check)
    assert known is not None and corner_marks(setup, known, source) == {"known": known}
    setup, known, source = posterior_setup(self_check, from_fit=tmp_path / "fit")
    assert corner_marks(setup, known, source) == {"known": known, "expected-cost fit": {"L0": 30.0, "b": 3.0}}
    measured = RunInputs(initial=profile_file(tmp_path / "lap05.txt", 0.0),
                         targets=((profile_file(tmp_path / "lap08.txt", 0.5), 8),), nx=64, device="cpu")
    setup, known, source = posterior_setup(measured, start={"L0": 20.0, "b": 2.0})
    assert known is None and source == "start"
    assert corner_marks(setup, known, source) == {"thesis 2.08 m/s best fit": BEST_2_08,
                                                  "start": {"L0": 20.0, "b": 2.0}}
    setup, known, source = posterior_setup(measured, from_fit=tmp_path / "fit")
    assert corner_marks(setup, known, source) == {"thesis 2.08 m/s best fit": BEST_2_08,
                                                  "expected-cost fit": {"L0": 30.0, "b": 3.0}}
