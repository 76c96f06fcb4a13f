"""wbwarp: batched Warp simulation and PSO fitting of washboard ripples.

Main entry points: :class:`Simulation` (a batch of surfaces stepped lap by lap),
:class:`ModelParams` and :class:`ModelOptions` (what each step computes), and the
modules :mod:`wbwarp.surfaces`, :mod:`wbwarp.profiles`, :mod:`wbwarp.metrics`,
:mod:`wbwarp.fit` and :mod:`wbwarp.viz`.

pyswarms (1.3) configures logging with a file ``report.log`` in the current directory
whenever it is imported, unless ``$LOG_CFG`` names a logging configuration: importing
wbwarp points ``LOG_CFG`` (when unset) at ``pyswarms_logging.yaml`` beside this file,
which only sets the pyswarms logger's level, so no command writes outside its outputs.
"""

import os
from pathlib import Path

os.environ.setdefault("LOG_CFG", str(Path(__file__).with_name("pyswarms_logging.yaml")))

from . import surfaces  # noqa: E402  (after LOG_CFG)
from .params import ModelOptions, ModelParams  # noqa: E402
from .simulation import Simulation  # noqa: E402

__version__ = "0.1.0"
__all__ = ["ModelOptions", "ModelParams", "Simulation", "surfaces", "__version__"]
