"""Conformance with grid_map_core's GridMapMathTest.cpp.

Every input and expected number below is taken from the C++ library's own unit test of
GridMapMath; the assertions are written against our `gridmap.geometry` API (design.md §3).
Indices are buffer indices, Index(i, j) with i along -x and j along -y.
"""

from __future__ import annotations

import numpy as np
import pytest

from gridmap import geometry as g
from gridmap.geometry import Quadrant

DBL_EPS = float(np.finfo(np.float64).eps)


def _tuple(value):
    return None if value is None else tuple(int(v) for v in value)


# ------------------------------------------------------------------------------------------
# PositionFromIndex


def test_position_from_index_simple():
    length, centre, size = (3.0, 2.0), (-1.0, 2.0), (3, 2)
    expected = {(0, 0): (1.0, 0.5), (1, 0): (0.0, 0.5), (1, 1): (0.0, -0.5), (2, 1): (-1.0, -0.5)}
    for index, offset in expected.items():
        pos = g.get_position_from_index(index, length, centre, 1.0, size)
        assert pos == pytest.approx((offset[0] + centre[0], offset[1] + centre[1]), rel=1e-15)
    assert g.get_position_from_index((3, 1), length, centre, 1.0, size) is None


def test_position_from_index_circular_buffer():
    length, centre, size, start = (0.5, 0.4), (-0.1, 13.4), (5, 4), (3, 1)
    expected = {
        (3, 1): (0.2, 0.15),
        (4, 2): (0.1, 0.05),
        (2, 0): (-0.2, -0.15),
        (0, 0): (0.0, -0.15),
        (4, 3): (0.1, -0.05),
    }
    for index, offset in expected.items():
        pos = g.get_position_from_index(index, length, centre, 0.1, size, start)
        # EXPECT_DOUBLE_EQ is 4 ulps; 0.1-steps are not exact, so allow a few ulps of 13.4
        assert pos[0] == pytest.approx(offset[0] + centre[0], abs=1e-14)
        assert pos[1] == pytest.approx(offset[1] + centre[1], abs=1e-14)
    assert g.get_position_from_index((5, 3), length, centre, 0.1, size, start) is None


# ------------------------------------------------------------------------------------------
# IndexFromPosition


def test_index_from_position_simple():
    length, centre, size = (3.0, 2.0), (-12.4, -7.1), (3, 2)
    cases = [
        ((1.0, 0.5), (0, 0)),
        ((-1.0, -0.5), (2, 1)),
        ((0.6, 0.1), (0, 0)),
        ((0.4, -0.1), (1, 1)),
        ((0.4, 0.1), (1, 0)),
    ]
    for offset, index in cases:
        p = (offset[0] + centre[0], offset[1] + centre[1])
        assert _tuple(g.get_index_from_position(p, length, centre, 1.0, size)) == index
    outside = (4.0 + centre[0], 0.5 + centre[1])
    assert g.get_index_from_position(outside, length, centre, 1.0, size) is None


def test_index_from_position_edge_cases():
    length, centre, size = (3.0, 2.0), (0.0, 0.0), (3, 2)
    assert _tuple(g.get_index_from_position((0.0, DBL_EPS), length, centre, 1.0, size)) == (1, 0)
    p = (0.5 - DBL_EPS, -DBL_EPS)
    assert _tuple(g.get_index_from_position(p, length, centre, 1.0, size)) == (1, 1)
    p = (-0.5 - DBL_EPS, -DBL_EPS)
    assert _tuple(g.get_index_from_position(p, length, centre, 1.0, size)) == (2, 1)
    assert g.get_index_from_position((-1.5, 1.0), length, centre, 1.0, size) is None


def test_index_from_position_circular_buffer():
    length, centre, size, start = (0.5, 0.4), (0.4, -0.9), (5, 4), (3, 1)
    p = (0.2 + centre[0], 0.15 + centre[1])
    assert _tuple(g.get_index_from_position(p, length, centre, 0.1, size, start)) == (3, 1)
    p = (0.03 + centre[0], -0.17 + centre[1])
    assert _tuple(g.get_index_from_position(p, length, centre, 0.1, size, start)) == (0, 0)


