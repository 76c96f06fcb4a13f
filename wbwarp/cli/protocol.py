"""Pieces shared by the prediction-study commands (``validate``, ``joint``).

Both run lockstep swarms with a progress bar into a claimed ``--out`` folder, where the
library writes their rows and ``tables.md`` and stamps their record, which is written here as
``COMMAND.json``; then they print the tables and one done-line.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .. import interrupts
from ..errors import InputError, excerpt
from ..progress import bar
from ..records import invocation
from . import common


def int_list(text: str, option: str) -> list[int]:
    """``"10,20,40"`` -> [10, 20, 40] (``option`` the option's name); refuses text that is not integers
    separated by commas (what the values must satisfy the library checks: :mod:`wbwarp.studies.prediction`)."""
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{option} {excerpt(text)}: expected integers separated by commas") from None


def run_protocol(args: argparse.Namespace, command: str, iterations: int, compute: Callable[[Callable], Any],
                 write: Callable[[Path, Any, float, dict, dict], tuple[str, dict]],
                 summary: Callable[[Any], str]) -> int:
    """Run ``compute(on_iteration)`` into the claimed ``--out`` folder.

    ``write(folder, result, wall_s, options, invocation)`` (the library's ``write_validate`` or
    ``write_joint``) writes the command's files and returns the tables' text and the stamped record,
    written last as ``COMMAND.json`` (``invocation``: what ``wbwarp rerun`` replays); ``summary(result)``
    is the done-line's middle. Exit 0, or 130 when the swarms were interrupted.
    """
    dest = common.output_dir(args, command)
    with dest as tmp:
        progress = bar(iterations, command, "iter", quiet=args.quiet)

        def on_iteration(i: int, best: list[float]) -> None:
            if best:
                progress.set_postfix(best=f"{min(best):.4g}", refresh=False)
            progress.update(i - progress.n)

        t0 = time.perf_counter()
        result = compute(on_iteration)
        wall = time.perf_counter() - t0
        with interrupts.held():  # saving the finished fits: a Ctrl-C now waits for the record
            progress.close()
            text, record = write(tmp, result, wall, common.recorded_options(args), invocation(args, command))
            dest.record(f"{command}.json", record)
    state = "interrupted" if result.interrupted else "done"
    return common.finish(f"wbwarp {command} {state}: {summary(result)}, {result.evaluations} evaluations in "
                         f"{wall:.1f} s; results in {dest.shown}/", result.interrupted, before=(text,))
