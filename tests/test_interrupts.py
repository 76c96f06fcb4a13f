"""Ctrl-C at many moments of each command's timeline keeps every finished stage (issue 23).

Each trial runs a tiny command in a subprocess and sends SIGINT at a moment named by an
event of its timeline (:mod:`sigint`: process start, work begun, record written) plus a
delay, once or twice 20 ms apart. The fixed cases hit the listed moments (right after
the record, i.e. during the extras and the publication; doubles); the randomized ones
draw event, delay and double press from a fixed seed. :func:`sigint.check_kept` holds
after every trial; the in-process tests check :mod:`wbwarp.interrupts` itself.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import sigint

from wbwarp import interrupts

LAB = Path(os.environ.get("WBWARP_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")) \
    / "ibagon2023" / "density1740_mass1200"
CPU = ["--device", "cpu", "--quiet"]


def _commands(tmp: Path) -> dict[str, tuple[list[str], str]]:
    d = LAB / "2.08ms"
    return {
        "fit": (["fit", "--nx", "64", "--ny", "1", "--steps", "5", "--particles", "4", "--iters", "30", *CPU],
                "fit.json"),
        "speeds": (["speeds", str(LAB), "--speeds", "1.03,2.08", "--method", "pso", "--particles", "3", "--iters", "3",
                    "--nx", "300", *CPU], "speeds.json"),
        "landscape": (["landscape", "--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80", "--x",
                       "L0=4700:4900:20", "--y", "b=40:60:10", "--chunk", "20", "--nx", "300", "--rrd",
                       str(tmp / "o" / "heat.rrd"), *CPU], "landscape.json"),
        "simulate": (["simulate", "--nx", "64", "--ny", "16", "--steps", "400", "--fields", str(tmp / "F.zarr"),
                      "--fields-every", "20", *CPU], "run.json"),
        "validate": (["validate", str(LAB), "--speeds", "0.78", "--objectives", "direct", "--fit", "L0,b", "--nx", "300",
                      "--particles", "2", "--iters", "2", "--seeds", "0,1", *CPU], "validate.json"),
        "posterior": (["posterior", "--nx", "128", "--steps", "30", "--walkers", "4", "--replicas", "6",
                       "--check-repeats", "2", "--max-steps", "40", "--check-every", "5", *CPU], "posterior.json"),
    }


NEEDS_LAB = {"speeds", "landscape", "validate"}
COMMANDS = ("fit", "speeds", "landscape", "simulate", "validate", "posterior")


def _trial(command: str, tmp_path: Path, event: str, delay_s: float, double_s: float | None) -> sigint.Trial:
    if command in NEEDS_LAB and not LAB.is_dir():
        pytest.skip(f"lab data not found at {LAB}")
    argv, record = _commands(tmp_path)[command]
    out = tmp_path / "o"
    trial = sigint.run(argv, out, record, event, delay_s, double_s, cwd=tmp_path)
    sigint.check_kept(trial, out, record)
    if command == "simulate" and (tmp_path / "F.zarr").exists():
        assert out.is_dir(), "a fields store without its run folder"
    if command == "landscape" and out.is_dir():  # the record names the recording if and only if it was written
        named = json.loads((out / record).read_text())["rrd"]
        assert (named is not None) == (out / "heat.rrd").is_file(), (named, os.listdir(out))
    return trial


FIXED = [
    # the record has just been written: the extras (clamp, neighbours, figures) and the publication run now
    ("record", 0.0, None), ("record", 0.0, 0.02),
    # mid-work, a 20 ms double press
    ("work", 0.3, 0.02),
]


@pytest.mark.slow
@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("event,delay_s,double_s", FIXED, ids=lambda v: str(v))
def test_ctrl_c_at_fixed_moments_keeps_finished_work(tmp_path: Path, command: str, event: str, delay_s: float,
                                                     double_s: float | None) -> None:
    trial = _trial(command, tmp_path, event, delay_s, double_s)
    if event == "record":
        assert trial.record_seen and (tmp_path / "o").is_dir()


def _random_moments(count: int) -> list[tuple[str, str, float, float | None]]:
    rng = np.random.default_rng(23)
    out = []
    for command in COMMANDS:
        for _ in range(count):
            out.append((command, str(rng.choice(sigint.EVENTS)), round(float(rng.uniform(0.0, 0.6)), 3),
                        0.02 if rng.random() < 0.5 else None))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("command,event,delay_s,double_s", _random_moments(2), ids=lambda v: str(v))
def test_ctrl_c_at_random_moments_keeps_finished_work(tmp_path: Path, command: str, event: str, delay_s: float,
                                                      double_s: float | None) -> None:
    _trial(command, tmp_path, event, delay_s, double_s)


@pytest.mark.parametrize("install", [True, False], ids=["installed", "python-handler"])
def test_held_defers_the_first_interrupt_to_the_end_of_the_block(install: bool) -> None:
    done = []
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if install:
        interrupts.install()
    interrupts.reset()
    try:
        with pytest.raises(KeyboardInterrupt), interrupts.held():
            os.kill(os.getpid(), signal.SIGINT)
            done.append("after the signal")
        assert done == ["after the signal"] and interrupts.requested()
    finally:
        signal.signal(signal.SIGINT, previous)
        interrupts.reset()


def test_a_second_interrupt_is_ignored_once_the_first_is_handled() -> None:
    previous = signal.getsignal(signal.SIGINT)
    interrupts.install()
    try:
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)  # the second: nothing raised
        saved = "still running"
        assert saved == "still running" and interrupts.requested()
    finally:
        signal.signal(signal.SIGINT, previous)
        interrupts.reset()


BENCH = [sys.executable, "-m", "wbwarp.cli.main", "bench", "--device", "cpu", "--seconds", "0.05", "--fits", "",
         "--landscape", "0", "--peer", "none"]


def _bench_trial(tmp_path: Path, after_row: bool, double_s: float | None) -> tuple[int, str, Path]:
    """Run ``wbwarp bench``; SIGINT once its first step row is printed (or 0.2 s after the start)."""
    out = tmp_path / "b.json"
    proc = subprocess.Popen([*BENCH, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=sigint.env(), cwd=tmp_path)
    if after_row:
        assert proc.stdout is not None
        lines = iter(proc.stdout.readline, "")
        next(line for line in lines if "step configurations" in line)
        next(lines)  # the first configuration's row: a finished measurement
    else:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    if double_s is not None:
        time.sleep(double_s)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=240)
    assert "Traceback" not in err, err
    assert sigint.leftovers(tmp_path) == [], sigint.leftovers(tmp_path)
    return proc.returncode, err, out


@pytest.mark.slow
@pytest.mark.parametrize("double_s", [None, 0.02], ids=["once", "double"])
def test_bench_ctrl_c_keeps_the_measured_rows(tmp_path: Path, double_s: float | None) -> None:
    """A Ctrl-C (or two, 20 ms apart) after the first row: the JSON holds that row, marked interrupted."""
    rc, err, out = _bench_trial(tmp_path, after_row=True, double_s=double_s)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 130 and lines == [f"wbwarp: interrupted; the finished work is kept in {out}"], (rc, err)
    report = json.loads(out.read_text())
    assert report["interrupted"] is True and report["written_by"] == "wbwarp"
    assert len(report["steps"]) >= 1 and report["steps"][0]["site_updates_per_s"] > 0
    assert "steps" not in report["sections"] or len(report["steps"]) > 1
    assert "issue12" in report and "issue21" in report  # the tables of what was measured


def test_bench_ctrl_c_before_any_figure_keeps_nothing(tmp_path: Path) -> None:
    """A Ctrl-C before the first figure: exit 130, no file, no lock, one line saying nothing was kept."""
    rc, err, out = _bench_trial(tmp_path, after_row=False, double_s=None)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc in (130, -signal.SIGINT) and len(lines) == 1 and "nothing" in lines[0], (rc, err)
    assert not out.exists()


FIGURE_HOOK = """
import os, signal, sys
from importlib import import_module
module = import_module(sys.argv[1])
drawn = getattr(module, sys.argv[2])
def draw_after_a_ctrl_c(*args, **kwargs):  # the real figure, with a real SIGINT as it starts
    os.kill(os.getpid(), signal.SIGINT)
    return drawn(*args, **kwargs)
