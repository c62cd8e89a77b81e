"""Measurement update: hand-computed cases, the per-cell rule, order independence, and how it
differs from elevation_mapping's sequential per-point order."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gridmap.mapping.mapper import RAW_LAYERS
from gridmap.mapping.measurement_update import (
    UpdateParams,
    UpdateScratch,
    clean,
    measurement_update,
)

SIGMA2 = 1e-4  # σ = 1 cm


def _layers(n: int) -> dict[str, np.ndarray]:
    return {name: np.full(n, np.nan, dtype=np.float32) for name in RAW_LAYERS}


def _update(layers, cells, z, var, *, t=0.0, params=None, colors=None, sensor=(0.0, 0.0, 1.0)):
    return measurement_update(
        layers,
        np.asarray(cells, dtype=np.int64),
        np.asarray(z, dtype=np.float32),
        np.asarray(var, dtype=np.float32),
        colors,
        sensor_position=np.asarray(sensor, dtype=np.float64),
        time_now=t,
        params=params or UpdateParams(),
    )


def test_empty_cell_takes_the_point():
    layers = _layers(4)
    counts = _update(layers, [2], [0.5], [SIGMA2], t=3.0)
    assert layers["elevation"][2] == pytest.approx(0.5)
    assert layers["variance"][2] == pytest.approx(SIGMA2)
    assert layers["time"][2] == 3.0
    assert layers["horizontal_variance_x"][2] == pytest.approx(2.5e-5)
    assert layers["horizontal_variance_xy"][2] == 0.0
    assert layers["lowest_scan_point"][2] == pytest.approx(0.5 + 3 * 0.01)
    assert layers["sensor_z_at_lowest_scan"][2] == 1.0
    assert np.isnan(layers["elevation"][[0, 1, 3]]).all()
    assert counts.cells_initialized == 1


def test_second_point_at_mahalanobis_two_fuses_to_the_mean_with_half_variance():
    layers = _layers(1)
    _update(layers, [0], [0.0], [SIGMA2])
    z2 = 2.0 * math.sqrt(SIGMA2)  # d = |z − h|/σ = 2 < 2.5
    counts = _update(layers, [0], [z2], [SIGMA2], t=5.0)
    assert counts.cells_fused == 1
    assert layers["elevation"][0] == pytest.approx(z2 / 2, rel=1e-6)
    assert layers["variance"][0] == pytest.approx(SIGMA2 / 2, rel=1e-6)


def test_same_two_points_in_one_cloud_give_the_same_result():
    layers = _layers(1)
    z2 = 2.0 * math.sqrt(SIGMA2)
    _update(layers, [0, 0], [z2, 0.0], [SIGMA2, SIGMA2])
    assert layers["elevation"][0] == pytest.approx(z2 / 2, rel=1e-6)
    assert layers["variance"][0] == pytest.approx(SIGMA2 / 2, rel=1e-6)


def test_kalman_with_unequal_variances():
    layers = _layers(1)
    _update(layers, [0], [1.0], [4e-4])
    _update(layers, [0], [1.01], [1e-4], t=0.5)
    # h = (σ0² z + σ² h0)/(σ0² + σ²) = (4e-4·1.01 + 1e-4·1.0)/5e-4 = 1.008, σ² = 0.8e-4
    assert layers["elevation"][0] == pytest.approx(1.008, abs=1e-6)
    assert layers["variance"][0] == pytest.approx(0.8e-4, rel=1e-6)


def test_outlier_rules_scanning_duration_alpha_and_noise():
    p = UpdateParams(scanning_duration=1.0, increase_height_alpha=0.25, multi_height_noise=1e-6)
    # recent lower point: ignored
    layers = _layers(1)
    _update(layers, [0], [1.0], [SIGMA2], t=0.0, params=p)
    counts = _update(layers, [0], [0.9], [SIGMA2], t=0.5, params=p)
    assert counts.cells_ignored == 1
    assert layers["elevation"][0] == pytest.approx(1.0)
    assert layers["variance"][0] == pytest.approx(SIGMA2)
    # recent higher point: h = α h + (1 − α) z, σ² = α σ² + (1 − α) σ_p²
    counts = _update(layers, [0], [1.2], [4e-4], t=0.8, params=p)
    assert counts.cells_raised == 1
    assert layers["elevation"][0] == pytest.approx(0.25 * 1.0 + 0.75 * 1.2)
    assert layers["variance"][0] == pytest.approx(0.25 * SIGMA2 + 0.75 * 4e-4)
    assert layers["time"][0] == 0.0  # as in the original, raising keeps the time
    # old cell: outside the gate → variance grows by multi_height_noise per point
    layers = _layers(1)
    _update(layers, [0], [1.0], [SIGMA2], t=0.0, params=p)
    counts = _update(layers, [0, 0, 0], [1.5, 1.5001, 1.4999], [SIGMA2] * 3, t=2.0, params=p)
    assert counts.cells_noise == 1
    assert layers["elevation"][0] == pytest.approx(1.0)
    assert layers["variance"][0] == pytest.approx(SIGMA2 + 3e-6)


def test_only_the_highest_surface_of_a_cloud_is_used():
    layers = _layers(1)
    # a wall edge: ground points near 0 and top points near 0.30 in the same cell
    z = [0.0, 0.002, -0.001, 0.3, 0.301]
    counts = _update(layers, [0] * 5, z, [SIGMA2] * 5)
    assert layers["elevation"][0] == pytest.approx(0.3005, abs=1e-6)
    assert layers["variance"][0] == pytest.approx(SIGMA2 / 2, rel=1e-6)
    assert counts.points_used == 2


def test_a_wall_column_takes_its_top_band():
    layers = _layers(1)
    z = np.arange(0.0, 0.3001, 0.005)  # dense points up a vertical face, 0 … 0.30 m
    counts = _update(layers, [0] * len(z), z, [SIGMA2] * len(z))
    # kept: z ≥ 0.30 − 2.5·√(2·1e-4) = 0.2646 → 0.265 … 0.300, eight points
    assert counts.points_used == 8
    assert layers["elevation"][0] == pytest.approx(0.2825, abs=1e-6)
    assert layers["variance"][0] == pytest.approx(SIGMA2 / 8, rel=1e-5)


def test_colour_of_the_highest_point_and_lowest_scan_point():
    layers = _layers(1)
    colors = np.array([1.0, 2.0, 3.0], dtype=np.float32)
    _update(layers, [0, 0, 0], [0.01, 0.0, 0.005], [SIGMA2, 4e-4, SIGMA2], colors=colors)
    assert layers["color"][0] == 1.0  # the highest point's colour
    # lowest z + 3σ of the used points: 0.0 + 3·0.02 = 0.06 vs 0.005 + 0.03 = 0.035
    assert layers["lowest_scan_point"][0] == pytest.approx(0.035, abs=1e-6)


def test_clean_clamps_and_invalidates():
    layers = _layers(4)
    layers["variance"][:] = [1e-7, 5e-5, 2e-3, np.nan]
    layers["horizontal_variance_x"][:] = [0.0, 0.1, 0.7, np.nan]
    layers["horizontal_variance_y"][:] = [0.0, 0.1, 0.7, np.nan]
    n_over = clean(layers, 9e-6, 9e-4, 2.5e-5, 0.5)
    assert n_over == 1
    assert layers["variance"][0] == pytest.approx(9e-6)
    assert layers["variance"][1] == pytest.approx(5e-5)
    assert math.isinf(layers["variance"][2])
    assert np.isnan(layers["variance"][3])
    assert layers["horizontal_variance_x"][0] == pytest.approx(2.5e-5)
    assert math.isinf(layers["horizontal_variance_y"][2])


# --------------------------------------------------------------------------------------------
# order independence and the comparison with elevation_mapping's sequential per-point order


def sequential_reference(layers, cells, z, var, *, t, p: UpdateParams, set_time_on_init=False):
    """elevation_mapping's ElevationMap::add, one point after the other (deliberately plain)."""
    e, v, tm = layers["elevation"], layers["variance"], layers["time"]
    for c, zk, vk in zip(cells, z, var, strict=True):
        if not (np.isfinite(e[c]) and np.isfinite(v[c])):
            e[c], v[c] = zk, vk
            if set_time_on_init:
                tm[c] = t
            continue
        d = abs(zk - e[c]) / math.sqrt(v[c]) if v[c] > 0 else math.inf
        if d > p.mahalanobis_distance_threshold:
            recent = t - tm[c] <= p.scanning_duration  # False for NaN
            if recent and e[c] > zk:
                pass
            elif recent:
                a = p.increase_height_alpha
                e[c] = a * e[c] + (1 - a) * zk
                v[c] = a * v[c] + (1 - a) * vk
            else:
                v[c] += p.multi_height_noise
            continue
        e[c] = (v[c] * zk + vk * e[c]) / (v[c] + vk)
        v[c] = vk * v[c] / (vk + v[c])
        tm[c] = t


