"""What the prediction studies (``validate``, ``joint``) share: their lists of laps and seeds checked,
and their output folder's tables and record.

Both fit lockstep swarms once per seed and write their rows, a ``tables.md`` and a record
that :mod:`wbwarp.records` reads back (and ``wbwarp rerun`` replays).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..defaults import check_coefficients, check_swarm
from ..errors import FieldError, excerpt

SEED_MAX = 2**32 - 1
"""The largest seed the PSO's random generator (numpy's legacy global one) takes."""


def distinct_ints(field: str, values: Sequence[int]) -> list[int]:
    """``values`` (laps, seeds) as a list: at least one, none twice; the error names ``field``."""
    values = [int(v) for v in values]
    if not values or len(set(values)) != len(values):
        raise FieldError(field, excerpt(",".join(map(str, values))) if values else None,
                         "give at least one value, none twice")
    return values


def check_seeds(seeds: Sequence[int]) -> list[int]:
    """The swarms' seeds: distinct (:func:`distinct_ints`), each in 0 .. :data:`SEED_MAX`, checked before any work."""
    seeds = distinct_ints("seeds", seeds)
    for seed in seeds:
        if not 0 <= seed <= SEED_MAX:
            raise FieldError("seeds", excerpt(",".join(map(str, seeds))),
                             f"seed {seed} must lie in 0 .. 2**32 - 1 (the PSO's random generator)")
    return seeds


def check_swarms(particles: int, iters: int, pso: dict[str, float], seeds: Sequence[int]) -> list[int]:
    """The swarms of a prediction study: ``particles`` x ``iters``, the coefficients ``pso`` (c1, c2, w)
    and the ``seeds``, one swarm per seed (returned as :func:`check_seeds` does)."""
    check_swarm(particles, iters)
    check_coefficients(pso)
    return check_seeds(seeds)


def write_tables_and_record(folder: Path, tables: str, record: dict[str, Any], evaluations: int, wall_s: float,
                            invocation: dict[str, Any] | None) -> dict[str, Any]:
    """``tables.md`` into ``folder``; ``record`` with what every record adds: the package versions,
    ``evaluations``, the wall time ``wall_s`` (s) of the fits and scoring, the schema version and the
    ``invocation`` (the command line's, which ``wbwarp rerun`` replays; None from Python)."""
    from ..records import SCHEMA_VERSION, versions

    (folder / "tables.md").write_text(tables)
    return record | {"versions": versions(), "evaluations": evaluations, "wall_s": wall_s,
                     "schema_version": SCHEMA_VERSION, "invocation": invocation}
