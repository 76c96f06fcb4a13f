"""``--scheduler`` and ``--scheduler-file`` read into one cluster address, checked before any folder is made.

:func:`cluster_address` turns the options into one address (``local``, or a scheduler's
``tcp://host:port``): a malformed address, a missing or unreadable scheduler file, or
``--scheduler config`` without one in Dask's configuration is refused in one line
before the work (:mod:`wbwarp.studies.cluster` checks it; nothing is made). :func:`cluster`
then reaches it. The options are declared in :func:`wbwarp.cli.options.add_scheduler_options`.
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Iterator
from typing import Any


def cluster_address(args: argparse.Namespace) -> str | None:
    """The cluster of ``--scheduler``/``--scheduler-file`` (None without them), checked, and the
    cluster extra required, before any work."""
    scheduler, file = getattr(args, "scheduler", None), getattr(args, "scheduler_file", None)
    if scheduler is None and file is None:
        return None
    from ..extras import require

    require("cluster", "--scheduler-file" if file is not None else "--scheduler")
    from ..studies.cluster import address_from_config, address_from_file, check_address

    if file is not None:
        return address_from_file(file)
    if scheduler.strip() == "local":
        return "local"
    if scheduler.strip() == "config":
        return address_from_config()
    return check_address(scheduler)


@contextlib.contextmanager
def cluster(address: str | None, lost: str | None = None) -> Iterator[Any]:
    """A Dask client of ``address`` (:func:`wbwarp.studies.cluster.connect`), or None without one
    (Dask is then not imported). Given ``lost`` (what became of the work), a
    :class:`~wbwarp.errors.ClusterError` within is said as one of ``--scheduler``, ending with it."""
    if address is None:
        yield None
        return
    from ..errors import ClusterError
    from ..studies.cluster import connect

    with connect(address) as client:
        try:
            yield client
        except ClusterError as exc:
            if lost is None:
                raise
            raise ClusterError(f"--scheduler {address}: {exc}; {lost}") from None
