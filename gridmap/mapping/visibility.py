"""Visibility clean-up: remove cells that a later ray from the sensor passed beneath.

Follows ``ElevationMap::visibilityCleanup``. Every cell with a ``lowest_scan_point`` (the lowest
``z + 3σ`` of the points that updated it, with the sensor position of that scan) casts a ray
from the sensor cell to itself; along the ray the height falls linearly from the sensor height
to the lowest scan point, and each traversed cell keeps the minimum such height as its
``max_height``. A valid cell not updated within ``scanning_duration`` whose
``elevation − 3σ`` lies above its ``max_height`` was seen through, so it is removed (elevation set
to NaN): dynamic obstacles and ghost points disappear. The scan layers are cleared afterwards.

Rays are traced with a symmetric DDA (one cell per step along the major axis, both ends
included, cell k at ``rint(sensor + k/steps · (target − sensor))``). Two compiled kernels, the
ray casting and the removal test, work on the layers in buffer order (the start index of a moved
map is passed in, nothing is unwrapped). The rays are sorted by sensor position, so that each
cell's distance to a sensor is computed once however many of that sensor's rays cross it. The
arithmetic is that of the vectorized numpy implementation they replaced (``np.minimum.at`` over
all traced cells; now the reference in the tests and the benchmark), operation by operation in
the same float64/float32 types, so the results are the same bits.
"""

from __future__ import annotations

from collections.abc import Mapping

import numba
import numpy as np
from numba import types

SCAN_LAYERS = (
    "lowest_scan_point",
    "sensor_x_at_lowest_scan",
    "sensor_y_at_lowest_scan",
    "sensor_z_at_lowest_scan",
)
# layers read by the clean-up, besides the scan layers
CELL_LAYERS = ("elevation", "variance", "time")

_LAYER = types.Array(types.float32, 2, "C")
_MAX_HEIGHT_SIGNATURE = types.void(
    *(_LAYER,) * 6,  # elevation, variance, the four scan layers
    types.int64,  # start index 0
    types.int64,  # start index 1
    types.float64,  # origin x
    types.float64,  # origin y
    types.float64,  # resolution
    _LAYER,  # out: max height
)
_REMOVE_SIGNATURE = types.int64(*(_LAYER,) * 4, types.float32, types.float32)


def max_height_layer(
    layers: Mapping[str, np.ndarray],
    *,
    start_index: tuple[int, int],
    origin_x: float,
    origin_y: float,
    resolution: float,
) -> np.ndarray:
    """The ray-traced ``max_height`` in buffer order (float32; NaN where no ray passes).

    ``layers`` holds ``elevation``, ``variance`` and the scan layers in buffer order (C-contiguous
    float32); ``origin_x/y`` is the centre of unwrapped cell (0, 0); index i runs along −x,
    j along −y. Rays start from valid cells (finite elevation and variance) with a finite
    lowest scan point and sensor x/y, whose sensor lies inside the map.
    """
    elevation = layers["elevation"]
    out = np.empty(elevation.shape, dtype=np.float32)
    _max_height(
        elevation,
        layers["variance"],
        *(layers[name] for name in SCAN_LAYERS),
        int(start_index[0]),
        int(start_index[1]),
        float(origin_x),
        float(origin_y),
        float(resolution),
        out,
    )
    return out


def remove_seen_through(
    layers: Mapping[str, np.ndarray],
    max_height: np.ndarray,
    *,
    time_now: float,
    scanning_duration: float,
) -> int:
    """Set to NaN the elevation of valid cells older than ``scanning_duration`` whose
    ``elevation − 3σ`` lies above ``max_height`` (all in the same order); returns their number.

    ``time_now`` and ``scanning_duration`` are taken as float32, as the ``time`` layer is.
    """
    return int(
        _remove(
            layers["elevation"],
            layers["variance"],
            layers["time"],
            max_height,
            np.float32(time_now),
            np.float32(scanning_duration),
        )
    )


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _collect_rays(  # noqa: PLR0917 - compiled helper, flat arguments
    elevation, variance, lowest, sensor_x, sensor_y, origin_x, origin_y, r
):
    """Flat buffer indices of the cells that cast a ray, and a sort key of their sensor x/y."""
    n0, n1 = elevation.shape
    half_x = origin_x + 0.5 * r
    half_y = origin_y + 0.5 * r
    x_bits = sensor_x.view(np.uint32)
    y_bits = sensor_y.view(np.uint32)
    rays = np.empty(n0 * n1, dtype=np.int64)
    keys = np.empty(n0 * n1, dtype=np.uint64)
    n = 0
    for bi in range(n0):
        for bj in range(n1):
            sx32 = sensor_x[bi, bj]
            sy32 = sensor_y[bi, bj]
            if not (
                np.isfinite(elevation[bi, bj])
                and np.isfinite(variance[bi, bj])
                and np.isfinite(lowest[bi, bj])
                and np.isfinite(sx32)
                and np.isfinite(sy32)
            ):
                continue
            si_f = (half_x - np.float64(sx32)) / r
            sj_f = (half_y - np.float64(sy32)) / r
            if not (si_f >= 0 and si_f < n0 and sj_f >= 0 and sj_f < n1):
                continue
            rays[n] = bi * n1 + bj
            keys[n] = (np.uint64(x_bits[bi, bj]) << np.uint64(32)) | np.uint64(y_bits[bi, bj])
            n += 1
    return rays[:n], keys[:n]


