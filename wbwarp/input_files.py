"""Reading a user's input files safely: regular files only, with a bound on the size.

A FIFO would block, ``/dev/zero`` never ends and a sparse multi-gigabyte file takes
minutes to read: all are refused at once, before reading, with a one-line message
naming the file. A symbolic-link loop or a dangling link is called what it is.
"""

from __future__ import annotations

import errno
import io
import os
import stat
from pathlib import Path

import numpy as np

from .errors import InputError, excerpt


def _kind(mode: int) -> str:
    """What a non-regular file is, in words."""
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _open_error(path: Path, exc: OSError) -> InputError:
    if exc.errno == errno.ELOOP:
        return InputError(f"{path}: symbolic link loop")
    if exc.errno == errno.ENOENT:
        if path.is_symlink():
            return InputError(f"{path}: symbolic link to a missing file ({os.readlink(path)})")
        return InputError(f"{path}: no such file")
    return InputError(f"{excerpt(path, 120)}: cannot read ({exc.strerror or exc})")


def read_regular_file(path: str | Path, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, refusing anything else or more than ``max_bytes``.

    The file is opened without blocking and checked with ``fstat`` on the open
    descriptor, so a FIFO or device put in its place after the check is refused too.
    ``what`` names the expected content in messages ("profile file", ...).
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise _open_error(path, exc) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{path}: is {_kind(st.st_mode)}, expected a {what}")
        if st.st_size > max_bytes:
            raise InputError(f"{path}: is {st.st_size / 2**20:.1f} MiB, more than a {what} can be "
                             f"({max_bytes / 2**20:g} MiB)")
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"{excerpt(path, 120)}: cannot read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise InputError(f"{path}: more than {max_bytes / 2**20:g} MiB, more than a {what} can be")
    return data


#: Largest surface file (.npy) read back, bytes.
MAX_NPY_BYTES = 4 * 2**30


def read_surface_npy(path: str | Path) -> np.ndarray:
    """A height field (ny, nx) in mm saved by wbwarp (``initial.npy``, ``final.npy``).

    Loaded with ``allow_pickle=False``: a file holding Python objects (which loading
    could run as code) is refused, as is anything but a finite 2-D float array.
    """
    path = Path(path)
    data = read_regular_file(path, MAX_NPY_BYTES, "surface file (.npy)")
    try:
        h = np.load(io.BytesIO(data), allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"{path}: not a plain numpy array file ({excerpt(exc, 80)})") from None
    if not isinstance(h, np.ndarray) or h.ndim != 2 or h.dtype.kind != "f":
        raise InputError(f"{path}: expected a 2-D float array of heights (mm), got "
                         f"{getattr(h, 'dtype', type(h).__name__)} of shape {getattr(h, 'shape', '?')}")
    if not np.all(np.isfinite(h)):
        raise InputError(f"{path}: heights must be finite (found NaN or inf)")
    return h
