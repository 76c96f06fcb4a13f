"""The folder of a running sweep, kept across interruptions so the sweep can resume.

A sweep with ``--out DIR`` works in ``DIR.partial/`` beside it:

- ``sweep.csv``: the header and one row per member done so far, rewritten whole
  (temporary file + rename) after every chunk, so it is never half written;
- ``state.json``: the sweep's definition (every option that shapes the rows), the
  compute wall time so far and the number of sessions.

When the last chunk is done the plots and ``sweep.json`` are written there,
``state.json`` is removed and ``DIR.partial`` is renamed to ``DIR``: the finished
folder appears whole, as every wbwarp output does (the rules of
:class:`wbwarp.output.OutputDir`: the destination is claimed and locked before the
work, and replaced only if it is empty or wbwarp's). After an interruption,
``DIR.partial/sweep.csv`` holds the rows computed; the same command with ``--resume``
checks that the definition is unchanged and continues after the last row.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError, where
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

    @classmethod
    def open(cls, dest: OutputDir, header: str, definition: dict[str, Any], resume: bool) -> WorkFolder:
        """Start ``DIR.partial`` afresh, or with ``resume`` continue the one there (``dest`` claims DIR)."""
        out, overwrite = dest.shown, dest.overwrite
        work = work_path(dest.path)
        if work.exists() and resume:
            return cls._resume(work, dest, header, _plain(definition))
        if os.path.lexists(work) and not overwrite:
            raise InputError(f"--out {out}: an interrupted sweep is in {work} (pass --resume to continue it, "
                             "or --overwrite to start again)")
        if os.path.lexists(work):
            if not work.is_dir() or work.is_symlink() or not is_wbwarp_folder(work):
                raise InputError(f"--out {out}: {work} holds files wbwarp did not write; refusing to replace it "
                                 "(move or delete it yourself)")
            shutil.rmtree(work)
        work.mkdir()
        folder = cls(work, dest, header, _plain(definition), [], 0.0, 1)
        folder.save()
        return folder

    @classmethod
    def _resume(cls, work: Path, dest: OutputDir, header: str, definition: dict[str, Any]) -> WorkFolder:
        state_path, rows_path = work / STATE, work / ROWS
        if not state_path.is_file() or not rows_path.is_file():
            raise InputError(f"--resume: {work} lacks {STATE} or {ROWS} (not an interrupted sweep; use --overwrite)")
        state = json.loads(state_path.read_text())
        for key in sorted(set(definition) | set(state["definition"])):
            was, now = state["definition"].get(key), definition.get(key)
            if was != now:
                raise InputError(f"--resume: {key} differs from the interrupted sweep in {work} "
                                 f"(was {_short(was)}, now {_short(now)})")
        lines = rows_path.read_text().split("\n")
        if lines[0] != header or lines[-1] != "":
            raise InputError(f"{where(rows_path, 1)}: not a sweep table of this version (header differs)")
        rows = lines[1:-1]
        for k, row in enumerate(rows):
            if row.split(",", 1)[0] != str(k):
                raise InputError(f"{where(rows_path, k + 2)}: expected the row of member {k}")
        return cls(work, dest, header, definition, rows, float(state["wall_s"]), int(state["sessions"]) + 1)

    def save(self) -> None:
        """Write the rows and the state, each atomically."""
        tmp = self.path / (ROWS + ".tmp")
        tmp.write_text("\n".join([self.header, *self.rows]) + "\n")
        os.replace(tmp, self.path / ROWS)
        write_record(self.path / STATE, {"definition": self.definition, "wall_s": self.wall_s, "sessions": self.sessions})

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
