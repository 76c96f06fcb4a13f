"""Typed run records: what ``simulate``, ``fit``, ``sweep``, ``speeds``, ``landscape``, ``validate``,
``joint`` and ``posterior`` write beside their results.

Each record is a :class:`msgspec.Struct` whose fields are the JSON keys; their types and ranges
(``Meta(ge=...)``, ``Literal`` choices, the command's kind) are stated once, in the annotations.
The same annotations validate every record read back (:meth:`RunRecord.from_json`, through
:func:`msgspec.convert`) and give the records' JSON Schemas (:func:`json_schema`, committed as
``schemas/<command>.schema.json``). A record that does not fit is refused with one line naming
the file and the field: ``run.json: grid.nx: Expected int >= 1 (the record was edited?)``.

Records gain fields, none is renamed, so tools that read the files keep working. A top-level key
that a record does not know (from a newer wbwarp, or added by another tool, such as the folder
marker of :mod:`wbwarp.output`) is kept in ``extra`` and written back; inside a typed object
(``grid``, ``params``, the model ``options``, ``invocation``...) a key this wbwarp does not know
is dropped. A record without ``schema_version`` (written before version 1) is read as version 0:
its ``initial`` text ``"file PATH"`` gives :attr:`SimulateRecord.initial_file`.

A record is enough to re-run: ``invocation`` holds the command and every parsed option (paths
made absolute, so it resolves from anywhere), which ``wbwarp rerun DIR`` replays into a new
folder (see :mod:`wbwarp.cli.rerun`); its command must be the record's own.

:data:`RECORD_FILES` maps each record file name to its class; :func:`load_record` reads a
folder's record.
"""

import argparse
import importlib.metadata
import json
import platform
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, Self, TypedDict

import msgspec
from msgspec import Meta

from .errors import InputError, excerpt
from .output import json_text, plain
from .params import BACKWARDS, DTYPES, LANDINGS, PARAM_NAMES, PARAM_UNITS, SCHEMES

SCHEMA_VERSION = 1
"""Version of the record layout written by this wbwarp."""

#: Packages whose versions every record names.
RECORDED_PACKAGES = ("wbwarp", "warp-lang", "numpy", "pyfftw", "pyswarms", "rerun-sdk")
#: Packages a record names when the run used a Dask cluster (dask-cuda only where installed).
CLUSTER_PACKAGES = ("dask", "distributed", "dask-cuda")
#: Packages a record names when the run wrote a fields store.
FIELDS_PACKAGES = ("zarr", "xarray", "numcodecs")


def versions(cluster: bool = False, fields: bool = False, extra: tuple[str, ...] = ()) -> dict[str, str]:
    """Versions of wbwarp and of the packages that shape its numbers, with those of Dask
    (``cluster``: the run used a Dask cluster), of Zarr and xarray (``fields``) and of the
    command's own ``extra`` packages (named ``not installed`` where missing)."""
    out = {"python": platform.python_version()}
    optional = (*(CLUSTER_PACKAGES if cluster else ()), *(FIELDS_PACKAGES if fields else ()))
    for dist in (*RECORDED_PACKAGES, *extra, *optional):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            if dist not in optional:
                out[dist] = "not installed"
    return out



Count = Annotated[int, Meta(ge=0)]
"""Laps, steps, members, evaluations, rows, indices: an integer >= 0."""
Seconds = Annotated[float, Meta(ge=0, description="seconds")]
Rate = Annotated[float, Meta(ge=0, description="per second")]
Seed = Annotated[int, Meta(ge=0, le=2**32 - 1, description="seed of every random choice")]
Range = Annotated[list[float], Meta(min_length=2, max_length=2, description="[low, high]")]


class Grid(TypedDict):
    """The lattice of a run (:class:`wbwarp.grid.Grid`)."""

    nx: Annotated[int, Meta(ge=1, description="cells along the travel direction")]
    ny: Annotated[int, Meta(ge=1, description="cells across")]
    dx_mm: Annotated[float, Meta(gt=0, description="cell width, mm")]


