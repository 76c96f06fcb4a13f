"""Every case of issue 23 replayed as a subprocess, as a hostile user ran it (the Dask rows are issue 22's).

Each test names its row of the issue. A refusal must be one line (``wbwarp: error: ...``,
exit 2, no traceback) that names what is wrong, and must come before any work; a Ctrl-C
must keep what was finished (:func:`sigint.check_kept`).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import quota
import sigint

pytestmark = pytest.mark.slow

LAB = Path(os.environ.get("WBWARP_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")) \
    / "ibagon2023" / "density1740_mass1200"
D208 = LAB / "2.08ms"
CPU = ["--device", "cpu", "--quiet"]
TINY_SIM = ["simulate", "--steps", "3", "--nx", "16", "--ny", "2", *CPU]
LAB_PAIR = ["--initial", str(D208 / "lap05.txt"), "--target", f"{D208 / 'lap80.txt'}@80"]


@pytest.fixture(scope="module", autouse=True)
def _lab() -> None:
    if not LAB.is_dir():
        pytest.skip(f"lab data not found at {LAB}")


def wb(argv: list[str], cwd: Path, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wbwarp.cli.main", *argv], capture_output=True, text=True, check=False,
                          env=sigint.env(), cwd=cwd, timeout=timeout, **kw)


def refused(proc: subprocess.CompletedProcess, *needles: str) -> str:
    """The one-line error of a refusal (exit 2), which must name every needle."""
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("wbwarp: error: "), proc.stderr[-2000:]
    assert len(lines[0]) < 400, lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


# -- data loss ---------------------------------------------------------------------------


def test_fit_ctrl_c_at_100_percent_keeps_the_fit(tmp_path: Path) -> None:
    """Row: fit, one Ctrl-C just after the bar reaches 100 % (clamp and neighbours running)."""
    argv = ["fit", "--nx", "64", "--ny", "1", "--steps", "5", "--particles", "4", "--iters", "20", *CPU]
    trial = sigint.run(argv, tmp_path / "o", "fit.json", "record", 0.0, cwd=tmp_path)
    sigint.check_kept(trial, tmp_path / "o", "fit.json")
    fit = json.loads((tmp_path / "o" / "fit.json").read_text())
    assert fit["iterations_done"] == 20 and fit["best"] is not None


@pytest.mark.parametrize("event,delay_s", [("record", 0.0), ("work", 0.3)])
def test_speeds_ctrl_c_at_100_percent_or_double_keeps_the_fits(tmp_path: Path, event: str, delay_s: float) -> None:
    """Row: speeds, one Ctrl-C at 100 %, or a 20 ms double mid-run."""
    argv = ["speeds", str(LAB), "--speeds", "1.03,2.08", "--method", "pso", "--particles", "3", "--iters", "3",
            "--nx", "300", *CPU]
    trial = sigint.run(argv, tmp_path / "o", "speeds.json", event, delay_s, 0.02, cwd=tmp_path)
    sigint.check_kept(trial, tmp_path / "o", "speeds.json")


def test_fit_double_ctrl_c_mid_run_keeps_the_fit(tmp_path: Path) -> None:
    """Row: fit, two Ctrl-Cs 20-50 ms apart mid-run."""
    argv = ["fit", "--nx", "64", "--ny", "1", "--steps", "5", "--particles", "4", "--iters", "100000", *CPU]
    trial = sigint.run(argv, tmp_path / "o", "fit.json", "work", 1.0, 0.02, cwd=tmp_path)
    sigint.check_kept(trial, tmp_path / "o", "fit.json")
    fit = json.loads((tmp_path / "o" / "fit.json").read_text())
    assert trial.returncode in (130, -2) and fit["interrupted"] and fit["iterations_done"] >= 1


def test_landscape_double_ctrl_c_keeps_the_finished_chunks(tmp_path: Path) -> None:
    """Row: landscape --chunk 200, double Ctrl-C."""
    argv = ["landscape", *LAB_PAIR, "--x", "L0=0:4000:400", "--y", "b=0:100:5", "--chunk", "200", "--nx", "300", *CPU]
    trial = sigint.run(argv, tmp_path / "o", "landscape.json", "work", 1.5, 0.02, cwd=tmp_path)
    sigint.check_kept(trial, tmp_path / "o", "landscape.json")
    record = json.loads((tmp_path / "o" / "landscape.json").read_text())
    assert record["interrupted"] and record["evaluations"] % 200 == 0
    assert np.count_nonzero(np.isfinite(np.load(tmp_path / "o" / "landscape.npy"))) == record["evaluations"]


def test_simulate_fields_double_ctrl_c_leaves_nothing_hidden(tmp_path: Path) -> None:
    """Row: simulate --fields, double Ctrl-C (nothing kept, a hidden .NAME.zarr.tmp-* left)."""
    argv = ["simulate", "--nx", "64", "--ny", "64", "--steps", "100000", "--fields", str(tmp_path / "F.zarr"),
            "--fields-every", "50", *CPU]
    trial = sigint.run(argv, tmp_path / "o", "run.json", "work", 1.0, 0.02, cwd=tmp_path)
    sigint.check_kept(trial, tmp_path / "o", "run.json")
    record = json.loads((tmp_path / "o" / "run.json").read_text())
    assert record["interrupted"] and record["fields"]["frames"] >= 1 and (tmp_path / "F.zarr" / "zarr.json").is_file()


def test_validate_ctrl_c_during_the_first_seed_keeps_what_is_done(tmp_path: Path) -> None:
    """Row: validate, one Ctrl-C during the first seed (IndexError, nothing kept)."""
    argv = ["validate", str(LAB), "--speeds", "0.78", "--objectives", "direct", "--fit", "L0,b", "--nx", "300",
            "--particles", "2", "--iters", "200", "--seeds", "0,1", *CPU]
    trial = sigint.run(argv, tmp_path / "o", "validate.json", "work", 0.5, cwd=tmp_path)
    sigint.check_kept(trial, tmp_path / "o", "validate.json")
    assert "IndexError" not in trial.err and trial.returncode in (130, -2)


def test_overwrite_refuses_a_wbwarp_folder_holding_the_users_files(tmp_path: Path) -> None:
    """Row: --overwrite on a wbwarp folder into which the user put notes.txt and mydata/."""
    assert wb([*TINY_SIM, "--out", "o"], tmp_path).returncode == 0
    (tmp_path / "o" / "notes.txt").write_text("mine")
    (tmp_path / "o" / "mydata").mkdir()
    refused(wb([*TINY_SIM, "--out", "o", "--overwrite"], tmp_path), "mydata/", "notes.txt")
    assert (tmp_path / "o" / "notes.txt").read_text() == "mine" and (tmp_path / "o" / "mydata").is_dir()
    (tmp_path / "o" / "notes.txt").unlink()
    (tmp_path / "o" / "mydata").rmdir()
    assert wb([*TINY_SIM, "--out", "o", "--overwrite"], tmp_path).returncode == 0


# -- hangs and crashes -------------------------------------------------------------------


@pytest.mark.parametrize("argv,needles", [
    (["landscape", *LAB_PAIR, "--x", "L0=0:4000:1000000000", *CPU], ["--x", "1000000000"]),
    (["bench", "--seconds", "nan", "--device", "cpu"], ["--seconds nan"]),
    (["score", "--initial", str(D208 / "lap05.txt"), "--target", f"{D208 / 'lap80.txt'}@99999999999999",
      "--device", "cpu"], ["--target", "days"]),
    (["fit", *LAB_PAIR, "--coarse", "100000x100000", *CPU], ["--coarse 100000x100000", "memory"]),
    (["landscape", *LAB_PAIR, "--x", "L0=0:4000:100000", "--y", "b=0:100:100000", *CPU], ["--x/--y", "memory"]),
    (["bench", "--landscape", "1000000000000", "--device", "cpu"], ["--landscape 1000000000000"]),
    (["validate", str(LAB), "--seeds", "-1", *CPU], ["--seeds", "-1"]),
    (["validate", str(LAB), "--seeds", "99999999999", *CPU], ["--seeds", "99999999999"]),
    (["joint", str(LAB), "--seeds", "-1", *CPU], ["--seeds", "-1"]),
], ids=["landscape-axis", "bench-seconds-nan", "score-target-lap", "fit-coarse", "landscape-grid", "bench-landscape",
        "validate-seeds-negative", "validate-seeds-huge", "joint-seeds"])
def test_absurd_sizes_are_refused_before_work(tmp_path: Path, argv: list[str], needles: list[str]) -> None:
    """Rows: absurd grids, counts, laps and seeds: one line within seconds, nothing written."""
    out = {"bench": ["--out", str(tmp_path / "o.json")], "score": []}.get(argv[0], ["--out", str(tmp_path / "o")])
    refused(wb([*argv, *out], tmp_path, timeout=60), *needles)
    assert sorted(os.listdir(tmp_path)) == []


def test_cpu_landscape_default_is_coarse_and_chunked(tmp_path: Path) -> None:
    """Row: the default landscape on a CPU is coarse and chunked: with --replicas 1 the fit's coarse grid in
    chunks of 256 runs; by default (K = 16 replicas) the expected cost's CPU grid, every 100 cells of L0 x
    10 cells/mm of b, in chunks of 256 // 16 points."""
    assert wb(["landscape", *LAB_PAIR, "--nx", "300", "--replicas", "1", *CPU, "--out", "o"], tmp_path).returncode == 0
    record = json.loads((tmp_path / "o" / "landscape.json").read_text())
    assert [a["count"] for a in record["axes"].values()] == [13, 21] and record["chunk"] == 256
    assert record["chunks"] == 2
    assert wb(["landscape", *LAB_PAIR, "--nx", "300", *CPU, "--out", "k"], tmp_path).returncode == 0
    record = json.loads((tmp_path / "k" / "landscape.json").read_text())
    assert [a["count"] for a in record["axes"].values()] == [7, 11] and record["chunk"] == 16
    assert record["chunks"] == 5 and record["replicas"]["count"] == 16


