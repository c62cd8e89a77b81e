"""Rerun logging functions, checked by reading the saved .rrd back with rerun's own reader."""

from __future__ import annotations

import numpy as np
import pytest

from gridmap.errors import ConfigError
from gridmap.grid_map import GridMap
from gridmap.viz import (
    RecordingContents,
    close_recording,
    log_grid_map,
    log_point_cloud,
    log_pose,
    log_scalars,
    log_trajectory,
    log_transform,
    new_recording,
    replay_blueprint,
    set_time,
)

STAMP = 1_700_000_000_123_456_789


def wavy_moved_map() -> GridMap:
    """A map moved so its buffer wraps, with NaN and inf holes."""
    m = GridMap(["elevation", "variance"])
    m.set_geometry((0.9, 0.6), 0.05, (0.1, -0.2))
    m.move((0.27, -0.08))
    x, y = m.cell_positions()
    m["elevation"][...] = 0.1 * np.sin(4 * x) + 0.05 * y
    m["variance"][...] = 0.01 + x**2
    m["elevation"][2:4, 5:9] = np.nan
    m["elevation"][7, 1] = np.inf
    return m


def record(tmp_path, log, blueprint=None):
    path = tmp_path / "out.rrd"
    rec = new_recording("test", path, blueprint)
    log(rec)
    close_recording(rec)
    return RecordingContents(path)


def test_mesh_vertices_are_the_finite_cells_at_their_elevation(tmp_path):
    m = wavy_moved_map()

    def log(rec):
        set_time(rec, STAMP)
        log_grid_map(rec, "world/map", m, "elevation", "variance")

    contents = record(tmp_path, log)
    vertices = contents.array("world/map/mesh", "Mesh3D:vertex_positions")
    finite = np.isfinite(m["elevation"])
    assert len(vertices) == finite.sum()
    # Each vertex sits on a cell centre and carries that cell's elevation (looked up by position
    # through the core, independent of the mesh's own cell bookkeeping).
    indices, inside = m.get_indices(vertices[:, :2])
    assert inside.all()
    np.testing.assert_allclose(
        vertices[:, 2], m["elevation"][indices[:, 0], indices[:, 1]], atol=1e-6
    )
    assert len({tuple(i) for i in indices}) == len(indices)
    triangles = contents.array("world/map/mesh", "Mesh3D:triangle_indices")
    assert triangles.max() < len(vertices)
    # Coloured by variance: the vertex colour follows the variance ordering (turbo is monotone
    # in neither channel, so compare against the colour map directly).
    from gridmap.viz.colormaps import apply_colormap

    colors = np.asarray(contents.values("world/map/mesh", "Mesh3D:vertex_colors")[-1])
    expected = apply_colormap(
        m["variance"][indices[:, 0], indices[:, 1]],
        "turbo",
        tuple(np.percentile(m["variance"], [1, 99])),
    )
    packed = (
        expected[:, 0].astype(np.uint32) << 24
        | expected[:, 1].astype(np.uint32) << 16
        | expected[:, 2].astype(np.uint32) << 8
        | expected[:, 3]
    )
    np.testing.assert_array_equal(colors, packed)


def test_layer_images_are_top_down_with_nan_transparent(tmp_path):
    m = wavy_moved_map()
    contents = record(
        tmp_path, lambda rec: (set_time(rec, STAMP), log_grid_map(rec, "world/map", m))
    )
    image = contents.image("world/map/layers/elevation")
    assert image.shape == (*m.size, 4)
    np.testing.assert_array_equal(image[..., 3] == 255, np.isfinite(m.get_unwrapped("elevation")))
    # Row 0 is the +x edge: its alpha pattern is the unwrapped first row.
    # default colour range: the 1st and 99th percentile of the finite values
    finite = m["elevation"][np.isfinite(m["elevation"])]
    assert contents.scalar("world/map/layers/elevation", "value_min") == pytest.approx(
        float(np.percentile(finite, 1))
    )
    assert contents.scalar("world/map/layers/elevation", "value_max") == pytest.approx(
        float(np.percentile(finite, 99))
    )
    assert "/world/map/layers/variance" in contents.entities
    assert contents.values("world/map", "size")[-1] == list(m.size)
    assert contents.values("world/map", "layers")[-1] == ["elevation", "variance"]


def test_time_is_the_given_stamp_on_the_log_time_timeline(tmp_path):
    m = wavy_moved_map()

    def log(rec):
        for k in range(3):
            set_time(rec, STAMP + k * 100_000_000)
            log_scalars(rec, {"count": k})
        log_grid_map(rec, "world/map", m)

    contents = record(tmp_path, log)
    # Rerun's own wall-clock log_time must not replace the log's time.
    assert contents.times("stats/count", "Scalars:scalars", "log_time") == [
        STAMP,
        STAMP + 100_000_000,
        STAMP + 200_000_000,
    ]
    np.testing.assert_array_equal(contents.series("stats/count"), [0, 1, 2])


def test_missing_layers_name_the_map_layers(tmp_path):
    m = wavy_moved_map()
    rec = new_recording("test", tmp_path / "x.rrd")
    with pytest.raises(ConfigError, match=r"height layer 'height'.*elevation, variance"):
        log_grid_map(rec, "world/map", m, "height")
    with pytest.raises(ConfigError, match="colour layer 'color'"):
        log_grid_map(rec, "world/map", m, "elevation", "color")
    close_recording(rec)


