"""A legged robot's walk over a terrain: true body motion and a drifting pose estimate.

The base follows a gently swaying path along +x. Its height and attitude follow the terrain under
the four feet (smoothed, as a trotting robot's body does), with the gait's bobbing and rocking on
top. The state estimator's output drifts like a legged robot's leg odometry: a random walk in x, y,
z and yaw whose variance grows with the distance walked (roll and pitch are observable from
gravity and stay well known). The reported 6×6 covariance (x, y, z, roll, pitch, yaw) is the
variance of exactly that random walk, so the estimate is consistent with its covariance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from gridmap.simulation.terrain import HeightFunction


def rotation_from_rpy(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Rotation matrices R = Rz(yaw)·Ry(pitch)·Rx(roll), shape (..., 3, 3)."""
    roll, pitch, yaw = np.broadcast_arrays(
        np.asarray(roll, float), np.asarray(pitch, float), np.asarray(yaw, float)
    )
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    rot = np.empty((*roll.shape, 3, 3))
    rot[..., 0, 0] = cy * cp
    rot[..., 0, 1] = cy * sp * sr - sy * cr
    rot[..., 0, 2] = cy * sp * cr + sy * sr
    rot[..., 1, 0] = sy * cp
    rot[..., 1, 1] = sy * sp * sr + cy * cr
    rot[..., 1, 2] = sy * sp * cr - cy * sr
    rot[..., 2, 0] = -sp
    rot[..., 2, 1] = cp * sr
    rot[..., 2, 2] = cp * cr
    return rot


