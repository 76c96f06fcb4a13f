"""Outputs that appear whole or not at all, and never replace what wbwarp did not write.

Every command writes its results through this module:

- **Claim before the work.** :class:`OutputDir` (a folder, ``--out``) and
  :class:`OutputFile` (one file: ``--rrd``, ``bench --json``) check the destination when
  they are built, before anything is computed: a parent that is not a folder or cannot
  be written, a name the file system cannot hold, the current directory or one of its
  parents, an existing destination that may not be replaced. Each claim is held with a
  lock file ``.NAME.lock`` beside the destination (``O_EXCL`` / ``flock``; a lock left by
  a killed run is taken over), so a second run aimed at the same place is refused, and
  a default name (``unique=True``) moves on to the next free ``NAME-2``, ``NAME-3``...
- **What may be replaced.** An empty folder; with ``overwrite`` a folder that wbwarp
  wrote, i.e. one that holds a record file (:data:`RECORD_FILES`) whose JSON object
  carries the marker ``"written_by": "wbwarp"`` (:func:`write_record` adds it) and
  nothing wbwarp did not put there: every published folder's record lists its contents
  (key :data:`CONTENTS`), and a file or folder the user added since (``notes.txt``, ``mydata/``)
  makes ``--overwrite`` refuse, naming it (a nested wbwarp folder, such as ``report/``,
  counts as wbwarp's); with ``overwrite`` a file that ``is_ours`` recognises (a wbwarp
  recording or JSON record). Anything else is refused with a one-line
  :class:`~wbwarp.errors.InputError`.
- **Atomic publication.** A folder is written in a hidden ``.NAME.tmp-XXXX`` beside the
  destination (holding the file :data:`UNFINISHED` until it is complete) and renamed at
  the end. An existing destination is first moved aside to ``.NAME.old-XXXX``, the new
  folder is moved in, then the old one is deleted; Ctrl-C is held back during these
  renames (:func:`wbwarp.interrupts.held`), so an interrupt between two renames still
  ends with the new folder in place. :meth:`OutputDir.record` writes the command's
  record and marks the folder as kept in one held step: from then on an interruption
  publishes what the folder holds (:func:`wbwarp.interrupts.published` lists what a run
  published, for the interrupted line of :mod:`wbwarp.cli.main`), and so does an error,
  unless it would replace an earlier folder: then the work goes to a visible
  ``NAME.unpublished-XXXX`` beside it. The next run at the same place removes ``.tmp-`` folders a killed run left
  (those holding :data:`UNFINISHED`) and puts back or deletes an ``.old-`` folder, and
  says so on stderr. Files are written to a hidden temporary file and renamed.
- **Modes follow the umask** (folders ``0o777``, files ``0o666`` before the umask).
- **Failed writes** (disk full, ``EFBIG`` under ``ulimit -f``, permissions) end the run
  with a one-line :class:`OutputError` naming the file (and, after the record, where the
  finished work was kept); nothing half written is left.
- **Strict JSON.** :func:`write_json` writes standard JSON only: a float that is not
  finite (NaN, +-Infinity) is written as ``null``, never as the non-standard tokens
  ``NaN`` / ``Infinity``.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import re
import secrets
import shutil
import sys
import weakref
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import interrupts
from .errors import FieldError, InputError, excerpt, ref

OUT = ref("out")
"""The setting an output folder comes from, as messages name it (``out``; the CLI's ``--out``)."""

try:
    import fcntl
except ImportError:  # Windows: the O_EXCL claim alone
    fcntl = None  # type: ignore[assignment]

MARKER_KEY = "written_by"
MARKER_VALUE = "wbwarp"
RECORD_FILES = ("run.json", "fit.json", "sweep.json", "speeds.json", "state.json", "report.json", "landscape.json",
                "validate.json", "joint.json", "posterior.json")
"""Record files whose marker makes a folder wbwarp's (replaceable with ``--overwrite``)."""
UNFINISHED = ".wbwarp-unfinished"
"""File inside a temporary output folder until it is complete."""
CONTENTS = "contents"
"""Key of a published folder's record: the relative paths wbwarp wrote there (for ``--overwrite``)."""
FOREIGN_SHOWN = 3
"""Foreign entries named in the refusal of ``--overwrite`` at most."""

NAME_MAX = 255
"""Longest file name (bytes) assumed where the file system does not say."""
PATH_MAX = 4096
"""Longest path (bytes, with its terminating NUL) Linux accepts."""


class OutputError(InputError):
    """An output that cannot be written (full disk, file size limit, permissions); one line."""


# -- JSON -------------------------------------------------------------------------------


def plain(obj: Any) -> Any:
    """``obj`` with numpy values, tuples and paths made JSON types; non-finite floats -> None."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, np.generic):
        return plain(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def json_text(obj: Any) -> str:
    """Indented strict JSON of ``obj`` (see :func:`plain`), newline-terminated."""
    return json.dumps(plain(obj), indent=2, allow_nan=False) + "\n"


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as strict JSON (non-finite floats as null), atomically."""
    write_bytes_atomic(Path(path), json_text(obj).encode())


def write_record(path: Path, record: dict[str, Any]) -> None:
    """Write a command's record with the marker that makes its folder wbwarp's."""
    write_json(path, {MARKER_KEY: MARKER_VALUE, **record})


def is_marked_json(path: Path) -> bool:
    """Whether ``path`` is a JSON object that wbwarp wrote (carries the marker)."""
    try:
        with Path(path).open("rb") as f:
            text = f.read(64 * 2**20)
        obj = json.loads(text)
    except (OSError, ValueError):
        return False
    return isinstance(obj, dict) and obj.get(MARKER_KEY) == MARKER_VALUE


def is_wbwarp_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a record file with wbwarp's marker."""
    return any(is_marked_json(Path(folder) / name) for name in RECORD_FILES)


def _entries(folder: Path) -> set[str]:
    """Relative paths (POSIX) of everything under ``folder``, links not followed."""
    out: set[str] = set()
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        out.update((rel / name).as_posix() for name in (*dirs, *files))
    return out


def _record_of(folder: Path) -> Path | None:
    """The folder's marked record file (the first of :data:`RECORD_FILES`), if any."""
    return next((Path(folder) / n for n in RECORD_FILES if is_marked_json(Path(folder) / n)), None)


def _write_contents(folder: Path) -> None:
    """List what ``folder`` holds under :data:`CONTENTS` in its record (before it is published)."""
    record = _record_of(folder)
    if record is None:
        return
    names = sorted(_entries(folder) - {UNFINISHED})
    data = json.loads(record.read_text())
    write_json(record, {**data, CONTENTS: names})


def _written(folder: Path) -> set[str] | None:
    """The paths the record's :data:`CONTENTS` lists (None without one: a folder of an older wbwarp)."""
    record = _record_of(folder)
    try:
        names = json.loads(record.read_text()).get(CONTENTS) if record is not None else None
    except (OSError, ValueError):
        return None
    return {n for n in names if isinstance(n, str)} if isinstance(names, list) else None


def foreign_entries(folder: Path) -> list[str]:
    """What the user added to wbwarp's ``folder`` since it was published (top-most paths, sorted).

    A sub-folder that is itself a published wbwarp folder (``report/``) is checked by its
    own list; a folder without a list (written before lists were kept) has none.
    """
    folder = Path(folder)
    written = _written(folder)
    if written is None:
        return []
    foreign: list[str] = []
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        keep_dirs = []
        for name in dirs:
            path = (rel / name).as_posix()
            sub = folder / path
            if path not in written:
                if is_wbwarp_folder(sub) and not sub.is_symlink() and _written(sub) is not None:
                    foreign += [f"{path}/{p}" for p in foreign_entries(sub)]
                else:
                    foreign.append(path + "/")
            else:
                keep_dirs.append(name)
        dirs[:] = keep_dirs
        foreign += [(rel / n).as_posix() for n in files if (rel / n).as_posix() not in written]
    return sorted(foreign)


_APPLICATION_ID = re.compile(rb"\n([\x06-\x7f])(wbwarp(?:-[a-z-]+)?)")
"""A protobuf string field holding ``wbwarp`` or ``wbwarp-<command>``, its length byte first."""


def is_wbwarp_recording(path: Path) -> bool:
    """Whether ``path`` is a Rerun recording with application id ``wbwarp`` or ``wbwarp-<command>``."""
    try:
        with Path(path).open("rb") as f:
            head = f.read(4096)
    except OSError:
        return False
    return head.startswith(b"RRF") and any(m.group(1)[0] == len(m.group(2)) for m in _APPLICATION_ID.finditer(head))


# -- file writing ------------------------------------------------------------------------


def _hidden(path: Path, kind: str) -> Path:
    """``.NAME.kind`` beside ``path`` (a digest of NAME where that would be too long)."""
    name = path.name
    if len(f".{name}.{kind}-xxxxxxxxxxxxxxxx".encode()) > NAME_MAX:
        name = hashlib.sha256(name.encode()).hexdigest()[:16]
    return path.with_name(f".{name}.{kind}")


def _unique_sibling(path: Path, kind: str, make: Callable[[Path], None]) -> Path:
    """Create (with ``make``, which must fail if it exists) ``.NAME.kind-XXXX`` beside ``path``."""
    base = _hidden(path, kind)
    while True:
        candidate = base.with_name(f"{base.name}-{secrets.token_hex(4)}")
        try:
            make(candidate)
            return candidate
        except FileExistsError:
            continue


def new_sibling(path: Path, kind: str, directory: bool = False) -> Path:
    """A new, empty ``.NAME.kind-XXXX`` file (or folder) beside ``path``, created exclusively,
    so that nothing already there (ours or a user's) is written over."""
    if directory:
        return _unique_sibling(Path(path), kind, lambda p: p.mkdir())
    return _unique_sibling(Path(path), kind, lambda p: os.close(os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)))


