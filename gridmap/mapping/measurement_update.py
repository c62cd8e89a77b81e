"""The measurement update: fuse the points of one cloud into the raw map, vectorized.

Rule for several points of one cloud in one cell (independent of the order of the points):

1. **Highest surface of the cloud.** The cell's points are sorted by height and split wherever
   two consecutive heights differ by more than ``mahalanobis_distance_threshold · √(σ_a² + σ_b²)``.
   Only the highest group is used; lower groups are ignored (elevation_mapping ignores lower
   points of the same scan once a cell was updated in it, and lets higher ones replace it).
2. **One Kalman-equivalent measurement.** The points of that group are fused by inverse-variance
   weighting, ``1/σ̄² = Σ 1/σ_k²``, ``z̄ = σ̄² Σ z_k/σ_k²``: exactly the result of fusing them one
   after the other with the 1-D Kalman step, in any order.
3. **Gate against the prior** (the cell before this cloud), once per cell, with
   elevation_mapping's rules: an empty cell takes (z̄, σ̄²); Mahalanobis distance
   ``|z̄ − h|/σ ≤ threshold`` → Kalman update; otherwise, if the cell was updated within
   ``scanning_duration``: lower → ignored, higher → ``h = α·h + (1 − α)·z̄``,
   ``σ² = α·σ² + (1 − α)·σ̄²`` (α = ``increase_height_alpha``); otherwise
   ``σ² += multi_height_noise`` once for every point of the cell outside the gate.

Cells that take a measurement (new or fused) get time, horizontal variances reset to the
minimum, the colour of their highest point and the lowest ``z + 3σ`` of the used points with the
sensor position (for the visibility clean-up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class UpdateParams:
    """The measurement update's parameters (elevation_mapping names)."""

    mahalanobis_distance_threshold: float = 2.5
    scanning_duration: float = 1.0
    increase_height_alpha: float = 0.0
    multi_height_noise: float = 9e-6
    min_horizontal_variance: float = 2.5e-5
    min_variance: float = 9e-6


@dataclass
class UpdateCounts:
    """What one measurement update did."""

    points: int = 0
    points_used: int = 0
    cells: int = 0
    cells_initialized: int = 0
    cells_fused: int = 0
    cells_ignored: int = 0
    cells_raised: int = 0
    cells_noise: int = 0


def sort_by_cell_and_height(cells: np.ndarray, z: np.ndarray, n_cells: int) -> np.ndarray:
    """Permutation ordering points by (cell, height); ties in height keep the input order.

    Packs cell, quantized height and point index in one uint64 so that numpy's (SIMD) sort of
    plain integers does the work; falls back to lexsort when the bits do not fit.
    """
    n = len(cells)
    bits_c = max(1, int(n_cells - 1).bit_length())
    bits_n = max(1, int(n - 1).bit_length())
    bits_z = 64 - bits_c - bits_n
    if bits_z < 20:
        return np.lexsort((z, cells))
    z32 = np.asarray(z, dtype=np.float32)
    zmin = float(z32.min())
    span = float(z32.max()) - zmin
    top = 2**min(bits_z, 24) - 1  # float32 resolves about 24 bits
    if span > 0:
        zq = z32 - np.float32(zmin)
        zq *= np.float32(top / span)
        np.minimum(zq, np.float32(top), out=zq)
        zq = zq.astype(np.uint64)
    else:
        zq = np.zeros(n, dtype=np.uint64)
    key = cells.astype(np.uint64) << np.uint64(bits_z + bits_n)
    key |= zq << np.uint64(bits_n)
    key |= np.arange(n, dtype=np.uint64)
    key.sort()
    return (key & np.uint64(2**bits_n - 1)).astype(np.intp)


