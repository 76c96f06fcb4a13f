"""What a report holds while it is built: its figures (file, caption) and notes.

Every page builder (:mod:`.run_pages`, :mod:`.prediction_pages`) adds to one
:class:`Report` with :func:`add_figure`; :mod:`.html_page` and :mod:`.build` read it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.figure import Figure

from ..records import RunRecord
from .sources import StudyRecord


@dataclass
class Report:
    """What a report shows: (file, caption) per figure, notes on what was left out, and its recording."""

    kind: str
    record: RunRecord | StudyRecord
    figures: list[tuple[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    recording: str | None = None
    """What the recording of the stored fields holds and where (None: none was asked for)."""


def add_figure(fig: Figure, out: Path, name: str, caption: str, report: Report) -> None:
    """Save ``fig`` as ``out/name`` (PNG) and list it in ``report`` with its caption."""
    fig.savefig(out / name)
    report.figures.append((name, caption))
