"""Visibility clean-up: remove cells that a later ray from the sensor passed beneath.

Follows ``ElevationMap::visibilityCleanup``. Every cell with a ``lowest_scan_point`` (the lowest
``z + 3σ`` of the points that updated it, with the sensor position of that scan) casts a ray
from the sensor cell to itself; along the ray the height falls linearly from the sensor height
to the lowest scan point, and each traversed cell keeps the minimum such height as its
``max_height``. A valid cell not updated within ``scanning_duration`` whose
``elevation − 3σ`` lies above its ``max_height`` was seen through, so it is removed (elevation set
to NaN): dynamic obstacles and ghost points disappear. The scan layers are cleared afterwards.

Rays are traced with a symmetric DDA (one cell per step along the major axis, both ends
included), vectorized over all rays in chunks.
"""

from __future__ import annotations

import numpy as np

SCAN_LAYERS = (
    "lowest_scan_point",
    "sensor_x_at_lowest_scan",
    "sensor_y_at_lowest_scan",
    "sensor_z_at_lowest_scan",
)
CHUNK_ELEMENTS = 1_000_000


def max_height_layer(
    lowest: np.ndarray,
    sensor_x: np.ndarray,
    sensor_y: np.ndarray,
    sensor_z: np.ndarray,
    *,
    valid: np.ndarray,
    cell_x: np.ndarray,
    cell_y: np.ndarray,
    origin_x: float,
    origin_y: float,
    resolution: float,
) -> np.ndarray:
    """The ray-traced ``max_height`` (unwrapped arrays; NaN where no ray passes).

    ``origin_x/y`` is the centre of unwrapped cell (0, 0); index i runs along −x, j along −y.
    """
    n0, n1 = lowest.shape
    r = float(resolution)
    max_h = np.full(n0 * n1, np.inf)
    rays = valid & np.isfinite(lowest) & np.isfinite(sensor_x) & np.isfinite(sensor_y)
    ti, tj = np.nonzero(rays)
    if len(ti) == 0:
        return np.full((n0, n1), np.nan, dtype=np.float32)
    sx = sensor_x[ti, tj].astype(np.float64)
    sy = sensor_y[ti, tj].astype(np.float64)
    sz = sensor_z[ti, tj].astype(np.float64)
    low = lowest[ti, tj].astype(np.float64)
    # sensor cell (unwrapped), same truncation as the map's position → index
    half_x = origin_x + 0.5 * r
    half_y = origin_y + 0.5 * r
    si_f = (half_x - sx) / r
    sj_f = (half_y - sy) / r
    inside = (si_f >= 0) & (si_f < n0) & (sj_f >= 0) & (sj_f < n1)
    px = cell_x[ti, tj].astype(np.float64)
    py = cell_y[ti, tj].astype(np.float64)
    dist = np.hypot(px - sx, py - sy)
    keep = inside & (dist > 0)
    ti, tj, sx, sy, sz, low, dist = (a[keep] for a in (ti, tj, sx, sy, sz, low, dist))
    si = si_f[keep].astype(np.int64)
    sj = sj_f[keep].astype(np.int64)
    di = ti - si
    dj = tj - sj
    steps = np.maximum(np.abs(di), np.abs(dj))
    # along each ray the height falls linearly from the sensor to the lowest scan point:
    # h(cell) = low + (sz − low)/dist · (dist − |cell − sensor|) = a − b·|cell − sensor|
    b_coef = (sz - low) / dist
    a_coef = low + b_coef * dist
    counts = steps + 1
    ends = np.cumsum(counts)
    start = 0
    budget = CHUNK_ELEMENTS
    while start < len(counts):
        # rays [start, stop) with about ``budget`` traced cells in total
        base = ends[start - 1] if start else 0
        stop = int(np.searchsorted(ends, base + budget, side="right"))
        stop = max(stop, start + 1)
        sel = slice(start, stop)
        c = counts[sel]
        ray = np.repeat(np.arange(stop - start), c)
        first = np.cumsum(c) - c
        k = np.arange(len(ray)) - np.repeat(first, c)
        n = steps[sel][ray]
        frac = np.divide(k, n, out=np.zeros(len(ray)), where=n > 0)
        ii = np.rint(si[sel][ray] + frac * di[sel][ray]).astype(np.int64)
        jj = np.rint(sj[sel][ray] + frac * dj[sel][ray]).astype(np.int64)
        dcell = np.hypot((origin_x - r * ii) - sx[sel][ray], (origin_y - r * jj) - sy[sel][ray])
        height = a_coef[sel][ray] - b_coef[sel][ray] * dcell
        np.minimum.at(max_h, ii * n1 + jj, height)
        start = stop
    out = max_h.reshape(n0, n1)
    out[np.isinf(out)] = np.nan
    return out.astype(np.float32)


def cells_to_remove(
    elevation: np.ndarray,
    variance: np.ndarray,
    time: np.ndarray,
    max_height: np.ndarray,
    *,
    time_now: float,
    scanning_duration: float,
) -> np.ndarray:
    """Mask of valid cells older than scanning_duration with elevation − 3σ above max_height."""
    valid = np.isfinite(elevation) & np.isfinite(variance)
    old = (time_now - time) > scanning_duration
    with np.errstate(invalid="ignore"):
        above = elevation - 3.0 * np.sqrt(variance) > max_height
    return valid & old & np.isfinite(max_height) & above
