"""User-facing errors.

Every problem with a user's input is raised as :class:`InputError` with a one-line
message that names the file (and line) or the parameter and says what is wrong. The
CLI prints ``wbwarp: error: <message>`` and exits with status 2, without a traceback.

The library names settings by their field (``steps -1: must be >= 0``) with
:class:`FieldError`, and mentions other settings with :func:`ref`; the CLI says each of them
with the option's name instead (``--steps -1: ...``, :meth:`InputError.message`). A library
message never names an option.
"""

from __future__ import annotations

import re
from collections.abc import Callable

_REF = re.compile("\ue000([A-Za-z_][A-Za-z0-9_.]*)\ue001")
"""A mention of a field in a message (:func:`ref`): the name between two private-use characters."""


def ref(field: str) -> str:
    """A mention of the setting ``field`` (``dtype``) in an error message: the library shows the
    field (``dtype``), the CLI its option (``--dtype``); see :meth:`InputError.message`."""
    return f"\ue000{field}\ue001"


class InputError(ValueError):
    """Bad user input (file, option or parameter); the message is one line."""

    def message(self, name: Callable[[str], str] | None = None) -> str:
        """The one-line message, each setting it mentions (:func:`ref`) called ``name(field)``
        (e.g. the CLI's ``--cut-row``), or its field without ``name``."""
        return _REF.sub(lambda m: name(m.group(1)) if name else m.group(1), self.template)

    @property
    def template(self) -> str:
        """The message with its mentions of settings kept, for a message that quotes this one."""
        return str(self.args[0]) if self.args else ""

    def __str__(self) -> str:
        return self.message()


class FieldError(InputError):
    """A setting with a bad value: ``field`` (a library name such as ``cut_row``), the value as
    shown (``None``: the message names the field alone), what is wrong."""

    def __init__(self, field: str, value: object, problem: str) -> None:
        self.field, self.value, self.problem = field, value, problem
        shown = "" if value is None else f" {value}"
        super().__init__(f"{ref(field)}{shown}: {problem}")

    def __reduce__(self) -> tuple[type, tuple[str, object, str]]:
        return type(self), (self.field, self.value, self.problem)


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
