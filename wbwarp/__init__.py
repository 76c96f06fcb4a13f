"""wbwarp: batched Warp simulation and PSO fitting of washboard ripples.

Main entry points: :class:`Simulation` (a batch of surfaces stepped lap by lap),
:class:`ModelParams` and :class:`ModelOptions` (what each step computes), and the
modules :mod:`wbwarp.surfaces`, :mod:`wbwarp.profiles`, :mod:`wbwarp.metrics`,
:mod:`wbwarp.fit`, :mod:`wbwarp.records` and :mod:`wbwarp.viz`.

The names are imported on first use (``from wbwarp import Simulation`` works as
usual), so that importing the package, e.g. for ``wbwarp --help``, does not import Warp.
Importing wbwarp has no side effect on the process: pyswarms is kept from writing its
``report.log`` where it is used (:mod:`wbwarp.fit.swarm_logging`), and Dask's loggers are
quietened only while a cluster is connected (:func:`wbwarp.studies.cluster.connect`).
"""

from __future__ import annotations

import importlib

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
