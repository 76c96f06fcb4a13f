"""Sending Ctrl-C (SIGINT) to a ``wbwarp`` subprocess at moments of its timeline, and what must hold after.

A moment is an *event* seen in the file system plus a delay: ``start`` (the process was
started), ``work`` (its hidden ``.OUT.tmp-*`` folder exists: the work has begun) or
``record`` (the command's record exists in that folder: its result is finished). The
watcher polls every millisecond, so "the record existed before the signal was sent" is
a fact the checks can rely on. A trial sends one SIGINT, or two 20 ms apart.

:func:`check_kept` states the guarantee: no traceback, exit status 0 or 130 (or death by SIGINT, which the shell
reports as 130, see :func:`check_kept`), exactly one
line on stderr at 130 saying what was kept, no lock or temporary left beside the output,
a published folder holds its record and nothing unfinished, and once the record existed
the folder is published.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EVENTS = ("start", "work", "record")


@dataclass
class Trial:
    """One run: exit status, stdout, stderr, and whether the record existed when the first signal went."""

    returncode: int
    out: str
    err: str
    record_seen: bool
    signalled: bool


def env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "RERUN_TELEMETRY_ENABLED": "false", "WARP_CACHE_PATH":
            os.environ.get("WARP_CACHE_PATH", str(Path.home() / ".cache" / "warp"))}


def _tmp_folders(out: Path) -> list[Path]:
    try:
        return [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.tmp-") and p.is_dir()]
    except OSError:
        return []


def _seen(event: str, out: Path, record: str) -> bool:
    if event == "start":
        return True
    folders = [*_tmp_folders(out), out.with_name(out.name + ".partial")]  # a sweep works in OUT.partial
    if event == "work":
        return any(f.is_dir() for f in folders) or out.exists()
    return any((f / record).exists() for f in folders) or (out / record).exists()


def run(argv: list[str], out: Path, record: str, event: str = "start", delay_s: float = 0.0,
        double_s: float | None = None, timeout_s: float = 240.0, cwd: Path | None = None) -> Trial:
    """Run ``wbwarp ARGV --out OUT`` and send SIGINT ``delay_s`` after ``event`` (a second one
    ``double_s`` later); no signal when the process ends first."""
    proc = subprocess.Popen([sys.executable, "-m", "wbwarp.cli.main", *argv, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(), cwd=cwd or out.parent)
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None and not _seen(event, out, record) and time.monotonic() < deadline:
        time.sleep(0.001)
    record_seen = False
    signalled = False
    if proc.poll() is None:
        time.sleep(delay_s)
        record_seen = _seen("record", out, record)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            signalled = True
            if double_s is not None:
                time.sleep(double_s)
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
    return Trial(proc.returncode, stdout, stderr, record_seen, signalled)


def leftovers(folder: Path) -> list[str]:
    """Hidden temporaries and locks wbwarp leaves beside its outputs (none may remain)."""
    marks = (".tmp-", ".old-", ".lock", ".part")
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") and any(m in p.name for m in marks))


def check_kept(trial: Trial, out: Path, record: str) -> None:
    """The interrupt guarantee (see the module docstring) for one trial."""
    where = f"rc {trial.returncode}, record seen {trial.record_seen}; stderr: {trial.err[-800:]}"
    assert "Traceback" not in trial.err and "Exception ignored" not in trial.err, where
    # -SIGINT: CPython ends so (re-raising SIGINT on itself at exit, which shells report as 130 too) when
    # the interrupt landed in code an extension ran through PyRun_String while importing; the line still comes.
    assert trial.returncode in (0, 130, -signal.SIGINT), where
    assert leftovers(out.parent) == [], (leftovers(out.parent), where)
    if out.exists():
        names = os.listdir(out)
        assert record in names and ".wbwarp-unfinished" not in names, (names, where)
        assert json.loads((out / record).read_text())["written_by"] == "wbwarp"
    if trial.returncode == 0:
        assert out.is_dir(), where
    if trial.record_seen:
        assert out.is_dir(), f"the record existed, but nothing was kept: {where}"
    if trial.returncode in (130, -signal.SIGINT):
        lines = [ln for ln in trial.err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "interrupted" in lines[0], where
        if "nothing was finished" in lines[0]:
            assert not out.exists(), where
        else:
            assert out.is_dir(), where