# ------------------------------------------------------------------------------------------
# checkIfPositionWithinMap


def test_position_within_map_inside():
    length, centre = (50.0, 25.0), (11.4, 0.0)
    for off in [(0.0, 0.0), (5.0, 5.0), (20.0, 10.0), (20.0, -10.0), (-20.0, 10.0), (-20.0, -10.0)]:
        p = (off[0] + centre[0], off[1] + centre[1])
        assert g.check_if_position_within_map(p, length, centre) is True


def test_position_within_map_outside():
    length, centre = (10.0, 5.0), (-3.0, 145.2)
    for off in [(5.5, 0.0), (-5.5, 0.0), (-5.5, 3.0), (-5.5, -3.0), (3.0, 3.0)]:
        p = (off[0] + centre[0], off[1] + centre[1])
        assert g.check_if_position_within_map(p, length, centre) is False


@pytest.mark.parametrize(
    ("point", "inside"),
    [
        # corner A (max x, max y): inside, both max edges belong to the map
        ((1.0, 1.5), True),
        ((1.0 + DBL_EPS, 1.5), False),
        ((1.0 - DBL_EPS, 1.5), True),
        ((1.0, 1.5 + DBL_EPS), False),
        ((1.0, 1.5 - DBL_EPS), True),
        # corner B (max x, min y): the min-y edge is outside
        ((1.0, -1.5), False),
        ((1.0 + DBL_EPS, -1.5), False),
        ((1.0 - DBL_EPS, -1.5), False),
        ((1.0, -1.5 + DBL_EPS), False),
        ((1.0, -1.5 - DBL_EPS), False),
        # corner C (min x, max y)
        ((-1.0, 1.5), False),
        ((-1.0 + DBL_EPS, 1.5), True),
        ((-1.0 - DBL_EPS, 1.5), False),
        ((-1.0, 1.5 + DBL_EPS), False),
        ((-1.0, 1.5 - DBL_EPS), False),
        # corner D (min x, min y)
        ((-1.0, -1.5), False),
        ((-1.0 + DBL_EPS, -1.5), False),
        ((-1.0 - DBL_EPS, -1.5), False),
        ((-1.0, -1.5 + DBL_EPS), False),
        ((-1.0, -1.5 - DBL_EPS), False),
        # further points from the C++ test
        ((1.0 + DBL_EPS, 1.0), False),
        (((2.0 + DBL_EPS) / 2.0, 1.0), True),
        ((0.5, -1.5 - 2.0 * DBL_EPS), False),
        ((-0.5, (3.0 + DBL_EPS) / 2.0), True),
    ],
)
def test_position_within_map_edge_cases(point, inside):
    assert g.check_if_position_within_map(point, (2.0, 3.0), (0.0, 0.0)) is inside


# ------------------------------------------------------------------------------------------
# index / position shifts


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
    assert _tuple(g.get_index_shift_from_position_shift(shift, resolution)) == expected


@pytest.mark.parametrize(
    ("shift", "expected"),
    [((0, 0), (0.0, 0.0)), ((1, -1), (-0.3, 0.3)), ((2, 1), (-0.6, -0.3))],
)
def test_position_shift_from_index_shift(shift, expected):
    got = g.get_position_shift_from_index_shift(shift, 0.3)
    assert got == pytest.approx(expected, rel=1e-15, abs=0.0)


# ------------------------------------------------------------------------------------------
# index range helpers


@pytest.mark.parametrize(
    ("index", "inside"),
    [
        ((0, 0), True),
        ((9, 14), True),
        ((10, 5), False),
        ((5, 300), False),
        ((-1, 0), False),
        ((0, -300), False),
    ],
)
def test_check_if_index_in_range(index, inside):
    assert g.check_if_index_in_range(index, (10, 15)) is inside


@pytest.mark.parametrize(
    ("index", "expected"), [(0, 0), (1, 1), (-1, 0), (9, 9), (10, 9), (35, 9), (-19, 0)]
)
def test_bound_index_to_range(index, expected):
    assert g.bound_index_to_range(index, 10) == expected