def _per_parameter(name: str, value: Any, doc: str) -> Any:
    """A TypedDict with one optional key per model parameter (:data:`wbwarp.params.PARAM_NAMES`)."""
    kind = TypedDict(name, {n: value(n) for n in PARAM_NAMES}, total=False)  # type: ignore[misc]
    kind.__doc__ = doc
    return kind


Params = _per_parameter("Params", lambda n: Annotated[float, Meta(description=f"unit: {PARAM_UNITS[n]}")],
                        "Model parameters by name, each in its unit (:mod:`wbwarp.params`).")
Bounds = _per_parameter("Bounds", lambda n: Range, "[low, high] of each fitted parameter, in its unit.")


class ModelOptions(TypedDict, total=False):
    """How one step is computed (:class:`wbwarp.params.ModelOptions`)."""

    scheme: Literal[SCHEMES]
    landing: Literal[LANDINGS]
    backward: Literal[BACKWARDS]
    dtype: Literal[DTYPES]


class Target(TypedDict):
    """A fit's target: the lab file (or its stand-in, e.g. ``synthetic``) and its lap."""

    file: str | None
    lap: Count


class SweepAxis(TypedDict):
    """One ``--vary NAME=lo:hi:count`` axis of a sweep and its values."""

    name: Literal[PARAM_NAMES]
    lo: float
    hi: float
    count: Annotated[int, Meta(ge=1)]
    values: list[float]


class SweepPlan(TypedDict):
    """The members of a sweep (:class:`wbwarp.studies.sweep_plan.SweepPlan`)."""

    mode: Literal["grid", "one-at-a-time"]
    axes: list[SweepAxis]
    base: Params
    initials: list[str]
    members: Count


class LandscapeAxis(TypedDict):
    """One axis of a landscape: ``count`` values from ``lo`` to ``hi``."""

    lo: float
    hi: float
    count: Annotated[int, Meta(ge=1)]


LandscapeAxes = _per_parameter("LandscapeAxes", lambda n: LandscapeAxis, "The landscape's axes by parameter.")


def _invocation(command: str) -> Any:
    """The ``invocation`` object of a ``command`` record (:func:`invocation`): its command is ``command``."""
    kind = TypedDict(f"{command.capitalize()}Invocation",  # type: ignore[misc]
                     {"command": Literal[command], "options": dict[str, Any], "path_options": list[str], "cwd": str})
    kind.__doc__ = (f"How the {command} run was invoked: its parsed options (paths absolute), which of them are "
                    "paths, and the working folder.")
    return kind


def absolute_target(text: str) -> str:
    """``FILE@LAP`` with FILE made absolute (``--target``)."""
    path, sep, lap = str(text).rpartition("@")
    return f"{Path(path).absolute()}@{lap}" if sep else str(Path(text).absolute())


def split_store_lap(text: str) -> tuple[str, str | None]:
    """``STORE.zarr@LAP`` -> (``STORE.zarr``, ``LAP`` as written); a folder or a store without ``@`` ->
    (the text, None): how a ``continue_from`` is read (:mod:`wbwarp.continuation`) and recorded."""
    path, sep, lap = text.rpartition("@")
    return (path, lap) if sep and path.endswith(".zarr") else (text, None)


def absolute_continue_from(text: str) -> str:
    """``STORE.zarr[@LAP]`` or a folder (``--continue-from``) with the path made absolute, the lap kept
    (:func:`split_store_lap`)."""
    path, lap = split_store_lap(str(text))
    return str(Path(path).absolute()) + ("" if lap is None else f"@{lap}")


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
        elif key == "continue_from" and isinstance(value, str):
            value = absolute_continue_from(value)
        options[key] = value
    return {"command": command, "options": plain(options), "path_options": paths, "cwd": str(Path.cwd())}


