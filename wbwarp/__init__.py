"""wbwarp: batched Warp simulation and PSO fitting of washboard ripples.

Main entry points: :class:`Simulation` (a batch of surfaces stepped lap by lap),
:class:`ModelParams` and :class:`ModelOptions` (what each step computes), and the
modules :mod:`wbwarp.surfaces`, :mod:`wbwarp.profiles`, :mod:`wbwarp.metrics`,
:mod:`wbwarp.fit`, :mod:`wbwarp.records` and :mod:`wbwarp.viz`.

The names are imported on first use (``from wbwarp import Simulation`` works as
usual), so that importing the package, e.g. for ``wbwarp --help``, does not import Warp.

pyswarms (1.3) configures logging with a file ``report.log`` in the current directory
whenever it is imported, unless ``$LOG_CFG`` names a logging configuration: importing
wbwarp points ``LOG_CFG`` (when unset) at ``pyswarms_logging.yaml`` beside this file,
which only sets the pyswarms logger's level, so no command writes outside its outputs.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

os.environ.setdefault("LOG_CFG", str(Path(__file__).with_name("pyswarms_logging.yaml")))

__version__ = "0.1.0"
__all__ = ["ModelOptions", "ModelParams", "Simulation", "surfaces", "__version__"]

_LAZY = {"ModelOptions": ".params", "ModelParams": ".params", "Simulation": ".simulation", "surfaces": ".surfaces"}


def __getattr__(name: str) -> object:
    if name not in _LAZY:
        raise AttributeError(f"module 'wbwarp' has no attribute {name!r}")
    module = importlib.import_module(_LAZY[name], __name__)
    value = module if name == "surfaces" else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
