"""wbwarp's optional parts (``pip install 'wbwarp[EXTRA]'``) and the check a command makes
before its work when it needs one.

The core (Warp, numpy, scipy, pyswarms, pyFFTW, tqdm, psutil) runs every simulation and
fit, and is all a headless Dask worker needs. Figures and Rerun recordings need ``viz``,
``--scheduler`` needs ``cluster``, ``--fields`` needs ``fields``, ``wbwarp posterior`` needs ``posterior``.
"""

from __future__ import annotations

import importlib

from .errors import InputError

EXTRAS: dict[str, tuple[str, ...]] = {
    "viz": ("matplotlib", "rerun"),
    "cluster": ("dask", "distributed"),
    "fields": ("zarr", "xarray"),
    "posterior": ("emcee", "arviz", "corner", "h5netcdf"),
}
"""Extra -> the modules it installs."""


def require(extra: str, what: str, modules: tuple[str, ...] | None = None) -> None:
    """Refuse, before the work, ``what`` (the option or command that needs it) when a module of
    ``extra`` (or only ``modules`` of it) cannot be imported: one line naming the install command."""
    for name in modules or EXTRAS[extra]:
        try:
            importlib.import_module(name)
        except ImportError:
            raise InputError(f"{what}: needs {name}, which is not installed; install wbwarp's {extra} extra "
                             f"(pip install 'wbwarp[{extra}]')") from None
