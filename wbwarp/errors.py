"""User-facing errors.

Every problem with a user's input is raised as :class:`InputError` with a one-line
message that names the file (and line) or the parameter and says what is wrong. The
CLI prints ``wbwarp: error: <message>`` and exits with status 2, without a traceback.

The library names settings by their field (``steps -1: must be >= 0``) with
:class:`FieldError`; the CLI says it with the option's name instead (``--steps -1: ...``).
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input (file, option or parameter); the message is one line."""


class FieldError(InputError):
    """A setting with a bad value: ``field`` (a library name such as ``cut_row``), the value, what is wrong."""

    def __init__(self, field: str, value: object, problem: str) -> None:
        self.field, self.value, self.problem = field, value, problem
        super().__init__(f"{field} {value}: {problem}")

    def message(self, name: str | None = None) -> str:
        """The one-line message, the field called ``name`` (e.g. the CLI's ``--cut-row``)."""
        return f"{name or self.field} {self.value}: {self.problem}"


class ClusterError(InputError):
    """A Dask cluster that cannot be reached or could not run the study (one line; the command
    adds what was kept and how to go on)."""


def where(path: object, line: int | None = None) -> str:
    """Return ``"path"`` or ``"path:line"`` for error messages."""
    return f"{path}:{line}" if line is not None else f"{path}"


#: Characters of bad input quoted in an error message at most.
EXCERPT_CHARS = 40


def excerpt(text: object, limit: int = EXCERPT_CHARS, quote: bool = False) -> str:
    """A short, escaped quotation of bad input for a one-line message.

    Short printable ASCII text is given as it is; anything else is quoted with its
    non-ASCII and control characters escaped (``ascii``), so binary bytes and line breaks
    cannot reach the terminal, and text longer than ``limit`` characters is cut, with
    its full length given. ``quote`` quotes short text too (as ``repr`` would).
    """
    s = str(text)
    if len(s) <= limit:
        return s if s.isascii() and s.isprintable() and not quote else ascii(s)
    return f"{ascii(s[:limit])}... ({len(s)} characters)"
