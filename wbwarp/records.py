"""Typed run records: what ``simulate``, ``fit``, ``sweep``, ``speeds``, ``landscape``, ``validate`` and
``joint`` write beside their results.

Each record is a dataclass with a ``schema_version`` and :meth:`RunRecord.to_json` /
:meth:`RunRecord.from_json`; the JSON keys are the field names, so tools that read the
files keep working (records gain fields, none is renamed). A key that a record does not
know (from a newer wbwarp, or added by another tool) is kept in ``extra`` and written
back. A record without ``schema_version`` (written before version 1) is read as
version 0: its ``initial`` text ``"file PATH"`` gives :attr:`initial_file`.

A record is enough to re-run: ``invocation`` holds the command and every parsed option
(paths made absolute, so it resolves from anywhere), which ``wbwarp rerun DIR`` replays
into a new folder (see :mod:`wbwarp.cli.rerun`).

:data:`RECORD_FILES` maps each record file name to its class; :func:`load_record` reads
a folder's record.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import platform
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar, TypeVar

from .errors import InputError, excerpt

SCHEMA_VERSION = 1
"""Version of the record layout written by this wbwarp."""

#: Packages whose versions every record names.
RECORDED_PACKAGES = ("wbwarp", "warp-lang", "numpy", "pyfftw", "pyswarms", "rerun-sdk")
#: Packages a record names when the run used a Dask cluster (dask-cuda only where installed).
CLUSTER_PACKAGES = ("dask", "distributed", "dask-cuda")
#: Packages a record names when the run wrote a fields store.
FIELDS_PACKAGES = ("zarr", "xarray", "numcodecs")


def versions(cluster: bool = False, fields: bool = False) -> dict[str, str]:
    """Versions of wbwarp and of the packages that shape its numbers, with those of Dask
    (``cluster``: the run used a Dask cluster) and of Zarr and xarray (``fields``)."""
    out = {"python": platform.python_version()}
    optional = (*(CLUSTER_PACKAGES if cluster else ()), *(FIELDS_PACKAGES if fields else ()))
    for dist in (*RECORDED_PACKAGES, *optional):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            if dist not in optional:
                out[dist] = "not installed"
    return out


R = TypeVar("R", bound="RunRecord")


def _plain(value: Any) -> Any:
    """``value`` as strict-JSON data: numpy scalars and arrays to Python, Paths to text, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):  # numpy scalar or array
        return _plain(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


_TYPES: dict[str, tuple[type, ...]] = {"int": (int,), "float": (int, float), "str": (str,), "bool": (bool,),
                                       "dict": (dict,), "list": (list,), "None": (type(None),), "Any": (object,)}


def _has_type(value: Any, annotation: str) -> bool:
    """Whether JSON ``value`` fits the field's annotation (outer types only: ``dict[str, float] | None``)."""
    depth, outer = 0, []
    for ch in annotation:  # the annotation without its brackets' contents: "dict | None"
        depth += (ch == "[") - (ch == "]")
        if depth == 0 and ch != "]":
            outer.append(ch)
    for part in (p.strip() for p in "".join(outer).split("|")):
        kinds = _TYPES.get(part, (object,))
        if isinstance(value, bool) and bool not in kinds and object not in kinds:
            continue
        if isinstance(value, kinds):
            return True
    return False


def _check_grid_and_params(name: str, data: dict[str, Any]) -> None:
    """The grid (nx, ny >= 1 integers, dx_mm > 0 finite) and the parameters (numbers) of a record."""
    grid = data.get("grid")
    if isinstance(grid, dict) and grid:
        for key, ok in (("nx", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1),
                        ("ny", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1),
                        ("dx_mm", lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
                         and math.isfinite(v) and v > 0)):
            if key in grid and not ok(grid[key]):
                raise InputError(f"{name}: grid.{key} is {excerpt(json.dumps(grid[key]))}, not a valid "
                                 f"{'cell count' if key != 'dx_mm' else 'cell width'} (the record was edited?)")
    params = data.get("params")
    if isinstance(params, dict):
        for key, value in params.items():
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)):
                raise InputError(f"{name}: params.{excerpt(key)} is {excerpt(json.dumps(value))}, not a number "
                                 "(the record was edited?)")


def absolute_target(text: str) -> str:
    """``FILE@LAP`` with FILE made absolute (``--target``)."""
    path, sep, lap = str(text).rpartition("@")
    return f"{Path(path).absolute()}@{lap}" if sep else str(Path(text).absolute())


