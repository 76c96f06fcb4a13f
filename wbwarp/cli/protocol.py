"""Pieces shared by the prediction-study commands (``validate``, ``joint``).

Both run lockstep swarms with a progress bar into a claimed ``--out`` folder, write
their rows as CSV, a ``tables.md`` and a marked record, then print the tables and one
done-line.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .. import interrupts
from ..errors import InputError, excerpt
from ..progress import bar
from ..records import SCHEMA_VERSION, invocation, versions
from . import common


def int_list(text: str, option: str) -> list[int]:
    """``"10,20,40"`` -> [10, 20, 40]; refuses non-integers, an empty list and repeats."""
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{option} {text}: expected integers separated by commas") from None
    if not values or len(set(values)) != len(values):
        raise InputError(f"{option} {text}: give at least one value, none twice")
    return values


def seed_list(text: str) -> list[int]:
    """``--seeds 0,1,2``: distinct seeds the PSO's generator takes (0 .. 2**32 - 1), checked before any work."""
    seeds = int_list(text, "--seeds")
    for seed in seeds:
        if not 0 <= seed <= 2**32 - 1:
            raise InputError(f"--seeds {excerpt(text)}: seed {seed} must lie in 0 .. 2**32 - 1 (the PSO's random generator)")
    return seeds


def run_protocol(args: argparse.Namespace, command: str, iterations: int, compute: Callable[[Callable], Any],
                 write: Callable[[Path, Any, float], tuple[str, dict]], summary: Callable[[Any], str]) -> int:
    """Run ``compute(on_iteration)`` into the claimed ``--out`` folder.

    ``write(folder, result, wall_s)`` writes the command's files and returns the tables'
    text and the record (written last, as ``COMMAND.json``, with the package versions,
    evaluations, wall time, ``schema_version`` and ``invocation`` added: ``wbwarp rerun`` replays it); ``summary(result)`` is the
    done-line's middle. Exit 0, or 130 when the swarms were interrupted.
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
            text, record = write(tmp, result, wall)
            (tmp / "tables.md").write_text(text)
            record |= {"versions": versions(), "evaluations": result.evaluations, "wall_s": wall,
                       "schema_version": SCHEMA_VERSION, "invocation": invocation(args, command)}
            dest.record(f"{command}.json", record)
    print(text)
    state = "interrupted" if result.interrupted else "done"
    print(f"wbwarp {command} {state}: {summary(result)}, {result.evaluations} evaluations in {wall:.1f} s; "
          f"results in {dest.shown}/", file=sys.stderr if result.interrupted else sys.stdout)
    return 130 if result.interrupted else 0
