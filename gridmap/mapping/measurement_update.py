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
    top = 2 ** min(bits_z, 24) - 1  # float32 resolves about 24 bits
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


@dataclass
class CellMeasurements:
    """One consolidated measurement per touched cell."""

    cells: np.ndarray  # flat cell indices (ascending)
    z: np.ndarray  # inverse-variance mean of the highest cluster
    variance: np.ndarray  # 1 / Σ 1/σ²
    lowest: np.ndarray  # min z + 3σ over the used points
    used: np.ndarray  # points used per cell


def cell_measurements_sorted(
    cells: np.ndarray, z: np.ndarray, variances: np.ndarray, n_cells: int, params: UpdateParams
) -> CellMeasurements:
    """The per-cell rule by sorting points on (cell, height) and splitting at large gaps."""
    thr = float(params.mahalanobis_distance_threshold)
    order = sort_by_cell_and_height(cells, z, n_cells)
    cs = cells[order]
    zs = np.asarray(z)[order]
    vs = np.asarray(variances)[order]
    n = len(cs)
    new_cell = np.empty(n, dtype=bool)
    new_cell[0] = True
    np.not_equal(cs[1:], cs[:-1], out=new_cell[1:])
    gap = zs[1:] - zs[:-1]
    # gap > thr·√(σa² + σb²) without the square root (gap ≥ 0 up to quantization)
    np.multiply(gap, np.abs(gap), out=gap)
    # point variances are floored at min_variance for the split (a cell never gets more certain)
    vfloor = np.maximum(vs, np.float32(params.min_variance))
    limit = vfloor[1:] + vfloor[:-1]
    limit *= np.float32(thr * thr)
    extra = gap > limit
    extra &= ~new_cell[1:]
    starts = np.flatnonzero(new_cell)
    n_groups = len(starts)
    last_idx = np.empty(n_groups, dtype=np.intp)
    last_idx[:-1] = starts[1:] - 1
    last_idx[-1] = n - 1
    if extra.any():  # some cell holds several surfaces: keep its highest cluster
        split = new_cell.copy()
        split[1:] |= extra
        cluster_starts = np.flatnonzero(split)
        top_start = cluster_starts[np.searchsorted(cluster_starts, last_idx, side="right") - 1]
        mark = np.zeros(n + 1, dtype=np.int32)
        mark[top_start] += 1
        mark[last_idx + 1] -= 1
        keep = np.cumsum(mark[:n]) > 0
        zk, vk = zs[keep], vs[keep]
        used = last_idx - top_start + 1
        starts_k = np.zeros(n_groups, dtype=np.intp)
        np.cumsum(used[:-1], out=starts_k[1:])
    else:  # one cluster per cell (the common case)
        zk, vk = zs, vs
        used = last_idx - starts + 1
        starts_k = starts
    zero = vk <= 0.0
    any_zero = bool(zero.any())
    v64 = vk.astype(np.float64)
    if any_zero:
        v64[zero] = np.inf  # weight 0 here; exact points are handled below
    inv = 1.0 / v64
    info = np.add.reduceat(inv, starts_k)
    inv *= zk
    zsum = np.add.reduceat(inv, starts_k)
    with np.errstate(divide="ignore", invalid="ignore"):
        meas_var = 1.0 / info
        meas_z = zsum / info
    if any_zero:  # exact points dominate: their mean, variance 0
        nz = np.add.reduceat(zero.astype(np.float64), starts_k)
        zz = np.add.reduceat(np.where(zero, zk, 0.0), starts_k)
        has = nz > 0
        meas_z[has] = zz[has] / nz[has]
        meas_var[has] = 0.0
    top = np.sqrt(np.maximum(vk, 0.0, dtype=np.float32))
    top *= 3.0
    top += zk
    lowest = np.minimum.reduceat(top, starts_k).astype(np.float64)
    return CellMeasurements(cs[last_idx], meas_z, meas_var, lowest, used)


