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


#: Characters of bad input quoted in an error message at most.
EXCERPT_CHARS = 40


def excerpt(text: object, limit: int = EXCERPT_CHARS) -> str:
    """A short, escaped quotation of bad input for a one-line message.

    Non-ASCII and control characters are escaped (``ascii``), so binary bytes and line
    breaks cannot reach the terminal; text longer than ``limit`` characters is cut and
    its full length given.
    """
    s = str(text)
    if len(s) <= limit:
        return ascii(s)
    return f"{ascii(s[:limit])}... ({len(s)} characters)"
