"""Conformance with grid_map_core's LineIteratorTest.cpp.

Bresenham lines clipped to the map (8 x 5 or 7 x 5 cells of 1 m); expected cells and cell
positions are those of the C++ test.
"""

from __future__ import annotations

import pytest

from gridmap import GridMap
from gridmap.iterators import LineIterator


def _map(length=(8.0, 5.0)):
    m = GridMap(["types"])
    m.set_geometry(length, 1.0, (0.0, 0.0))
    return m


def _cells(m, start, end):
    return [tuple(int(v) for v in c) for c in LineIterator(m, start, end)]


def test_start_outside_map():
    assert _cells(_map(), (2.0, 2.0), (0.0, 0.0)) == [(2, 0), (3, 1), (4, 2)]


def test_end_outside_map():
    cells = _cells(_map(), (0.0, 0.0), (9.0, 6.0))
    assert cells[:3] == [(4, 2), (3, 1), (2, 1)]
    assert len(cells) == 5


def test_start_and_end_outside_map():
    cells = _cells(_map(), (-7.0, -9.0), (8.0, 8.0))
    assert cells[:3] == [(5, 4), (4, 3), (3, 2)]
    assert len(cells) == 5


def test_line_missing_the_map_raises():
    # grid_map yields nothing (older versions) or throws std::invalid_argument (newer ones);
    # our documented behaviour (design.md §3, docs/divergences.md) is ValueError.
    with pytest.raises(ValueError):
        LineIterator(_map(), (-8.0, 8.0), (8.0, 8.0))


def _positions(m, start, end):
    return [tuple(float(v) for v in m.get_position(c)) for c in LineIterator(m, start, end)]


def test_moved_map():
    m = _map((7.0, 5.0))
    m.move((2.0, 2.0))
    assert _positions(m, (0.0, 0.0), (2.0, 2.0)) == [(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)]


def test_start_and_end_outside_moved_map():
    m = _map((7.0, 5.0))
    m.move((2.0, 2.0))
    assert _positions(m, (0.0, 0.0), (8.0, 8.0)) == [(float(k), float(k)) for k in range(5)]
