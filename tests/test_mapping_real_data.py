"""The mapper on a real Kinect v2 frame (shared data): several points per cell, compared with
elevation_mapping's sequential per-point order."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_mapping_measurement import sequential_reference
from test_mapping_point_kernels import reference_transform

from gridmap.mapping import ElevationMapper, MappingConfig, sensor_preset
from gridmap.mapping.mapper import RAW_LAYERS
from gridmap.mapping.measurement_update import UpdateParams, clean
from gridmap.mapping.sensor_models import point_variances


def _camera_mount() -> np.ndarray:
    """Optical frame (z forward, y down) 1.0 m above the base, pitched 35° down."""
    optical_to_base = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    c, s = math.cos(math.radians(35)), math.sin(math.radians(35))
    tilt = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    t = np.eye(4)
    t[:3, :3] = tilt @ optical_to_base
    t[:3, 3] = (0.0, 0.0, 1.0)
    return t


@pytest.mark.slow
def test_kinect_stairs_vectorized_vs_sequential(shared_data, capsys):
    from gridmap.io.pcd import read_pcd

    cloud = read_pcd(shared_data / "real" / "kinect2_stairs.pcd", remove_nans=False)
    pts = cloud.xyz.reshape(cloud.height, cloud.width, 3)
    cfg = MappingConfig.from_dict(
        {
            "length_in_x": 6.0,
            "length_in_y": 6.0,
            "resolution": 0.04,
            "enable_visibility_cleanup": False,
            **sensor_preset("kinect_nguyen_et_al"),
            "sensor_processor/cutoff_max_depth": 6.0,
        }
    )
    mount = _camera_mount()
    mapper = ElevationMapper(cfg)
    stats = mapper.add_point_cloud(pts, 0, mount, np.eye(4), colors=cloud.colors)
    assert stats.points_finite == int(np.isfinite(cloud.xyz).all(axis=1).sum())
    assert stats.points_used > 30_000
    vec = mapper.raw_map.get("elevation").astype(np.float64)
    assert mapper.raw_map.is_default_start_index()

    # the same points, one after the other, in the cloud's order and in a shuffled order
    flat = cloud.xyz[np.isfinite(cloud.xyz).all(axis=1)]
    flat = flat[(flat[:, 2] >= 0.35) & (flat[:, 2] <= 6.0)]
    world = reference_transform(flat, mount)
    var = point_variances(cfg.sensor_processor, flat, mount[:3, :3], None, None)
    ij, inside = mapper.raw_map.get_indices(world[:, :2].astype(np.float64))
    cells = ij[inside, 0] * int(mapper.raw_map.size[1]) + ij[inside, 1]
    z, var = world[inside, 2].astype(np.float64), var[inside]
    params = UpdateParams(min_variance=cfg.min_variance)
    results = []
    for seed in (None, 1):
        order = np.arange(len(cells))
        if seed is not None:
            order = np.random.default_rng(seed).permutation(len(cells))
        layers = {n: np.full(vec.size, np.nan, dtype=np.float32) for n in RAW_LAYERS}
        sequential_reference(layers, cells[order], z[order], var[order], t=0.0, p=params)
        clean(layers, cfg.min_variance, cfg.max_variance, 2.5e-5, 0.5)
        results.append(layers["elevation"].astype(np.float64).reshape(vec.shape))
    seq, shuffled = results
    both = np.isfinite(vec) & np.isfinite(seq)
    signed = (seq - vec)[both]
    diff = np.abs(signed)
    spread = np.abs(seq - shuffled)[both & np.isfinite(shuffled)]
    per_cell = np.bincount(cells, minlength=vec.size)
    multi = per_cell.reshape(vec.shape)[both] > 1
    with capsys.disabled():
        print(
            f"\n[mapping] Kinect v2 stairs frame: {int(both.sum())} cells "
            f"({int(multi.sum())} with several points); |vectorized − sequential| median "
            f"{np.median(diff) * 1e3:.2f} mm, 95th pct {np.percentile(diff, 95) * 1e3:.2f} mm "
            f"(sequential higher on average by {np.mean(signed) * 1e3:.2f} mm), "
            f"> 1 cm in {np.mean(diff > 0.01) * 100:.1f} % of cells; the sequential result "
            f"itself moves by > 1 cm in {np.mean(spread > 0.01) * 100:.1f} % of cells when the "
            f"points are shuffled"
        )
    assert np.array_equal(np.isfinite(vec), np.isfinite(seq))  # same cells observed
    assert np.median(diff) < 0.01
    assert np.mean(spread > 1e-4) > 0.01  # the sequential order matters, ours does not
