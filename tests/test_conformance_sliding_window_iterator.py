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
