"""Defaults a new user meets: measured laps saved, the recording named in the done-line."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from wbwarp.cli.main import main


def test_default_save_every_also_saves_the_measured_laps(lab_dir: Path, tmp_path: Path) -> None:
    initial = lab_dir / "2.08ms" / "laps" / "lap05.txt"  # lap10, lap20, lap40, lap80 lie beside it
    assert main(["simulate", "--initial", str(initial), "--quiet", "--out", str(tmp_path / "o")]) == 0
    with (tmp_path / "o" / "profiles.csv").open() as f:
        header = next(csv.reader(f))
    steps = [int(c.removeprefix("step_")) for c in header[1:]]
    assert steps == sorted({*range(0, 76, 7), 75, 5, 15, 35})  # every 75 // 10 laps, laps 10, 20, 40 and 80
    assert json.loads((tmp_path / "o" / "run.json").read_text())["saved_steps"] == steps


def test_an_explicit_save_every_saves_only_what_it_says(lab_dir: Path, tmp_path: Path) -> None:
    initial = lab_dir / "2.08ms" / "laps" / "lap05.txt"
    argv = ["simulate", "--initial", str(initial), "--steps", "20", "--save-every", "10", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 0
    assert json.loads((tmp_path / "o" / "run.json").read_text())["saved_steps"] == [0, 10, 20]


@pytest.mark.slow
def test_done_line_names_the_recording(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    rrd = tmp_path / "r.rrd"
    assert main(["simulate", "--nx", "64", "--ny", "2", "--steps", "3", "--quiet", "--out", str(tmp_path / "o"),
                 "--rrd", str(rrd)]) == 0
    said = capsys.readouterr().out
    assert f"results in {tmp_path / 'o'}/, recording in {rrd}" in said and rrd.is_file()