def _failed(exc: OSError, path: Path | None = None, note: str = "") -> OutputError:
    why = exc.strerror or f"{exc}: is the disk full, or a file size limit (ulimit -f) reached?"
    return OutputError(f"{path if path is not None else exc.filename}: cannot write ({why}){note}")


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a hidden temporary file renamed at the end.

    Raises :class:`OutputError` (and leaves ``path`` as it was) when the write fails.
    """
    path = Path(path)
    fd_box: list[int] = []

    def make(p: Path) -> None:
        fd_box.append(os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))

    try:
        tmp = _unique_sibling(path, "tmp", make)
    except OSError as exc:
        raise _failed(exc, path) from None
    try:
        with os.fdopen(fd_box[0], "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise _failed(exc, path) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def written_whole(path: Path) -> Iterator[Path]:
    """``with written_whole(path) as part:`` write to ``part`` (a hidden name beside ``path``), renamed
    to ``path`` when the block ends; on an exception (Ctrl-C included) ``part`` is removed, and a
    failed write that names no file (a writer given an open file) names ``path``. A ``path`` that
    exists is refused, before the block and again before the rename (:func:`check_unwritten`): the
    library's writers replace no file."""
    path = Path(path)
    check_unwritten(path.parent, (path.name,))
    part = path.with_name(f".{path.stem}.part{path.suffix}")  # the suffix kept: it tells matplotlib the format
    try:
        yield part
        check_unwritten(path.parent, (path.name,))
    except BaseException as exc:
        part.unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename is None:
            exc.filename = os.fspath(path)
        raise
    os.replace(part, path)