def cell_measurements(
    cells: np.ndarray, z: np.ndarray, variances: np.ndarray, n_cells: int, params: UpdateParams
) -> CellMeasurements:
    """The same rule without sorting where it cannot matter.

    A cell can only split when its height range exceeds thr·√(2·min σ²) (every gap is at most
    the range, every split threshold at least that); such cells are rare and go through
    :func:`cell_measurements_sorted`, all others are reduced with bincount.
    """
    v = np.asarray(variances)
    if not (v > 0).all():
        return cell_measurements_sorted(cells, z, variances, n_cells, params)
    thr = float(params.mahalanobis_distance_threshold)
    zf = np.asarray(z, dtype=np.float32)
    count = np.bincount(cells, minlength=n_cells)
    inv = 1.0 / v.astype(np.float64)
    info = np.bincount(cells, inv, minlength=n_cells)
    inv *= zf
    zsum = np.bincount(cells, inv, minlength=n_cells)
    zmax = np.full(n_cells, -np.inf, dtype=np.float32)
    np.maximum.at(zmax, cells, zf)
    zmin = np.full(n_cells, np.inf, dtype=np.float32)
    np.minimum.at(zmin, cells, zf)
    vmin = np.full(n_cells, np.inf, dtype=np.float32)
    np.minimum.at(vmin, cells, v)
    top = np.sqrt(v, dtype=np.float32)
    top *= 3.0
    top += zf
    lowest = np.full(n_cells, np.inf, dtype=np.float32)
    np.minimum.at(lowest, cells, top)
    touched = np.flatnonzero(count)
    spread = (zmax[touched] - zmin[touched]).astype(np.float64) ** 2
    floor = np.maximum(vmin[touched].astype(np.float64), params.min_variance)
    risky = spread > 0.999 * thr * thr * 2.0 * floor
    with np.errstate(divide="ignore", invalid="ignore"):
        out = CellMeasurements(
            touched,
            zsum[touched] / info[touched],
            1.0 / info[touched],
            lowest[touched].astype(np.float64),
            count[touched],
        )
    if risky.any():
        dense = np.zeros(n_cells, dtype=bool)
        dense[touched[risky]] = True
        sub = dense[cells]
        exact = cell_measurements_sorted(cells[sub], zf[sub], v[sub], n_cells, params)
        pos = np.flatnonzero(risky)  # exact.cells == touched[risky] (both ascending)
        out.z[pos] = exact.z
        out.variance[pos] = exact.variance
        out.lowest[pos] = exact.lowest
        out.used[pos] = exact.used
    return out


def measurement_update(
    layers: dict[str, np.ndarray],
    cells: np.ndarray,
    z: np.ndarray,
    variances: np.ndarray,
    colors: np.ndarray | None,
    *,
    sensor_position: np.ndarray,
    time_now: float,
    params: UpdateParams,
    always_sort: bool = False,
) -> UpdateCounts:
    """Fuse points (flat buffer cell index, height, variance) into flat raw-map layers in place.

    ``layers`` maps the raw layer names to 1-D float32 views of the map's arrays. ``colors`` is
    None or (N,) float32 packed RGB. ``always_sort`` forces the sorting path (same result).
    """
    counts = UpdateCounts(points=len(cells))
    if len(cells) == 0:
        return counts
    thr = float(params.mahalanobis_distance_threshold)
    n_cells = layers["elevation"].size
    builder = cell_measurements_sorted if always_sort else cell_measurements
    meas = builder(cells, z, variances, n_cells, params)
    target, meas_z, meas_var = meas.cells, meas.z, meas.variance
    n_groups = len(target)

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
            denom > 0,
            (v0[fuse] * meas_z[fuse] + meas_var[fuse] * h0[fuse]) / denom,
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
        noisy = np.zeros(n_cells, dtype=bool)
        noisy[target[noise]] = True
        sel = noisy[cells]
        pc = cells[sel]
        with np.errstate(divide="ignore", invalid="ignore"):
            out_pt = np.abs(np.asarray(z)[sel] - elev[pc]) / np.sqrt(var[pc]) > thr
        n_out = np.bincount(pc[out_pt], minlength=n_cells)[target]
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
        _colour_of_highest(layers["color"], tcells, cells, z, colors, n_cells=n_cells)
    low0 = layers["lowest_scan_point"][tcells].astype(np.float64)
    cand = meas.lowest[took]
    lower = ~(cand >= low0)  # NaN prior → take the candidate
    lcells = tcells[lower]
    layers["lowest_scan_point"][lcells] = cand[lower]
    layers["sensor_x_at_lowest_scan"][lcells] = sensor_position[0]
    layers["sensor_y_at_lowest_scan"][lcells] = sensor_position[1]
    layers["sensor_z_at_lowest_scan"][lcells] = sensor_position[2]

    counts.points_used = int(meas.used[took].sum())
    counts.cells = n_groups
    counts.cells_initialized = int(init.sum())
    counts.cells_fused = int(fuse.sum())
    counts.cells_ignored = int(ignore.sum())
    counts.cells_raised = int(raise_.sum())
    counts.cells_noise = int(noise.sum())
    return counts


def _colour_of_highest(
    color_layer: np.ndarray,
    target: np.ndarray,
    cells: np.ndarray,
    z: np.ndarray,
    colors: np.ndarray,
    *,
    n_cells: int,
) -> None:
    """Give ``target`` cells the colour of their highest point (ties: the larger 0xRRGGBB)."""
    zf = np.asarray(z, dtype=np.float32)
    wanted = np.zeros(n_cells, dtype=bool)
    wanted[target] = True
    sel = wanted[cells]
    pc, pz = cells[sel], zf[sel]
    zmax = np.full(n_cells, -np.inf, dtype=np.float32)
    np.maximum.at(zmax, pc, pz)
    top = pz == zmax[pc]
    bits = np.zeros(n_cells, dtype=np.uint32)
    np.maximum.at(bits, pc[top], np.asarray(colors, dtype=np.float32)[sel][top].view(np.uint32))
    color_layer[target] = bits[target].view(np.float32)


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
