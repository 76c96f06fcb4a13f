"""The folder of a running sweep, kept across interruptions so the sweep can resume.

A sweep with ``--out DIR`` works in ``DIR.partial/`` beside it:

- ``sweep.csv``: the header and one row per member done so far, rewritten whole
  (temporary file + rename) after every chunk, so it is never half written;
- ``state.json``: the sweep's definition (every option that shapes the rows), the
  SHA-256 digest of every row written, the compute wall time so far and the number
  of sessions.

When the last chunk is done the plots and ``sweep.json`` are written there,
``state.json`` is removed and ``DIR.partial`` is renamed to ``DIR``: the finished
folder appears whole, as every wbwarp output does. After an interruption,
``DIR.partial/sweep.csv`` holds the rows computed; the same command with ``--resume``
checks, before computing anything, that the definition is unchanged (naming the first
field that differs), that every row is the one the sweep wrote (its digest) and that
the caller's ``check_rows`` accepts them, and continues after the last row. Rows
beyond the digests (written just before a kill, with no state saved after them) are
computed again.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import FieldError, InputError, excerpt, ref, where
from ..input_files import read_regular_file
from ..output import OutputDir, is_wbwarp_folder, write_record

ROWS = "sweep.csv"
STATE = "state.json"


def work_path(out: Path) -> Path:
    """``DIR`` -> ``DIR.partial``."""
    return out.with_name(out.name + ".partial")


def _plain(obj: Any) -> Any:
    """``obj`` as JSON would give it back (tuples become lists, paths strings)."""
    return json.loads(json.dumps(obj, default=str))


def _short(value: Any) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def row_digest(row: str) -> str:
    """Fingerprint of one csv row (SHA-256, 16 hex digits), kept in ``state.json``."""
    return hashlib.sha256(row.encode()).hexdigest()[:16]


def first_difference(was: Any, now: Any, path: str = "") -> tuple[str, Any, Any] | None:
    """The first field (``grid.axes[0].count``) where two JSON values differ, with both values."""
    if isinstance(was, dict) and isinstance(now, dict):
        for key in sorted(set(was) | set(now), key=str):
            found = first_difference(was.get(key), now.get(key), f"{path}.{key}" if path else str(key))
            if found:
                return found
        return None
    if isinstance(was, list) and isinstance(now, list):
        for i in range(max(len(was), len(now))):  # an entry missing on one side is None there
            found = first_difference(was[i] if i < len(was) else None, now[i] if i < len(now) else None,
                                     f"{path}[{i}]")
            if found:
                return found
        return None
    return None if was == now else (path, was, now)


#: Largest state.json read back (its definition lists every axis value), bytes.
MAX_STATE_BYTES = 256 * 2**20
#: Largest sweep.csv read back, bytes.
MAX_ROWS_BYTES = 8 * 2**30


def _read_state(path: Path) -> dict[str, Any]:
    """``state.json`` checked: a definition, one digest per row, the wall time and sessions."""
    try:
        state = json.loads(read_regular_file(path, MAX_STATE_BYTES, "sweep state file"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: broken sweep state ({excerpt(exc, 80)}); use {ref('overwrite')} to start again") from None
    kinds = {"definition": dict, "rows_sha256": list, "wall_s": (int, float), "sessions": int}
    bad = [k for k, t in kinds.items() if not isinstance(state, dict) or not isinstance(state.get(k), t)]
    if bad:
        raise InputError(f"{path}: incomplete sweep state (missing or wrong {', '.join(bad)}); "
                         f"use {ref('overwrite')} to start again")
    if not all(isinstance(d, str) for d in state["rows_sha256"]):
        raise InputError(f"{path}: incomplete sweep state (rows_sha256 must hold strings); use {ref('overwrite')}")
    wall, sessions = state["wall_s"], state["sessions"]
    if isinstance(wall, bool) or not (math.isfinite(wall) and wall >= 0):
        raise InputError(f"{path}: wall_s {wall!r} is not a time (finite, >= 0 s); use {ref('overwrite')} to start again")
    if isinstance(sessions, bool) or sessions < 1:
        raise InputError(f"{path}: sessions {sessions!r} must be >= 1; use {ref('overwrite')} to start again")
    return state


@dataclass
class WorkFolder:
    """Rows done so far (csv lines without newline) and the bookkeeping of ``DIR.partial``."""

    path: Path
    dest: OutputDir
    header: str
    definition: dict[str, Any]
    rows: list[str]
    wall_s: float
    sessions: int
    digests: list[str] = field(default_factory=list)

    @classmethod
    @staticmethod
    def check_resumable(out: Path) -> None:
        """Refuse ``--resume`` when ``DIR.partial`` is absent (before ``DIR`` is claimed)."""
        out = Path(out)
        work = work_path(out)
        if not (work.exists() or work.is_symlink()):
            done = f" (the sweep in {out} is finished)" if (out / "sweep.json").is_file() else ""
            raise FieldError("resume", None, f"nothing to resume, no interrupted sweep in {work}{done}")

    @classmethod
    def open(cls, dest: OutputDir, header: str, definition: dict[str, Any], resume: bool,
             check_rows: Callable[[list[str], Path], None] | None = None) -> WorkFolder:
        """Start ``DIR.partial`` afresh, or with ``resume`` continue the one there (``dest`` claims DIR).

        ``check_rows(rows, csv_path)`` validates resumed rows against the sweep (raising
        :class:`InputError`) before anything is computed.
        """
        out, overwrite = dest.shown, dest.overwrite
        work = work_path(dest.path)
        if resume:
            cls.check_resumable(dest.path)
        if work.exists() and resume:
            return cls._resume(work, dest, header, _plain(definition), check_rows)
        if os.path.lexists(work) and not overwrite:
            raise FieldError("out", out, f"an interrupted sweep is in {work} (pass {ref('resume')} to continue it, "
                             f"or {ref('overwrite')} to start again)")
        if os.path.lexists(work):
            if not work.is_dir() or work.is_symlink() or not is_wbwarp_folder(work):
                raise FieldError("out", out, f"{work} holds files wbwarp did not write; refusing to replace it "
                                 "(move or delete it yourself)")
            shutil.rmtree(work)
        work.mkdir()
        folder = cls(work, dest, header, _plain(definition), [], 0.0, 1)
        folder.save()
        return folder

    @classmethod
    def _resume(cls, work: Path, dest: OutputDir, header: str, definition: dict[str, Any],
                check_rows: Callable[[list[str], Path], None] | None) -> WorkFolder:
        state_path, rows_path = work / STATE, work / ROWS
        if not state_path.is_file() or not rows_path.is_file():
            raise FieldError("resume", None, f"{work} lacks {STATE} or {ROWS} (not an interrupted sweep; use {ref('overwrite')})")
        state = _read_state(state_path)
        diff = first_difference(state["definition"], definition)
        if diff:
            key, was, now = diff
            raise FieldError("resume", None, f"{key} differs from the interrupted sweep in {work} "
                             f"(was {_short(was)}, now {_short(now)})")
        text = read_regular_file(rows_path, MAX_ROWS_BYTES, "sweep table").decode(errors="replace")
        lines = text.split("\n")
        if lines[0] != header or lines[-1] != "":
            raise InputError(f"{where(rows_path, 1)}: not a sweep table of this version (header differs)")
        digests = state["rows_sha256"]
        rows = lines[1:-1]
        if len(rows) < len(digests):
            raise InputError(f"{rows_path}: {len(rows)} rows, but the sweep wrote {len(digests)} "
                             f"(rows removed?); use {ref('overwrite')} to start again")
        rows = rows[: len(digests)]  # rows after the last saved state are computed again
        for k, (row, digest) in enumerate(zip(rows, digests)):
            if row_digest(row) != digest:
                raise InputError(f"{where(rows_path, k + 2)}: the row of member {k} is not the one the sweep "
                                 f"wrote (edited?): {excerpt(row, 60)}; use {ref('overwrite')} to start again")
        if check_rows is not None:
            check_rows(rows, rows_path)
        return cls(work, dest, header, definition, rows, float(state["wall_s"]), int(state["sessions"]) + 1,
                   list(digests))

    def save(self) -> None:
        """Write the rows and then the state (with the rows' digests), each atomically."""
        tmp = self.path / (ROWS + ".tmp")
        tmp.write_text("\n".join([self.header, *self.rows]) + "\n")
        os.replace(tmp, self.path / ROWS)
        self.digests.extend(row_digest(r) for r in self.rows[len(self.digests):])
        write_record(self.path / STATE, {"definition": self.definition, "rows_sha256": self.digests,
                                         "wall_s": self.wall_s, "sessions": self.sessions})

    def add(self, rows: list[str], wall_s: float) -> None:
        """Keep the rows of one more chunk, and the seconds it took."""
        self.rows.extend(rows)
        self.wall_s += wall_s
        self.save()

    def finish(self) -> None:
        """Drop the state and put the folder in place of DIR (old aside, new in, old deleted)."""
        (self.path / STATE).unlink()
        try:
            self.dest.publish(self.path)
        finally:
            self.dest.release()
