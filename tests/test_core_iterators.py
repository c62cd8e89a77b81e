"""Iterators: hand-computed orders, brute-force masks on plain and moved maps, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gridmap.grid_map import GridMap
from gridmap.iterators import (
    CircleIterator,
    EllipseIterator,
    GridMapIterator,
    LineIterator,
    PolygonIterator,
    SlidingWindowIterator,
    SpiralIterator,
    SubmapIterator,
    _ring_offsets,
)
from gridmap.polygon import Polygon


def make_map(length, resolution, position=(0.0, 0.0), layers=("a",)) -> GridMap:
    m = GridMap(list(layers))
    m.set_geometry(length, resolution, position)
    return m


def all_cells(m: GridMap) -> list[tuple[int, int]]:
    n0, n1 = m.size
    return [(i, j) for i in range(n0) for j in range(n1)]


def brute_force_mask(m: GridMap, inside) -> np.ndarray:
    """Reference: the predicate at every cell centre, read one by one from the map."""
    mask = np.zeros(tuple(m.size), dtype=bool)
    for idx in all_cells(m):
        mask[idx] = inside(m.get_position(idx))
    return mask


def unwrapped_order(m: GridMap, mask: np.ndarray) -> list[tuple[int, int]]:
    """The cells of ``mask`` row by row in unwrapped order (grid_map's submap walk)."""
    size = m.size
    start = m.start_index
    cells = [tuple(int(v) for v in c) for c in np.argwhere(mask)]
    return sorted(cells, key=lambda c: tuple((np.array(c) - start) % size))


def check_consistent(iterator, m: GridMap) -> None:
    """indices() = iteration order, twice; mask() = the same set."""
    first = list(iterator)
    assert first == list(iterator)
    idx = iterator.indices()
    assert idx.dtype.kind == "i" and idx.shape == (len(first), 2)
    assert [tuple(r) for r in idx.tolist()] == first
    assert all(isinstance(v, int) for cell in first for v in cell)
    mask = iterator.mask()
    assert mask.shape == tuple(m.size) and mask.dtype == bool
    assert mask.sum() == len(set(first))
    assert all(mask[c] for c in first)


def check_region(iterator, m: GridMap, ref: np.ndarray) -> None:
    """The iterator's cells are the brute-force mask ``ref``, walked in unwrapped row order."""
    np.testing.assert_array_equal(iterator.mask(), ref)
    assert list(iterator) == unwrapped_order(m, ref)
    check_consistent(iterator, m)


# ------------------------------------------------------------------------- whole map, submap


def test_grid_map_iterator_is_column_major_storage_order() -> None:
    m = make_map((0.3, 0.2), 0.1)  # 3 × 2 cells
    expected = [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
    assert list(GridMapIterator(m)) == expected
    m.move((0.1, 0.0))  # storage order does not depend on the start index
    assert list(GridMapIterator(m)) == expected
    assert GridMapIterator(m).mask().all()


def test_submap_iterator_row_by_row_in_unwrapped_order() -> None:
    m = make_map((0.4, 0.4), 0.1)
    assert list(SubmapIterator(m, (1, 1), (2, 3))) == [
        (1, 1), (1, 2), (1, 3), (2, 1), (2, 2), (2, 3),
    ]  # fmt: skip
    m.set_start_index((3, 2))
    # buffer (3, 2) is unwrapped (0, 0); the 2 × 3 submap wraps in both directions
    assert list(SubmapIterator(m, (3, 2), (2, 3))) == [
        (3, 2), (3, 3), (3, 0), (0, 2), (0, 3), (0, 0),
    ]  # fmt: skip
    check_consistent(SubmapIterator(m, (3, 2), (2, 3)), m)
    assert list(SubmapIterator(m, (0, 0), (0, 2))) == []


def test_submap_past_the_last_row_continues_at_the_first() -> None:
    m = make_map((0.4, 0.3), 0.1)  # 4 × 3
    # as grid_map: unwrapped rows 3, 0 — e.g. a full-width region returned by move()
    assert list(SubmapIterator(m, (3, 1), (2, 3))) == [
        (3, 1), (3, 2), (3, 0), (0, 1), (0, 2), (0, 0),
    ]  # fmt: skip
    m.move((0.1, 0.1))  # start index (3, 2); clears one row and one column
    regions = m.move((0.25, 0.2))
    assert regions
    for region in regions:
        it = SubmapIterator.from_buffer_region(m, region)
        assert len(it) == int(np.prod(region.size))
        expected = np.zeros(tuple(m.size), dtype=bool)
        expected[region.slices()] = True
        np.testing.assert_array_equal(it.mask(), expected)
        check_consistent(it, m)


def test_submap_bad_input() -> None:
    m = make_map((0.4, 0.4), 0.1)
    with pytest.raises(ValueError, match="outside the map"):
        SubmapIterator(m, (4, 0), (1, 1))
    with pytest.raises(ValueError, match="size must be between"):
        SubmapIterator(m, (2, 2), (5, 1))
    with pytest.raises(ValueError, match="size must be between"):
        SubmapIterator(m, (0, 0), (-1, 1))
    with pytest.raises(ValueError, match="no geometry"):
        SubmapIterator(GridMap(), (0, 0), (1, 1))
    for bad in [("a", "b"), (1.5, 2), (float("nan"), 1), None, (1, 2, 3)]:
        with pytest.raises(ValueError, match="start_index must be a pair of integers"):
            SubmapIterator(m, bad, (1, 1))


# ------------------------------------------------------------------------- circle


def test_circle_on_3x3_map() -> None:
    m = make_map((0.3, 0.3), 0.1)  # cell centres at −0.1, 0, 0.1
    # r = 0.12: the centre and its four neighbours (0.1 away), not the corners (0.141)
    assert list(CircleIterator(m, (0.0, 0.0), 0.12)) == [(0, 1), (1, 0), (1, 1), (1, 2), (2, 1)]
    assert len(CircleIterator(m, (0.0, 0.0), 0.15)) == 9
    assert list(CircleIterator(m, (0.0, 0.0), 0.05)) == [(1, 1)]
    assert list(CircleIterator(m, (0.1, 0.1), 0.05)) == [(0, 0)]  # top-left cell = max x, y
    assert list(CircleIterator(m, (5.0, 5.0), 1.0)) == []  # far outside


def test_circle_bad_input() -> None:
    m = make_map((0.3, 0.3), 0.1)
    with pytest.raises(ValueError, match="radius must not be negative"):
        CircleIterator(m, (0, 0), -0.1)
    with pytest.raises(ValueError, match="center"):
        CircleIterator(m, (0, float("nan")), 0.1)
    with pytest.raises(ValueError, match="center"):
        CircleIterator(m, (0, 0, 0), 0.1)


# ------------------------------------------------------------------------- ellipse


def test_ellipse_hand_computed_and_rotation() -> None:
    m = make_map((0.5, 0.5), 0.1)  # centres at −0.2 … 0.2
    # 0.45 × 0.25 axes: reach ±0.225 along x, ±0.125 along y
    cells = list(EllipseIterator(m, (0.0, 0.0), (0.45, 0.25)))
    assert cells == [(0, 2), (1, 1), (1, 2), (1, 3), (2, 1), (2, 2), (2, 3), (3, 1), (3, 2),
                     (3, 3), (4, 2)]  # fmt: skip
    rotated = EllipseIterator(m, (0.0, 0.0), (0.45, 0.25), math.pi / 2)
    assert sorted(rotated) == sorted((j, i) for i, j in cells)


def test_ellipse_bounding_box_is_tight() -> None:
    m = make_map((2.0, 2.0), 0.1)
    it = EllipseIterator(m, (0.02, 0.03), (0.6, 0.2))
    # semi-axes 0.3 × 0.1 → 7 × 3 cells (grid_map's box would span ±0.6 × ±0.2: 13 × 5)
    assert it.submap_size.tolist() == [7, 3]
    assert it.mask().sum() == len(it)


def test_ellipse_bad_input() -> None:
    m = make_map((1.0, 1.0), 0.1)
    with pytest.raises(ValueError, match="length must be positive"):
        EllipseIterator(m, (0, 0), (0.5, -0.1))
    with pytest.raises(ValueError, match="rotation"):
        EllipseIterator(m, (0, 0), (0.5, 0.1), float("inf"))


# ------------------------------------------------------------------------- polygon


def test_polygon_hand_computed() -> None:
    m = make_map((0.4, 0.4), 0.1)  # centres at ±0.05, ±0.15
    triangle = Polygon([(0.2, 0.2), (-0.2, 0.2), (0.2, -0.2)])  # x + y ≥ 0 half of the map
    # centres with x + y > 0 are inside; on the diagonal the crossing rule decides
    cells = list(PolygonIterator(m, triangle))
    expected = [idx for idx in all_cells(m) if triangle.is_inside(m.get_position(idx))]
    assert cells == expected
    assert (0, 0) in cells and (3, 3) not in cells
    assert {(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (2, 0)} <= set(cells)


def test_polygon_bad_input() -> None:
    m = make_map((0.4, 0.4), 0.1)
    with pytest.raises(ValueError, match="at least 3 vertices"):
        PolygonIterator(m, Polygon([(0, 0), (0.1, 0.1)]))
    with pytest.raises(ValueError, match="at least 3 vertices"):
        PolygonIterator(m, Polygon())


# ------------------------------------------------------------------------- line


def reference_bresenham(start, end) -> list[tuple[int, int]]:
    """grid_map's LineIterator loop, written out plainly (unwrapped indices)."""
    index = list(start)
    delta = [abs(end[0] - start[0]), abs(end[1] - start[1])]
    inc1 = [1 if end[k] >= start[k] else -1 for k in range(2)]
    inc2 = list(inc1)
    if delta[0] >= delta[1]:
        inc1[0] = 0
        inc2[1] = 0
        den, num, add, n = delta[0], delta[0] // 2, delta[1], delta[0] + 1
    else:
        inc2[0] = 0
        inc1[1] = 0
        den, num, add, n = delta[1], delta[1] // 2, delta[0], delta[1] + 1
    cells = []
    for _ in range(n):
        cells.append(tuple(index))
        num += add
        if num >= den:
            num -= den
            index = [index[0] + inc1[0], index[1] + inc1[1]]
        index = [index[0] + inc2[0], index[1] + inc2[1]]
    return cells


def test_known_bresenham_line() -> None:
    m = make_map((0.6, 0.3), 0.1)  # 6 × 3
    cells = list(LineIterator.from_indices(m, (0, 0), (5, 2)))
    assert cells == [(0, 0), (1, 0), (2, 1), (3, 1), (4, 2), (5, 2)]
    back = list(LineIterator.from_indices(m, (5, 2), (0, 0)))
    assert back == [(5, 2), (4, 2), (3, 1), (2, 1), (1, 0), (0, 0)]
    steep = list(LineIterator.from_indices(m, (0, 0), (1, 2)))
    assert steep == [(0, 0), (1, 1), (1, 2)]  # numerator 1 + 1 reaches 2 at once
    assert list(LineIterator.from_indices(m, (3, 1), (3, 1))) == [(3, 1)]


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_line_from_indices_matches_reference_loop(data) -> None:
    n0, n1 = data.draw(st.integers(1, 12)), data.draw(st.integers(1, 12))
    m = make_map((n0 * 0.1, n1 * 0.1), 0.1)
    m.set_start_index((data.draw(st.integers(0, n0 - 1)), data.draw(st.integers(0, n1 - 1))))
    cell = st.tuples(st.integers(0, n0 - 1), st.integers(0, n1 - 1))
    a, b = data.draw(cell), data.draw(cell)
    it = LineIterator.from_indices(m, a, b)
    start, size = m.start_index, m.size
    ua = tuple((np.array(a) - start) % size)
    ub = tuple((np.array(b) - start) % size)
    expected = [tuple(int(v) for v in (np.array(c) + start) % size)
                for c in reference_bresenham(ua, ub)]  # fmt: skip
    assert list(it) == expected
    assert expected[0] == a and expected[-1] == b
    check_consistent(it, m)


def test_line_from_positions_inside_and_clipped() -> None:
    m = make_map((1.0, 1.0), 0.1)
    it = LineIterator(m, (0.43, 0.21), (-0.32, -0.41))
    cells = list(it)
    assert cells[0] == tuple(m.get_index((0.43, 0.21)))
    assert cells[-1] == tuple(m.get_index((-0.32, -0.41)))
    # from far outside along the x axis: clipped to the map edge cells
    clipped = list(LineIterator(m, (3.0, 0.05), (-3.0, 0.05)))
    assert clipped[0] == (0, 4) and clipped[-1] == (9, 4) and len(clipped) == 10


def test_line_missing_the_map_raises() -> None:
    m = make_map((1.0, 1.0), 0.1)
    with pytest.raises(ValueError, match="does not cross the map"):
        LineIterator(m, (2.0, 2.0), (3.0, 1.0))
    with pytest.raises(ValueError, match="does not cross the map"):
        LineIterator(m, (2.0, 2.0), (2.0, 2.0))
    with pytest.raises(ValueError, match="end_index"):
        LineIterator.from_indices(m, (0, 0), (10, 0))


# ------------------------------------------------------------------------- spiral


def test_spiral_ring_order_on_small_map() -> None:
    m = make_map((5.0, 5.0), 1.0)  # centre cell (2, 2)
    # one ring, tested against r = 1: the four neighbours, in reverse build order
    assert list(SpiralIterator(m, (0.0, 0.0), 1.0)) == [(2, 2), (2, 1), (1, 2), (2, 3), (3, 2)]
    # r = 1.5: ring 1 now also has the diagonals (√2 ≤ 1.5)
    assert list(SpiralIterator(m, (0.0, 0.0), 1.5)) == [
        (2, 2), (3, 1), (2, 1), (1, 1), (1, 2), (1, 3), (2, 3), (3, 3), (3, 2),
    ]  # fmt: skip
    # r = 0: only the centre cell
    assert list(SpiralIterator(m, (0.0, 0.0), 0.0)) == [(2, 2)]


def test_spiral_ring_shape() -> None:
    assert _ring_offsets(1).tolist() == [
        [1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1],
    ]  # fmt: skip
    for d in range(1, 30):
        ring = _ring_offsets(d)
        assert len({tuple(p) for p in ring.tolist()}) == len(ring)  # no repeats
        steps = np.abs(np.diff(np.vstack([ring, ring[:1]]), axis=0))
        assert steps.max() == 1  # a closed 8-connected walk
        for p in ([d, 0], [0, d], [-d, 0], [0, -d]):
            assert p in ring.tolist()


def test_spiral_covers_the_disc_and_clips_at_the_edge() -> None:
    m = make_map((2.0, 2.0), 0.1)
    it = SpiralIterator(m, (0.93, -0.4), 0.35)
    cells = list(it)
    assert len(set(cells)) == len(cells)
    disc = brute_force_mask(m, lambda p: (p[0] - 0.93) ** 2 + (p[1] + 0.4) ** 2 <= 0.35**2)
    assert disc[it.mask()].sum() == disc.sum()  # every cell within the radius is visited
    check_consistent(it, m)


def test_spiral_on_moved_map_equals_unmoved() -> None:
    plain = make_map((1.0, 1.2), 0.1, (0.3, 0.0))
    moved = make_map((1.0, 1.2), 0.1, (0.0, 0.0))
    moved.move((0.3, 0.0))  # same geometry, start index (7, 0)
    assert moved.start_index.tolist() != [0, 0]
    for center, radius in (((0.72, 0.13), 0.25), ((0.06, -0.47), 0.4), ((0.33, 0.02), 0.6)):
        a = [tuple(plain.get_position(c)) for c in SpiralIterator(plain, center, radius)]
        b = [tuple(moved.get_position(c)) for c in SpiralIterator(moved, center, radius)]
        np.testing.assert_allclose(a, b)


def test_spiral_bad_input() -> None:
    m = make_map((1.0, 1.0), 0.1)
    with pytest.raises(ValueError, match="radius must not be negative"):
        SpiralIterator(m, (0, 0), -1.0)


# ------------------------------------------------------------------------- properties

resolutions = st.sampled_from([0.1, 0.25, 0.05, 1.0, 0.3])


@st.composite
def maps(draw) -> GridMap:
    """Small maps, often moved (non-default start index)."""
    r = draw(resolutions)
    n0, n1 = draw(st.integers(1, 14)), draw(st.integers(1, 14))
    position = (draw(st.integers(-8, 8)) * r * 0.5, draw(st.integers(-8, 8)) * r * 0.5)
    m = make_map((n0 * r, n1 * r), r, position)
    if draw(st.booleans()):
        shift = (draw(st.integers(-n0, n0)) * r, draw(st.integers(-n1, n1)) * r)
        m.move((position[0] + shift[0], position[1] + shift[1]))
    return m


def coordinate_near(m: GridMap, draw, axis: int) -> float:
    """A coordinate in or a little beyond the map, often on a half-cell grid (ties)."""
    half = float(m.length[axis]) / 2 + float(m.resolution)
    centre = float(m.position[axis])
    if draw(st.booleans()):
        k = draw(st.integers(-40, 40))
        return centre + max(-half, min(half, k * m.resolution / 2))
    return draw(st.floats(centre - half, centre + half, allow_nan=False))


regions_settings = settings(
    max_examples=70, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)


@regions_settings
@given(st.data())
def test_circle_mask_equals_brute_force(data) -> None:
    m = data.draw(maps())
    c = (coordinate_near(m, data.draw, 0), coordinate_near(m, data.draw, 1))
    r = data.draw(st.one_of(
        st.floats(0.0, float(m.length.max()), allow_nan=False),
        st.integers(0, 12).map(lambda k: k * m.resolution / 2),
    ))  # fmt: skip
    it = CircleIterator(m, c, r)
    ref = brute_force_mask(m, lambda p: (p[0] - c[0]) ** 2 + (p[1] - c[1]) ** 2 <= r * r)
    check_region(it, m, ref)


@regions_settings
@given(st.data())
def test_ellipse_mask_equals_brute_force(data) -> None:
    m = data.draw(maps())
    c = (coordinate_near(m, data.draw, 0), coordinate_near(m, data.draw, 1))
    size = float(m.length.max())
    length = (data.draw(st.floats(0.01, size)), data.draw(st.floats(0.01, size)))
    rotation = data.draw(st.floats(-4.0, 4.0))
    it = EllipseIterator(m, c, length, rotation)
    cos, sin = math.cos(rotation), math.sin(rotation)
    a2, b2 = (0.5 * length[0]) ** 2, (0.5 * length[1]) ** 2

    def inside(p) -> bool:
        dx, dy = p[0] - c[0], p[1] - c[1]
        u = cos * dx + sin * dy
        v = sin * dx - cos * dy
        return u * u / a2 + v * v / b2 <= 1.0

    ref = brute_force_mask(m, inside)
    check_region(it, m, ref)


@regions_settings
@given(st.data())
def test_polygon_mask_equals_brute_force(data) -> None:
    m = data.draw(maps())
    n = data.draw(st.integers(3, 9))
    vertices = [
        (coordinate_near(m, data.draw, 0), coordinate_near(m, data.draw, 1)) for _ in range(n)
    ]
    poly = Polygon(vertices)
    it = PolygonIterator(m, poly)
    ref = brute_force_mask(m, poly.is_inside)
    check_region(it, m, ref)


@regions_settings
@given(st.data())
def test_submap_iterator_equals_brute_force(data) -> None:
    m = data.draw(maps())
    n0, n1 = (int(v) for v in m.size)
    u0, u1 = data.draw(st.integers(0, n0 - 1)), data.draw(st.integers(0, n1 - 1))
    s0, s1 = data.draw(st.integers(0, n0)), data.draw(st.integers(0, n1))
    start = tuple(int(v) for v in (np.array((u0, u1)) + m.start_index) % m.size)
    it = SubmapIterator(m, start, (s0, s1))
    expected = [  # past the last unwrapped row/column the submap continues at the first
        tuple(int(v) for v in (np.array((u0 + a, u1 + b)) + m.start_index) % m.size)
        for a in range(s0)
        for b in range(s1)
    ]
    assert list(it) == expected
    check_consistent(it, m)


@regions_settings
@given(st.data())
def test_line_from_positions_connects_the_end_cells(data) -> None:
    m = data.draw(maps())
    a = (coordinate_near(m, data.draw, 0), coordinate_near(m, data.draw, 1))
    b = (coordinate_near(m, data.draw, 0), coordinate_near(m, data.draw, 1))
    try:
        it = LineIterator(m, a, b)
    except ValueError:
        # only allowed when an end is outside the map
        assert not (m.is_inside(a) and m.is_inside(b))
        return
    cells = list(it)
    if m.is_inside(a):
        assert cells[0] == tuple(m.get_index(a))
    if m.is_inside(b):
        assert cells[-1] == tuple(m.get_index(b))
    unwrapped = (np.array(cells) - m.start_index) % m.size
    assert np.abs(np.diff(unwrapped, axis=0)).max(initial=0) <= 1  # 8-connected, no wrap jump
    check_consistent(it, m)


# ------------------------------------------------------------------------- sliding window


def window_map(moved: bool) -> GridMap:
    m = make_map((0.5, 0.4), 0.1)
    m.set_unwrapped("a", np.arange(20, dtype=np.float32).reshape(5, 4))
    if moved:
        m.set_start_index((2, 3))
        m.set_unwrapped("a", np.arange(20, dtype=np.float32).reshape(5, 4))
    return m


@pytest.mark.parametrize("moved", [False, True])
def test_sliding_window_crop_empty_mean(moved: bool) -> None:
    m = window_map(moved)
    grid = np.arange(20, dtype=np.float32).reshape(5, 4)  # unwrapped values
    start, size = m.start_index, m.size

    def buffer(u) -> tuple[int, int]:
        return tuple(int(v) for v in (np.array(u) + start) % size)

    crop = dict(SlidingWindowIterator(m, "a", "crop", 3))
    assert len(crop) == 20
    np.testing.assert_array_equal(crop[buffer((0, 0))], grid[:2, :2])
    np.testing.assert_array_equal(crop[buffer((2, 1))], grid[1:4, 0:3])
    np.testing.assert_array_equal(crop[buffer((4, 3))], grid[3:, 2:])
    empty = dict(SlidingWindowIterator(m, "a", "empty", 3))[buffer((0, 0))]
    assert empty.shape == (3, 3)
    assert np.isnan(empty[0]).all() and np.isnan(empty[:, 0]).all()
    np.testing.assert_array_equal(empty[1:, 1:], grid[:2, :2])
    mean = dict(SlidingWindowIterator(m, "a", "mean", 3))[buffer((0, 0))]
    fill = grid[:2, :2].mean()
    np.testing.assert_array_equal(mean[0], [fill] * 3)
    np.testing.assert_array_equal(mean[1:, 1:], grid[:2, :2])
    inside = SlidingWindowIterator(m, "a", "inside", 3)
    cells = [idx for idx, _ in inside]
    assert sorted(cells) == sorted(buffer((i, j)) for i in range(1, 4) for j in range(1, 3))
    assert all(w.shape == (3, 3) for _, w in inside)
    # storage order (column-major), as GridMapIterator
    order = [c for c in GridMapIterator(m) if c in set(cells)]
    assert cells == order


def test_sliding_window_mean_ignores_nan_and_bad_input() -> None:
    m = make_map((0.3, 0.3), 0.1)
    m["a"][:] = np.array([[1, np.nan, 3], [np.nan, 5, 6], [7, 8, 9]], dtype=np.float32)
    win = dict(SlidingWindowIterator(m, "a", "mean", 5))[(1, 1)]
    assert win.shape == (5, 5)
    assert win[0, 0] == pytest.approx(np.nanmean(m["a"]))
    with pytest.raises(ValueError, match="odd"):
        SlidingWindowIterator(m, "a", "crop", 4)
    with pytest.raises(ValueError, match="edge_handling"):
        SlidingWindowIterator(m, "a", "wrap", 3)
    with pytest.raises(KeyError):
        SlidingWindowIterator(m, "missing", "crop", 3)


def test_iterators_snapshot_geometry_and_are_reusable() -> None:
    m = make_map((1.0, 1.0), 0.1)
    it = CircleIterator(m, (0.0, 0.0), 0.3)
    before = list(it)
    m.move((0.2, 0.0))
    assert list(it) == before  # computed for the geometry at construction


def reference_spiral(m: GridMap, center, radius) -> list[tuple[int, int]]:
    """grid_map's SpiralIterator written out plainly, in unwrapped index space."""
    r = m.resolution
    n0, n1 = (int(v) for v in m.size)
    ci = math.trunc(-(((center[0] - 0.5 * m.length[0]) - m.position[0]) / r))
    cj = math.trunc(-(((center[1] - 0.5 * m.length[1]) - m.position[1]) / r))
    n_rings = math.ceil(radius / r)

    def position(i, j):
        return (m.position[0] + (0.5 * m.length[0] - 0.5 * r)) - r * i, (
            m.position[1] + (0.5 * m.length[1] - 0.5 * r)
        ) - r * j

    out = [(ci, cj)] if 0 <= ci < n0 and 0 <= cj < n1 else []
    for d in range(1, n_rings + 1):
        ring = []
        x, y = d, 0
        while True:
            i, j = ci + x, cj + y
            if 0 <= i < n0 and 0 <= j < n1:
                px, py = position(i, j)
                inner = d < n_rings - 1
                if inner or (px - center[0]) ** 2 + (py - center[1]) ** 2 <= radius * radius:
                    ring.append((i, j))
            nx = -((y > 0) - (y < 0))
            ny = (x > 0) - (x < 0)
            if nx != 0 and int(math.sqrt((x + nx) ** 2 + y**2)) == d:
                x += nx
            elif ny != 0 and int(math.sqrt(x**2 + (y + ny) ** 2)) == d:
                y += ny
            else:
                x, y = x + nx, y + ny
            if (x, y) == (d, 0):
                break
        out.extend(reversed(ring))
    start, size = m.start_index, m.size
    return [tuple(int(v) for v in (np.array(c) + start) % size) for c in out]


@regions_settings
@given(st.data())
def test_spiral_equals_reference_loop(data) -> None:
    m = data.draw(maps())
    c = (coordinate_near(m, data.draw, 0), coordinate_near(m, data.draw, 1))
    if data.draw(st.booleans()):  # sometimes far outside: the leading rings are all empty
        c = (c[0] + data.draw(st.sampled_from([-3.0, 3.0])) * float(m.length[0]), c[1])
    radius = data.draw(st.floats(0.0, 4.0 * float(m.length.max())))
    it = SpiralIterator(m, c, radius)
    assert list(it) == reference_spiral(m, c, radius)
    check_consistent(it, m)


# ------------------------------------------------------------------------- grid_map's own tests


def test_values_from_grid_map_unit_tests() -> None:
    """Expected cells from grid_map_core's LineIterator/Ellipse/Spiral/SubmapIterator tests."""
    m = make_map((8.0, 5.0), 1.0)
    assert list(LineIterator(m, (2.0, 2.0), (0.0, 0.0))) == [(2, 0), (3, 1), (4, 2)]
    end_outside = list(LineIterator(m, (0.0, 0.0), (9.0, 6.0)))
    assert end_outside[:3] == [(4, 2), (3, 1), (2, 1)] and len(end_outside) == 5
    both_outside = list(LineIterator(m, (-7.0, -9.0), (8.0, 8.0)))
    assert both_outside[:3] == [(5, 4), (4, 3), (3, 2)] and len(both_outside) == 5
    with pytest.raises(ValueError):
        LineIterator(m, (-8.0, 8.0), (8.0, 8.0))
    ellipse = list(EllipseIterator(m, (0.0, 0.0), (8.0, 1.0)))
    assert ellipse == [(i, 2) for i in range(8)]
    spiral = list(SpiralIterator(m, (8.0, 0.0), 5.0))
    assert spiral and m.is_inside(m.get_position(spiral[0]))

    moved = make_map((7.0, 5.0), 1.0)
    moved.move((2.0, 2.0))
    for end, count in (((2.0, 2.0), 3), ((8.0, 8.0), 5)):
        positions = [moved.get_position(c) for c in LineIterator(moved, (0.0, 0.0), end)]
        np.testing.assert_array_equal(positions, [(k, k) for k in range(count)])

    sub = make_map((8.1, 5.1), 1.0)  # 8 × 5
    assert list(SubmapIterator(sub, (3, 1), (3, 2))) == [
        (3, 1), (3, 2), (4, 1), (4, 2), (5, 1), (5, 2),
    ]  # fmt: skip
    sub.move((-3.0, -2.0))  # start index (3, 2)
    assert list(SubmapIterator(sub, (6, 3), (2, 4))) == [
        (6, 3), (6, 4), (6, 0), (6, 1), (7, 3), (7, 4), (7, 0), (7, 1),
    ]  # fmt: skip


def reference_limited_index(m: GridMap, start, end):
    """grid_map's getIndexLimitedToMapRange as a plain loop (None when it fails)."""
    eps = np.finfo(float).eps
    p = np.array(start, dtype=float)
    end = np.array(end, dtype=float)
    delta = end - p
    norm = math.sqrt(delta[0] ** 2 + delta[1] ** 2)
    step = m.resolution - eps
    # Past the end the C++ loop would run forever (start outside, end a hair away): a miss.
    for _ in range(int(norm / step) + 3):
        if m.is_inside(p):
            return tuple(int(v) for v in m.get_index(p))
        if norm == 0.0:
            return None
        p = p + step * (delta / norm)
        rest = end - p
        if math.sqrt(rest[0] ** 2 + rest[1] ** 2) < step:
            return None
    return None


@regions_settings
@given(st.data())
def test_line_from_positions_equals_reference_loop(data) -> None:
    m = data.draw(maps())
    a = (coordinate_near(m, data.draw, 0), coordinate_near(m, data.draw, 1))
    b = (coordinate_near(m, data.draw, 0), coordinate_near(m, data.draw, 1))
    if data.draw(st.booleans()):  # from far away
        a = (a[0] * 7.0 + 3.0, a[1] * -5.0)
    first = reference_limited_index(m, a, b)
    last = None if first is None else reference_limited_index(m, b, a)
    if first is None or last is None:
        with pytest.raises(ValueError, match="does not cross the map"):
            LineIterator(m, a, b)
        return
    it = LineIterator(m, a, b)
    start, size = m.start_index, m.size
    ua = tuple((np.array(first) - start) % size)
    ub = tuple((np.array(last) - start) % size)
    expected = [tuple(int(v) for v in (np.array(c) + start) % size)
                for c in reference_bresenham(ua, ub)]  # fmt: skip
    assert list(it) == expected


@regions_settings
@given(st.data())
def test_sliding_window_equals_brute_force(data) -> None:
    m = data.draw(maps())
    n0, n1 = (int(v) for v in m.size)
    values = data.draw(st.lists(st.sampled_from([0.0, 1.5, -2.0, np.nan]), min_size=n0 * n1,
                                max_size=n0 * n1))  # fmt: skip
    m["a"][:] = np.array(values, dtype=np.float32).reshape(n0, n1)
    edge = data.draw(st.sampled_from(["crop", "inside", "empty", "mean"]))
    size = data.draw(st.sampled_from([1, 3, 5]))
    k = size // 2
    grid = m.get_unwrapped("a")
    padded = np.full((n0 + 2 * k, n1 + 2 * k), np.nan, dtype=np.float32)
    padded[k : k + n0, k : k + n1] = grid
    present = np.zeros_like(padded, dtype=bool)
    present[k : k + n0, k : k + n1] = True
    got = list(SlidingWindowIterator(m, "a", edge, size))
    expected_cells = [
        c for c in GridMapIterator(m)
        if edge != "inside"
        or all(k <= u < n - k for u, n in zip((np.array(c) - m.start_index) % m.size,
                                               (n0, n1), strict=True))
    ]  # fmt: skip
    assert [c for c, _ in got] == expected_cells
    for cell, window in got:
        u0, u1 = (int(v) for v in (np.array(cell) - m.start_index) % m.size)
        full = padded[u0 : u0 + size, u1 : u1 + size]
        inside = present[u0 : u0 + size, u1 : u1 + size]
        if edge in ("crop", "inside"):
            rows, cols = np.nonzero(inside.any(axis=1))[0], np.nonzero(inside.any(axis=0))[0]
            expected = full[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
        elif edge == "empty":
            expected = full
        else:
            finite = full[inside & np.isfinite(full)]
            fill = finite.mean() if finite.size else np.nan
            expected = np.where(inside, full, np.float32(fill))
        np.testing.assert_allclose(window, expected, rtol=1e-6, equal_nan=True)
