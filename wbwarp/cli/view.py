"""``wbwarp view FILE.rrd``: open a recording in the Rerun viewer.

The viewer is the one bundled with the installed rerun-sdk (``python -m rerun_cli FILE``),
started with Rerun's telemetry and analytics off (:func:`wbwarp.viz.rerun_subprocess_env`).
On Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY`` (a headless GPU box) it prints how to
open the file on another machine and exits with status 2.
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


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``view``."""
    parser = subparsers.add_parser(
        "view",
        help="open a .rrd recording in the Rerun viewer",
        description="Open a recording written by `simulate` or `fit` in the Rerun viewer.",
    )
    parser.add_argument("file", type=Path, metavar="FILE.rrd", help="the recording to open")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Start the viewer on ``args.file`` and return its exit status (2 without a display)."""
    path = check_recording(args.file)
    if not has_display():
        print(f"wbwarp: {no_display_message(path)}", file=sys.stderr)
        return NO_DISPLAY_STATUS
    return subprocess.call(viewer_command(path), env=rerun_subprocess_env())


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
        f"and run `rerun {shlex.quote(path.name)}` there (pip install rerun-sdk)"
    )


def viewer_command(path: Path) -> list[str]:
    """The command that opens ``path`` in the rerun-sdk's bundled viewer."""
    return [sys.executable, "-m", "rerun_cli", str(path)]
