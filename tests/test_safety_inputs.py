"""Issue 9, bad input: every case through the real CLI in a subprocess.

Each refusal must exit with status 2 and one line on stderr naming the option or file,
without a traceback, write nothing (the working folder is byte-for-byte unchanged) and
leave the files that were there intact. Grids are tiny: each case costs one start of
the CLI.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli import sweep as cli_sweep
from wbwarp.cli.main import main
from wbwarp.studies.workfolder import row_digest

from support import InterruptAfterFirstChunk

ROOT = Path(__file__).resolve().parents[1]
#: pyswarms writes report.log into the working folder when imported (issue 9 case 15,
#: fixed on its own); it is the one file these tests let appear.
PYSWARMS_LOG = "report.log"
SMALL = ["--nx", "64", "--ny", "2", "--steps", "5", "--device", "cpu", "--quiet"]
FIT = ["fit", "--nx", "64", "--steps", "5", "--particles", "2", "--iters", "1", "--device", "cpu", "--quiet"]


def wbwarp(cwd: Path, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "wbwarp.cli.main", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def tree(folder: Path) -> dict[str, str]:
    """Every path under ``folder`` with the digest of its content (links by their target;
    files over 64 MiB, such as a sparse 2 GiB one, by size and modification time)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if rel == PYSWARMS_LOG:
            continue
        if p.is_symlink():
            out[rel] = "link " + os.readlink(p)
        elif p.is_file() and p.stat().st_size > 64 * 2**20:
            out[rel] = f"size {p.stat().st_size} mtime {p.stat().st_mtime_ns}"
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            out[rel] = "dir" if p.is_dir() else "other"
    return out


def refused(cwd: Path, *args: str, names: tuple[str, ...], timeout: float = 120) -> str:
    """Run the CLI in ``cwd``; assert exit 2, one line naming every one of ``names``, and
    no change under ``cwd``. Returns the message."""
    before = tree(cwd)
    done = wbwarp(cwd, *args, timeout=timeout)
    err = done.stderr.strip()
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    assert "\n" not in err and err.startswith("wbwarp: error: ") and "Traceback" not in err, err[-2000:]
    for name in names:
        assert name in err, (name, err)
    assert tree(cwd) == before
    return err


@pytest.fixture
def work(tmp_path: Path) -> Path:
    """A working folder holding a user's file, a small lab-format profile and its target."""
    (tmp_path / "notes.txt").write_text("keep\n")
    write_profile(tmp_path / "profile.txt", np.arange(300) * 0.001 + 0.2)
    write_profile(tmp_path / "lap30.txt", np.arange(300) * 0.001 + 0.2, phase=1.0)
    return tmp_path


def write_profile(path: Path, x_m: np.ndarray, phase: float = 0.0) -> Path:
    z = np.sin(2 * np.pi * x_m / 0.05 + phase)
    path.write_text("x\tz\n" + "".join(f"{float(x)!r}\t{float(h)!r}\n" for x, h in zip(x_m, z)))
    return path


SCORE = ["score", "--initial", "profile.txt", "--target", "lap30.txt@30", "--nx", "256", "--device", "cpu"]


# -- case 6: jumps that overflow, in the dtype that runs ---------------------------------

