"""``wbwarp simulate`` end to end: outputs, the thesis reproduction, and bad input."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli.main import main


def read_profiles(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_default_run_forms_ripples(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    monkeypatch.chdir(tmp_path)
    assert main([]) == 0
    said = capsys.readouterr().out
    (out,) = list((tmp_path / "wbwarp-out").iterdir())
    assert str(out.relative_to(tmp_path)) in said
    run = json.loads((out / "run.json").read_text())
    initial, final = np.load(out / "initial.npy"), np.load(out / "final.npy")
    assert initial.shape == final.shape == (64, 512)
    assert final.std() > 5 * initial.std()
    assert 20 < run["final_profile"]["dominant_wavelength_mm"] < 200
    assert run["steps_done"] == 300 and run["device"]["device"] == "cpu"
    assert run["total_height_after_mm"] == pytest.approx(run["total_height_before_mm"], abs=1e-8)
    for key in ("params", "options", "versions", "wall_s", "site_updates_per_s", "grid", "seed"):
        assert key in run
    header, table = read_profiles(out / "profiles.csv")
    assert header == ["x_mm"] + [f"step_{s}" for s in range(0, 301, 30)]
    np.testing.assert_array_equal(table[:, 0], np.arange(512))
    np.testing.assert_array_equal(table[:, 1], initial[32])
    np.testing.assert_array_equal(table[:, -1], final[32])


def test_save_every_always_keeps_last(tmp_path: Path) -> None:
    out = tmp_path / "o"
    assert main(["simulate", "--nx", "40", "--ny", "3", "--steps", "7", "--save-every", "3", "--out", str(out), "--quiet"]) == 0
    header, _ = read_profiles(out / "profiles.csv")
    assert header == ["x_mm", "step_0", "step_3", "step_6", "step_7"]


def test_same_seed_same_bits(tmp_path: Path) -> None:
    finals = []
    for name in ("a", "b"):
        argv = ["simulate", "--nx", "64", "--ny", "8", "--steps", "20", "--seed", "4", "--dtype", "float32", "--out", str(tmp_path / name)]
        assert main(argv) == 0
        finals.append(np.load(tmp_path / name / "final.npy"))
    np.testing.assert_array_equal(*finals)


def test_thesis_command_reproduces_published_lap80(lab_dir: Path, seed_ref_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "thesis"
    argv = [
        "simulate", "--initial", str(lab_dir / "2.08ms" / "lap05.txt"), "--nx", "4450", "--ny", "40", "--steps", "75",
        "--scheme", "cellbedform", "--dtype", "float64", "--L0", "4808.85", "--b", "50.94", "--D", "1.2", "--Q", "0.2",
        "--device", "cpu", "--out", str(out), "--quiet",
    ]
    assert main(argv) == 0
    header, table = read_profiles(out / "profiles.csv")
    z = table[:, header.index("step_75")]
    assert np.max(np.abs((z - z.mean()) - np.loadtxt(seed_ref_dir / "lap80.txt"))) < 1e-4
    assert json.loads((out / "run.json").read_text())["cut_row"] == 20


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def good_profile(tmp_path: Path) -> Path:
    x = np.linspace(0.0005, 0.2, 300)
    body = "".join(f"{a}\t{np.sin(a * 300):.6f}\n" for a in x)
    return write(tmp_path, "good.txt", "x\tz\n" + body)


BAD_CASES = {
    "missing file": (lambda t: ["--initial", str(t / "nope.txt")], "nope.txt"),
    "empty file": (lambda t: ["--initial", str(write(t, "empty.txt", ""))], "empty"),
    "non-numeric": (lambda t: ["--initial", str(write(t, "nn.txt", "x\tz\n0.001\t1\n0.002\tabc\n0.003\t2\n"))], "nn.txt:3"),
    "nan": (lambda t: ["--initial", str(write(t, "nan.txt", "x\tz\n0.001\t1\n0.002\tnan\n0.003\t2\n"))], "nan.txt:3"),
    "one point": (lambda t: ["--initial", str(write(t, "one.txt", "x\tz\n0.001\t1\n"))], "one.txt"),
    "x not increasing": (lambda t: ["--initial", str(write(t, "dec.txt", "x\tz\n0.002\t1\n0.001\t1\n0.003\t2\n"))], "dec.txt:3"),
    "profile too short": (lambda t: ["--initial", str(good_profile(t)), "--nx", "4450"], "--nx"),
    "D too large": (lambda t: ["--D", "1.5"], "--D"),
    "D negative": (lambda t: ["--D", "-0.1"], "--D"),
    "Q negative": (lambda t: ["--Q", "-0.2"], "--Q"),
    "steps negative": (lambda t: ["--steps", "-1"], "--steps"),
    "nx zero": (lambda t: ["--nx", "0"], "--nx"),
    "ny zero": (lambda t: ["--ny", "0"], "--ny"),
    "unknown device": (lambda t: ["--device", "tpu"], "--device"),
    "cuda absent": (lambda t: ["--device", "cuda"], "--device cuda"),
    "cut row outside": (lambda t: ["--ny", "4", "--cut-row", "4"], "--cut-row"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_input_is_one_line_error(case: str, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    make_args, expected = BAD_CASES[case]
    if case == "cuda absent":
        from wbwarp.device import cuda_count

        if cuda_count() > 0:
            pytest.skip("this machine has CUDA")
    out = tmp_path / "out"
    code = main(["simulate", "--nx", "32", "--ny", "2", "--steps", "2", *make_args(tmp_path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("wbwarp: error: ") and expected in err
    assert "\n" not in err and "Traceback" not in err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.tmp")]


@pytest.mark.slow
def test_console_script_prints_no_traceback(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "wbwarp.cli.main", "simulate", "--D", "2", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert "--D 2" in proc.stderr and "Traceback" not in proc.stderr


def test_existing_output_folder_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "busy"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["simulate", "--nx", "16", "--ny", "1", "--steps", "1", "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine"
