"""Sensor noise models and the propagation of point noise into height variance.

A point ``S_r_SP`` measured in the sensor frame reaches the map as
``M_r_MP = C_MB (C_BS S_r_SP + B_r_BS) + M_r_MB``. Its height variance is (error propagation)

    σ_h² = J_S Σ_S J_Sᵀ + J_q Σ_q J_qᵀ,

with ``J_S = e_zᵀ C_MS`` (the sensor noise Σ_S is given in the sensor frame) and the robot
rotation uncertainty Σ_q (the rotation block of the 6×6 pose covariance, about the map axes as
in ROS ``PoseWithCovariance``). For a rotation perturbation ``C_MB → exp([δθ]×) C_MB`` the
height changes by ``e_zᵀ (δθ × v) = −e_zᵀ [v]× δθ`` with ``v = C_MB (C_BS S_r_SP + B_r_BS)``,
the lever from the base origin to the point in map axes, so ``J_q = (v_y, −v_x, 0)``: yaw does
not change a height, roll and pitch do, proportionally to the lever arm.

Sensor noise models (elevation_mapping's names):

* ``structured_light``: σ_normal = a + b·(z − c)² + d·z^e along the optical (z) axis, σ_lateral =
  lateral_factor·z on x and y, with z the sensor-frame depth.
* ``laser``: σ = min_radius along the beam, σ_lateral = beam_constant + beam_angle·distance across
  it (the beam direction is the point's direction, not the sensor's z axis).
* ``stereo``: the disparity model; needs the pixel row and column of every point.
* ``perfect``: no sensor noise (only the pose uncertainty remains).
"""

from __future__ import annotations

import difflib
from typing import Any

import numpy as np

from gridmap.errors import ConfigError
from gridmap.mapping.config import SensorProcessorConfig

# elevation_mapping ships the same parameters for the RealSense D435 and ZR300.
_REALSENSE: dict[str, Any] = {
    "sensor_processor/type": "structured_light",
    "sensor_processor/cutoff_min_depth": 0.35,
    "sensor_processor/cutoff_max_depth": 3.0,
    "sensor_processor/normal_factor_a": 0.00241809,
    "sensor_processor/normal_factor_b": 0.00662547,
    "sensor_processor/normal_factor_c": 0.77199589,
    "sensor_processor/normal_factor_d": 0.0,
    "sensor_processor/normal_factor_e": 1.0,
    "sensor_processor/lateral_factor": 0.00220941,
}

# The sensor presets shipped with elevation_mapping (config/sensor_processors/*.yaml), as flat
# parameter dictionaries. Two of the original files use outdated names (type ``Kinect``,
# ``factor_a``…); here they carry the names the code reads.
SENSOR_PRESETS: dict[str, dict[str, Any]] = {
    "kinect_nguyen_et_al": {
        # Nguyen, Izadi, Lovell (2012), Kinect short-range mode.
        "sensor_processor/type": "structured_light",
        "sensor_processor/cutoff_min_depth": 0.35,
        "sensor_processor/cutoff_max_depth": 3.0,
        "sensor_processor/normal_factor_a": 0.0012,
        "sensor_processor/normal_factor_b": 0.0019,
        "sensor_processor/normal_factor_c": 0.4,
        "sensor_processor/lateral_factor": 0.001376915,
    },
    "primesense_carmine_109_short_range_datasheet": {
        "sensor_processor/type": "structured_light",
        "sensor_processor/cutoff_min_depth": 0.2,
        "sensor_processor/cutoff_max_depth": 2.0,
        "sensor_processor/normal_factor_a": 0.000181,
        "sensor_processor/normal_factor_b": 0.00166,
        "sensor_processor/normal_factor_c": 0.1,
        "sensor_processor/lateral_factor": 0.001376915,
    },
    "primesense_carmine_109_short_range_uncalibrated": {
        "sensor_processor/type": "structured_light",
        "sensor_processor/cutoff_min_depth": 0.2,
        "sensor_processor/cutoff_max_depth": 2.0,
        "sensor_processor/normal_factor_a": 0.003,
        "sensor_processor/normal_factor_b": 0.015,
        "sensor_processor/normal_factor_c": 0.25,
        "sensor_processor/lateral_factor": 0.04,
    },
    "realsense_d435": _REALSENSE,
    "realsense_zr300": _REALSENSE,
    "fotonic_g45": {
        "sensor_processor/type": "structured_light",
        "sensor_processor/cutoff_min_depth": 0.5,
        "sensor_processor/cutoff_max_depth": 3.25,
        "sensor_processor/normal_factor_a": 0.0263,
        "sensor_processor/normal_factor_b": 0.0,
        "sensor_processor/normal_factor_c": 0.0,
        "sensor_processor/normal_factor_d": 0.0,
        "sensor_processor/normal_factor_e": 1.0,
        "sensor_processor/lateral_factor": 0.003163,
    },
    "hokuyo_utm-30lx": {
        # Pomerleau et al. (2012), noise characterization of depth sensors.
        "sensor_processor/type": "laser",
        "sensor_processor/min_radius": 0.018,
        "sensor_processor/beam_angle": 0.0006,
        "sensor_processor/beam_constant": 0.0015,
    },
    "velodyne_hdl-32e": {
        # elevation_mapping marks these values TODO (copied from the Hokuyo).
        "sensor_processor/type": "laser",
        "sensor_processor/min_radius": 0.018,
        "sensor_processor/beam_angle": 0.0006,
        "sensor_processor/beam_constant": 0.0015,
    },
    "perfect": {"sensor_processor/type": "perfect"},
}