@pytest.mark.parametrize(
    ("index", "expected"),
    [(0, 0), (1, 1), (-1, 9), (9, 9), (10, 0), (11, 1), (35, 5), (-9, 1), (-19, 1)],
)
def test_wrap_index_to_range(index, expected):
    assert g.wrap_index_to_range(index, 10) == expected


def test_wrap_index_to_range_negative_multiple_is_zero():
    # Our documented divergence (docs/divergences.md, core): grid_map versions that compute
    # index += ((-index / size) + 1) * size map -size to size; we wrap it to 0 (plain modulo).
    assert g.wrap_index_to_range(-10, 10) == 0
    assert g.wrap_index_to_range(-20, 10) == 0


# ------------------------------------------------------------------------------------------
# boundPositionToRange

_BOUND_EPS = 11.0 * DBL_EPS


def _check_bounded(got, target, scale, upper):
    assert abs(got - target) <= scale * _BOUND_EPS
    if upper:
        assert got <= target
    else:
        assert got >= target


@pytest.mark.parametrize(
    ("start", "target", "scale", "upper"),
    [
        ((15.0, 5.0), (15.0, 5.0), (15.0, 5.0), (True, True)),
        ((-15.0, -5.0), (-15.0, -5.0), (15.0, 5.0), (False, False)),
        ((16.0, 6.0), (15.0, 5.0), (16.0, 6.0), (True, True)),
        ((-16.0, -6.0), (-15.0, -5.0), (16.0, 6.0), (False, False)),
        ((1e6, 1e6), (15.0, 5.0), (1e6, 1e6), (True, True)),
        ((-1e6, -1e6), (-15.0, -5.0), (1e6, 1e6), (False, False)),
    ],
)
def test_bound_position_to_range_simple(start, target, scale, upper):
    got = g.bound_position_to_range(start, (30.0, 10.0), (0.0, 0.0))
    for axis in (0, 1):
        _check_bounded(got[axis], target[axis], scale[axis], upper[axis])


def test_bound_position_to_range_centre_unchanged():
    assert tuple(g.bound_position_to_range((0.0, 0.0), (30.0, 10.0), (0.0, 0.0))) == (0.0, 0.0)
    assert tuple(g.bound_position_to_range((0.0, 0.0), (30.0, 10.0), (1.0, 2.0))) == (0.0, 0.0)


@pytest.mark.parametrize(
    ("start", "target", "scale", "upper"),
    [
        ((16.0, 7.0), (16.0, 7.0), (16.0, 7.0), (True, True)),
        ((-14.0, -3.0), (-14.0, -3.0), (14.0, 3.0), (False, False)),
        ((17.0, 8.0), (16.0, 7.0), (17.0, 8.0), (True, True)),
        ((-15.0, -4.0), (-14.0, -3.0), (15.0, 4.0), (False, False)),
        ((1e6, 1e6), (16.0, 7.0), (1e6, 1e6), (True, True)),
        ((-1e6, -1e6), (-14.0, -3.0), (1e6, 1e6), (False, False)),
    ],
)
def test_bound_position_to_range_offset_map(start, target, scale, upper):
    got = g.bound_position_to_range(start, (30.0, 10.0), (1.0, 2.0))
    for axis in (0, 1):
        _check_bounded(got[axis], target[axis], scale[axis], upper[axis])


# ------------------------------------------------------------------------------------------
# getSubmapInformation


def _submap(position, length, start=(0, 0)):
    info = g.get_submap_information(position, length, (5.0, 4.0), (0.0, 0.0), 1.0, (5, 4), start)
    assert info is not None
    return info


def test_submap_information_simple():
    info = _submap((0.0, 0.5), (0.9, 2.9))
    assert _tuple(info.top_left_index) == (2, 0)
    assert _tuple(info.size) == (1, 3)
    assert tuple(info.position) == pytest.approx((0.0, 0.5), abs=1e-15)
    assert tuple(info.length) == pytest.approx((1.0, 3.0), abs=1e-15)
    assert _tuple(info.requested_index_in_submap) == (0, 1)