KERNEL_SCRIPT = textwrap.dedent("""
    import numpy as np, warp as wp
    from wbwarp.device import init_warp
    from wbwarp.kernels import count_dtype, get_kernels
    from wbwarp.kernels.structs import batch_model, surface_state
    init_warp()
    M, ny, nx = 9, 2, 16
    for dtype in ("float32", "float64"):
        top = float(np.finfo(dtype).max)
        L0 = np.array([np.nan, np.inf, -np.inf, top, -top, 1e20, -1e20, 5.0, 2.0**60], dtype)
        b = np.array([0, 0, 0, top, 0, 0, 0, np.inf, -top], dtype)
        real = wp.float32 if dtype == "float32" else wp.float64
        for landing, slope in (("nearest", False), ("floor", False), ("linear", False), ("nearest", True)):
            step = get_kernels(dtype, landing, slope=slope).transport_step
            ct = count_dtype(landing)
            cells = M * ny * nx
            g = wp.array(np.random.default_rng(1).normal(size=cells).astype(dtype), dtype=real)
            counts = [wp.zeros(cells, dtype=ct) for _ in range(3)]
            c = L0[::-1].copy() if slope else np.zeros(M, dtype)
            par = [wp.array(a, dtype=real) for a in (L0, b, np.full(M, 1.2, dtype), np.full(M, 0.2, dtype), c)]
            src = surface_state(dtype, landing, g, counts[0])
            dst = surface_state(dtype, landing, wp.zeros(cells, dtype=real), counts[1])
            for clamp in (0, 1):
                counts[1].zero_()
                model = batch_model(dtype, *par, lift=False, clamp=bool(clamp))
                wp.launch(step, dim=cells, inputs=[src, dst, counts[2], model, nx, ny, 0, 1, 1], device="cpu")
                n = counts[1].numpy().reshape(M, ny, nx).astype(np.int64)
                unit = 2**44 if landing == "linear" else 1
                assert (n.sum(axis=2) == nx * unit).all(), (dtype, landing, n.sum(axis=2))
    print("ok")
""")


def test_case6_kernel_destination_stays_in_the_row_for_any_float(tmp_path: Path) -> None:
    """Non-finite and huge jumps (validation bypassed) land in the row: every grain counted, no crash."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", KERNEL_SCRIPT], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0 and done.stdout.strip() == "ok", (done.returncode, done.stderr[-2000:])


@pytest.mark.slow
@pytest.mark.parametrize("args, names", [
    (["simulate", *SMALL, "--L0", "1e308", "--b", "1e308"], ("--b", "overflows float64")),
    (["simulate", *SMALL, "--dtype", "float32", "--L0", "1e39"], ("--L0", "float32")),
    (["simulate", *SMALL, "--L0", "1e16"], ("--L0", "2**53")),
    (["simulate", *SMALL, "--Q", "1e300"], ("--Q",)),  # case 13's root: no Infinity reaches run.json
    ([*SCORE, "--L0", "1e308", "--b", "1e308"], ("--b",)),
    ([*FIT, "--bounds", "L0=0:1e308"], ("--bounds L0",)),
    (["sweep", *SMALL, "--vary", "L0=1e300:1e308:2"], ("--vary L0",)),
])
def test_case6_overflowing_parameters_refused(work: Path, args: list[str], names: tuple[str, ...]) -> None:
    refused(work, *args, *([] if args[0] == "score" else ["--out", "o"]), names=names)


# -- case 8: sizes refused before allocating; files that never end ---------------------------

@pytest.mark.slow
@pytest.mark.parametrize("args, names", [
    (["simulate", "--nx", "100000", "--ny", "100000"], ("--nx 100000 --ny 100000", "cells")),
    (["simulate", "--nx", "46000", "--ny", "46000"], ("--nx 46000 --ny 46000", "GiB")),
    (["sweep", *SMALL, "--vary", "L0=10:50:1000000000"], ("--vary L0=10:50:1000000000", "GiB")),
])
def test_case8_sizes_refused_before_allocation(work: Path, args: list[str], names: tuple[str, ...]) -> None:
    t0 = time.perf_counter()
    refused(work, *args, "--out", "o", names=names)
    assert time.perf_counter() - t0 < 60


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["device", "fifo", "sparse"])
def test_case8_profiles_that_never_end_refused_at_once(work: Path, kind: str) -> None:
    if kind == "device":
        path, names = "/dev/zero", ("/dev/zero", "device")
    elif kind == "fifo":
        os.mkfifo(work / "pipe.txt")
        path, names = "pipe.txt", ("pipe.txt", "FIFO")
    else:
        with (work / "sparse.txt").open("wb") as f:
            f.truncate(2 * 2**30)
        path, names = "sparse.txt", ("sparse.txt", "MiB")
    t0 = time.perf_counter()
    refused(work, "simulate", "--initial", path, "--nx", "64", "--steps", "1", "--out", "o", names=names, timeout=60)
    assert time.perf_counter() - t0 < 30  # refused from its size, not read (34 s before)


# -- case 9: seeds, broken sweep state, pickled surfaces ------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("args", [
    ["simulate", *SMALL, "--seed", "-1"],
    ["sweep", *SMALL, "--vary", "L0=10:20:2", "--seed", "-1"],
    [*FIT, "--seed", "4294967296"],
    ["speeds", "lab", "--seed", "-1", "--nx", "64", "--device", "cpu"],
])
def test_case9_seeds_outside_numpy_refused(work: Path, args: list[str]) -> None:
    refused(work, *args, "--out", "o", names=("--seed",))


def test_case9_any_nonnegative_seed_numpy_takes_runs(work: Path) -> None:
    done = wbwarp(work, "simulate", *SMALL, "--seed", str(2**40), "--out", "o")
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((work / "o" / "run.json").read_text())["seed"] == 2**40


def test_case9_report_refuses_a_pickled_initial_surface(work: Path) -> None:
    assert main(["simulate", *SMALL, "--out", str(work / "sim")]) == 0
    np.save(work / "sim" / "initial.npy", np.array([{"code": 1}], dtype=object), allow_pickle=True)
    refused(work, "report", "sim", "--device", "cpu", names=("initial.npy", "not a plain numpy array"))


SWEEP = ["sweep", "--nx", "200", "--ny", "2", "--steps", "10", "--device", "cpu", "--quiet", "--chunk", "2",
         "--vary", "L0=15:45:4", "--out", "s"]


@pytest.fixture(scope="module")
def interrupted_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``s.partial/`` of a sweep of 4 members interrupted after its first chunk of 2."""
    folder = tmp_path_factory.mktemp("interrupted")
    cwd = Path.cwd()
    saved = cli_sweep.bar
    try:
        os.chdir(folder)
        cli_sweep.bar = InterruptAfterFirstChunk
        assert main(SWEEP) == 130
    finally:
        cli_sweep.bar = saved
        os.chdir(cwd)
    return folder / "s.partial"