# -- tracebacks where one line is due ----------------------------------------------------


WRITERS = {
    "simulate": TINY_SIM,
    "fit": ["fit", "--nx", "32", "--steps", "2", "--particles", "2", "--iters", "1", *CPU],
    "landscape": ["landscape", *LAB_PAIR, "--x", "L0=4700:4900:3", "--y", "b=40:60:2", "--nx", "100", *CPU],
    "sweep": ["sweep", "--steps", "2", "--nx", "64", "--ny", "2", "--vary", "L0=1:3:2", *CPU],
    "bench": ["bench", "--device", "cpu", "--seconds", "0.01", "--fits", "", "--landscape", "0", "--peer", "none"],
    "posterior": ["posterior", "--nx", "64", "--steps", "5", "--walkers", "4", "--replicas", "4", "--max-steps", "2",
                  *CPU],
}
"""A tiny run of each command that claims an output, for the full-disk and over-quota cases."""


@pytest.fixture
def full_disk(tmp_path: Path):
    """A 2 MB tmpfs, filled (root only: skipped elsewhere)."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)],
                                           capture_output=True, check=False).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        with (mnt / "fill").open("wb") as f:
            try:
                while True:
                    f.write(b"\0" * 65536)
            except OSError:
                pass
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True, check=False)


@pytest.mark.parametrize("argv", WRITERS.values(), ids=WRITERS.keys())
def test_full_disk_is_one_line_and_leaves_no_lock(full_disk: Path, argv: list[str]) -> None:
    """Row: full disk (a 2 MB tmpfs): ENOSPC from the lock writer, a stale .NAME.lock left."""
    refused(wb([*argv, "--out", str(full_disk / "o")], full_disk.parent), "No space left on device")
    assert sorted(os.listdir(full_disk)) == ["fill"]


def test_out_longer_than_path_max_is_one_short_line(tmp_path: Path) -> None:
    """Row: --out longer than PATH_MAX (echoes 5,000 characters)."""
    refused(wb([*TINY_SIM, "--out", "x/" * 2600], tmp_path), "4095")


def _tampered(tmp_path: Path, edit) -> Path:
    folder = tmp_path / "r"
    if not folder.exists():
        assert wb([*TINY_SIM, "--out", "r0"], tmp_path).returncode == 0
        shutil.copytree(tmp_path / "r0", folder)
    record = json.loads((tmp_path / "r0" / "run.json").read_text())
    edit(record)
    (folder / "run.json").write_text(json.dumps(record))
    return folder


@pytest.mark.parametrize("name,edit,needle", [
    ("nx-abc", lambda r: r["invocation"]["options"].__setitem__("nx", "abc"), "--nx"),
    ("func", lambda r: r["invocation"]["options"].__setitem__("func", "x"), "'func'"),
    ("invocation-hello", lambda r: r.__setitem__("invocation", "hello"), "invocation"),
    ("options-list", lambda r: r["invocation"].__setitem__("options", [1, 2]), "options"),
    ("view-bind", lambda r: r["invocation"].update(command="view", options={"bind": "0.0.0.0"}), "'view'"),
    ("bench", lambda r: r["invocation"].update(command="bench"), "'bench'"),
], ids=lambda v: v if isinstance(v, str) else "")
def test_rerun_of_a_tampered_record_is_refused(tmp_path: Path, name: str, edit, needle: str) -> None:
    """Rows: rerun on a tampered run.json; security: command view with bind 0.0.0.0, command bench."""
    folder = _tampered(tmp_path, edit)
    refused(wb(["rerun", str(folder), "--quiet", "--out", "again"], tmp_path, timeout=60), needle, "edited")
    assert not (tmp_path / "again").exists()


def test_report_on_tampered_folders_is_one_line(tmp_path: Path) -> None:
    """Rows: report on a binary profiles.csv, grid.nx="abc", params.L0="x", --window x=nan:5, a corrupt chunk."""
    assert wb([*TINY_SIM, "--out", "r0", "--fields", "F.zarr"], tmp_path).returncode == 0
    for name, edit in (("nx", lambda r: r["grid"].__setitem__("nx", "abc")),
                       ("L0", lambda r: r["params"].__setitem__("L0", "x"))):
        folder = tmp_path / f"t-{name}"
        shutil.copytree(tmp_path / "r0", folder)
        record = json.loads((folder / "run.json").read_text())
        edit(record)
        (folder / "run.json").write_text(json.dumps(record))
        refused(wb(["report", str(folder), "--device", "cpu"], tmp_path), name, "edited")
    binary = tmp_path / "t-bin"
    shutil.copytree(tmp_path / "r0", binary)
    (binary / "profiles.csv").write_bytes(bytes(range(256)) * 4)
    refused(wb(["report", str(binary), "--device", "cpu"], tmp_path), "t-bin")
    refused(wb(["report", str(tmp_path / "r0"), "--device", "cpu", "--window", "x=nan:5"], tmp_path), "--window")
    chunk = next(p for p in (tmp_path / "F.zarr" / "height").rglob("*") if p.is_file() and p.name != "zarr.json")
    chunk.write_bytes(b"\x07" * 40)
    refused(wb(["report", str(tmp_path / "r0"), "--device", "cpu"], tmp_path))


def test_sweep_ctrl_c_while_plotting_is_not_swallowed(tmp_path: Path) -> None:
    """Row: sweep, Ctrl-C while its final plots are drawn ('Exception ignored', exit 0)."""
    argv = ["sweep", "--steps", "20", "--nx", "64", "--ny", "2", "--vary", "L0=1:30:4", "--vary", "b=0:5:3", *CPU]
    trial = sigint.run(argv, tmp_path / "o", "amplitude.png", "record", 0.0, 0.02, cwd=tmp_path)
    assert trial.record_seen and "Exception ignored" not in trial.err and "Traceback" not in trial.err, trial.err
    assert trial.returncode in (0, 130, -2) and (tmp_path / "o" / "sweep.json").is_file(), trial.err
    assert not (tmp_path / "o.partial").exists()


# -- leftovers and messages --------------------------------------------------------------


def test_fields_after_a_failed_write_leaves_nothing_and_the_next_run_cleans_up(tmp_path: Path) -> None:
    """Row: --fields after a failed write (ulimit -f) leaves .X.zarr.tmp-*; the next run ignores it."""
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    argv = ["simulate", "--steps", "40", "--nx", "256", "--ny", "256", "--fields", "F.zarr", "--fields-every", "1", *CPU]
    proc = wb([*argv, "--out", "o"], tmp_path, preexec_fn=limit)
    refused(proc, "cannot write")
    assert sigint.leftovers(tmp_path) == [] and not (tmp_path / "o").exists() and not (tmp_path / "F.zarr").exists()
    (tmp_path / ".F.zarr.tmp-deadbeef").mkdir()  # as a killed run leaves it
    (tmp_path / ".F.zarr.tmp-deadbeef" / "zarr.json").write_text(json.dumps({"attributes": {"wbwarp_fields": 1}}))
    proc = wb([*TINY_SIM, "--fields", "F.zarr", "--out", "o"], tmp_path)
    assert proc.returncode == 0 and "removed" in proc.stderr and sigint.leftovers(tmp_path) == []


@pytest.mark.parametrize("argv,needle", [
    (["--out", "X.zarr", "--fields", "X.zarr"], "--fields X.zarr"),
    (["--out", "o", "--fields", "F.zarr", "--rrd", "F.zarr/x.rrd"], "--rrd F.zarr/x.rrd"),
], ids=["out-is-fields", "rrd-in-fields"])
def test_overlapping_outputs_are_refused_before_the_work(tmp_path: Path, argv: list[str], needle: str) -> None:
    """Row: --out X.zarr --fields X.zarr, --fields F.zarr --rrd F.zarr/x.rrd found only after the run."""
    refused(wb([*TINY_SIM[:-3], "--steps", "100000", *CPU, *argv], tmp_path, timeout=60), needle)
    assert sigint.leftovers(tmp_path) == []


def test_overwrite_recognises_landscape_folders(tmp_path: Path) -> None:
    """Row: --overwrite on wbwarp's own landscape (validate, joint) folder says 'no wbwarp record in it'."""
    argv = ["landscape", *LAB_PAIR, "--x", "L0=4700:4900:3", "--y", "b=40:60:2", "--nx", "100", *CPU, "--out", "o"]
    assert wb(argv, tmp_path).returncode == 0
    assert wb([*argv, "--overwrite"], tmp_path).returncode == 0


