"""``wbwarp report DIR``: the report of an output folder, a few PNG figures and one ``report.html``.

The folder's kind and record come from :mod:`.sources`; the figures of each kind from
:data:`BUILDERS` (:mod:`.run_pages`: simulate, fit, sweep; :mod:`.prediction_pages`:
validate, joint); the page from :mod:`.html_page`. The report goes to ``DIR/report/``
(written under a temporary name and renamed when complete, replacing an earlier report
that wbwarp wrote, unless that one holds figures the new one lacks: then the new one is
refused and the earlier one kept). ``DIR/report/report.json`` lists the figures and
notes. Records store absolute paths, so a report can be made from any directory.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import matplotlib

from ..errors import FieldError, InputError, excerpt, ref
from ..output import OutputDir, is_marked_json, write_record
from .contents import Report
from .html_page import render_html
from .prediction_pages import joint_report, validate_report
from .run_figures import STYLE
from .run_pages import fields_part, fit_report, simulate_report, sweep_report
from .sources import detect, fields_store

REPORT_RECORD = "report.json"
"""The report folder's record: its figures and notes (and wbwarp's marker)."""

BUILDERS: dict[str, Callable[[Path, Report, Path, str], None]] = {
    "simulate": simulate_report, "fit": fit_report, "sweep": sweep_report, "validate": validate_report,
    "joint": joint_report}
"""Kind of output folder -> the builder that adds its figures and notes: (folder, report, out, device)."""


def earlier_figures(folder: Path) -> set[str]:
    """The figures of the report wbwarp wrote in ``folder`` before (empty if none)."""
    path = Path(folder) / REPORT_RECORD
    if not is_marked_json(path):
        return set()
    return {str(name) for name in json.loads(path.read_text()).get("figures", [])}


def build_report(folder: Path, device: str = "auto", fields: Path | None = None, window: str | None = None,
                 rrd: Path | None = None) -> Report:
    """Write ``folder/report/`` (figures, ``report.html``, ``report.json``) and return what it holds.

    A simulate folder's report adds ``fields.png`` from its ``--fields`` store (or ``fields``),
    within ``window`` (``x=LO:HI,y=LO:HI`` mm); ``rrd``: also a Rerun recording of the stored fields
    in the window at full resolution, a new ``.rrd`` file (:attr:`Report.recording` says what it holds).
    A file of ``folder`` that is not as wbwarp wrote it is an :class:`~wbwarp.errors.InputError`.
    """
    folder = Path(folder)
    if rrd is not None:
        from .fields_view import check_new_recording

        check_new_recording(Path(rrd))
    try:
        return _build(folder, device, fields, window, rrd)
    except InputError:
        raise
    except (ValueError, KeyError, TypeError, IndexError, RuntimeError, UnicodeError) as exc:  # a tampered file
        raise InputError(f"{folder}: a file in it is not as wbwarp wrote it, the report cannot be drawn "
                         f"({type(exc).__name__}: {excerpt(exc, 100)})") from None


def _build(folder: Path, device: str, fields: Path | None, window: str | None, rrd: Path | None) -> Report:
    kind, record = detect(folder, BUILDERS)
    report = Report(kind, record)
    store = fields_store(record, fields) if kind == "simulate" else None
    if fields is not None and kind != "simulate":
        raise FieldError("fields", None, f"only for simulate folders ({folder} is a {kind} folder)")
    if rrd is not None and store is None:
        raise FieldError("rrd", None, f"needs a fields store (run simulate with {ref('fields')}, or give "
                                      f"{ref('fields')} DIR.zarr)")
    if store is not None:
        from .fields_view import open_store, window_of

        ds = open_store(store)
        w = window_of(ds, window)
    style = matplotlib.rc_context(STYLE)  # type: ignore[arg-type]
    dest = OutputDir(folder / "report", overwrite=True, option="report folder")
    before = earlier_figures(dest.path)
    with dest as tmp, style:
        BUILDERS[kind](folder, report, tmp, device)
        if store is not None:
            fields_part(report, tmp, store, ds, w)
        lost = before - {name for name, _ in report.figures}
        if lost:
            raise InputError(f"{dest.shown}: the earlier report has {', '.join(sorted(lost))}, which this one cannot "
                             f"make ({'; '.join(report.notes) or 'see the record'}); kept the earlier report")
        (tmp / "report.html").write_text(render_html(report, tmp, folder))
        write_record(tmp / REPORT_RECORD, {"command": "report", "kind": kind, "source": str(folder.resolve()),
                                           "figures": [name for name, _ in report.figures], "notes": report.notes})
    if rrd is not None:
        from .fields_view import write_recording

        report.recording = write_recording(store, window, rrd, getattr(record, "cut_row", None))
    return report
