"""The expectations of grid_map_core's own unit tests (GridMapMathTest), checked on our port.

Inputs and expected values are those documented by grid_map's tests; the code is ours.
"""

from __future__ import annotations

import numpy as np
import pytest

from gridmap import geometry as g
from gridmap.geometry import BufferRegion, Quadrant

EPS = np.finfo(float).eps


def test_position_from_index_simple():
    length, pos, n = (3.0, 2.0), (-1.0, 2.0), (3, 2)
    cases = {(0, 0): (1.0, 0.5), (1, 0): (0.0, 0.5), (1, 1): (0.0, -0.5), (2, 1): (-1.0, -0.5)}
    for index, offset in cases.items():
        got = g.get_position_from_index(index, length, pos, 1.0, n)
        assert got == pytest.approx(np.add(offset, pos), abs=4 * EPS)
    assert g.get_position_from_index((3, 1), length, pos, 1.0, n) is None


def test_position_from_index_circular_buffer():
    length, pos, n, start = (0.5, 0.4), (-0.1, 13.4), (5, 4), (3, 1)
    cases = {
        (3, 1): (0.2, 0.15),
        (4, 2): (0.1, 0.05),
        (2, 0): (-0.2, -0.15),
        (0, 0): (0.0, -0.15),
        (4, 3): (0.1, -0.05),
    }
    for index, offset in cases.items():
        got = g.get_position_from_index(index, length, pos, 0.1, n, start)
        assert got == pytest.approx(np.add(offset, pos), abs=1e-12)
    assert g.get_position_from_index((5, 3), length, pos, 0.1, n, start) is None


def test_index_from_position_simple():
    length, pos, n = (3.0, 2.0), (-12.4, -7.1), (3, 2)
    cases = {(1.0, 0.5): (0, 0), (-1.0, -0.5): (2, 1), (0.6, 0.1): (0, 0), (0.4, -0.1): (1, 1)}
    cases[(0.4, 0.1)] = (1, 0)
    for offset, expected in cases.items():
        got = g.get_index_from_position(np.add(offset, pos), length, pos, 1.0, n)
        assert tuple(got) == expected
    assert g.get_index_from_position(np.add((4.0, 0.5), pos), length, pos, 1.0, n) is None


def test_index_from_position_edge_cases():
    length, pos, n = (3.0, 2.0), (0.0, 0.0), (3, 2)
    assert tuple(g.get_index_from_position((0.0, EPS), length, pos, 1.0, n)) == (1, 0)
    assert tuple(g.get_index_from_position((0.5 - EPS, -EPS), length, pos, 1.0, n)) == (1, 1)
    assert tuple(g.get_index_from_position((-0.5 - EPS, -EPS), length, pos, 1.0, n)) == (2, 1)
    assert g.get_index_from_position((-1.5, 1.0), length, pos, 1.0, n) is None


def test_index_from_position_circular_buffer():
    length, pos, n, start = (0.5, 0.4), (0.4, -0.9), (5, 4), (3, 1)
    got = g.get_index_from_position(np.add((0.2, 0.15), pos), length, pos, 0.1, n, start)
    assert tuple(got) == (3, 1)
    got = g.get_index_from_position(np.add((0.03, -0.17), pos), length, pos, 0.1, n, start)
    assert tuple(got) == (0, 0)


def test_position_within_map_inside_and_outside():
    length, pos = (50.0, 25.0), (11.4, 0.0)
    for offset in [(0, 0), (5, 5), (20, 10), (20, -10), (-20, 10), (-20, -10)]:
        assert g.check_if_position_within_map(np.add(offset, pos), length, pos)
    length, pos = (10.0, 5.0), (-3.0, 145.2)
    for offset in [(5.5, 0), (-5.5, 0), (-5.5, 3), (-5.5, -3), (3, 3)]:
        assert not g.check_if_position_within_map(np.add(offset, pos), length, pos)


