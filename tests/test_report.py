"""``wbwarp report``: every figure renders from small real outputs, and the HTML page embeds them."""

from __future__ import annotations

import base64
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli.main import main
from wbwarp.errors import InputError
from wbwarp.report.build import build_report
from wbwarp.report.html_page import flatten
from wbwarp.report.run_figures import pick_laps
from wbwarp.report.sources import read_profiles

PNG = b"\x89PNG\r\n\x1a\n"


def png_size(path: Path) -> tuple[int, int]:
    """Width and height (pixels) of a PNG, checking its signature and header chunk."""
    data = path.read_bytes()
    assert data[:8] == PNG and data[12:16] == b"IHDR", f"{path.name} is not a PNG"
    return struct.unpack(">II", data[16:24])


def check_report(folder: Path, expected: list[str]) -> str:
    """The report's files are the expected sensible PNGs, embedded in report.html; returns the page."""
    report = folder / "report"
    assert sorted(p.name for p in report.iterdir()) == sorted([*expected, "report.html", "report.json"])
    page = (report / "report.html").read_text()
    embedded = dict(re.findall(r'<img alt="([^"]+)" src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page))
    assert sorted(embedded) == sorted(expected)
    for name in expected:
        width, height = png_size(report / name)
        assert 500 <= width <= 4000 and 300 <= height <= 4000, (name, width, height)
        assert (report / name).stat().st_size > 10_000
        assert base64.b64decode(embedded[name]) == (report / name).read_bytes()
    assert "<h2>Parameters</h2>" in page and "http" not in page.split("<body>", 1)[1]
    return page


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("outputs")
    small = ["--nx", "256", "--device", "cpu", "--quiet"]
    assert main(["simulate", *small, "--ny", "4", "--steps", "30", "--out", str(base / "simulate")]) == 0
    assert main(["fit", "--replicas", "1", *small, "--steps", "20", "--iters", "2", "--particles", "3", "--out", str(base / "fit")]) == 0
    assert main(["sweep", *small, "--ny", "1", "--steps", "30", "--vary", "L0=20:50:4", "--vary", "b=2:6:3",
                 "--out", str(base / "sweep")]) == 0
    return base


@pytest.fixture(scope="module")
def lab_outputs(lab_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("lab")
    d = lab_dir / "2.08ms"
    assert main(["simulate", "--initial", str(d / "lap05.txt"), "--save-every", "5", "--device", "cpu", "--quiet",
                 "--out", str(base / "simulate")]) == 0
    lab = ["--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--nx", "1000", "--device", "cpu",
           "--quiet"]
    assert main(["fit", "--replicas", "1", *lab, "--iters", "2", "--particles", "3", "--out", str(base / "fit")]) == 0
    assert main(["sweep", *lab, "--vary", "L0=100:900:3", "--out", str(base / "sweep")]) == 0
    return base


def test_simulate_report(outputs: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["report", str(outputs / "simulate"), "--device", "cpu"]) == 0
    assert str(outputs / "simulate" / "report") in capsys.readouterr().out
    page = check_report(outputs / "simulate", ["profiles.png", "spectra.png", "spacetime.png", "amplitude.png"])
    assert "built-in random" in page


def test_fit_report_synthetic(outputs: Path) -> None:
    report = build_report(outputs / "fit", device="cpu")
    check_report(outputs / "fit", ["cost_history.png", "positions.png"])
    assert report.kind == "fit" and any("not re-simulated" in n for n in report.notes)


def test_sweep_report(outputs: Path) -> None:
    report = build_report(outputs / "sweep", device="cpu")
    check_report(outputs / "sweep", ["amplitude.png", "wavelength.png"])
    assert report.kind == "sweep"


def test_lab_simulate_report_compares_with_the_measurements(lab_outputs: Path) -> None:
    report = build_report(lab_outputs / "simulate", device="cpu")
    check_report(lab_outputs / "simulate", ["profiles.png", "spectra.png", "spacetime.png", "amplitude.png"])
    captions = dict(report.figures)
    assert "lap 5, 10, 15, 20, 40, 50, 75, 80;" in captions["profiles.png"] and "measured (grey)" in captions["profiles.png"]
    assert "growth table (2.08ms)" in captions["amplitude.png"]


def test_lab_fit_report_resimulates_the_best(lab_outputs: Path) -> None:
    report = build_report(lab_outputs / "fit", device="cpu")
    check_report(lab_outputs / "fit", ["cost_history.png", "positions.png", "profiles.png", "spectra.png",
                                       "amplitude.png"])
    assert not report.notes


def test_lab_sweep_report_has_the_cost(lab_outputs: Path) -> None:
    report = build_report(lab_outputs / "sweep", device="cpu")
    check_report(lab_outputs / "sweep", ["cost.png", "amplitude.png", "wavelength.png"])
    assert report.notes[0].startswith("lowest cost: member")


def test_report_replaces_an_earlier_one_but_not_a_file_put_into_it(outputs: Path) -> None:
    report = outputs / "sweep" / "report"
    build_report(outputs / "sweep", device="cpu")
    build_report(outputs / "sweep", device="cpu")  # the earlier report (wbwarp's only) is replaced
    mine = report / "mine.png"
    mine.write_bytes(PNG)
    with pytest.raises(InputError, match="not mine.png"):
        build_report(outputs / "sweep", device="cpu")
    assert mine.read_bytes() == PNG and (report / "report.html").is_file()
    mine.unlink()


def test_not_an_output_folder(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["report", str(tmp_path)]) == 2
    assert "none of run.json, fit.json, sweep.json" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "absent")]) == 2
    assert not (tmp_path / "report").exists()


def test_helpers(outputs: Path) -> None:
    x, steps, heights = read_profiles(outputs / "simulate" / "profiles.csv")
    assert steps == [0, 3, 6, 9, 12, 15, 18, 21, 24, 27, 30] and heights.shape == (11, 256)
    np.testing.assert_array_equal(x, np.arange(256))
    assert pick_laps(list(range(5, 81, 5)), {10, 20, 40, 80, 99}) == [5, 10, 20, 35, 40, 55, 75, 80]
    assert pick_laps(list(range(10)), set(), n=3) == [0, 4, 9]
    assert pick_laps([1, 2, 3], set()) == [1, 2, 3]
    assert flatten({"a": {"b": 1.0, "c": [{"d": "x"}]}, "e": list(range(20))}) == [
        ("a.b", "1"), ("a.c.0.d", "x"), ("e", "20 values, 0 to 19")]