# -- claims ------------------------------------------------------------------------------


def say(message: str) -> None:
    """One line on stderr about what wbwarp did to a place (cleanup of an earlier run)."""
    print(f"wbwarp: {message}", file=sys.stderr)


class Lock:
    """``.NAME.lock`` beside a destination, held while one run writes there."""

    def __init__(self, dest: Path, option: str) -> None:
        self.path = _hidden(dest, "lock")
        self.fd: int | None = None
        self.option = option
        self.dest = dest

    def acquire(self) -> bool:
        """Take the lock; False if another live run holds it."""
        while True:
            flags = os.O_RDWR | os.O_CREAT | (0 if fcntl is not None else os.O_EXCL)
            try:
                fd = os.open(self.path, flags, 0o666)
            except FileExistsError:
                return False
            except OSError as exc:
                raise InputError(f"{self.option} {self.dest}: cannot write in {self.dest.parent} "
                                 f"({exc.strerror})") from None
            if fcntl is None:
                break
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                return False
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder removed the file we opened: try again
        try:
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError as exc:  # a full disk (ENOSPC, EDQUOT): no lock is left behind
            with contextlib.suppress(OSError):
                self.path.unlink()
            os.close(fd)
            raise OutputError(f"{self.option} {self.dest}: cannot write in {self.dest.parent} "
                              f"({exc.strerror})") from None
        self.fd = fd
        return True

    def release(self) -> None:
        if self.fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self.fd)
        self.fd = None