@pytest.mark.parametrize(
    ("position", "inside"),
    [
        ((1.0, 1.5), True),
        ((1.0 + EPS, 1.5), False),
        ((1.0 - EPS, 1.5), True),
        ((1.0, 1.5 + EPS), False),
        ((1.0, 1.5 - EPS), True),
        ((1.0, -1.5), False),
        ((1.0 + EPS, -1.5), False),
        ((1.0 - EPS, -1.5), False),
        ((1.0, -1.5 + EPS), False),
        ((1.0, -1.5 - EPS), False),
        ((-1.0, 1.5), False),
        ((-1.0 + EPS, 1.5), True),
        ((-1.0 - EPS, 1.5), False),
        ((-1.0, 1.5 + EPS), False),
        ((-1.0, 1.5 - EPS), False),
        ((-1.0, -1.5), False),
        ((-1.0 + EPS, -1.5), False),
        ((-1.0 - EPS, -1.5), False),
        ((-1.0, -1.5 + EPS), False),
        ((-1.0, -1.5 - EPS), False),
        ((1.0 + EPS, 1.0), False),
        (((2.0 + EPS) / 2.0, 1.0), True),
        ((0.5, -1.5 - 2.0 * EPS), False),
        ((-0.5, (3.0 + EPS) / 2.0), True),
    ],
)
def test_position_within_map_edge_cases(position, inside):
    assert g.check_if_position_within_map(position, (2.0, 3.0), (0.0, 0.0)) is inside
    # the vectorized form agrees bit for bit
    _, ok = g.get_indices_from_positions([position], (2.0, 3.0), (0.0, 0.0), 1.0, (2, 3))
    assert bool(ok[0]) is inside


@pytest.mark.parametrize(
    ("shift", "resolution", "expected"),
    [
        ((0.0, 0.0), 1.0, (0, 0)),
        ((0.35, -0.45), 1.0, (0, 0)),
        ((0.55, -0.45), 1.0, (-1, 0)),
        ((-1.3, -2.65), 1.0, (1, 3)),
        ((-0.4, 0.09), 0.2, (2, 0)),
    ],
)
def test_index_shift_from_position_shift(shift, resolution, expected):
    assert tuple(g.get_index_shift_from_position_shift(shift, resolution)) == expected


def test_position_shift_from_index_shift():
    assert tuple(g.get_position_shift_from_index_shift((0, 0), 0.3)) == (0.0, 0.0)
    assert g.get_position_shift_from_index_shift((1, -1), 0.3) == pytest.approx((-0.3, 0.3))
    assert g.get_position_shift_from_index_shift((2, 1), 0.3) == pytest.approx((-0.6, -0.3))


def test_index_in_range_bound_and_wrap():
    for index, ok in [((0, 0), True), ((9, 14), True), ((10, 5), False), ((5, 300), False)]:
        assert g.check_if_index_in_range(index, (10, 15)) is ok
    assert not g.check_if_index_in_range((-1, 0), (10, 15))
    assert not g.check_if_index_in_range((0, -300), (10, 15))
    bound = {0: 0, 1: 1, -1: 0, 9: 9, 10: 9, 35: 9, -19: 0}
    assert {k: g.bound_index_to_range(k, 10) for k in bound} == bound
    wrap = {0: 0, 1: 1, -1: 9, 9: 9, 10: 0, 11: 1, 35: 5, -9: 1, -19: 1}
    assert {k: g.wrap_index_to_range(k, 10) for k in wrap} == wrap


@pytest.mark.parametrize("centre", [(0.0, 0.0), (1.0, 2.0)])
def test_bound_position_to_range(centre):
    eps = 11.0 * EPS
    length = (30.0, 10.0)
    cx, cy = centre
    assert tuple(g.bound_position_to_range((0.0, 0.0), length, centre)) == (0.0, 0.0)
    for px, py in [(15.0, 5.0), (16.0, 6.0), (1e6, 1e6)]:
        x, y = g.bound_position_to_range((px + cx, py + cy), length, centre)
        assert 15.0 + cx - abs(px + cx) * eps <= x <= 15.0 + cx
        assert 5.0 + cy - abs(py + cy) * eps <= y <= 5.0 + cy
    for px, py in [(-15.0, -5.0), (-16.0, -6.0), (-1e6, -1e6)]:
        x, y = g.bound_position_to_range((px + cx, py + cy), length, centre)
        assert -15.0 + cx <= x <= -15.0 + cx + abs(px + cx) * eps
        assert -5.0 + cy <= y <= -5.0 + cy + abs(py + cy) * eps


def _info(*args):
    info = g.get_submap_information(*args)
    assert info is not None
    return info