def test_point_cloud_drops_invalid_points_and_decimates(tmp_path):
    rng = np.random.default_rng(1)
    xyz = rng.normal(size=(5000, 3))
    xyz[::7] = np.nan
    n_finite = int(np.isfinite(xyz).all(axis=1).sum())

    def log(rec):
        set_time(rec, STAMP)
        assert log_point_cloud(rec, "world/full", xyz, max_points=0) == n_finite
        assert log_point_cloud(rec, "world/small", xyz, max_points=300) == 300
        colors = np.tile([10, 20, 30], (len(xyz), 1)).astype(np.uint8)
        log_point_cloud(rec, "world/rgb", xyz, colors, max_points=50)

    contents = record(tmp_path, log)
    full = contents.array("world/full", "Points3D:positions")
    np.testing.assert_allclose(full, xyz[np.isfinite(xyz).all(axis=1)], rtol=1e-6)
    small = contents.array("world/small", "Points3D:positions")
    assert len(small) == 300
    assert np.isfinite(small).all()
    # Decimated points are a subset of the input.
    assert np.isin(small[:, 0], xyz[:, 0].astype(np.float32)).all()
    assert set(contents.values("world/rgb", "Points3D:colors")[-1]) == {0x0A141EFF}


def test_pose_transform_and_trajectory_round_trip(tmp_path):
    angle = 0.3
    transform = np.eye(4)
    transform[:3, :3] = [
        [np.cos(angle), -np.sin(angle), 0],
        [np.sin(angle), np.cos(angle), 0],
        [0, 0, 1],
    ]
    transform[:3, 3] = (1.0, 2.0, 0.5)
    path = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0]])

    def log(rec):
        set_time(rec, STAMP)
        log_pose(rec, "world/robot", transform)
        log_transform(
            rec, "world/robot/sensor", np.eye(4), parent_frame="base", child_frame="camera"
        )
        log_trajectory(rec, "world/trajectory", path)

    contents = record(tmp_path, log)
    np.testing.assert_allclose(
        contents.array("world/robot", "Transform3D:translation")[0], (1.0, 2.0, 0.5)
    )
    mat = np.asarray(contents.array("world/robot", "Transform3D:mat3x3")[0]).reshape(3, 3)
    # Rerun stores 3x3 matrices column-major.
    np.testing.assert_allclose(mat.T, transform[:3, :3], atol=1e-6)
    assert contents.scalar("world/robot/sensor", "tf_child_frame") == "camera"
    assert contents.scalar("world/robot/sensor", "tf_parent_frame") == "base"
    np.testing.assert_allclose(contents.array("world/trajectory", "LineStrips3D:strips")[0], path)
    assert "/world/robot/body" in contents.entities


def test_blueprint_is_stored_with_the_recording(tmp_path):
    contents = record(tmp_path, lambda rec: log_scalars(rec, {"a": 1.0}), replay_blueprint())
    assert contents.blueprint_count >= 1


def test_bad_transform_shape_is_rejected(tmp_path):
    rec = new_recording("test", tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="4x4"):
        log_pose(rec, "world/robot", np.eye(3))
    close_recording(rec)


def test_replay_blueprint_views_as_stored_in_the_recording(tmp_path):
    contents = record(tmp_path, lambda rec: log_scalars(rec, {"a": 1.0}), replay_blueprint())
    views = {view["name"]: view for view in contents.views}
    fused, raw = views["3-D: elevation_map"], views["3-D: elevation_map_raw"]
    assert fused["class"] == raw["class"] == "3D"
    # each 3-D view hides the other map and its own 2-D layer images
    assert "- world/elevation_map_raw/**" in fused["contents"]
    assert "- world/elevation_map/layers/**" in fused["contents"]
    assert "- world/elevation_map/**" in raw["contents"]
    assert views["elevation"]["origin"] == "world/elevation_map/layers/elevation"
    assert views["point counts"]["class"] == views["timings (ms)"]["class"] == "TimeSeries"
    assert "+ stats/points_in" in views["point counts"]["contents"]
    assert "- stats/points_in" in views["timings (ms)"]["contents"]


def test_point_cloud_colour_forms(tmp_path):
    from gridmap.colors import pack_rgb

    xyz = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    rgb = np.array([[255, 0, 0], [0, 128, 0], [1, 2, 3]], dtype=np.uint8)

    def log(rec):
        set_time(rec, STAMP)
        log_point_cloud(rec, "world/floats", xyz, rgb / 255.0)
        log_point_cloud(rec, "world/packed", xyz, pack_rgb(rgb))
        log_point_cloud(
            rec, "world/rgba", xyz, np.concatenate([rgb, np.full((3, 1), 9, np.uint8)], 1)
        )

    contents = record(tmp_path, log)
    expected = [(int(r) << 24) | (int(g) << 16) | (int(b) << 8) | 255 for r, g, b in rgb]
    assert contents.values("world/floats", "Points3D:colors")[-1] == expected
    assert contents.values("world/packed", "Points3D:colors")[-1] == expected
    assert contents.values("world/rgba", "Points3D:colors")[-1] == [c - 255 + 9 for c in expected]
    rec = new_recording("test", tmp_path / "bad.rrd")
    with pytest.raises(ValueError, match=r"\(N, 3\) or \(N, 4\)"):
        log_point_cloud(rec, "world/bad", xyz, np.zeros((3, 2)))
    close_recording(rec)
