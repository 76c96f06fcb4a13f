"""Recorder: real .rrd files written with wbwarp.viz and read back with rerun.chunk.RrdReader."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wbwarp.viz import Recorder, default_blueprint, rerun_subprocess_env

import rerun as rr  # after wbwarp.viz, which sets the telemetry environment first

ENTITIES_PER_FRAME = [
    "surface/height",
    "profile/cut",
    "spectrum/cut",
    "metrics/rms",
    "metrics/wavelength_mm",
    "metrics/total_height",
]


# -- reading recordings back ----------------------------------------------------------


def _chunks(path: Path) -> list[Any]:
    return list(rr.chunk.RrdReader(path).stream())


def rows(path: Path, entity: str, component: str, timeline: str = "lap") -> list[tuple[int, Any]]:
    """(time, value) of every temporal row of ``entity``'s ``component``, sorted by time."""
    out = []
    for chunk in _chunks(path):
        batch = chunk.to_record_batch()
        if chunk.entity_path != f"/{entity}" or chunk.is_static or component not in batch.schema.names:
            continue
        out += zip(batch.column(timeline).to_pylist(), batch.column(component).to_pylist())
    return sorted(out, key=lambda row: row[0])


def static_value(path: Path, entity: str, component: str) -> Any:
    """The last static value of ``entity``'s ``component``."""
    values = [
        chunk.to_record_batch().column(component).to_pylist()[-1]
        for chunk in _chunks(path)
        if chunk.entity_path == f"/{entity}" and chunk.is_static and component in chunk.to_record_batch().schema.names
    ]
    assert values, f"no static {component} on {entity}"
    return values[-1]


def entities(path: Path) -> set[str]:
    return {chunk.entity_path for chunk in _chunks(path)}


def depth_image(value_buffer: list, value_format: list) -> np.ndarray:
    """Decode one logged float32 DepthImage (buffer and format components of one row)."""
    fmt = value_format[0]
    assert fmt["channel_datatype"] == 34  # F32
    return np.frombuffer(bytes(value_buffer[0]), dtype=np.float32).reshape(fmt["height"], fmt["width"])


def logged_field(path: Path, entity: str) -> dict[int, np.ndarray]:
    buffers = rows(path, entity, "DepthImage:buffer")
    formats = dict(rows(path, entity, "DepthImage:format"))
    return {lap: depth_image(buf, formats[lap]) for lap, buf in buffers}


def strip(value: list) -> np.ndarray:
    """The single line strip of one LineStrips2D row as an (n, 2) array."""
    return np.asarray(value[0], dtype=np.float64)


def scalar(value: list) -> float:
    return float(value[0])


