"""ElevationMapper end to end: filters, transforms, robot-centric move, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gridmap.errors import MappingError
from gridmap.mapping import FUSED_LAYERS, RAW_LAYERS, ElevationMapper, MappingConfig

# a sensor 1 m above the base, looking straight down (sensor z → map −z)
DOWN = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 1.0], [0, 0, 0, 1]])
SIGMA = 0.01


def _cfg(**kw) -> MappingConfig:
    base = {
        "length_in_x": 1.0,
        "length_in_y": 1.0,
        "resolution": 0.1,
        "min_variance": 1e-6,
        "max_variance": 1e-2,
        "sensor_processor": {"type": "structured_light", "normal_factor_a": SIGMA},
        "enable_visibility_cleanup": False,
    }
    base.update(kw)
    return MappingConfig(**base)


def _pose(x=0.0, y=0.0, z=0.0, yaw=0.0) -> np.ndarray:
    t = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:3, 3] = (x, y, z)
    return t


def _ground(xs, ys, height=0.0):
    """Sensor-frame points of ground at ``height`` below the DOWN sensor at the base origin."""
    x, y = np.meshgrid(xs, ys, indexing="ij")
    depth = 1.0 - height
    return np.stack([x.ravel(), -y.ravel(), np.full(x.size, depth)], axis=1).astype(np.float32)


def test_layers_and_a_single_point():
    mapper = ElevationMapper(_cfg())
    assert mapper.raw_map.layers == list(RAW_LAYERS)
    stats = mapper.add_point_cloud(
        np.array([[0.02, -0.03, 0.8]], dtype=np.float32), 10**9, DOWN, _pose()
    )
    assert stats.points_used == 1 and stats.cells_initialized == 1
    m = mapper.raw_map
    idx = m.get_index((0.02, 0.03))
    assert m.at("elevation", idx) == pytest.approx(0.2)
    assert m.at("variance", idx) == pytest.approx(SIGMA**2)
    assert m.at("sensor_z_at_lowest_scan", idx) == pytest.approx(1.0)
    assert m.timestamp == 10**9
    assert set(stats.timings) == {"motion", "points", "update", "clean"}
    fused = mapper.fuse()
    assert fused.layers[:4] == list(FUSED_LAYERS)
    assert fused.at("elevation", fused.get_index((0.02, 0.03))) == pytest.approx(0.2)


def test_filters_depth_cutoff_height_limits_nan_and_no_return():
    cfg = _cfg(
        sensor_processor={
            "type": "structured_light",
            "normal_factor_a": SIGMA,
            "cutoff_min_depth": 0.3,
            "cutoff_max_depth": 1.5,
            "ignore_points_above": 0.5,
            "ignore_points_below": -0.5,
        }
    )
    mapper = ElevationMapper(cfg)
    pts = np.array(
        [
            [0.0, 0.0, 1.2],  # height −0.2: kept
            [0.1, 0.0, np.nan],  # NaN
            [0.0, 0.0, 0.0],  # no return
            [0.2, 0.0, 0.2],  # depth below cutoff
            [0.2, 0.1, 1.6],  # depth above cutoff
            [0.3, 0.1, 0.4],  # height 0.6 above the base: above the limit
            [0.3, 0.2, 1.0],  # height 0: kept
        ],
        dtype=np.float32,
    )
    stats = mapper.add_point_cloud(pts, 1, DOWN, _pose(z=0.1))
    assert (stats.points_in, stats.points_finite) == (7, 5)
    assert stats.points_after_depth == 3
    # base at z = 0.1: limits are [−0.4, 0.6]; point heights 0.1−0.2+…: 1.1−1.2 = −0.1, 0.7, 0.1
    assert stats.points_after_height == 2
    assert stats.points_used == 2


def test_voxel_grid_averages():
    cfg = _cfg(
        sensor_processor={
            "type": "structured_light",
            "normal_factor_a": SIGMA,
            "apply_voxelgrid_filter": True,
            "voxelgrid_filter_size": 0.05,
        }
    )
    mapper = ElevationMapper(cfg)
    pts = np.array([[0.01, 0.01, 1.01], [0.02, 0.02, 1.02], [0.31, 0.31, 1.01]], dtype=np.float32)
    stats = mapper.add_point_cloud(pts, 1, DOWN, _pose())
    assert stats.points_after_voxel == 2
    m = mapper.raw_map
    assert m.at("elevation", m.get_index((0.015, -0.015))) == pytest.approx(1 - 1.015, abs=1e-6)


def test_robot_centric_map_follows_the_track_point():
    cfg = _cfg(track_point_x=0.2)
    mapper = ElevationMapper(cfg)
    # positions at cell centres (cell edges fall on multiples of 0.1 here)
    mapper.add_point_cloud(_ground([0.05], [0.05]), 1, DOWN, _pose())
    assert np.allclose(mapper.raw_map.position, (0.2, 0.0))
    m = mapper.raw_map
    before = m.at("elevation", m.get_index((0.05, 0.05)))
    assert before == pytest.approx(0.0, abs=1e-6)
    # track point (0.2, 0) in the base frame, robot at x = 0.3 facing +y → (0.3, 0.2)
    mapper.add_point_cloud(_ground([0.05], [0.05]), 2, DOWN, _pose(x=0.3, yaw=math.pi / 2))
    assert np.allclose(m.position, (0.3, 0.2))
    assert m.at("elevation", m.get_index((0.05, 0.05))) == before  # kept through the move
    # the second point: base (0.05, 0.05) rotated by 90° → (−0.05, 0.05), + (0.3, 0)
    assert np.isfinite(m.at("elevation", m.get_index((0.25, 0.05))))
    # moving far away clears everything
    mapper.add_point_cloud(_ground([0.05], [0.05]), 3, DOWN, _pose(x=5.0))
    assert np.count_nonzero(np.isfinite(m.get("elevation"))) == 1


def test_motion_update_inside_add_grows_variance():
    mapper = ElevationMapper(_cfg())
    cov0 = np.zeros((6, 6))
    mapper.add_point_cloud(_ground([0.0], [0.0]), 10**9, DOWN, _pose(), cov0)
    m = mapper.raw_map
    idx = m.get_index((0.0, 0.0))
    v0 = m.at("variance", idx)
    cov1 = np.diag([0.0, 0.0, 4e-4, 0.0, 0.0, 0.0])
    stats = mapper.update_motion(_pose(), cov1, 2 * 10**9)
    assert stats.motion_updated
    assert m.at("variance", idx) == pytest.approx(v0 + 4e-4, rel=1e-5)


def test_bad_input_never_poisons_the_map():
    mapper = ElevationMapper(_cfg())
    pts = _ground(np.linspace(-0.3, 0.3, 7), np.linspace(-0.3, 0.3, 7))
    mapper.add_point_cloud(pts, 10**9, DOWN, _pose(), np.zeros((6, 6)))
    good = {k: mapper.raw_map.get(k).copy() for k in ("elevation", "variance")}
    t = 2 * 10**9

    empty = mapper.add_point_cloud(np.full((5, 3), np.nan, np.float32), t, DOWN, _pose())
    assert empty.skipped and mapper.summary["empty_cloud"] == 1
    far = mapper.add_point_cloud(np.array([[50.0, 0, 1.0]], np.float32), t, DOWN, _pose())
    assert far.skipped and far.points_in_map == 0

    nan_cov = np.full((6, 6), np.nan)
    stats = mapper.add_point_cloud(pts, t, DOWN, _pose(), nan_cov)
    assert stats.warnings and mapper.summary["bad_covariance"] == 1
    non_psd = -np.eye(6)
    stats = mapper.add_point_cloud(pts, t + 1, DOWN, _pose(), non_psd)
    assert mapper.summary["non_psd_covariance"] == 1
    bad_pose = _pose()
    bad_pose[0, 3] = np.nan
    stats = mapper.add_point_cloud(pts, t + 2, DOWN, bad_pose)
    assert "base_to_map" in stats.skipped
    # time going backwards beyond time_tolerance (0 s) → the cloud is refused
    stale = mapper.add_point_cloud(pts, 10**9, DOWN, _pose())
    assert "time_tolerance" in stale.skipped and mapper.summary["stale_stamp"] == 1

    e = mapper.raw_map.get("elevation")
    v = mapper.raw_map.get("variance")
    assert np.array_equal(np.isfinite(e), np.isfinite(good["elevation"]))
    assert np.isfinite(v[np.isfinite(e)]).all()
    fused = mapper.fuse()
    assert np.array_equal(np.isfinite(fused.get("elevation")), np.isfinite(e))


def test_time_tolerance_admits_slightly_older_clouds():
    mapper = ElevationMapper(_cfg(time_tolerance=0.5))
    mapper.add_point_cloud(_ground([0.0], [0.0]), 10 * 10**9, DOWN, _pose())
    stats = mapper.add_point_cloud(_ground([0.1], [0.0]), int(9.7 * 10**9), DOWN, _pose())
    assert not stats.skipped and stats.points_used == 1
    stats = mapper.add_point_cloud(_ground([0.1], [0.0]), 9 * 10**9, DOWN, _pose())
    assert stats.skipped


def test_map_larger_than_memory_is_refused():
    with pytest.raises(MappingError, match="GB"):
        ElevationMapper(MappingConfig(length_in_x=1000.0, length_in_y=1000.0, resolution=0.01))
    with pytest.raises(MappingError, match="max_map_memory_bytes"):
        ElevationMapper(
            MappingConfig(length_in_x=10.0, length_in_y=10.0, max_map_memory_bytes=1000)
        )


def test_stereo_needs_an_organized_cloud():
    cfg = _cfg(sensor_processor={"type": "stereo", "depth_to_disparity_factor": 50.0, "p_1": 1e-3})
    mapper = ElevationMapper(cfg)
    with pytest.raises(MappingError, match="organized"):
        mapper.add_point_cloud(_ground([0.0], [0.0]), 1, DOWN, _pose())
    organized = _ground([0.0, 0.1], [0.0, 0.1]).reshape(2, 2, 3)
    stats = mapper.add_point_cloud(organized, 1, DOWN, _pose())
    assert stats.points_used == 4


def test_colours_packed_or_rgb():
    mapper = ElevationMapper(_cfg())
    rgb = np.array([[255, 0, 0]], dtype=np.uint8)
    mapper.add_point_cloud(_ground([0.0], [0.0]), 1, DOWN, _pose(), colors=rgb)
    m = mapper.raw_map
    value = np.float32(m.at("color", m.get_index((0.0, 0.0))))
    assert int(value.view(np.uint32)) == 0xFF0000


def test_fuse_submap():
    mapper = ElevationMapper(_cfg())
    pts = _ground(np.linspace(-0.45, 0.45, 10), np.linspace(-0.45, 0.45, 10))
    mapper.add_point_cloud(pts, 1, DOWN, _pose())
    whole = mapper.fuse()
    sub = mapper.fuse(position=(0.2, 0.1), length=(0.3, 0.3))
    assert min(sub.size) >= 3
    for idx in np.ndindex(*sub.size):
        pos = sub.get_position(idx)
        assert sub.at("elevation", idx) == whole.at("elevation", whole.get_index(pos))


def test_planar_floor_initialisation():
    cfg = _cfg(
        initialize_elevation_map=True,
        length_in_x_init_submap=0.2,
        length_in_y_init_submap=0.4,
        init_submap_height_offset=-0.45,
        init_submap_variance=0.01,
        max_variance=0.1,
    )
    mapper = ElevationMapper(cfg)
    mapper.update_motion(_pose(z=0.45), None, 1)
    m = mapper.raw_map
    e = m.get("elevation")
    x, y = m.cell_positions()
    inside = (np.abs(x) < 0.1) & (np.abs(y) < 0.2)
    assert np.allclose(e[inside], 0.0)
    assert np.isnan(e[~inside]).all()
    assert np.allclose(m.get("variance")[inside], 0.01)
    assert np.count_nonzero(inside) == 2 * 4  # 0.1 m cells: x ±0.05, y ±0.05, ±0.15


def test_colour_layouts():
    from gridmap.mapping.mapper import _packed_colors

    rgb = np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]], dtype=np.uint8)
    packed = _packed_colors(rgb, 4).view(np.uint32)
    assert list(packed) == [0x010203, 0x040506, 0x070809, 0x0A0B0C]
    assert np.array_equal(_packed_colors(rgb.reshape(2, 2, 3), 4).view(np.uint32), packed)
    organized = packed.reshape(1, 4)  # (H, W) packed, W = 4 (not channels)
    assert np.array_equal(_packed_colors(organized, 4).view(np.uint32), packed)
    three_wide = np.arange(9, dtype=np.uint32).reshape(3, 3)  # (H, W) packed with W = 3
    assert np.array_equal(_packed_colors(three_wide, 9).view(np.uint32), np.arange(9))
    with pytest.raises(ValueError, match="colors"):
        _packed_colors(rgb, 5)


def test_fusion_does_not_depend_on_the_buffer_start():
    mapper = ElevationMapper(_cfg(track_point_x=0.33, track_point_y=-0.21))
    pts = _ground(np.linspace(-0.2, 0.6, 9), np.linspace(-0.5, 0.3, 9))
    pts[:, 2] += np.random.default_rng(2).normal(0, 0.02, len(pts)).astype(np.float32)
    mapper.add_point_cloud(pts, 1, DOWN, _pose())
    m = mapper.raw_map
    assert not m.is_default_start_index()
    moved = mapper.fuse(compute_variance=True)
    m.convert_to_default_start_index()
    plain = mapper.fuse(compute_variance=True)
    for layer in ("elevation", "upper_bound", "lower_bound", "variance"):
        assert np.array_equal(
            moved.get_unwrapped(layer), plain.get_unwrapped(layer), equal_nan=True
        ), layer


def test_voxel_grid_averages_the_colours_of_the_points_it_merges():
    from gridmap.colors import unpack_rgb

    cfg = MappingConfig.from_dict(
        {
            "length_in_x": 1.0,
            "length_in_y": 1.0,
            "resolution": 0.1,
            "sensor_processor/type": "perfect",
            "sensor_processor/apply_voxelgrid_filter": True,
            "sensor_processor/voxelgrid_filter_size": 0.05,
        }
    )
    mapper = ElevationMapper(cfg)
    points = np.array([[0.01, 0.01, 0.2], [0.02, 0.02, 0.2], [0.31, 0.31, 0.1]])
    colors = np.array([[200, 10, 0], [100, 30, 0], [5, 6, 7]], dtype=np.uint8)
    stats = mapper.add_point_cloud(points, 1, np.eye(4), np.eye(4), colors=colors)
    assert stats.points_after_voxel == 2  # the first two share a 5 cm voxel
    layer = mapper.raw_map["color"]
    got = sorted(map(tuple, unpack_rgb(layer[np.isfinite(layer)]).tolist()))
    assert got == [(5, 6, 7), (150, 20, 0)]  # the merged point carries the mean colour