def test_submap_information_zero_length():
    info = _submap((-1.0, -0.5), (0.0, 0.0))
    assert _tuple(info.top_left_index) == (3, 2)
    assert _tuple(info.size) == (1, 1)
    assert tuple(info.position) == pytest.approx((-1.0, -0.5), abs=1e-15)
    assert tuple(info.length) == pytest.approx((1.0, 1.0), abs=1e-15)
    assert _tuple(info.requested_index_in_submap) == (0, 0)


def test_submap_information_exceeding_boundaries():
    info = _submap((2.0, 1.5), (2.9, 2.9))
    assert _tuple(info.top_left_index) == (0, 0)
    assert _tuple(info.size) == (2, 2)
    assert tuple(info.position) == pytest.approx((1.5, 1.0), abs=1e-15)
    assert tuple(info.length) == pytest.approx((2.0, 2.0), abs=1e-15)
    assert _tuple(info.requested_index_in_submap) == (0, 0)

    info = _submap((0.0, 0.0), (1e6, 1e6))
    assert _tuple(info.top_left_index) == (0, 0)
    assert _tuple(info.size) == (5, 4)
    assert tuple(info.position) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert tuple(info.length) == pytest.approx((5.0, 4.0), abs=1e-12)
    assert int(info.requested_index_in_submap[0]) == 2
    assert 1 <= int(info.requested_index_in_submap[1]) <= 2


def test_submap_information_circular_buffer():
    start = (2, 1)
    info = _submap((0.0, 0.5), (0.9, 2.9), start)
    assert _tuple(info.top_left_index) == (4, 1)
    assert _tuple(info.size) == (1, 3)
    assert tuple(info.position) == pytest.approx((0.0, 0.5), abs=1e-15)
    assert tuple(info.length) == pytest.approx((1.0, 3.0), abs=1e-15)
    assert _tuple(info.requested_index_in_submap) == (0, 1)

    info = _submap((2.0, 1.5), (2.9, 2.9), start)
    assert _tuple(info.top_left_index) == (2, 1)
    assert _tuple(info.size) == (2, 2)
    assert tuple(info.position) == pytest.approx((1.5, 1.0), abs=1e-15)
    assert tuple(info.length) == pytest.approx((2.0, 2.0), abs=1e-15)
    assert _tuple(info.requested_index_in_submap) == (0, 0)

    info = _submap((0.0, 0.0), (1e6, 1e6), start)
    assert _tuple(info.top_left_index) == (2, 1)
    assert _tuple(info.size) == (5, 4)
    assert tuple(info.position) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert tuple(info.length) == pytest.approx((5.0, 4.0), abs=1e-12)
    assert int(info.requested_index_in_submap[0]) == 2
    assert 1 <= int(info.requested_index_in_submap[1]) <= 2


def test_submap_information_debug1():
    info = g.get_submap_information(
        (-7.44, -3.42), (0.12, 0.12), (4.98, 4.98), (-4.98, -5.76), 0.06, (83, 83), (0, 13)
    )
    assert info is not None
    assert _tuple(info.size) == (2, 3)
    assert tuple(info.length) == pytest.approx((0.12, 0.18), rel=1e-14)


def test_submap_information_debug2():
    info = g.get_submap_information(
        (0.24, -26.82),
        (0.624614, 0.462276),
        (4.98, 4.98),
        (2.46, -25.26),
        0.06,
        (83, 83),
        (42, 6),
    )
    assert info is not None
    assert info.size[0] > 0 and info.size[1] > 0
    assert info.length[0] > 0.0 and info.length[1] > 0.0


# ------------------------------------------------------------------------------------------
# getBufferRegionsForSubmap


def _regions(index, size, start=(0, 0)):
    regions = g.get_buffer_regions_for_submap(index, size, (5, 4), start)
    if regions is None:
        return None
    return [(r.quadrant, _tuple(r.start_index), _tuple(r.size)) for r in regions]


def test_buffer_regions_trivial():
    assert _regions((0, 0), (0, 0)) == [(Quadrant.TOP_LEFT, (0, 0), (0, 0))]
    assert _regions((0, 0), (0, 7)) is None
    assert _regions((0, 0), (6, 7)) is None


def test_buffer_regions_simple():
    assert _regions((1, 2), (3, 2)) == [(Quadrant.TOP_LEFT, (1, 2), (3, 2))]


