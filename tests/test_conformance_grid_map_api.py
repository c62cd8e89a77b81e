"""GridMap bookkeeping semantics as grid_map_core's GridMap.cpp implements them.

Not covered by GridMapTest.cpp's expected values but fixed by the C++ code (read from
GridMap.cpp): how add/erase treat layer order and basic layers, isValid without basic layers,
getPosition3/getVector on non-finite cells, convertToDefaultStartIndex, setPosition, and which
metadata getSubmap/getTransformedMap carry over.
"""

from __future__ import annotations

import numpy as np

from gridmap import GridMap


def _map():
    m = GridMap(["a", "b"])
    m.set_geometry((0.5, 0.4), 0.1, (1.0, 2.0))
    m["a"][:] = np.arange(20, dtype=np.float32).reshape(5, 4)
    m["b"][:] = 1.0
    return m


def test_add_overwrites_in_place_and_appends_new_layers():
    m = _map()
    m.add("a", 7.0)  # existing: data replaced, order kept
    m.add("c", 3.0)  # new: appended
    assert m.layers == ["a", "b", "c"]
    assert np.all(m["a"] == 7.0) and np.all(m["c"] == 3.0)


def test_erase_removes_from_layers_and_basic_layers():
    m = _map()
    m.set_basic_layers(["a", "b"])
    assert m.erase("a") is True
    assert m.layers == ["b"]
    assert m.basic_layers == ["b"]
    assert m.erase("missing") is False


def test_is_valid_without_basic_layers_is_false():
    m = _map()
    assert m.is_valid((0, 0)) is False  # no basic layers -> isValid(index, {}) is false
    m.set_basic_layers(["a"])
    assert m.is_valid((0, 0)) is True
    m["a"][0, 0] = np.nan
    assert m.is_valid((0, 0)) is False
    assert m.is_valid((0, 0), "b") is True
    assert m.is_valid((0, 0), ["a", "b"]) is False
    assert m.is_valid((0, 0), []) is False


def test_position3_and_vector():
    m = _map()
    x, y = m.get_position((2, 1))
    assert tuple(m.get_position3("a", (2, 1))) == (x, y, 9.0)
    m["a"][2, 1] = np.inf
    assert m.get_position3("a", (2, 1)) is None
    for axis, value in zip("xyz", (0.5, -1.0, 2.0), strict=True):
        m.add("normal_" + axis, value)
    assert tuple(m.get_vector("normal_", (1, 1))) == (0.5, -1.0, 2.0)
    m["normal_z"][1, 1] = np.nan
    assert m.get_vector("normal_", (1, 1)) is None


def test_convert_to_default_start_index_keeps_unwrapped_order():
    m = _map()
    m.move((1.2, 2.1))  # shift by (-2, -1) cells -> start index (3, 3)
    assert tuple(m.start_index) == (3, 3)
    m["a"][:] = np.arange(20, dtype=np.float32).reshape(5, 4)
    expected = np.roll(np.roll(m["a"], -3, axis=0), -3, axis=1)
    position = tuple(m.position)
    m.convert_to_default_start_index()
    assert tuple(m.start_index) == (0, 0)
    assert tuple(m.position) == position
    np.testing.assert_array_equal(m["a"], expected)


def test_set_position_moves_nothing():
    m = _map()
    before = m["a"].copy()
    m.set_position((5.0, -3.0))
    assert tuple(m.position) == (5.0, -3.0)
    assert tuple(m.start_index) == (0, 0)
    np.testing.assert_array_equal(m["a"], before)


def test_move_without_shift_reports_nothing():
    m = _map()
    assert m.move((1.04, 2.04)) == []  # less than half a cell: index shift 0
    assert tuple(m.position) == (1.0, 2.0)


def test_submap_and_transformed_map_carry_metadata():
    m = _map()
    m.frame_id = "odom"
    m.timestamp = 123456789
    m.set_basic_layers(["b"])
    sub = m.get_submap((1.0, 2.0), (0.3, 0.2))
    assert (sub.frame_id, sub.timestamp, sub.basic_layers, sub.layers) == (
        "odom",
        123456789,
        ["b"],
        ["a", "b"],
    )
    moved = m.get_transformed_map(np.eye(4), "a", "map")
    assert (moved.frame_id, moved.timestamp, moved.basic_layers) == ("map", 123456789, ["b"])
    np.testing.assert_array_equal(moved["a"], m["a"])  # identity transform, same geometry