def test_submap_information_simple_zero_and_exceeding():
    base = ((5.0, 4.0), (0.0, 0.0), 1.0, (5, 4))
    info = _info((0.0, 0.5), (0.9, 2.9), *base)
    assert tuple(info.top_left_index) == (2, 0)
    assert tuple(info.size) == (1, 3)
    assert tuple(info.position) == (0.0, 0.5)
    assert tuple(info.length) == (1.0, 3.0)
    assert tuple(info.requested_index_in_submap) == (0, 1)
    info = _info((-1.0, -0.5), (0.0, 0.0), *base)
    assert tuple(info.top_left_index) == (3, 2)
    assert tuple(info.size) == (1, 1)
    assert tuple(info.position) == (-1.0, -0.5)
    assert tuple(info.length) == (1.0, 1.0)
    assert tuple(info.requested_index_in_submap) == (0, 0)
    info = _info((2.0, 1.5), (2.9, 2.9), *base)
    assert tuple(info.top_left_index) == (0, 0)
    assert tuple(info.size) == (2, 2)
    assert tuple(info.position) == (1.5, 1.0)
    assert tuple(info.length) == (2.0, 2.0)
    assert tuple(info.requested_index_in_submap) == (0, 0)
    info = _info((0.0, 0.0), (1e6, 1e6), *base)
    assert tuple(info.top_left_index) == (0, 0)
    assert tuple(info.size) == (5, 4)
    assert info.position == pytest.approx((0.0, 0.0), abs=1e-9)
    assert tuple(info.length) == (5.0, 4.0)
    assert info.requested_index_in_submap[0] == 2
    assert 1 <= info.requested_index_in_submap[1] <= 2


def test_submap_information_circular_buffer():
    base = ((5.0, 4.0), (0.0, 0.0), 1.0, (5, 4), (2, 1))
    info = _info((0.0, 0.5), (0.9, 2.9), *base)
    assert tuple(info.top_left_index) == (4, 1)
    assert tuple(info.size) == (1, 3)
    assert tuple(info.position) == (0.0, 0.5)
    assert tuple(info.requested_index_in_submap) == (0, 1)
    info = _info((2.0, 1.5), (2.9, 2.9), *base)
    assert tuple(info.top_left_index) == (2, 1)
    assert tuple(info.size) == (2, 2)
    assert tuple(info.position) == (1.5, 1.0)
    info = _info((0.0, 0.0), (1e6, 1e6), *base)
    assert tuple(info.top_left_index) == (2, 1)
    assert tuple(info.size) == (5, 4)


def test_submap_information_debug_cases():
    info = _info(
        (-7.44, -3.42), (0.12, 0.12), (4.98, 4.98), (-4.98, -5.76), 0.06, (83, 83), (0, 13)
    )
    assert tuple(info.size) == (2, 3)
    assert info.length == pytest.approx((0.12, 0.18))
    info = _info(
        (0.24, -26.82), (0.624614, 0.462276), (4.98, 4.98), (2.46, -25.26), 0.06, (83, 83), (42, 6)
    )
    assert (info.size > 0).all()
    assert (info.length > 0).all()


def test_buffer_regions_for_submap():
    assert g.get_buffer_regions_for_submap((0, 0), (0, 0), (5, 4)) == [
        BufferRegion((0, 0), (0, 0), Quadrant.TOP_LEFT)
    ]
    assert g.get_buffer_regions_for_submap((0, 0), (0, 7), (5, 4)) is None
    assert g.get_buffer_regions_for_submap((0, 0), (6, 7), (5, 4)) is None
    assert g.get_buffer_regions_for_submap((1, 2), (3, 2), (5, 4)) == [
        BufferRegion((1, 2), (3, 2), Quadrant.TOP_LEFT)
    ]
    start = (3, 1)
    assert g.get_buffer_regions_for_submap((3, 1), (2, 3), (5, 4), start) == [
        BufferRegion((3, 1), (2, 3), Quadrant.TOP_LEFT)
    ]
    assert g.get_buffer_regions_for_submap((4, 1), (2, 3), (5, 4), start) == [
        BufferRegion((4, 1), (1, 3), Quadrant.TOP_LEFT),
        BufferRegion((0, 1), (1, 3), Quadrant.BOTTOM_LEFT),
    ]
    assert g.get_buffer_regions_for_submap((1, 0), (2, 1), (5, 4), start) == [
        BufferRegion((1, 0), (2, 1), Quadrant.BOTTOM_RIGHT)
    ]
    assert g.get_buffer_regions_for_submap((3, 1), (5, 4), (5, 4), start) == [
        BufferRegion((3, 1), (2, 3), Quadrant.TOP_LEFT),
        BufferRegion((3, 0), (2, 1), Quadrant.TOP_RIGHT),
        BufferRegion((0, 1), (3, 3), Quadrant.BOTTOM_LEFT),
        BufferRegion((0, 0), (3, 1), Quadrant.BOTTOM_RIGHT),
    ]


