"""One Ctrl-C discipline for every command: the first stops the work, none loses what is finished.

:func:`install` (called by the ``wbwarp`` entry point, in the main thread) replaces
Python's SIGINT handler:

- The **first** Ctrl-C raises :class:`KeyboardInterrupt` where the work is, as Python
  would: the loops that can stop early (PSO iterations, landscape chunks, laps) catch
  it and return what they finished; the command then writes its record and publishes
  its folder.
- After the first Ctrl-C, errors of finalisers (``Exception ignored in ...``, from objects
  the interrupt left half built, e.g. by an import cut short) are not printed.
- **Every later** Ctrl-C is ignored, however soon it comes after the first (a 20 ms
  double press): a second Ctrl-C can never lose what the first one keeps. ``kill -9``
  still stops the process at once (and the next run at the same place cleans up after it).
- Inside :func:`held` (writing a record, renaming a finished folder into place) the first
  Ctrl-C is held back and raised when the block ends, so a record is never half
  written and a publication never half done. Held blocks nest.

:func:`kept` notes each published folder and :func:`published` lists them, for the line
that says what an interrupted run kept. :func:`requested` tells a command that an
interrupt came, so that it skips the extras it has not started (figures, neighbourhood
scans) and publishes what it has.

Without :func:`install` (the library used from Python, or a worker thread) the
functions still work: :func:`held` then defers nothing outside the main thread.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any


class _State:
    """Counters of one process's interrupts."""

    def __init__(self) -> None:
        self.count = 0
        self.depth = 0
        self.pending = False
        self.unraisable: Any = None


_state = _State()
_published: list[Any] = []


def _quiet_unraisable(unraisable: Any) -> None:
    """After a Ctrl-C: a finaliser of an object the interrupt left half built (an import cut
    short) may fail at exit; that is the interrupt's noise, not news, and is not printed."""


def _handler(signum: int, frame: Any) -> None:
    _state.count += 1
    if sys.unraisablehook is not _quiet_unraisable:
        _state.unraisable = sys.unraisablehook
        sys.unraisablehook = _quiet_unraisable
    if _state.count > 1:  # the first is being handled: the finished work is being saved
        return
    if _state.depth > 0:
        _state.pending = True
        return
    raise KeyboardInterrupt


def install() -> None:
    """Handle SIGINT as the module docstring says (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        return
    reset()
    signal.signal(signal.SIGINT, _handler)


def requested() -> bool:
    """Whether a Ctrl-C came during this run (the work should stop and keep what it has)."""
    return _state.count > 0


def reset() -> None:
    """Forget earlier interrupts and publications (a new run in the same process, e.g. in tests)."""
    _state.count = 0
    _state.pending = False
    _state.depth = 0
    _published.clear()
    if sys.unraisablehook is _quiet_unraisable:
        sys.unraisablehook = _state.unraisable


def kept(path: Any) -> None:
    """Note that the folder ``path`` (as the user named it) was published: finished work kept."""
    _published.append(path)


def published() -> list[Any]:
    """The folders published since :func:`reset` (what the interrupted line names)."""
    return list(_published)


def note() -> None:
    """Record an interrupt that arrived as a :class:`KeyboardInterrupt` without :func:`install`
    (Python's own handler), so :func:`requested` says so."""
    _state.count = max(_state.count, 1)


@contextlib.contextmanager
def held(reraise: bool = True) -> Iterator[None]:
    """Hold the first Ctrl-C back until the block ends (then raise it); see the module docstring.

    With ``reraise=False`` the held Ctrl-C is not raised when the block ends: the block's work
    (e.g. one likelihood evaluation inside a sampler that must not see the interrupt)
    finishes, and the caller stops at its next :func:`requested` check. With Python's own
    handler in place (no :func:`install`), the handler is swapped for the block's duration,
    in the main thread.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = None
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous = signal.signal(signal.SIGINT, _handler)
    _state.depth += 1
    try:
        yield
    finally:
        _state.depth -= 1
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if _state.depth == 0 and _state.pending:
        _state.pending = False
        if reraise:
            raise KeyboardInterrupt
