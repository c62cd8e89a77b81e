"""Conformance with grid_map_core's GridMapTest.cpp.

The maps, operations and expected values are those of the C++ library's own GridMap unit
tests; the assertions use our Python API (design.md §3). Indices are buffer indices.
"""

from __future__ import annotations

import numpy as np
import pytest

from gridmap import GridMap


def _two_layer_map():
    m = GridMap(["layer_a", "layer_b"])
    m.set_geometry((1.0, 2.0), 0.1, (0.1, 0.2))
    m["layer_a"][:] = 1.0
    m["layer_b"][:] = 2.0
    return m


def test_copy_keeps_geometry_layers_and_data():
    original = _two_layer_map()
    duplicate = original.copy()
    assert tuple(duplicate.size) == tuple(original.size) == (10, 20)
    assert tuple(duplicate.length) == tuple(original.length)
    assert tuple(duplicate.position) == tuple(original.position)
    assert len(duplicate.layers) == len(original.layers) == 2
    assert duplicate.at("layer_a", (0, 0)) == original.at("layer_a", (0, 0)) == 1.0
    assert duplicate.at("layer_b", (0, 0)) == original.at("layer_b", (0, 0)) == 2.0


def test_copy_is_independent():
    # C++ copy assignment yields a deep copy: changing the copy leaves the original alone.
    original = _two_layer_map()
    duplicate = original.copy()
    duplicate["layer_a"][0, 0] = 5.0
    assert original.at("layer_a", (0, 0)) == 1.0


def test_move_start_index_validity_and_regions():
    m = GridMap()
    m.set_geometry((8.1, 5.1), 1.0, (0.0, 0.0))  # 8 x 5 cells
    m.add("layer", 0.0)
    m.set_basic_layers(m.layers)
    regions = m.move((-3.0, -2.0))
    assert tuple(m.start_index) == (3, 2)

    # Buffer rows 0-2 and columns 0-1 entered the map and were cleared.
    expected_valid = np.zeros((8, 5), dtype=bool)
    expected_valid[3:, 2:] = True
    got = np.array([[m.is_valid((i, j)) for j in range(5)] for i in range(8)])
    np.testing.assert_array_equal(got, expected_valid)

    assert len(regions) == 2
    assert tuple(regions[0].start_index) == (0, 0)
    assert tuple(regions[0].size) == (3, 5)
    assert tuple(regions[1].start_index) == (0, 0)
    assert tuple(regions[1].size) == (8, 2)