def test_rerun_of_a_simulate_with_fields_writes_its_own_store(tmp_path: Path) -> None:
    """Row: rerun of a simulate with --fields fails ('exists')."""
    assert wb([*TINY_SIM, "--fields", "F.zarr", "--out", "r"], tmp_path).returncode == 0
    proc = wb(["rerun", "r", "--quiet"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "r-rerun.zarr" / "zarr.json").is_file() and (tmp_path / "F.zarr" / "zarr.json").is_file()


def test_messages_name_the_right_thing(tmp_path: Path) -> None:
    """Rows: messages that name the wrong thing."""
    fit = ["fit", *LAB_PAIR, "--nx", "300", *CPU, "--out", "o"]
    refused(wb([*fit, "--refine-particles", "0"], tmp_path), "--refine-particles 0")
    refused(wb([*TINY_SIM, "--surface", "random", "--amplitude-mm", "inf", "--out", "o"], tmp_path), "--amplitude-mm inf")
    huge = tmp_path / "huge.txt"
    huge.write_text("x_m z_mm\n" + "".join(f"{i * 0.001:.3f} {1e150 if i == 5 else 0.0}\n" for i in range(400)))
    line = refused(wb(["simulate", "--initial", str(huge), "--steps", "2", "--nx", "300", *CPU, "--out", "o"], tmp_path))
    assert "huge.txt" in line and "--b 50.94:" not in line
    proc = wb(["landscape", *LAB_PAIR, "--x", "L0=-1e308:1e308:3", *CPU, "--out", "o"], tmp_path)
    assert "Warning" not in refused(proc, "--x") and "RuntimeWarning" not in proc.stderr
    refused(wb(["speeds", str(LAB), "--speeds", ",,,", *CPU, "--out", "o"], tmp_path), "--speeds", "no speed")
    (tmp_path / "afile").write_text("x")
    refused(wb(["report", "afile"], tmp_path), "is a file")
    os.symlink("loopb", tmp_path / "loopa")
    os.symlink("loopa", tmp_path / "loopb")
    refused(wb([*TINY_SIM, "--out", "loopa"], tmp_path), "loop")
    assert refused(wb([*TINY_SIM, "--nx", "0", "--out", "o"], tmp_path)).endswith(">= 2")
    assert refused(wb([*TINY_SIM, "--nx", "1", "--out", "o"], tmp_path)).endswith(">= 2")
    refused(wb([*TINY_SIM, "--dx-mm", "1e308", "--out", "o"], tmp_path), "--dx-mm")
    three = tmp_path / "three.txt"
    three.write_text("".join(f"{i * 0.001:.3f} 0.5 7\n" for i in range(400)))
    refused(wb(["simulate", "--initial", str(three), "--steps", "1", "--nx", "300", *CPU, "--out", "o"], tmp_path),
            "three.txt:1")
    assert len(refused(wb(["score", "--initial", str(D208 / "lap05.txt"), "--target", "y" * 5000 + "@80",
                           "--device", "cpu"], tmp_path))) < 300
    proc = wb(["fit", "--nx", "64", "--ny", "1", "--steps", "3", "--particles", "2", "--iters", "1", "--bounds",
               "L0=1:60,b=0:1", *CPU, "--out", "f"], tmp_path)
    assert proc.returncode == 0 and "NOT equivalent" not in proc.stdout


def test_sweep_resume_refuses_a_non_finite_wall_time_and_negative_sessions(tmp_path: Path) -> None:
    """Row: sweep resume accepts wall_s NaN and sessions -5 (and says what the digest protects)."""
    argv = ["sweep", "--steps", "2", "--nx", "64", "--ny", "2", "--vary", "L0=1:3:2", *CPU, "--out", "o"]
    (tmp_path / "o.partial").mkdir()
    for key, value, needle in (("wall_s", "NaN", "wall_s"), ("sessions", "-5", "sessions")):
        state = {"written_by": "wbwarp", "definition": {}, "rows_sha256": [], "wall_s": 0.0, "sessions": 1}
        text = json.dumps(state).replace(f'"{key}": {json.dumps(state[key])}', f'"{key}": {value}')
        (tmp_path / "o.partial" / "state.json").write_text(text)
        (tmp_path / "o.partial" / "sweep.csv").write_text("x\n")
        refused(wb([*argv, "--resume"], tmp_path), needle)


@pytest.mark.skipif(not quota.available(), reason="the over-quota filter is written for Linux on x86-64")
@pytest.mark.parametrize("argv", WRITERS.values(), ids=WRITERS.keys())
def test_over_quota_is_one_line_and_leaves_nothing(tmp_path: Path, argv: list[str]) -> None:
    """Item 2: EDQUOT (disk quota exceeded) is one line, exit 2, and leaves no lock or folder.

    This kernel has no disk quotas, so the process is put over quota with a seccomp filter
    (:mod:`quota`): exclusive creates (``O_CREAT | O_EXCL``: wbwarp's temporary files and names) and
    ``mkdir`` fail with EDQUOT; here the run's work folder is the first to fail."""
    place = tmp_path / "q"
    place.mkdir()
    refused(wb([*argv, "--out", str(place / "o")], tmp_path, preexec_fn=quota.over_quota), "Disk quota exceeded")
    assert os.listdir(place) == []