def wavy(members: int, ny: int, nx: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (10.0 + rng.random((members, ny, nx))).astype(np.float32)


# -- simulation frames ----------------------------------------------------------------


def test_every_frame_lands_on_its_lap(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    measured = np.sin(np.arange(32) / 3.0)
    with Recorder(path) as rec:
        for lap in (0, 10, 20):
            rec.log_surface_frame(lap, wavy(1, 8, 32, seed=lap), cut_row=2, measured=measured if lap == 10 else None)
        rec.log_measured(25, measured)
    for entity in ENTITIES_PER_FRAME:
        component = {"surface": "DepthImage:buffer", "metrics": "Scalars:scalars"}.get(
            entity.split("/")[0], "LineStrips2D:strips"
        )
        assert [lap for lap, _ in rows(path, entity, component)] == [0, 10, 20], entity
    assert [lap for lap, _ in rows(path, "profile/measured", "LineStrips2D:strips")] == [10, 25]
    assert [lap for lap, _ in rows(path, "spectrum/measured", "LineStrips2D:strips")] == [10, 25]
    reader = rr.chunk.RrdReader(path)
    assert [r.application_id for r in reader.recordings()] == ["wbwarp-simulate"]


def test_start_lap_offsets_the_lap_timeline(tmp_path: Path) -> None:
    path = tmp_path / "resumed.rrd"
    with Recorder(path, start_lap=500) as rec:
        rec.log_surface_frame(0, wavy(1, 4, 16), cut_row=0)
        rec.log_surface_frame(5, wavy(1, 4, 16), cut_row=0)
    assert [lap for lap, _ in rows(path, "metrics/rms", "Scalars:scalars")] == [500, 505]


def test_logged_values_equal_the_input(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    dx_mm, nx, cut_row = 2.5, 64, 3
    heights = wavy(1, 6, nx)
    x_mm = np.arange(nx) * dx_mm
    heights[0, cut_row] = 20.0 + 3.0 * np.sin(2 * np.pi * x_mm / (16 * dx_mm))  # 3 mm at 40 mm
    with Recorder(path, dx_mm=dx_mm) as rec:
        rec.log_surface_frame(7, heights, cut_row=cut_row)

    np.testing.assert_array_equal(logged_field(path, "surface/height")[7], heights[0])
    assert rows(path, "surface/height", "DepthImage:meter")[0][1] == [1000.0]
    profile = strip(rows(path, "profile/cut", "LineStrips2D:strips")[0][1])
    np.testing.assert_allclose(profile, np.column_stack([x_mm, heights[0, cut_row]]), rtol=1e-6)
    spectrum = strip(rows(path, "spectrum/cut", "LineStrips2D:strips")[0][1])
    peak = np.argmax(spectrum[:, 1])
    assert spectrum[peak, 0] == pytest.approx(40.0)
    assert spectrum[peak, 1] == pytest.approx(3.0 * nx / 2 * dx_mm / 1000, rel=1e-5)  # |FFT| * dx_m, mm*m
    assert scalar(rows(path, "metrics/wavelength_mm", "Scalars:scalars")[0][1]) == pytest.approx(40.0)
    assert scalar(rows(path, "metrics/rms", "Scalars:scalars")[0][1]) == pytest.approx(3.0 / np.sqrt(2), rel=1e-5)
    total = scalar(rows(path, "metrics/total_height", "Scalars:scalars")[0][1])
    assert total == pytest.approx(heights[0].sum(dtype=np.float64))
    assert static_value(path, "notes/downsampling", "block_factor") == [1]


def test_large_field_is_block_averaged_and_says_by_how_much(tmp_path: Path) -> None:
    path = tmp_path / "big.rrd"
    heights = wavy(1, 10, 14)
    with Recorder(path, max_cells=20) as rec:  # factor 3: 4 x 5 blocks, edge blocks partial
        rec.log_surface_frame(0, heights, cut_row=9)
    f = 3
    expected = np.array(
        [[heights[0, i : i + f, j : j + f].mean(dtype=np.float64) for j in range(0, 14, f)] for i in range(0, 10, f)]
    )
    logged = logged_field(path, "surface/height")[0]
    assert logged.shape == (4, 5)
    np.testing.assert_allclose(logged, expected, rtol=1e-6)
    assert static_value(path, "notes/downsampling", "block_factor") == [3]
    assert static_value(path, "notes/downsampling", "logged_shape") == [4, 5]
    assert "block-averaged by 3 x 3" in static_value(path, "notes/downsampling", "TextDocument:text")[0]
    profile = strip(rows(path, "profile/cut", "LineStrips2D:strips")[0][1])
    np.testing.assert_allclose(profile[:, 1], heights[0, 9], rtol=1e-6)  # full resolution


def test_each_member_gets_its_own_entities(tmp_path: Path) -> None:
    path = tmp_path / "ensemble.rrd"
    heights = wavy(3, 5, 16)
    with Recorder(path) as rec:
        rec.log_surface_frame(1, heights, cut_row=4)
    found = entities(path)
    assert "/surface/height" not in found and "/profile/cut" not in found
    for k in range(3):
        np.testing.assert_array_equal(logged_field(path, f"surface/m{k}/height")[1], heights[k])
        profile = strip(rows(path, f"profile/cut/m{k}", "LineStrips2D:strips")[0][1])
        np.testing.assert_allclose(profile[:, 1], heights[k, 4], rtol=1e-6)
        total = scalar(rows(path, f"metrics/total_height/m{k}", "Scalars:scalars")[0][1])
        assert total == pytest.approx(heights[k].sum(dtype=np.float64))
        assert static_value(path, f"metrics/rms/m{k}", "SeriesLines:names") == [f"m{k}"]
        assert f"/spectrum/cut/m{k}" in found


def test_mesh_is_decimated_to_the_vertex_budget(tmp_path: Path) -> None:
    path = tmp_path / "mesh.rrd"
    with Recorder(path, mesh=True, mesh_max_cells=50, dx_mm=2.0) as rec:
        rec.log_surface_frame(0, wavy(1, 20, 30), cut_row=0)
    vertices = np.asarray(rows(path, "surface/mesh", "Mesh3D:vertex_positions")[0][1])
    triangles = np.asarray(rows(path, "surface/mesh", "Mesh3D:triangle_indices")[0][1])
    assert 0 < len(vertices) <= 50
    assert triangles.min() >= 0 and triangles.max() < len(vertices)
    assert vertices[:, 0].max() < 30 * 2.0 and vertices[:, 1].max() < 20 * 2.0


def test_bad_frames_are_refused(tmp_path: Path) -> None:
    with Recorder(tmp_path / "bad.rrd") as rec:
        with pytest.raises(ValueError, match="heights"):
            rec.log_surface_frame(0, np.zeros((4, 4)), cut_row=0)
        with pytest.raises(ValueError, match="cut_row"):
            rec.log_surface_frame(0, np.zeros((1, 4, 4)), cut_row=4)
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_surface_frame(0, np.zeros((1, 4, 4)), cut_row=0)


# -- fits -----------------------------------------------------------------------------


def test_fit_iterations(tmp_path: Path) -> None:
    path = tmp_path / "fit.rrd"
    names = ["L0_mm", "b mm"]
    rng = np.random.default_rng(1)
    history = []
    with Recorder(path) as rec:
        for it in range(3):
            positions, costs = rng.random((6, 2)), rng.random(6)
            best = {"L0_mm": 4800.0 + it, "b mm": 50.0 - it}
            rec.log_fit_iteration(it, positions, costs, names, float(costs.min()), best)
            history.append((positions, costs))
    best_cost = rows(path, "fit/best_cost", "Scalars:scalars", timeline="iteration")
    assert [it for it, _ in best_cost] == [0, 1, 2]
    assert [scalar(v) for _, v in best_cost] == pytest.approx([c.min() for _, c in history])
    for (it, value), (positions, costs) in zip(rows(path, "fit/particles", "Points2D:positions", "iteration"), history):
        np.testing.assert_allclose(np.asarray(value), positions, rtol=1e-6)
    colours = np.asarray(rows(path, "fit/particles", "Points2D:colors", "iteration")[0][1], dtype=np.uint32)
    costs = history[0][1]
    assert colours[np.argmin(costs)] == 0xFDE725FF  # viridis yellow = lowest cost
    assert colours[np.argmax(costs)] == 0x440154FF  # viridis purple = highest cost
    b = rows(path, "fit/best/b\\ mm", "Scalars:scalars", timeline="iteration")
    assert [scalar(v) for _, v in b] == [50.0, 49.0, 48.0]
    assert static_value(path, "notes/fit_axes", "parameters") == names


def test_one_parameter_fit_draws_cost_on_y(tmp_path: Path) -> None:
    path = tmp_path / "fit1d.rrd"
    positions, costs = np.array([[1.0], [2.0], [3.0]]), np.array([0.5, np.inf, 0.25])
    with Recorder(path) as rec:
        rec.log_fit_iteration(0, positions, costs, ["b"], 0.25, {"b": 3.0})
    points = np.asarray(rows(path, "fit/particles", "Points2D:positions", "iteration")[0][1])
    np.testing.assert_allclose(points, [[1.0, 0.5], [3.0, 0.25]])  # the non-finite cost is not drawn


# -- lifetime, blueprint, telemetry ---------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("interruption", [RuntimeError("boom"), KeyboardInterrupt()])
def test_recording_cut_short_keeps_what_was_logged(tmp_path: Path, interruption: BaseException) -> None:
    path = tmp_path / "cut_short.rrd"
    with pytest.raises(type(interruption)):
        with Recorder(path) as rec:
            rec.log_surface_frame(0, wavy(1, 4, 16), cut_row=1)
            rec.log_surface_frame(1, wavy(1, 4, 16), cut_row=1)
            raise interruption
    assert [lap for lap, _ in rows(path, "surface/height", "DepthImage:buffer")] == [0, 1]
    assert len(rr.chunk.RrdReader(path).store()) > 0  # the footer (chunk manifest) was written
    verify = subprocess.run(
        [sys.executable, "-m", "rerun_cli", "rrd", "verify", str(path)],
        env=rerun_subprocess_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert verify.returncode == 0, verify.stderr


def _blueprint_origins(path: Path, command: str = "simulate") -> tuple[set[str], list[str]]:
    reader = rr.chunk.RrdReader(path)
    (blueprint,) = reader.blueprints()
    assert blueprint.application_id == f"wbwarp-{command}"
    origins, timelines = set(), []
    for chunk in reader.stream(store=blueprint):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in batch.schema.names:
            origins.update(v[0] for v in batch.column("ViewBlueprint:space_origin").to_pylist())
        if "TimePanelBlueprint:timeline" in batch.schema.names:
            timelines += [v[0] for v in batch.column("TimePanelBlueprint:timeline").to_pylist()]
    return origins, timelines


def test_blueprint_is_saved_with_the_recording(tmp_path: Path) -> None:
    sim, fit = tmp_path / "sim.rrd", tmp_path / "fit.rrd"
    with Recorder(sim, mesh=True) as rec:
        rec.log_surface_frame(0, wavy(2, 4, 16), cut_row=0, measured=np.zeros(16))
    with Recorder(fit, command="fit") as rec:
        rec.log_fit_iteration(0, np.zeros((2, 2)), np.zeros(2), ["a", "b"], 0.0, {"a": 0.0, "b": 0.0})
    origins, timelines = _blueprint_origins(sim)
    assert {"surface/m0/height", "surface/m1/height", "surface/m0/mesh", "profile", "spectrum"} <= origins
    assert {"metrics/rms", "metrics/wavelength_mm", "metrics/total_height"} <= origins
    assert timelines == ["lap"]
    origins, timelines = _blueprint_origins(fit, "fit")
    assert {"fit/particles", "fit/best_cost", "fit/best"} <= origins and timelines == ["iteration"]
    assert {"profile", "spectrum"} <= origins  # the best run's evolution against the measured profile
    with pytest.raises(ValueError, match="kind"):
        default_blueprint("sweep")  # type: ignore[arg-type]


@pytest.mark.slow
def test_telemetry_is_off_in_the_recorder_process(tmp_path: Path) -> None:
    """The recorder's own process has the variables set; no Rerun process leaves analytics."""
    assert os.environ["TELEMETRY_ENABLED"] == "false"
    assert os.environ["RERUN_TELEMETRY_ENABLED"] == "false"
    env = {k: v for k, v in os.environ.items() if "TELEMETRY" not in k and k != "CI"}
    env |= {"XDG_CONFIG_HOME": str(tmp_path / "config"), "XDG_DATA_HOME": str(tmp_path / "data")}
    script = (
        "import json, os, numpy as np\n"
        "from wbwarp.viz import Recorder\n"
        "with Recorder('run.rrd') as rec:\n"
        "    rec.log_surface_frame(0, np.ones((1, 4, 8)), cut_row=0)\n"
        "print(json.dumps({k: os.environ.get(k) for k in ('TELEMETRY_ENABLED', 'RERUN_TELEMETRY_ENABLED')}))\n"
    )
    child = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60
    )
    assert child.returncode == 0, child.stderr
    assert json.loads(child.stdout) == {"TELEMETRY_ENABLED": "false", "RERUN_TELEMETRY_ENABLED": "false"}
    cli_env = rerun_subprocess_env() | {k: env[k] for k in ("XDG_CONFIG_HOME", "XDG_DATA_HOME")}
    assert cli_env["CI"] == "1" and cli_env["TELEMETRY_ENABLED"] == "false"
    verify = subprocess.run(
        [sys.executable, "-m", "rerun_cli", "rrd", "verify", str(tmp_path / "run.rrd")],
        env=cli_env,
        capture_output=True,
        timeout=60,
    )
    assert verify.returncode == 0
    assert not (tmp_path / "config" / "rerun").exists() and not (tmp_path / "data" / "rerun").exists()


def test_one_colour_range_for_the_whole_run(tmp_path: Path) -> None:
    """The height's depth_range is static: the run's range by default, or the one given."""
    frames = [np.full((1, 4, 8), v, dtype=np.float32) + np.arange(8, dtype=np.float32) for v in (1.0, 5.0, -2.0)]
    path = tmp_path / "run.rrd"
    with Recorder(path) as rec:
        for lap, h in enumerate(frames):
            rec.log_surface_frame(lap, h, cut_row=0)
    assert static_value(path, "surface/height", "DepthImage:depth_range") == [[-2.0, 12.0]]
    assert rows(path, "surface/height", "DepthImage:depth_range") == []  # none per frame
    fixed = tmp_path / "fixed.rrd"
    with Recorder(fixed, height_range=(-10.0, 10.0)) as rec:
        rec.log_surface_frame(0, frames[0], cut_row=0)
    assert static_value(fixed, "surface/height", "DepthImage:depth_range") == [[-10.0, 10.0]]
    with pytest.raises(ValueError, match="height_range"):
        Recorder(tmp_path / "bad.rrd", height_range=(3.0, 3.0))


def test_global_fit_landscape_swarms_and_costs_read_back(tmp_path: Path) -> None:
    l0, b = np.linspace(0.0, 300.0, 4), np.linspace(0.0, 40.0, 3)
    costs = np.arange(12, dtype=np.float64).reshape(4, 3) + 1.0
    costs[3, 2] = np.nan
    path = tmp_path / "fit.rrd"
    with Recorder(path, command="fit") as rec:
        rec.log_landscape(costs, (l0, b), ("L0", "b"))
        for it in (1, 2):
            rec.log_swarm_cost(0, it, 5.0 / it)
        rec.log_swarm(0, 2, np.array([[100.0, 20.0], [200.0, 40.0]]), np.array([1.0, 2.0]), ["L0", "b"])
        rec.log_best_cost(2, 1.0)
    image = static_value(path, "fit/map/landscape", "Image:buffer")
    fmt = static_value(path, "fit/map/landscape", "Image:format")[0]
    pixels = np.frombuffer(bytes(image[0]), dtype=np.uint8).reshape(fmt["height"], fmt["width"], 3)
    assert pixels.shape == (3, 4, 3)  # rows: b, columns: L0
    assert tuple(pixels[0, 0]) == (253, 231, 37)  # lowest cost: viridis yellow
    assert tuple(pixels[2, 3]) == (128, 128, 128)  # not finite: grey
    ((it, points),) = rows(path, "fit/map/swarms/swarm0", "Points2D:positions", timeline="iteration")
    assert it == 2 and np.allclose(points, [[1.0, 1.0], [2.0, 2.0]])  # in grid steps of the landscape
    assert [(i, v[0]) for i, v in rows(path, "fit/best_cost/swarm0", "Scalars:scalars", timeline="iteration")] == [
        (1, 5.0), (2, 2.5)]
    origins, timelines = _blueprint_origins(path, "fit")
    assert {"fit/map", "fit/best_cost", "profile", "spectrum"} <= origins and timelines == ["iteration"]
    verify = subprocess.run([sys.executable, "-m", "rerun_cli", "rrd", "verify", str(path)], env=rerun_subprocess_env(),
                            capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stderr


@pytest.mark.parametrize("kept", [True, False])
@pytest.mark.parametrize("ending", [None, KeyboardInterrupt, ValueError])
def test_a_recording_is_written_only_for_a_kept_run_and_named_once_written(
        tmp_path: Path, ending: type[BaseException] | None, kept: bool) -> None:
    from wbwarp.output import OutputFile, is_wbwarp_recording
    from wbwarp.viz.recorder import named_once_written

    path = tmp_path / "run.rrd"
    Recorder(path).close()  # an earlier run's recording, which a run that keeps nothing must not replace
    earlier = path.read_bytes()
    claim = OutputFile(path, overwrite=True, option="--rrd", is_ours=is_wbwarp_recording)
    seen: list[bytes] = []
    with contextlib.suppress(KeyboardInterrupt, ValueError):
        with named_once_written(Recorder(path, claim=claim), lambda: kept, lambda: seen.append(path.read_bytes())) as rec:
            rec.log_surface_frame(0, np.zeros((1, 4, 16)), 2)
            if ending is not None:
                raise ending()
    if kept:  # written in every ending, then named: the name comes after the file
        assert path.read_bytes() != earlier and seen == [path.read_bytes()]
    else:
        assert path.read_bytes() == earlier and seen == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.rrd"]  # no lock, no temporary left
