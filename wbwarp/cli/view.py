"""``wbwarp view FILE.rrd``: open a recording in the Rerun viewer (:mod:`wbwarp.viz.viewer`).

On Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY`` (a headless GPU box) it prints how to
open the file on another machine and exits with status 2; ``--web`` serves Rerun's web
viewer over HTTP instead (on ``--bind``, default 127.0.0.1, port ``--web-port``), for a
browser here or through an SSH tunnel. A viewer that cannot open is reported on one line
and gives status 1.
"""

from __future__ import annotations

import argparse
import shlex
import socket
import sys
from pathlib import Path

from ..viz.viewer import (
    DEFAULT_BIND,
    DEFAULT_WEB_PORT,
    check_recording,
    has_display,
    run_viewer,
    viewer_command,
)
from .options import command

NO_DISPLAY_STATUS = 2
VIEWER_FAILED_STATUS = 1


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``view``."""
    parser = command(subparsers, "view", run, help="open a .rrd recording in the Rerun viewer",
                     description="Open a recording written by `simulate` or `fit` in the Rerun viewer.")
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


def run(args: argparse.Namespace) -> int:
    """Start the viewer on ``args.file``; 0 when it ran, 2 without a display, 1 when it failed."""
    from ..extras import require
    from ..viz.viewer import web_viewer_command

    require("viz", "wbwarp view", ("rerun",))
    path = check_recording(args.file)
    if args.web:
        web = web_viewer_command(path, args.bind, args.web_port)
        print(f"wbwarp view: serving {path} in Rerun's web viewer on {args.bind} (the address follows; "
              f"Ctrl-C stops it)", file=sys.stderr)
        status, error = run_viewer(web)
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


def no_display_message(path: Path) -> str:
    """One line telling how to open ``path`` on a machine with a display, or to serve it from here."""
    remote = shlex.quote(f"{socket.gethostname()}:{path.resolve()}")
    return (f"no display here: copy {path} to a machine with a display (scp {remote} .) and run "
            f"`rerun {shlex.quote(path.name)}` there (pip install rerun-sdk), or serve it from here with "
            f"`wbwarp view --web {shlex.quote(str(path))}`")