def _check_place(dest: Path, option: str) -> Path:
    """Refuse paths that cannot or must not be written; return ``dest`` with links resolved."""
    text = str(dest)
    if text in ("", ".", ".."):
        raise InputError(f"{option} {text!r}: is the current directory or its parent; name a new folder")
    if len(os.path.abspath(text).encode()) >= PATH_MAX:
        raise InputError(f"{option} {excerpt(text)}: the path is {len(os.path.abspath(text).encode())} bytes, longer "
                         f"than paths may be ({PATH_MAX - 1})")
    if len(dest.name.encode()) > NAME_MAX:
        raise InputError(f"{option} {excerpt(text)}: the name is {len(dest.name.encode())} bytes, longer than "
                         f"file names may be ({NAME_MAX})")
    try:
        resolved = Path(os.path.realpath(dest, strict=False))
        if dest.is_symlink():
            os.stat(dest)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"{option} {excerpt(text)}: is a loop of symbolic links") from None
        if exc.errno != errno.ENOENT:
            raise InputError(f"{option} {excerpt(text)}: cannot be resolved ({exc.strerror})") from None
    if dest.is_symlink() and not resolved.exists():
        raise InputError(f"{option} {dest}: is a symbolic link to {resolved}, which does not exist")
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise InputError(f"{option} {dest}: is the current directory or one of its parents ({resolved}); "
                         "name a new folder")
    for parent in reversed(resolved.parents):
        if parent.exists() and not parent.is_dir():
            raise InputError(f"{option} {dest}: {parent} is not a folder")
    try:
        if not resolved.parent.is_dir():  # an existing folder needs no mkdir (which a full quota may refuse)
            resolved.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{option} {dest}: cannot create {resolved.parent} ({exc.strerror})") from None
    return resolved


@dataclass(frozen=True)
class StaleWords:
    """How the messages of :meth:`_Claim._clean_stale_folders` name a killed run's folders: ``unfinished``, a
    removed ``.tmp-``; ``unsure``, why another ``.tmp-`` stays; ``replaced``, a removed ``.old-``;
    ``not_replaced``, why another ``.old-`` stays (empty: it stays unsaid)."""

    unfinished: str
    unsure: str
    replaced: str
    not_replaced: str = ""


class _Claim:
    """A checked, locked destination; released when the run ends (also at exit)."""

    def __init__(self, dest: Path, overwrite: bool, option: str, unique: bool) -> None:
        self.given = Path(dest)
        self.overwrite = overwrite
        self.option = option
        for k in range(1, 10_000):
            candidate = self.given if k == 1 else self.given.with_name(f"{self.given.name}-{k}")
            path = _check_place(candidate, option)
            if unique and os.path.lexists(path):
                continue
            lock = Lock(path, option)
            if not lock.acquire():
                if unique:
                    continue
                raise InputError(f"{option} {candidate}: another wbwarp run is writing it (lock {lock.path}); "
                                 "wait for it to finish or choose another name")
            self.shown = candidate
            self.path = path
            self._finalizer = weakref.finalize(self, lock.release)
            try:
                self._clean_stale()
                self._check_existing(path)
            except BaseException:
                self.release()
                raise
            return
        raise InputError(f"{option} {self.given}: no free name beside it")

    def _check_existing(self, path: Path) -> None:
        raise NotImplementedError

    def _clean_stale(self) -> None:
        """Temporary files an interrupted run left here."""

    def _clean_stale_folders(self, unfinished: Callable[[Path], bool], replaced: Callable[[Path], bool],
                             words: StaleWords) -> None:
        """The folders a killed run left beside the destination, each said on stderr in ``words``: a
        ``.NAME.tmp-*`` folder that ``unfinished`` says wbwarp was writing is removed (another is left);
        a ``.NAME.old-*`` folder that ``replaced`` says wbwarp wrote is put back where the destination is
        missing, else removed (another is left)."""
        for stale in stale_siblings(self.path, "tmp"):
            if stale.is_dir() and not stale.is_symlink() and unfinished(stale):
                shutil.rmtree(stale)
                say(f"removed {stale}, {words.unfinished}")
            else:
                say(f"left {stale} in place: {words.unsure}")
        for old in stale_siblings(self.path, "old"):
            if not old.is_dir() or old.is_symlink() or not replaced(old):
                if words.not_replaced:
                    say(f"left {old} in place: {words.not_replaced}")
            elif os.path.lexists(self.path):
                shutil.rmtree(old)
                say(f"removed {old}, {words.replaced}")
            else:
                os.replace(old, self.path)
                say(f"restored {self.path} from {old}, which an interrupted run had moved aside")

    def release(self) -> None:
        """Give up the claim (remove the lock file)."""
        self._finalizer()


