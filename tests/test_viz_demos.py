"""The demos: their recordings read back with rerun's reader against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from test_viz_visualizations import SIMPLE_DEMO_ROS2  # grid_map's simple_demo.yaml

from gridmap.demos import DEMOS, demo_module, image, iterators, move, simple, tutorial
from gridmap.errors import ConfigError, LogReadError, OutputError
from gridmap.viz import RecordingContents


def formula(x, y, t):
    return -0.04 + 0.2 * np.sin(3.0 * t + 5.0 * y) * x


def test_simple_demo_prints_the_papers_geometry(tmp_path):
    result = simple.run(tmp_path / "simple.rrd", duration=0.1)
    assert result.lines[0] == "Created map with size 1.200000 x 2.010000 m (40 x 67 cells)."
    assert tuple(result.grid_map.size) == (40, 67)


def test_simple_demo_elevation_equals_the_formula_at_every_frame(tmp_path):
    path = tmp_path / "simple.rrd"
    simple.run(path, duration=0.2, rate=30.0)  # 6 frames
    contents = RecordingContents(path)
    times = contents.times("world/map/mesh", "Mesh3D:vertex_positions", "sim_time")
    assert times == [round(k / 30 * 1e9) for k in range(6)]
    for t_ns, batch in zip(
        times, contents.values("world/map/mesh", "Mesh3D:vertex_positions"), strict=True
    ):
        vertices = np.asarray(batch)
        assert len(vertices) == 40 * 67
        # a few cells by hand: the corner cell centre (0.585, 0.99) and two inner ones
        for x, y in [(0.585, 0.99), (-0.015, 0.0), (0.285, -0.51)]:
            k = np.argmin(np.hypot(vertices[:, 0] - x, vertices[:, 1] - y))
            assert vertices[k, :2] == pytest.approx((x, y), abs=1e-6)
            assert vertices[k, 2] == pytest.approx(formula(x, y, t_ns * 1e-9), abs=1e-6)
        np.testing.assert_allclose(
            vertices[:, 2], formula(vertices[:, 0], vertices[:, 1], t_ns * 1e-9), atol=1e-6
        )
    assert contents.blueprint_count >= 1
    assert "/description" in contents.entities


def test_tutorial_rmse_falls_after_filtering(tmp_path):
    path = tmp_path / "tutorial.rrd"
    result = tutorial.run(path, steps=4)
    contents = RecordingContents(path)
    noisy = contents.series("stats/rmse_noisy")
    filtered = contents.series("stats/rmse_filtered")
    assert len(noisy) == len(filtered) == 4
    assert (filtered < 0.5 * noisy).all()
    # uniform noise in ±0.015 m has an RMS of 0.015/√3
    np.testing.assert_allclose(noisy, 0.015 / np.sqrt(3), rtol=0.1)
    m = result.grid_map
    # the outliers are gone inside the filtered region, and error = |filtered − elevation|
    region = tutorial.submap_mask(m)
    assert np.isfinite(m["elevation_filtered"][region]).all()
    assert np.isinf(m["elevation_noisy"][region]).any()
    np.testing.assert_allclose(
        m["error"][region], np.abs(m["elevation_filtered"] - m["elevation"])[region], atol=1e-6
    )
    for layer in ("elevation_noisy", "elevation_filtered", "error"):
        assert f"/world/map/layers/{layer}" in contents.entities


def test_tutorial_with_the_mean_in_radius_filter_plugin_also_restores():
    result = tutorial.run(None, steps=2, smoother="mean_in_radius")
    noisy, filtered = result.figures["rmse_noisy"], result.figures["rmse_filtered"]
    assert all(f < 0.6 * n for f, n in zip(filtered, noisy, strict=True))
    region = tutorial.submap_mask(result.grid_map)
    assert np.isfinite(result.grid_map["elevation_filtered"][region]).all()


def test_tutorial_filter_is_the_weighted_mean_in_radius():
    # Brute force over every cell pair against the correlation form.
    rng = np.random.default_rng(0)
    values = rng.normal(size=(9, 11))
    values[rng.random(values.shape) < 0.2] = np.inf
    r, radius = 0.03, 0.1
    fast = tutorial.weighted_mean_in_radius(values, radius, r)
    ii, jj = np.meshgrid(range(9), range(11), indexing="ij")
    for i, j in [(0, 0), (4, 5), (8, 10), (2, 9)]:
        d = r * np.hypot(ii - i, jj - j)
        use = (d <= radius) & np.isfinite(values)
        w = (radius - d[use]) ** 2
        assert fast[i, j] == pytest.approx(np.sum(w * values[use]) / np.sum(w))


def test_iterators_demo_highlights_the_circle_and_the_line(tmp_path):
    path = tmp_path / "it.rrd"
    result = iterators.run(path, iterators=["circle", "line"], cells_per_frame=5)
    contents = RecordingContents(path)
    m = result.grid_map
    # the circle: every cell whose centre is within 0.4 m of (0, −0.15), from the cell centres
    x, y = m.cell_positions()
    inside = np.hypot(x - 0.0, y + 0.15) <= 0.4
    assert result.figures["circle"] == [float(inside.sum())]
    images = contents.values("world/map/layers/type", "Image:buffer")
    circle_final = np.asarray(images[int(np.ceil(inside.sum() / 5)) - 1][0]).reshape(20, 20, 4)
    np.testing.assert_array_equal(circle_final[..., 3] == 255, inside)  # unwrapped == buffer here
    # the line from index (18, 2) to (2, 13): Bresenham visits max(|Δi|, |Δj|) + 1 = 17 cells
    assert result.figures["line"] == [17.0]
    line_final = np.asarray(images[-1][0]).reshape(20, 20, 4)
    assert (line_final[..., 3] == 255).sum() == 17
    assert line_final[18, 2, 3] == line_final[2, 13, 3] == 255


def test_iterators_demo_runs_all_eight_without_recording():
    result = iterators.run(None, cells_per_frame=1000)
    assert set(result.figures) == set(iterators.ITERATOR_NAMES)
    assert result.figures["grid_map"] == [400.0]
    assert result.figures["submap"] == [84.0]  # 12 × 7
    assert result.figures["sliding_window"] == [400.0]
    blurred = result.grid_map["type"]
    assert ((blurred >= 0) & (blurred <= 1)).all()
    assert ((blurred > 0) & (blurred < 1)).any()  # the polygon's edge is blurred


def test_unknown_iterator_lists_the_choices():
    with pytest.raises(ConfigError, match="sliding_window"):
        iterators.run(None, iterators=["zigzag"])


def test_image_demo_height_from_grey_and_colour_from_rgb(tmp_path):
    rgba = np.zeros((6, 4, 4), dtype=np.uint8)
    rgba[..., 0] = np.arange(24).reshape(6, 4) * 10
    rgba[..., 1] = 100
    rgba[..., 2] = 7
    rgba[..., 3] = 255
    rgba[0, 0, 3] = 0  # transparent → empty cell
    source = tmp_path / "pic.png"
    Image.fromarray(rgba, "RGBA").save(source)
    path = tmp_path / "image.rrd"
    result = image.run(path, source, resolution=0.1, min_height=-1.0, max_height=1.0)
    m = result.grid_map
    assert tuple(m.size) == (6, 4)
    grey = np.asarray(Image.open(source).convert("RGB").convert("L"), dtype=np.float64)
    expected = -1.0 + 2.0 * grey / 255.0
    expected[0, 0] = np.nan
    np.testing.assert_allclose(m.get_unwrapped("elevation"), expected, atol=2.5 / 255)
    from gridmap.colors import unpack_rgb

    np.testing.assert_array_equal(unpack_rgb(m.get_unwrapped("color")), rgba[..., :3])
    contents = RecordingContents(path)
    # a coloured image colours the mesh directly
    colors = np.asarray(contents.values("world/map/mesh", "Mesh3D:vertex_colors")[-1])
    assert set(colors & 0xFFFF00) == {(100 << 16) | (7 << 8)}
    assert contents.image("world/map/layers/color").shape == (6, 4, 4)


def test_image_demo_on_grid_maps_terrain(shared_data, tmp_path):
    path = tmp_path / "terrain.rrd"
    result = image.run(path, shared_data / "real" / "grid_map_terrain.png")
    assert tuple(result.grid_map.size) == (500, 500)
    values = result.grid_map["elevation"]
    assert np.nanmin(values) >= -0.1 - 1e-6
    assert np.nanmax(values) <= 0.1 + 1e-6
    # the drawing is grey, so the mesh is coloured by height (turbo), not in grey
    colors = np.asarray(
        RecordingContents(path).values("world/map/mesh", "Mesh3D:vertex_colors")[-1]
    )
    r, g, b = (colors >> 24) & 0xFF, (colors >> 16) & 0xFF, (colors >> 8) & 0xFF
    assert ((np.maximum(r, np.maximum(g, b)) - np.minimum(r, np.minimum(g, b))) > 64).mean() > 0.5


def test_image_demo_missing_image_is_a_clear_error(tmp_path):
    with pytest.raises(LogReadError, match=r"nope\.png: no such image"):
        image.run(None, tmp_path / "nope.png")


def test_move_demo_keeps_data_in_the_overlap(tmp_path):
    path = tmp_path / "move.rrd"
    result = move.run(path, duration=2.0, rate=10.0, methods=["move"])
    m = result.grid_map
    x, y = m.cell_positions()
    values = m["layer"]
    finite = np.isfinite(values)
    # Data that stayed in the map kept its place in the world: it equals the pattern there.
    np.testing.assert_allclose(values[finite], move.pattern(x, y)[finite], atol=1e-6)
    # A cell holds data iff it was inside the map at every step (data leaving is lost):
    # intersect the footprints of the map centres the demo moved through.
    inside = np.ones_like(finite)
    half = 0.5 * np.asarray(move.LENGTH)
    probe = move.make_map()
    for frame in range(21):
        probe.move(move.target(frame / 10.0))
        centre = probe.position
        inside &= (np.abs(x - centre[0]) < half[0]) & (np.abs(y - centre[1]) < half[1])
    np.testing.assert_array_equal(finite, inside)
    assert not m.is_default_start_index()
    contents = RecordingContents(path)
    assert "/buffer" in contents.entities
    assert len(contents.values("world/map/mesh", "Mesh3D:vertex_positions")) == 21


def test_move_demo_set_position_moves_the_data_with_the_map():
    result = move.run(None, duration=1.0, methods=["set_position"])
    m = result.grid_map
    assert np.isfinite(m["layer"]).all()
    assert m.is_default_start_index()
    np.testing.assert_allclose(m["layer"], move.make_map()["layer"])


def test_existing_output_needs_overwrite(tmp_path):
    path = tmp_path / "out.rrd"
    path.write_bytes(b"")
    with pytest.raises(OutputError, match="--overwrite"):
        simple.run(path, duration=0.1)
    simple.run(path, duration=0.1, overwrite=True)
    assert path.stat().st_size > 0


def test_every_listed_demo_has_a_module_with_run_and_main():
    for name in DEMOS:
        module = demo_module(name)
        assert callable(module.run)
        assert callable(module.main)
    with pytest.raises(ConfigError, match="simple, tutorial"):
        demo_module("fancy")


def test_demo_runs_as_a_python_module(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "s.rrd"
    done = subprocess.run(
        [sys.executable, "-m", "gridmap.demos.simple", "--rrd", str(out), "--duration", "0.1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "40 x 67 cells" in done.stdout
    assert out.stat().st_size > 0


def test_demo_applies_grid_maps_own_visualization_config(tmp_path):
    config = tmp_path / "simple_demo.yaml"
    config.write_text(SIMPLE_DEMO_ROS2)
    path = tmp_path / "simple.rrd"
    simple.run(path, duration=0.1, config=config)
    contents = RecordingContents(path)
    points = contents.array("world/map/elevation_points", "Points3D:positions")
    assert len(points) == 40 * 67
    np.testing.assert_allclose(
        points[:, 2], formula(points[:, 0], points[:, 1], 0.1 - 1 / 30), atol=1e-6
    )
    assert "/world/map/elevation_grid" in contents.entities


def test_demo_config_with_a_missing_layer_fails_before_writing(tmp_path):
    config = tmp_path / "bad.yaml"
    config.write_text(
        SIMPLE_DEMO_ROS2.replace(
            "layer: elevation\n        data_min", "layer: height\n        data_min"
        )
    )
    path = tmp_path / "simple.rrd"
    with pytest.raises(ConfigError, match=r"bad\.yaml.*'height'.*elevation"):
        simple.run(path, duration=0.1, config=config)
    assert not path.exists()


def test_tutorial_logs_surface_normals_as_arrows(tmp_path):
    path = tmp_path / "t.rrd"
    result = tutorial.run(path, steps=1)
    contents = RecordingContents(path)
    vectors = contents.array("world/map/surface_normals", "Arrows3D:vectors")
    assert len(vectors) == 40 * 67
    # unit normals scaled by grid_map's 0.06, pointing up
    np.testing.assert_allclose(np.linalg.norm(vectors, axis=1), 0.06, rtol=1e-5)
    assert (vectors[:, 2] > 0).all()
    assert result.grid_map is not None
