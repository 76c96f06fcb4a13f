"""``wbwarp view FILE.rrd``: open a recording in the Rerun viewer.

The viewer is the one bundled with the installed rerun-sdk (``python -m rerun_cli FILE``),
started with Rerun's telemetry and analytics off (:func:`wbwarp.viz.rerun_subprocess_env`).
The viewer's gRPC server listens on ``--bind`` (default ``127.0.0.1``, this machine only;
Rerun's own default is every interface), and the path is passed after ``--`` so a file
named like an option stays a file. On Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY`` (a
headless GPU box) it prints how to open the file on another machine and exits with
status 2; ``--web`` serves Rerun's web viewer over HTTP instead (on ``--bind``, default
127.0.0.1, port ``--web-port``), for a browser here or through an SSH tunnel. A viewer that cannot open (it prints ``Error: ...`` and, in Rerun 0.41, still
exits 0) is reported on one line and gives status 1.
"""

from __future__ import annotations

import argparse
import os
import shlex
import socket
import subprocess
import sys
from pathlib import Path

from ..errors import InputError
from ..viz import rerun_subprocess_env

NO_DISPLAY_STATUS = 2
VIEWER_FAILED_STATUS = 1
DEFAULT_BIND = "127.0.0.1"
DEFAULT_WEB_PORT = 9090


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``view``."""
    parser = subparsers.add_parser(
        "view",
        help="open a .rrd recording in the Rerun viewer",
        description="Open a recording written by `simulate` or `fit` in the Rerun viewer.",
    )
    parser.add_argument("file", type=Path, metavar="FILE.rrd", help="the recording to open")
    parser.add_argument("--bind", default=DEFAULT_BIND, metavar="ADDRESS",
                        help=f"address the viewer's servers listen on (default {DEFAULT_BIND}: this machine only; "
                        "0.0.0.0 for every interface)")
    parser.add_argument("--web", action="store_true",
                        help="serve Rerun's web viewer over HTTP instead of opening a window (for a machine without "
                             "a display: open the printed address in a browser, through `ssh -L PORT:127.0.0.1:PORT` "
                             "from another machine); Ctrl-C stops it")
    parser.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT, metavar="PORT",
                        help=f"port of the web viewer (default {DEFAULT_WEB_PORT}; 0: any free port)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Start the viewer on ``args.file``; 0 when it ran, 2 without a display, 1 when it failed."""
    from ..extras import require

    require("viz", "wbwarp view", ("rerun",))
    path = check_recording(args.file)
    if args.web:
        if not 0 <= args.web_port <= 65535:
            raise InputError(f"--web-port {args.web_port}: must lie in [0, 65535]")
        print(f"wbwarp view: serving {path} in Rerun's web viewer on {args.bind} (the address follows; "
              f"Ctrl-C stops it)", file=sys.stderr)
        status, error = run_viewer(web_viewer_command(path, args.bind, args.web_port))
        if error is not None:
            print(f"wbwarp: the web viewer could not serve {path}: {error}", file=sys.stderr)
            return VIEWER_FAILED_STATUS
        return status
    if not has_display():
        print(f"wbwarp: {no_display_message(path)}", file=sys.stderr)
        return NO_DISPLAY_STATUS
    status, error = run_viewer(viewer_command(path, args.bind))
    if status != 0 or error:
        print(f"wbwarp: error: the Rerun viewer could not open {path}: {error or f'exit status {status}'}",
              file=sys.stderr)
        return VIEWER_FAILED_STATUS
    return 0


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


def no_display_message(path: Path) -> str:
    """One line telling how to open ``path`` on a machine with a display."""
    remote = shlex.quote(f"{socket.gethostname()}:{path.resolve()}")
    return (
        f"no display here: copy {path} to a machine with a display (scp {remote} .) "
        f"and run `rerun {shlex.quote(path.name)}` there (pip install rerun-sdk), or serve it from here with "
        f"`wbwarp view --web {shlex.quote(str(path))}`"
    )


def web_viewer_command(path: Path, bind: str = DEFAULT_BIND, port: int = DEFAULT_WEB_PORT) -> list[str]:
    """The command that serves ``path`` in Rerun's web viewer (HTTP on ``bind:port``, its gRPC
    proxy on ``bind`` at a free port)."""
    with socket.socket() as s:
        s.bind((bind if bind not in ("", "0.0.0.0") else "127.0.0.1", 0))
        grpc = s.getsockname()[1]
    return [sys.executable, "-m", "rerun_cli", "--serve-web", "--bind", bind, "--web-viewer-port", str(port),
            "--port", str(grpc), "--", str(path)]


def viewer_command(path: Path, bind: str = DEFAULT_BIND) -> list[str]:
    """The command that opens ``path`` in the rerun-sdk's bundled viewer, its server on ``bind``."""
    return [sys.executable, "-m", "rerun_cli", "--bind", bind, "--", str(path)]