def _walk(start, size, buffer_start=(0, 0)):
    out = [tuple(start)]
    index = start
    while (index := g.increment_index(index, size, buffer_start)) is not None:
        out.append(tuple(index))
    return out


def test_increment_index():
    walk = _walk((0, 0), (4, 3))
    assert walk[:5] == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1)]
    assert walk[-2:] == [(3, 1), (3, 2)]
    assert len(walk) == 12
    walk = _walk((2, 1), (4, 3), (2, 1))
    assert walk == [
        (2, 1), (2, 2), (2, 0), (3, 1), (3, 2), (3, 0),
        (0, 1), (0, 2), (0, 0), (1, 1), (1, 2), (1, 0),
    ]  # fmt: skip


def test_increment_index_for_submap():
    steps = [((0, 1), (3, 2)), ((0, 2), (3, 3)), ((0, 3), (3, 4)), ((1, 0), (4, 1))]
    sub = (0, 0)
    for expected_sub, expected_index in steps:
        sub, index = g.increment_index_for_submap(sub, (3, 1), (2, 4), (8, 5))
        assert (tuple(sub), tuple(index)) == (expected_sub, expected_index)
    sub, index = g.increment_index_for_submap((1, 2), (3, 1), (2, 4), (8, 5))
    assert (tuple(sub), tuple(index)) == ((1, 3), (4, 4))
    assert g.increment_index_for_submap((1, 3), (3, 1), (2, 4), (8, 5)) is None
    assert g.increment_index_for_submap((2, 0), (3, 1), (2, 4), (8, 5)) is None
    steps = [((0, 1), (6, 4)), ((0, 2), (6, 0)), ((0, 3), (6, 1)), ((1, 0), (7, 3))]
    sub = (0, 0)
    for expected_sub, expected_index in steps:
        sub, index = g.increment_index_for_submap(sub, (6, 3), (2, 4), (8, 5), (3, 2))
        assert (tuple(sub), tuple(index)) == (expected_sub, expected_index)
    sub, index = g.increment_index_for_submap((1, 2), (6, 3), (2, 4), (8, 5), (3, 2))
    assert (tuple(sub), tuple(index)) == ((1, 3), (7, 1))
    assert g.increment_index_for_submap((1, 3), (6, 3), (2, 4), (8, 5), (3, 2)) is None


def test_index_from_linear_index():
    assert tuple(g.get_index_from_linear_index(0, (8, 5))) == (0, 0)
    assert tuple(g.get_index_from_linear_index(1, (8, 5))) == (1, 0)
    assert tuple(g.get_index_from_linear_index(1, (8, 5), row_major=True)) == (0, 1)
    assert tuple(g.get_index_from_linear_index(2, (8, 5))) == (2, 0)
    assert tuple(g.get_index_from_linear_index(8, (8, 5))) == (0, 1)
    assert tuple(g.get_index_from_linear_index(39, (8, 5))) == (7, 4)


# ---------------------------------------------------------------------------------------------
# GridMapTest expectations

from gridmap import GridMap  # noqa: E402


def test_grid_map_move_regions_and_validity():
    m = GridMap()
    m.set_geometry((8.1, 5.1), 1.0, (0.0, 0.0))  # 8×5 cells
    m.add("layer", 0.0)
    m.set_basic_layers(m.layers)
    regions = m.move((-3.0, -2.0))
    assert tuple(m.start_index) == (3, 2)
    expected = np.zeros((8, 5), dtype=bool)
    expected[3:, 2:] = True
    valid = np.array([[m.is_valid((i, j)) for j in range(5)] for i in range(8)])
    assert np.array_equal(valid, expected)
    assert regions == [BufferRegion((0, 0), (3, 5)), BufferRegion((0, 0), (8, 2))]


