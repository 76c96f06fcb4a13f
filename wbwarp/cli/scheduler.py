"""The ``--scheduler ADDRESS`` option of the commands that evaluate independent chunks of members."""

from __future__ import annotations

import argparse


def add_scheduler_option(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("cluster")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the chunks as Dask tasks: 'local' (a cluster of one worker per GPU, or per CPU core, "
                        "on this machine) or the address of a running scheduler (tcp://host:8786); results are "
                        "the same bits as without (default: run here, without Dask)")
