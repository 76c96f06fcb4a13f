"""``wbwarp bench``: options, output file, nothing written into the current folder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from wbwarp.cli.main import main

ONE = ["bench", "--device", "cpu", "--ladder", "cpu", "--dtypes", "float32", "--schemes", "paper",
       "--landings", "nearest", "--seconds", "0.01", "--fits", ""]


@pytest.mark.slow
@pytest.mark.parametrize("flag", ["--out", "--json"])
def test_bench_writes_its_json_where_told_and_nothing_in_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                             capsys: pytest.CaptureFixture, flag: str) -> None:
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    out = tmp_path / "b" / "bench.json"
    assert main([*ONE, flag, str(out)]) == 0
    said = capsys.readouterr().out
    assert "4 step configurations of 0.01 s each, then 0 fit(s)" in said and f"wrote {out}" in said
    report = json.loads(out.read_text())
    assert len(report["steps"]) == 4 and report["fits"] == []
    assert report["copy_bandwidth_Bps"] > 0
    runs = report["fit_workload"]["runs"]
    assert {(r["dtype"], r["kernel"]) for r in runs} == {(d, k) for d in ("float32", "float64") for k in ("global", "track")}
    assert all(r["site_updates_per_s"] > 0 and r["runs"] >= 3 for r in runs)
    assert all(r["same_bits_as_global"] is (True if r["kernel"] == "track" else None) for r in runs)
    assert {r["kernel"] for r in report["steps"] if r["shape"][1] == 1} == {"track"}
    fit64 = report["issue21"]["fit_workload_float64"]
    assert fit64["value"] == max(r["site_updates_per_s"] for r in runs if r["dtype"] == "float64"
                                 and r["kernel"] == "track" and r["shape"] == fit64["shape"])
    assert "fit workload (>= 1000, 1, 4450) float64" in said
    assert sorted(p.name for p in work.iterdir()) in ([], ["report.log"])  # report.log: pyswarms (issue 9, case 15)


def test_bench_refuses_bad_fits_and_a_folder_as_output_before_any_work(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture) -> None:
    assert main([*ONE[:-2], "--fits", "10by3", "--out", str(tmp_path / "x.json")]) == 2
    assert "--fits 10by3: expected PARTICLESxITERS" in capsys.readouterr().err
    assert main([*ONE, "--out", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_bench_help_describes_every_option(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    said = " ".join(capsys.readouterr().out.split())
    for text in ("height precisions to time", "step orders to time", "landings of non-integer jumps to time",
                 "about a minute", "--json is the old name"):
        assert text in said
