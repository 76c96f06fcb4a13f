"""Progress bars (tqdm on stderr, shown only on a terminal unless forced off)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tqdm import tqdm


def bar(total: int, desc: str, unit: str, quiet: bool = False) -> tqdm:
    """A progress bar with rate and time estimate; silent when ``quiet`` or not a TTY."""
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit=unit, disable=True if quiet else None, mininterval=0.25, dynamic_ncols=True)
