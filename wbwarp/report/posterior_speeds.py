"""The posterior per wheel speed: one table and one figure from ``wbwarp posterior`` folders.

Each folder is one speed's ``wbwarp posterior`` run (its ``posterior.json``); the speed is
read from the name of the initial profile's folder (``.../2.08ms/lap05.txt``). The table
gives, per speed and sampled parameter, the median and the 5-95 % and 16-84 % intervals,
R-hat, ESS, the stop reason and the posterior probability that saltation is active
(:func:`wbwarp.studies.posterior.saltation_probability`). The figure draws the intervals
against speed, with the washboard onset (1.03-1.29 m/s) shaded.
"""

from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path
from typing import Any

from ..errors import InputError, ref
from ..output import OutputDir, write_bytes_atomic
from .posterior_figures import intervals_figure

_SPEED = re.compile(r"^(\d+(?:\.\d+)?)ms$")


def _speed(record: dict[str, Any], folder: Path) -> float:
    options = (record.get("invocation") or {}).get("options", {})
    initial = options.get("initial")
    match = _SPEED.match(Path(initial).parent.name) if initial else None
    if match is None:
        raise InputError(f"{folder}: cannot tell the speed (the {ref('initial')} file {initial!r} is not in a <speed>ms folder)")
    return float(match.group(1))


def speed_rows(folders: list[Path]) -> list[dict[str, Any]]:
    """One row per speed (ascending) from the ``posterior.json`` of each folder."""
    rows = []
    for folder in folders:
        path = Path(folder) / "posterior.json"
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: cannot read it ({exc})") from None
        row: dict[str, Any] = {"speed_ms": _speed(record, Path(folder)), "folder": str(Path(folder).resolve()),
                               "steps": record.get("steps"), "stop": record.get("stop", {}).get("reason"),
                               "acceptance": record.get("acceptance_fraction", {}).get("mean"),
                               "wall_s": record.get("wall_s"),
                               "saltation_probability": (record.get("saltation") or {}).get("probability")}
        for name, s in record.get("parameters", {}).items():
            for key in ("median", "q05", "q16", "q84", "q95", "r_hat", "ess"):
                row[f"{name}_{key}"] = s.get(key)
        rows.append(row)
    return sorted(rows, key=lambda r: r["speed_ms"])


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """The rows as CSV (columns: the union of the rows' keys, in first-seen order)."""
    import io

    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_bytes_atomic(Path(path), buf.getvalue().encode())


def main(argv: list[str] | None = None) -> int:
    """``python -m wbwarp.report.posterior_speeds OUT DIR...``: OUT/posterior_speeds.csv and .png (OUT new)."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m wbwarp.report.posterior_speeds", description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="new folder for posterior_speeds.csv and posterior_speeds.png")
    parser.add_argument("folders", type=Path, nargs="+", help="wbwarp posterior output folders, one per speed")
    args = parser.parse_args(argv)
    try:
        rows = speed_rows(args.folders)
        dest = OutputDir(args.out)
    except InputError as exc:
        print(f"posterior_speeds: error: {exc}", file=sys.stderr)
        return 2
    with dest as tmp:
        write_csv(rows, tmp / "posterior_speeds.csv")
        intervals_figure(rows, tuple(n for n in ("L0", "b", "D", "Q", "c") if f"{n}_median" in rows[0])).savefig(
            tmp / "posterior_speeds.png")
    for r in rows:
        print(f"{r['speed_ms']:.2f} m/s: " + ", ".join(
            f"{n} {r[f'{n}_median']:.5g} [{r[f'{n}_q05']:.5g}, {r[f'{n}_q95']:.5g}]" for n in ("L0", "b")
            if r.get(f"{n}_median") is not None) + f", P(saltation) {r['saltation_probability']}, {r['stop']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