def test_grid_map_transform_quarter_turn():
    m = GridMap()
    m.set_geometry((1.0, 2.0), 0.1, (0.0, 0.0))
    m.add("height", 0.0)
    m.set_basic_layers(m.layers)
    m["height"][0, 0] = 1.0
    t = np.eye(4)
    t[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]
    out = m.get_transformed_map(t, "height", m.frame_id, 0.25)
    assert out.length[1] == pytest.approx(m.length[0], abs=1e-6)
    assert out.length[0] == pytest.approx(m.length[1], abs=1e-6)
    assert out["height"].size == m["height"].size
    assert out["height"][19, 0] == m["height"][0, 0]


def test_grid_map_clip_to_map():
    m = GridMap(["a", "b"])
    m.set_geometry((1.0, 1.0), 0.1, (0.5, 0.5))
    assert m.get_closest_position_in_map((0.4, 0.3)) == pytest.approx((0.4, 0.3), abs=1e-6)
    assert not m.is_inside((1.0, 2.0))
    assert m.is_inside(m.get_closest_position_in_map((1.0, 2.0)))


@pytest.mark.parametrize(
    ("outside", "position", "index"),
    [
        ((1.0, 1.0), (0.5, 0.5), (0, 0)),
        ((1.0, 0.0), (0.5, 0.0), (0, 10)),
        ((1.0, -1.0), (0.5, -0.5), (0, 19)),
        ((0.0, 1.0), (0.0, 0.5), (10, 0)),
        ((0.0, -1.0), (0.0, -0.5), (10, 19)),
        ((-1.0, 1.0), (-0.5, 0.5), (19, 0)),
        ((-1.0, 0.0), (-0.5, 0.0), (19, 10)),
        ((-1.0, -1.0), (-0.5, -0.5), (19, 19)),
    ],
)
def test_grid_map_clip_to_map_edges(outside, position, index):
    m = GridMap(["types"])
    m.set_geometry((1.0, 1.0), 0.05, (0.0, 0.0))
    closest = m.get_closest_position_in_map(outside)
    assert closest == pytest.approx(position, abs=4 * EPS)
    assert tuple(m.get_index(closest)) == index


def test_add_data_from_extend_aligned():
    m1, m2 = GridMap(), GridMap()
    m1.set_geometry((5.1, 5.1), 1.0, (0.0, 0.0))
    m1.add("zero", 0.0)
    m1.add("one", 1.0)
    m1.set_basic_layers(m1.layers)
    m2.set_geometry((3.1, 3.1), 1.0, (2.0, 2.0))
    m2.add("one", 1.1)
    m2.add("two", 2.0)
    m2.set_basic_layers(m1.layers)
    m1.add_data_from(m2, True, True, True)
    assert m1.exists("two")
    assert m1.is_inside((3.0, 3.0))
    assert tuple(m1.length) == (6.0, 6.0)
    assert tuple(m1.position) == (0.5, 0.5)
    assert m1.at_position("one", (2, 2)) == pytest.approx(1.1, abs=1e-4)
    assert m1.at_position("one", (-2, -2)) == 1.0
    assert m1.at_position("zero", (0.0, 0.0)) == 0.0


def test_add_data_from_extend_not_aligned():
    m1, m2 = GridMap(), GridMap()
    m1.set_geometry((6.1, 6.1), 1.0, (0.0, 0.0))
    m1.add("nan")
    m1.add("one", 1.0)
    m1.add("zero", 0.0)
    m1.set_basic_layers(m1.layers)
    m2.set_geometry((3.1, 3.1), 1.0, (3.2, 3.2))
    m2.add("nan", 1.0)
    m2.add("one", 1.1)
    m2.add("two", 2.0)
    m2.set_basic_layers(m1.layers)
    m1.add_data_from(m2, True, False, False, ["nan"])
    index = m1.get_index((-2, -2))
    assert not m1.exists("two")
    assert m1.is_inside((4.0, 4.0))
    assert tuple(m1.length) == (8.0, 8.0)
    assert tuple(m1.position) == (1.0, 1.0)
    assert not m1.is_valid(index, "nan")
    assert m1.at_position("one", (0.0, 0.0)) == 1.0
    assert m1.at_position("nan", (3.0, 3.0)) == 1.0


