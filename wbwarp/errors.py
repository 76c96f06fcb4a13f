"""User-facing errors.

Every problem with a user's input is raised as :class:`InputError` with a one-line
message that names the file (and line) or the parameter and says what is wrong. The
CLI prints ``wbwarp: error: <message>`` and exits with status 2, without a traceback.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input (file, option or parameter); the message is one line."""


def where(path: object, line: int | None = None) -> str:
    """Return ``"path"`` or ``"path:line"`` for error messages."""
    return f"{path}:{line}" if line is not None else f"{path}"
