"""The report's page: ``report.html``, one self-contained file.

Every PNG is embedded as base64 (the page opens offline and can be mailed as one file),
with its caption, the report's notes and the record's parameters as a table.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
from pathlib import Path
from typing import Any

from .contents import Report


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list) and value and all(isinstance(v, list) for v in value):
        return f"{len(value)} x {len(value[0])} array"
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) for v in value):
        if len(value) > 8:
            return f"{len(value)} values, {min(value):.6g} to {max(value):.6g}"
        return ", ".join(_cell(v) for v in value)
    return str(value)


def flatten(record: Any, prefix: str = "") -> list[tuple[str, str]]:
    """(dotted key, text) for every leaf of a record; long arrays summarised."""
    if isinstance(record, dict):
        return [row for k, v in record.items() for row in flatten(v, f"{prefix}{k}.")]
    if isinstance(record, list) and record and all(isinstance(v, dict) for v in record):
        return [row for i, v in enumerate(record) for row in flatten(v, f"{prefix}{i}.")]
    return [(prefix.rstrip("."), _cell(record))]


def render_html(report: Report, out: Path, source: Path) -> str:
    """The page: figures embedded as base64 PNGs, captions, notes and the parameter table."""
    title = f"wbwarp {report.kind} report: {source.name}"
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>",
             ("<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
              "figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.9em;color:#444}"
              "table{border-collapse:collapse;font-size:.85em}td{border:1px solid #ddd;padding:2px 8px;"
              "vertical-align:top}td:first-child{font-family:monospace}</style></head><body>"),
             f"<h1>{html.escape(title)}</h1>",
             (f"<p>Folder <code>{html.escape(str(source))}</code>, report made "
              f"{_dt.datetime.now().isoformat(timespec='seconds')}.</p>")]
    for name, caption in report.figures:
        data = base64.b64encode((out / name).read_bytes()).decode("ascii")
        parts.append(f"<figure id=\"{html.escape(name)}\"><img alt=\"{html.escape(name)}\" "
                     f"src=\"data:image/png;base64,{data}\"><figcaption><b>{html.escape(name)}</b>: "
                     f"{html.escape(caption)}</figcaption></figure>")
    if report.notes:
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in report.notes) + "</ul>")
    parts.append("<h2>Parameters</h2><table>")
    parts.extend(f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>" for k, v in flatten(report.record.to_dict()))
    parts.append("</table></body></html>\n")
    return "\n".join(parts)
