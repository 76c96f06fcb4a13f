"""What a landscape leaves beside its costs: the heatmap and its Rerun recording (a
:class:`~wbwarp.studies.landscape.LandscapeOutcome` in)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from .. import interrupts

if TYPE_CHECKING:
    from ..studies.landscape import LandscapeOutcome


def write_landscape_outputs(folder: Path, outcome: LandscapeOutcome,
                            write_recording: Callable[[bytes], None] | None = None,
                            on_recorded: Callable[[], None] | None = None) -> None:
    """``landscape.png`` (log-colour heatmap, the best point and the thesis's points marked) into
    ``folder``, drawn under a hidden name and renamed; with ``write_recording``, the heatmap as a
    Rerun recording, its bytes handed to ``write_recording``, then ``on_recorded()`` (e.g. the record
    naming it), the two with Ctrl-C held back: a recording not written is not named."""
    from ..output import written_whole
    from ..studies.landscape import recording
    from .fit_figures import landscape_figure

    with written_whole(Path(folder) / "landscape.png") as part:
        landscape_figure(part, outcome.landscape, outcome.basins, outcome.thesis)
    if write_recording is None:
        return
    data = recording(outcome.landscape)
    with interrupts.held():
        write_recording(data)
        if on_recorded is not None:
            on_recorded()
