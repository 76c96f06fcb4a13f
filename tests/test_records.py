"""Typed run records (JSON round trip, old records, unknown keys, validation on reading, the committed
JSON Schemas) and ``wbwarp rerun`` (same bits)."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli.main import main
from wbwarp.errors import InputError
from wbwarp.records import (
    RECORD_FILES,
    RECORD_KINDS,
    SCHEMA_VERSION,
    FitRecord,
    LandscapeRecord,
    SimulateRecord,
    SpeedsRecord,
    SweepRecord,
    ValidateRecord,
    json_schema,
    load_record,
)

SMALL = ["--nx", "64", "--ny", "4", "--steps", "12", "--L0", "9", "--b", "2", "--quiet"]
ROOT = Path(__file__).resolve().parents[1]
OLD_SIMULATE = Path(__file__).parent / "data" / "records_v1_simulate"
"""run.json and final.npy of `wbwarp simulate --nx 64 --ny 2 --steps 3` (CPU), written before the records
were msgspec Structs."""


@pytest.mark.parametrize("cls", list(RECORD_FILES.values()), ids=lambda c: c.COMMAND)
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


def test_rerun_simulate_gives_the_same_bits(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture) -> None:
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
    capsys.readouterr()
    assert main(["rerun", str(tmp_path / "first"), "--quiet", "--out", str(again)]) == 2
    assert "(pass --overwrite to replace a folder wbwarp wrote)" in capsys.readouterr().err  # an option rerun has
    assert main(["rerun", str(tmp_path / "first"), "--quiet", "--out", str(again), "--overwrite"]) == 0
    assert (again / "final.npy").read_bytes() == (tmp_path / "first" / "final.npy").read_bytes()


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
    assert record.invocation["command"] == "landscape" and record.axes["L0"]["count"] == 3
    assert set(record.extra) == {"written_by", "contents"}  # the writer's keys are the class's fields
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
    assert set(record.extra) == {"written_by", "contents"}  # the writer's keys are the class's fields
    assert main(["rerun", str(tmp_path / "v"), "--out", str(tmp_path / "v2"), "--quiet"]) == 0
    assert (tmp_path / "v2" / "validate.csv").read_bytes() == (tmp_path / "v" / "validate.csv").read_bytes()


def test_a_record_reads_back_to_the_same_content(tmp_path: Path) -> None:
    """What today's writer puts in run.json, and the committed record of an older wbwarp, read back to the
    same keys and values (the folder's marker and contents list kept as extra keys)."""
    assert main(["simulate", *SMALL, "--out", str(tmp_path / "a")]) == 0
    for folder in (tmp_path / "a", OLD_SIMULATE):
        written = json.loads((folder / "run.json").read_text())
        record = load_record(folder)
        assert record.to_dict() == written
        assert set(record.extra) == {"written_by", "contents"}


def test_an_old_record_reruns_to_the_same_bits(tmp_path: Path) -> None:
    folder = tmp_path / "old"
    shutil.copytree(OLD_SIMULATE, folder)
    assert main(["rerun", str(folder), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert (tmp_path / "again" / "final.npy").read_bytes() == (OLD_SIMULATE / "final.npy").read_bytes()
    assert load_record(tmp_path / "again").invocation["options"]["nx"] == 64


def test_the_committed_schemas_are_those_of_the_records() -> None:
    """schemas/*.schema.json cannot drift: regenerate them with wbwarp.records.write_json_schemas("schemas")."""
    committed = {p.name for p in (ROOT / "schemas").iterdir()}
    assert committed == {f"{kind}.schema.json" for kind in RECORD_KINDS}
    for kind in RECORD_KINDS:
        assert json.loads((ROOT / "schemas" / f"{kind}.schema.json").read_text()) == json_schema(kind), kind


def test_a_schema_states_the_kind_types_and_ranges() -> None:
    schema = json_schema("simulate")
    defs = schema["$defs"]
    record = defs[schema["$ref"].rpartition("/")[2]]["properties"]
    assert record["command"]["enum"] == ["simulate"] and "extra" not in record
    assert defs["SimulateInvocation"]["properties"]["command"]["enum"] == ["simulate"]
    assert defs["Grid"]["properties"]["nx"]["minimum"] == 1 and defs["Grid"]["properties"]["dx_mm"]["exclusiveMinimum"] == 0
    assert defs["ModelOptions"]["properties"]["dtype"]["enum"] == ["float32", "float64"]
    assert record["steps_done"] == {"type": "integer", "minimum": 0, "default": 0}
    with pytest.raises(InputError, match="record kind 'view': choose from simulate, fit, sweep"):
        json_schema("view")


def _edit_run_json(tmp_path: Path, edit: Callable[[dict], object]) -> Path:
    folder = tmp_path / "edited"
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(OLD_SIMULATE, folder)
    record = json.loads((folder / "run.json").read_text())
    edit(record)
    (folder / "run.json").write_text(json.dumps(record))
    return folder


@pytest.mark.parametrize("edit, problem", [
    (lambda r: r.__setitem__("invocation", "hello"), "invocation: Expected object | null, got str"),
    (lambda r: r["invocation"].__setitem__("options", [1, 2]), "invocation.options: Expected object, got array"),
    (lambda r: r["invocation"].__setitem__("command", "view"), "invocation.command: Invalid enum value 'view'"),
    (lambda r: r["invocation"].pop("path_options"), "invocation: Object missing required field path_options"),
    (lambda r: r.__setitem__("command", "fit"), "command: Invalid enum value 'fit'"),
    (lambda r: r["grid"].__setitem__("nx", -64), "grid.nx: Expected int >= 1"),
    (lambda r: r["grid"].__setitem__("nx", "abc"), "grid.nx: Expected int, got str"),
    (lambda r: r["grid"].__setitem__("dx_mm", 0), "grid.dx_mm: Expected float > 0.0"),
    (lambda r: r.__setitem__("steps_done", -3), "steps_done: Expected int >= 0"),
    (lambda r: r.__setitem__("seed", 1.5), "seed: Expected int, got float"),
    (lambda r: r["params"].__setitem__("L0", "x"), "params.L0: Expected float, got str"),
    (lambda r: r["options"].__setitem__("scheme", "upwind"), "options.scheme: Invalid enum value 'upwind'"),
    (lambda r: r["saved_steps"].__setitem__(1, True), "saved_steps[1]: Expected int, got bool"),
    (lambda r: r.__setitem__("schema_version", "1"), "schema_version: Expected int, got str"),
], ids=["invocation-hello", "options-list", "command-view", "no-path-options", "kind-fit", "nx-negative", "nx-abc",
        "dx-zero", "steps-negative", "seed-float", "params-L0", "scheme", "saved-bool", "version-text"])
def test_a_tampered_record_is_one_line_naming_the_field(tmp_path: Path, edit: Callable[[dict], object],
                                                       problem: str) -> None:
    folder = _edit_run_json(tmp_path, edit)
    with pytest.raises(InputError) as caught:
        load_record(folder)
    assert str(caught.value) == f"{folder / 'run.json'}: {problem} (the record was edited?)"


@pytest.mark.parametrize("edit, needle", [
    (lambda r: r["invocation"]["options"].__setitem__("nx", "abc"), "option nx is 'abc', which --nx cannot be"),
    (lambda r: r["invocation"]["options"].__setitem__("func", "x"), "sets 'func', which wbwarp simulate fixes"),
    (lambda r: r["invocation"].__setitem__("options", [1, 2]), "invocation.options: Expected object, got array"),
    (lambda r: r.__setitem__("command", "x" * 5000 + "\x1b[2J"), 'command: "Invalid enum value \'xxx'),
], ids=["nx-abc", "func", "options-list", "long-kind"])
def test_rerun_of_a_tampered_record_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                 edit: Callable[[dict], object], needle: str) -> None:
    folder = _edit_run_json(tmp_path, edit)
    assert main(["rerun", str(folder), "--out", str(tmp_path / "again"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "(the record was edited?)" in err and len(err) < 400, err
    assert "\x1b" not in err and not (tmp_path / "again").exists()


def test_a_record_that_is_not_an_object_or_not_text_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "run.json").write_text("[1, 2]")
    with pytest.raises(InputError, match=r"run\.json: Expected object, got array \(the record was edited\?\)$"):
        load_record(tmp_path)
    (tmp_path / "run.json").write_bytes(b'{"command": "\xff"}')
    with pytest.raises(InputError, match=r"run\.json: not valid JSON \(not UTF-8 text\)$"):
        load_record(tmp_path)
