"""Conformance with grid_map_core's SlidingWindowIteratorTest.cpp.

On an 8 x 5 map filled with random values, each window must equal the block of the layer
that the C++ test names (Eigen's block(row, col, rows, cols)).
"""

from __future__ import annotations

import numpy as np
import pytest

from gridmap import GridMap
from gridmap.iterators import SlidingWindowIterator


@pytest.fixture
def random_map():
    m = GridMap()
    m.set_geometry((8.1, 5.1), 1.0, (0.0, 0.0))  # 8 x 5
    m.add("layer")
    m["layer"][:] = np.random.default_rng(7).uniform(-1.0, 1.0, size=(8, 5))
    return m


def _block(m, row, col, rows, cols):
    return m["layer"][row : row + rows, col : col + cols]


def _windows(m, edge_handling, size):
    return dict(SlidingWindowIterator(m, "layer", edge_handling, size))


def _order(m, edge_handling, size):
    return [
        tuple(c) for c in SlidingWindowIterator(m, "layer", edge_handling, size).indices().tolist()
    ]


def test_window3_crop(random_map):
    m = random_map
    order = _order(m, "crop", 3)
    windows = _windows(m, "crop", 3)
    assert order[:3] == [(0, 0), (1, 0), (2, 0)]
    assert order[-1] == (7, 4) and len(order) == 40
    np.testing.assert_array_equal(windows[(0, 0)], _block(m, 0, 0, 2, 2))
    np.testing.assert_array_equal(windows[(1, 0)], _block(m, 0, 0, 3, 2))
    np.testing.assert_array_equal(windows[(2, 0)], _block(m, 1, 0, 3, 2))
    np.testing.assert_array_equal(windows[(3, 2)], _block(m, 2, 1, 3, 3))
    np.testing.assert_array_equal(windows[(7, 4)], _block(m, 6, 3, 2, 2))


def test_window5_crop(random_map):
    m = random_map
    order = _order(m, "crop", 5)
    windows = _windows(m, "crop", 5)
    assert order[:3] == [(0, 0), (1, 0), (2, 0)]
    assert order[-1] == (7, 4)
    np.testing.assert_array_equal(windows[(0, 0)], _block(m, 0, 0, 3, 3))
    np.testing.assert_array_equal(windows[(1, 0)], _block(m, 0, 0, 4, 3))
    np.testing.assert_array_equal(windows[(2, 0)], _block(m, 0, 0, 5, 3))
    np.testing.assert_array_equal(windows[(3, 2)], _block(m, 1, 0, 5, 5))
    np.testing.assert_array_equal(windows[(7, 4)], _block(m, 5, 2, 3, 3))


def test_window3_inside(random_map):
    m = random_map
    order = _order(m, "inside", 3)
    windows = _windows(m, "inside", 3)
    # only cells whose whole window is in the map: the first is (1, 1), the last (6, 3)
    assert order[0] == (1, 1)
    assert order[-1] == (6, 3)
    assert len(order) == 6 * 3
    np.testing.assert_array_equal(windows[(1, 1)], _block(m, 0, 0, 3, 3))
    np.testing.assert_array_equal(windows[(3, 2)], _block(m, 2, 1, 3, 3))
    np.testing.assert_array_equal(windows[(6, 3)], _block(m, 5, 2, 3, 3))


def _cpp_windows(data, edge_handling, window_size):
    """Transcription of SlidingWindowIterator.cpp (getData, dataInsideMap) on an unmoved map."""
    n0, n1 = data.shape
    margin = (window_size - 1) // 2
    out = []
    for k in range(n0 * n1):
        c = (k % n0, k // n0)  # GridMapIterator order
        tl = (c[0] - margin, c[1] - margin)
        br = (c[0] + margin, c[1] + margin)
        inside = min(tl) >= 0 and br[0] < n0 and br[1] < n1
        if edge_handling == "inside" and not inside:
            continue
        a = (max(tl[0], 0), max(tl[1], 0))
        b = (min(br[0], n0 - 1), min(br[1], n1 - 1))
        block = data[a[0] : b[0] + 1, a[1] : b[1] + 1]
        if edge_handling in ("crop", "inside"):
            out.append((c, block))
            continue
        fill = np.nan
        if edge_handling == "mean":
            # meanOfFinites on a float matrix: float sum of the finite values / their count
            total, count = np.float32(0.0), np.float32(0.0)
            for v in block.ravel(order="F"):
                if np.isfinite(v):
                    total, count = np.float32(total + v), np.float32(count + 1)
            fill = total / count if count else np.nan
        full = np.full((window_size, window_size), fill, dtype=np.float32)
        s = (a[0] - tl[0], a[1] - tl[1])
        full[s[0] : s[0] + block.shape[0], s[1] : s[1] + block.shape[1]] = block
        out.append((c, full))
    return out


@pytest.mark.parametrize("edge_handling", ["crop", "inside", "empty", "mean"])
def test_windows_equal_grid_map_transcription(edge_handling):
    rng = np.random.default_rng(17)
    for size in [(8, 5), (3, 3), (1, 6), (6, 2)]:
        m = GridMap()
        m.set_geometry(size, 1.0, (0.0, 0.0))
        values = rng.uniform(-1, 1, size=size).astype(np.float32)
        values[rng.random(size) < 0.2] = np.nan
        m.add("layer", values)
        for window_size in (1, 3, 5, 7):
            want = _cpp_windows(m["layer"], edge_handling, window_size)
            got = list(SlidingWindowIterator(m, "layer", edge_handling, window_size))
            assert [c for c, _ in got] == [c for c, _ in want]
            for (c, w_got), (_, w_want) in zip(got, want, strict=True):
                # "mean": grid_map averages in float (meanOfFinites on a float matrix); ours in
                # float64 (documented divergence) -- the fill agrees to float32 rounding
                tol = 1e-6 if edge_handling == "mean" else 0.0
                np.testing.assert_allclose(w_got, w_want, rtol=0, atol=tol, err_msg=f"{c}")
