"""The mapper's per-point front end in one compiled pass (numba).

From the sensor-frame points of one cloud to the measurement update's input, point by point:
validity (finite, not (0, 0, 0)), depth cut-offs (structured light, stereo), the transform to
the map frame, the height limits relative to the base, the height variance (sensor noise and
the rotation uncertainty of the pose), the drop of invalid variances and the flat buffer cell
index with the inside-map test. The kept points come out compacted, in input order.

The arithmetic replicates the numpy reference functions (``point_filter``, ``sensor_models``,
``GridMap.get_indices``) operation by operation, in the same float32/float64 types, so the
results are the same bits; the one exception is the laser model, whose numpy reference takes
the beam projection from a BLAS matrix-vector product (see :func:`process_points`).

The kernel is compiled once, for one signature (read-only float32 inputs of any strides), at
import; ``cache=True`` keeps the machine code on disk between runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numba import types

from gridmap.mapping.config import SensorProcessorConfig

SENSOR_CODES = {"structured_light": 0, "laser": 1, "perfect": 2, "stereo": 3}
_STRUCTURED_LIGHT, _LASER, _PERFECT, _STEREO = 0, 1, 2, 3

# float32 parameters (slots of the ``f32`` argument)
_R = 0  # 12 values: rows of [R | t] sensor → map
_DEPTH_LO, _DEPTH_HI, _HEIGHT_LO, _HEIGHT_HI = 12, 13, 14, 15
_SL_A, _SL_B, _SL_C, _SL_D, _SL_LATERAL, _G01_32, _G2_32 = 16, 17, 18, 19, 20, 21, 22
_N_F32 = 23
# float64 parameters (``f64``)
_G01, _G2, _GX, _GY, _GZ, _GG = 0, 1, 2, 3, 4, 5
_BEAM_CONSTANT, _BEAM_ANGLE, _MIN_RADIUS2 = 6, 7, 8
_DISPARITY_F, _P1, _P2, _P3, _P4, _P5, _STEREO_LATERAL, _HALF_HEIGHT = 9, 10, 11, 12, 13, 14, 15, 16
_BASE_X, _BASE_Y, _S00, _S01, _S11 = 17, 18, 19, 20, 21
_LX, _LY, _CX, _CY, _RES = 22, 23, 24, 25, 26
_N_F64 = 27
# integer parameters (``i64``)
_TYPE, _CHECK_VALID, _HAS_ROTATION, _N0, _N1, _S0, _S1 = 0, 1, 2, 3, 4, 5, 6
_WIDTH, _HAS_COLORS, _HAS_POWER, _HAS_PIXELS = 7, 8, 9, 10
_N_I64 = 11
# counts (``counts`` output)
_N_COUNTS = 5


def _array(dtype: Any, layout: str, readonly: bool = False) -> types.Array:
    # inputs: read-only, any strides and unaligned accepted (views into message buffers)
    return types.Array(dtype, 1, layout, readonly=readonly, aligned=not readonly)


_IN_F32 = _array(types.float32, "A", readonly=True)
_IN_F64 = _array(types.float64, "A", readonly=True)
_SIGNATURE = types.void(
    _IN_F32,  # x
    _IN_F32,  # y
    _IN_F32,  # z
    _array(types.uint32, "A", readonly=True),  # colours (packed bits; empty: none)
    _IN_F32,  # z ** normal_factor_e (empty: not needed)
    _IN_F64,  # pixel rows (empty: from the point index)
    _IN_F64,  # pixel columns
    _array(types.float32, "C", readonly=True),  # f32 parameters
    _array(types.float64, "C", readonly=True),  # f64 parameters
    _array(types.int64, "C", readonly=True),  # i64 parameters
    _array(types.int32, "C"),  # out: cells
    _array(types.float32, "C"),  # out: z
    _array(types.float32, "C"),  # out: variances
    _array(types.uint32, "C"),  # out: colours
    _array(types.int64, "C"),  # out: counts
)


# The pass runs over blocks of points: a block is copied from the (strided) input into
# contiguous scratch arrays, the arithmetic runs in branch-free loops over the block (which LLVM
# vectorizes: the point of the design, ~4× faster than a branchy per-point loop), and the kept
# points are then compacted into the outputs.
_BLOCK = 1024


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _axis_index(p, length, centre, r, n, start):  # noqa: PLR0917
    """Buffer index along one axis and inside flag, with the core's float64 arithmetic."""
    half = 0.5 * length
    t = (p - centre) - half
    inside = (t <= 0.0) & (t > -length)
    u = ((p - half) - centre) / -r
    u = u if inside else 0.0  # outside (NaN, far away): any index, but a defined conversion
    i = min(np.int64(u), n - 1)  # truncation as the core; just inside the min edge → n − 1
    i += start
    i -= n * (i >= n)
    return i, inside


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _geometry(bx, by, bz, m, f32, f64, i64, xm, ym, zm, cell, level, inside):  # noqa: PLR0917
    """Validity, depth, transform, height limits, cell index of a block; the stage counts.

    ``level[q]``: how many of the stages valid, depth, height point q passed (0–3).
    """
    no_check = i64[_CHECK_VALID] == 0
    depth_lo, depth_hi = f32[_DEPTH_LO], f32[_DEPTH_HI]
    height_lo, height_hi = f32[_HEIGHT_LO], f32[_HEIGHT_HI]
    r00, r01, r02, t0 = f32[0], f32[1], f32[2], f32[3]
    r10, r11, r12, t1 = f32[4], f32[5], f32[6], f32[7]
    r20, r21, r22, t2 = f32[8], f32[9], f32[10], f32[11]
    lx, ly, cx, cy, res = f64[_LX], f64[_LY], f64[_CX], f64[_CY], f64[_RES]
    n0, n1, s0, s1 = i64[_N0], i64[_N1], i64[_S0], i64[_S1]
    n_valid = n_depth = n_height = 0
    for q in range(m):
        x, y, z = bx[q], by[q], bz[q]
        # valid_point_mask: float32 |p|² finite and positive
        norm2 = x * x + y * y + z * z
        ok1 = no_check | ((norm2 > 0.0) & (norm2 < np.inf))
        ok2 = ok1 & (z >= depth_lo) & (z <= depth_hi)
        # the transform: ((x·r0 + t) + y·r1) + z·r2 in float32 (float32 constants)
        px = x * r00 + t0 + y * r01 + z * r02
        py = x * r10 + t1 + y * r11 + z * r12
        pz = x * r20 + t2 + y * r21 + z * r22
        ok3 = ok2 & (pz >= height_lo) & (pz <= height_hi)
        i, in_x = _axis_index(np.float64(px), lx, cx, res, n0, s0)
        j, in_y = _axis_index(np.float64(py), ly, cy, res, n1, s1)
        xm[q], ym[q], zm[q] = px, py, pz
        cell[q] = i * n1 + j
        level[q] = np.int8(ok1) + np.int8(ok2) + np.int8(ok3)
        inside[q] = in_x & in_y
        n_valid += ok1
        n_depth += ok2
        n_height += ok3
    return n_valid, n_depth, n_height


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _structured_light(bz, bpow, m, f32, i64, var):  # noqa: PLR0917
    """J_S Σ_S J_Sᵀ of a block, float32 throughout as numpy computes it.

    sensor_noise: σ_n = a + b·(z − c)² + d·z^e (``bpow`` = z^e), σ_l = lateral·z;
    sensor_height_variance: σ_l²·(g0² + g1²) + σ_n²·g2², float32 with float32 factors.
    """
    a, b, c, d = f32[_SL_A], f32[_SL_B], f32[_SL_C], f32[_SL_D]
    lateral, g01, g2 = f32[_SL_LATERAL], f32[_G01_32], f32[_G2_32]
    if i64[_HAS_POWER]:
        for q in range(m):
            s = bz[q] - c
            s = s * s * b + a + d * bpow[q]
            lat = bz[q] * lateral
            var[q] = np.float64(lat * lat * g01 + s * s * g2)
    else:
        for q in range(m):
            s = bz[q] - c
            s = s * s * b + a
            lat = bz[q] * lateral
            var[q] = np.float64(lat * lat * g01 + s * s * g2)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _laser(bx, by, bz, m, f64, var):  # noqa: PLR0917
    """J_S Σ_S J_Sᵀ of a block (float64): Σ_S = σ_l² I + (σ_n² − σ_l²) u uᵀ, u the beam."""
    gx, gy, gz, gg = f64[_GX], f64[_GY], f64[_GZ], f64[_GG]
    beam_constant, beam_angle, min_radius2 = (
        f64[_BEAM_CONSTANT],
        f64[_BEAM_ANGLE],
        f64[_MIN_RADIUS2],
    )
    for q in range(m):
        px, py, pz = np.float64(bx[q]), np.float64(by[q]), np.float64(bz[q])
        norm2 = px * px + py * py + pz * pz
        sigma_l = beam_constant + beam_angle * np.sqrt(norm2)
        var_l = sigma_l * sigma_l
        gu = px * gx + py * gy + pz * gz
        gu2 = gu * gu / norm2 if norm2 > 0.0 else 0.0
        var[q] = var_l * gg + (min_radius2 - var_l) * gu2


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _stereo(bx, by, bz, brow, bcol, m, f64, var):  # noqa: PLR0917
    """J_S Σ_S J_Sᵀ of a block (float64): the disparity model at each point's pixel."""
    f, p1, p2, p3 = f64[_DISPARITY_F], f64[_P1], f64[_P2], f64[_P3]
    p4, p5, lateral, half_height = f64[_P4], f64[_P5], f64[_STEREO_LATERAL], f64[_HALF_HEIGHT]
    g01, g2 = f64[_G01], f64[_G2]
    for q in range(m):
        px, py, pz = np.float64(bx[q]), np.float64(by[q]), np.float64(bz[q])
        disparity = f / pz
        jac = f / (disparity * disparity)
        radial = np.hypot(p3 * disparity + p4 - bcol[q], half_height - brow[q])
        disparity_variance = (p5 * disparity + p2) * radial + p1
        sigma_l = lateral * np.sqrt(px * px + py * py + pz * pz)
        var_n = jac * jac * disparity_variance
        var[q] = sigma_l * sigma_l * g01 + var_n * g2


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _variance_check(xm, ym, m, f64, i64, level, inside, var, var32, keep):  # noqa: PLR0917
    """Add the rotation term, drop invalid variances, cast to float32; kept: inside points.

    rotation_height_variance: vy²·s00 − 2·vx·vy·s01 + vx²·s11 with the levers v = p − base.
    """
    bx, by = f64[_BASE_X], f64[_BASE_Y]
    s00, s01, s11 = f64[_S00], f64[_S01], f64[_S11]
    if i64[_HAS_ROTATION]:
        for q in range(m):
            vx = np.float64(xm[q]) - bx
            vy = np.float64(ym[q]) - by
            var[q] = var[q] + ((vy * vy * s00 - vx * 2.0 * vy * s01) + vx * vx * s11)
    n_variance = n_in = 0
    for q in range(m):
        v = var[q]
        ok4 = (level[q] == 3) & (abs(v) < np.inf) & (v >= 0.0)
        ok5 = ok4 & inside[q]
        var32[q] = np.float32(v)
        keep[q] = ok5
        n_variance += ok4
        n_in += ok5
    return n_variance, n_in


