"""``wbwarp view``: refuses bad files, explains itself on a headless machine."""

from __future__ import annotations

import argparse
import importlib.metadata
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wbwarp.cli import view
from wbwarp.cli.main import main
from wbwarp.errors import InputError
from wbwarp.viz import Recorder, rerun_subprocess_env
from wbwarp.viz.viewer import DEFAULT_BIND, has_display, viewer_command


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    path = tmp_path / "run.rrd"
    with Recorder(path) as rec:
        rec.log_surface_frame(0, np.ones((1, 4, 8)), cut_row=0)
    return path


@pytest.fixture
def headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


def test_without_a_display_it_says_how_to_view_elsewhere(
    recording: Path, headless: None, capsys: pytest.CaptureFixture[str]
) -> None:
    status = view.run(argparse.Namespace(file=recording, bind=DEFAULT_BIND, web=False, web_port=0))
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith("wbwarp: no display here")
    assert "scp " in err and str(recording.resolve()) in err and "rerun run.rrd" in err


def test_the_command_line_reaches_the_same_message(
    recording: Path, headless: None, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["view", str(recording)]) == 2
    assert "no display here" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["missing.rrd", "run.txt"])
def test_missing_or_foreign_files_are_input_errors(tmp_path: Path, name: str) -> None:
    (tmp_path / "run.txt").write_text("not a recording")
    with pytest.raises(InputError, match=name):
        view.run(argparse.Namespace(file=tmp_path / name, bind=DEFAULT_BIND))


def test_display_detection(monkeypatch: pytest.MonkeyPatch, headless: None) -> None:
    assert not has_display()
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert has_display()


@pytest.mark.slow
def test_viewer_entry_point_is_the_bundled_rerun(recording: Path) -> None:
    command = viewer_command(recording)
    assert command[:3] == [sys.executable, "-m", "rerun_cli"] and command[-2:] == ["--", str(recording)]
    assert command[command.index("--bind") + 1] == "127.0.0.1"
    version = subprocess.run(
        [*command[:3], "--version"], env=rerun_subprocess_env(), capture_output=True, text=True, timeout=60
    )
    installed = importlib.metadata.version("rerun-sdk")  # the viewer is the one the installed SDK bundles
    assert version.returncode == 0 and f"rerun-cli {installed}" in version.stdout, version.stdout


@pytest.mark.slow
def test_web_viewer_serves_the_recording_on_this_machine_only(recording: Path, tmp_path: Path) -> None:
    """``--web``: Rerun's web viewer answers over HTTP, every socket bound to 127.0.0.1."""
    import os
    import signal
    import socket
    import time
    import urllib.request

    import psutil

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.Popen([sys.executable, "-m", "wbwarp.cli.main", "view", "--web", "--web-port", str(port),
                             str(recording)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as page:
                    assert page.status == 200
                break
            except OSError:
                assert time.monotonic() < deadline, "the web viewer did not answer"
                time.sleep(0.3)
        tree = [psutil.Process(proc.pid), *psutil.Process(proc.pid).children(recursive=True)]
        listening = [c.laddr for p in tree for c in p.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]
        assert port in {a.port for a in listening} and {a.ip for a in listening} == {"127.0.0.1"}
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=20)