def sensor_preset(name: str) -> dict[str, Any]:
    """A copy of the preset ``name`` (case-insensitive) as flat ``sensor_processor/*`` keys."""
    key = name.lower().removesuffix(".yaml")
    if key not in SENSOR_PRESETS:
        close = difflib.get_close_matches(key, SENSOR_PRESETS, n=3, cutoff=0.4)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise ConfigError(
            f"unknown sensor preset {name!r}{hint} (known: {', '.join(SENSOR_PRESETS)})"
        )
    return dict(SENSOR_PRESETS[key])


def check_sensor_config(cfg: SensorProcessorConfig) -> None:
    """Refuse parameter combinations the model cannot evaluate."""
    if cfg.type == "stereo" and not cfg.depth_to_disparity_factor > 0.0:
        raise ConfigError(
            "sensor_processor/depth_to_disparity_factor must be > 0 for the stereo model, got "
            f"{cfg.depth_to_disparity_factor}"
        )


def sensor_noise(
    cfg: SensorProcessorConfig,
    points: np.ndarray,
    pixel_rows: np.ndarray | None = None,
    pixel_cols: np.ndarray | None = None,
    image_height: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Sensor-frame noise of each point: (lateral variance, normal variance), each (N,).

    "Normal" is the depth axis (sensor z) for structured light and stereo, the beam direction
    for the laser.
    """
    pts = np.asarray(points)
    n = len(pts)
    if cfg.type == "perfect":
        zero = np.zeros(n, dtype=np.float64)
        return zero, zero.copy()
    if cfg.type == "structured_light":
        z = np.array(pts[:, 2], dtype=np.result_type(pts.dtype, np.float32))  # own copy
        # σ_n = a + b·(z − c)² (+ d·z^e), in place on one temporary
        sigma_n = np.subtract(z, cfg.normal_factor_c)
        np.square(sigma_n, out=sigma_n)
        sigma_n *= cfg.normal_factor_b
        sigma_n += cfg.normal_factor_a
        if cfg.normal_factor_d != 0.0:
            sigma_n = sigma_n + cfg.normal_factor_d * np.power(z, cfg.normal_factor_e)
        sigma_l = np.multiply(z, cfg.lateral_factor, out=z)
        np.square(sigma_l, out=sigma_l)
        np.square(sigma_n, out=sigma_n)
        return sigma_l, sigma_n
    if cfg.type == "laser":
        sigma_l = cfg.beam_constant + cfg.beam_angle * _ranges(pts)
        return sigma_l * sigma_l, np.full(n, cfg.min_radius**2)
    if cfg.type == "stereo":
        if pixel_rows is None or pixel_cols is None or image_height is None:
            raise ValueError("the stereo model needs pixel rows/columns and the image height")
        z = pts[:, 2].astype(np.float64)
        f = cfg.depth_to_disparity_factor
        with np.errstate(divide="ignore", invalid="ignore"):
            disparity = f / z
            jac = f / disparity**2  # |dz/dd| for z = f/d
        radial = np.hypot(
            cfg.p_3 * disparity + cfg.p_4 - np.asarray(pixel_cols, dtype=np.float64),
            0.5 * image_height - np.asarray(pixel_rows, dtype=np.float64),
        )
        disparity_variance = (cfg.p_5 * disparity + cfg.p_2) * radial + cfg.p_1
        sigma_l = cfg.lateral_factor * _ranges(pts)
        return sigma_l * sigma_l, jac * jac * disparity_variance
    raise ConfigError(f"unknown sensor_processor/type {cfg.type!r}")


def _ranges(points: np.ndarray) -> np.ndarray:
    """Distance of each (N, 3) point from the sensor origin (float64)."""
    return np.sqrt(np.einsum("ij,ij->i", points, points, dtype=np.float64))


def sensor_height_variance(
    sensor_type: str,
    points: np.ndarray,
    var_lateral: np.ndarray,
    var_normal: np.ndarray,
    rotation_sensor_to_map: np.ndarray,
) -> np.ndarray:
    """J_S Σ_S J_Sᵀ for each point, with J_S = e_zᵀ C_MS."""
    g = np.asarray(rotation_sensor_to_map, dtype=np.float64)[2]  # e_zᵀ C_MS
    if sensor_type == "laser":
        pts = np.asarray(points, dtype=np.float64)
        norm2 = np.einsum("ij,ij->i", pts, pts)
        with np.errstate(divide="ignore", invalid="ignore"):
            gu2 = np.where(norm2 > 0, (pts @ g) ** 2 / norm2, 0.0)
        # Σ_S = σ_l² I + (σ_n² − σ_l²) u uᵀ with u the beam direction
        return var_lateral * float(g @ g) + (var_normal - var_lateral) * gu2
    out = np.multiply(var_lateral, float(g[0] ** 2 + g[1] ** 2))
    out += var_normal * float(g[2] ** 2)
    return out


def rotation_jacobian(levers: np.ndarray) -> np.ndarray:
    """J_q (N, 3) of the height w.r.t. a map-frame rotation of the base, for levers v (N, 3)."""
    v = np.asarray(levers, dtype=np.float64)
    out = np.zeros_like(v)
    out[:, 0] = v[:, 1]
    out[:, 1] = -v[:, 0]
    return out


def rotation_height_variance(
    levers: np.ndarray | tuple[np.ndarray, np.ndarray], rotation_covariance: np.ndarray
) -> np.ndarray:
    """J_q Σ_q J_qᵀ for each point (Σ_q the 3×3 rotation block of the pose covariance).

    ``levers``: (N, 3) lever arms v in map axes, or the pair of rows (v_x, v_y) — only they
    enter.
    """
    s = np.asarray(rotation_covariance, dtype=np.float64)
    if isinstance(levers, tuple):
        vx, vy = (np.asarray(row, dtype=np.float64) for row in levers[:2])
    else:
        v = np.asarray(levers, dtype=np.float64)
        vx = v[:, 0]
        vy = v[:, 1]
    # only roll/pitch enter: J_q = (v_y, −v_x, 0); vy²·s00 − 2·vx·vy·s01 + vx²·s11, in place
    out = np.multiply(vy, vy)
    out *= s[0, 0]
    tmp = np.multiply(vx, 2.0)
    tmp *= vy
    tmp *= s[0, 1]
    out -= tmp
    np.multiply(vx, vx, out=tmp)
    tmp *= s[1, 1]
    out += tmp
    return out


def point_variances(
    cfg: SensorProcessorConfig,
    points_sensor: np.ndarray,
    rotation_sensor_to_map: np.ndarray,
    levers: np.ndarray | tuple[np.ndarray, np.ndarray] | None,
    rotation_covariance: np.ndarray | None,
    *,
    pixel_rows: np.ndarray | None = None,
    pixel_cols: np.ndarray | None = None,
    image_height: int | None = None,
) -> np.ndarray:
    """Height variance σ_h² (N,) of each point (float64)."""
    var_l, var_n = sensor_noise(cfg, points_sensor, pixel_rows, pixel_cols, image_height)
    out = sensor_height_variance(cfg.type, points_sensor, var_l, var_n, rotation_sensor_to_map)
    if rotation_covariance is not None and np.any(rotation_covariance[:2, :2]):
        out = out + rotation_height_variance(levers, rotation_covariance)
    return out
