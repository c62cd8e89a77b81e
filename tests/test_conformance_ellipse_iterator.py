"""Conformance with grid_map_core's EllipseIteratorTest.cpp.

An 8 m x 1 m ellipse centred on an 8 x 5 map covers exactly the middle column j = 2, walked
from i = 0 to 7. Our bounding box is the tight one (docs/divergences.md: ellipse bounding box);
the cells and their order are grid_map's.
"""

from __future__ import annotations

from gridmap import GridMap
from gridmap.iterators import EllipseIterator


def test_one_cell_wide_ellipse():
    m = GridMap(["types"])
    m.set_geometry((8.0, 5.0), 1.0, (0.0, 0.0))
    iterator = EllipseIterator(m, (0.0, 0.0), (8.0, 1.0))
    cells = [tuple(int(v) for v in c) for c in iterator]
    assert cells[:3] == [(0, 2), (1, 2), (2, 2)]
    assert cells[7] == (7, 2)
    assert len(cells) == 8
    assert cells == [(i, 2) for i in range(8)]
    assert int(iterator.mask().sum()) == 8