def test_transformed_map_rotated_90_degrees():
    m = GridMap()
    m.set_geometry((1.0, 2.0), 0.1, (0.0, 0.0))
    m.add("height", 0.0)
    m.set_basic_layers(m.layers)
    m["height"][0, 0] = 1.0

    transform = np.eye(4)
    transform[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    rotated = m.get_transformed_map(transform, "height", m.frame_id, 0.25)

    assert rotated.length[1] == pytest.approx(m.length[0], abs=1e-6)
    assert rotated.length[0] == pytest.approx(m.length[1], abs=1e-6)
    assert rotated["height"].size == m["height"].size
    assert rotated.at("height", (19, 0)) == m.at("height", (0, 0)) == 1.0


def test_closest_position_in_map_clip():
    m = GridMap(["layer_a", "layer_b"])
    m.set_geometry((1.0, 1.0), 0.1, (0.5, 0.5))
    m["layer_a"][:] = 1.0
    m["layer_b"][:] = 2.0

    inside = (0.4, 0.3)
    clipped = m.get_closest_position_in_map(inside)
    assert clipped == pytest.approx(inside, abs=1e-6)

    outside = (1.0, 2.0)
    assert not m.is_inside(outside)
    assert m.is_inside(m.get_closest_position_in_map(outside))


@pytest.mark.parametrize(
    ("outside", "expected_position", "expected_index"),
    [
        ((1.0, 1.0), (0.5, 0.5), (0, 0)),  # A
        ((1.0, 0.0), (0.5, 0.0), (0, 10)),  # B
        ((1.0, -1.0), (0.5, -0.5), (0, 19)),  # C
        ((0.0, 1.0), (0.0, 0.5), (10, 0)),  # D
        ((0.0, -1.0), (0.0, -0.5), (10, 19)),  # E
        ((-1.0, 1.0), (-0.5, 0.5), (19, 0)),  # F
        ((-1.0, 0.0), (-0.5, 0.0), (19, 10)),  # G
        ((-1.0, -1.0), (-0.5, -0.5), (19, 19)),  # H
    ],
)
def test_closest_position_in_map_eight_directions(outside, expected_position, expected_index):
    m = GridMap(["types"])
    m.set_geometry((1.0, 1.0), 0.05, (0.0, 0.0))  # 20 x 20 cells
    clipped = m.get_closest_position_in_map(outside)
    # EXPECT_DOUBLE_EQ: within 4 ulps (the clipped min edge lies a hair inside the map)
    for axis in (0, 1):
        assert clipped[axis] == pytest.approx(expected_position[axis], rel=0, abs=1e-15)
    index = m.get_index(clipped)
    assert index is not None
    assert tuple(int(v) for v in index) == expected_index


def test_add_data_from_extend_map_aligned():
    map1 = GridMap()
    map1.set_geometry((5.1, 5.1), 1.0, (0.0, 0.0))  # 5 x 5
    map1.add("zero", 0.0)
    map1.add("one", 1.0)
    map1.set_basic_layers(map1.layers)

    map2 = GridMap()
    map2.set_geometry((3.1, 3.1), 1.0, (2.0, 2.0))
    map2.add("one", 1.1)
    map2.add("two", 2.0)
    map2.set_basic_layers(map1.layers)

    map1.add_data_from(map2, True, True, True)

    assert map1.exists("two")
    assert map1.is_inside((3.0, 3.0))
    assert tuple(map1.length) == pytest.approx((6.0, 6.0), rel=1e-15)
    assert tuple(map1.position) == pytest.approx((0.5, 0.5), rel=1e-15)
    assert map1.at_position("one", (2.0, 2.0)) == pytest.approx(1.1, abs=1e-4)
    assert map1.at_position("one", (-2.0, -2.0)) == 1.0
    assert map1.at_position("zero", (0.0, 0.0)) == 0.0


def test_add_data_from_extend_map_not_aligned():
    map1 = GridMap()
    map1.set_geometry((6.1, 6.1), 1.0, (0.0, 0.0))  # 6 x 6
    map1.add("nan")
    map1.add("one", 1.0)
    map1.add("zero", 0.0)
    map1.set_basic_layers(map1.layers)

    map2 = GridMap()
    map2.set_geometry((3.1, 3.1), 1.0, (3.2, 3.2))
    map2.add("nan", 1.0)
    map2.add("one", 1.1)
    map2.add("two", 2.0)
    map2.set_basic_layers(map1.layers)

    map1.add_data_from(map2, True, False, False, ["nan"])
    index = map1.get_index((-2.0, -2.0))
    assert index is not None

    assert not map1.exists("two")
    assert map1.is_inside((4.0, 4.0))
    assert tuple(map1.length) == pytest.approx((8.0, 8.0), rel=1e-15)
    assert tuple(map1.position) == pytest.approx((1.0, 1.0), rel=1e-15)
    assert not map1.is_valid(index, "nan")
    assert map1.at_position("one", (0.0, 0.0)) == 1.0
    assert map1.at_position("nan", (3.0, 3.0)) == 1.0


def test_add_data_from_copy_data_without_extending():
    map1 = GridMap()
    map1.set_geometry((5.1, 5.1), 1.0, (0.0, 0.0))  # 5 x 5
    map1.add("zero", 0.0)
    map1.add("one")
    map1.set_basic_layers(map1.layers)

    map2 = GridMap()
    map2.set_geometry((3.1, 3.1), 1.0, (2.0, 2.0))
    map2.add("one", 1.0)
    map2.add("two", 2.0)
    map2.set_basic_layers(map1.layers)

    map1.add_data_from(map2, False, False, True)
    index = map1.get_index((-2.0, -2.0))
    assert index is not None

    assert map1.exists("two")
    assert not map1.is_inside((3.0, 3.0))
    assert tuple(map1.length) == pytest.approx((5.0, 5.0), rel=1e-15)
    assert tuple(map1.position) == (0.0, 0.0)
    assert map1.at_position("one", (2.0, 2.0)) == 1.0
    assert not map1.is_valid(index, "one")
    assert map1.at_position("zero", (0.0, 0.0)) == 0.0


def _three_by_three():
    m = GridMap(["types"])
    m.set_geometry((3.0, 3.0), 1.0, (0.0, 0.0))
    values = {
        (0, 0): 0.5,
        (0, 1): 3.8,
        (0, 2): 2.0,
        (1, 0): 2.1,
        (1, 1): 1.0,
        (1, 2): 2.0,
        (2, 0): 1.0,
        (2, 1): 2.0,
        (2, 2): 2.0,
    }
    for index, value in values.items():
        m["types"][index] = value
    return m


def test_value_at_position_nearest():
    m = _three_by_three()
    assert m.at_position("types", (1.35, -0.4)) == float(np.float32(3.8))
    assert m.at_position("types", (-0.3, 0.0)) == 1.0


def test_value_at_position_linear():
    m = _three_by_three()
    # near the border the 2x2 block leaves the map: nearest-cell value
    assert m.at_position("types", (-0.5, -1.2), method="linear") == 2.0
    # half way between the 1.0 and 2.0 cells
    assert m.at_position("types", (-0.5, 0.0), method="linear") == pytest.approx(1.5, rel=1e-15)
    # the C++ test's hand-computed value
    assert m.at_position("types", (0.69, 0.38), method="linear") == pytest.approx(
        2.1963200, abs=1e-7
    )