def _field_problem(exc: msgspec.ValidationError) -> str:
    """msgspec's ``Expected `int`, got `str` - at `$.grid.nx``` as ``grid.nx: Expected int, got str``."""
    problem, _, at = str(exc).partition(" - at `$")
    problem = excerpt(problem.replace("`", ""), 120)
    path = at.rstrip("`").removeprefix(".")
    return f"{path}: {problem}" if path else problem


class _CommandRecord(msgspec.StructMeta):
    """The records' metaclass: ``class XRecord(Base, command="x")`` derives the record from ``Base`` with
    ``command`` fixed to ``"x"`` (checked on reading), ``invocation`` typed for that command, and the
    file name ``x.json`` (or ``file=``)."""

    def __new__(mcls, name: str, bases: tuple[type, ...], namespace: dict[str, Any], command: str = "",
                file: str = "", **config: Any) -> Any:
        if command:
            fixed = {"__module__": namespace["__module__"], "command": command, "invocation": None,
                     "__annotations__": {"command": Literal[command], "invocation": _invocation(command) | None}}
            bases = (super().__new__(mcls, f"{command.capitalize()}Command", bases, fixed, kw_only=True),)
            namespace |= {"COMMAND": command, "FILE": file or f"{command}.json"}
        return super().__new__(mcls, name, bases, namespace, **config)


class RunRecord(msgspec.Struct, kw_only=True, metaclass=_CommandRecord):
    """Fields every record has. A command's record derives from the base whose fields it shares
    (:class:`InterruptibleRecord`...) with its ``command=`` (see :class:`_CommandRecord`), and adds its own."""

    FILE: ClassVar[str] = ""
    COMMAND: ClassVar[str] = ""

    command: str = ""
    device: dict[str, Any] = {}
    versions: dict[str, str] = {}
    wall_s: Seconds | None = None
    invocation: dict[str, Any] | None = None
    schema_version: Annotated[int, Meta(ge=0, le=SCHEMA_VERSION)] = SCHEMA_VERSION
    extra: dict[str, Any] = {}
    """Not a key: the top-level keys this wbwarp does not know, written back as they came."""

    def to_dict(self) -> dict[str, Any]:
        """The record as strict-JSON data (``extra`` merged in at the top level)."""
        out = msgspec.structs.asdict(self)
        return plain({**out.pop("extra"), **out})

    def to_json(self) -> str:
        """Indented strict JSON (no NaN or Infinity)."""
        return json_text(self.to_dict())

    @classmethod
    def from_dict(cls, data: Any, source: str | Path | None = None) -> Self:
        """A record from its JSON data (from ``source``, named in errors), validated against the class's
        annotations; unknown top-level keys go to ``extra``, missing ones take defaults."""
        where = source or cls.FILE
        known, extra = data, {}
        if isinstance(data, dict):
            version = data.get("schema_version", 0)
            if isinstance(version, int) and not isinstance(version, bool) and version > SCHEMA_VERSION:
                raise InputError(f"{where}: schema_version {version} is newer than this wbwarp reads "
                                 f"({SCHEMA_VERSION}); upgrade wbwarp")
            names = set(cls.__struct_fields__) - {"extra"}
            known = {"schema_version": 0} | {k: v for k, v in data.items() if k in names}
            extra = {k: v for k, v in data.items() if k not in names}
            if known["schema_version"] == 0:
                known = cls._upgrade_v0(known)
        try:
            record = msgspec.convert(known, cls)
        except msgspec.ValidationError as exc:
            raise InputError(f"{where}: {_field_problem(exc)} (the record was edited?)") from None
        record.extra = extra
        return record

    @classmethod
    def _upgrade_v0(cls, data: dict[str, Any]) -> dict[str, Any]:
        text = data.get("initial")
        if "initial_file" in cls.__struct_fields__ and isinstance(text, str) and text.startswith("file "):
            data.setdefault("initial_file", text[5:])
        return data

    @classmethod
    def from_json(cls, text: str | bytes, source: str | Path | None = None) -> Self:
        """Parse and validate ``text`` (from ``source``, named in errors)."""
        where = source or cls.FILE
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError(f"{where}:{exc.lineno}: not valid JSON ({exc.msg})") from None
        except UnicodeDecodeError:
            raise InputError(f"{where}: not valid JSON (not UTF-8 text)") from None
        return cls.from_dict(data, where)

    def initial_path(self) -> Path | None:
        """The lab file the run started from, if the record names one and it still exists."""
        text = getattr(self, "initial_file", None)
        path = Path(text) if text else None
        return path if path is not None and path.is_file() else None


