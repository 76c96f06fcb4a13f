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
    argv = ["fit", "--replicas", "1", "--method", "pso", "--iters", "6", "--particles", "5", "--nx", "128", "--steps", "20", "--out", str(tmp_path / "f"),
            "--rrd", str(rrd), "--quiet", "--device", "cpu"]
    assert main(argv) == 0
    fit = json.loads((tmp_path / "f" / "fit.json").read_text())
    costs = rows(rrd, "fit/best_cost", "Scalars:scalars", timeline="iteration")
    assert [it for it, _ in costs] == list(range(1, 7))
    assert float(costs[-1][1][0]) == fit["best_cost"]
    assert len(rows(rrd, "fit/particles", "Points2D:positions", timeline="iteration")) == 6
    assert {"/fit/best/L0", "/fit/best/b", "/surface/height", "/profile/measured"} <= entities(rrd)
    assert [lap for lap, _ in rows(rrd, "profile/measured", "LineStrips2D:strips")] == [25]  # start lap 5 + 20


def test_each_command_has_its_own_application_id(tmp_path: Path) -> None:
    from wbwarp.output import is_wbwarp_recording

    rrd = tmp_path / "sim.rrd"
    assert main(["simulate", "--nx", "64", "--ny", "2", "--steps", "3", "--out", str(tmp_path / "s"), "--rrd", str(rrd),
                 "--quiet", "--device", "cpu", "--rrd-height-range=-1:1"]) == 0
    assert [r.application_id for r in rr.chunk.RrdReader(rrd).recordings()] == ["wbwarp-simulate"]
    assert is_wbwarp_recording(rrd)
    assert main(["simulate", "--nx", "64", "--ny", "2", "--steps", "3", "--out", str(tmp_path / "t"), "--rrd", str(rrd),
                 "--quiet", "--device", "cpu", "--overwrite"]) == 0  # its own recording is replaceable


def test_the_global_fit_records_its_landscape_swarms_and_best_cost(lab_dir: Path, tmp_path: Path) -> None:
    d = lab_dir / "2.08ms"
    rrd = tmp_path / "fit.rrd"
    argv = ["fit", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--nx", "400",
            "--coarse", "9x5", "--basins", "2", "--refine-particles", "3", "--refine-iters", "2", "--device", "cpu",
            "--quiet", "--out", str(tmp_path / "f"), "--rrd", str(rrd)]
    assert main(argv) == 0
    fit = json.loads((tmp_path / "f" / "fit.json").read_text())
    assert [r.application_id for r in rr.chunk.RrdReader(rrd).recordings()] == ["wbwarp-fit"]
    stages = {s["stage"]: s for s in fit["stages"]}  # the driver's first pass and probe come before them
    swarms = len(stages["refine"]["swarms"])
    assert swarms >= 1 and "/fit/map/landscape" in entities(rrd)
    assert {e for e in entities(rrd) if e.startswith("/fit/map/swarms/")} == {
        f"/fit/map/swarms/swarm{k}" for k in range(swarms)}
    best = rows(rrd, "fit/best_cost", "Scalars:scalars", timeline="iteration")
    search_best = min(stages["landscape"]["best_cost"], *(s["best_cost"] for s in stages["refine"]["swarms"]))
    assert [it for it, _ in best] == [0, 1, 2] and float(best[-1][1][0]) == search_best  # the search's own costs
    assert float(best[0][1][0]) == stages["landscape"]["best_cost"]  # iteration 0: the landscape's best point
    assert len(rows(rrd, "fit/best_cost/swarm0", "Scalars:scalars", timeline="iteration")) == 2
    assert "/profile/measured" in entities(rrd)


def test_recordings_of_every_wbwarp_application_id_are_recognised(tmp_path: Path) -> None:
    from wbwarp.output import is_wbwarp_recording

    for app, ours in (("wbwarp", True), ("wbwarp-landscape", True), ("wbwarpish", False), ("other", False)):
        rec = rr.RecordingStream(app)
        stream = rec.binary_stream()
        rec.log("x", rr.Scalars(1.0))
        rec.disconnect()
        path = tmp_path / f"{app}.rrd"
        path.write_bytes(stream.read(flush=False) or b"")
        assert is_wbwarp_recording(path) is ours, app


def test_landscape_recording_is_named_in_its_record_once_written(lab_dir: Path, tmp_path: Path) -> None:
    """``landscape --rrd``, beside and inside ``--out``: the heatmap is read back, and landscape.json names
    the recording that was written (and none without one)."""
    d = lab_dir / "2.08ms"
    base = ["landscape", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--replicas", "1",
            "--x", "L0=4700:4900:3", "--y", "b=40:60:2", "--nx", "100", "--device", "cpu", "--quiet"]
    for out, rrd in ((tmp_path / "a", tmp_path / "heat.rrd"), (tmp_path / "b", tmp_path / "b" / "heat.rrd")):
        assert main([*base, "--out", str(out), "--rrd", str(rrd)]) == 0
        assert json.loads((out / "landscape.json").read_text())["rrd"] == str(rrd.resolve())
        assert {"/landscape/log10_cost", "/landscape/axes"} <= entities(rrd)
        assert [r.application_id for r in rr.chunk.RrdReader(rrd).recordings()] == ["wbwarp-landscape"]
    assert main([*base, "--out", str(tmp_path / "c")]) == 0
    assert json.loads((tmp_path / "c" / "landscape.json").read_text())["rrd"] is None
