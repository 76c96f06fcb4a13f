"""How often the clamp acts: the fraction of jumps with L = L0 + b*h < 0 cut to 0.

With the clamp (``--backward clamp``, the default and the thesis code's), L0 and
``L0 mod nx`` give the same run only when neither run ever clamps a jump: then every
destination ``round(x + L) mod nx`` is the same. :func:`clamp_report` says whether that
holds for a fitted run, so that ``L0_mod_nx`` is reported as equivalent only then.
"""

from __future__ import annotations

import numpy as np

from .. import reference
from ..params import ModelParams
from .problem import Problem


def clamp_fraction(problem: Problem, params: ModelParams) -> np.ndarray:
    """Per member: jumps whose length L0 + b*h (+ c*slope) was negative, over all cells and laps of the
    problem's run (from its start lap to its last target lap), as a fraction in [0, 1].

    The run is the float64 numpy reference of the problem's scheme; h is the field the
    jump length is computed from (the crept field for ``cellbedform``, h - Q for ``paper``).
    Counted whatever ``backward`` is (with ``allow`` those jumps wrap instead).
    """
    h = np.repeat(problem.initial[None], params.members, axis=0)
    cut = np.zeros(params.members)
    for _ in range(problem.steps):
        height = h if problem.options.scheme == "paper" else reference.creep(h, params.D)
        source = h - params.Q[:, None, None] if problem.options.scheme == "paper" else height
        cut += np.count_nonzero(reference.jump_length(source, params, "allow", height) < 0, axis=(1, 2))
        h = reference.step(h, params, problem.options)
    return cut / max(problem.steps * h[0].size, 1)


def clamp_report(problem: Problem, best: dict[str, float]) -> dict[str, float | bool | str]:
    """The clamp fraction of the run at ``best`` and at L0 mod nx, and whether the two agree."""
    nx = problem.initial.shape[1]
    mod = float(np.mod(best["L0"], nx))
    both = ModelParams.broadcast(2, **{**best, "L0": np.array([best["L0"], mod])})
    f, f_mod = (float(v) for v in clamp_fraction(problem, both))
    same = problem.options.backward == "allow" or (f == 0.0 and f_mod == 0.0) or mod == best["L0"]
    note = (f"L0 lies in [0, nx = {nx}): L0 mod nx is L0 itself" if mod == best["L0"] else
            "L0 and L0 mod nx give the same run (no jump is clamped in either)" if same else
            f"L0 mod nx is NOT equivalent: the clamp cuts {f:.3%} of the jumps at L0 and {f_mod:.3%} at L0 mod nx")
    return {"clamp_fraction": f, "L0_mod_nx": mod, "clamp_fraction_L0_mod_nx": f_mod, "L0_mod_nx_equivalent": same,
            "L0_mod_nx_note": note}
