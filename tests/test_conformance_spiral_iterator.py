"""Conformance with grid_map_core's SpiralIteratorTest.cpp.

A spiral centred outside the map (8, 0) on an 8 x 5 map still starts at a cell of the map.
"""

from __future__ import annotations

from gridmap import GridMap
from gridmap.iterators import SpiralIterator


def test_center_out_of_map_starts_inside():
    m = GridMap(["types"])
    m.set_geometry((8.0, 5.0), 1.0, (0.0, 0.0))
    cells = SpiralIterator(m, (8.0, 0.0), 5.0).indices()
    assert len(cells) > 0
    first = m.get_position(cells[0])
    assert first is not None
    assert m.is_inside(first)
    # every yielded cell is a cell of the map
    assert ((cells >= 0) & (cells < m.size)).all()