class OutputFile(_Claim):
    """One output file (``--rrd``, ``bench --json``), claimed before the work.

    An existing file is replaced only with ``overwrite`` and when ``is_ours(path)`` says
    wbwarp wrote it. :meth:`write_bytes` checks that again and writes atomically.
    """

    def __init__(self, path: Path, overwrite: bool = False, *, option: str,
                 is_ours: Callable[[Path], bool] = is_marked_json) -> None:
        self.is_ours = is_ours
        super().__init__(Path(path), overwrite, option, unique=False)

    def _check_existing(self, path: Path) -> None:
        if not os.path.lexists(path):
            return
        if path.is_dir():
            raise InputError(f"{self.option} {self.given}: is a folder (give a file name)")
        if not path.is_file():
            raise InputError(f"{self.option} {self.given}: exists and is not a file")
        if not self.overwrite:
            raise InputError(f"{self.option} {self.given}: exists (pass {ref('overwrite')} to replace a file wbwarp wrote)")
        if not self.is_ours(path):
            raise InputError(f"{self.option} {self.given}: exists and was not written by wbwarp; "
                             "refusing to replace it (move or delete it yourself)")

    def _clean_stale(self) -> None:
        for stale in stale_siblings(self.path, "tmp"):
            if stale.is_file() and not stale.is_symlink():
                stale.unlink()
                say(f"removed {stale}, a temporary file left by an interrupted run")

    def write_record(self, record: dict[str, Any]) -> None:
        """Write ``record`` as strict JSON with wbwarp's marker (see :meth:`write_bytes`)."""
        self.write_bytes(json_text({MARKER_KEY: MARKER_VALUE, **record}).encode())

    def write_bytes(self, data: bytes) -> None:
        """Write the file (checked again: it must still be absent or replaceable), then release."""
        try:
            self._check_existing(self.path)
            write_bytes_atomic(self.path, data)
        finally:
            self.release()


OUTPUT_LEFTOVERS = StaleWords("the unfinished output of an interrupted run",
                              "it looks like an interrupted run's output, but wbwarp cannot tell",
                              "an output an interrupted run had replaced",
                              "it looks like a replaced output, but holds no wbwarp record")


def stale_siblings(path: Path, kind: str) -> list[Path]:
    prefix = _hidden(path, kind).name + "-"
    try:
        return sorted(p for p in path.parent.iterdir() if p.name.startswith(prefix))
    except OSError:
        return []