def test_buffer_regions_circular_buffer():
    start = (3, 1)
    assert _regions((3, 1), (2, 3), start) == [(Quadrant.TOP_LEFT, (3, 1), (2, 3))]
    assert _regions((4, 1), (2, 3), start) == [
        (Quadrant.TOP_LEFT, (4, 1), (1, 3)),
        (Quadrant.BOTTOM_LEFT, (0, 1), (1, 3)),
    ]
    assert _regions((1, 0), (2, 1), start) == [(Quadrant.BOTTOM_RIGHT, (1, 0), (2, 1))]
    assert _regions((3, 1), (5, 4), start) == [
        (Quadrant.TOP_LEFT, (3, 1), (2, 3)),
        (Quadrant.TOP_RIGHT, (3, 0), (2, 1)),
        (Quadrant.BOTTOM_LEFT, (0, 1), (3, 3)),
        (Quadrant.BOTTOM_RIGHT, (0, 0), (3, 1)),
    ]


# ------------------------------------------------------------------------------------------
# incrementIndex / incrementIndexForSubmap


def _walk(index, size, start=(0, 0), steps=1):
    for _ in range(steps):
        index = g.increment_index(index, size, start)
        assert index is not None
    return _tuple(index)


def test_increment_index_simple():
    size = (4, 3)
    index = (0, 0)
    for expected in [(0, 1), (0, 2), (1, 0), (1, 1)]:
        index = _walk(index, size)
        assert index == expected
    index = _walk(index, size, steps=6)
    assert index == (3, 1)
    index = _walk(index, size)
    assert index == (3, 2)
    assert g.increment_index(index, size) is None


def test_increment_index_circular_buffer():
    size, start = (4, 3), (2, 1)
    index = start
    expected = [(2, 2), (2, 0), (3, 1), (3, 2), (3, 0), (0, 1), (0, 2), (0, 0), (1, 1), (1, 2)]
    expected += [(1, 0)]
    for cell in expected:
        index = _walk(index, size, start)
        assert index == cell
    assert g.increment_index(index, size, start) is None


def _submap_step(submap_index, top_left, start=(0, 0)):
    out = g.increment_index_for_submap(submap_index, top_left, (2, 4), (8, 5), start)
    if out is None:
        return None
    return _tuple(out[0]), _tuple(out[1])


def test_increment_index_for_submap_simple():
    top_left = (3, 1)
    sub = (0, 0)
    steps = [((0, 1), (3, 2)), ((0, 2), (3, 3)), ((0, 3), (3, 4)), ((1, 0), (4, 1))]
    for exp_sub, exp_index in steps:
        sub, index = _submap_step(sub, top_left)
        assert (sub, index) == (exp_sub, exp_index)
    assert _submap_step((1, 2), top_left) == ((1, 3), (4, 4))
    assert _submap_step((1, 3), top_left) is None
    assert _submap_step((2, 0), top_left) is None


def test_increment_index_for_submap_circular_buffer():
    top_left, start = (6, 3), (3, 2)
    sub = (0, 0)
    steps = [((0, 1), (6, 4)), ((0, 2), (6, 0)), ((0, 3), (6, 1)), ((1, 0), (7, 3))]
    for exp_sub, exp_index in steps:
        sub, index = _submap_step(sub, top_left, start)
        assert (sub, index) == (exp_sub, exp_index)
    assert _submap_step((1, 2), top_left, start) == ((1, 3), (7, 1))
    assert _submap_step((1, 3), top_left, start) is None
    assert _submap_step((2, 0), top_left, start) is None


# ------------------------------------------------------------------------------------------
# getIndexFromLinearIndex


@pytest.mark.parametrize(
    ("linear", "row_major", "expected"),
    [
        (0, False, (0, 0)),
        (1, False, (1, 0)),
        (1, True, (0, 1)),
        (2, False, (2, 0)),
        (8, False, (0, 1)),
        (39, False, (7, 4)),
    ],
)
def test_index_from_linear_index(linear, row_major, expected):
    assert _tuple(g.get_index_from_linear_index(linear, (8, 5), row_major)) == expected
