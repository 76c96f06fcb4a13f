"""Issue 9, outputs: no command destroys, strands or half-writes a file; errors are one line.

Every test drives the real CLI in a subprocess (``python -m wbwarp.cli.main``) from a
fresh working directory that holds a user's file, with ``TMPDIR`` pointed at an empty
folder. It asserts the exit status, the one-line message (no traceback), that the
user's files are intact and that nothing appeared outside the outputs named.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from support import profile_file

from wbwarp import ModelOptions, ModelParams, Simulation
from wbwarp.output import OutputDir, write_json, write_record
from wbwarp.viz import Recorder

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["--nx", "64", "--ny", "4", "--steps", "3", "--quiet", "--device", "cpu"]


@dataclass
class Place:
    """A working directory with a user's file in it, beside an empty TMPDIR."""

    root: Path
    cwd: Path
    tmp: Path

    def env(self) -> dict[str, str]:
        """This worktree's wbwarp, TMPDIR here, and no LOG_CFG inherited (each process sets its own)."""
        inherited = {k: v for k, v in os.environ.items() if k != "LOG_CFG"}
        return {**inherited, "PYTHONPATH": str(ROOT), "TMPDIR": str(self.tmp)}

    def run(self, *args: str, shell: str | None = None, timeout: float = 120,
            cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
        """``wbwarp ARGS`` (after the bash commands ``shell``, e.g. ``ulimit -f 100``)."""
        command = [sys.executable, "-m", "wbwarp.cli.main", *args]
        if shell is not None:
            command = ["bash", "-c", f'{shell}; exec "$0" "$@"', *command]
        return subprocess.run(command, cwd=cwd or self.cwd, env=self.env(), capture_output=True, text=True,
                              timeout=timeout)

    def start(self, *args: str) -> subprocess.Popen[str]:
        return subprocess.Popen([sys.executable, "-m", "wbwarp.cli.main", *args], cwd=self.cwd, env=self.env(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def tree(root: Path) -> dict[str, str]:
    """Every path under ``root`` -> a digest of its content (folders: 'dir', links: their target)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            if p.is_symlink():
                out[rel] = "link:" + os.readlink(p)
            elif p.is_dir():
                out[rel] = "dir"
            else:
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def changed(before: dict[str, str], after: dict[str, str]) -> set[str]:
    return {k for k in before.keys() | after.keys() if before.get(k) != after.get(k)}


def only_under(paths: set[str], *tops: str) -> bool:
    return all(any(p == t or p.startswith(t + "/") for t in tops) for p in paths)


@pytest.fixture
def place(tmp_path: Path) -> Place:
    cwd, tmp = tmp_path / "cwd", tmp_path / "tmp"
    cwd.mkdir()
    tmp.mkdir()
    (cwd / "keep.txt").write_text("the user's notes\n")
    return Place(tmp_path, cwd, tmp)


def one_line_error(proc: subprocess.CompletedProcess[str], *fragments: str, status: int = 2) -> str:
    """Assert a refusal: ``status``, one line ``wbwarp: error: ...`` holding ``fragments``; return it."""
    err = proc.stderr.strip()
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr
    assert err.count("\n") == 0 and err.startswith("wbwarp: error: "), err
    for fragment in fragments:
        assert fragment in err, err
    return err


def record(folder: Path, name: str = "run.json") -> dict:
    """A record, parsed as strict JSON (NaN / Infinity tokens refused)."""
    def refuse(token: str) -> None:
        raise ValueError(f"non-standard JSON token {token} in {folder / name}")

    return json.loads((folder / name).read_text(), parse_constant=refuse)


def no_hidden_leftovers(folder: Path) -> None:
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".")], list(folder.iterdir())


# -- case 1: --overwrite replaces only what wbwarp wrote -----------------------------------


def test_overwrite_refuses_a_folder_wbwarp_did_not_write(place: Place) -> None:
    x = place.root / "x"
    x.mkdir()
    (x / "notes.txt").write_text("keep")
    before = tree(place.root)
    one_line_error(place.run("simulate", *SMALL, "--out", str(x), "--overwrite"), str(x), "did not write")
    assert tree(place.root) == before


@pytest.mark.parametrize("out", [".", "", "sub/.."])
def test_overwrite_refuses_the_current_directory_and_its_parents(place: Place, out: str) -> None:
    (place.cwd / "sub").mkdir()
    before = tree(place.root)
    one_line_error(place.run("simulate", *SMALL, "--out", out, "--overwrite"), "current directory")
    assert tree(place.root) == before


def test_overwrite_replaces_a_folder_wbwarp_wrote_and_an_empty_one(place: Place) -> None:
    (place.cwd / "empty").mkdir()
    assert place.run("simulate", *SMALL, "--out", "empty").returncode == 0
    first = record(place.cwd / "empty")
    assert first["written_by"] == "wbwarp"
    done = place.run("simulate", *SMALL, "--seed", "7", "--out", "empty", "--overwrite")
    assert done.returncode == 0, done.stderr
    assert record(place.cwd / "empty")["seed"] == 7
    no_hidden_leftovers(place.cwd)
    assert (place.cwd / "keep.txt").read_text() == "the user's notes\n"


# -- case 2: concurrent runs ----------------------------------------------------------------


def wait_for(predicate: Callable[[], bool], seconds: float = 60, step: float = 0.05) -> None:
    end = time.monotonic() + seconds
    while not predicate():
        assert time.monotonic() < end, "timed out"
        time.sleep(step)


def test_a_second_run_at_the_same_place_is_refused_and_default_names_are_unique(place: Place) -> None:
    holder = OutputDir(place.cwd / "o")  # another run is writing o (the lock every run takes)
    try:
        one_line_error(place.run("simulate", *SMALL, "--out", "o", "--overwrite"), "another wbwarp run is writing it")
    finally:
        holder.release()
    assert not (place.cwd / "o").exists()
    both = [place.start("simulate", *SMALL), place.start("simulate", *SMALL)]  # started together
    assert [p.wait(120) for p in both] == [0, 0], [p.stderr.read() for p in both]
    runs = sorted((place.cwd / "wbwarp-out").iterdir())
    assert len(runs) == 2 and all(record(r)["steps_done"] == 3 for r in runs)
    no_hidden_leftovers(place.cwd)
    no_hidden_leftovers(place.cwd / "wbwarp-out")


# -- case 3: replacement is atomic; a killed run's leftovers are handled -----------------


@pytest.mark.slow
def test_the_next_run_cleans_up_after_a_killed_run(place: Place) -> None:
    long = ["--nx", "64", "--ny", "4", "--steps", "100000000", "--quiet", "--device", "cpu"]
    killed = place.start("simulate", *long, "--out", "o")
    wait_for(lambda: any(p.name.startswith(".o.tmp-") for p in place.cwd.iterdir()))
    killed.kill()
    killed.wait(30)
    assert not (place.cwd / "o").exists()
    done = place.run("simulate", *SMALL, "--out", "o")
    assert done.returncode == 0, done.stderr
    assert "removed" in done.stderr and "interrupted run" in done.stderr
    assert record(place.cwd / "o")["steps_done"] == 3
    no_hidden_leftovers(place.cwd)


def test_an_output_moved_aside_by_a_killed_replacement_is_restored(place: Place) -> None:
    # what a run killed between "move the old folder aside" and "move the new one in" leaves
    (place.cwd / ".o.old-deadbeef").mkdir()
    write_record(place.cwd / ".o.old-deadbeef" / "run.json", {"command": "simulate", "seed": 1})
    refused = place.run("simulate", *SMALL, "--out", "o")
    assert refused.returncode == 2 and "restored" in refused.stderr and "--overwrite" in refused.stderr
    assert record(place.cwd / "o")["seed"] == 1
    no_hidden_leftovers(place.cwd)


# -- case 4: a second Ctrl-C while a fit draws its figures keeps fit.json -----------------


@pytest.mark.slow
def test_second_ctrl_c_during_the_figures_keeps_fit_json(place: Place) -> None:
    log = place.root / "fit.err"
    with log.open("w") as err:
        fit = subprocess.Popen([sys.executable, "-m", "wbwarp.cli.main", "fit", "--nx", "64", "--steps", "300",
                                "--iters", "10000", "--particles", "4", "--device", "cpu", "--out", "f",
                                "--rrd", "f/fit.rrd"], cwd=place.cwd, env=place.env(), stdout=subprocess.DEVNULL,
                               stderr=err, text=True)
        wait_for(lambda: list(place.cwd.glob(".f.tmp-*")) != [], 120)  # the PSO begins
        time.sleep(3.0)  # it iterates (an iteration takes about 0.05 s)
        fit.send_signal(signal.SIGINT)
        wait_for(lambda: list(place.cwd.glob(".f.tmp-*/fit.json")) != [], 60, step=0.005)
        fit.send_signal(signal.SIGINT)  # while it draws the figures and re-runs the best fit for the recording
        status = fit.wait(120)
    said = log.read_text()
    assert status == 130 and "Traceback" not in said, said
    lines = [ln for ln in said.splitlines() if ln.strip()]  # the command's interrupted line, nothing else
    assert len(lines) == 1 and "interrupted" in lines[0] and "results in f/" in lines[0], said
    saved = record(place.cwd / "f", "fit.json")
    assert saved["interrupted"] is True and saved["iterations_done"] >= 1
    no_hidden_leftovers(place.cwd / "f")
    no_hidden_leftovers(place.cwd)


# -- case 5: recordings follow the rules of outputs ---------------------------------------


def test_an_existing_recording_is_never_replaced_by_a_refused_run(place: Place) -> None:
    (place.cwd / "r.rrd").write_bytes(b"the user's recording")
    (place.cwd / "busy").mkdir()
    (place.cwd / "busy" / "mine.txt").write_text("mine")
    before = tree(place.root)
    one_line_error(place.run("simulate", *SMALL, "--out", "busy", "--rrd", "r.rrd"), "--out busy")
    one_line_error(place.run("simulate", *SMALL, "--out", "o", "--rrd", "r.rrd", "--overwrite"),
                   "--rrd r.rrd", "not written by wbwarp")
    assert tree(place.root) == before


def test_recording_inside_the_output_folder(place: Place) -> None:
    for extra in ([], ["--overwrite"]):
        done = place.run("simulate", *SMALL, "--out", "X", "--rrd", "X/run.rrd", *extra)
        assert done.returncode == 0, done.stderr
        rrd = place.cwd / "X" / "run.rrd"
        assert record(place.cwd / "X")["rrd"] == str(rrd.resolve())
        assert len(rr.chunk.RrdReader(rrd).store()) > 0
    assert sorted(p.name for p in place.cwd.iterdir()) == ["X", "keep.txt"]


# -- case 7 and 9: failing writes end the run with one line -------------------------------


@pytest.mark.slow
def test_a_file_size_limit_ends_the_run_with_a_clear_error(place: Place) -> None:
    Simulation(np.zeros((4, 64)), ModelParams.broadcast(1, L0=40.0, b=5.0, D=1.2, Q=0.2), ModelOptions(),
               device="cpu").run(1)  # the kernel is in Warp's cache before the file size limit applies
    before = tree(place.root)
    big = ["--nx", "512", "--ny", "64", "--steps", "3", "--quiet", "--device", "cpu"]
    proc = place.run("simulate", *big, "--out", "o", "--rrd", "r.rrd", shell="ulimit -f 100", timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("wbwarp: error: "), lines  # the recording of a run that kept
    assert "o/initial.npy: cannot write" in lines[0] and "nothing was saved to o" in lines[0]  # nothing is not written
    assert tree(place.root) == before  # no output folder, no recording, no temporary file


@pytest.mark.slow
def test_a_full_disk_at_the_posterior_chain_is_one_line(place: Place) -> None:
    before = tree(place.root)
    small = ["--nx", "128", "--steps", "30", "--walkers", "4", "--replicas", "6", "--check-repeats", "2",
             "--max-steps", "40", "--check-every", "5", "--device", "cpu", "--quiet", "--out", "o"]
    proc = place.run("posterior", *small, shell="ulimit -f 30")  # chain.nc is about 40 kB
    assert proc.returncode == 2, proc.stderr  # HDF5 writing to the full disk itself ended in a segfault
    assert proc.stderr.strip() == "wbwarp: error: o/chain.nc: cannot write (File too large); nothing was saved to o"
    assert tree(place.root) == before


@pytest.mark.slow
def test_a_write_that_fails_after_the_record_keeps_the_finished_work(place: Place, lab_dir: Path) -> None:
    d = lab_dir / "2.08ms"
    small = ["--replicas", "1", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80",
             "--x", "L0=100:200:3", "--y", "b=40:60:2", "--nx", "300", "--device", "cpu", "--quiet"]
    done = place.run("landscape", *small, "--out", "whole")
    assert done.returncode == 0, done.stderr
    assert (place.cwd / "whole" / "landscape.png").stat().st_size > 40 * 1024  # over the limit below
    # the costs and landscape.json fit under 40 kB, the heatmap does not: it fails after the record
    proc = place.run("landscape", *small, "--out", "o", shell="ulimit -f 40")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip() == ("wbwarp: error: o/landscape.png: cannot write (File too large); the work "
                                   "finished before the error is kept in o/ (its record is from before it)")
    kept = place.cwd / "o"
    assert sorted(p.name for p in kept.iterdir()) == ["basins.csv", "landscape.json", "landscape.nc", "landscape.npy"]
    assert np.array_equal(np.load(kept / "landscape.npy"), np.load(place.cwd / "whole" / "landscape.npy"))
    assert sorted(p.name for p in place.tmp.iterdir()) == []


@pytest.mark.slow
def test_an_error_after_the_record_never_replaces_an_earlier_folder(place: Place, lab_dir: Path) -> None:
    d = lab_dir / "2.08ms"
    small = ["--replicas", "1", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80",
             "--x", "L0=100:200:3", "--y", "b=40:60:2", "--nx", "300", "--device", "cpu", "--quiet", "--out", "o"]
    assert place.run("landscape", *small).returncode == 0
    earlier = tree(place.cwd / "o")
    proc = place.run("landscape", *small, "--overwrite", shell="ulimit -f 40")  # the heatmap does not fit
    kept = [p for p in place.cwd.iterdir() if p.name.startswith("o.unpublished-")]
    assert proc.returncode == 2 and len(kept) == 1, proc.stderr
    assert proc.stderr.strip() == (f"wbwarp: error: o/landscape.png: cannot write (File too large); the work finished "
                                   f"before the error is kept in {kept[0]}/ (o/ is as it was)")
    assert tree(place.cwd / "o") == earlier
    assert sorted(p.name for p in kept[0].iterdir()) == ["basins.csv", "landscape.json", "landscape.nc",
                                                         "landscape.npy"]
    assert record(kept[0], "landscape.json")["command"] == "landscape"
    assert sorted(p.name for p in place.cwd.iterdir()) == sorted(["keep.txt", "o", kept[0].name])


@pytest.mark.slow
def test_a_run_that_keeps_nothing_leaves_an_earlier_recording_alone(place: Place) -> None:
    big = ["--nx", "512", "--ny", "64", "--steps", "3", "--rrd-max-cells", "64", "--quiet", "--device", "cpu"]
    assert place.run("simulate", *big, "--out", "o", "--rrd", "r.rrd").returncode == 0
    before = tree(place.root)
    proc = place.run("simulate", *big, "--out", "o", "--rrd", "r.rrd", "--overwrite", "--seed", "1",
                     shell="ulimit -f 150")  # initial.npy, before the record, does not fit
    assert proc.returncode == 2 and "nothing was saved to o" in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert tree(place.root) == before  # the earlier folder, and the recording its record names


@pytest.mark.slow
def test_a_record_names_only_a_recording_that_was_written(place: Place, lab_dir: Path) -> None:
    d = lab_dir / "2.08ms"
    fit = ["fit", "--replicas", "1", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80",
           "--nx", "300", "--device", "cpu", "--method", "pso", "--particles", "6", "--iters", "4", "--quiet"]
    done = place.run(*fit, "--out", "whole", "--rrd", "whole/r.rrd")
    assert done.returncode == 0
    assert record(place.cwd / "whole", "fit.json")["rrd"] == str((place.cwd / "whole" / "r.rrd").resolve())
    assert (place.cwd / "whole" / "r.rrd").stat().st_size > 100 * 1024  # over the limit below; the figures are not
    proc = place.run(*fit, "--out", "o", "--rrd", "o/r.rrd", shell="ulimit -f 100")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.strip() == ("wbwarp: error: o/r.rrd: cannot write (File too large); the work finished before "
                                   "the error is kept in o/ (its record is from before it)")
    assert record(place.cwd / "o", "fit.json")["rrd"] is None and not (place.cwd / "o" / "r.rrd").exists()
    assert (place.cwd / "o" / "profile_lap80.png").is_file()


def test_an_error_after_the_record_publishes_the_folder_and_says_so(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture[str]) -> None:
    dest = OutputDir(tmp_path / "o")
    with pytest.raises(ValueError, match="a figure failed"):
        with dest as tmp:
            (tmp / "costs.txt").write_text("1.5\n")
            dest.record("run.json", {"wbwarp": "test"})
            raise ValueError("a figure failed")
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["costs.txt", "run.json"]
    assert capsys.readouterr().err == ("wbwarp: the work finished before the error is kept in "
                                       f"{tmp_path / 'o'}/ (its record is from before it)\n")
    before = OutputDir(tmp_path / "p")
    with pytest.raises(ValueError):
        with before as tmp:
            (tmp / "costs.txt").write_text("1.5\n")
            raise ValueError("before the record")
    assert not (tmp_path / "p").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_a_library_writer_replaces_no_file(tmp_path: Path) -> None:
    from wbwarp.errors import FieldError
    from wbwarp.output import written_whole

    with written_whole(tmp_path / "figure.png") as part:
        part.write_bytes(b"drawn")
    assert (tmp_path / "figure.png").read_bytes() == b"drawn"
    with pytest.raises(FieldError, match="already holds figure.png; give a new or empty folder"):
        with written_whole(tmp_path / "figure.png") as part:
            part.write_bytes(b"drawn again")
    with pytest.raises(FieldError, match="already holds late.png"):
        with written_whole(tmp_path / "late.png") as part:
            part.write_bytes(b"drawn")
            (tmp_path / "late.png").write_bytes(b"a user's file, made meanwhile")
    assert (tmp_path / "late.png").read_bytes() == b"a user's file, made meanwhile"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figure.png", "late.png"]  # no part left


@pytest.mark.parametrize(
    ("out", "says"),
    [("afile/sub", "afile is not a folder"), ("/proc/x", "/proc"), ("n" * 300, "longer than file names")],
)
def test_output_paths_that_cannot_be_written_are_refused_before_the_work(place: Place, out: str, says: str) -> None:
    (place.cwd / "afile").write_text("a file")
    before = tree(place.root)
    one_line_error(place.run("simulate", *SMALL, "--out", out), says)
    assert tree(place.root) == before


def test_recording_path_under_a_file_is_refused_before_the_work(place: Place) -> None:
    (place.cwd / "afile").write_text("a file")
    before = tree(place.root)
    one_line_error(place.run("simulate", *SMALL, "--out", "o", "--rrd", "afile/r.rrd"), "afile is not a folder")
    assert tree(place.root) == before


def test_output_through_a_symbolic_link_lands_in_the_folder_it_names(place: Place) -> None:
    real = place.root / "real"
    real.mkdir()
    (place.cwd / "link").symlink_to(real)
    done = place.run("simulate", *SMALL, "--out", "link")
    assert done.returncode == 0, done.stderr
    assert (place.cwd / "link").is_symlink() and record(real)["steps_done"] == 3
    (real / "notes.txt").write_text("mine")
    (real / "run.json").unlink()  # no longer wbwarp's
    one_line_error(place.run("simulate", *SMALL, "--out", "link", "--overwrite"), "did not write")
    assert (real / "notes.txt").read_text() == "mine"
    no_hidden_leftovers(place.root)


def test_bench_json_that_cannot_be_written_is_refused_before_the_benchmark(place: Place) -> None:
    before = tree(place.root)
    t0 = time.perf_counter()
    proc = place.run("bench", "--device", "cpu", "--fits", "", "--json", "/proc/bench.json")
    one_line_error(proc, "--out /proc/bench.json")
    assert proc.stdout == "" and time.perf_counter() - t0 < 30  # no table: nothing was timed
    assert tree(place.root) == before


# -- case 13: strict JSON records ----------------------------------------------------------


def test_records_are_strict_json(place: Place) -> None:
    """--Q 1e300 (which once wrote Infinity) is refused up front; a run's record parses strictly."""
    refused = place.run("simulate", *SMALL, "--Q", "1e300", "--out", "o")
    one_line_error(refused, "--Q 1e+300")
    assert not (place.cwd / "o").exists()
    done = place.run("simulate", *SMALL, "--out", "o")
    assert done.returncode == 0, done.stderr
    run = record(place.cwd / "o")  # refuses NaN / Infinity tokens
    assert np.isfinite(run["final_profile"]["rms_mm"])


def test_write_json_maps_non_finite_values_to_null(tmp_path: Path) -> None:
    write_json(tmp_path / "r.json", {"a": float("nan"), "b": [np.inf, 1.5], "c": np.array([-np.inf, 2.0])})
    assert record(tmp_path, "r.json") == {"a": None, "b": [None, 1.5], "c": [None, 2.0]}


# -- case 15: nothing outside the outputs ---------------------------------------------------


def test_no_command_writes_report_log_or_anything_else_outside_its_outputs(place: Place) -> None:
    before = tree(place.root)
    assert place.run("--help").returncode == 0
    assert place.run("fit", "--nx", "64", "--steps", "2", "--iters", "2", "--particles", "2", "--quiet",
                     "--device", "cpu", "--out", "f").returncode == 0
    diff = changed(before, tree(place.root))
    assert only_under(diff, "cwd/f"), sorted(diff)
    assert not (ROOT / "report.log").exists() or "report.log" not in subprocess.run(
        ["git", "ls-files", "report.log"], cwd=ROOT, capture_output=True, text=True).stdout


# -- case 16: modes follow the umask --------------------------------------------------------


def test_output_modes_follow_the_umask(place: Place) -> None:
    done = place.run("simulate", *SMALL, "--out", "o", shell="umask 027")
    assert done.returncode == 0, done.stderr
    assert (place.cwd / "o").stat().st_mode & 0o777 == 0o750
    assert (place.cwd / "o" / "run.json").stat().st_mode & 0o777 == 0o640
    done = place.run("sweep", "--nx", "64", "--ny", "1", "--steps", "2", "--vary", "L0=10:20:2", "--quiet",
                     "--device", "cpu", "--out", "s", shell="umask 002")
    assert done.returncode == 0, done.stderr
    assert (place.cwd / "s").stat().st_mode & 0o777 == 0o775
    assert (place.cwd / "s" / "sweep.json").stat().st_mode & 0o777 == 0o664


# -- case 17: the viewer ----------------------------------------------------------------------


def test_view_binds_localhost_and_reports_a_viewer_that_cannot_open(place: Place) -> None:
    rrd = place.cwd / "r.rrd"
    with Recorder(rrd) as rec:
        rec.log_surface_frame(0, np.ones((1, 4, 8)), cut_row=0)
    env_display = {"DISPLAY": ":97", "WAYLAND_DISPLAY": ""}  # a display that does not exist
    proc = subprocess.run([sys.executable, "-m", "wbwarp.cli.main", "view", str(rrd)], cwd=place.cwd,
                          env={**place.env(), **env_display}, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("wbwarp: error: the Rerun viewer could not open"), proc.stderr
    assert "0.0.0.0" not in proc.stderr and "127.0.0.1:9876" in proc.stderr


# -- case 18: report from another directory -------------------------------------------------


@pytest.mark.slow
def test_report_from_another_directory_and_never_over_a_better_one(place: Place) -> None:
    profile_file(place.cwd / "lap05.txt", 0.0)
    profile_file(place.cwd / "lap08.txt", 0.5)
    fit = place.run("fit", "--initial", "lap05.txt", "--target", "lap08.txt@8", "--nx", "64", "--iters", "2",
                    "--particles", "2", "--quiet", "--device", "cpu", "--out", "f")
    assert fit.returncode == 0, fit.stderr
    elsewhere = place.root / "elsewhere"
    elsewhere.mkdir()
    made = place.run("report", str(place.cwd / "f"), "--device", "cpu", cwd=elsewhere)
    assert made.returncode == 0, made.stderr
    assert (place.cwd / "f" / "report" / "profiles.png").is_file()  # re-simulated from absolute paths
    before = tree(place.root)
    (place.cwd / "lap08.txt").rename(place.root / "moved.txt")
    one_line_error(place.run("report", str(place.cwd / "f"), "--device", "cpu", cwd=elsewhere),
                   "lap08.txt", "cannot re-simulate")
    (place.root / "moved.txt").rename(place.cwd / "lap08.txt")
    assert tree(place.root) == before  # the earlier, complete report is untouched
    assert list(elsewhere.iterdir()) == []
