"""Progress: a tqdm bar on a terminal, a plain line every :data:`LOG_INTERVAL_S` in a log.

On a terminal (stderr is a TTY) the bar redraws in place. When stderr goes to a file or
a pipe (a batch job's log) a bar would fill it with carriage returns, so
:class:`LogProgress` writes one line ``DESC: N/TOTAL UNIT (P %), POSTFIX`` at most every
:data:`LOG_INTERVAL_S` seconds (and, once it has written one, a last one when it closes:
a run shorter than the interval writes none). ``--quiet`` silences both;
the command's final line (``wbwarp CMD done: ...``) is its result and is printed on
stdout either way.
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any

LOG_INTERVAL_S = 30.0
"""Seconds between two progress lines written to a log (stderr not a terminal)."""


class LogProgress:
    """The part of tqdm's interface wbwarp uses, as occasional plain lines on ``stream``."""

    def __init__(self, total: int, desc: str, unit: str, stream: IO[str], interval_s: float = LOG_INTERVAL_S) -> None:
        self.total, self.desc, self.unit, self.stream, self.interval_s = total, desc, unit, stream, interval_s
        self.n = 0
        self.postfix = ""
        self._shown_n = 0
        self._written = False
        self._last = time.monotonic()

    def update(self, n: int = 1) -> None:
        self.n += n
        if time.monotonic() - self._last >= self.interval_s:
            self._write()

    def set_description(self, desc: str) -> None:
        self.desc = desc

    def set_postfix(self, ordered_dict: dict[str, Any] | None = None, refresh: bool = True, **values: Any) -> None:
        """As tqdm's: the values of ``ordered_dict`` and then ``values``, shown after the count."""
        self.postfix = ", ".join(f"{k}={v}" for k, v in {**(ordered_dict or {}), **values}.items())

    def close(self) -> None:
        if self._written and self.n != self._shown_n:
            self._write()

    def __enter__(self) -> LogProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _write(self) -> None:
        share = f" ({100.0 * self.n / self.total:.0f} %)" if self.total else ""
        tail = f", {self.postfix}" if self.postfix else ""
        print(f"{self.desc}: {self.n}/{self.total} {self.unit}{share}{tail}", file=self.stream, flush=True)
        self._shown_n, self._last, self._written = self.n, time.monotonic(), True


def bar(total: int, desc: str, unit: str, quiet: bool = False) -> Any:
    """Progress of ``total`` units: a tqdm bar on a terminal, :class:`LogProgress` lines
    otherwise, nothing when ``quiet`` (a disabled tqdm bar)."""
    from tqdm.auto import tqdm

    if quiet:
        return tqdm(total=total, desc=desc, unit=unit, disable=True)
    stream = sys.stderr
    if not (hasattr(stream, "isatty") and stream.isatty()):
        return LogProgress(total, desc, unit, stream)
    return tqdm(total=total, desc=desc, unit=unit, mininterval=0.25, dynamic_ncols=True)