def test_add_data_from_copy_data():
    m1, m2 = GridMap(), GridMap()
    m1.set_geometry((5.1, 5.1), 1.0, (0.0, 0.0))
    m1.add("zero", 0.0)
    m1.add("one")
    m1.set_basic_layers(m1.layers)
    m2.set_geometry((3.1, 3.1), 1.0, (2.0, 2.0))
    m2.add("one", 1.0)
    m2.add("two", 2.0)
    m2.set_basic_layers(m1.layers)
    m1.add_data_from(m2, False, False, True)
    index = m1.get_index((-2, -2))
    assert m1.exists("two")
    assert not m1.is_inside((3.0, 3.0))
    assert tuple(m1.length) == (5.0, 5.0)
    assert tuple(m1.position) == (0.0, 0.0)
    assert m1.at_position("one", (2, 2)) == 1.0
    assert not m1.is_valid(index, "one")
    assert m1.at_position("zero", (0.0, 0.0)) == 0.0


def _types_map():
    m = GridMap(["types"])
    m.set_geometry((3.0, 3.0), 1.0, (0.0, 0.0))
    m["types"][:] = [[0.5, 3.8, 2.0], [2.1, 1.0, 2.0], [1.0, 2.0, 2.0]]
    return m


def test_value_at_position_nearest():
    m = _types_map()
    assert m.at_position("types", (1.35, -0.4)) == float(np.float32(3.8))
    assert m.at_position("types", (-0.3, 0.0)) == 1.0


def test_value_at_position_linear():
    m = _types_map()
    assert m.at_position("types", (-0.5, -1.2), "linear") == 2.0  # near the border: nearest
    assert m.at_position("types", (-0.5, 0.0), "linear") == 1.5
    assert m.at_position("types", (0.69, 0.38), "linear") == pytest.approx(2.19632, abs=1e-6)
    vec = m.at_positions("types", [(-0.5, -1.2), (-0.5, 0.0), (0.69, 0.38)], "linear")
    assert vec.tolist() == pytest.approx([2.0, 1.5, 2.19632], abs=1e-6)


# ---------------------------------------------------------------------------------------------
# Cubic(Convolution)InterpolationTest: analytic worlds, 3 cells away from the edges, |err| < 1e-3

WORLDS = {
    "flat": ((2.0, 2.0), 0.1, lambda x, y: 0.0 * x),
    "rational": ((3.0, 3.0), 0.01, lambda x, y: 7.0 / (1 + (x - 0.4) ** 2 + (y + 1.1) ** 2)),
    "saddle": ((3.0, 3.0), 0.1, lambda x, y: x * x - y * y),
    "second_order": ((3.0, 3.0), 0.1, lambda x, y: -x * x - y * y + 2.0 * x * y + x * x * y * y),
    "sine": (
        (3.0, 3.0),
        0.01,
        lambda x, y: np.cos(1.3 * x) + np.sin(3.1 * y) + np.cos(0.4 * x) + np.sin(2.2 * y),
    ),
    "tanh": ((2.5, 2.5), 0.02, lambda x, y: np.tanh(1.7 * x) + 0.0 * y),
    "gaussian": (
        (3.0, 3.0),
        0.02,
        lambda x, y: (
            2.0 * np.exp(-((x - 0.5) ** 2) / 0.6 - (y + 0.2) ** 2 / 2.0)
            - 1.5 * np.exp(-((x + 1.0) ** 2) / 4.0 - (y - 1.0) ** 2 / 0.4)
        ),
    ),
}


@pytest.mark.parametrize("world", sorted(WORLDS))
@pytest.mark.parametrize("method", ["cubic", "cubic_convolution"])
@pytest.mark.parametrize("moved", [False, True])
def test_cubic_worlds(world, method, moved):
    length, resolution, fn = WORLDS[world]
    m = GridMap(["z"])
    m.set_geometry(length, resolution, (0.0, 0.0))
    if moved:  # same geometry on a wrapped buffer
        m.set_start_index((m.size[0] // 3, m.size[1] // 5))
    x, y = m.cell_positions()
    m["z"][:] = fn(x, y)
    rng = np.random.default_rng(7)
    dim = m.length / 2.0 - 3.0 * resolution
    pts = rng.uniform(-dim, dim, (1000, 2))
    got = m.at_positions("z", pts, method)
    assert np.abs(got - fn(pts[:, 0], pts[:, 1])).max() < 1e-3
