"""Sensor noise models and the height-variance propagation (J_S Σ_S J_Sᵀ + J_q Σ_q J_qᵀ)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gridmap.errors import ConfigError
from gridmap.mapping import MappingConfig, sensor_preset
from gridmap.mapping.config import SensorProcessorConfig
from gridmap.mapping.sensor_models import (
    check_sensor_config,
    point_variances,
    rotation_height_variance,
    rotation_jacobian,
    sensor_height_variance,
    sensor_noise,
)


def _kinect() -> SensorProcessorConfig:
    return MappingConfig.from_dict(sensor_preset("kinect_nguyen_et_al")).sensor_processor


def test_structured_light_hand_values():
    # Kinect (Nguyen et al.) at depth 1 m: σ = 0.0012 + 0.0019·(1 − 0.4)² = 0.001884 m,
    # lateral σ = 0.001376915·1 m.
    pts = np.array([[0.3, -0.2, 1.0], [0.0, 0.0, 2.0]], dtype=np.float32)
    lat, nor = sensor_noise(_kinect(), pts)
    assert nor[0] == pytest.approx(0.001884**2, rel=1e-6)
    assert lat[0] == pytest.approx(0.001376915**2, rel=1e-6)
    # depth 2 m: 0.0012 + 0.0019·1.6² = 0.006064
    assert nor[1] == pytest.approx(0.006064**2, rel=1e-6)
    assert lat[1] == pytest.approx((2 * 0.001376915) ** 2, rel=1e-6)


def test_structured_light_d_e_term():
    cfg = SensorProcessorConfig(normal_factor_a=0.001, normal_factor_d=0.002, normal_factor_e=2.0)
    _, nor = sensor_noise(cfg, np.array([[0.0, 0.0, 1.5]], dtype=np.float32))
    assert nor[0] == pytest.approx((0.001 + 0.002 * 1.5**2) ** 2, rel=1e-6)


def test_laser_noise_along_the_beam():
    cfg = SensorProcessorConfig(
        type="laser", min_radius=0.018, beam_angle=0.0006, beam_constant=0.0015
    )
    # a horizontal beam 10 m along x, sensor frame = map frame: the height error is lateral only
    pts = np.array([[10.0, 0.0, 0.0], [0.0, 0.0, -10.0]])
    lat, nor = sensor_noise(cfg, pts)
    assert lat[0] == pytest.approx((0.0015 + 0.0006 * 10) ** 2)
    assert nor[0] == pytest.approx(0.018**2)
    var = sensor_height_variance("laser", pts, lat, nor, np.eye(3))
    assert var[0] == pytest.approx(lat[0])  # horizontal beam: lateral noise in z
    assert var[1] == pytest.approx(nor[1])  # vertical beam: range noise in z


@pytest.mark.parametrize("sensor_type", ["structured_light", "laser"])
def test_sensor_jacobian_against_full_matrices(sensor_type):
    rng = np.random.default_rng(1)
    rot = Rotation.from_euler("xyz", [0.4, -0.7, 1.1]).as_matrix()
    pts = rng.uniform(-2, 2, (50, 3)) + np.array([0.0, 0.0, 3.0])
    lat = rng.uniform(1e-6, 1e-4, 50)
    nor = rng.uniform(1e-6, 1e-4, 50)
    got = sensor_height_variance(sensor_type, pts, lat, nor, rot)
    ez = np.array([0.0, 0.0, 1.0])
    for k in range(50):
        if sensor_type == "laser":
            u = pts[k] / np.linalg.norm(pts[k])
            sigma = lat[k] * np.eye(3) + (nor[k] - lat[k]) * np.outer(u, u)
        else:
            sigma = np.diag([lat[k], lat[k], nor[k]])
        j = ez @ rot
        assert got[k] == pytest.approx(j @ sigma @ j, rel=1e-9)


def test_rotation_jacobian_by_finite_differences():
    """J_q of h = e_z·(exp([δ]×) C_MB (C_BS p + t_BS) + t_MB) at δ = 0, numerically."""
    c_mb = Rotation.from_euler("xyz", [0.1, 0.2, 0.5]).as_matrix()
    t_mb = np.array([1.0, 2.0, 0.5])
    c_bs = Rotation.from_euler("xyz", [-1.9, 0.05, -1.5]).as_matrix()
    t_bs = np.array([0.3, -0.1, 0.4])
    rng = np.random.default_rng(2)
    p_s = rng.uniform(-1, 1, (20, 3)) + np.array([0, 0, 2.0])

    def heights(delta):
        r = Rotation.from_rotvec(delta).as_matrix() @ c_mb
        return (r @ (c_bs @ p_s.T + t_bs[:, None]))[2] + t_mb[2]

    eps = 1e-6
    numeric = np.stack(
        [(heights(eps * e) - heights(-eps * e)) / (2 * eps) for e in np.eye(3)], axis=1
    )
    levers = (c_mb @ (c_bs @ p_s.T + t_bs[:, None])).T
    assert np.allclose(rotation_jacobian(levers), numeric, atol=1e-7)
    cov = np.array([[4e-4, 1e-4, 2e-5], [1e-4, 9e-4, -3e-5], [2e-5, -3e-5, 1e-2]])
    expected = np.einsum("ni,ij,nj->n", numeric, cov, numeric)
    assert np.allclose(rotation_height_variance(levers, cov), expected, rtol=1e-6)


def test_yaw_uncertainty_does_not_change_heights():
    levers = np.array([[3.0, -2.0, 0.5]])
    yaw_only = np.diag([0.0, 0.0, 0.5])
    assert rotation_height_variance(levers, yaw_only)[0] == 0.0
    # roll about x with a lever along y: σ_h² = y²·σ_roll²
    roll = np.diag([0.01, 0.0, 0.0])
    assert rotation_height_variance(np.array([[0.0, 2.0, 0.0]]), roll)[0] == pytest.approx(0.04)


def test_point_variance_is_the_sum_monte_carlo():
    """Sampled sensor noise and base rotation noise give the propagated variance."""
    cfg = SensorProcessorConfig(normal_factor_a=0.004, lateral_factor=0.002)
    c_ms = Rotation.from_euler("xyz", [-2.2, 0.0, -1.6]).as_matrix()  # camera tilted down
    c_mb = np.eye(3)
    t_ms = np.array([0.2, 0.0, 0.7])
    p_s = np.array([[0.1, 0.2, 1.2]])
    rot_cov = np.diag([0.01**2, 0.02**2, 0.05**2])
    levers = (c_ms @ p_s.T).T + t_ms  # base at the map origin
    expected = point_variances(cfg, p_s.astype(np.float32), c_ms, levers, rot_cov)[0]
    rng = np.random.default_rng(3)
    n = 200_000
    lat, nor = sensor_noise(cfg, p_s)
    noise = rng.normal(size=(n, 3)) * np.sqrt([lat[0], lat[0], nor[0]])
    deltas = rng.multivariate_normal(np.zeros(3), rot_cov, n)
    rots = Rotation.from_rotvec(deltas).as_matrix() @ c_mb
    world = np.einsum("nij,nj->ni", rots, (c_ms @ (p_s + noise).T).T + t_ms)
    assert np.var(world[:, 2]) == pytest.approx(expected, rel=0.02)


def test_stereo_uses_pixel_coordinates_and_image_centre():
    cfg = SensorProcessorConfig(
        type="stereo",
        p_1=0.5,
        p_2=0.01,
        p_3=1.0,
        p_4=10.0,
        p_5=0.002,
        lateral_factor=0.001,
        depth_to_disparity_factor=100.0,
    )
    pts = np.array([[0.0, 0.0, 2.0]])
    _, nor = sensor_noise(cfg, pts, np.array([100]), np.array([300]), image_height=480)
    d = 100.0 / 2.0
    disparity_var = (0.002 * d + 0.01) * np.hypot(1.0 * d + 10.0 - 300, 240 - 100) + 0.5
    assert nor[0] == pytest.approx((100.0 / d**2) ** 2 * disparity_var)
    with pytest.raises(ConfigError, match="depth_to_disparity_factor"):
        check_sensor_config(SensorProcessorConfig(type="stereo"))


def test_perfect_sensor_has_no_noise():
    lat, nor = sensor_noise(SensorProcessorConfig(type="perfect"), np.ones((4, 3)))
    assert not lat.any() and not nor.any()
