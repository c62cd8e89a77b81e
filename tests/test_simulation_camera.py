"""The simulated depth camera against analytic answers (planes), and its noise statistics."""

from __future__ import annotations

import numpy as np
import pytest

from gridmap.simulation import DepthCamera, StructuredLightNoise, Terrain, cast_rays
from gridmap.simulation.camera import LINK_TO_OPTICAL
from gridmap.simulation.robot import make_transform, rotation_from_rpy


def optical_pose(position, pitch):
    """Optical frame pose of a camera at ``position`` whose x axis is pitched down by ``pitch``."""
    link = rotation_from_rpy(0.0, pitch, 0.0)
    return make_transform(link @ LINK_TO_OPTICAL, position)


def test_straight_down_over_flat_floor_sees_constant_depth():
    cam = DepthCamera(width=32, height=24, noise=None, max_incidence=np.pi / 2)
    pose = optical_pose([0.3, -0.2, 1.25], np.pi / 2)
    depth = cam.render_depth(Terrain.flat(0.25), pose)
    # Looking straight down from 1.25 m at a floor at 0.25 m: depth (along the axis) is 1.0 m.
    np.testing.assert_allclose(depth, 1.0, atol=1e-4)


def test_pitched_camera_over_flat_floor_matches_plane_intersection():
    cam = DepthCamera(width=40, height=30, noise=None, max_incidence=np.pi / 2)
    pitch = np.radians(50.0)
    origin = np.array([1.0, 0.5, 0.6])
    pose = optical_pose(origin, pitch)
    depth = cam.render_depth(Terrain.flat(0.1), pose)
    rays_world = cam.pixel_rays() @ pose[:3, :3].T
    expected = (origin[2] - 0.1) / -rays_world[:, 2]
    np.testing.assert_allclose(depth.ravel(), expected, atol=1e-4)
    # The points, taken back to the world, lie on the floor.
    points = cam.depth_to_points(depth).reshape(-1, 3)
    world = points @ pose[:3, :3].T + origin
    np.testing.assert_allclose(world[:, 2], 0.1, atol=1e-4)


def test_ramp_depth_matches_inclined_plane():
    slope = 0.3  # z = slope * x
    cam = DepthCamera(width=24, height=18, noise=None, max_incidence=np.pi / 2)
    origin = np.array([0.0, 0.0, 0.8])
    pose = optical_pose(origin, np.radians(40.0))
    depth = cam.render_depth(lambda x, y: slope * x, pose)
    w = cam.pixel_rays() @ pose[:3, :3].T
    # origin_z + d w_z = slope (origin_x + d w_x)  ->  d = (o_z - s o_x) / (s w_x - w_z)
    expected = (origin[2] - slope * origin[0]) / (slope * w[:, 0] - w[:, 2])
    np.testing.assert_allclose(depth.ravel(), expected, atol=1e-4)


def test_rays_beyond_cutoff_or_upward_give_no_return():
    depth = cast_rays(
        Terrain.flat(0.0),
        np.array([0.0, 0.0, 1.0]),
        np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.1], [1.0, 0.0, -0.2]]),
        min_depth=0.1,
        max_depth=3.0,
        step=0.05,
    )
    assert depth[0] == pytest.approx(1.0, abs=1e-4)
    assert np.isnan(depth[1])  # pointing up
    assert np.isnan(depth[2])  # would hit at depth 5 > cutoff 3


def test_step_edge_is_seen_at_the_riser():
    # A 0.2 m riser at x = 1: a horizontal ray at z = 0.1 must stop at x = 1 exactly.
    terrain = Terrain(steps=((1.0, 0.2),), gap=None, ramp=None, rocks=())
    depth = cast_rays(
        terrain, np.array([0.0, 0.0, 0.1]), np.array([[1.0, 0.0, 0.0]]), 0.1, 3.0, step=0.01
    )
    assert depth[0] == pytest.approx(1.0, abs=1e-4)


def test_noise_defaults_equal_the_mapping_preset():
    from gridmap.mapping.sensor_models import sensor_preset

    preset = sensor_preset("kinect_nguyen_et_al")
    noise = StructuredLightNoise()
    for name in ("normal_factor_a", "normal_factor_b", "normal_factor_c", "lateral_factor"):
        assert getattr(noise, name) == preset[f"sensor_processor/{name}"]


def test_depth_noise_follows_the_structured_light_model():
    noise = StructuredLightNoise()
    cam = DepthCamera(width=64, height=48, noise=noise, max_incidence=np.pi / 2)
    pose = optical_pose([0.0, 0.0, 2.0], np.pi / 2)
    rng = np.random.default_rng(3)
    depth = np.stack([cam.render_depth(Terrain.flat(0.0), pose, rng) for _ in range(5)])
    # Hand value: a + b (z - c)^2 at z = 2 with elevation_mapping's Kinect (Nguyen) preset.
    sigma = 0.0012 + 0.0019 * (2.0 - 0.4) ** 2
    assert noise.depth_sigma(2.0) == pytest.approx(sigma)
    residual = depth - 2.0
    assert abs(residual.mean()) < 4 * sigma / np.sqrt(residual.size)
    assert residual.std() == pytest.approx(sigma, rel=0.03)


def test_lateral_noise_scales_with_depth():
    cam = DepthCamera(width=50, height=40, max_incidence=np.pi / 2)
    depth = np.full((40, 50), 1.5)
    rng = np.random.default_rng(0)
    noisy = cam.depth_to_points(depth, rng)
    exact = cam.depth_to_points(depth)
    dx = (noisy - exact)[..., :2]
    assert dx.std() == pytest.approx(0.001376915 * 1.5, rel=0.05)
    np.testing.assert_array_equal(noisy[..., 2], exact[..., 2])


def test_grazing_rays_are_dropped():
    # A camera almost level with the floor sees it at incidence > 82° in its upper rows.
    cam = DepthCamera(width=20, height=60, noise=None, cutoff_max_depth=50.0)
    pose = optical_pose([0.0, 0.0, 0.3], np.radians(8.0))
    depth = cam.render_depth(Terrain.flat(0.0), pose)
    w = cam.pixel_rays() @ pose[:3, :3].T
    incidence = np.arccos(-w[:, 2] / np.linalg.norm(w, axis=1)).reshape(60, 20)
    hits = np.isfinite(depth)
    assert np.all(incidence[hits] <= np.radians(82.0) + 1e-9)
    assert np.all(~hits[(incidence > np.radians(82.0)) & (w[:, 2].reshape(60, 20) < 0)])
    assert hits.any()
