"""wbwarp: batched Warp simulation and PSO fitting of washboard ripples.

Main entry points: :class:`Simulation` (a batch of surfaces stepped lap by lap),
:class:`ModelParams` and :class:`ModelOptions` (what each step computes), and the
modules :mod:`wbwarp.surfaces`, :mod:`wbwarp.profiles`, :mod:`wbwarp.metrics`,
:mod:`wbwarp.fit` and :mod:`wbwarp.viz`.
"""

from . import surfaces
from .params import ModelOptions, ModelParams
from .simulation import Simulation

__version__ = "0.1.0"
__all__ = ["ModelOptions", "ModelParams", "Simulation", "surfaces", "__version__"]