def invocation(args: argparse.Namespace, command: str) -> dict[str, Any]:
    """The command and its parsed options, paths absolute: what :mod:`wbwarp.cli.rerun` replays."""
    options: dict[str, Any] = {}
    paths: list[str] = []
    for key, value in vars(args).items():
        if key in ("func", "command"):
            continue
        if isinstance(value, Path):
            paths.append(key)
            value = str(value.absolute())
        elif key == "target" and isinstance(value, list):
            value = [absolute_target(t) for t in value]
        options[key] = value
    return {"command": command, "options": _plain(options), "path_options": paths, "cwd": str(Path.cwd())}


@dataclass
class RunRecord:
    """Fields every record has; subclasses add their command's."""

    FILE: ClassVar[str] = ""
    COMMAND: ClassVar[str] = ""

    command: str = ""
    device: dict[str, Any] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    wall_s: float | None = None
    invocation: dict[str, Any] | None = None
    schema_version: int = SCHEMA_VERSION
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.command = self.command or self.COMMAND

    def to_dict(self) -> dict[str, Any]:
        """The record as strict-JSON data (``extra`` merged in at the top level)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "extra"}
        return _plain({**self.extra, **out})

    def to_json(self) -> str:
        """Indented strict JSON (no NaN or Infinity)."""
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls: type[R], data: dict[str, Any]) -> R:
        """A record from its JSON data; unknown keys go to ``extra``, missing ones take defaults."""
        if not isinstance(data, dict):
            raise InputError(f"{cls.FILE or 'record'}: expected a JSON object, got {type(data).__name__}")
        data = dict(data)
        version = data.get("schema_version", 0)
        if not isinstance(version, int) or version > SCHEMA_VERSION:
            raise InputError(f"{cls.FILE}: schema_version {version!r} is newer than this wbwarp reads "
                             f"({SCHEMA_VERSION}); upgrade wbwarp")
        if version == 0:
            data = cls._upgrade_v0(data)
        data["schema_version"] = version
        names = {f.name for f in fields(cls)} - {"extra"}
        known = {k: v for k, v in data.items() if k in names}
        for f in fields(cls):
            if f.name in known and not _has_type(known[f.name], str(f.type)):
                raise InputError(f"{cls.FILE}: {f.name} is {excerpt(json.dumps(known[f.name]))}, not {f.type} "
                                 "(the record was edited?)")
        _check_grid_and_params(cls.FILE, known)
        if known.get("command", cls.COMMAND) != cls.COMMAND:
            raise InputError(f"{cls.FILE}: command {excerpt(known['command'], quote=True)} is not {cls.COMMAND!r}, "
                             f"the only kind of record {cls.FILE} holds (the record was edited?)")
        return cls(**known, extra={k: v for k, v in data.items() if k not in names})

    @classmethod
    def _upgrade_v0(cls, data: dict[str, Any]) -> dict[str, Any]:
        text = data.get("initial")
        if "initial_file" in {f.name for f in fields(cls)} and isinstance(text, str) and text.startswith("file "):
            data.setdefault("initial_file", text[5:])
        return data

    @classmethod
    def from_json(cls: type[R], text: str, source: str | Path | None = None) -> R:
        """Parse ``text`` (from ``source``, named in errors)."""
        where = source or cls.FILE
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{where}:{exc.lineno}: not valid JSON ({exc.msg})") from None
        try:
            return cls.from_dict(data)
        except InputError as exc:
            text = exc.template
            raise InputError(f"{where}{text[len(cls.FILE):]}" if text.startswith(f"{cls.FILE}:") else text) from None
        except TypeError as exc:
            raise InputError(f"{where}: not a {cls.COMMAND} record ({exc})") from None

    def initial_path(self) -> Path | None:
        """The lab file the run started from, if the record names one and it still exists."""
        text = getattr(self, "initial_file", None)
        path = Path(text) if text else None
        return path if path is not None and path.is_file() else None


@dataclass
class SimulateRecord(RunRecord):
    """``run.json`` of ``wbwarp simulate``: grid (cells, mm), parameters, laps, timings, final metrics."""

    FILE: ClassVar[str] = "run.json"
    COMMAND: ClassVar[str] = "simulate"

    interrupted: bool = False
    steps_requested: int = 0
    steps_done: int = 0
    start_lap: int = 0
    start_lap_source: str = ""
    initial: str = ""
    initial_file: str | None = None
    grid: dict[str, Any] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)
    options: dict[str, str] = field(default_factory=dict)
    save_every: int = 1
    saved_steps: list[int] = field(default_factory=list)
    cut_row: int = 0
    seed: int = 0
    rrd: str | None = None
    fields: dict[str, Any] | None = None
    site_updates_per_s: float | None = None
    total_height_before_mm: float | None = None
    total_height_after_mm: float | None = None
    final_profile: dict[str, float | None] = field(default_factory=dict)


@dataclass
class FitRecord(RunRecord):
    """``fit.json`` of ``wbwarp fit``: best parameters and cost, history, swarm, problem and timings.

    ``best`` is the answer (the candidate of lowest fresh expected cost); ``best_cost`` is the
    search's own cost there (one run, or the mean over the search's K replicas: biased low);
    ``expected_cost`` its fresh estimate (mean, se, sd, q10, q90, replicas, noise_mm, seed);
    ``single_run_cost`` one unperturbed run there (one draw); ``region``, ``regime``,
    ``candidates`` and ``replicas`` (the search's ensemble): see :mod:`wbwarp.studies.fitting`.
    """

    FILE: ClassVar[str] = "fit.json"
    COMMAND: ClassVar[str] = "fit"

    interrupted: bool = False
    synthetic: bool = False
    known: dict[str, float] | None = None
    self_check: dict[str, Any] | None = None
    best: dict[str, float] | None = None
    best_cost: float | None = None
    L0_mod_nx: float | None = None
    cost_history: list[float | None] = field(default_factory=list)
    iterations_done: int = 0
    n_evaluations: int = 0
    evaluations_per_s: float | None = None
    timings_s: dict[str, float] = field(default_factory=dict)
    fitted: list[str] = field(default_factory=list)
    bounds: dict[str, list[float]] = field(default_factory=dict)
    fixed: dict[str, float] = field(default_factory=dict)
    pso: dict[str, float] = field(default_factory=dict)
    particles: int = 0
    iters: int = 0
    objective: str = ""
    band: str | None = None
    steps: int = 0
    start_lap: int = 0
    start_lap_source: str = ""
    targets: list[dict[str, Any]] = field(default_factory=list)
    initial: str = ""
    initial_file: str | None = None
    grid: dict[str, Any] = field(default_factory=dict)
    options: dict[str, str] = field(default_factory=dict)
    seed: int = 0
    cut_row: int | None = None
    rrd: str | None = None
    final_positions: list[list[float]] = field(default_factory=list)
    final_costs: list[float | None] = field(default_factory=list)
    method: str = "pso"
    stages: list[dict[str, Any]] = field(default_factory=list)
    strategy: dict[str, Any] | None = None
    clamp: dict[str, Any] | None = None
    neighbourhood: dict[str, Any] | None = None
    replicas: dict[str, Any] | None = None
    regime: dict[str, Any] | None = None
    expected_cost: dict[str, Any] | None = None
    single_run_cost: float | None = None
    region: dict[str, Any] | None = None
    candidates: list[dict[str, Any]] = field(default_factory=list)

    def target_files(self) -> list[tuple[Path, int]]:
        """(file, lap) of each lab target (none for synthetic fits)."""
        return [(Path(t["file"]), int(t["lap"])) for t in self.targets if t.get("file") not in (None, "synthetic")]


@dataclass
class SweepRecord(RunRecord):
    """``sweep.json`` of ``wbwarp sweep``: options, the grid of members, best member, sessions."""

    FILE: ClassVar[str] = "sweep.json"
    COMMAND: ClassVar[str] = "sweep"

    options: dict[str, Any] = field(default_factory=dict)
    definition: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, Any] = field(default_factory=dict)
    members: int = 0
    chunk: int = 0
    cluster: dict[str, Any] | None = None
    start_lap_source: str = ""
    initial_surfaces: dict[str, str] = field(default_factory=dict)
    best: dict[str, Any] | None = None
    plots: list[str] = field(default_factory=list)
    sessions: int | list[Any] | None = None
    members_per_s: float | None = None


@dataclass
class SpeedsRecord(RunRecord):
    """``speeds.json`` of ``wbwarp speeds``: one fit per wheel speed, summary and timings."""

    FILE: ClassVar[str] = "speeds.json"
    COMMAND: ClassVar[str] = "speeds"

    interrupted: bool = False
    options: dict[str, Any] = field(default_factory=dict)
    speeds: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    fitted: list[str] = field(default_factory=list)
    bounds: dict[str, list[float]] = field(default_factory=dict)
    fixed: dict[str, float] = field(default_factory=dict)
    start_lap: int = 0
    target_lap: int = 0
    grid: dict[str, Any] = field(default_factory=dict)
    model_options: dict[str, str] = field(default_factory=dict)
    members_per_iteration: int = 0
    evaluations: int = 0
    evaluations_per_s: float | None = None
    timings_s: dict[str, float] = field(default_factory=dict)
    method: str = "pso"
    amplitude_metric: str = ""
    cluster: dict[str, Any] | None = None


@dataclass
class LandscapeRecord(RunRecord):
    """``landscape.json`` of ``wbwarp landscape``: axes, basins, confidence region (the rest in ``extra``)."""

    FILE: ClassVar[str] = "landscape.json"
    COMMAND: ClassVar[str] = "landscape"

    interrupted: bool = False


@dataclass
class ValidateRecord(RunRecord):
    """``validate.json`` of ``wbwarp validate``: speeds, variants, rows (the rest in ``extra``)."""

    FILE: ClassVar[str] = "validate.json"
    COMMAND: ClassVar[str] = "validate"

    interrupted: bool = False


@dataclass
class JointRecord(RunRecord):
    """``joint.json`` of ``wbwarp joint``: the joint fits and the onset answer (the rest in ``extra``)."""

    FILE: ClassVar[str] = "joint.json"
    COMMAND: ClassVar[str] = "joint"

    interrupted: bool = False


@dataclass
class PosteriorRecord(RunRecord):
    """``posterior.json`` of ``wbwarp posterior``: per-parameter posterior summary, diagnostics, the stop
    reason, the statistics and their checks, the sampler's settings and the state a ``--resume`` continues."""

    FILE: ClassVar[str] = "posterior.json"
    COMMAND: ClassVar[str] = "posterior"

    interrupted: bool = False
    synthetic: bool = False
    known: dict[str, float] | None = None
    self_check: dict[str, Any] | None = None
    parameters: dict[str, dict[str, float]] = field(default_factory=dict)
    sampled: list[str] = field(default_factory=list)
    fixed: dict[str, float] = field(default_factory=dict)
    prior: dict[str, Any] = field(default_factory=dict)
    start: dict[str, Any] = field(default_factory=dict)
    stop: dict[str, Any] = field(default_factory=dict)
    steps: int = 0
    acceptance_fraction: dict[str, Any] = field(default_factory=dict)
    likelihood: dict[str, Any] = field(default_factory=dict)
    statistics: dict[str, Any] = field(default_factory=dict)
    statistics_check: dict[str, Any] | None = None
    sampler: dict[str, Any] = field(default_factory=dict)
    checks: list[dict[str, Any]] = field(default_factory=list)
    sampler_state: dict[str, Any] = field(default_factory=dict)
    chain_file: str = "chain.nc"
    resumed_from: str | None = None
    evaluations: int = 0
    start_lap: int = 0
    targets: list[dict[str, Any]] = field(default_factory=list)
    initial: str = ""
    grid: dict[str, Any] = field(default_factory=dict)
    options: dict[str, str] = field(default_factory=dict)
    seed: int = 0
    marks: dict[str, dict[str, float]] = field(default_factory=dict)
    saltation: dict[str, Any] | None = None


RECORD_FILES: dict[str, type[RunRecord]] = {
    cls.FILE: cls for cls in (SimulateRecord, FitRecord, SweepRecord, SpeedsRecord, LandscapeRecord, ValidateRecord,
                              JointRecord, PosteriorRecord)}
"""Record file name -> record class, in the order a folder is searched."""


def load_record(folder: str | Path) -> RunRecord:
    """The record of a ``simulate``, ``fit``, ``sweep``, ``speeds``, ``landscape``, ``validate``, ``joint`` or
    ``posterior`` output folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: " + ("is a file, not an output folder" if folder.exists() else "no such folder"))
    for name, cls in RECORD_FILES.items():
        path = folder / name
        if path.is_file():
            return cls.from_json(path.read_text(), path)
    names = ", ".join(RECORD_FILES)
    commands = ", ".join(cls.COMMAND for cls in RECORD_FILES.values())
    raise InputError(f"{folder}: none of {names} (not an output folder of {commands})")