class InterruptibleRecord(RunRecord, kw_only=True):
    """A record of a command that Ctrl-C stops cleanly: it is written with ``interrupted`` true."""

    interrupted: bool = False


class SelfCheckedRecord(InterruptibleRecord, kw_only=True):
    """A record of a command that may aim at a synthetic profile made from ``known`` parameters, and then
    says how close it came to them (``self_check``): ``fit`` and ``posterior``."""

    synthetic: bool = False
    known: Params | None = None
    self_check: dict[str, Any] | None = None


class PerSpeedRecord(InterruptibleRecord, kw_only=True):
    """A record of a command run once per wheel speed (``speeds``, ``validate``, ``joint``): its options and
    the speeds (each with its lab files)."""

    options: dict[str, Any] = {}
    speeds: list[dict[str, Any]] = []


class SimulateRecord(InterruptibleRecord, kw_only=True, command="simulate", file="run.json"):
    """``run.json`` of ``wbwarp simulate``: grid (cells, mm), parameters, laps, timings, final metrics."""

    steps_requested: Count = 0
    steps_done: Count = 0
    start_lap: Count = 0
    start_lap_source: str = ""
    initial: str = ""
    initial_file: str | None = None
    grid: Grid | None = None
    params: Params = {}
    options: ModelOptions = {}
    save_every: Annotated[int, Meta(ge=1)] = 1
    saved_steps: list[Count] = []
    cut_row: Count = 0
    seed: Seed = 0
    rrd: str | None = None
    fields: dict[str, Any] | None = None
    site_updates_per_s: Rate | None = None
    total_height_before_mm: float | None = None
    total_height_after_mm: float | None = None
    final_profile: dict[str, float | None] = {}


class FitRecord(SelfCheckedRecord, kw_only=True, command="fit"):
    """``fit.json`` of ``wbwarp fit``: best parameters and cost, history, swarm, problem and timings.

    ``best`` is the answer (the candidate of lowest fresh expected cost); ``best_cost`` is the
    search's own cost there (one run, or the mean over the search's K replicas: biased low);
    ``expected_cost`` its fresh estimate (mean, se, sd, q10, q90, replicas, noise_mm, seed);
    ``single_run_cost`` one unperturbed run there (one draw); ``region``, ``regime``,
    ``candidates`` and ``replicas`` (the search's ensemble): see :mod:`wbwarp.studies.fitting`.
    """

    best: Params | None = None
    best_cost: float | None = None
    L0_mod_nx: float | None = None
    cost_history: list[float | None] = []
    iterations_done: Count = 0
    n_evaluations: Count = 0
    evaluations_per_s: Rate | None = None
    timings_s: dict[str, Seconds] = {}
    fitted: list[Literal[PARAM_NAMES]] = []
    bounds: Bounds = {}
    fixed: Params = {}
    pso: dict[str, float] = {}
    particles: Count = 0
    iters: Count = 0
    objective: str = ""
    band: str | None = None
    steps: Count = 0
    start_lap: Count = 0
    start_lap_source: str = ""
    targets: list[Target] = []
    initial: str = ""
    initial_file: str | None = None
    grid: Grid | None = None
    options: ModelOptions = {}
    seed: Seed = 0
    cut_row: Count | None = None
    rrd: str | None = None
    final_positions: list[list[float]] = []
    final_costs: list[float | None] = []
    method: str = "pso"
    stages: list[dict[str, Any]] = []
    strategy: dict[str, Any] | None = None
    clamp: dict[str, Any] | None = None
    neighbourhood: dict[str, Any] | None = None
    replicas: dict[str, Any] | None = None
    regime: dict[str, Any] | None = None
    expected_cost: dict[str, Any] | None = None
    single_run_cost: float | None = None
    region: dict[str, Any] | None = None
    candidates: list[dict[str, Any]] = []

    def target_files(self) -> list[tuple[Path, int]]:
        """(file, lap) of each lab target (none for synthetic fits)."""
        return [(Path(t["file"]), int(t["lap"])) for t in self.targets if t.get("file") not in (None, "synthetic")]