def _partial_in(work: Path, interrupted_sweep: Path) -> Path:
    partial = work / "s.partial"
    shutil.copytree(interrupted_sweep, partial)
    return partial


@pytest.mark.slow
@pytest.mark.parametrize("state, names", [
    ('{"definition": {"grid": ', ("state.json", "broken sweep state")),
    ('{"definition": {}, "wall_s": 1.0, "sessions": 1}', ("state.json", "incomplete sweep state", "rows_sha256")),
])
def test_case9_resume_with_broken_state_refused(work: Path, interrupted_sweep: Path, state: str,
                                                names: tuple[str, ...]) -> None:
    (_partial_in(work, interrupted_sweep) / "state.json").write_text(state)
    refused(work, *SWEEP, "--resume", names=names)


# -- case 10: a profile in mm ------------------------------------------------------------------

def test_case10_profile_in_mm_refused(work: Path) -> None:
    write_profile(work / "mm.txt", (np.arange(300) * 0.001 + 0.2) * 1000)
    refused(work, "simulate", "--initial", "mm.txt", "--nx", "256", "--out", "o", names=("mm.txt", "metres", "mm"))


# -- case 11: PSO options, repeated bounds, negative start lap ---------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("args, names", [
    ([*FIT, "--pso", "c1=nan"], ("--pso", "c1")),
    ([*FIT, "--pso", "c2=-0.3"], ("--pso", "c2", ">= 0")),
    ([*FIT, "--bounds", "b=1:2,b=3:4"], ("--bounds", "b is given twice")),
    ([*SCORE, "--start-lap", "-10"], ("--start-lap -10",)),
])
def test_case11_bad_fit_options_named(work: Path, args: list[str], names: tuple[str, ...]) -> None:
    out = ["--out", "o"] if args[0] == "fit" else []
    assert "--L0" not in refused(work, *args, *out, names=names)


