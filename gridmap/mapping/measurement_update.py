"""The measurement update: fuse the points of one cloud into the raw map (a compiled kernel).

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

The kernel sums in the order of the points, in the same float32/float64 types as the numpy
implementation it replaced, which it matches bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from gridmap.errors import MappingError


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


class UpdateScratch:
    """Per-cell work arrays of the measurement update, kept between clouds.

    The kernel leaves every entry it touched back at its initial value, so one scratch serves
    every cloud of a map of ``n_cells`` cells without clearing the whole map each time.
    """

    def __init__(self, n_cells: int) -> None:
        if n_cells >= 2**31 - 1:
            raise MappingError(f"a map of {n_cells} cells is too large (cell indices are int32)")
        size = n_cells + 1
        self.n_cells = n_cells
        self.zmax = np.full(size, -np.inf, dtype=np.float32)
        self.info = np.zeros(size, dtype=np.float64)
        self.zsum = np.zeros(size, dtype=np.float64)
        self.lowest = np.full(size, np.inf, dtype=np.float32)
        self.bits = np.zeros(size, dtype=np.uint32)
        self.n_exact = np.zeros(size, dtype=np.int32)
        self.z_exact = np.zeros(size, dtype=np.float64)
        self.n_keep = np.zeros(size, dtype=np.int32)
        self.n_out = np.full(size, -1, dtype=np.int32)
        self._points = np.empty((4, 0), dtype=np.float32)
        self._touched = np.empty(0, dtype=np.int64)

    def point_buffers(self, n_points: int) -> tuple[np.ndarray, np.ndarray]:
        """(4, n) float32 and (n,) int64 per-point work arrays (grown, never shrunk).

        Kept between clouds: fresh multi-MB arrays for every cloud cost more in page faults
        than the kernel's work on them.
        """
        if self._touched.size < n_points:
            capacity = max(n_points, 2 * self._touched.size)
            self._points = np.empty((4, capacity), dtype=np.float32)
            self._touched = np.empty(capacity, dtype=np.int64)
        return self._points[:, :n_points], self._touched[:n_points]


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
    scratch: UpdateScratch | None = None,
) -> UpdateCounts:
    """Fuse points (flat buffer cell index, height, variance) into flat raw-map layers in place.

    A cell index outside ``0 … n_cells − 1`` (the mapper uses ``n_cells``) marks a point outside
    the map; points with a NaN height or variance are ignored too.

    ``layers`` maps the raw layer names to 1-D float32 views of the map's arrays. ``colors`` is
    None or (N,) float32 packed RGB. ``scratch``: work arrays to reuse between calls (one is
    made when None or of another map size).
    """
    counts = UpdateCounts(points=len(cells))
    if len(cells) == 0:
        return counts
    n_cells = layers["elevation"].size
    if scratch is None or scratch.n_cells != n_cells:
        scratch = UpdateScratch(n_cells)
    zf = np.ascontiguousarray(z, dtype=np.float32)
    vf = np.ascontiguousarray(variances, dtype=np.float32)
    cell_idx = np.asarray(cells)
    if cell_idx.dtype != np.int32 or not cell_idx.flags.c_contiguous:  # the mapper's: int32
        # an index beyond int32 (far outside any map) would wrap: mark it outside first
        big = np.abs(cell_idx) > n_cells
        cell_idx = np.where(big, n_cells, cell_idx).astype(np.int32)
    if colors is None:
        packed = np.zeros(0, dtype=np.uint32)
    else:
        packed = np.ascontiguousarray(colors, dtype=np.float32).view(np.uint32)
    # one band for all points when every variance is at the floor (as the band's formula gives)
    uniform_band = bool(float(vf.max()) <= params.min_variance)
    thr = float(params.mahalanobis_distance_threshold)
    sensor = np.asarray(sensor_position, dtype=np.float64)
    per_point, touched = scratch.point_buffers(len(cell_idx))
    result = _update_kernel(
        cell_idx,
        zf,
        vf,
        packed,
        *(layers[name] for name in _KERNEL_LAYERS[:-1]),
        layers["color"].view(np.uint32),
        scratch.zmax,
        scratch.info,
        scratch.zsum,
        scratch.lowest,
        scratch.bits,
        scratch.n_exact,
        scratch.z_exact,
        scratch.n_keep,
        scratch.n_out,
        *per_point,
        touched,
        uniform_band,
        np.float32(thr * np.sqrt(2.0 * params.min_variance)),
        np.float32(params.min_variance),
        np.float32(2.0 * thr * thr),
        thr,
        np.float32(thr),
        float(time_now),
        float(params.scanning_duration),
        float(params.increase_height_alpha),
        float(params.multi_height_noise),
        np.float32(params.min_horizontal_variance),
        np.float32(time_now),
        np.float32(sensor[0]),
        np.float32(sensor[1]),
        np.float32(sensor[2]),
    )
    (
        counts.points_used,
        counts.cells,
        counts.cells_initialized,
        counts.cells_fused,
        counts.cells_ignored,
        counts.cells_raised,
        counts.cells_noise,
    ) = (int(v) for v in result)
    return counts


# the raw layers the kernel reads and writes, in its argument order (colour last, as bits)
_KERNEL_LAYERS = (
    "elevation",
    "variance",
    "time",
    "horizontal_variance_x",
    "horizontal_variance_y",
    "horizontal_variance_xy",
    "lowest_scan_point",
    "sensor_x_at_lowest_scan",
    "sensor_y_at_lowest_scan",
    "sensor_z_at_lowest_scan",
    "color",
)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _update_kernel(  # noqa: PLR0917 - one compiled pass, flat args
    cells,
    z,
    v,
    packed,
    elev,
    var,
    time_layer,
    hvx,
    hvy,
    hvxy,
    lowest_layer,
    sensor_x,
    sensor_y,
    sensor_z,
    color_bits,
    zmax,
    info,
    zsum,
    lowest,
    bits,
    n_exact,
    z_exact,
    n_keep,
    n_out,
    band,
    inv,
    weighted,
    top,
    touched,
    uniform_band,
    band_floor,
    min_variance,
    band_factor,
    thr,
    thr32,
    time_now,
    scanning_duration,
    alpha,
    multi_height_noise,
    min_hv,
    time32,
    sx,
    sy,
    sz,
):
    """The rule of the module docstring in three passes over the points and two over cells."""
    n_cells = elev.size
    n_points = cells.size
    has_color = packed.size == n_points
    # pass 0 (no scatter, vectorizes): per-point band, weight, weighted height and z + 3σ;
    # a negative band marks a point to ignore (outside the map, NaN height or variance)
    for k in range(n_points):
        c = cells[k]
        zk = z[k]
        vk = v[k]
        bk = band_floor if uniform_band else np.sqrt(max(vk, min_variance) * band_factor)
        ignored = (c < 0) | (c >= n_cells) | np.isnan(zk) | np.isnan(vk)  # no branch: vectorizes
        band[k] = np.float32(-1.0) if ignored else bk
        ik = np.float32(1.0) / vk if vk > 0 else np.float32(0.0)
        inv[k] = ik if vk > 0 else np.float32(-1.0)  # −1: an exact point (σ² ≤ 0)
        weighted[k] = ik * zk
        top[k] = np.sqrt(max(vk, np.float32(0.0))) * np.float32(3.0) + zk
    # pass 1: the highest point of each cell (and the list of touched cells)
    n_touched = 0
    for k in range(n_points):
        if band[k] < 0:
            continue
        c = cells[k]
        if zmax[c] == -np.inf:
            touched[n_touched] = c
            n_touched += 1
        zmax[c] = max(zmax[c], z[k])
    # pass 2: inverse-variance sums over the highest surface, lowest z + 3σ, colour of the top.
    # Neighbouring points often share a cell: a run of them is summed in registers, loaded
    # and stored once (the same operations in the same order as one by one).
    cur = -1
    cur_zmax = cur_low = np.float32(0.0)
    cur_info = cur_zsum = 0.0
    cur_keep = 0
    for k in range(n_points):
        if band[k] < 0:
            continue
        c = cells[k]
        if c != cur:
            if cur >= 0:
                info[cur] = cur_info
                zsum[cur] = cur_zsum
                n_keep[cur] = cur_keep
                lowest[cur] = cur_low
            cur = c
            cur_zmax = zmax[c]
            cur_info = info[c]
            cur_zsum = zsum[c]
            cur_keep = n_keep[c]
            cur_low = lowest[c]
        drop = cur_zmax - z[k]
        if drop <= band[k]:
            cur_keep += 1
            if inv[k] >= 0:
                cur_info += inv[k]
                cur_zsum += weighted[k]
            else:
                n_exact[c] += 1
                z_exact[c] += z[k]
            cur_low = min(cur_low, top[k])
        if has_color and drop == 0:
            bits[c] = max(bits[c], packed[k])
    if cur >= 0:
        info[cur] = cur_info
        zsum[cur] = cur_zsum
        n_keep[cur] = cur_keep
        lowest[cur] = cur_low
    # cells: gate the consolidated measurement against the prior
    n_init = n_fuse = n_ignore = n_raise = n_noise = points_used = 0
    for j in range(n_touched):
        c = touched[j]
        if n_exact[c] > 0:
            mz = z_exact[c] / n_exact[c]
            mv = 0.0
        else:
            mz = zsum[c] / info[c]
            mv = 1.0 / info[c]
        h0 = np.float64(elev[c])
        v0 = np.float64(var[c])
        t0 = np.float64(time_layer[c])
        recent = (time_now - t0) <= scanning_duration
        took = False
        if not (np.isfinite(h0) and np.isfinite(v0)):
            n_init += 1
            elev[c] = mz
            var[c] = mv
            took = True
        elif not (abs(mz - h0) / np.sqrt(v0) > thr):  # NaN (0/0) counts as inside the gate
            n_fuse += 1
            denom = v0 + mv
            if denom > 0:
                elev[c] = (v0 * mz + mv * h0) / denom
                var[c] = v0 * mv / denom
            else:
                elev[c] = 0.5 * (h0 + mz)
                var[c] = 0.0
            took = True
        elif recent and h0 > mz:
            n_ignore += 1
        elif recent:
            n_raise += 1
            elev[c] = alpha * h0 + (1.0 - alpha) * mz
            var[c] = alpha * v0 + (1.0 - alpha) * mv
        else:
            n_noise += 1
            n_out[c] = 0  # a noise cell: its points outside the prior's gate are counted below
        if took:
            points_used += n_keep[c]
            time_layer[c] = time32
            hvx[c] = min_hv
            hvy[c] = min_hv
            hvxy[c] = 0.0
            if has_color:
                color_bits[c] = bits[c]
            cand = np.float64(lowest[c])
            if not (cand >= np.float64(lowest_layer[c])):  # NaN prior: take the candidate
                lowest_layer[c] = lowest[c]
                sensor_x[c] = sx
                sensor_y[c] = sy
                sensor_z[c] = sz
    if n_noise:
        # every point of a noise cell outside the gate of the prior adds multi_height_noise
        for k in range(n_points):
            if band[k] < 0 or n_out[cells[k]] < 0:
                continue
            c = cells[k]
            if abs(z[k] - elev[c]) / np.sqrt(var[c]) > thr32:
                n_out[c] += 1
        for j in range(n_touched):
            c = touched[j]
            if n_out[c] >= 0:
                var[c] = np.float64(var[c]) + multi_height_noise * n_out[c]
    # leave the scratch as found
    for j in range(n_touched):
        c = touched[j]
        zmax[c] = -np.inf
        info[c] = 0.0
        zsum[c] = 0.0
        lowest[c] = np.inf
        bits[c] = 0
        n_exact[c] = 0
        z_exact[c] = 0.0
        n_keep[c] = 0
        n_out[c] = -1
    return (points_used, n_touched, n_init, n_fuse, n_ignore, n_raise, n_noise)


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
