"""The simulated walk: body follows the terrain, the estimate's drift matches its covariance."""

from __future__ import annotations

import numpy as np
import pytest

from gridmap.simulation import Terrain, WalkConfig, simulate_walk
from gridmap.simulation.robot import quaternion_from_rotation, rotation_from_rpy


def test_rotation_and_quaternion_agree_with_hand_values():
    rot = rotation_from_rpy(0.0, 0.0, np.pi / 2)
    np.testing.assert_allclose(rot @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
    q = quaternion_from_rotation(rot)
    np.testing.assert_allclose(q, [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    # Positive pitch tilts the x axis down (ROS convention).
    np.testing.assert_allclose(
        rotation_from_rpy(0.0, 0.3, 0.0) @ [1, 0, 0], [np.cos(0.3), 0, -np.sin(0.3)]
    )


def test_quaternion_round_trip_on_random_rotations():
    rng = np.random.default_rng(5)
    rpy = rng.uniform(-3.0, 3.0, size=(200, 3)) * [1.0, 0.5, 1.0]
    rot = rotation_from_rpy(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    q = quaternion_from_rotation(rot)
    x, y, z, w = q.T
    back = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )
    np.testing.assert_allclose(back, rot, atol=1e-12)


def test_body_keeps_its_height_over_flat_ground_and_walks_at_speed():
    cfg = WalkConfig(bob_amplitude=0.0, rock_amplitude=0.0, sway_amplitude=0.0)
    traj = simulate_walk(Terrain.flat(0.2), 5.0, cfg)
    np.testing.assert_allclose(traj.true_position[:, 2], 0.2 + cfg.nominal_height, atol=1e-9)
    np.testing.assert_allclose(traj.true_rpy, 0.0, atol=1e-9)
    assert traj.distance[-1] == pytest.approx(cfg.speed * 5.0)


def test_body_climbs_a_step():
    terrain = Terrain(steps=((1.0, 0.2),), gap=None, ramp=None, rocks=())
    cfg = WalkConfig(bob_amplitude=0.0, rock_amplitude=0.0, sway_amplitude=0.0, start=(0.0, 0.0))
    traj = simulate_walk(terrain, 10.0, cfg)
    x, z = traj.true_position[:, 0], traj.true_position[:, 2]
    np.testing.assert_allclose(z[x < 0.3], 0.45, atol=0.005)
    np.testing.assert_allclose(z[x > 2.5], 0.2 + 0.45, atol=0.005)
    climbing = (x > 0.9) & (x < 1.1)
    assert np.all(traj.true_rpy[climbing, 1] < 0.0)  # nose up while climbing


def test_feet_step_over_the_gap():
    terrain = Terrain()
    traj = simulate_walk(terrain, 10.0)
    x, z = traj.true_position[:, 0], traj.true_position[:, 2]
    over_gap = (x > 2.0) & (x < 2.7)
    # The gap's floor is at -0.3 m; the body stays over the 0.24 m treads on both sides.
    assert np.all(z[over_gap] > 0.24 + 0.45 - 0.05)


def test_drift_variance_matches_reported_covariance():
    terrain = Terrain.flat()
    cfg = WalkConfig()
    finals = []
    for seed in range(300):
        traj = simulate_walk(terrain, 4.0, cfg, seed=seed, sample_rate=50.0)
        finals.append(
            np.r_[
                traj.est_position[-1] - traj.true_position[-1],
                traj.est_rpy[-1, 2] - traj.true_rpy[-1, 2],
            ]
        )
    finals = np.array(finals)
    cov = traj.covariance[-1]
    reported = np.array([cov[0, 0], cov[1, 1], cov[2, 2], cov[5, 5]])
    empirical = finals.var(axis=0)
    # 300 samples: the sample variance is within ~±25 % of the truth with high probability.
    np.testing.assert_allclose(empirical, reported, rtol=0.3)
    # The covariance grows with distance walked.
    assert np.all(np.diff(traj.covariance[:, 0, 0]) >= 0.0)


def test_interpolated_transforms_are_rigid():
    traj = simulate_walk(Terrain(), 3.0, seed=2)
    transforms = traj.estimated_transform(np.array([0.0, 1.234, 3.0]))
    rot = transforms[:, :3, :3]
    np.testing.assert_allclose(
        rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12
    )
    np.testing.assert_allclose(transforms[0, :3, 3], traj.est_position[0])
