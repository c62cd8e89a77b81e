"""Conformance with grid_map_core's PolygonIteratorTest.cpp.

Polygon regions are walked row by row over their bounding submap in unwrapped order; on a moved
map the buffer indices wrap. Maps and expected cells are those of the C++ test (8 x 5 cells).
"""

from __future__ import annotations

from gridmap import GridMap, Polygon
from gridmap.iterators import PolygonIterator


def _map(layer="types"):
    m = GridMap([layer])
    m.set_geometry((8.0, 5.0), 1.0, (0.0, 0.0))
    return m


def _cells(m, vertices):
    return [tuple(int(v) for v in c) for c in PolygonIterator(m, Polygon(vertices))]


def test_full_cover():
    cells = _cells(_map(), [(-100.0, 100.0), (100.0, 100.0), (100.0, -100.0), (-100.0, -100.0)])
    assert cells[:3] == [(0, 0), (0, 1), (0, 2)]
    assert cells[39] == (7, 4)
    assert len(cells) == 40


def test_outside():
    assert _cells(_map(), [(99.0, 101.0), (101.0, 101.0), (101.0, 99.0), (99.0, 99.0)]) == []


def test_square():
    cells = _cells(_map(), [(-1.0, 1.5), (1.0, 1.5), (1.0, -1.5), (-1.0, -1.5)])
    assert cells == [(3, 1), (3, 2), (3, 3), (4, 1), (4, 2), (4, 3)]


def test_top_left_triangle_starts_at_corner():
    cells = _cells(_map(), [(-40.1, 20.6), (40.1, 20.4), (-40.1, -20.6)])
    assert cells[:2] == [(0, 0), (1, 0)]


def test_moved_map():
    m = _map("layer")
    m.move((2.0, 0.0))
    cells = _cells(m, [(6.1, 1.6), (0.9, 1.6), (0.9, -1.6), (6.1, -1.6)])
    assert cells[:2] == [(6, 1), (6, 2)]
    assert cells[5] == (7, 3)
    assert cells[6] == (0, 1)
    assert cells[14] == (2, 3)
    assert len(cells) == 15
