"""Typed run records (JSON round trip, old records, unknown keys) and ``wbwarp rerun`` (same bits)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli.main import main
from wbwarp.errors import InputError
from wbwarp.records import (
    SCHEMA_VERSION,
    FitRecord,
    LandscapeRecord,
    SimulateRecord,
    SpeedsRecord,
    SweepRecord,
    ValidateRecord,
    load_record,
)

SMALL = ["--nx", "64", "--ny", "4", "--steps", "12", "--L0", "9", "--b", "2", "--quiet"]


@pytest.mark.parametrize("cls", [SimulateRecord, FitRecord, SweepRecord, SpeedsRecord, LandscapeRecord, ValidateRecord])
def test_round_trip_keeps_every_field_and_unknown_keys(cls: type) -> None:
    record = cls.from_dict({"wall_s": 1.5, "device": {"device": "cpu"}, "added_by_a_tool": [1, 2]})
    assert record.command == cls.COMMAND and record.schema_version == 0
    again = cls.from_json(record.to_json())
    assert again == record
    assert json.loads(record.to_json())["added_by_a_tool"] == [1, 2]


def test_to_json_is_strict_json() -> None:
    record = FitRecord(best_cost=float("inf"), cost_history=[float("nan"), np.float64(2.0)],
                       final_positions=np.ones((2, 2)))
    data = json.loads(record.to_json())
    assert data["best_cost"] is None and data["cost_history"] == [None, 2.0]
    assert data["final_positions"] == [[1.0, 1.0], [1.0, 1.0]]


def test_version_0_record_gives_the_initial_file(tmp_path: Path) -> None:
    (tmp_path / "run.json").write_text(json.dumps({"command": "simulate", "initial": "file /data/lap05.txt"}))
    record = load_record(tmp_path)
    assert isinstance(record, SimulateRecord) and record.initial_file == "/data/lap05.txt"


def test_newer_schema_and_bad_json_are_refused(tmp_path: Path) -> None:
    (tmp_path / "fit.json").write_text(json.dumps({"schema_version": SCHEMA_VERSION + 1}))
    with pytest.raises(InputError, match="newer than this wbwarp"):
        load_record(tmp_path)
    (tmp_path / "fit.json").write_text("{")
    with pytest.raises(InputError, match=r"fit\.json:1: not valid JSON"):
        load_record(tmp_path)
    with pytest.raises(InputError, match="not an output folder of simulate, fit, sweep, speeds, landscape, validate, joint, posterior"):
        load_record(tmp_path.parent)


def test_simulate_record_loads_typed(tmp_path: Path) -> None:
    assert main(["simulate", *SMALL, "--out", str(tmp_path / "a")]) == 0
    record = load_record(tmp_path / "a")
    assert isinstance(record, SimulateRecord)
    assert record.schema_version == SCHEMA_VERSION and record.steps_done == 12
    assert record.saved_steps[0] == 0 and record.saved_steps[-1] == 12
    assert record.invocation["command"] == "simulate"
    assert record.invocation["options"]["out"] == str((tmp_path / "a").absolute())


def _files(folder: Path, names: list[str]) -> dict[str, bytes]:
    return {n: (folder / n).read_bytes() for n in names}


def test_rerun_simulate_gives_the_same_bits(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", *SMALL, "--surface", "random", "--seed", "3", "--out", "first"]) == 0
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the record resolves from anywhere
    assert main(["rerun", str(tmp_path / "first"), "--quiet"]) == 0
    again = tmp_path / "first-rerun"
    names = ["initial.npy", "final.npy", "profiles.csv"]
    assert _files(again, names) == _files(tmp_path / "first", names)
    a, b = load_record(tmp_path / "first"), load_record(again)
    assert (a.params, a.grid, a.seed, a.total_height_after_mm) == (b.params, b.grid, b.seed, b.total_height_after_mm)
    assert main(["rerun", str(tmp_path / "first"), "--quiet"]) == 0
    assert (tmp_path / "first-rerun-2" / "final.npy").read_bytes() == (tmp_path / "first" / "final.npy").read_bytes()


def test_rerun_fit_gives_the_same_fit(tmp_path: Path) -> None:
    args = ["fit", "--replicas", "1", "--nx", "64", "--steps", "5", "--iters", "3", "--particles", "4", "--seed", "2", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "fit")]) == 0
    assert main(["rerun", str(tmp_path / "fit"), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    a, b = load_record(tmp_path / "fit"), load_record(tmp_path / "again")
    assert isinstance(b, FitRecord) and b.synthetic
    assert (a.best, a.best_cost, a.cost_history, a.final_positions) == (b.best, b.best_cost, b.cost_history,
                                                                           b.final_positions)


def test_rerun_sweep_gives_the_same_table(tmp_path: Path) -> None:
    args = ["sweep", "--nx", "256", "--ny", "1", "--steps", "5", "--vary", "L0=10:30:3", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "sw")]) == 0
    assert main(["rerun", str(tmp_path / "sw"), "--out", str(tmp_path / "sw2"), "--quiet"]) == 0
    assert (tmp_path / "sw2" / "sweep.csv").read_bytes() == (tmp_path / "sw" / "sweep.csv").read_bytes()
    assert isinstance(load_record(tmp_path / "sw2"), SweepRecord)


def test_rerun_refuses_a_record_without_invocation(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "run.json").write_text(json.dumps({"command": "simulate"}))
    assert main(["rerun", str(tmp_path)]) == 2
    assert "does not say how the run was invoked" in capsys.readouterr().err


def test_rerun_speeds_gives_the_same_table(lab_dir: Path, tmp_path: Path) -> None:
    args = ["speeds", "--replicas", "1", str(lab_dir), "--speeds", "1.03,2.08", "--particles", "3", "--iters", "2", "--nx", "1000",
            "--device", "cpu", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "sp")]) == 0
    assert main(["rerun", str(tmp_path / "sp"), "--out", str(tmp_path / "sp2"), "--quiet"]) == 0
    assert (tmp_path / "sp2" / "speeds.csv").read_bytes() == (tmp_path / "sp" / "speeds.csv").read_bytes()
    record = load_record(tmp_path / "sp2")
    assert isinstance(record, SpeedsRecord) and record.invocation["options"]["folder"] == str(lab_dir.absolute())


def test_rerun_landscape_gives_the_same_costs(lab_dir: Path, tmp_path: Path) -> None:
    d = lab_dir / "2.08ms"
    args = ["landscape", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--nx", "400",
            "--x", "L0=-50:350:3", "--y", "b=0:40:2", "--device", "cpu", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "ls")]) == 0
    record = load_record(tmp_path / "ls")
    assert isinstance(record, LandscapeRecord) and record.schema_version == SCHEMA_VERSION
    assert record.invocation["command"] == "landscape" and record.extra["axes"]["L0"]["count"] == 3
    assert main(["rerun", str(tmp_path / "ls"), "--out", str(tmp_path / "ls2"), "--quiet"]) == 0
    assert (tmp_path / "ls2" / "landscape.npy").read_bytes() == (tmp_path / "ls" / "landscape.npy").read_bytes()
    xr = pytest.importorskip("xarray")
    ds = xr.open_dataset(tmp_path / "ls" / "landscape.nc", engine="scipy")
    np.testing.assert_array_equal(ds.cost.values, np.load(tmp_path / "ls" / "landscape.npy"))
    np.testing.assert_array_equal(ds.L0.values, np.linspace(-50, 350, 3))
    assert (ds.L0.attrs["units"], ds.b.attrs["units"], ds.cost.dims) == ("cells", "cells/mm", ("L0", "b"))


def test_rerun_validate_gives_the_same_rows(lab_dir: Path, tmp_path: Path) -> None:
    args = ["validate", str(lab_dir), "--speeds", "0.78", "--nx", "600", "--particles", "2", "--iters", "1",
            "--seeds", "0", "--objectives", "band", "--fit", "L0,b", "--device", "cpu", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "v")]) == 0
    record = load_record(tmp_path / "v")
    assert isinstance(record, ValidateRecord) and record.schema_version == SCHEMA_VERSION
    assert main(["rerun", str(tmp_path / "v"), "--out", str(tmp_path / "v2"), "--quiet"]) == 0
    assert (tmp_path / "v2" / "validate.csv").read_bytes() == (tmp_path / "v" / "validate.csv").read_bytes()