def _synthetic_frames(rng, n_cells=400, points_per_cell=8, sigma=0.003, frames=4):
    truth = np.linspace(0.0, 0.2, n_cells)
    truth[n_cells // 2 : n_cells // 2 + 20] += 0.15  # a box: some cells see both levels
    clouds = []
    for k in range(frames):
        cells = np.repeat(np.arange(n_cells), points_per_cell)
        z = truth[cells] + rng.normal(0, sigma, cells.size)
        edge = (cells >= n_cells // 2 - 2) & (cells < n_cells // 2 + 2)
        z[edge & (rng.random(cells.size) < 0.5)] += 0.15  # mixed cells at the box edge
        var = np.full(cells.size, sigma**2)
        clouds.append((cells, z.astype(np.float32), var.astype(np.float32), 0.4 * k))
    return truth, clouds


def _run(clouds, n_cells, p, *, order_seed=None, sequential=False):
    layers = _layers(n_cells)
    for cloud_cells, cloud_z, cloud_var, t in clouds:
        cells, z, var = cloud_cells, cloud_z, cloud_var
        if order_seed is not None:
            perm = np.random.default_rng(order_seed + int(10 * t)).permutation(len(cells))
            cells, z, var = cells[perm], z[perm], var[perm]
        if sequential:
            sequential_reference(
                layers, cells, z.astype(np.float64), var.astype(np.float64), t=t, p=p
            )
        else:
            _update(layers, cells, z, var, t=t, params=p)
        clean(layers, 9e-6, 9e-4, 2.5e-5, 0.5)
    return layers


def test_vectorized_update_does_not_depend_on_point_order():
    """Shuffling the points changes nothing but the floating-point summation order."""
    rng = np.random.default_rng(7)
    truth, clouds = _synthetic_frames(rng)
    p = UpdateParams()
    ref = _run(clouds, truth.size, p)
    for seed in (1, 2, 3):
        other = _run(clouds, truth.size, p, order_seed=seed)
        for name in ("elevation", "variance", "time", "lowest_scan_point", "color"):
            a, b = ref[name], other[name]
            assert np.array_equal(np.isnan(a), np.isnan(b)), name
            ok = ~np.isnan(a)
            np.testing.assert_array_max_ulp(a[ok], b[ok], maxulp=2)


def test_difference_to_the_sequential_order_is_quantified(capsys):
    """How far the order-independent rule is from elevation_mapping's per-point order.

    On 400 cells × 8 points × 4 clouds (σ = 3 mm, a 15 cm box whose edge cells see both
    levels) the sequential result itself depends on the point order; the vectorized one does
    not. Both are compared with the truth and with each other.
    """
    rng = np.random.default_rng(11)
    truth, clouds = _synthetic_frames(rng)
    p = UpdateParams()
    vec = _run(clouds, truth.size, p)["elevation"].astype(np.float64)
    seqs = [
        _run(clouds, truth.size, p, order_seed=s, sequential=True)["elevation"].astype(np.float64)
        for s in (1, 2, 3)
    ]
    plain = np.ones(truth.size, dtype=bool)
    plain[truth.size // 2 - 2 : truth.size // 2 + 22] = False  # away from the box edges
    rmse_vec = float(np.sqrt(np.nanmean((vec - truth)[plain] ** 2)))
    rmse_seq = [float(np.sqrt(np.nanmean((s - truth)[plain] ** 2))) for s in seqs]
    diff = np.abs(vec - seqs[0])
    order_spread = np.nanmax(np.abs(seqs[0] - seqs[1]))
    with capsys.disabled():
        print(
            f"\n[mapping] vectorized vs sequential: RMSE vs truth {rmse_vec * 1e3:.2f} mm vs "
            f"{np.mean(rmse_seq) * 1e3:.2f} mm (3 orders); "
            f"|Δ| median {np.nanmedian(diff) * 1e3:.2f}"
            f" mm, 95th pct {np.nanpercentile(diff, 95) * 1e3:.2f} mm; sequential order spread "
            f"max {order_spread * 1e3:.2f} mm"
        )
    assert order_spread > 1e-4  # the sequential rule depends on the order of the points
    assert np.isfinite(vec).all()
    # the per-cloud consolidation is at least as accurate as the sequential order
    assert rmse_vec <= min(rmse_seq) * 1.05
    # and close to it: the typical difference is below the sensor σ
    assert np.nanmedian(diff) < 0.003


def test_nan_cannot_spread():
    layers = _layers(3)
    _update(layers, [0, 1], [0.1, 0.2], [SIGMA2, SIGMA2])
    before = {k: v.copy() for k, v in layers.items()}
    # the mapper drops non-finite variances before the update; a zero variance is exact
    _update(layers, [2], [0.3], [0.0])
    assert layers["elevation"][2] == pytest.approx(0.3)
    assert np.array_equal(layers["elevation"][:2], before["elevation"][:2])


def test_points_marked_outside_are_ignored():
    rng = np.random.default_rng(3)
    cells = rng.integers(0, 50, 400)
    z = rng.normal(0, 0.01, 400).astype(np.float32)
    var = np.full(400, 1e-4, dtype=np.float32)
    colors = rng.integers(0, 2**24, 400).astype(np.uint32).view(np.float32)
    a, b = _layers(50), _layers(50)
    _update(a, cells, z, var, colors=colors)
    outside = rng.random(400) < 0.3
    marked = np.where(outside, 50, cells)  # index == number of cells: outside the map
    z_out = np.where(outside, np.float32(5.0), z)  # far above: would win every cell
    _update(b, marked[~outside], z[~outside], var[~outside], colors=colors[~outside])
    c = _layers(50)
    _update(c, marked, z_out, var, colors=colors)
    for name in RAW_LAYERS:
        assert np.array_equal(b[name], c[name], equal_nan=True), name
    assert not np.array_equal(a["elevation"], c["elevation"], equal_nan=True)


# --------------------------------------------------------------------------------------------
# the compiled update against a deliberately simple per-cell implementation of the same rule


def _reference_update(layers, cells, z, var, *, colors, t, p, sensor):
    """The module docstring's rule, cell by cell in plain Python (float64 throughout)."""
    thr = p.mahalanobis_distance_threshold
    n = layers["elevation"].size
    out = {k: v.astype(np.float64) for k, v in layers.items()}
    prior = {k: v.copy() for k, v in out.items()}
    groups: dict[int, list[int]] = {}
    for k, c in enumerate(cells):
        if 0 <= c < n:
            groups.setdefault(int(c), []).append(k)
    for c, members in groups.items():
        zmax = max(float(z[k]) for k in members)
        used = [
            k
            for k in members
            if zmax - z[k] <= thr * math.sqrt(2 * max(float(var[k]), p.min_variance)) + 1e-7
        ]
        info = sum(1.0 / float(var[k]) for k in used)
        mz = sum(float(z[k]) / float(var[k]) for k in used) / info
        mv = 1.0 / info
        h0, v0, t0 = prior["elevation"][c], prior["variance"][c], prior["time"][c]
        took = False
        if not (math.isfinite(h0) and math.isfinite(v0)):
            out["elevation"][c], out["variance"][c], took = mz, mv, True
        elif abs(mz - h0) / math.sqrt(v0) <= thr:
            out["elevation"][c] = (v0 * mz + mv * h0) / (v0 + mv)
            out["variance"][c] = v0 * mv / (v0 + mv)
            took = True
        elif t - t0 <= p.scanning_duration:
            if h0 <= mz:
                a = p.increase_height_alpha
                out["elevation"][c] = a * h0 + (1 - a) * mz
                out["variance"][c] = a * v0 + (1 - a) * mv
        else:
            outside = sum(abs(float(z[k]) - h0) / math.sqrt(v0) > thr for k in members)
            out["variance"][c] = v0 + p.multi_height_noise * outside
        if took:
            out["time"][c] = t
            top = [k for k in members if z[k] == zmax]
            if colors is not None:
                out["color"][c] = max(colors[top].view(np.uint32)).view(np.float32)
            low = min(float(z[k]) + 3 * math.sqrt(float(var[k])) for k in used)
            if not low >= prior["lowest_scan_point"][c]:
                out["lowest_scan_point"][c] = low
                out["sensor_z_at_lowest_scan"][c] = sensor[2]
    return out


def test_compiled_update_matches_a_simple_per_cell_reference():
    rng = np.random.default_rng(5)
    n = 300
    p = UpdateParams(increase_height_alpha=0.3, scanning_duration=0.5, multi_height_noise=1e-5)
    layers = _layers(n)
    reference = {k: v.astype(np.float64) for k, v in layers.items()}
    scratch = UpdateScratch(n)
    seen = dict.fromkeys(("cells_fused", "cells_noise", "cells_raised", "cells_ignored"), 0)
    for frame in range(8):
        m = 2000
        cells = rng.integers(0, n + 1, m)  # n: outside the map
        z = (rng.normal(0, 0.01, m) + 0.2 * (rng.random(m) < 0.1) + 0.1 * frame).astype(np.float32)
        var = rng.choice([9e-6, 4e-5, 1e-4], m).astype(np.float32)
        colors = rng.integers(0, 2**24, m).astype(np.uint32).view(np.float32)
        t = 0.3 * frame
        sensor = (0.0, 0.0, 1.0 + frame)
        counts = measurement_update(
            layers,
            cells,
            z,
            var,
            colors,
            sensor_position=np.asarray(sensor),
            time_now=t,
            params=p,
            scratch=scratch,
        )
        ref_in = {k: v.astype(np.float32) for k, v in reference.items()}
        reference = _reference_update(ref_in, cells, z, var, colors=colors, t=t, p=p, sensor=sensor)
        assert counts.cells == len(np.unique(cells[cells < n]))
        for name in ("elevation", "variance", "time", "lowest_scan_point", "color"):
            a, b = layers[name], reference[name].astype(np.float32)
            assert np.array_equal(np.isnan(a), np.isnan(b)), (frame, name)
            if name == "color":
                assert np.array_equal(a.view(np.uint32), b.view(np.uint32)), frame
            else:
                ok = ~np.isnan(a)
                np.testing.assert_allclose(a[ok], b[ok], rtol=2e-6, atol=1e-9, err_msg=name)
        for rule in seen:
            seen[rule] += getattr(counts, rule)
    assert all(seen.values()), seen  # every rule was exercised


def test_a_reused_scratch_gives_the_result_of_a_fresh_one():
    rng = np.random.default_rng(6)
    n = 100
    a, b = _layers(n), _layers(n)
    scratch = UpdateScratch(n)
    for frame in range(4):
        m = 500 + 300 * frame
        cells = rng.integers(0, n, m)
        z = rng.normal(0.01 * frame, 0.01, m).astype(np.float32)
        var = rng.choice([0.0, 9e-6, 1e-4], m, p=[0.02, 0.49, 0.49]).astype(np.float32)
        for layers, s in ((a, scratch), (b, None)):
            measurement_update(
                layers,
                cells,
                z,
                var,
                None,
                sensor_position=np.zeros(3),
                time_now=float(frame),
                params=UpdateParams(),
                scratch=s,
            )
    for name in RAW_LAYERS:
        assert np.array_equal(a[name], b[name], equal_nan=True), name