class SweepRecord(RunRecord, kw_only=True, command="sweep"):
    """``sweep.json`` of ``wbwarp sweep``: options, the grid of members, best member, sessions."""

    options: dict[str, Any] = {}
    definition: dict[str, Any] = {}
    grid: SweepPlan | None = None
    members: Count = 0
    chunk: Count = 0
    cluster: dict[str, Any] | None = None
    start_lap_source: str = ""
    initial_surfaces: dict[str, str] = {}
    best: dict[str, Any] | None = None
    plots: list[str] = []
    sessions: Count | list[Any] | None = None
    members_per_s: Rate | None = None


class SpeedsRecord(PerSpeedRecord, kw_only=True, command="speeds"):
    """``speeds.json`` of ``wbwarp speeds``: one fit per wheel speed, summary and timings."""

    summary: dict[str, Any] = {}
    fitted: list[Literal[PARAM_NAMES]] = []
    bounds: Bounds = {}
    fixed: Params = {}
    start_lap: Count = 0
    target_lap: Count = 0
    grid: Grid | None = None
    model_options: ModelOptions = {}
    members_per_iteration: Count = 0
    evaluations: Count = 0
    evaluations_per_s: Rate | None = None
    timings_s: dict[str, Seconds] = {}
    method: str = "pso"
    amplitude_metric: str = ""
    cluster: dict[str, Any] | None = None


class LandscapeRecord(InterruptibleRecord, kw_only=True, command="landscape"):
    """``landscape.json`` of ``wbwarp landscape``: axes, costs' bookkeeping, basins, confidence region,
    the thesis's points and the problem (:mod:`wbwarp.studies.landscape`)."""

    axes: LandscapeAxes = {}
    fixed: Params = {}
    evaluations: Count = 0
    members: Count = 0
    chunk: Count = 0
    chunks: Count = 0
    basins: list[dict[str, Any]] = []
    confidence_region: dict[str, Any] | None = None
    replicas: dict[str, Any] | None = None
    region: dict[str, Any] | None = None
    thesis_points: list[dict[str, Any]] = []
    objective: str = ""
    steps: Count = 0
    initial: str = ""
    targets: list[str] = []
    grid: Grid | None = None
    options: ModelOptions = {}
    timings_s: dict[str, Seconds] = {}
    rrd: str | None = None
    scheduler: str | None = None
    cluster: dict[str, Any] | None = None


class ValidateRecord(PerSpeedRecord, kw_only=True, command="validate"):
    """``validate.json`` of ``wbwarp validate``: speeds, laps, variants, objectives, rows and their summary."""

    start_lap: Count = 0
    train_laps: list[Count] = []
    heldout_lap: Count = 0
    variants: list[str] = []
    objectives: list[str] = []
    fixed: Params = {}
    bounds: dict[str, Bounds] = {}
    fit_budget: dict[str, Any] = {}
    grid: Grid | None = None
    model_options: ModelOptions = {}
    rows: list[dict[str, Any]] = []
    objective_summary: list[dict[str, Any]] = []
    evaluations: Count = 0


