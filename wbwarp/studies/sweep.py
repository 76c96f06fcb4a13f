"""Running a sweep: chunks of members as batched simulations, and the rows they give.

Each chunk is one :class:`~wbwarp.simulation.Simulation` of up to ``chunk`` members that
share one initial surface. With targets each initial surface is one
:class:`~wbwarp.fit.problem.Problem` and the chunk is one batch of their
:class:`~wbwarp.fit.evaluator.Evaluator`; without, it runs ``steps`` laps. Every member gives one row
(:data:`CSV_HEADER`) from its cut profile at the final lap:

- ``cost``: the objective against the targets (empty without targets);
- ``wavelength_mm``: dominant wavelength (mm) of the mean-removed profile;
- ``amplitude_mm``: crest-to-trough amplitude (mm; ``nan`` without crest or trough);
- ``rms_mm``: RMS height (mm).

Numbers are written with ``repr`` (exact round trip). A member's row does not depend on
the chunk it ran in nor on the process: the kernel treats members independently and the
metrics use :data:`~wbwarp.metrics.spectra.DETERMINISTIC` spectra, so a resumed sweep
(:mod:`wbwarp.studies.workfolder`) writes the same bytes as an uninterrupted one on the
same device and dtype.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..defaults import batch_members
from ..errors import InputError, excerpt, where
from ..fit.evaluator import Evaluator
from ..fit.problem import Problem
from ..metrics.amplitude import crest_to_trough
from ..metrics.objectives import MultiTargetObjective
from ..metrics.spectra import DETERMINISTIC, dominant_wavelength, rms
from ..params import PARAM_NAMES, ModelOptions, ModelParams
from ..simulation import Simulation
from .sweep_plan import Member, SweepPlan

CSV_HEADER = "member,initial," + ",".join(PARAM_NAMES) + ",cost,wavelength_mm,amplitude_mm,rms_mm"
"""Header line of ``sweep.csv``."""

def default_chunk(ny: int, nx: int) -> int:
    """Members per batch when ``--chunk`` is not given: at most :data:`~wbwarp.defaults.BATCH_CELLS` cells."""
    return batch_members(ny * nx)


@dataclass
class SweepSetup:
    """Everything that determines the rows: surfaces (ny, nx) in mm by name, model, targets."""

    grid: SweepPlan
    surfaces: dict[str, np.ndarray]
    options: ModelOptions
    device: str
    cut_row: int
    dx_mm: float
    steps: int
    start_lap: int
    objective: MultiTargetObjective | None
    start_lap_source: str = ""


@dataclass
class ChunkRunner:
    """Final cut profiles (M, nx) in mm, and costs (M,) with targets, of a chunk of members.

    One simulation (or evaluator, whose problems are the initial surfaces) is kept and
    reused while chunks keep the same size.
    """

    setup: SweepSetup
    _sim: Simulation | None = field(default=None, repr=False)
    _evaluator: Evaluator | None = field(default=None, repr=False)

    def __call__(self, initial: str, params: ModelParams) -> tuple[np.ndarray, np.ndarray | None]:
        s = self.setup
        if s.objective is None:
            return self._simulate(initial, params), None
        if self._evaluator is None:
            self._evaluator = Evaluator([Problem(h, s.objective, s.start_lap, s.options, s.dx_mm, s.cut_row, name=name)
                                         for name, h in s.surfaces.items()], device=s.device)
        result = self._evaluator.evaluate(params, list(s.surfaces).index(initial))
        return result.profiles[max(s.objective.laps)], result.costs

    def _simulate(self, initial: str, params: ModelParams) -> np.ndarray:
        s = self.setup
        if self._sim is None or self._sim.members != params.members:
            self._sim = Simulation(s.surfaces[initial], params, s.options, device=s.device)
        else:
            self._sim.reset(heights=s.surfaces[initial], params=params)
        self._sim.run(s.steps)
        return self._sim.profiles(s.cut_row).astype(np.float64)


def chunks(members: list[Member], start: int, size: int) -> Iterator[list[Member]]:
    """Members from index ``start`` in runs of at most ``size`` that share one initial surface."""
    chunk: list[Member] = []
    for m in members[start:]:
        if chunk and (len(chunk) == size or m.initial != chunk[0].initial):
            yield chunk
            chunk = []
        chunk.append(m)
    if chunk:
        yield chunk


def chunk_params(chunk: list[Member]) -> ModelParams:
    """The parameters of a chunk's members as one batch."""
    return ModelParams.broadcast(len(chunk), **{n: np.array([m.params[n] for m in chunk]) for n in PARAM_NAMES})


def profile_metrics(final: np.ndarray, dx_mm: float) -> dict[str, np.ndarray]:
    """Dominant wavelength, crest-to-trough amplitude and RMS (mm) of cut profiles (M, nx)."""
    wavelength, _ = dominant_wavelength(final - final.mean(axis=1, keepdims=True), dx_mm, DETERMINISTIC)
    return {"wavelength_mm": np.asarray(wavelength), "amplitude_mm": np.asarray(crest_to_trough(final, dx_mm)),
            "rms_mm": np.asarray(rms(final))}


def format_rows(chunk: list[Member], final: np.ndarray, costs: np.ndarray | None, dx_mm: float) -> list[str]:
    """The csv lines (no newline) of a chunk, in :data:`CSV_HEADER` order."""
    metrics = profile_metrics(final, dx_mm)
    lines = []
    for k, m in enumerate(chunk):
        cost = "" if costs is None else repr(float(costs[k]))
        fields = [str(m.index), m.initial, *(repr(float(m.params[n])) for n in PARAM_NAMES), cost,
                  *(repr(float(metrics[c][k])) for c in ("wavelength_mm", "amplitude_mm", "rms_mm"))]
        lines.append(",".join(fields))
    return lines


def check_rows(rows: list[str], members: list[Member], has_cost: bool, path: Path) -> None:
    """Refuse resumed rows (csv lines of ``path``, from line 2) that this sweep could not
    have written: a wrong column count, a member index, initial surface or parameter that
    differs from the grid's, a cost where there is none (or none where there is one), or a
    metric that is not a number (as ``repr(float)`` writes them, ``nan`` included)."""
    columns = CSV_HEADER.split(",")
    if len(rows) > len(members):
        raise InputError(f"{path}: {len(rows)} rows, but the sweep has {len(members)} members")
    for k, (row, m) in enumerate(zip(rows, members)):
        line = where(path, k + 2)
        fields = row.split(",")
        if len(fields) != len(columns):
            raise InputError(f"{line}: expected {len(columns)} columns, got {len(fields)}: {excerpt(row, 60)}")
        expected = [str(m.index), m.initial, *(repr(float(m.params[n])) for n in PARAM_NAMES)]
        for name, got, want in zip(columns, fields, expected):
            if got != want:
                raise InputError(f"{line}: {name} is {excerpt(got)}, member {k} of the grid has {want}")
        cost, metrics = fields[len(expected)], fields[len(expected) + 1:]
        if (cost != "") != has_cost:
            raise InputError(f"{line}: cost {excerpt(cost)}: " + ("expected a number (the sweep has targets)"
                                                                   if has_cost else "expected none (no targets)"))
        for name, value in zip(columns[len(expected) + (0 if has_cost else 1):], ([cost] if has_cost else []) + metrics):
            try:
                float(value)
            except ValueError:
                raise InputError(f"{line}: {name} {excerpt(value)} is not a number") from None