setattr(module, sys.argv[2], draw_after_a_ctrl_c)
from wbwarp.cli.main import main
sys.exit(main(sys.argv[3:]))
"""


@pytest.mark.slow
@pytest.mark.parametrize("command, figure, record, done", [
    ("fit", ("wbwarp.report.fit_figures", "profile_figure"), "fit.json", "wbwarp fit interrupted"),
    ("landscape", ("wbwarp.report.fit_figures", "landscape_figure"), "landscape.json", "wbwarp landscape interrupted"),
    ("speeds", ("wbwarp.report.speeds_figures", "speeds_figure"), "speeds.json", "wbwarp speeds interrupted"),
])
def test_a_ctrl_c_while_the_figures_are_drawn_is_recorded_and_said(tmp_path: Path, command: str,
                                                                   figure: tuple[str, str], record: str,
                                                                   done: str) -> None:
    if not LAB.is_dir():
        pytest.skip(f"lab data not found at {LAB}")
    d = LAB / "2.08ms"
    pair = ["--initial", str(d / "lap05.txt"), "--target", f"{d / 'lap80.txt'}@80"]
    argv = {"fit": ["fit", *pair, "--method", "pso", "--particles", "3", "--iters", "2"],
            "landscape": ["landscape", *pair, "--x", "L0=100:200:3", "--y", "b=40:60:2"],
            "speeds": ["speeds", str(LAB), "--speeds", "2.08", "--method", "pso", "--particles", "3", "--iters", "2"],
            }[command]
    out = tmp_path / "o"
    env = {**os.environ, "PYTHONPATH": str(sigint.ROOT)}
    proc = subprocess.run([sys.executable, "-c", FIGURE_HOOK, *figure, *argv, "--replicas", "1", "--nx", "300", *CPU,
                           "--out", str(out)], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 130 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith(done) and proc.stderr.count("\n") == 1, proc.stderr  # its own done-line
    assert json.loads((out / record).read_text())["interrupted"] is True
    assert not [p for p in out.iterdir() if p.suffix == ".png" and p.name != "cost_history.png"]
    if command == "speeds":
        assert "2.08" in proc.stdout  # the table is printed
