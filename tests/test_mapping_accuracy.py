"""Accuracy on synthetic terrain with known ground truth and structured-light noise.

A pinhole depth camera (Kinect noise model of Nguyen et al.: σ = 0.0012 + 0.0019·(z − 0.4)² on
the depth, 0.0014·z laterally) looks down at an analytic terrain from six poses along a short
drive. The fused map is compared with the terrain at the cell centres: RMSE, and calibration
(share of cells whose truth lies in [lower_bound, upper_bound]) against the nominal 2σ
coverage of 95.45 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gridmap.mapping import ElevationMapper, MappingConfig, sensor_preset


def terrain(x, y):
    return 0.05 * np.sin(2.0 * x) * np.cos(1.5 * y) + 0.03 * np.sin(5.0 * x + 1.0)


def _camera_rotation(pitch_down: float) -> np.ndarray:
    """Optical frame (z forward, x right, y down) → base (x forward, y left, z up), tilted."""
    optical_to_base = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    tilt = Rotation.from_euler("y", pitch_down).as_matrix()
    return tilt @ optical_to_base


def _render(base_to_map, sensor_to_base, width=240, height=180, f=200.0):
    """Exact ray-terrain intersections (bisection), returned in the sensor frame."""
    sensor_to_map = base_to_map @ sensor_to_base
    rot, origin = sensor_to_map[:3, :3], sensor_to_map[:3, 3]
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    dirs = np.stack([(u - width / 2) / f, (v - height / 2) / f, np.ones(u.shape)], -1).reshape(
        -1, 3
    )
    world_dirs = dirs @ rot.T
    lo = np.zeros(len(dirs))
    hi = (origin[2] + 0.2) / -world_dirs[:, 2]  # reaches z = −0.2, below all terrain
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        p = origin + mid[:, None] * world_dirs
        above = p[:, 2] > terrain(p[:, 0], p[:, 1])
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    return dirs * (0.5 * (lo + hi))[:, None]


@pytest.mark.slow
def test_fused_map_accuracy_and_calibration(capsys):
    rng = np.random.default_rng(42)
    preset = sensor_preset("kinect_nguyen_et_al")
    sp = {k.split("/", 1)[1]: v for k, v in preset.items()}
    results = {}
    for min_variance in (MappingConfig().min_variance, 1e-8):
        cfg = MappingConfig(
            length_in_x=2.0,
            length_in_y=2.0,
            resolution=0.02,
            min_variance=min_variance,
            sensor_processor=sp,
            enable_visibility_cleanup=False,
        )
        mapper = ElevationMapper(cfg)
        sensor_to_base = np.eye(4)
        sensor_to_base[:3, :3] = _camera_rotation(math.radians(50))
        sensor_to_base[:3, 3] = (0.0, 0.0, 0.9)
        a, b, c, lat = (
            sp["normal_factor_a"],
            sp["normal_factor_b"],
            sp["normal_factor_c"],
            sp["lateral_factor"],
        )
        local = np.random.default_rng(42)
        for k in range(6):
            base = np.eye(4)
            base[:3, 3] = (-0.6 + 0.1 * k, 0.05 * k, 0.0)
            pts = _render(base, sensor_to_base)
            z = pts[:, 2]
            sigma_n = a + b * (z - c) ** 2
            noise = local.normal(size=pts.shape) * np.stack([lat * z, lat * z, sigma_n], axis=1)
            stats = mapper.add_point_cloud(
                (pts + noise).astype(np.float32),
                int(k * 0.2e9),
                sensor_to_base,
                base,
                np.zeros((6, 6)),
            )
            assert stats.points_used > 0
        fused = mapper.fuse()
        x, y = fused.cell_positions()
        truth = terrain(x, y)
        e = fused.get("elevation")
        ok = np.isfinite(e)
        err = e[ok] - truth[ok]
        inside = (truth[ok] >= fused.get("lower_bound")[ok]) & (
            truth[ok] <= fused.get("upper_bound")[ok]
        )
        raw = mapper.raw_map
        z_raw = (raw.get("elevation")[ok] - truth[ok]) / np.sqrt(raw.get("variance")[ok])
        results[min_variance] = (
            float(np.sqrt(np.mean(err**2))),
            float(inside.mean()),
            int(ok.sum()),
            float(np.std(z_raw)),
            float(np.mean(np.abs(z_raw) <= 2.0)),
        )
    del rng
    with capsys.disabled():
        for mv, (rmse, cover, n, zstd, raw2s) in results.items():
            print(
                f"\n[mapping] accuracy (min_variance={mv:g}): {n} cells, RMSE {rmse * 1e3:.2f} mm, "
                f"truth inside [lower, upper] {cover * 100:.1f} % (nominal 95.45 %), "
                f"raw |h − truth| ≤ 2σ {raw2s * 100:.1f} %, std of (h − truth)/σ = {zstd:.2f}"
            )
    rmse_default, cover_default, n_default, _, _ = results[MappingConfig().min_variance]
    assert n_default > 3000
    assert rmse_default < 0.004  # well below the camera's 2–6 mm single-point noise
    assert cover_default > 0.95
    rmse_free, cover_free, _, zstd_free, _ = results[1e-8]
    assert rmse_free < 0.004
    assert 0.8 < cover_free <= 1.0
    assert 0.5 < zstd_free < 2.0
