"""Conformance with grid_map_core's SubmapIteratorTest.cpp.

The submap iterator walks a block of buffer indices row by row (in unwrapped order, wrapping
across the buffer seam of a moved map). Expected sequences are those of the C++ test.
"""

from __future__ import annotations

import numpy as np

from gridmap import GridMap
from gridmap.iterators import SubmapIterator


def _cells(iterator):
    return [tuple(int(v) for v in c) for c in iterator]


def test_simple_submap_order():
    m = GridMap(["type"])
    m.set_geometry((8.1, 5.1), 1.0, (0.0, 0.0))  # 8 x 5
    cells = _cells(SubmapIterator(m, (3, 1), (3, 2)))
    assert cells == [(3, 1), (3, 2), (4, 1), (4, 2), (5, 1), (5, 2)]
    assert [tuple(c) for c in SubmapIterator(m, (3, 1), (3, 2)).indices().tolist()] == cells


def test_submap_across_the_buffer_seam():
    m = GridMap(["type"])
    m.set_geometry((8.1, 5.1), 1.0, (0.0, 0.0))
    m.move((-3.0, -2.0))
    assert tuple(m.start_index) == (3, 2)
    cells = _cells(SubmapIterator(m, (6, 3), (2, 4)))
    assert cells == [(6, 3), (6, 4), (6, 0), (6, 1), (7, 3), (7, 4), (7, 0), (7, 1)]


def test_submap_values_survive_a_move_between_steps():
    m = GridMap(["layer"])
    m.set_geometry((10.0, 10.0), 1.0, (0.0, 0.0))
    layer = m["layer"]
    layer[:] = np.arange(layer.shape[1], dtype=np.float32)[None, :]  # column j holds j

    def read(move_after=None):
        values = []
        walk = iter(SubmapIterator(m, (3, 1), (2, 2)))
        for k in range(4):
            if k == move_after:
                m.move((2.0, 2.0))
            values.append(m.at("layer", next(walk)))
        return sorted(values)

    assert read() == [1.0, 1.0, 2.0, 2.0]
    # moving the map never copies data, so the same buffer cells still hold 1 and 2
    assert read(move_after=2) == [1.0, 1.0, 2.0, 2.0]