class JointRecord(PerSpeedRecord, kw_only=True, command="joint"):
    """``joint.json`` of ``wbwarp joint``: the free fits and the laws of L0 against speed, their comparison
    and the onset answer."""

    start_lap: Count = 0
    target_lap: Count = 0
    objective: str = ""
    shared: list[Literal[PARAM_NAMES]] = []
    laws: list[str] = []
    models: list[str] = []
    bounds: Bounds = {}
    fixed: Params = {}
    fit_budget: dict[str, Any] = {}
    fits: dict[str, list[dict[str, Any]]] = {}
    grid: Grid | None = None
    model_options: ModelOptions = {}
    rows: list[dict[str, Any]] = []
    comparison: list[dict[str, Any]] = []
    likelihood: str = ""
    onset: dict[str, Any] = {}
    evaluations: Count = 0


class PosteriorRecord(SelfCheckedRecord, kw_only=True, command="posterior"):
    """``posterior.json`` of ``wbwarp posterior``: per-parameter posterior summary, diagnostics, the stop
    reason, the statistics and their checks, the sampler's settings and the state a ``--resume`` continues."""

    parameters: dict[str, dict[str, float | None]] = {}  # R-hat and ESS are null before a chain can give them
    sampled: list[Literal[PARAM_NAMES]] = []
    fixed: Params = {}
    prior: dict[str, Any] = {}
    start: dict[str, Any] = {}
    stop: dict[str, Any] = {}
    steps: Count = 0
    acceptance_fraction: dict[str, Any] = {}
    likelihood: dict[str, Any] = {}
    statistics: dict[str, Any] = {}
    statistics_check: dict[str, Any] | None = None
    sampler: dict[str, Any] = {}
    checks: list[dict[str, Any]] = []
    sampler_state: dict[str, Any] = {}
    chain_file: str = "chain.nc"
    resumed_from: str | None = None
    evaluations: Count = 0
    start_lap: Count = 0
    targets: list[Target] = []
    initial: str = ""
    grid: Grid | None = None
    options: ModelOptions = {}
    seed: Seed = 0
    marks: dict[str, dict[str, float]] = {}
    saltation: dict[str, Any] | None = None


RECORD_FILES: dict[str, type[RunRecord]] = {
    cls.FILE: cls for cls in (SimulateRecord, FitRecord, SweepRecord, SpeedsRecord, LandscapeRecord, ValidateRecord,
                              JointRecord, PosteriorRecord)}
"""Record file name -> record class, in the order a folder is searched."""

RECORD_KINDS: dict[str, type[RunRecord]] = {cls.COMMAND: cls for cls in RECORD_FILES.values()}
"""Command -> its record class: the kinds :func:`json_schema` knows."""


def load_record(folder: str | Path) -> RunRecord:
    """The record of a ``simulate``, ``fit``, ``sweep``, ``speeds``, ``landscape``, ``validate``, ``joint`` or
    ``posterior`` output folder, validated."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: " + ("is a file, not an output folder" if folder.exists() else "no such folder"))
    for name, cls in RECORD_FILES.items():
        path = folder / name
        if path.is_file():
            return cls.from_json(path.read_bytes(), path)
    names = ", ".join(RECORD_FILES)
    raise InputError(f"{folder}: none of {names} (not an output folder of {', '.join(RECORD_KINDS)})")


def json_schema(kind: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the record of command ``kind`` (``simulate``, ``fit``...), from its
    class's annotations. Keys the schema does not name are allowed (``extra``)."""
    cls = RECORD_KINDS.get(kind)
    if cls is None:
        raise InputError(f"record kind {excerpt(kind, quote=True)}: choose from {', '.join(RECORD_KINDS)}")
    schema = msgspec.json.schema(cls)
    del schema["$defs"][cls.__name__]["properties"]["extra"]  # not a key: the unknown keys, kept at the top level
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": f"wbwarp {kind} record ({cls.FILE}), schema_version {SCHEMA_VERSION}", **schema}


def write_json_schemas(folder: str | Path) -> list[Path]:
    """Write ``<kind>.schema.json`` of every record kind into ``folder`` (the repository's ``schemas/``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / f"{kind}.schema.json" for kind in RECORD_KINDS]
    for kind, path in zip(RECORD_KINDS, paths):
        path.write_text(json.dumps(json_schema(kind), indent=2) + "\n")
    return paths
