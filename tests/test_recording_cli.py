"""``--rrd`` on simulate and fit: recordings read back and checked against the run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import rerun as rr
from test_recorder import entities, logged_field, rows

from wbwarp.cli.main import main


def test_simulate_recording_holds_every_saved_frame(tmp_path: Path) -> None:
    rrd = tmp_path / "run.rrd"
    out = tmp_path / "out"
    argv = ["simulate", "--nx", "96", "--ny", "12", "--steps", "30", "--save-every", "10", "--start-lap", "5",
            "--out", str(out), "--rrd", str(rrd), "--quiet", "--device", "cpu"]
    assert main(argv) == 0
    assert json.loads((out / "run.json").read_text())["rrd"] == str(rrd)
    fields = logged_field(rrd, "surface/height")
    assert sorted(fields) == [5, 15, 25, 35]
    np.testing.assert_allclose(fields[35], np.load(out / "final.npy"), rtol=1e-6)
    np.testing.assert_allclose(fields[5], np.load(out / "initial.npy"), rtol=1e-6)
    for entity in ("profile/cut", "spectrum/cut"):
        assert [lap for lap, _ in rows(rrd, entity, "LineStrips2D:strips")] == [5, 15, 25, 35]
    for entity in ("metrics/rms", "metrics/wavelength_mm", "metrics/total_height"):
        assert len(rows(rrd, entity, "Scalars:scalars")) == 4
    assert len(rr.chunk.RrdReader(rrd).blueprints()) >= 1


def test_simulate_recording_logs_measured_profiles_beside(lab_dir: Path, tmp_path: Path) -> None:
    rrd = tmp_path / "lab.rrd"
    argv = ["simulate", "--initial", str(lab_dir / "2.08ms" / "laps" / "lap05.txt"), "--steps", "75", "--save-every", "5",
            "--out", str(tmp_path / "o"), "--rrd", str(rrd), "--quiet", "--device", "cpu"]
    assert main(argv) == 0
    assert [lap for lap, _ in rows(rrd, "profile/measured", "LineStrips2D:strips")] == [5, 10, 20, 40, 80]


def test_fit_recording_has_iterations_and_best_run(tmp_path: Path) -> None:
    rrd = tmp_path / "fit.rrd"
    argv = ["fit", "--replicas", "1", "--iters", "6", "--particles", "5", "--nx", "128", "--steps", "20", "--out", str(tmp_path / "f"),
            "--rrd", str(rrd), "--quiet", "--device", "cpu"]
    assert main(argv) == 0
    fit = json.loads((tmp_path / "f" / "fit.json").read_text())
    costs = rows(rrd, "fit/best_cost", "Scalars:scalars", timeline="iteration")
    assert [it for it, _ in costs] == list(range(1, 7))
    assert float(costs[-1][1][0]) == fit["best_cost"]
    assert len(rows(rrd, "fit/particles", "Points2D:positions", timeline="iteration")) == 6
    assert {"/fit/best/L0", "/fit/best/b", "/surface/height", "/profile/measured"} <= entities(rrd)
    assert [lap for lap, _ in rows(rrd, "profile/measured", "LineStrips2D:strips")] == [25]  # start lap 5 + 20
