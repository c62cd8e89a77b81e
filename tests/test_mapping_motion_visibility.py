"""Motion update (covariance change → cell variances) and the visibility clean-up."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gridmap.mapping import ElevationMapper, MappingConfig
from gridmap.mapping.motion_update import RobotMotionMapUpdater, reduced_covariance
from gridmap.mapping.visibility import SCAN_LAYERS, max_height_layer


def _pose(x=0.0, y=0.0, z=0.0, yaw=0.0):
    t = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:3, 3] = (x, y, z)
    return t


CELLS_X = np.array([[2.0, 0.0, -1.0]])
CELLS_Y = np.array([[0.0, 3.0, 1.0]])
CELLS_H = np.array([[0.0, 0.5, np.nan]])


def test_first_update_only_initialises_and_same_stamp_is_ignored():
    up = RobotMotionMapUpdater()
    assert (
        up.update(_pose(), np.eye(6) * 1e-3, 1, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H)
        is None
    )
    assert (
        up.update(_pose(), np.eye(6) * 2e-3, 1, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H)
        is None
    )


def test_translation_covariance_growth_is_added():
    up = RobotMotionMapUpdater()
    up.update(_pose(), np.zeros((6, 6)), 1, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H)
    cov = np.diag([1e-4, 4e-4, 9e-4, 0.0, 0.0, 0.0])
    var, hvx, hvy, hvxy = up.update(
        _pose(), cov, 2, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H
    )
    assert np.allclose(var[0, :2], 9e-4)
    assert np.isnan(var[0, 2])  # empty cell: no increment
    assert np.allclose(hvx[0, :2], 1e-4)
    assert np.allclose(hvy[0, :2], 4e-4)
    assert np.allclose(hvxy[0, :2], 0.0)


def test_yaw_growth_grows_with_distance_monte_carlo():
    """A yaw error δ moves a cell at r from the robot by δ·(−r_y, r_x): its covariance."""
    up = RobotMotionMapUpdater()
    up.update(_pose(), np.zeros((6, 6)), 1, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H)
    s2 = 0.02**2
    cov = np.zeros((6, 6))
    cov[5, 5] = s2
    _, hvx, hvy, hvxy = up.update(
        _pose(), cov, 2, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H
    )
    rng = np.random.default_rng(0)
    delta = rng.normal(0, 0.02, 100_000)
    for k in range(2):
        x, y = CELLS_X[0, k], CELLS_Y[0, k]
        mx = x * np.cos(delta) - y * np.sin(delta)
        my = x * np.sin(delta) + y * np.cos(delta)
        c = np.cov(np.stack([mx, my]))
        assert hvx[0, k] == pytest.approx(c[0, 0], rel=0.03, abs=2e-6)
        assert hvy[0, k] == pytest.approx(c[1, 1], rel=0.03, abs=2e-6)
        assert hvxy[0, k] == pytest.approx(c[0, 1], rel=0.03, abs=2e-6)
    # cell 0 at 2 m along x: σ_y² = (2 m · 0.02)²; cell 1 at 3 m along y: σ_x² = (3 · 0.02)²
    assert hvy[0, 0] == pytest.approx(4 * s2)
    assert hvx[0, 1] == pytest.approx(9 * s2)


def test_propagated_previous_uncertainty_adds_nothing():
    """Σ_k = F Σ_{k−1} Fᵀ (no new noise, robot moved with yaw uncertainty): zero increments."""
    up = RobotMotionMapUpdater()
    prev = np.diag([1e-4, 2e-4, 3e-4, 0.0, 0.0, 4e-4])
    up.update(_pose(yaw=0.3), prev, 1, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H)
    pose = _pose(x=0.5 * math.cos(0.3), y=0.5 * math.sin(0.3), yaw=0.3)
    red_prev = reduced_covariance(_pose(yaw=0.3)[:3, :3], prev)
    f = np.eye(4)
    rot = pose[:3, :3]
    v = np.array([0.5, 0.0, 0.0])  # motion in the previous robot frame
    f[:3, 3] = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 0]]) @ rot @ v
    red_now = f @ red_prev @ f.T
    cov = np.zeros((6, 6))
    cov[:3, :3] = red_now[:3, :3]
    cov[:3, 5] = cov[5, :3] = red_now[:3, 3]
    cov[5, 5] = red_now[3, 3]
    var, hvx, hvy, _ = up.update(pose, cov, 2, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H)
    assert np.allclose(var[0, :2], 0.0, atol=1e-12)
    assert np.allclose(hvx[0, :2], 0.0, atol=1e-12)
    assert np.allclose(hvy[0, :2], 0.0, atol=1e-12)


def test_shrinking_covariance_adds_no_negative_variance():
    up = RobotMotionMapUpdater()
    up.update(_pose(), np.eye(6) * 1e-2, 1, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H)
    var, hvx, _, _ = up.update(
        _pose(), np.eye(6) * 1e-4, 2, cell_x=CELLS_X, cell_y=CELLS_Y, elevation=CELLS_H
    )
    assert (var[0, :2] >= -1e-15).all() and (hvx[0, :2] >= -1e-15).all()


def test_compiled_increment_equals_the_vectorized_formula_on_a_moved_map():
    from gridmap.grid_map import GridMap

    m = GridMap(
        [
            "elevation",
            "variance",
            "horizontal_variance_x",
            "horizontal_variance_y",
            "horizontal_variance_xy",
        ]
    )
    m.set_geometry((3.0, 2.0), 0.1, (0.3, -0.2))
    m.move((0.75, 0.45))  # start index ≠ (0, 0)
    rng = np.random.default_rng(2)
    for name in m.layers:
        m.get(name)[...] = rng.uniform(1e-4, 1e-2, m.size)
    m.get("elevation")[rng.random(m.size) < 0.2] = np.nan
    m.get("variance")[rng.random(m.size) < 0.1] = np.inf
    up = RobotMotionMapUpdater()
    up.step(_pose(0.5, 0.1, 0.2, yaw=0.2), np.eye(6) * 1e-4, 1)
    cov = np.diag([2e-4, 3e-4, 4e-4, 1e-4, 2e-4, 5e-4])
    inc = up.step(_pose(0.8, 0.3, 0.25, yaw=0.35), cov, 2)
    x, y = m.cell_positions()
    valid = np.isfinite(m.get("elevation")) & np.isfinite(m.get("variance"))
    expected = {name: m.get(name).copy() for name in m.layers}
    deltas = inc.for_cells(x[valid], y[valid], m.get("elevation")[valid])
    for name, delta in zip(m.layers[1:], deltas, strict=True):
        expected[name][valid] += delta.astype(np.float32)
    inc.apply({name: m.get(name) for name in m.layers}, *m.cell_axes())
    assert inc.yaw_variance > 0
    for name in m.layers:
        assert np.array_equal(m.get(name), expected[name], equal_nan=True), name


# --------------------------------------------------------------------------------------------
# visibility clean-up

DOWN = np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 0], [0, 0, 0, 1]])


def _sensor_at(x, y, z):
    t = DOWN.copy()
    t[:3, 3] = (x, y, z)
    return t


def _points_below(sensor, world):
    """Sensor-frame coordinates of world points for a DOWN sensor at ``sensor``."""
    w = np.asarray(world, dtype=np.float64) - np.asarray(sensor)
    return np.stack([w[:, 0], -w[:, 1], -w[:, 2]], axis=1).astype(np.float32)


def _mapper(track_x=0.0, track_y=0.0):
    cfg = MappingConfig(
        track_point_x=track_x,
        track_point_y=track_y,
        length_in_x=3.0,
        length_in_y=3.0,
        resolution=0.1,
        min_variance=1e-6,
        max_variance=1e-2,
        sensor_processor={"type": "structured_light", "normal_factor_a": 0.01},
        enable_visibility_cleanup=False,
    )
    return ElevationMapper(cfg)


@pytest.mark.parametrize(
    ("ghost_height", "later", "removed", "track"),
    [
        (0.8, 2.0, True, (0.0, 0.0)),
        (0.3, 2.0, False, (0.0, 0.0)),
        (0.8, 0.5, False, (0.0, 0.0)),
        (0.8, 2.0, True, (0.35, -0.42)),  # a moved map: wrapped circular buffer
        (0.3, 2.0, False, (0.35, -0.42)),
    ],
)
def test_ray_passing_beneath_removes_the_ghost(ghost_height, later, removed, track):
    mapper = _mapper(*track)
    ghost = (0.55, 0.05, ghost_height)
    s1 = (0.55, 0.05, 2.0)
    mapper.add_point_cloud(_points_below(s1, [ghost]), 0, _sensor_at(*s1), np.eye(4))
    m = mapper.raw_map
    idx = m.get_index(ghost[:2])
    assert m.at("elevation", idx) == pytest.approx(ghost_height)
    # later a sensor at (0.05, 0.05, 1.0) sees the floor at x = 1.05 through the ghost's cell:
    # the ray's height at x = 0.55 is 0.03 + (1 − 0.03)·0.5 = 0.515
    s2 = (0.05, 0.05, 1.0)
    stamp = int(later * 1e9)
    mapper.add_point_cloud(
        _points_below(s2, [(1.05, 0.05, 0.0)]), stamp, _sensor_at(*s2), np.eye(4)
    )
    n = mapper.visibility_cleanup(stamp)
    assert (n == 1) is removed
    assert bool(np.isnan(m.at("elevation", idx))) is removed
    assert np.isfinite(m.at("elevation", m.get_index((1.05, 0.05))))
    assert np.isnan(m.get("lowest_scan_point")).all()  # scan layers are reset
    assert m.is_default_start_index() == (track == (0.0, 0.0))


def test_visibility_cleanup_runs_at_its_rate_inside_add():
    mapper = _mapper()
    mapper.config.enable_visibility_cleanup = True
    mapper.config.visibility_cleanup_rate = 1.0
    s1 = (0.55, 0.05, 2.0)
    mapper.add_point_cloud(_points_below(s1, [(0.55, 0.05, 0.8)]), 0, _sensor_at(*s1), np.eye(4))
    s2 = (0.05, 0.05, 1.0)
    floor = _points_below(s2, [(1.05, 0.05, 0.0)])
    stats = mapper.add_point_cloud(floor, int(0.5e9), _sensor_at(*s2), np.eye(4))
    assert stats.cells_removed_visibility == 0  # not yet due
    stats = mapper.add_point_cloud(floor, int(2e9), _sensor_at(*s2), np.eye(4))
    assert stats.cells_removed_visibility == 1
    assert "visibility" in stats.timings


def _reference_max_height(un, origin, r):
    """The vectorized numpy ray casting the compiled kernel replaced (unwrapped layers)."""
    lowest, sensor_x, sensor_y, sensor_z = (un[name] for name in SCAN_LAYERS)
    valid = np.isfinite(un["elevation"]) & np.isfinite(un["variance"])
    origin_x, origin_y = (float(v) for v in origin)
    n0, n1 = lowest.shape
    cell_x = np.broadcast_to((origin_x - r * np.arange(n0))[:, None], (n0, n1))
    cell_y = np.broadcast_to((origin_y - r * np.arange(n1))[None, :], (n0, n1))
    max_h = np.full(n0 * n1, np.inf)
    ti, tj = np.nonzero(valid & np.isfinite(lowest) & np.isfinite(sensor_x) & np.isfinite(sensor_y))
    sx, sy, sz, low = (a[ti, tj].astype(np.float64) for a in (sensor_x, sensor_y, sensor_z, lowest))
    si_f = (origin_x + 0.5 * r - sx) / r
    sj_f = (origin_y + 0.5 * r - sy) / r
    inside = (si_f >= 0) & (si_f < n0) & (sj_f >= 0) & (sj_f < n1)
    dist = np.hypot(cell_x[ti, tj] - sx, cell_y[ti, tj] - sy)
    keep = inside & (dist > 0)
    ti, tj, sx, sy, sz, low, dist = (a[keep] for a in (ti, tj, sx, sy, sz, low, dist))
    si = si_f[keep].astype(np.int64)
    sj = sj_f[keep].astype(np.int64)
    di, dj = ti - si, tj - sj
    steps = np.maximum(np.abs(di), np.abs(dj))
    b_coef = (sz - low) / dist
    a_coef = low + b_coef * dist
    counts = steps + 1
    ray = np.repeat(np.arange(len(counts)), counts)
    k = np.arange(len(ray)) - np.repeat(np.cumsum(counts) - counts, counts)
    n = steps[ray]
    frac = np.divide(k, n, out=np.zeros(len(ray)), where=n > 0)
    ii = np.rint(si[ray] + frac * di[ray]).astype(np.int64)
    jj = np.rint(sj[ray] + frac * dj[ray]).astype(np.int64)
    dcell = np.hypot((origin_x - r * ii) - sx[ray], (origin_y - r * jj) - sy[ray])
    with np.errstate(invalid="ignore"):  # NaN sensor heights
        np.minimum.at(max_h, ii * n1 + jj, a_coef[ray] - b_coef[ray] * dcell)
    out = max_h.reshape(n0, n1)
    out[np.isinf(out)] = np.nan
    return out.astype(np.float32)


def _reference_removal(un, max_height, time_now, scanning_duration):
    """The numpy removal mask the compiled kernel replaced (float32 arithmetic)."""
    elevation, variance, time = un["elevation"], un["variance"], un["time"]
    valid = np.isfinite(elevation) & np.isfinite(variance)
    old = (time_now - time) > scanning_duration
    with np.errstate(invalid="ignore"):
        above = elevation - 3.0 * np.sqrt(variance) > max_height
    return valid & old & np.isfinite(max_height) & above


def _max_height(layers, start_index, origin_x, origin_y, r):
    return max_height_layer(
        layers, start_index=start_index, origin_x=origin_x, origin_y=origin_y, resolution=r
    )


def test_max_height_layer_equals_a_per_ray_loop():
    rng = np.random.default_rng(4)
    n0, n1, r = 12, 9, 0.1
    origin_x, origin_y = 0.55, 0.4  # centre of unwrapped cell (0, 0)
    cx = np.broadcast_to((origin_x - r * np.arange(n0))[:, None], (n0, n1))
    cy = np.broadcast_to((origin_y - r * np.arange(n1))[None, :], (n0, n1))
    lowest = np.where(rng.random((n0, n1)) < 0.5, rng.uniform(0, 0.3, (n0, n1)), np.nan)
    sensor = [np.full((n0, n1), v) for v in (rng.uniform(-0.5, 0.5), rng.uniform(-0.4, 0.4), 1.2)]
    layers = {
        "elevation": np.zeros((n0, n1), dtype=np.float32),
        "variance": np.zeros((n0, n1), dtype=np.float32),
        "lowest_scan_point": lowest.astype(np.float32),
        "sensor_x_at_lowest_scan": sensor[0].astype(np.float32),
        "sensor_y_at_lowest_scan": sensor[1].astype(np.float32),
        "sensor_z_at_lowest_scan": sensor[2].astype(np.float32),
    }
    got = _max_height(layers, (0, 0), origin_x, origin_y, r)
    ref = np.full((n0, n1), np.inf)
    sx, sy, sz = (float(s[0, 0]) for s in sensor)
    sx, sy, sz = float(np.float32(sx)), float(np.float32(sy)), float(np.float32(sz))
    si = int((origin_x + r / 2 - sx) / r)
    sj = int((origin_y + r / 2 - sy) / r)
    for ti in range(n0):
        for tj in range(n1):
            if np.isnan(lowest[ti, tj]):
                continue
            low = float(np.float32(lowest[ti, tj]))
            dist = math.hypot(cx[ti, tj] - sx, cy[ti, tj] - sy)
            n = max(abs(ti - si), abs(tj - sj))
            for k in range(n + 1):
                i = round(si + (k / n if n else 0) * (ti - si))
                j = round(sj + (k / n if n else 0) * (tj - sj))
                dc = math.hypot(origin_x - r * i - sx, origin_y - r * j - sy)
                ref[i, j] = min(ref[i, j], low + (sz - low) / dist * (dist - dc))
    ref[np.isinf(ref)] = np.nan
    assert np.allclose(got, ref, atol=1e-5, equal_nan=True)


TIME_NOW, SCANNING_DURATION = 2.4, 0.7  # float32 and float64 time arithmetic disagree


def _random_scan_map(seed, resolution):
    """A moved raw map with random layers and the special cases of the ray casting."""
    from gridmap.grid_map import GridMap

    rng = np.random.default_rng(seed)
    m = GridMap(["elevation", "variance", "time", *SCAN_LAYERS])
    m.set_geometry((3.0, 2.5), resolution, (0.0, 0.0))
    m.move((0.375 + 0.5 * resolution, -0.625))  # start index ≠ (0, 0)
    shape = tuple(m.size)
    sensors = np.array(
        [
            [*m.get_position(m.get_index((0.4, 0.3))), 1.5],  # on a cell centre
            [rng.uniform(-1.0, 1.5), rng.uniform(-1.8, 0.5), rng.uniform(0.5, 2.0)],
            [rng.uniform(-1.0, 1.5), rng.uniform(-1.8, 0.5), rng.uniform(0.5, 2.0)],
            [3.0, 0.0, 1.0],  # outside the map: its rays are not cast
        ]
    )
    pick = rng.integers(0, len(sensors), shape)  # interleaved sensors
    under = [tuple(m.get_index(sensor[:2])) for sensor in sensors[:3]]
    for k, idx in enumerate(under):  # rays of length 0: the sensor in the ray's own cell
        pick[idx] = k  # (distance 0 too on the exact cell centre: not cast)
    for axis, name in enumerate(SCAN_LAYERS[1:]):
        m.get(name)[...] = sensors[pick, axis]
    own = rng.random(shape) < 0.05  # cells with a sensor of their own
    m.get("sensor_x_at_lowest_scan")[own] = rng.uniform(-1.2, 1.9, own.sum())
    m.get("sensor_y_at_lowest_scan")[own] = rng.uniform(-1.9, 0.6, own.sum())
    m.get("sensor_z_at_lowest_scan")[own & (rng.random(shape) < 0.2)] = np.nan  # NaN heights win
    m.get("lowest_scan_point")[...] = np.where(
        rng.random(shape) < 0.7, rng.uniform(-0.2, 0.6, shape), np.nan
    )
    m.get("elevation")[...] = np.where(rng.random(shape) < 0.85, rng.uniform(0, 1.2, shape), np.nan)
    m.get("variance")[...] = np.where(rng.random(shape) < 0.95, rng.uniform(0, 0.01, shape), np.inf)
    for k, idx in enumerate(under):
        for name, value in zip(m.layers, (0.0, 0.0, 0.0, 0.0, *sensors[k]), strict=True):
            m.get(name)[idx] = value
    # times around time_now − scanning_duration, where float32 and float64 arithmetic disagree
    edge = np.float32(np.float32(TIME_NOW) - np.float32(SCANNING_DURATION))
    near = edge + np.arange(-4, 5).astype(np.float32) * np.spacing(edge)
    m.get("time")[...] = np.where(
        rng.random(shape) < 0.3, rng.choice(near, shape), rng.uniform(0.0, 3.0, shape)
    )
    return m


@pytest.mark.parametrize("resolution", [0.125, 0.1])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_visibility_equals_the_numpy_reference_bit_for_bit(seed, resolution):
    from gridmap.mapping.visibility import remove_seen_through

    m = _random_scan_map(seed, resolution)
    assert not m.is_default_start_index()
    r = m.resolution
    origin = m.position + 0.5 * m.length - 0.5 * r
    un = {name: m.get_unwrapped(name) for name in m.layers}
    ref = _reference_max_height(un, origin, r)
    layers = {name: m.get(name) for name in m.layers}
    got = _max_height(layers, tuple(m.start_index), *origin, r)
    got_un = np.roll(got, (-m.start_index[0], -m.start_index[1]), axis=(0, 1))
    finite = np.isfinite(ref)
    assert np.array_equal(np.isnan(got_un), np.isnan(ref))
    assert np.array_equal(got_un[finite].view(np.uint32), ref[finite].view(np.uint32))
    assert 0.2 < finite.mean() < 1.0  # rays passed most cells, not all

    remove = _reference_removal(un, ref, TIME_NOW, SCANNING_DURATION)
    in_float64 = _reference_removal(
        {**un, "time": un["time"].astype(np.float64)}, ref, TIME_NOW, SCANNING_DURATION
    )
    assert (remove != in_float64).any()  # the data tells float32 time arithmetic from float64
    n = remove_seen_through(layers, got, time_now=TIME_NOW, scanning_duration=SCANNING_DURATION)
    assert n == remove.sum() > 0
    expected = np.where(remove, np.float32(np.nan), un["elevation"])
    assert np.array_equal(m.get_unwrapped("elevation"), expected, equal_nan=True)
    assert (np.isfinite(expected) & np.isfinite(ref)).any()  # kept cells under rays too


def test_mapper_visibility_cleanup_on_a_moved_map_equals_the_reference():
    mapper = _mapper(0.35, -0.42)
    s1 = (0.55, 0.05, 2.0)
    mapper.add_point_cloud(_points_below(s1, [(0.55, 0.05, 0.8)]), 0, _sensor_at(*s1), np.eye(4))
    m = mapper.raw_map
    assert not m.is_default_start_index()
    rng = np.random.default_rng(7)
    shape = tuple(m.size)
    m.get("elevation")[...] = np.where(rng.random(shape) < 0.9, rng.uniform(0, 1.0, shape), np.nan)
    m.get("variance")[...] = rng.uniform(1e-6, 1e-2, shape)
    m.get("time")[...] = rng.uniform(0.0, 2.0, shape)
    m.get("lowest_scan_point")[...] = rng.uniform(0.0, 0.4, shape)
    m.get("sensor_x_at_lowest_scan")[...] = np.where(rng.random(shape) < 0.5, 0.1, -0.6)
    m.get("sensor_y_at_lowest_scan")[...] = np.where(rng.random(shape) < 0.5, -0.3, 0.2)
    m.get("sensor_z_at_lowest_scan")[...] = 1.2
    un = {name: m.get_unwrapped(name) for name in m.layers}
    r = m.resolution
    origin = m.position + 0.5 * m.length - 0.5 * r
    ref = _reference_max_height(un, origin, r)
    remove = _reference_removal(un, ref, time_now=2.5, scanning_duration=1.0)
    n = mapper.visibility_cleanup(int(2.5e9))
    assert n == remove.sum() > 0
    expected = np.where(remove, np.float32(np.nan), un["elevation"])
    assert np.array_equal(m.get_unwrapped("elevation"), expected, equal_nan=True)
    assert mapper.summary["cells_removed_visibility"] == n