@pytest.mark.parametrize("parse, text, says", [
    ("bounds", "b=1:2,b=3:4", "--bounds b=1:2,b=3:4: b is given twice"),
    ("bounds", "b", "--bounds b: expected NAME=lo:hi"),
    ("bounds", "b=1", "--bounds b=1: expected NAME=lo:hi"),
    ("pso", "c1=0.5,c1=0.6", "--pso c1=0.5,c1=0.6: c1 is given twice"),
    ("pso", "c3=1", "--pso c3=1: expected c1=, c2= or w= followed by a number"),
    ("pso", "w", "--pso w: expected c1=, c2= or w= followed by a number"),
    ("point", "L0=40,L0=50,b=5", "--start L0=40,L0=50,b=5: L0 is given twice"),
    ("point", "L0=40,x=5", "--start x=5: expected NAME=value,... with names among L0, b, D, Q, c"),
    ("point", "L0=forty,b=5", "--start L0=forty: 'forty' is not a number"),
    ("point", "L0=40", "--start L0=40: give a value for every sampled parameter (b missing)"),
])
def test_the_name_value_lists_share_one_grammar(parse: str, text: str, says: str) -> None:
    from wbwarp.cli import syntax
    from wbwarp.errors import InputError

    call = {"bounds": syntax.parse_bounds, "pso": syntax.parse_pso_options,
            "point": lambda t: syntax.parse_point(t, ("L0", "b"))}[parse]
    with pytest.raises(InputError) as err:
        call(text)
    assert err.value.message() == says
    assert syntax.parse_point("b=5, L0=40", ("L0", "b")) == {"b": 5.0, "L0": 40.0}
    assert syntax.parse_pso_options("w=0.5")["w"] == 0.5 and syntax.parse_bounds("") == {}


# -- case 12: --resume validates the whole partial table before computing ------------------------

def _edit_row(partial: Path, member: int, column: str, value: str, update_digest: bool) -> None:
    lines = (partial / "sweep.csv").read_text().split("\n")
    header = lines[0].split(",")
    fields = lines[member + 1].split(",")
    fields[header.index(column)] = value
    lines[member + 1] = ",".join(fields)
    (partial / "sweep.csv").write_text("\n".join(lines))
    if update_digest:
        state = json.loads((partial / "state.json").read_text())
        state["rows_sha256"][member] = row_digest(lines[member + 1])
        (partial / "state.json").write_text(json.dumps(state))


@pytest.mark.slow
@pytest.mark.parametrize("edit, names", [
    (("rms_mm", "0.5", False), ("sweep.csv:3", "member 1", "edited")),  # a metric changed
    (("L0", "16.0", True), ("sweep.csv:2", "L0 is 16.0", "15.0")),      # digest forged too: the grid says no
])
def test_case12_resume_detects_an_edited_row(work: Path, interrupted_sweep: Path, edit: tuple,
                                             names: tuple[str, ...]) -> None:
    column, value, forge = edit
    _edit_row(_partial_in(work, interrupted_sweep), 1 if column == "rms_mm" else 0, column, value, forge)
    refused(work, *SWEEP, "--resume", names=names)


def test_case12_resume_names_the_differing_field(work: Path, interrupted_sweep: Path) -> None:
    _partial_in(work, interrupted_sweep)
    changed = [a if a != "L0=15:45:4" else "L0=15:45:5" for a in SWEEP]
    refused(work, *changed, "--resume", names=("grid.axes[0].count differs", "was 4, now 5"))


def test_case12_resume_with_nothing_to_resume_says_so(work: Path) -> None:
    refused(work, *SWEEP, "--resume", names=("--resume", "nothing to resume", "s.partial"))


# -- case 14: short escaped quotes, --nx, file names --------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("content, names", [
    ("x\tz\n0.0\t1.0\n" + "1" * 10_000_000 + "\n", ("bad.txt:3", "10000000 characters")),
    (b"x\tz\n0.0\t1.0\n\x00\x01\xff\xfe\x1b[2J garbage\n", ("bad.txt:3", "\\x00\\x01")),
    ("x\tz\n0.0\t1e308\n0.001\t1.7e308\n0.002\t1.7e308\n", ("bad.txt", "heights too large")),
])
def test_case14_bad_lines_quoted_short_and_escaped(work: Path, content: str | bytes, names: tuple[str, ...]) -> None:
    path = work / "bad.txt"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    err = refused(work, "simulate", "--initial", "bad.txt", "--nx", "2", "--out", "o", names=names)
    assert len(err) < 300 and err.isascii() and "\x1b" not in err


