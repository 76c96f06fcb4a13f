"""``simulate --fields DIR.zarr``: the stored fields are the simulation's, readable by xarray, and safe."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wbwarp import ModelParams, Simulation, surfaces
from wbwarp.cli import simulate as cli_simulate
from wbwarp.cli.main import main
from wbwarp.fields import MARK, TILE, is_wbwarp_store, lap_chunk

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
    assert ds.attrs["complete"] is True and ds.attrs["frames"] == 8 and ds.attrs[MARK] == 1
    assert ds.attrs["params"] == {"L0": 30.0, "b": 4.0, "D": 1.2, "Q": 0.2, "c": 0.0}
    assert ds.attrs["grid"] == {"nx": 300, "ny": 20, "dx_mm": 1.0} and ds.attrs["fields_every"] == 4
    assert ds.height.encoding["chunks"] == (8, 20, min(TILE, 300))
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["fields"]["frames"] == 8 and record["fields"]["complete"] is True


def test_the_store_is_compressed(run_argv: list[str], tmp_path: Path) -> None:
    store = tmp_path / "flat.zarr"
    assert main([*run_argv, "--surface", "sine", "--fields", str(store), "--out", str(tmp_path / "out")]) == 0
    raw = 20 * 300 * 8 * len(xr.open_zarr(store).lap)
    stored = sum(p.stat().st_size for p in (store / "height").rglob("*") if p.is_file())
    assert stored < raw / 2


def test_lap_chunk_fits_the_block_memory() -> None:
    assert lap_chunk(100, 64, 64, 8) == 16
    assert lap_chunk(3, 64, 64, 8) == 3
    assert lap_chunk(100, 16384, 16384, 4) == 1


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
    assert ds.attrs["complete"] is False and ds.attrs["frames"] == 3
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
    assert xr.open_zarr(tmp_path / "run.zarr").attrs["complete"] is True
    assert [p.name for p in tmp_path.glob(".run.zarr.tmp-*")] == [look_alike.name]
