"""Entity layout of wbwarp recordings and the viewer layout (blueprint) saved with them.

Entity paths (``M`` = ensemble members; ``<k>`` = member index, only when ``M > 1``):

=========================  ==========================================  ===========
entity                     content                                     timeline
=========================  ==========================================  ===========
``surface/height``         height field, DepthImage (mm, meter=1000)   ``lap``
``surface/m<k>/height``    the same, one per member when ``M > 1``     ``lap``
``surface[/m<k>]/mesh``    Mesh3D of the surface (``mesh=True`` only)  ``lap``
``profile/cut[/m<k>]``     cut-row profile, LineStrips2D (x mm, h mm)  ``lap``
``profile/measured``       measured profile (x mm, h mm)               ``lap``
``spectrum/cut[/m<k>]``    one-sided |FFT|*dx (mm*m) vs wavelength mm  ``lap``
``spectrum/measured``      the same for the measured profile           ``lap``
``metrics/<name>[/m<k>]``  Scalars: ``rms``, ``wavelength_mm``,        ``lap``
                           ``total_height``
``fit/best_cost``          Scalars                                     ``iteration``
``fit/best_cost/swarm<k>`` Scalars, refinement swarm k's best cost     ``iteration``
``fit/particles``          Points2D in parameter space, coloured       ``iteration``
``fit/best/<name>``        Scalars, best value of each parameter       ``iteration``
``fit/map/landscape``      Image of the global fit's landscape         static
                           (log10 cost; pixel = grid point)
``fit/map/swarms/swarm<k>`` Points2D, refinement swarm k on that grid  ``iteration``
``notes/<topic>``          TextDocument (+ AnyValues), static          --
=========================  ==========================================  ===========

Profiles, spectra and metrics of all members share one view each, so members are a
suffix there; surfaces get one view per member, so the member is a path segment.
"""

from __future__ import annotations

from typing import Literal

import rerun.blueprint as rrb

LAP = "lap"
ITERATION = "iteration"

PROFILE_CUT = "profile/cut"
PROFILE_MEASURED = "profile/measured"
SPECTRUM_CUT = "spectrum/cut"
SPECTRUM_MEASURED = "spectrum/measured"
METRICS = ("rms", "wavelength_mm", "total_height")

FIT_BEST_COST = "fit/best_cost"
FIT_PARTICLES = "fit/particles"
FIT_BEST = "fit/best"
FIT_MAP = "fit/map"
FIT_LANDSCAPE = "fit/map/landscape"
FIT_SWARMS = "fit/map/swarms"

NOTES = "notes"

Kind = Literal["simulate", "fit", "global-fit"]


def member_path(base: str, k: int, members: int) -> str:
    """``base`` for a single member, ``base/m<k>`` for member ``k`` of several."""
    return base if members == 1 else f"{base}/m{k}"


def surface_path(leaf: str, k: int, members: int) -> str:
    """``surface/<leaf>`` for a single member, ``surface/m<k>/<leaf>`` for several."""
    return f"{member_path('surface', k, members)}/{leaf}"


def default_blueprint(kind: Kind = "simulate", members: int = 1, mesh: bool = False) -> rrb.Blueprint:
    """The layout the viewer opens a wbwarp recording with.

    ``simulate``: surface height (one tab per member; with its 3-D mesh when ``mesh``)
    beside the cut profile with the measurement, the spectrum, one time series per metric
    and the notes; the time panel on ``lap``. ``fit``: the particles in parameter space
    beside the best-cost curve, the best parameters and the notes; ``global-fit``: the
    landscape with the refinement swarms on it beside every swarm's best cost and the
    notes. Both fits have a second tab, the best run's cut profile against the measured
    one and its spectrum (on the ``lap`` timeline); the time panel opens on ``iteration``.
    """
    if kind == "simulate":
        return _simulate_blueprint(members, mesh)
    if kind in ("fit", "global-fit"):
        return _fit_blueprint(kind == "global-fit")
    raise ValueError(f"kind must be 'simulate', 'fit' or 'global-fit', got {kind!r}")


def _simulate_blueprint(members: int, mesh: bool) -> rrb.Blueprint:
    if members < 1:
        raise ValueError(f"members must be >= 1, got {members}")
    surfaces = [_surface_views(k, members, mesh) for k in range(members)]
    surface = surfaces[0] if members == 1 else rrb.Tabs(*surfaces, name="surface")
    curves = rrb.Vertical(
        rrb.Spatial2DView(origin="profile", name="cut profile (mm)"),
        rrb.Spatial2DView(origin="spectrum", name="spectrum |FFT|·dx (mm·m) vs wavelength (mm)"),
        rrb.Horizontal(*(rrb.TimeSeriesView(origin=f"metrics/{m}", name=m) for m in METRICS)),
        rrb.TextDocumentView(origin=NOTES, name="notes"),
        row_shares=[3, 3, 2, 1],
    )
    return rrb.Blueprint(rrb.Horizontal(surface, curves), rrb.TimePanel(timeline=LAP))


def _surface_views(k: int, members: int, mesh: bool) -> rrb.Container | rrb.View:
    name = "surface height (mm)" if members == 1 else f"m{k}"
    height = rrb.Spatial2DView(origin=surface_path("height", k, members), name=name)
    if not mesh:
        return height
    mesh_view = rrb.Spatial3DView(origin=surface_path("mesh", k, members), name=f"{name} mesh")
    return rrb.Vertical(height, mesh_view, name=name)


def _fit_blueprint(global_fit: bool) -> rrb.Blueprint:
    if global_fit:
        search = rrb.Spatial2DView(origin=FIT_MAP, name="landscape and refinement swarms")
        series = rrb.Vertical(rrb.TimeSeriesView(origin=FIT_BEST_COST, name="best cost (each swarm's)"),
                              rrb.TextDocumentView(origin=NOTES, name="notes"), row_shares=[3, 2])
    else:
        search = rrb.Spatial2DView(origin=FIT_PARTICLES, name="particles (colour: cost)")
        series = rrb.Vertical(
            rrb.TimeSeriesView(origin=FIT_BEST_COST, name="best cost"),
            rrb.TimeSeriesView(origin=FIT_BEST, name="best parameters"),
            rrb.TextDocumentView(origin=NOTES, name="notes"),
            row_shares=[2, 2, 1],
        )
    best_run = rrb.Vertical(
        rrb.Spatial2DView(origin="profile", name="best run: cut profile against the measured (mm)"),
        rrb.Spatial2DView(origin="spectrum", name="best run: spectrum |FFT|·dx (mm·m) vs wavelength (mm)"),
        name="best run (timeline lap)",
    )
    return rrb.Blueprint(rrb.Horizontal(rrb.Tabs(search, best_run), series), rrb.TimePanel(timeline=ITERATION))