@numba.njit(_MAX_HEIGHT_SIGNATURE, cache=True, nogil=True, error_model="numpy")
def _max_height(  # noqa: PLR0917 - compiled kernel, flat arguments
    elevation, variance, lowest, sensor_x, sensor_y, sensor_z, s0, s1, origin_x, origin_y, r, out
):
    n0, n1 = elevation.shape
    rays, keys = _collect_rays(
        elevation, variance, lowest, sensor_x, sensor_y, origin_x, origin_y, r
    )
    # rays of one sensor position one after the other: the cell → sensor distances are computed
    # once per cell and sensor (``scan`` marks the sensor group a cell's ``dcell`` belongs to)
    order = np.argsort(keys)
    max_h = np.full(n0 * n1, np.inf)  # unwrapped order, float64 as the heights
    dcell = np.empty(n0 * n1)
    scan = np.full(n0 * n1, -1, dtype=np.int64)
    group = -1
    half_x = origin_x + 0.5 * r
    half_y = origin_y + 0.5 * r
    for q in range(len(order)):
        ray = order[q]
        if q == 0 or keys[ray] != keys[order[q - 1]]:
            group += 1
        bi, bj = divmod(rays[ray], n1)
        ti = bi - s0 if bi >= s0 else bi - s0 + n0  # unwrapped index of the ray's target
        tj = bj - s1 if bj >= s1 else bj - s1 + n1
        sx = np.float64(sensor_x[bi, bj])
        sy = np.float64(sensor_y[bi, bj])
        dist = np.hypot((origin_x - r * ti) - sx, (origin_y - r * tj) - sy)
        if not dist > 0:
            continue
        low = np.float64(lowest[bi, bj])
        si = np.int64((half_x - sx) / r)  # the sensor cell, inside the map
        sj = np.int64((half_y - sy) / r)
        di = ti - si
        dj = tj - sj
        steps = max(abs(di), abs(dj))
        # h(cell) = low + (sz − low)/dist · (dist − |cell − sensor|) = a − b·|cell − sensor|
        b_coef = (np.float64(sensor_z[bi, bj]) - low) / dist
        a_coef = low + b_coef * dist
        for k in range(steps + 1):
            frac = k / steps if steps > 0 else 0.0
            ii = np.int64(np.rint(si + frac * di))
            jj = np.int64(np.rint(sj + frac * dj))
            c = ii * n1 + jj
            if scan[c] != group:
                dcell[c] = np.hypot((origin_x - r * ii) - sx, (origin_y - r * jj) - sy)
                scan[c] = group
            height = a_coef - b_coef * dcell[c]
            cur = max_h[c]
            # np.minimum (NaN on either side wins), as a select rather than a branch
            max_h[c] = cur if np.isnan(cur) or height >= cur else height
    for bi in range(n0):
        ti = bi - s0 if bi >= s0 else bi - s0 + n0
        for bj in range(n1):
            tj = bj - s1 if bj >= s1 else bj - s1 + n1
            h = max_h[ti * n1 + tj]
            out[bi, bj] = np.nan if np.isinf(h) else np.float32(h)


@numba.njit(_REMOVE_SIGNATURE, cache=True, nogil=True, error_model="numpy")
def _remove(  # noqa: PLR0917 - compiled kernel, flat arguments
    elevation, variance, time, max_height, time_now, scanning_duration
):
    n0, n1 = elevation.shape
    removed = 0
    three = np.float32(3.0)
    for i in range(n0):
        for j in range(n1):
            e = elevation[i, j]
            v = variance[i, j]
            mh = max_height[i, j]
            if (
                np.isfinite(e)
                and np.isfinite(v)
                and (time_now - time[i, j]) > scanning_duration
                and np.isfinite(mh)
                and e - three * np.sqrt(v) > mh
            ):
                elevation[i, j] = np.nan
                removed += 1
    return removed