def measurement_update(
    layers: dict[str, np.ndarray],
    cells: np.ndarray,
    z: np.ndarray,
    variances: np.ndarray,
    colors: np.ndarray | None,
    sensor_position: np.ndarray,
    time_now: float,
    params: UpdateParams,
) -> UpdateCounts:
    """Fuse points (flat buffer cell index, height, variance) into flat raw-map layers in place.

    ``layers`` maps the raw layer names to 1-D float32 views of the map's arrays. ``colors`` is
    None or (N,) float32 packed RGB.
    """
    counts = UpdateCounts(points=len(cells))
    if len(cells) == 0:
        return counts
    thr = float(params.mahalanobis_distance_threshold)
    n_cells = layers["elevation"].size
    order = sort_by_cell_and_height(cells, z, n_cells)
    cs = cells[order]
    zs = np.asarray(z)[order]
    vs = np.asarray(variances)[order]
    n = len(cs)

    # groups (cells) and height clusters in the sorted sequence
    new_cell = np.empty(n, dtype=bool)
    new_cell[0] = True
    np.not_equal(cs[1:], cs[:-1], out=new_cell[1:])
    split = new_cell.copy()
    gap = zs[1:] - zs[:-1]
    # gap > thr·√(σa² + σb²) without the square root (gap ≥ 0 up to quantization)
    np.multiply(gap, np.abs(gap), out=gap)
    # point variances are floored at min_variance for the split (a cell never gets more certain)
    vfloor = np.maximum(vs, np.float32(params.min_variance))
    limit = vfloor[1:] + vfloor[:-1]
    limit *= np.float32(thr * thr)
    split[1:] |= gap > limit
    starts = np.flatnonzero(new_cell)
    n_groups = len(starts)
    last_idx = np.empty(n_groups, dtype=np.intp)
    last_idx[:-1] = starts[1:] - 1
    last_idx[-1] = n - 1
    group = np.repeat(np.arange(n_groups), np.diff(np.append(starts, n)))
    if np.array_equal(split, new_cell):  # one cluster per cell (the common case)
        keep = None
        gk, zk, vk = group, zs, vs
    else:
        cluster = np.cumsum(split) - 1
        keep = cluster == cluster[last_idx][group]
        gk, zk, vk = group[keep], zs[keep], vs[keep]

    # one measurement per cell: inverse-variance fusion of the highest cluster
    zero = vk <= 0.0
    any_zero = bool(zero.any())
    if any_zero:
        inv = np.where(zero, 0.0, 1.0 / np.where(zero, 1.0, vk.astype(np.float64)))
    else:
        inv = 1.0 / vk.astype(np.float64)
    info = np.bincount(gk, inv, minlength=n_groups)
    inv *= zk
    zsum = np.bincount(gk, inv, minlength=n_groups)
    with np.errstate(divide="ignore", invalid="ignore"):
        meas_var = 1.0 / info
        meas_z = zsum / info
    if any_zero:  # exact points dominate: their mean, variance 0
        nz = np.bincount(gk, zero, minlength=n_groups)
        zz = np.bincount(gk, np.where(zero, zk, 0.0), minlength=n_groups)
        has = nz > 0
        meas_z[has] = zz[has] / nz[has]
        meas_var[has] = 0.0
    lowest = np.full(n_groups, np.inf, dtype=np.float32)
    top = np.sqrt(np.maximum(vk, 0.0, dtype=np.float32))
    top *= 3.0
    top += zk
    np.minimum.at(lowest, gk, top)
    lowest = lowest.astype(np.float64)

    target = cs[last_idx]
    elev = layers["elevation"]
    var = layers["variance"]
    h0 = elev[target].astype(np.float64)
    v0 = var[target].astype(np.float64)
    t0 = layers["time"][target].astype(np.float64)
    valid = np.isfinite(h0) & np.isfinite(v0)

    with np.errstate(divide="ignore", invalid="ignore"):
        distance = np.abs(meas_z - h0) / np.sqrt(v0)
    in_gate = ~(distance > thr)  # NaN (0/0: same height, zero variance) counts as inside
    recent = (time_now - t0) <= params.scanning_duration
    init = ~valid
    fuse = valid & in_gate
    outside = valid & ~in_gate
    ignore = outside & recent & (h0 > meas_z)
    raise_ = outside & recent & ~(h0 > meas_z)
    noise = outside & ~recent

    new_h = h0.copy()
    new_v = v0.copy()
    new_h[init] = meas_z[init]
    new_v[init] = meas_var[init]
    denom = v0[fuse] + meas_var[fuse]
    with np.errstate(divide="ignore", invalid="ignore"):
        fh = np.where(
            denom > 0, (v0[fuse] * meas_z[fuse] + meas_var[fuse] * h0[fuse]) / denom,
            0.5 * (h0[fuse] + meas_z[fuse]),
        )
        fv = np.where(denom > 0, v0[fuse] * meas_var[fuse] / denom, 0.0)
    new_h[fuse] = fh
    new_v[fuse] = fv
    a = float(params.increase_height_alpha)
    new_h[raise_] = a * h0[raise_] + (1.0 - a) * meas_z[raise_]
    new_v[raise_] = a * v0[raise_] + (1.0 - a) * meas_var[raise_]
    if noise.any():
        # every point of the cell outside the gate of the prior adds multi_height_noise
        gh = h0[group]
        gv = v0[group]
        with np.errstate(divide="ignore", invalid="ignore"):
            out_pt = np.abs(zs - gh) / np.sqrt(gv) > thr
        n_out = np.bincount(group, out_pt & noise[group], minlength=n_groups)
        new_v[noise] += params.multi_height_noise * n_out[noise]

    elev[target] = new_h
    var[target] = new_v
    took = init | fuse
    tcells = target[took]
    layers["time"][tcells] = time_now
    layers["horizontal_variance_x"][tcells] = params.min_horizontal_variance
    layers["horizontal_variance_y"][tcells] = params.min_horizontal_variance
    layers["horizontal_variance_xy"][tcells] = 0.0
    if colors is not None:
        layers["color"][tcells] = np.asarray(colors)[order[last_idx[took]]]
    low0 = layers["lowest_scan_point"][tcells].astype(np.float64)
    cand = lowest[took]
    lower = ~(cand >= low0)  # NaN prior → take the candidate
    lcells = tcells[lower]
    layers["lowest_scan_point"][lcells] = cand[lower]
    layers["sensor_x_at_lowest_scan"][lcells] = sensor_position[0]
    layers["sensor_y_at_lowest_scan"][lcells] = sensor_position[1]
    layers["sensor_z_at_lowest_scan"][lcells] = sensor_position[2]

    took_pt = took[group]
    counts.points_used = int(np.count_nonzero(took_pt if keep is None else keep & took_pt))
    counts.cells = n_groups
    counts.cells_initialized = int(init.sum())
    counts.cells_fused = int(fuse.sum())
    counts.cells_ignored = int(ignore.sum())
    counts.cells_raised = int(raise_.sum())
    counts.cells_noise = int(noise.sum())
    return counts


def clean(
    layers: dict[str, np.ndarray],
    min_variance: float,
    max_variance: float,
    min_horizontal_variance: float,
    max_horizontal_variance: float,
) -> int:
    """elevation_mapping's clean(): clamp variances; above the maximum → ∞ (cell invalid).

    Returns the number of cells whose variance went above ``max_variance`` in this call.
    """
    var = layers["variance"]
    over = var > max_variance
    n_over = int(np.count_nonzero(over & np.isfinite(var)))
    np.maximum(var, min_variance, out=var, where=var < min_variance)
    var[over] = np.inf
    for name in ("horizontal_variance_x", "horizontal_variance_y"):
        hv = layers[name]
        over_h = hv > max_horizontal_variance
        np.maximum(hv, min_horizontal_variance, out=hv, where=hv < min_horizontal_variance)
        hv[over_h] = np.inf
    return n_over
