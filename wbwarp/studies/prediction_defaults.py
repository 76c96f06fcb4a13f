"""Defaults of the prediction studies: the model variants of ``wbwarp validate``, the laws of ``wbwarp joint``,
the names they share across speeds and the swarms of both (the laps are :data:`wbwarp.defaults.TRAIN_LAPS`
and :data:`~wbwarp.defaults.HELDOUT_LAP`).

Light on purpose (numpy and wbwarp.params only): the command-line help of
``wbwarp validate`` and ``wbwarp joint`` shows them without importing Warp or pyswarms.
"""

from __future__ import annotations

from ..params import PARAM_NAMES


PARTICLES = 20
"""Particles of every swarm (per speed in ``validate``; of the laws and free fits in ``joint``)."""

ITERS = 60
"""Iterations of every swarm, per seed."""

SEEDS = (0, 1, 2)
"""Seeds of the swarms: each fit is run once per seed, the best kept and the spread reported."""

LAWS = {"linear": 1, "kinetic": 2}
"""Law name -> power p of L0 = a0 + a1 v^p (v the wheel speed, m/s)."""


SHAREABLE = tuple(n for n in PARAM_NAMES if n != "L0")
"""The names a law may share across speeds (every parameter but L0, which the law gives)."""


def shared_names() -> tuple[str, ...]:
    """The names a law shares across speeds by default: b, and c where the model has the slope term."""
    return ("b", "c") if "c" in PARAM_NAMES else ("b",)


def default_variants() -> list[str]:
    """``wbwarp validate``'s model variants: ``L0,b``, and the slope law ``L0,b,c`` where the model has c."""
    return ["L0,b", "L0,b,c"] if "c" in PARAM_NAMES else ["L0,b"]
