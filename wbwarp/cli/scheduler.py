"""``--scheduler`` and ``--scheduler-file``: the commands that evaluate independent chunks of
members on a Dask cluster, and the check of the address made before any folder is.

:func:`cluster_address` turns the options into one address (``local``, or a scheduler's
``tcp://host:port``): a malformed address, a missing or unreadable scheduler file, or
``--scheduler config`` without one in Dask's configuration is refused in one line
before the work (nothing is made). :func:`cluster` then reaches it.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from ..errors import InputError, excerpt

SCHEMES = ("tcp", "tls", "ucx")
"""Address schemes of a Dask scheduler that wbwarp accepts (``host:port`` means ``tcp://``)."""


def add_scheduler_option(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("cluster (needs the cluster extra)")
    where = g.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run the chunks as Dask tasks: 'local' (a cluster of one worker per GPU, or per CPU core, "
                            "on this machine), the address of a running scheduler (tcp://host:8786), or 'config' "
                            "(Dask's scheduler-address: $DASK_SCHEDULER_ADDRESS or ~/.config/dask/); results are the "
                            "same bits as without (default: run here, without Dask)")
    where.add_argument("--scheduler-file", type=Path, default=None, metavar="FILE",
                       help="as --scheduler, the address read from the JSON file `dask scheduler --scheduler-file "
                            "FILE` wrote")


def check_address(address: str, option: str = "--scheduler") -> str:
    """``address`` as Dask takes it (``host:port`` -> ``tcp://host:port``), or one line saying
    what is wrong with it."""
    text = address.strip()
    parts = urlsplit(text if "://" in text else f"tcp://{text}")
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme not in SCHEMES or not parts.hostname or port is None or parts.path not in ("", "/") \
            or parts.query or parts.fragment:
        raise InputError(f"{option} {excerpt(address, 80)}: not a Dask scheduler address (expected 'local', "
                         f"'config' or {'|'.join(SCHEMES)}://HOST:PORT, e.g. tcp://127.0.0.1:8786)")
    return f"{parts.scheme}://{parts.netloc}"


def _from_file(path: Path) -> str:
    try:
        data: Any = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"--scheduler-file {path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"--scheduler-file {path}: not a scheduler file ({excerpt(exc, 80)})") from None
    address = data.get("address") if isinstance(data, dict) else None
    if not isinstance(address, str):
        raise InputError(f"--scheduler-file {path}: names no scheduler address (no \"address\" text in it)")
    return check_address(address, f"--scheduler-file {path}: address")


def _from_config() -> str:
    import dask.config

    address = dask.config.get("scheduler-address", None)
    if address:
        return check_address(str(address), "--scheduler config: scheduler-address")
    file = dask.config.get("scheduler-file", None)
    if file:
        return _from_file(Path(os.path.expanduser(str(file))))
    raise InputError("--scheduler config: Dask's configuration names no scheduler (set $DASK_SCHEDULER_ADDRESS, "
                     "or scheduler-address in ~/.config/dask/*.yaml)")


def cluster_address(args: argparse.Namespace) -> str | None:
    """The cluster of ``--scheduler``/``--scheduler-file`` (None without them), checked, and the
    cluster extra required, before any work."""
    scheduler, file = getattr(args, "scheduler", None), getattr(args, "scheduler_file", None)
    if scheduler is None and file is None:
        return None
    from ..extras import require

    require("cluster", "--scheduler-file" if file is not None else "--scheduler")
    if file is not None:
        return _from_file(file)
    if scheduler.strip() == "local":
        return "local"
    if scheduler.strip() == "config":
        return _from_config()
    return check_address(scheduler)


@contextlib.contextmanager
def cluster(address: str | None) -> Iterator[Any]:
    """A Dask client of ``address`` (:func:`wbwarp.studies.cluster.connect`), or None without one
    (Dask is then not imported)."""
    if address is None:
        yield None
        return
    from ..studies.cluster import connect

    with connect(address) as client:
        yield client