@numba.njit(_SIGNATURE, cache=True, nogil=True, error_model="numpy")
def _front_end(  # noqa: PLR0917 - the whole pass
    xs, ys, zs, colors, power, rows, cols, f32, f64, i64, out_cells, out_z, out_var, out_col, counts
):
    """The per-point pipeline; kept points compacted into ``out_*``, stage counts in ``counts``."""
    kind, width = i64[_TYPE], i64[_WIDTH]
    has_colors, has_power, has_pixels = (
        i64[_HAS_COLORS] != 0,
        i64[_HAS_POWER] != 0,
        i64[_HAS_PIXELS] != 0,
    )
    block = min(_BLOCK, len(xs))
    scratch32 = np.empty((7, block), np.float32)  # rows: contiguous block arrays
    bx, by, bz, bpow = scratch32[0], scratch32[1], scratch32[2], scratch32[3]
    xm, ym, zm = scratch32[4], scratch32[5], scratch32[6]
    scratch64 = np.empty((3, block), np.float64)
    brow, bcol, var = scratch64[0], scratch64[1], scratch64[2]
    var32 = np.empty(block, np.float32)
    cell = np.empty(block, np.int32)
    level = np.empty(block, np.int8)
    inside = np.empty(block, np.bool_)
    keep = np.empty(block, np.bool_)
    n_valid = n_depth = n_height = n_variance = n_kept = 0
    for start in range(0, len(xs), _BLOCK):
        m = min(_BLOCK, len(xs) - start)
        for q in range(m):  # gather from the strided input
            bx[q], by[q], bz[q] = xs[start + q], ys[start + q], zs[start + q]
        if has_power:
            for q in range(m):
                bpow[q] = power[start + q]
        c1, c2, c3 = _geometry(bx, by, bz, m, f32, f64, i64, xm, ym, zm, cell, level, inside)
        n_valid += c1
        n_depth += c2
        n_height += c3
        if kind == _STRUCTURED_LIGHT:
            _structured_light(bz, bpow, m, f32, i64, var)
        elif kind == _LASER:
            _laser(bx, by, bz, m, f64, var)
        elif kind == _STEREO:
            for q in range(m):
                if has_pixels:
                    brow[q], bcol[q] = rows[start + q], cols[start + q]
                else:  # the pixel of an organized cloud's point k: (k // W, k % W)
                    brow[q] = np.float64((start + q) // width)
                    bcol[q] = np.float64((start + q) % width)
            _stereo(bx, by, bz, brow, bcol, m, f64, var)
        else:  # perfect
            var[:m] = 0.0
        c4, c5 = _variance_check(xm, ym, m, f64, i64, level, inside, var, var32, keep)
        n_variance += c4
        # compaction without branches: write every point, advance over the kept ones (the
        # write position never passes start + q, inside the outputs of length ≥ N)
        n = n_kept
        for q in range(m):
            out_cells[n] = cell[q]
            out_z[n] = zm[q]
            out_var[n] = var32[q]
            n += keep[q]
        if has_colors:
            n = n_kept
            for q in range(m):
                out_col[n] = colors[start + q]
                n += keep[q]
        n_kept += c5
    counts[0] = n_valid
    counts[1] = n_depth
    counts[2] = n_height
    counts[3] = n_variance
    counts[4] = n_kept


@dataclass
class FrontEndResult:
    """The kept points (inside the map) and the number of points that passed each stage."""

    cells: np.ndarray  # int32 flat buffer index (i·n1 + j)
    z: np.ndarray  # float32 map-frame height
    variances: np.ndarray  # float32 height variance
    colors: np.ndarray | None  # float32 packed RGB, or None
    points_finite: int
    points_after_depth: int
    points_after_height: int
    points_valid_variance: int
    points_in_map: int


def _float32(value: float) -> np.float32:
    """``value`` as numpy casts a Python float against a float32 array (±inf on overflow)."""
    with np.errstate(over="ignore", under="ignore"):
        return np.float32(value)


def _parameters(
    cfg: SensorProcessorConfig,
    *,
    sensor_to_map: np.ndarray,
    base_to_map: np.ndarray,
    rotation_covariance: np.ndarray | None,
    grid: Any,
    image_height: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's float32, float64 and integer parameter vectors."""
    f32 = np.zeros(_N_F32, dtype=np.float32)
    f64 = np.zeros(_N_F64, dtype=np.float64)
    i64 = np.zeros(_N_I64, dtype=np.int64)
    f32[_R : _R + 12] = np.asarray(sensor_to_map, dtype=np.float64)[:3].reshape(-1)
    depth = cfg.type in ("structured_light", "stereo")
    # depth_cutoff_mask / height_limit_mask compare float32 with the limits cast to float32
    f32[_DEPTH_LO] = _float32(cfg.cutoff_min_depth) if depth else -np.inf
    f32[_DEPTH_HI] = _float32(cfg.cutoff_max_depth) if depth else np.inf
    base_z = float(base_to_map[2, 3])
    below, above = cfg.ignore_points_below, cfg.ignore_points_above
    f32[_HEIGHT_LO] = _float32(base_z + below) if np.isfinite(below) else -np.inf
    f32[_HEIGHT_HI] = _float32(base_z + above) if np.isfinite(above) else np.inf
    for slot, value in (
        (_SL_A, cfg.normal_factor_a),
        (_SL_B, cfg.normal_factor_b),
        (_SL_C, cfg.normal_factor_c),
        (_SL_D, cfg.normal_factor_d),
        (_SL_LATERAL, cfg.lateral_factor),
    ):
        f32[slot] = _float32(value)
    g = np.asarray(sensor_to_map, dtype=np.float64)[2, :3]  # e_zᵀ C_MS
    g01, g2 = float(g[0] ** 2 + g[1] ** 2), float(g[2] ** 2)
    f32[_G01_32], f32[_G2_32] = _float32(g01), _float32(g2)
    f64[_G01], f64[_G2] = g01, g2
    f64[_GX : _GZ + 1] = g
    f64[_GG] = float(g @ g)
    f64[_BEAM_CONSTANT], f64[_BEAM_ANGLE] = cfg.beam_constant, cfg.beam_angle
    f64[_MIN_RADIUS2] = cfg.min_radius**2
    f64[_DISPARITY_F] = cfg.depth_to_disparity_factor
    f64[_P1 : _P5 + 1] = (cfg.p_1, cfg.p_2, cfg.p_3, cfg.p_4, cfg.p_5)
    f64[_STEREO_LATERAL] = cfg.lateral_factor
    f64[_HALF_HEIGHT] = 0.5 * image_height
    f64[_BASE_X], f64[_BASE_Y] = base_to_map[0, 3], base_to_map[1, 3]
    has_rotation = rotation_covariance is not None and bool(np.any(rotation_covariance[:2, :2]))
    if has_rotation:
        s = np.asarray(rotation_covariance, dtype=np.float64)
        f64[_S00], f64[_S01], f64[_S11] = s[0, 0], s[0, 1], s[1, 1]
    f64[_LX], f64[_LY] = grid.length
    f64[_CX], f64[_CY] = grid.position
    f64[_RES] = grid.resolution
    i64[_TYPE] = SENSOR_CODES[cfg.type]
    i64[_HAS_ROTATION] = has_rotation
    i64[_N0], i64[_N1] = grid.size
    i64[_S0], i64[_S1] = grid.start_index
    return f32, f64, i64


def process_points(
    points: np.ndarray,
    colors: np.ndarray | None,
    cfg: SensorProcessorConfig,
    grid: Any,
    *,
    sensor_to_map: np.ndarray,
    base_to_map: np.ndarray,
    rotation_covariance: np.ndarray | None = None,
    image_shape: tuple[int, int] | None = None,
    pixel_rows: np.ndarray | None = None,
    pixel_cols: np.ndarray | None = None,
    check_valid: bool = True,
    buffers: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> FrontEndResult:
    """Filter, transform, weigh and index the points of one cloud in one pass.

    ``points``: (N, 3) float32 sensor-frame points, any strides (e.g. a view into a
    PointCloud2 buffer). ``colors``: (N,) packed RGB (float32 bits or uint32) or None. ``grid``:
    the map (its geometry and buffer start). ``image_shape``: (H, W) of an organized cloud (the
    stereo model takes a point's pixel from its index k: row k // W, column k % W) unless
    ``pixel_rows``/``pixel_cols`` give them (e.g. averaged by the voxel grid). ``check_valid``:
    False when the points are known to be valid (the voxel grid's centroids). ``buffers``: work
    arrays of length ≥ N for the cells (int32), heights, variances (float32) and colours
    (uint32); the result arrays are views into them.

    Bit for bit equal to the numpy reference functions, except for the laser model: its
    reference projects the beam with a BLAS product (FMA, unknown summation order), here it is
    ``(x·g0 + y·g1) + z·g2``; both are within a few float64 ulps, so the float32 variances
    agree to 1 float32 ulp.
    """
    pts = np.asarray(points)
    if pts.dtype != np.float32 or pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must be (N, 3) float32, got {pts.shape} {pts.dtype}")
    n = len(pts)
    height, width = image_shape or (0, 0)
    if cfg.type == "stereo" and pixel_rows is None and image_shape is None:
        raise ValueError("the stereo model needs the image shape or the pixel rows/columns")
    f32, f64, i64 = _parameters(
        cfg,
        sensor_to_map=sensor_to_map,
        base_to_map=base_to_map,
        rotation_covariance=rotation_covariance,
        grid=grid,
        image_height=height,
    )
    i64[_CHECK_VALID] = check_valid
    i64[_WIDTH] = width
    z = pts[:, 2]
    power = _EMPTY_F32
    if cfg.type == "structured_light" and cfg.normal_factor_d != 0.0:
        # numpy's float32 power on a contiguous array (its SIMD loop, not libm's powf), as
        # sensor_noise computes it: the same bits
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            power = np.power(np.ascontiguousarray(z), cfg.normal_factor_e)
        i64[_HAS_POWER] = 1
    rows = cols = _EMPTY_F64
    if pixel_rows is not None and pixel_cols is not None:
        rows = np.asarray(pixel_rows, dtype=np.float64)
        cols = np.asarray(pixel_cols, dtype=np.float64)
        i64[_HAS_PIXELS] = 1
    bits = _EMPTY_U32
    if colors is not None:
        bits = np.asarray(colors).view(np.uint32)
        i64[_HAS_COLORS] = 1
    if buffers is None:
        buffers = (
            np.empty(n, np.int32),
            np.empty(n, np.float32),
            np.empty(n, np.float32),
            np.empty(n if colors is not None else 0, np.uint32),
        )
    cells, heights, variances, out_col = buffers
    # the kernel does not check bounds: the inputs must match the points, the outputs cover them
    inputs = ([bits] if colors is not None else []) + ([rows, cols] if i64[_HAS_PIXELS] else [])
    outputs = [cells, heights, variances] + ([out_col] if colors is not None else [])
    if any(len(a) != n for a in inputs) or any(len(a) < n for a in outputs):
        raise ValueError(
            f"per-point arrays of lengths {[len(a) for a in inputs + outputs]} for {n} points"
        )
    counts = np.zeros(_N_COUNTS, dtype=np.int64)
    _front_end(
        pts[:, 0], pts[:, 1], z, bits, power, rows, cols, f32, f64, i64,
        cells, heights, variances, out_col, counts,
    )  # fmt: skip
    m = int(counts[4])
    return FrontEndResult(
        cells=cells[:m],
        z=heights[:m],
        variances=variances[:m],
        colors=None if colors is None else out_col[:m].view(np.float32),
        points_finite=int(counts[0]),
        points_after_depth=int(counts[1]),
        points_after_height=int(counts[2]),
        points_valid_variance=int(counts[3]),
        points_in_map=m,
    )


_EMPTY_F32 = np.zeros(0, dtype=np.float32)
_EMPTY_F64 = np.zeros(0, dtype=np.float64)
_EMPTY_U32 = np.zeros(0, dtype=np.uint32)