def quaternion_from_rotation(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (..., 3, 3), w ≥ 0."""
    rot = np.asarray(rot, dtype=np.float64)
    m = rot.reshape(-1, 3, 3)
    q = np.empty((m.shape[0], 4))
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    # Four branches for numerical stability; each row picks the largest diagonal term.
    diag = np.stack([trace, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    branch = np.argmax(diag, axis=1)
    for k in range(4):
        sel = branch == k
        if not np.any(sel):
            continue
        r = m[sel]
        if k == 0:
            s = np.sqrt(trace[sel] + 1.0) * 2.0
            q[sel] = np.stack(
                [
                    (r[:, 2, 1] - r[:, 1, 2]) / s,
                    (r[:, 0, 2] - r[:, 2, 0]) / s,
                    (r[:, 1, 0] - r[:, 0, 1]) / s,
                    0.25 * s,
                ],
                axis=1,
            )
        else:
            i = k - 1
            j, m3 = (i + 1) % 3, (i + 2) % 3
            s = np.sqrt(1.0 + r[:, i, i] - r[:, j, j] - r[:, m3, m3]) * 2.0
            qi = np.empty((r.shape[0], 4))
            qi[:, i] = 0.25 * s
            qi[:, j] = (r[:, j, i] + r[:, i, j]) / s
            qi[:, m3] = (r[:, m3, i] + r[:, i, m3]) / s
            qi[:, 3] = (r[:, m3, j] - r[:, j, m3]) / s
            q[sel] = qi
    q *= np.where(q[:, 3:4] < 0.0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(*rot.shape[:-2], 4)


def make_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Homogeneous 4×4 transforms from rotations (..., 3, 3) and translations (..., 3)."""
    rotation = np.asarray(rotation, dtype=np.float64)
    out = np.zeros((*rotation.shape[:-2], 4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


@dataclass(frozen=True)
class WalkConfig:
    """Parameters of the simulated walk and of the state estimator's drift.

    Drift coefficients are variances per metre walked (random-walk intensities).
    """

    speed: float = 0.4  # m/s along the path
    start: tuple[float, float] = (-0.3, 0.0)
    sway_amplitude: float = 0.12  # m, lateral sway of the path
    sway_period: float = 9.0  # s
    nominal_height: float = 0.45  # m, base above the ground under the feet
    foot_offset: tuple[float, float] = (0.32, 0.20)  # m, half length / half width of the stance
    step_frequency: float = 1.6  # Hz, gait cycles per second
    bob_amplitude: float = 0.008  # m, body bobbing at twice the step frequency
    rock_amplitude: float = 0.015  # rad, roll rocking at the step frequency
    smoothing: float = 0.35  # s, time constant of the body following the terrain
    drift_position: float = 2.5e-5  # m²/m for x and y
    drift_z: float = 1.0e-5  # m²/m
    drift_yaw: float = 2.7e-5  # rad²/m (≈ 0.3° per √m)
    attitude_sigma: float = 0.002  # rad, roll/pitch standard deviation (no drift)
    initial_sigma: float = 0.001  # m, position standard deviation at the start


@dataclass(frozen=True)
class Trajectory:
    """Sampled walk: times (s from start) and the true and estimated base poses in the odom frame.

    ``true_*`` and ``est_*`` are per-sample positions (N, 3) and rpy angles (N, 3);
    ``covariance`` is (N, 6, 6) over (x, y, z, roll, pitch, yaw); ``distance`` the path length
    walked so far (N,).
    """

    t: np.ndarray
    true_position: np.ndarray
    true_rpy: np.ndarray
    est_position: np.ndarray
    est_rpy: np.ndarray
    covariance: np.ndarray
    distance: np.ndarray

    def _interp(self, values: np.ndarray, t: np.ndarray) -> np.ndarray:
        t = np.clip(np.asarray(t, dtype=np.float64), self.t[0], self.t[-1])
        flat = values.reshape(len(self.t), -1)
        cols = [np.interp(t, self.t, flat[:, k]) for k in range(flat.shape[1])]
        return np.stack(cols, axis=-1).reshape(*t.shape, *values.shape[1:])

    def true_transform(self, t: np.ndarray | float) -> np.ndarray:
        """True base → odom transforms at times t, (..., 4, 4)."""
        pos = self._interp(self.true_position, np.asarray(t))
        rpy = self._interp(self.true_rpy, np.asarray(t))
        return make_transform(rotation_from_rpy(rpy[..., 0], rpy[..., 1], rpy[..., 2]), pos)

    def estimated_transform(self, t: np.ndarray | float) -> np.ndarray:
        """Estimated base → odom transforms at times t, (..., 4, 4)."""
        pos = self._interp(self.est_position, np.asarray(t))
        rpy = self._interp(self.est_rpy, np.asarray(t))
        return make_transform(rotation_from_rpy(rpy[..., 0], rpy[..., 1], rpy[..., 2]), pos)

    def estimated_covariance(self, t: np.ndarray | float) -> np.ndarray:
        """The estimate's 6×6 covariance at times t."""
        return self._interp(self.covariance, np.asarray(t))


def _smooth(values: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """Zero-lag Gaussian smoothing with standard deviation ``tau`` seconds."""
    if tau <= 0.0:
        return values
    return gaussian_filter1d(values.astype(np.float64), sigma=tau / dt, mode="nearest")


def _support_height(terrain: HeightFunction, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height a foot stands at: the highest ground within 14 cm along x (feet step over gaps)."""
    offsets = np.array([(0.0, 0.0), (0.07, 0.0), (-0.07, 0.0), (0.14, 0.0), (-0.14, 0.0)])
    samples = [terrain(x + dx, y + dy) for dx, dy in offsets]
    return np.max(np.stack(samples), axis=0)


def simulate_walk(
    terrain: HeightFunction,
    duration: float,
    config: WalkConfig | None = None,
    seed: int = 0,
    sample_rate: float = 200.0,
) -> Trajectory:
    """Simulate the walk for ``duration`` seconds; the estimate's drift is drawn from ``seed``."""
    cfg = config or WalkConfig()
    rng = np.random.default_rng(seed)
    n = max(2, int(np.ceil(duration * sample_rate)) + 1)
    t = np.linspace(0.0, duration, n)
    dt = t[1] - t[0]

    # Path: along +x at constant forward speed with a lateral sway.
    x = cfg.start[0] + cfg.speed * t
    omega = 2.0 * np.pi / cfg.sway_period
    y = cfg.start[1] + cfg.sway_amplitude * np.sin(omega * t)
    yaw = np.arctan2(cfg.sway_amplitude * omega * np.cos(omega * t), cfg.speed)

    # Feet: front-left, front-right, rear-left, rear-right in the body's yawed frame.
    fx, fy = cfg.foot_offset
    c, s = np.cos(yaw), np.sin(yaw)
    feet = {}
    for name, (ox, oy) in {
        "fl": (fx, fy),
        "fr": (fx, -fy),
        "rl": (-fx, fy),
        "rr": (-fx, -fy),
    }.items():
        feet[name] = _support_height(terrain, x + c * ox - s * oy, y + s * ox + c * oy)
    ground = (feet["fl"] + feet["fr"] + feet["rl"] + feet["rr"]) / 4.0
    pitch_terrain = np.arctan2(
        (feet["rl"] + feet["rr"]) / 2.0 - (feet["fl"] + feet["fr"]) / 2.0, 2.0 * fx
    )
    roll_terrain = np.arctan2(
        (feet["fl"] + feet["rl"]) / 2.0 - (feet["fr"] + feet["rr"]) / 2.0, 2.0 * fy
    )
    ground = _smooth(ground, dt, cfg.smoothing)
    pitch_terrain = _smooth(pitch_terrain, dt, cfg.smoothing)
    roll_terrain = _smooth(roll_terrain, dt, cfg.smoothing)

    phase = 2.0 * np.pi * cfg.step_frequency * t
    z = ground + cfg.nominal_height + cfg.bob_amplitude * np.sin(2.0 * phase)
    roll = roll_terrain + cfg.rock_amplitude * np.sin(phase)
    pitch = pitch_terrain + 0.5 * cfg.rock_amplitude * np.sin(2.0 * phase + 0.7)
    true_position = np.stack([x, y, z], axis=1)
    true_rpy = np.stack([roll, pitch, yaw], axis=1)

    # Distance walked and the drift random walk driven by it.
    step = np.linalg.norm(np.diff(true_position[:, :2], axis=0), axis=1)
    distance = np.concatenate([[0.0], np.cumsum(step)])
    ds = np.concatenate([[0.0], step])
    intensities = np.array([cfg.drift_position, cfg.drift_position, cfg.drift_z, cfg.drift_yaw])
    increments = rng.standard_normal((n, 4)) * np.sqrt(ds[:, None] * intensities[None, :])
    drift = np.cumsum(increments, axis=0)
    drift[:, :3] += rng.standard_normal(3) * cfg.initial_sigma
    attitude_noise = rng.standard_normal((n, 2)) * cfg.attitude_sigma * 0.5

    est_position = true_position + drift[:, :3]
    est_rpy = true_rpy.copy()
    est_rpy[:, 0:2] += attitude_noise
    est_rpy[:, 2] += drift[:, 3]

    covariance = np.zeros((n, 6, 6))
    base_var = cfg.initial_sigma**2
    covariance[:, 0, 0] = base_var + cfg.drift_position * distance
    covariance[:, 1, 1] = base_var + cfg.drift_position * distance
    covariance[:, 2, 2] = base_var + cfg.drift_z * distance
    covariance[:, 3, 3] = cfg.attitude_sigma**2
    covariance[:, 4, 4] = cfg.attitude_sigma**2
    covariance[:, 5, 5] = 1e-6 + cfg.drift_yaw * distance
    return Trajectory(
        t=t,
        true_position=true_position,
        true_rpy=true_rpy,
        est_position=est_position,
        est_rpy=est_rpy,
        covariance=covariance,
        distance=distance,
    )
