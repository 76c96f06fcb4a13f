"""Opening a recording in the Rerun viewer, in a window or served over HTTP.

The viewer is the one bundled with the installed rerun-sdk (``python -m rerun_cli FILE``),
started with Rerun's telemetry and analytics off (:func:`wbwarp.viz.rerun_subprocess_env`).
Its gRPC server listens on ``bind`` (default ``127.0.0.1``, this machine only; Rerun's own
default is every interface), and the path is passed after ``--`` so a file named like an
option stays a file. A viewer that cannot open prints ``Error: ...`` and, in Rerun 0.41,
still exits 0: :func:`run_viewer` returns that line.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

from ..errors import FieldError, InputError
from . import rerun_subprocess_env

DEFAULT_BIND = "127.0.0.1"
DEFAULT_WEB_PORT = 9090


def check_recording(path: Path) -> Path:
    """Return ``path`` if it is an existing ``.rrd`` file; raise :class:`InputError` otherwise."""
    if path.suffix.lower() != ".rrd":
        raise InputError(f"{path}: not a Rerun recording (expected a .rrd file)")
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    return path


def has_display() -> bool:
    """Whether a GUI can open here: always off Linux, else ``DISPLAY`` or ``WAYLAND_DISPLAY``."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_command(path: Path, bind: str = DEFAULT_BIND) -> list[str]:
    """The command that opens ``path`` in the rerun-sdk's bundled viewer, its server on ``bind``."""
    return [sys.executable, "-m", "rerun_cli", "--bind", bind, "--", str(path)]


def web_viewer_command(path: Path, bind: str = DEFAULT_BIND, port: int = DEFAULT_WEB_PORT) -> list[str]:
    """The command that serves ``path`` in Rerun's web viewer (HTTP on ``bind:port``, its gRPC
    proxy on ``bind`` at a free port); ``port`` 0: any free port."""
    if not 0 <= port <= 65535:
        raise FieldError("web_port", port, "must lie in [0, 65535]")
    with socket.socket() as s:
        s.bind((bind if bind not in ("", "0.0.0.0") else "127.0.0.1", 0))
        grpc = s.getsockname()[1]
    serve = ["--serve-web", "--bind", bind, "--web-viewer-port", str(port), "--port", str(grpc)]  # rerun_cli's options
    return [sys.executable, "-m", "rerun_cli", *serve, "--", str(path)]


def run_viewer(command: list[str]) -> tuple[int, str | None]:
    """Run the viewer, passing its stderr through; (exit status, its first ``Error:`` line or None)."""
    error = None
    with subprocess.Popen(command, env=rerun_subprocess_env(), stderr=subprocess.PIPE, text=True,
                          errors="replace") as proc:
        assert proc.stderr is not None
        for line in proc.stderr:
            sys.stderr.write(line)
            if error is None and line.startswith("Error:"):
                error = line.removeprefix("Error:").strip()[:200]
    return proc.returncode, error