def test_case14_nx_1_names_nx(work: Path) -> None:
    refused(work, "simulate", "--nx", "1", "--ny", "2", "--steps", "2", "--out", "o", names=("--nx 1",))


def test_case14_symlink_loop_says_so(work: Path) -> None:
    (work / "a.txt").symlink_to("b.txt")
    (work / "b.txt").symlink_to("a.txt")
    refused(work, "simulate", "--initial", "a.txt", "--out", "o", names=("a.txt", "symbolic link loop"))


# -- case 19: the start lap from the file name ---------------------------------------------------

def test_case19_start_lap_from_the_file_name(work: Path) -> None:
    shutil.copy(work / "profile.txt", work / "lap20.txt")
    before = tree(work)
    done = wbwarp(work, "simulate", "--initial", "lap20.txt", "--nx", "256", "--steps", "2", "--quiet",
                  "--device", "cpu", "--out", "o")
    assert done.returncode == 0, done.stderr[-2000:]
    run = json.loads((work / "o" / "run.json").read_text())
    assert run["start_lap"] == 20 and run["start_lap_source"] == "file name lap20.txt"
    assert {k: v for k, v in tree(work).items() if not k.startswith("o")} == before
    done = wbwarp(work, *[a if a != "profile.txt" else "lap20.txt" for a in SCORE])
    assert done.returncode == 0, done.stderr[-2000:]
    score = json.loads(done.stdout)
    assert score["start_lap"] == 20 and score["start_lap_source"] == "file name lap20.txt" and score["steps"] == 10


# -- the checks behind the cases, in-process --------------------------------------------------

def test_jump_limit_is_the_exact_integer_range_of_the_dtype() -> None:
    """Jumps just below 2**24 (float32) / 2**53 (float64) pass, just above are refused."""
    from wbwarp.errors import FieldError
    from wbwarp.params import EXACT_INTEGER, ModelParams, check_representable, reachable_height_mm

    flat = np.zeros((1, 64))
    for dtype, exact in EXACT_INTEGER.items():
        margin = reachable_height_mm(0.0, 0.2, 64, 1) + 64  # b = 1: b*h + the largest x
        check_representable(ModelParams.broadcast(1, L0=exact - margin - 1, b=1.0, Q=0.2), dtype, flat, 10)
        with pytest.raises(FieldError, match="^L0 ") as info:
            check_representable(ModelParams.broadcast(1, L0=exact, b=1.0, Q=0.2), dtype, flat, 10)
        assert info.value.field == "L0"


def test_lap_from_name() -> None:
    from wbwarp.profiles import lap_from_name

    assert [lap_from_name(n) for n in ("laps/lap20.txt", "Vuelta05.txt", "vuelta_80.csv", "LAP3.txt")] == [20, 5, 80, 3]
    assert [lap_from_name(n) for n in ("profile.txt", "lap.txt", "overlap20.txt", "lap20b.txt")] == [None] * 4


def test_first_difference_names_the_field() -> None:
    from wbwarp.studies.workfolder import first_difference

    was = {"grid": {"axes": [{"name": "L0", "count": 4}], "mode": "grid"}, "seed": 0}
    assert first_difference(was, was) is None
    now = {"grid": {"axes": [{"name": "L0", "count": 5}], "mode": "grid"}, "seed": 0}
    assert first_difference(was, now) == ("grid.axes[0].count", 4, 5)
    assert first_difference(was, {**was, "extra": 1}) == ("extra", None, 1)
    longer = {**was, "grid": {**was["grid"], "axes": [*was["grid"]["axes"], {"name": "b"}]}}
    assert first_difference(was, longer) == ("grid.axes[1]", None, {"name": "b"})


def test_excerpt_is_short_and_escaped() -> None:
    from wbwarp.errors import excerpt

    assert excerpt("L0=1:2") == "L0=1:2" and excerpt("b", quote=True) == "'b'"
    long = excerpt("\x1b" + "x" * 10_000)
    assert len(long) < 80 and long.isascii() and "\x1b" not in long and "10001 characters" in long
