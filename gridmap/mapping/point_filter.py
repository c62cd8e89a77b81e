"""Point cloud filters applied before the measurement update (all vectorized).

The order follows ``SensorProcessorBase::process``: invalid points are removed and the voxel
grid applied in the sensor frame, then the sensor-type filter (depth cut-offs), then, in the map
frame, the height limits relative to the robot base.
"""

from __future__ import annotations

import numpy as np


def valid_point_mask(points: np.ndarray) -> np.ndarray:
    """True for points with three finite coordinates that are not a (0, 0, 0) "no return"."""
    pts = np.asarray(points)
    # |p|² is finite and positive exactly for finite, non-zero points (|p| < 1e19 for float32);
    # written out on the three columns (much faster than einsum on an (N, 3) array)
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    with np.errstate(over="ignore", invalid="ignore"):
        norm2 = np.multiply(x, x)
        tmp = np.multiply(y, y)
        norm2 += tmp
        np.multiply(z, z, out=tmp)
        norm2 += tmp
    ok = norm2 > 0  # NaN: False
    ok &= norm2 < np.inf
    return ok


def depth_cutoff_mask(points: np.ndarray, min_depth: float, max_depth: float) -> np.ndarray:
    """Keep min_depth ≤ z ≤ max_depth on the sensor-frame z (PCL PassThrough, inclusive)."""
    z = np.asarray(points)[:, 2]
    # PCL's PassThrough takes float limits: DBL_MIN → 0, DBL_MAX → inf
    with np.errstate(over="ignore", under="ignore"):
        lo = np.float32(min_depth) if z.dtype == np.float32 else min_depth
        hi = np.float32(max_depth) if z.dtype == np.float32 else max_depth
    return (z >= lo) & (z <= hi)


def height_limit_mask(
    z_map: np.ndarray, base_height: float, ignore_below: float, ignore_above: float
) -> np.ndarray:
    """Keep points with base_z + ignore_below ≤ z ≤ base_z + ignore_above (map frame)."""
    z = np.asarray(z_map)
    mask = np.ones(z.shape, dtype=bool)
    if np.isfinite(ignore_below):
        mask &= z >= base_height + ignore_below
    if np.isfinite(ignore_above):
        mask &= z <= base_height + ignore_above
    return mask


def voxel_grid(
    points: np.ndarray, leaf_size: float, *extra: np.ndarray | None
) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """Replace the points of each cubic voxel by their centroid (as PCL's VoxelGrid).

    Voxel index = floor(p / leaf_size) per axis. ``extra`` per-point arrays (colours as (N, 3)
    RGB, pixel coordinates, …) are averaged the same way; None passes through. Output voxels
    are in ascending voxel-key order, so the result does not depend on the input order.
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) == 0:
        return pts.astype(np.float32), [None if e is None else np.asarray(e)[:0] for e in extra]
    ijk = np.floor(pts / leaf_size).astype(np.int64)
    ijk -= ijk.min(axis=0)
    dims = ijk.max(axis=0) + 1
    if float(np.prod(dims.astype(np.float64))) < 2**62:
        keys = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
        _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    else:  # enormous extent: unique rows instead of packed keys
        _, inverse, counts = np.unique(ijk, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    averaged = [None if e is None else _voxel_means(e, inverse, counts) for e in extra]
    return _voxel_means(pts, inverse, counts).astype(np.float32), averaged


def _voxel_means(values: np.ndarray, inverse: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per-voxel mean (float64) of per-point ``values`` (N, ...); point k is in ``inverse[k]``."""
    arr = np.asarray(values, dtype=np.float64)
    flat = arr.reshape(len(arr), -1)
    m = len(counts)
    out = np.empty((m, flat.shape[1]), dtype=np.float64)
    for k in range(flat.shape[1]):
        out[:, k] = np.bincount(inverse, flat[:, k], minlength=m) / counts
    return out.reshape((m, *arr.shape[1:]))
