"""Benchmark the elevation mapper: one 640×480 structured-light frame into a 2.5 × 2.5 m map.

Run: ``python benchmarks/mapping.py [--repeats N]``. Prints the median time per stage of
``ElevationMapper.add_point_cloud`` (points = the compiled per-point front end of filters,
transform, variances and cell indices; update; clean; motion), the full call, and the fusion
of the full map, each with the ratio against a straightforward numpy implementation measured in
the same run (which also cross-checks the results). Single-threaded: BLAS/OpenMP thread pools
are limited to one thread before numpy is imported.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
import types  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from scipy.special import ndtr  # noqa: E402
from timing import median_time  # noqa: E402

from gridmap.grid_map import GridMap  # noqa: E402
from gridmap.mapping import ElevationMapper, MappingConfig, sensor_preset  # noqa: E402
from gridmap.mapping import mapper as mapper_module  # noqa: E402
from gridmap.mapping.fusion import UNCERTAINTY_FACTOR  # noqa: E402
from gridmap.mapping.visibility import SCAN_LAYERS, max_height_layer  # noqa: E402

WIDTH, HEIGHT, FOCAL = 640, 480, 525.0


def camera_frame(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """An organized Kinect-like frame of gently rolling ground, and the sensor→base transform."""
    pitch = math.radians(55.0)
    optical_to_base = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    c, s = math.cos(pitch), math.sin(pitch)
    tilt = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    sensor_to_base = np.eye(4)
    sensor_to_base[:3, :3] = tilt @ optical_to_base
    sensor_to_base[:3, 3] = (0.0, 0.0, 1.0)
    u, v = np.meshgrid(np.arange(WIDTH), np.arange(HEIGHT))
    dirs = np.stack([(u - WIDTH / 2) / FOCAL, (v - HEIGHT / 2) / FOCAL, np.ones(u.shape)], -1)
    dirs = dirs.reshape(-1, 3)
    world = dirs @ sensor_to_base[:3, :3].T
    depth = 1.0 / -world[:, 2]  # flat ground at z = 0
    pts = dirs * depth[:, None]
    pts[:, 2] += rng.normal(0, 0.002, len(pts))
    return pts.reshape(HEIGHT, WIDTH, 3).astype(np.float32), sensor_to_base


# ------------------------------------------------------------------------------------------
# straightforward numpy reference: same rule, plainly written (float64, lexsort, unique)


def reference_add(
    mapper: ElevationMapper,
    points: np.ndarray,
    sensor_to_base: np.ndarray,
    base_to_map: np.ndarray,
    stamp_s: float,
) -> None:
    """The measurement update of one structured-light frame, plainly written (no pose noise)."""
    cfg = mapper.config
    sp = cfg.sensor_processor
    m = mapper.raw_map
    pts = points.reshape(-1, 3).astype(np.float64)
    pts = pts[np.isfinite(pts).all(axis=1) & (np.linalg.norm(pts, axis=1) > 0)]
    pts = pts[(pts[:, 2] >= sp.cutoff_min_depth) & (pts[:, 2] <= sp.cutoff_max_depth)]
    t = base_to_map @ sensor_to_base
    world = pts @ t[:3, :3].T + t[:3, 3]
    sigma = sp.normal_factor_a + sp.normal_factor_b * (pts[:, 2] - sp.normal_factor_c) ** 2
    lateral = sp.lateral_factor * pts[:, 2]
    g = t[2, :3]
    var = lateral**2 * (g[0] ** 2 + g[1] ** 2) + sigma**2 * g[2] ** 2
    idx, inside = m.get_indices(world[:, :2])
    idx, world, var = idx[inside], world[inside], var[inside]
    cells = idx[:, 0] * int(m.size[1]) + idx[:, 1]
    order = np.argsort(cells, kind="stable")
    cells, z, var = cells[order], world[order, 2], var[order]
    uniq, start, inverse = np.unique(cells, return_index=True, return_inverse=True)
    thr = cfg.mahalanobis_distance_threshold
    zmax = np.maximum.reduceat(z, start)
    band = thr * np.sqrt(2.0 * np.maximum(var, cfg.min_variance))
    keep = z >= zmax[inverse] - band
    info = np.add.reduceat(np.where(keep, 1.0 / var, 0.0), start)
    zsum = np.add.reduceat(np.where(keep, z / var, 0.0), start)
    mz, mv = zsum / info, 1.0 / info
    e = m.get("elevation").reshape(-1)
    v = m.get("variance").reshape(-1)
    tm = m.get("time").reshape(-1)
    h0, v0 = e[uniq].astype(np.float64), v[uniq].astype(np.float64)
    valid = np.isfinite(h0) & np.isfinite(v0)
    with np.errstate(invalid="ignore", divide="ignore"):
        gate = ~(np.abs(mz - h0) / np.sqrt(v0) > thr)
    init, fuse = ~valid, valid & gate
    new_e, new_v = h0.copy(), v0.copy()
    new_e[init], new_v[init] = mz[init], mv[init]
    new_e[fuse] = (v0[fuse] * mz[fuse] + mv[fuse] * h0[fuse]) / (v0[fuse] + mv[fuse])
    new_v[fuse] = v0[fuse] * mv[fuse] / (v0[fuse] + mv[fuse])
    recent = (stamp_s - tm[uniq]) <= cfg.scanning_duration
    raise_ = valid & ~gate & recent & (mz >= h0)
    new_e[raise_], new_v[raise_] = mz[raise_], mv[raise_]
    e[uniq], v[uniq] = new_e, new_v
    tm[uniq[init | fuse]] = stamp_s
    v[v < cfg.min_variance] = cfg.min_variance
    v[v > cfg.max_variance] = np.inf


def reference_fuse(m: GridMap) -> np.ndarray:
    """Per-cell loop, numpy inside (the straightforward port of ElevationMap::fuse)."""
    e = m.get_unwrapped("elevation")
    hvx = m.get_unwrapped("horizontal_variance_x")
    hvy = m.get_unwrapped("horizontal_variance_y")
    r = m.resolution
    n0, n1 = e.shape
    out = np.full(e.shape, np.nan)
    for i, j in zip(*np.nonzero(np.isfinite(e)), strict=True):
        s1, s2 = math.sqrt(hvx[i, j]), math.sqrt(hvy[i, j])
        a = UNCERTAINTY_FACTOR * max(s1, s2) + r / math.sqrt(2)
        k = int(a / r)
        i0, i1, j0, j1 = max(0, i - k), min(n0, i + k + 1), max(0, j - k), min(n1, j + k + 1)
        di, dj = np.meshgrid(np.arange(i0, i1) - i, np.arange(j0, j1) - j, indexing="ij")
        dx, dy = np.abs(di * r), np.abs(dj * r)
        inside = (dx / (UNCERTAINTY_FACTOR * s1 + r / math.sqrt(2))) ** 2 + (
            dy / (UNCERTAINTY_FACTOR * s2 + r / math.sqrt(2))
        ) ** 2 <= 1
        w = (ndtr((dx + r / 2) / s1) - ndtr((dx - r / 2) / s1)) * (
            ndtr((dy + r / 2) / s2) - ndtr((dy - r / 2) / s2)
        )
        block = e[i0:i1, j0:j1]
        ok = inside & np.isfinite(block)
        out[i, j] = np.sum(w[ok] * block[ok]) / np.sum(w[ok])
    return out


def reference_visibility(mapper: ElevationMapper, stamp_s: float) -> tuple[int, np.ndarray]:
    """The visibility clean-up vectorized over all traced cells in numpy (the implementation
    the compiled kernels replaced): unwrapped copies, ``np.minimum.at``, removal mask, write
    back. Returns the number of removed cells and the max-height layer (unwrapped)."""
    m = mapper.raw_map
    un = {name: m.get_unwrapped(name) for name in m.layers if name != "color"}
    r = m.resolution
    ox, oy = (float(v) for v in m.position + 0.5 * m.length - 0.5 * r)
    n0, n1 = (int(v) for v in m.size)
    valid = np.isfinite(un["elevation"]) & np.isfinite(un["variance"])
    low32, sx32, sy32, sz32 = (un[name] for name in SCAN_LAYERS)
    ti, tj = np.nonzero(valid & np.isfinite(low32) & np.isfinite(sx32) & np.isfinite(sy32))
    sx, sy, sz, low = (a[ti, tj].astype(np.float64) for a in (sx32, sy32, sz32, low32))
    si_f, sj_f = (ox + 0.5 * r - sx) / r, (oy + 0.5 * r - sy) / r
    inside = (si_f >= 0) & (si_f < n0) & (sj_f >= 0) & (sj_f < n1)
    dist = np.hypot((ox - r * ti) - sx, (oy - r * tj) - sy)
    keep = inside & (dist > 0)
    ti, tj, sx, sy, sz, low, dist = (a[keep] for a in (ti, tj, sx, sy, sz, low, dist))
    si, sj = si_f[keep].astype(np.int64), sj_f[keep].astype(np.int64)
    di, dj = ti - si, tj - sj
    steps = np.maximum(np.abs(di), np.abs(dj))
    b_coef = (sz - low) / dist
    a_coef = low + b_coef * dist
    ray = np.repeat(np.arange(len(steps)), steps + 1)
    k = np.arange(len(ray)) - np.repeat(np.cumsum(steps + 1) - (steps + 1), steps + 1)
    n = steps[ray]
    frac = np.divide(k, n, out=np.zeros(len(ray)), where=n > 0)
    ii = np.rint(si[ray] + frac * di[ray]).astype(np.int64)
    jj = np.rint(sj[ray] + frac * dj[ray]).astype(np.int64)
    dcell = np.hypot((ox - r * ii) - sx[ray], (oy - r * jj) - sy[ray])
    max_h = np.full(n0 * n1, np.inf)
    np.minimum.at(max_h, ii * n1 + jj, a_coef[ray] - b_coef[ray] * dcell)
    max_h[np.isinf(max_h)] = np.nan
    max_h = max_h.reshape(n0, n1).astype(np.float32)
    old = (stamp_s - un["time"]) > mapper.config.scanning_duration
    with np.errstate(invalid="ignore"):
        above = un["elevation"] - 3.0 * np.sqrt(un["variance"]) > max_h
    remove = valid & old & np.isfinite(max_h) & above
    for name in SCAN_LAYERS:
        m.clear(name)
    un["elevation"][remove] = np.nan
    m.set_unwrapped("elevation", un["elevation"])
    return int(remove.sum()), max_h


def visibility_line(mapper: ElevationMapper, stamp: int, repeats: int) -> None:
    """Time the visibility clean-up of the frames' scan layers against the numpy reference
    (the layers are restored before every call) and cross-check the two."""
    m = mapper.raw_map
    saved = {name: m.get(name).copy() for name in m.layers}
    rays = int(np.isfinite(m.get("lowest_scan_point")).sum())
    stamp_s = (stamp - mapper.initial_stamp) * 1e-9

    def timed(fn: Callable[[], object], clock: Callable[[], float]) -> float:
        times = []
        for _ in range(repeats):
            for name, values in saved.items():
                m.get(name)[...] = values
            t0 = clock()
            fn()
            times.append(clock() - t0)
        return 1e3 * float(np.median(times))

    wall = timed(lambda: mapper.visibility_cleanup(stamp), time.perf_counter)
    cpu = timed(lambda: mapper.visibility_cleanup(stamp), time.thread_time)
    ref = timed(lambda: reference_visibility(mapper, stamp_s), time.thread_time)
    print(
        f"  {'visibility clean-up (' + str(rays) + ' rays)':34s} {wall:8.2f} {cpu:8.2f} "
        f"{'':10s} {ref:11.2f} {ref / cpu:7.1f}x"
    )
    for name, values in saved.items():
        m.get(name)[...] = values
    layers = {name: m.get(name) for name in m.layers}
    origin = m.position + 0.5 * m.length - 0.5 * m.resolution
    max_h = max_height_layer(
        layers,
        start_index=tuple(m.start_index),
        origin_x=float(origin[0]),
        origin_y=float(origin[1]),
        resolution=m.resolution,
    )
    n = mapper.visibility_cleanup(stamp)
    elevation = m.get_unwrapped("elevation")
    for name, values in saved.items():
        m.get(name)[...] = values
    n_ref, max_h_ref = reference_visibility(mapper, stamp_s)
    same = (
        n == n_ref
        and np.array_equal(m.get_unwrapped("elevation"), elevation, equal_nan=True)
        and np.array_equal(np.roll(max_h, -m.start_index, axis=(0, 1)), max_h_ref, equal_nan=True)
    )
    print(f"  cross-check: max height and {n} removed cells identical to the reference: {same}")


def main() -> None:
    """Time add_point_cloud by stage, the fusion and the visibility clean-up; print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    cfg = MappingConfig.from_dict(
        {
            "length_in_x": 2.5,
            "length_in_y": 2.5,
            "resolution": 0.01,
            "enable_visibility_cleanup": False,
            **sensor_preset("kinect_nguyen_et_al"),
        }
    )
    frame, sensor_to_base = camera_frame(rng)
    base = np.eye(4)
    cov = np.zeros((6, 6))
    mapper = ElevationMapper(cfg)
    mapper.add_point_cloud(frame, 0, sensor_to_base, base, cov)  # a prior: the fused path
    stamp = [1]

    def run_frames(clock: Callable[[], float]) -> tuple[dict[str, float], float, Any]:
        """Median stage and total times of add_point_cloud with ``clock``."""
        saved = mapper_module.time
        mapper_module.time = types.SimpleNamespace(perf_counter=clock)
        try:
            stages: dict[str, list[float]] = {}
            totals = []
            for _ in range(args.repeats):
                stamp[0] += 50_000_000
                t0 = clock()
                stats = mapper.add_point_cloud(frame, stamp[0], sensor_to_base, base, cov)
                totals.append(clock() - t0)
                for key, value in stats.timings.items():
                    stages.setdefault(key, []).append(value)
        finally:
            mapper_module.time = saved
        return (
            {k: 1e3 * float(np.median(v)) for k, v in stages.items()},
            1e3 * float(np.median(totals)),
            stats,
        )

    wall, wall_total, stats = run_frames(time.perf_counter)
    cpu, cpu_total, _ = run_frames(time.thread_time)
    print(
        f"frame: {WIDTH}x{HEIGHT} = {stats.points_in} points, {stats.points_used} used, "
        f"{stats.cells_updated} cells; map {cfg.length_in_x} x {cfg.length_in_y} m at "
        f"{cfg.resolution} m ({int(mapper.raw_map.size[0])} x {int(mapper.raw_map.size[1])} cells)"
        f"; {args.repeats} repeats, machine load {os.getloadavg()[0]:.2f}"
    )
    print(
        f"{'operation':36s} {'wall ms':>8s} {'cpu ms':>8s} {'Mpoints/s':>10s} "
        f"{'ref cpu ms':>11s} {'ratio':>7s}"
    )
    n = stats.points_in
    for key in ("points", "update", "clean", "motion"):
        if key in wall:
            print(f"  {key:34s} {wall[key]:8.2f} {cpu[key]:8.2f} {n / cpu[key] / 1e3:10.1f}")

    ref_mapper = ElevationMapper(cfg)
    ref_mapper.add_point_cloud(frame, 0, sensor_to_base, base, cov)
    ref_stamp = [1]

    def ref_call() -> None:
        ref_stamp[0] += 50_000_000
        reference_add(ref_mapper, frame, sensor_to_base, base, ref_stamp[0] * 1e-9)

    ref_ms = 1e3 * median_time(ref_call, max(3, args.repeats // 3), clock=time.thread_time)
    print(
        f"  {'add_point_cloud (all stages)':34s} {wall_total:8.2f} {cpu_total:8.2f} "
        f"{n / cpu_total / 1e3:10.1f} {ref_ms:11.2f} {ref_ms / cpu_total:7.2f}x"
    )
    # the measurement update as a whole: everything from the points to the cleaned map (the
    # motion update before it is not part of it; the reference does not do it either)
    meas_wall = wall["points"] + wall["update"] + wall["clean"]
    meas_cpu = cpu["points"] + cpu["update"] + cpu["clean"]
    print(
        f"  {'measurement update (points..clean)':34s} {meas_wall:8.2f} {meas_cpu:8.2f} "
        f"{n / meas_cpu / 1e3:10.1f} {ref_ms:11.2f} {ref_ms / meas_cpu:7.2f}x   (target <= 8 ms)"
    )
    # cross-check: same rule, same numbers (one more frame into both)
    stamp[0] += 50_000_000
    mapper.add_point_cloud(frame, stamp[0], sensor_to_base, base, cov)
    reference_add(ref_mapper, frame, sensor_to_base, base, (ref_stamp[0] + 50_000_000) * 1e-9)
    a = mapper.raw_map.get("elevation")
    b = ref_mapper.raw_map.get("elevation")
    print(f"  cross-check: max |elevation − reference| = {np.nanmax(np.abs(a - b)):.2e} m")

    # fusion of the full map: every cell valid at the minimum horizontal variance
    full = ElevationMapper(cfg)
    m = full.raw_map
    m.get("elevation")[:] = rng.normal(0, 0.01, tuple(m.size))
    m.get("variance")[:] = 1e-5
    for name in ("horizontal_variance_x", "horizontal_variance_y"):
        m.get(name)[:] = cfg.min_horizontal_variance_value
    m.get("horizontal_variance_xy")[:] = 0.0
    repeats = max(3, args.repeats // 2)
    fuse_wall = 1e3 * median_time(full.fuse, repeats)
    fuse_cpu = 1e3 * median_time(full.fuse, repeats, clock=time.thread_time)
    t0 = time.thread_time()
    ref = reference_fuse(m)
    ref_fuse_ms = 1e3 * (time.thread_time() - t0)
    cells = int(np.prod(m.size))
    print(
        f"  {'fuse full map (' + str(cells) + ' cells)':34s} {fuse_wall:8.2f} {fuse_cpu:8.2f} "
        f"{cells / fuse_cpu / 1e3:10.2f} {ref_fuse_ms:11.1f} {ref_fuse_ms / fuse_cpu:7.1f}x"
        "   (target <= 30 ms; Mcells/s)"
    )
    diff = np.nanmax(np.abs(full.fuse().get_unwrapped("elevation") - ref))
    print(f"  cross-check: max |fused − per-cell reference| = {diff:.2e} m")
    # as after motion updates: every cell its own (rotated) ellipse
    for name in ("horizontal_variance_x", "horizontal_variance_y"):
        m.get(name)[:] *= 1.0 + 0.2 * rng.random(tuple(m.size))
    m.get("horizontal_variance_xy")[:] = 1e-7 * rng.random(tuple(m.size))
    own_cpu = 1e3 * median_time(full.fuse, max(3, repeats // 2), clock=time.thread_time)
    print(f"  {'fuse full map, per-cell ellipses':34s} {'':8s} {own_cpu:8.2f}")
    visibility_line(mapper, stamp[0], repeats)
    frame_wall = 1e3 * median_time(mapper.fuse, repeats)
    frame_cpu = 1e3 * median_time(mapper.fuse, repeats, clock=time.thread_time)
    print(f"  {'fuse map after the frames':34s} {frame_wall:8.2f} {frame_cpu:8.2f}")


if __name__ == "__main__":
    main()
