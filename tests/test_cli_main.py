"""The ``wbwarp`` entry point: default command, usage of unknown options, light ``--help``, Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wbwarp.cli.main import COMMANDS, main, with_default_command

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("warp", "matplotlib", "rerun", "pyswarms", "scipy", "pyfftw")


def _env() -> dict[str, str]:
    return os.environ | {"PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def test_options_alone_run_the_default_command() -> None:
    assert with_default_command([]) == ["simulate"]
    assert with_default_command(["--out", "x"]) == ["simulate", "--out", "x"]
    assert with_default_command(["--quiet"]) == ["simulate", "--quiet"]
    assert with_default_command(["--help"]) == ["--help"]
    assert with_default_command(["fit", "--quiet"]) == ["fit", "--quiet"]


def test_bare_out_and_quiet_run_simulate(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["--out", str(tmp_path / "o"), "--quiet", "--nx", "64", "--ny", "2", "--steps", "3"]) == 0
    assert (tmp_path / "o" / "run.json").is_file()
    assert str(tmp_path / "o") in capsys.readouterr().out


def test_unknown_option_shows_the_command_usage(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["fit", "--no-such-option", "1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: wbwarp fit ") and "unrecognized arguments: --no-such-option 1" in err


def test_speeds_help_names_only_its_own_options(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["speeds", "--help"])
    said = capsys.readouterr().out
    said = " ".join(said.split())
    assert "--initial" not in said, said[max(0, said.find("--initial") - 200):]
    assert "4808.85, the thesis's" in said


def test_library_field_errors_name_the_option(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    assert main(["simulate", "--nx", "64", "--ny", "4", "--cut-row", "9", "--out", str(tmp_path / "o")]) == 2
    assert "wbwarp: error: --cut-row 9: must lie in [0, 3]" in capsys.readouterr().err
    assert main(["simulate", "--steps", "-1", "--out", str(tmp_path / "o")]) == 2
    assert "wbwarp: error: --steps -1: must be >= 0" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("argv", [["--help"], *([c, "--help"] for c in COMMANDS)], ids=lambda a: " ".join(a))
def test_help_imports_no_heavy_package(argv: list[str]) -> None:
    code = ("import sys, runpy\nsys.argv = ['wbwarp', *sys.argv[1:]]\n"
            "try:\n    runpy.run_module('wbwarp.cli.main', run_name='__main__')\nexcept SystemExit:\n    pass\n"
            f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})), file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, env=_env(), timeout=60)
    assert "usage: wbwarp" in proc.stdout
    assert proc.stderr.strip().splitlines()[-1] == "[]", proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [0.05, 0.4, 1.0])
def test_ctrl_c_while_importing_exits_130_with_one_line(tmp_path: Path, delay_s: float) -> None:
    """SIGINT at a few moments of the start (argument parsing, command imports, Warp's import).

    The child is the console script's body (``from wbwarp.cli.main import main``) after a
    marker line, so the signal never lands in the interpreter's own start-up (site
    initialisation), which no program can handle.
    """
    script = ("import sys\nprint('started', file=sys.stderr, flush=True)\nfrom wbwarp.cli.main import main\n"
              "sys.exit(main())\n")
    proc = subprocess.Popen([sys.executable, "-c", script, "simulate", "--steps", "1000000", "--quiet",
                             "--out", str(tmp_path / "o")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=_env(), cwd=tmp_path)
    assert proc.stderr.readline().strip() == "started"
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert "Traceback" not in err, err
    assert proc.returncode == 130, (proc.returncode, err)
    assert [ln for ln in err.splitlines() if ln.strip()] == ["wbwarp: interrupted; nothing was finished, nothing kept"] or (
        len([ln for ln in err.splitlines() if ln.strip()]) == 1 and err.startswith("wbwarp simulate interrupted")), err
    assert not (tmp_path / "o").exists() or (tmp_path / "o" / "run.json").is_file()


def test_version_and_python_m_wbwarp() -> None:
    from wbwarp import __version__

    for argv in (["-m", "wbwarp", "--version"], ["-m", "wbwarp.cli.main", "-V"]):
        proc = subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=_env(), timeout=60)
        assert proc.returncode == 0 and proc.stdout == f"wbwarp {__version__}\n", proc
    proc = subprocess.run([sys.executable, "-m", "wbwarp", "simulate", "--help"], capture_output=True, text=True,
                          env=_env(), timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith("usage: wbwarp simulate")


def test_importing_wbwarp_changes_neither_the_environment_nor_logging() -> None:
    """No $LOG_CFG left set, the root and Dask loggers as they were (distributed, imported
    first, sets its own level itself; pyswarms's logger is set to WARNING by its config)."""
    code = ("import logging, os, distributed\nbefore = ({k: v for k, v in os.environ.items()}, "
            "{n: logging.getLogger(n).level for n in ('', 'distributed', 'distributed.batched')})\n"
            "import wbwarp, wbwarp.fit.pso, wbwarp.fit.lockstep, wbwarp.studies.cluster, wbwarp.cli.main\n"
            "after = (dict(os.environ), {n: logging.getLogger(n).level for n in ('', 'distributed', "
            "'distributed.batched')})\n"
            "print(before == after, logging.getLogger().handlers)")
    env = {k: v for k, v in _env().items() if k != "LOG_CFG"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "True []"


def test_progress_in_a_log_is_plain_lines(monkeypatch: pytest.MonkeyPatch) -> None:
    import io

    from wbwarp import progress

    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    p = progress.bar(10, "sweep", "member")
    assert isinstance(p, progress.LogProgress)
    p.interval_s = 0.0
    p.update(4)
    p.set_postfix(best="1.5")
    p.update(6)
    p.close()
    assert log.getvalue() == "sweep: 4/10 member (40 %)\nsweep: 10/10 member (100 %), best=1.5\n"
    quiet = progress.bar(10, "sweep", "member", quiet=True)
    quiet.update(3)
    quiet.close()
    assert log.getvalue().count("\n") == 2
    with progress.bar(2, "posterior", "step") as p:  # tqdm's ways to set the postfix: a dict first, then names
        p.interval_s = 0.0
        p.set_postfix({"accept": "0.25", "rhat": "1.2"}, refresh=False, ess="40")
        p.update(1)
    assert log.getvalue().endswith("posterior: 1/2 step (50 %), accept=0.25, rhat=1.2, ess=40\n")
