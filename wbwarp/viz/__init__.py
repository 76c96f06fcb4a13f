"""Rerun recordings of wbwarp runs, reviewed later in the Rerun viewer.

:class:`~wbwarp.viz.recorder.Recorder` writes one ``.rrd`` file per run (simulation
frames or fit iterations) with a default layout from
:func:`~wbwarp.viz.blueprint.default_blueprint`; ``wbwarp view FILE.rrd`` opens it.

Telemetry. Importing this package turns Rerun's own telemetry off for wbwarp before
``rerun`` is imported (Rerun 0.41.0):

* ``TELEMETRY_ENABLED=false`` is the variable Rerun 0.41 reads for its OpenTelemetry
  stack (off unless ``true``); ``RERUN_TELEMETRY_ENABLED=false`` is wbwarp's own
  convention (set by ``wbwarp.cli.main`` too) and is not read by Rerun 0.41.
* Usage analytics are collected by the ``rerun`` executable (viewer and CLI), not by the
  SDK writing a file. 0.41 documents only the per-user ``rerun analytics disable``; its
  analytics pipeline also stays off when ``CI`` is set, so every Rerun process wbwarp
  starts gets the environment of :func:`rerun_subprocess_env` (``CI=1`` added).

The recorder is imported lazily (``from wbwarp.viz import Recorder`` works) so that
commands which never record do not pay for importing ``rerun``.
"""

from __future__ import annotations

import os
from typing import Any

TELEMETRY_OFF: dict[str, str] = {"RERUN_TELEMETRY_ENABLED": "false", "TELEMETRY_ENABLED": "false"}
"""Environment set in wbwarp's own process before ``rerun`` is imported."""

ANALYTICS_OFF: dict[str, str] = {"CI": "1"}
"""Extra environment for Rerun executables started by wbwarp (analytics skipped on CI)."""

os.environ.update(TELEMETRY_OFF)


def rerun_subprocess_env() -> dict[str, str]:
    """Environment for a ``rerun`` executable started by wbwarp: telemetry and analytics off."""
    return {**os.environ, **TELEMETRY_OFF, **ANALYTICS_OFF}


def __getattr__(name: str) -> Any:
    """Import :class:`Recorder` and :func:`default_blueprint` on first use."""
    if name == "Recorder":
        from .recorder import Recorder

        return Recorder
    if name == "default_blueprint":
        from .blueprint import default_blueprint

        return default_blueprint
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ANALYTICS_OFF", "TELEMETRY_OFF", "Recorder", "default_blueprint", "rerun_subprocess_env"]
