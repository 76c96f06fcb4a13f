"""What a fit leaves beside ``fit.json``: its figures and its Rerun recording (a :class:`~wbwarp.studies.fitting.FitOutcome` in)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..params import ModelParams

if TYPE_CHECKING:
    from ..fit.strategy import GlobalFit
    from ..studies.fitting import FitOutcome


def write_figures(tmp: Path, outcome: FitOutcome, band: tuple[float, float] | None = None) -> None:
    """``profile_lapNN.png``, ``spectrum_lapNN.png`` per target (``_2``, ``_3``... after ``lapNN`` for further
    targets at the same lap) and ``cost_history.png`` of a fitted outcome, each drawn under a hidden name and
    renamed, so none is left half written (``band``: as given, mm)."""
    from .fit_figures import cost_figure, profile_figure, spectrum_figure
    from ..metrics.objectives import compared_band
    from ..output import written_whole

    def save(name: str, draw: Callable[..., None], *values: object) -> None:
        with written_whole(tmp / name) as part:
            draw(part, *values)

    problem, evaluator, best = outcome.setup.problem, outcome.evaluator, outcome.best
    profiles = evaluator.profiles(ModelParams.broadcast(1, **best))
    x_mm = np.arange(problem.grid.nx) * problem.grid.dx_mm
    seen: dict[int, int] = {}
    for target in problem.targets:
        seen[target.lap] = seen.get(target.lap, 0) + 1
        tag = f"lap{target.lap:02d}" + (f"_{seen[target.lap]}" if seen[target.lap] > 1 else "")
        fitted = profiles[target.lap][0]
        save(f"profile_{tag}.png", profile_figure, x_mm, target.profile, fitted, target.lap)
        band_mm = compared_band(problem.objective.objective, target.profile, problem.grid.dx_mm, band)
        save(f"spectrum_{tag}.png", spectrum_figure, target.profile, fitted, problem.grid.dx_mm,
             target.lap, band_mm)
    save("cost_history.png", cost_figure, outcome.search.cost_history)


def record_best_run(recorder: Any, outcome: FitOutcome) -> None:
    """The best parameters' evolution on timeline ``lap``, measured targets beside it."""
    from ..simulation import Simulation, run_with_snapshots

    problem, evaluator, best = outcome.setup.problem, outcome.evaluator, outcome.best
    sim = Simulation(problem.initial, ModelParams.broadcast(1, **best), problem.options,
                     device=evaluator.device_used)
    targets = {t.lap - problem.start_lap: t.profile for t in problem.targets}
    steps = evaluator.steps
    every = max(1, steps // 20)
    marks = set(range(0, steps + 1, every)) | set(targets)

    def frame(step: int, s: Simulation) -> None:
        if step in marks:
            recorder.log_surface_frame(step, s.heights(), evaluator.cut_row, measured=targets.get(step))

    run_with_snapshots(sim, steps, 1, frame)


def record_global(recorder: Any, found: GlobalFit) -> None:
    """The global fit in the recording: its landscape (2-D fits) as an image, each refinement
    swarm's best cost per iteration and its last particles on the landscape, and the best
    cost of all (iteration 0: the landscape's best grid point)."""
    land = found.landscape
    if len(land.grid.names) == 2:
        recorder.log_landscape(land.costs, land.grid.axes, land.grid.names)
    histories = [fit.cost_history for fit in found.refinements]
    finite = land.costs[np.isfinite(land.costs)]
    best = float(finite.min()) if finite.size else float("inf")
    if np.isfinite(best):
        recorder.log_best_cost(0, best)
    for i in range(max((len(h) for h in histories), default=0)):
        for k, history in enumerate(histories):
            if i < len(history) and np.isfinite(history[i]):
                recorder.log_swarm_cost(k, i + 1, history[i])
                best = min(best, history[i])
        if np.isfinite(best):
            recorder.log_best_cost(i + 1, best)
    for k, fit in enumerate(found.refinements):
        if fit.cost_history and fit.last_positions is not None:
            recorder.log_swarm(k, len(fit.cost_history), fit.last_positions, fit.last_costs, list(fit.space.names))
