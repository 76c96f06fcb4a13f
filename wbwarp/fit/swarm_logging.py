"""pyswarms (1.3) without its ``report.log``: the names wbwarp uses, imported and made quietly.

Every pyswarms ``Reporter`` (made when pyswarms is imported and again inside each
optimiser and topology) configures logging: from the file ``$LOG_CFG`` names when set,
else with a root handler writing ``report.log`` in the current folder. Here ``$LOG_CFG``
points at ``pyswarms_logging.yaml`` (which only sets the pyswarms logger's level) for
exactly those moments, unless the user set it, and is restored afterwards: importing
wbwarp changes neither the environment nor the caller's logging.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

CONFIG = Path(__file__).resolve().parents[1] / "pyswarms_logging.yaml"
"""The logging configuration pyswarms reads through ``$LOG_CFG``."""


@contextlib.contextmanager
def pyswarms_log_config() -> Iterator[None]:
    """``$LOG_CFG`` names :data:`CONFIG` inside the block (left alone when the user set it)."""
    if "LOG_CFG" in os.environ:
        yield
        return
    os.environ["LOG_CFG"] = str(CONFIG)
    try:
        yield
    finally:
        os.environ.pop("LOG_CFG", None)


with pyswarms_log_config():
    from pyswarms.backend.operators import compute_pbest
    from pyswarms.single import GlobalBestPSO as _GlobalBestPSO


def GlobalBestPSO(**kwargs: Any) -> _GlobalBestPSO:  # noqa: N802 - stands for the pyswarms class
    """``pyswarms.single.GlobalBestPSO(**kwargs)``, made under :func:`pyswarms_log_config`."""
    with pyswarms_log_config():
        return _GlobalBestPSO(**kwargs)


__all__ = ["GlobalBestPSO", "compute_pbest", "pyswarms_log_config"]