class OutputDir(_Claim):
    """An output folder written whole or not at all (see the module docstring).

    Build it before the work (it checks and locks the destination); ``with dest as tmp``
    yields the hidden temporary folder, renamed to :attr:`path` when the block succeeds.
    On an exception the temporary folder is removed and the destination is left as it
    was; an ``OSError`` becomes a one-line :class:`OutputError`. After :meth:`keep` (the
    record is written) the folder is kept as it is whatever ends the block: a Ctrl-C
    (``KeyboardInterrupt``) publishes it; an error publishes it too, or, where that would
    replace an earlier folder, renames it to a visible ``NAME.unpublished-XXXX`` beside
    the destination, and is raised after, saying where (what is written after the record
    is written whole or not at all, :func:`written_whole`).

    Attributes
    ----------
    path:
        The destination, links resolved (with ``unique``, the first free name).
    shown:
        The destination as the user gave it (or the default name chosen).
    """

    def __init__(self, out: Path, overwrite: bool = False, *, unique: bool = False, option: str = OUT) -> None:
        super().__init__(Path(out), overwrite, option, unique)
        self.tmp: Path | None = None
        self._keep = False

    def _check_existing(self, path: Path) -> None:
        if not os.path.lexists(path):
            return
        if not path.is_dir():
            raise InputError(f"{self.option} {self.given}: exists and is not a folder")
        try:
            empty = not any(os.scandir(path))
        except OSError as exc:
            raise InputError(f"{self.option} {self.given}: cannot read it ({exc.strerror})") from None
        if empty:
            return
        if not self.overwrite:
            raise InputError(f"{self.option} {self.given}: folder exists and is not empty "
                             f"(pass {ref('overwrite')} to replace a folder wbwarp wrote)")
        if not is_wbwarp_folder(path):
            raise InputError(f"{self.option} {self.given}: holds files wbwarp did not write (no wbwarp record "
                             "in it); refusing to replace it (move or delete it yourself)")
        foreign = foreign_entries(path)
        if foreign:
            more = f" and {len(foreign) - FOREIGN_SHOWN} more" if len(foreign) > FOREIGN_SHOWN else ""
            names = ", ".join(excerpt(n, 60) for n in foreign[:FOREIGN_SHOWN])
            raise InputError(f"{self.option} {self.given}: wbwarp wrote this folder, but not {names}{more} in it; "
                             "refusing to replace it (move those out, or delete the folder yourself)")

    def _clean_stale(self) -> None:
        self._clean_stale_folders(lambda stale: (stale / UNFINISHED).is_file(), is_wbwarp_folder, OUTPUT_LEFTOVERS)

    def keep(self) -> None:
        """From now on the folder is kept as it is whatever ends the block (its record is written): a
        Ctrl-C publishes it, an error keeps it too (see the class docstring)."""
        self._keep = True

    @property
    def kept(self) -> bool:
        """Whether :meth:`keep` was called (the folder has its record)."""
        return self._keep

    def record(self, name: str, record: dict[str, Any]) -> None:
        """Write the command's record ``name`` (marked) into the folder and :meth:`keep` it, Ctrl-C held
        back meanwhile: once the record exists an interruption publishes the folder with it."""
        assert self.tmp is not None
        with interrupts.held():
            write_record(self.tmp / name, record)
            self.keep()

    def inside(self, path: Path) -> Path | None:
        """``path`` mapped into the temporary folder if it lies inside the destination, else None."""
        resolved = Path(os.path.realpath(path))
        if self.tmp is None or not resolved.is_relative_to(self.path):
            return None
        return self.tmp / resolved.relative_to(self.path)

    def __enter__(self) -> Path:
        def make(p: Path) -> None:
            os.mkdir(p, 0o777)

        try:
            self.tmp = _unique_sibling(self.path, "tmp", make)
            (self.tmp / UNFINISHED).touch()
        except OSError as exc:
            self.release()
            raise _failed(exc, self.path) from None
        return self.tmp

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: Any) -> bool:
        with interrupts.held():
            return self._exit(exc_type, exc)

    def _exit(self, exc_type: type[BaseException] | None, exc: BaseException | None) -> bool:
        assert self.tmp is not None
        try:
            if exc_type is None or (self._keep and issubclass(exc_type, KeyboardInterrupt)):
                return self._exit_published()
            if self._keep and isinstance(exc, Exception):
                return self._exit_failed_after_record(exc)
            failed = None
            if isinstance(exc, OSError):
                failed = _failed(exc, self._failed_at(exc), f"; nothing was saved to {self.shown}")
            elif isinstance(exc, InputError) and str(self.tmp) in exc.template:
                failed = self._shown_error(exc, f"nothing was saved to {self.shown}")
            shutil.rmtree(self.tmp, ignore_errors=True)
            if failed is not None:
                raise failed from None
            return False
        finally:
            self.release()

    def _exit_published(self) -> bool:
        """Publish the folder: the block ended, or a Ctrl-C came after :meth:`keep`."""
        assert self.tmp is not None
        try:
            self._publish()
        except OSError as failed:
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise _failed(failed, self.shown, f"; nothing was saved to {self.shown}") from None
        return False

    def _exit_failed_after_record(self, exc: Exception) -> bool:
        """An error after :meth:`keep`: keep the finished work, and end with the error, saying where.

        The folder is published, unless that would replace an earlier one (``overwrite``): then the
        earlier folder stays and the work goes to a visible ``NAME.unpublished-XXXX`` beside it.
        """
        assert self.tmp is not None
        where = self._failed_at(exc) if isinstance(exc, OSError) else None  # before the folder moves
        if _holds_anything(self.path):
            try:
                kept_in = self._set_aside(self.tmp)
            except OSError as failed:
                shutil.rmtree(self.tmp, ignore_errors=True)
                raise _failed(failed, self.shown, f"; nothing was saved ({self.shown}/ is as it was)") from None
            kept = f"the work finished before the error is kept in {kept_in}/ ({self.shown}/ is as it was)"
        else:
            self._exit_published()
            kept = f"the work finished before the error is kept in {self.shown}/ (its record is from before it)"
        if isinstance(exc, OSError):
            raise _failed(exc, where, f"; {kept}") from None
        if isinstance(exc, InputError):
            raise self._shown_error(exc, kept) from None
        say(kept)
        return False

    def _shown_error(self, exc: InputError, note: str) -> InputError:
        """``exc`` with the temporary folder called by the destination's name, ``note`` after it."""
        assert self.tmp is not None
        if type(exc) in (InputError, OutputError):
            return type(exc)(f"{exc.template.replace(str(self.tmp), str(self.shown))}; {note}")
        return InputError(f"{exc.message().replace(str(self.tmp), str(self.shown))}; {note}")  # its fields as named

    def _set_aside(self, finished: Path) -> Path:
        """Rename the folder ``finished`` to a visible ``NAME.unpublished-XXXX`` beside the destination,
        a whole wbwarp folder (its contents listed), and return that name."""
        kept = self.path.with_name(f"{self.path.name}.unpublished-{secrets.token_hex(4)}")
        with interrupts.held():
            _write_contents(finished)
            (finished / UNFINISHED).unlink(missing_ok=True)
            os.rename(finished, kept)
        return kept

    def _failed_at(self, exc: OSError) -> Path:
        """Where a failed write was, as the user knows the folder."""
        return self._shown_name(exc.filename) or self._shown_name(self._newest()) or self.shown

    def _newest(self) -> Path | None:
        """The file a write without a file name (numpy's ``np.save``) was at: the newest in the folder."""
        assert self.tmp is not None
        files = [p for p in self.tmp.rglob("*") if p.is_file() and p.name != UNFINISHED]
        return max(files, key=lambda p: p.stat().st_mtime_ns, default=None)

    def _shown_name(self, filename: Any) -> Path | None:
        if filename is None or self.tmp is None:
            return None
        f = Path(os.fsdecode(filename))
        return self.shown / f.relative_to(self.tmp) if f.is_relative_to(self.tmp) else f

    def _move_to(self, aside: Path) -> None:
        if os.path.lexists(aside):
            raise FileExistsError(aside)
        os.rename(self.path, aside)

    def _publish(self) -> None:
        assert self.tmp is not None
        self.publish(self.tmp)

    def publish(self, finished: Path) -> None:
        """Put the folder ``finished`` (beside the destination) in place: old aside, new in, old deleted.

        The destination is checked again first; if it changed during the run into
        something that may not be replaced, ``finished`` is renamed to a visible
        ``NAME.unpublished-XXXX`` and the error says so.
        """
        finished = Path(finished)
        try:
            self._check_existing(self.path)
        except InputError as exc:
            kept = self._set_aside(finished)
            raise InputError(f"{exc.template} (it changed during the run); the results are in {kept}") from None
        old = None
        with interrupts.held():
            _write_contents(finished)
            (finished / UNFINISHED).unlink(missing_ok=True)
            if os.path.lexists(self.path):
                old = _unique_sibling(self.path, "old", self._move_to)
            os.rename(finished, self.path)
            interrupts.kept(self.shown)
            if old is not None:
                shutil.rmtree(old)


def _holds_anything(path: Path) -> bool:
    """Whether ``path`` exists and is not an empty folder (publishing there would replace something)."""
    if not os.path.lexists(path):
        return False
    return not path.is_dir() or any(os.scandir(path))


def check_unwritten(folder: str | Path, names: tuple[str, ...]) -> Path:
    """``folder`` of a library driver that writes the files ``names`` into it: an existing folder that
    holds none of them, checked before the work (a driver never replaces a file it did not write)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FieldError("folder", excerpt(folder, 120), "is not an existing folder (make it first)")
    taken = [n for n in names if os.path.lexists(folder / n)]
    if taken:
        raise FieldError("folder", excerpt(folder, 120), f"already holds {', '.join(taken)}; give a new or empty "
                         "folder (a driver replaces no file)")
    return folder


def atomic_output_dir(out: Path, overwrite: bool = False, *, unique: bool = False, option: str = OUT) -> OutputDir:
    """An :class:`OutputDir` for ``out`` (``with atomic_output_dir(out) as tmp: ...``)."""
    return OutputDir(out, overwrite, unique=unique, option=option)
