"""Conformance with grid_map_core's GridMapIteratorTest.cpp.

grid_map's whole-map iterator visits all cells of an 8 x 5 map in storage (column-major)
order, its linear index counting 0, 1, 2, ...; checked here on our GridMapIterator.
"""

from __future__ import annotations

import numpy as np

from gridmap import GridMap
from gridmap.iterators import GridMapIterator


def _map():
    m = GridMap()
    m.set_geometry((8.1, 5.1), 1.0, (0.0, 0.0))  # 8 x 5 cells
    m.add("layer", 0.0)
    return m


def test_visits_every_cell_once():
    m = _map()
    count = 0
    for index in GridMapIterator(m):
        m["layer"][index] = 1.0
        count += 1
    assert count == 40
    assert np.all(m["layer"] == 1.0)


def test_linear_index_is_column_major_storage_order():
    m = _map()
    data = m["layer"]
    cells = GridMapIterator(m).indices()
    assert cells.shape == (40, 2)
    for linear, (i, j) in enumerate(cells.tolist()):
        # Eigen's default storage is column-major: linear = i + j * rows
        assert i + j * 8 == linear
        data[np.unravel_index(linear, data.shape, order="F")] = 1.0
    assert np.all(data == 1.0)
