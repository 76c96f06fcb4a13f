"""``simulate --fields DIR.zarr``: the stored fields are the simulation's, readable by xarray, and safe."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from wbwarp import ModelParams, Simulation, surfaces
from wbwarp.cli import simulate as cli_simulate
from wbwarp.cli.main import main
from wbwarp.fields import MARK, TARGET_CHUNK_BYTES, VERSION, chunk_plan, is_wbwarp_store

xr = pytest.importorskip("xarray")
pytest.importorskip("zarr")

@pytest.fixture
def run_argv(device: str) -> list[str]:
    """A small simulate command on the test device (the run :func:`_reference` repeats)."""
    return ["simulate", "--nx", "300", "--ny", "20", "--steps", "25", "--save-every", "10", "--L0", "30", "--b", "4",
            "--seed", "3", "--device", device, "--quiet"]


def _reference(steps: list[int], device: str) -> dict[int, np.ndarray]:
    """Heights (ny, nx) of the same run, stepped alone to each of ``steps``."""
    sim = Simulation(surfaces.random(300, 20, seed=3), ModelParams.broadcast(1, L0=30.0, b=4.0), device=device)
    out = {}
    for s in steps:
        sim.run(s - sim.step)
        out[s] = sim.heights()[0]
    return out


def test_fields_are_the_simulated_heights(run_argv: list[str], device: str, tmp_path: Path) -> None:
    store = tmp_path / "run.zarr"
    assert main([*run_argv, "--fields", str(store), "--fields-every", "4", "--start-lap", "5",
                 "--out", str(tmp_path / "out")]) == 0
    ds = xr.open_zarr(store)
    assert ds.height.dims == ("lap", "y", "x")
    steps = [0, 4, 8, 12, 16, 20, 24, 25]
    np.testing.assert_array_equal(ds.lap.values, [5 + s for s in steps])
    np.testing.assert_array_equal(ds.x.values, np.arange(300.0))
    np.testing.assert_array_equal(ds.y.values, np.arange(20.0))
    assert ds.x.attrs["units"] == ds.height.attrs["units"] == "mm"
    reference = _reference(steps, device)
    for s in steps:
        np.testing.assert_array_equal(ds.height.sel(lap=5 + s).values, reference[s])  # bit for bit
    np.testing.assert_array_equal(ds.height.isel(lap=-1).values, np.load(tmp_path / "out" / "final.npy"))
    assert ds.attrs["complete"] == 1 and ds.attrs["frames"] == 8 and ds.attrs[MARK] == VERSION
    assert {k: ds.attrs[f"params_{k}"] for k in ("L0", "b", "D", "Q", "c")} == {"L0": 30.0, "b": 4.0, "D": 1.2, "Q": 0.2,
                                                                                "c": 0.0}
    assert (ds.attrs["grid_nx"], ds.attrs["grid_ny"], ds.attrs["grid_dx_mm"]) == (300, 20, 1.0)
    assert ds.attrs["fields_every"] == 4 and ds.attrs["Conventions"].startswith("CF-")
    assert ds.height.encoding["chunks"] == (8, 20, 300)  # 48 kB frames: all 8 laps in one chunk (< 1 MiB)
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["fields"]["frames"] == 8 and record["fields"]["complete"] is True


def test_the_store_is_compressed(run_argv: list[str], tmp_path: Path) -> None:
    store = tmp_path / "flat.zarr"
    assert main([*run_argv, "--surface", "sine", "--fields", str(store), "--out", str(tmp_path / "out")]) == 0
    raw = 20 * 300 * 8 * len(xr.open_zarr(store).lap)
    stored = sum(p.stat().st_size for p in (store / "height").rglob("*") if p.is_file())
    assert stored < raw / 2


def test_chunks_are_at_least_a_megabyte_and_a_shard_per_frame_at_16384_squared() -> None:
    """The plan, computed (not written): 16384^2 float32, 31 frames (the issue's run)."""
    frames, n = 31, 16384
    plan = chunk_plan(frames, n, n, 4)
    assert plan.shards == (1, n, n)  # one file per frame
    assert plan.chunks == (1, 512, 512) and 512 * 512 * 4 >= TARGET_CHUNK_BYTES
    chunks, files = plan.counts(frames, n, n)
    megabytes = frames * n * n * 4 / 1e6
    assert chunks <= megabytes and files == frames  # was 126 976 chunk files of 0.25 MiB
    # float64: 512^2 cells are 2 MiB; a thin lab track: whole frames, many laps to a chunk
    assert chunk_plan(10, 1000, 3000, 8).chunks == (1, 512, 512)
    assert chunk_plan(10, 1000, 3000, 8).shards == (1, 1024, 3072)
    small = chunk_plan(100, 1, 4450, 8)
    assert small.shards is None and small.chunks == (30, 1, 4450) and 30 * 4450 * 8 >= TARGET_CHUNK_BYTES
    assert chunk_plan(3, 64, 64, 8).chunks == (3, 64, 64)
    for frames, ny, nx, item in [(7, 3000, 777, 4), (5, 1, 10**6, 8), (2, 700, 700, 8)]:
        plan = chunk_plan(frames, ny, nx, item)
        assert np.prod(plan.chunks) * item >= min(TARGET_CHUNK_BYTES, frames * ny * nx * item)
        if plan.shards is not None:
            assert all(s % c == 0 and s >= d for s, c, d in zip(plan.shards, plan.chunks, (1, ny, nx)))


class _InterruptAtLap:
    """A progress bar that raises Ctrl-C once 12 laps are done."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.laps = 0

    def update(self, n: int) -> None:
        self.laps += n
        if self.laps >= 12:
            raise KeyboardInterrupt

    def close(self) -> None:
        pass


def test_an_interrupted_run_keeps_its_frames_marked_incomplete(run_argv: list[str], device: str, tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    store = tmp_path / "cut.zarr"
    monkeypatch.setattr(cli_simulate, "bar", _InterruptAtLap)
    assert main([*run_argv, "--fields", str(store), "--fields-every", "5", "--out", str(tmp_path / "out")]) == 130
    ds = xr.open_zarr(store)
    assert ds.attrs["complete"] == 0 and ds.attrs["frames"] == 3
    np.testing.assert_array_equal(ds.lap.values, [0, 5, 10])
    reference = _reference([10], device)
    np.testing.assert_array_equal(ds.height.sel(lap=10).values, reference[10])
    assert not list(tmp_path.glob(".cut.zarr.tmp-*"))


@pytest.mark.parametrize("case", ["not-zarr", "foreign", "ours-no-overwrite", "file"])
def test_refuses_to_replace_what_it_did_not_write(run_argv: list[str], case: str, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    store = tmp_path / ("data.nc" if case == "not-zarr" else "data.zarr")
    extra: list[str] = []
    if case == "foreign":
        store.mkdir()
        (store / "mine.txt").write_text("keep me")
        extra = ["--overwrite"]
    elif case == "ours-no-overwrite":
        assert main([*run_argv, "--fields", str(store), "--out", str(tmp_path / "first")]) == 0
        capsys.readouterr()
    elif case == "file":
        store.write_text("keep me")
    before = sorted((p.relative_to(tmp_path), p.stat().st_mtime_ns) for p in tmp_path.rglob("*"))
    assert main([*run_argv, "--fields", str(store), "--out", str(tmp_path / "out"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"wbwarp: error: --fields {store}") and err.count("\n") == 1
    assert sorted((p.relative_to(tmp_path), p.stat().st_mtime_ns) for p in tmp_path.rglob("*")) == before


def test_overwrite_replaces_a_wbwarp_store(run_argv: list[str], tmp_path: Path) -> None:
    store = tmp_path / "again.zarr"
    assert main([*run_argv, "--fields", str(store), "--out", str(tmp_path / "a")]) == 0
    assert main([*run_argv, "--fields", str(store), "--fields-every", "25", "--out", str(tmp_path / "b"), "--overwrite"]) == 0
    assert is_wbwarp_store(store) and xr.open_zarr(store).sizes["lap"] == 2


def test_fields_every_needs_fields(run_argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main([*run_argv, "--fields-every", "5", "--out", str(tmp_path / "o")]) == 2
    assert "--fields-every: needs --fields" in capsys.readouterr().err


@pytest.mark.parametrize(("fields", "rrd", "says"), [
    ("o", None, "--fields {t}/o: is the --out folder or overlaps it; name a store beside it"),
    ("o/s.zarr", None, "--fields {t}/o/s.zarr: is the --out folder or overlaps it; name a store beside it"),
    (".", None, "--fields {t}: is the --out folder or overlaps it; name a store beside it"),
    ("s.zarr", "s.zarr/r.rrd", "--rrd {t}/s.zarr/r.rrd: lies inside the --fields store {t}/s.zarr; name a file beside it"),
])
def test_the_store_is_refused_where_it_overlaps_the_outputs(run_argv: list[str], tmp_path: Path, fields: str,
                                                          rrd: str | None, says: str,
                                                          capsys: pytest.CaptureFixture) -> None:
    extra = [] if rrd is None else ["--rrd", str(tmp_path / rrd)]
    assert main([*run_argv, "--fields", str(tmp_path / fields), "--out", str(tmp_path / "o"), *extra]) == 2
    assert capsys.readouterr().err == f"wbwarp: error: {says.format(t=tmp_path)}\n"
    assert list(tmp_path.iterdir()) == []


def test_the_driver_refuses_a_store_inside_its_folder(tmp_path: Path) -> None:
    from wbwarp.errors import FieldError
    from wbwarp.studies.simulate import SimulateSetup, run_simulation

    setup = SimulateSetup(np.zeros((4, 64)), ModelParams.broadcast(1, L0=20.0, b=2.0), steps=2,
                          fields=tmp_path / "s.zarr", device="cpu")
    with pytest.raises(FieldError, match="is the out folder or overlaps it") as err:
        run_simulation(setup, tmp_path)
    assert err.value.field == "fields" and list(tmp_path.iterdir()) == []


# --- report and recording from the store ------------------------------------------------------


@pytest.mark.slow
def test_report_draws_and_records_a_window_at_full_resolution(run_argv: list[str], device: str, tmp_path: Path,
                                                              capsys: pytest.CaptureFixture) -> None:
    from test_recorder import logged_field

    store, out, rrd = tmp_path / "big.zarr", tmp_path / "out", tmp_path / "window.rrd"
    assert main([*run_argv, "--fields", str(store), "--fields-every", "5", "--out", str(out)]) == 0
    assert main(["report", str(out), "--window", "x=100.5:220,y=4:12", "--rrd", str(rrd)]) == 0
    assert "fields.png" in capsys.readouterr().out and (out / "report" / "fields.png").is_file()
    frames = logged_field(rrd, "surface/height")
    assert sorted(frames) == [0, 5, 10, 15, 20, 25]
    reference = _reference([0, 5, 10, 15, 20, 25], device)
    for step, image in frames.items():  # x 101..219, y 4..11 mm: every cell, not block-averaged
        np.testing.assert_array_equal(image, reference[step][4:12, 101:220].astype(np.float32))
    assert main(["report", str(out), "--rrd", str(rrd)]) == 2
    assert "exists" in capsys.readouterr().err


@pytest.mark.parametrize(("fields", "rrd", "says"), [
    (False, "r.rrd", "--rrd: needs a fields store (run simulate with --fields, or give --fields DIR.zarr)"),
    (True, "r.txt", "--rrd {t}/r.txt: the file name must end in .rrd"),
    (True, "none/r.rrd", "--rrd {t}/none/r.rrd: the folder {t}/none does not exist"),
    (True, "keep.rrd", "--rrd {t}/keep.rrd: exists (wbwarp report does not replace it)"),
])
def test_a_report_recording_is_refused_before_the_report_is_drawn(run_argv: list[str], tmp_path: Path, fields: bool,
                                                                 rrd: str, says: str,
                                                                 capsys: pytest.CaptureFixture) -> None:
    store = ["--fields", str(tmp_path / "s.zarr")] if fields else []
    assert main([*run_argv, *store, "--out", str(tmp_path / "out")]) == 0
    (tmp_path / "keep.rrd").write_bytes(b"a user's file")
    capsys.readouterr()
    assert main(["report", str(tmp_path / "out"), "--rrd", str(tmp_path / rrd)]) == 2
    assert capsys.readouterr().err == f"wbwarp: error: {says.format(t=tmp_path)}\n"
    assert not (tmp_path / "out" / "report").exists() and (tmp_path / "keep.rrd").read_bytes() == b"a user's file"


def test_the_library_recording_never_replaces_a_file(run_argv: list[str], tmp_path: Path) -> None:
    """``write_recording`` from Python refuses an existing ``rrd`` and leaves it, and nothing beside it, as it was."""
    from wbwarp.errors import FieldError
    from wbwarp.report.fields_view import write_recording

    store = tmp_path / "s.zarr"
    assert main([*run_argv, "--fields", str(store), "--out", str(tmp_path / "out")]) == 0
    mine = tmp_path / "rec" / "mine.rrd"
    mine.parent.mkdir()
    mine.write_bytes(b"the user's")
    with pytest.raises(FieldError, match="exists"):
        write_recording(store, None, mine)
    assert mine.read_bytes() == b"the user's" and os.listdir(mine.parent) == ["mine.rrd"]


def test_report_refuses_a_bad_window(run_argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main([*run_argv, "--fields", str(tmp_path / "s.zarr"), "--out", str(tmp_path / "out")]) == 0
    capsys.readouterr()
    for window, message in [("x=5", "expected x=LO:HI"), ("z=1:2", "expected x=LO:HI"), ("x=a:2", "must be numbers"),
                            ("x=400:500", "holds no cell")]:
        assert main(["report", str(tmp_path / "out"), "--window", window]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1
    assert not (tmp_path / "out" / "report").exists()


def test_a_look_alike_temporary_folder_is_left_alone(run_argv: list[str], tmp_path: Path) -> None:
    """The store is built in a new, exclusively created hidden folder: a folder that merely has a
    temporary-looking name (here the one this process's id would give) is not deleted or used."""
    import os

    look_alike = tmp_path / f".run.zarr.tmp-{os.getpid()}"
    look_alike.mkdir()
    (look_alike / "notes.txt").write_text("mine")
    assert main([*run_argv, "--fields", str(tmp_path / "run.zarr"), "--out", str(tmp_path / "out")]) == 0
    assert (look_alike / "notes.txt").read_text() == "mine" and sorted(p.name for p in look_alike.iterdir()) == ["notes.txt"]
    assert xr.open_zarr(tmp_path / "run.zarr").attrs["complete"] == 1
    assert [p.name for p in tmp_path.glob(".run.zarr.tmp-*")] == [look_alike.name]


# --- conventions: netCDF, CF attributes -------------------------------------------------------


def test_the_store_round_trips_through_netcdf(run_argv: list[str], tmp_path: Path) -> None:
    """Flat attributes and units on every coordinate: ``ds.to_netcdf()`` (scipy's netCDF3 writer,
    no netCDF4 needed) writes it and reading it back gives the same heights, coordinates and attributes."""
    pytest.importorskip("scipy")
    store = tmp_path / "run.zarr"
    assert main([*run_argv, "--fields", str(store), "--out", str(tmp_path / "out")]) == 0
    ds = xr.open_zarr(store)
    assert all(isinstance(v, (str, int, float)) and not isinstance(v, bool) for v in ds.attrs.values())
    for name in ("lap", "y", "x"):
        assert ds[name].attrs["units"] and ds[name].attrs["long_name"]
    assert (ds.x.attrs["axis"], ds.y.attrs["axis"]) == ("X", "Y") and ds.attrs["Conventions"] == "CF-1.10"
    ds.to_netcdf(tmp_path / "run.nc", engine="scipy")
    back = xr.open_dataset(tmp_path / "run.nc", engine="scipy")
    np.testing.assert_array_equal(back.height.values, ds.height.values)
    np.testing.assert_array_equal(back.lap.values, ds.lap.values)
    assert back.attrs["params_L0"] == 30.0 and back.attrs["complete"] == 1 and back.x.attrs["units"] == "mm"


# --- leftovers of a killed run -------------------------------------------------------------------


def test_a_killed_runs_temporary_store_is_removed_by_the_next_run(run_argv: list[str], tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture) -> None:
    import shutil

    assert main([*run_argv, "--fields", str(tmp_path / "first.zarr"), "--out", str(tmp_path / "a")]) == 0
    orphan = tmp_path / ".run.zarr.tmp-1a2b3c4d"  # what a SIGKILL leaves: a wbwarp store under its temporary name
    shutil.copytree(tmp_path / "first.zarr", orphan)
    foreign = tmp_path / ".run.zarr.tmp-99999999"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main([*run_argv, "--fields", str(tmp_path / "run.zarr"), "--out", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err
    assert not orphan.exists() and f"removed {orphan}" in err
    assert (foreign / "notes.txt").read_text() == "mine" and f"left {foreign} in place" in err
    assert is_wbwarp_store(tmp_path / "run.zarr")


# --- continuing a run ---------------------------------------------------------------------------


CONTINUE = ["simulate", "--nx", "300", "--ny", "20", "--L0", "30", "--b", "4", "--seed", "3", "--device", "cpu",
            "--dtype", "float32", "--quiet"]


def test_fifty_and_fifty_laps_equal_a_hundred_bit_for_bit(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main([*CONTINUE, "--steps", "100", "--fields", str(tmp_path / "all.zarr"), "--fields-every", "50",
                 "--out", str(tmp_path / "all")]) == 0
    assert main([*CONTINUE, "--steps", "50", "--fields", str(tmp_path / "half.zarr"), "--fields-every", "25",
                 "--out", str(tmp_path / "half")]) == 0
    whole = np.load(tmp_path / "all" / "final.npy")
    for source in (str(tmp_path / "half.zarr"), f"{tmp_path / 'half.zarr'}@50", str(tmp_path / "half")):
        out = tmp_path / f"more-{len(list(tmp_path.glob('more-*')))}"
        assert main(["simulate", "--continue-from", source, "--L0", "30", "--b", "4", "--dtype", "float32", "--steps",
                     "50", "--device", "cpu", "--quiet", "--out", str(out)]) == 0
        np.testing.assert_array_equal(np.load(out / "final.npy"), whole)  # bit for bit
        record = json.loads((out / "run.json").read_text())
        assert record["start_lap"] == 50 and record["start_lap_source"] == "continue_from"
        assert record["initial"].startswith("continued from")
    ds = xr.open_zarr(tmp_path / "all.zarr")
    np.testing.assert_array_equal(ds.height.sel(lap=100).values, whole)
    # from an earlier stored lap: 25 more laps from lap 25 are lap 50 of the first run
    assert main(["simulate", "--continue-from", f"{tmp_path / 'half.zarr'}@25", "--L0", "30", "--b", "4", "--dtype",
                 "float32", "--steps", "25", "--device", "cpu", "--quiet", "--out", str(tmp_path / "from25")]) == 0
    np.testing.assert_array_equal(np.load(tmp_path / "from25" / "final.npy"), np.load(tmp_path / "half" / "final.npy"))
    capsys.readouterr()


@pytest.mark.parametrize(("extra", "said"), [
    (["--b", "5"], "used --b 4 (this command: 5)"),
    (["--b", "4"], "used --dtype float32 (this command: float64)"),
    (["--b", "4", "--dtype", "float32", "--nx", "200"], "--nx 200: the run continued has nx 300"),
    (["--b", "4", "--dtype", "float32", "--start-lap", "3"], "--start-lap 3: the surface continued from is lap 50"),
])
def test_continuing_with_another_model_is_refused(extra: list[str], said: str, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    assert main([*CONTINUE, "--steps", "50", "--fields", str(tmp_path / "half.zarr"), "--out", str(tmp_path / "h")]) == 0
    capsys.readouterr()
    assert main(["simulate", "--continue-from", str(tmp_path / "half.zarr"), "--L0", "30", *extra, "--steps", "5",
                 "--device", "cpu", "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert said in err and err.count("\n") == 1 and not (tmp_path / "o").exists()
    assert main(["simulate", "--continue-from", f"{tmp_path / 'half.zarr'}@7", "--out", str(tmp_path / "o")]) == 2
    assert "lap 7 is not stored" in capsys.readouterr().err


# --- the opt-in lossy codec ----------------------------------------------------------------------


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_the_lossy_store_keeps_its_stated_error_and_compresses_more(dtype: str, tmp_path: Path) -> None:
    argv = ["simulate", "--nx", "512", "--ny", "64", "--steps", "40", "--seed", "5", "--device", "cpu", "--dtype", dtype,
            "--quiet", "--fields-every", "10"]
    assert main([*argv, "--fields", str(tmp_path / "exact.zarr"), "--out", str(tmp_path / "a")]) == 0
    assert main([*argv, "--fields", str(tmp_path / "lossy.zarr"), "--fields-keepbits", "10",
                 "--out", str(tmp_path / "b")]) == 0
    exact, lossy = xr.open_zarr(tmp_path / "exact.zarr"), xr.open_zarr(tmp_path / "lossy.zarr")
    h, q = exact.height.values.astype(np.float64), lossy.height.values.astype(np.float64)
    bound = np.abs(h).max() * 2.0 ** -11
    error = np.abs(q - h).max()
    assert 0 < error <= bound
    assert lossy.attrs["fields_keepbits"] == 10 and lossy.attrs["max_abs_error_mm"] == pytest.approx(bound)
    record = json.loads((tmp_path / "b" / "run.json").read_text())
    assert record["fields"]["max_abs_error_mm"] == pytest.approx(bound) and record["fields"]["keepbits"] == 10
    size = {name: sum(p.stat().st_size for p in (tmp_path / name / "height").rglob("*") if p.is_file())
            for name in ("exact.zarr", "lossy.zarr")}
    assert size["lossy.zarr"] * 2 < size["exact.zarr"]
    assert exact.attrs["max_abs_error_mm"] == 0.0


def test_keepbits_needs_fields_and_a_range(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    base = ["simulate", "--nx", "64", "--ny", "2", "--steps", "2", "--device", "cpu", "--quiet", "--out", str(tmp_path / "o")]
    assert main([*base, "--fields-keepbits", "8"]) == 2
    assert "--fields-keepbits: needs --fields" in capsys.readouterr().err
    assert main([*base, "--fields", str(tmp_path / "f.zarr"), "--fields-keepbits", "30", "--dtype", "float32"]) == 2
    assert "--fields-keepbits 30: must lie in [1, 23] for --dtype float32" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "f.zarr").exists()


def test_a_continued_run_reruns_from_another_folder_to_the_same_bits(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                       capsys: pytest.CaptureFixture) -> None:
    """``--continue-from`` given relative to the working folder is recorded absolute: ``wbwarp rerun``
    from elsewhere continues the same surface."""
    monkeypatch.chdir(tmp_path)
    assert main([*CONTINUE, "--steps", "6", "--fields", "half.zarr", "--fields-every", "3", "--out", "half"]) == 0
    assert main(["simulate", "--continue-from", "half.zarr@3", "--L0", "30", "--b", "4", "--dtype", "float32",
                 "--steps", "4", "--device", "cpu", "--quiet", "--out", "more"]) == 0
    recorded = json.loads((tmp_path / "more" / "run.json").read_text())["invocation"]["options"]["continue_from"]
    assert recorded == f"{tmp_path / 'half.zarr'}@3"
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert main(["rerun", str(tmp_path / "more"), "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "final.npy").read_bytes() == (tmp_path / "more" / "final.npy").read_bytes()
    capsys.readouterr()
