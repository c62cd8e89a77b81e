"""The measurement update: fuse the points of one cloud into the raw map, vectorized.

Rule for several points of one cloud in one cell (independent of the order of the points):

1. **Highest surface of the cloud.** Only the points whose height lies within
   ``mahalanobis_distance_threshold · √(2·σ_k²)`` (σ_k² floored at ``min_variance``) of the cell's
   highest point are used; lower points are ignored. (elevation_mapping ignores lower points of
   the same scan once a cell was updated in it, and lets higher ones replace it, so a cell that
   holds a step or a wall takes its top.)
2. **One Kalman-equivalent measurement.** Those points are fused by inverse-variance weighting,
   ``1/σ̄² = Σ 1/σ_k²``, ``z̄ = σ̄² Σ z_k/σ_k²``: exactly the result of fusing them one after the
   other with the 1-D Kalman step, in any order.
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


@dataclass
class CellMeasurements:
    """One consolidated measurement per touched cell."""

    cells: np.ndarray  # flat cell indices (ascending)
    z: np.ndarray  # inverse-variance mean of the highest cluster
    variance: np.ndarray  # 1 / Σ 1/σ²
    lowest: np.ndarray  # min z + 3σ over the used points
    keep: np.ndarray | None  # per point: used (in the highest surface); None: all are
    below_top: np.ndarray | None = None  # per point: cell's highest z − z (0: a highest point)

    def points_used(self, cells: np.ndarray, took: np.ndarray, n_cells: int) -> int:
        """Number of used points (of the cloud's ``cells``) in the cells where ``took``."""
        if took.all():  # every touched cell: all used points except those outside the map
            outside = cells == n_cells
            if self.keep is None:
                return len(cells) - int(np.count_nonzero(outside))
            return int(np.count_nonzero(self.keep)) - int(np.count_nonzero(self.keep[outside]))
        mask = np.zeros(n_cells + 1, dtype=bool)
        mask[self.cells[took]] = True
        sel = mask[cells]
        if self.keep is not None:
            sel &= self.keep
        return int(np.count_nonzero(sel))


def cell_measurements(
    cells: np.ndarray, z: np.ndarray, variances: np.ndarray, n_cells: int, params: UpdateParams
) -> CellMeasurements:
    """One measurement per touched cell from the points of its highest surface.

    Points whose height lies within ``thr·√(2·max(σ_k², min_variance))`` of the cell's highest
    point are fused by inverse-variance weighting (points with σ² = 0 are exact: their mean,
    variance 0); lower points are ignored. Reductions are bincount / ufunc.at, no sorting.
    """
    thr = float(params.mahalanobis_distance_threshold)
    zf = np.asarray(z, dtype=np.float32)
    v = np.asarray(variances, dtype=np.float32)
    size = n_cells + 1  # index n_cells collects points outside the map (ignored)
    zmax = np.full(size, -np.inf, dtype=np.float32)
    np.maximum.at(zmax, cells, zf)
    if float(v.max()) <= params.min_variance:  # common: every band is the floor's
        band = np.float32(thr * np.sqrt(2.0 * params.min_variance))
    else:
        band = np.maximum(v, np.float32(params.min_variance))
        band *= np.float32(2.0 * thr * thr)
        np.sqrt(band, out=band)
    drop = zmax[cells]
    drop -= zf
    keep = drop <= band
    touched = np.flatnonzero(zmax[:n_cells] > -np.inf)
    any_exact = not float(v.min()) > 0.0
    exact = v <= 0.0 if any_exact else None
    all_kept = bool(keep.all())
    rejected = None if all_kept else ~keep
    with np.errstate(divide="ignore"):
        inv = np.float32(1.0) / v  # float32 is plenty for weights; bincount sums in float64
    if exact is not None:
        inv[exact] = 0.0
    if rejected is not None:
        inv[rejected] = 0.0
    info = np.bincount(cells, inv, minlength=size)
    inv *= zf
    zsum = np.bincount(cells, inv, minlength=size)
    top = np.sqrt(v) if exact is None else np.sqrt(np.maximum(v, 0.0, dtype=np.float32))
    top *= 3.0
    top += zf
    if rejected is not None:
        top[rejected] = np.inf
    lowest = np.full(size, np.inf, dtype=np.float32)
    np.minimum.at(lowest, cells, top)
    with np.errstate(divide="ignore", invalid="ignore"):
        meas_z = zsum[touched] / info[touched]
        meas_var = 1.0 / info[touched]
    if exact is not None:
        sel = exact & keep
        n_exact = np.bincount(cells[sel], minlength=size)[touched]
        z_exact = np.bincount(cells[sel], zf[sel], minlength=size)[touched]
        has = n_exact > 0
        meas_z[has] = z_exact[has] / n_exact[has]
        meas_var[has] = 0.0
    return CellMeasurements(
        touched,
        meas_z,
        meas_var,
        lowest[touched].astype(np.float64),
        None if all_kept else keep,
        drop,
    )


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
) -> UpdateCounts:
    """Fuse points (flat buffer cell index, height, variance) into flat raw-map layers in place.

    A cell index equal to the number of cells marks a point outside the map (ignored).

    ``layers`` maps the raw layer names to 1-D float32 views of the map's arrays. ``colors`` is
    None or (N,) float32 packed RGB.
    """
    counts = UpdateCounts(points=len(cells))
    if len(cells) == 0:
        return counts
    thr = float(params.mahalanobis_distance_threshold)
    n_cells = layers["elevation"].size
    meas = cell_measurements(cells, z, variances, n_cells, params)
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
        noisy = np.zeros(n_cells + 1, dtype=bool)
        noisy[target[noise]] = True
        sel = noisy[cells]
        pc = cells[sel]
        with np.errstate(divide="ignore", invalid="ignore"):
            out_pt = np.abs(np.asarray(z)[sel] - elev[pc]) / np.sqrt(var[pc]) > thr
        n_out = np.bincount(pc[out_pt], minlength=n_cells + 1)[target]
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
        _colour_of_highest(layers["color"], tcells, cells, meas.below_top, colors, n_cells=n_cells)
    low0 = layers["lowest_scan_point"][tcells].astype(np.float64)
    cand = meas.lowest[took]
    lower = ~(cand >= low0)  # NaN prior → take the candidate
    lcells = tcells[lower]
    layers["lowest_scan_point"][lcells] = cand[lower]
    layers["sensor_x_at_lowest_scan"][lcells] = sensor_position[0]
    layers["sensor_y_at_lowest_scan"][lcells] = sensor_position[1]
    layers["sensor_z_at_lowest_scan"][lcells] = sensor_position[2]

    counts.points_used = meas.points_used(cells, took, n_cells)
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
    below_top: np.ndarray,
    colors: np.ndarray,
    *,
    n_cells: int,
) -> None:
    """Give ``target`` cells the colour of their highest point (ties: the larger 0xRRGGBB).

    ``below_top``: per point, the height of its cell's highest point minus its own (0 for the
    highest points, from the cell measurements).
    """
    top = np.flatnonzero(below_top == 0.0)
    bits = np.zeros(n_cells + 1, dtype=np.uint32)
    packed = np.asarray(colors, dtype=np.float32).view(np.uint32)
    np.maximum.at(bits, cells[top], packed[top])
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
