"""The array operations under the filters against brute force: neighbourhood sums for disk and
irregular footprints, the exact integer moments, the closed-form 3x3 eigen decomposition, and
sliding windows of every edge handling."""

from __future__ import annotations

import numpy as np
import pytest

from gridmap.filters import ops


def brute_correlate(data, footprint):
    n0, n1 = data.shape
    m0, m1 = footprint.shape[0] // 2, footprint.shape[1] // 2
    out = np.zeros(data.shape)
    for i in range(n0):
        for j in range(n1):
            for a in range(footprint.shape[0]):
                for b in range(footprint.shape[1]):
                    u, v = i + a - m0, j + b - m1
                    if footprint[a, b] and 0 <= u < n0 and 0 <= v < n1:
                        out[i, j] += data[u, v]
    return out


@pytest.mark.parametrize("shape", [(9, 7), (3, 2), (1, 5)])
@pytest.mark.parametrize("radius", [0.0, 0.15, 0.25, 0.6])
def test_disk_sums_match_brute_force(shape, radius):
    rng = np.random.default_rng(0)
    data = rng.normal(size=shape)
    footprint = ops.disk_offsets(radius, 0.1)
    np.testing.assert_allclose(
        ops.correlate(data, footprint), brute_correlate(data, footprint), atol=1e-12
    )


def test_irregular_footprint_falls_back_to_opencv():
    rng = np.random.default_rng(1)
    data = rng.normal(size=(8, 6))
    ring = ops.disk_offsets(0.2, 0.1) & ~np.pad(ops.disk_offsets(0.1, 0.1), 1)
    assert ops._row_runs(ring) is None
    np.testing.assert_allclose(ops.correlate(data, ring), brute_correlate(data, ring), atol=1e-12)


def test_disk_offsets_include_the_boundary():
    fp = ops.disk_offsets(0.1, 0.05)  # offsets (±2, 0) are exactly on the circle
    assert fp.shape == (5, 5)
    assert fp[0, 2] and fp[2, 0] and not fp[0, 1]
    assert fp.sum() == 13


def test_local_planes_fast_and_fallback_moments_agree(monkeypatch):
    rng = np.random.default_rng(2)
    height = rng.normal(0, 0.05, (20, 15)) + np.linspace(0, 1, 15)[None, :]
    height[rng.random(height.shape) < 0.2] = np.nan
    footprint = ops.disk_offsets(0.3, 0.1)
    cells = np.isfinite(height)
    fast = ops.local_planes(height, 0.1, footprint, cells)
    monkeypatch.setattr(ops, "_mask_moments", lambda *a: None)
    slow = ops.local_planes(height, 0.1, footprint, cells)
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12, equal_nan=True)
    # against numpy on the raw points of one cell
    i, j = np.argwhere(cells)[40]
    pts = [
        (-0.1 * u, -0.1 * v, height[u, v])
        for u in range(20)
        for v in range(15)
        if np.isfinite(height[u, v]) and (u - i) ** 2 + (v - j) ** 2 <= 9
    ]
    w, v = np.linalg.eigh(np.cov(np.array(pts).T, bias=True))
    np.testing.assert_allclose(fast[1][40], w, atol=1e-12)
    assert abs(abs(fast[2][40] @ v[:, 0]) - 1) < 1e-9


def test_closed_form_eigenpairs_match_lapack():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(500, 3, 3))
    a = a @ np.swapaxes(a, 1, 2)
    a[:5] = np.eye(3)  # repeated eigenvalues: LAPACK fallback
    a[5] = np.diag([2.0, 1.0, 1.0])
    w, vec = ops.smallest_eigenpairs(a)
    w_ref = np.linalg.eigh(a)[0]
    np.testing.assert_allclose(w, w_ref, atol=1e-7)
    residual = np.einsum("nij,nj->ni", a, vec) - w[:, :1] * vec
    assert np.abs(residual).max() < 1e-7
    np.testing.assert_allclose(np.linalg.norm(vec, axis=1), 1.0)


@pytest.mark.parametrize("mode", ["inside", "crop", "empty", "mean"])
@pytest.mark.parametrize("shape", [(7, 6), (2, 3)])
def test_sliding_windows_cover_each_cell_once(mode, shape):
    rng = np.random.default_rng(4)
    data = rng.normal(size=shape)
    data[0, 0] = np.nan
    seen = np.zeros(shape, dtype=int)
    for rows, cols, windows in ops.sliding_windows(data, 3, mode):
        seen[rows, cols] += 1
        for a in range(windows.shape[0]):
            for b in range(windows.shape[1]):
                i, j = rows.start + a, cols.start + b
                block = data[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2]
                window = windows[a, b]
                if mode in ("inside", "crop"):
                    np.testing.assert_array_equal(window, block)
                else:
                    assert window.shape == (3, 3)
                    inside = np.isin(window, block) | np.isnan(window)
                    assert inside.all() or mode == "mean"
                    assert window[1, 1] == data[i, j] or np.isnan(data[i, j])
    interior = np.zeros(shape, dtype=int)
    interior[1:-1, 1:-1] = 1
    np.testing.assert_array_equal(seen, interior if mode == "inside" else 1)
