"""Polygon: hand-computed shapes, grid_map's own PolygonTest values, and properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gridmap.polygon import Polygon

SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
# An L made of the 2×1 rectangle [0,2]×[0,1] and the 1×1 square [0,1]×[1,2].
L_SHAPE = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)]

coordinate = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coordinate, coordinate)
# Half-integer coordinates keep the hull's orientation tests exact.
lattice = st.integers(-20, 20).map(lambda k: 0.5 * k)
lattice_point = st.tuples(lattice, lattice)


# ------------------------------------------------------------------------- area and centroid


def test_area_of_known_shapes() -> None:
    assert Polygon(SQUARE).area() == 1.0
    assert Polygon(SQUARE[::-1]).area() == 1.0  # orientation does not matter
    assert Polygon([(0, 0), (4, 0), (1, 3)]).area() == pytest.approx(6.0)  # ½·4·3
    assert Polygon(L_SHAPE).area() == pytest.approx(3.0)
    assert Polygon([(0, 0), (1, 1)]).area() == 0.0


def test_centroid_of_known_shapes() -> None:
    # grid_map's PolygonTest: triangle and rectangle
    np.testing.assert_allclose(
        Polygon([(0, 0), (1, 0), (0.5, 1)]).centroid(), [1.5 / 3.0, 1.0 / 3.0]
    )
    np.testing.assert_allclose(
        Polygon([(-2, -1), (-2, 2), (1, 2), (1, -1)]).centroid(), [-0.5, 0.5]
    )
    # L: area-weighted mean of (1, 0.5)·2 and (0.5, 1.5)·1 → (2.5/3, 2.5/3)
    np.testing.assert_allclose(Polygon(L_SHAPE).centroid(), [2.5 / 3.0, 2.5 / 3.0])
    np.testing.assert_allclose(Polygon(L_SHAPE[::-1]).centroid(), [2.5 / 3.0, 2.5 / 3.0])


def test_bounding_box() -> None:
    center, length = Polygon([(0.0, 0.0), (0.5, -1.2), (1.0, 0.0)]).bounding_box()
    np.testing.assert_allclose(center, [0.5, -0.6])
    np.testing.assert_allclose(length, [1.0, 1.2])


# ------------------------------------------------------------------------- inside test


def test_is_inside_square_scalar_and_vector() -> None:
    poly = Polygon(SQUARE)
    assert poly.is_inside((0.5, 0.5)) is True
    assert poly.is_inside((1.5, 0.5)) is False
    assert poly.is_inside((-0.01, 0.5)) is False
    pts = np.array([(0.5, 0.5), (1.5, 0.5), (0.25, 0.75), (0.5, -0.1)])
    np.testing.assert_array_equal(poly.is_inside(pts), [True, False, True, False])
    assert poly.is_inside(np.empty((0, 2))).shape == (0,)


def test_is_inside_l_shape_notch() -> None:
    poly = Polygon(L_SHAPE)
    assert poly.is_inside((1.5, 0.5))
    assert poly.is_inside((0.5, 1.5))
    assert not poly.is_inside((1.5, 1.5))  # the missing quarter


def test_is_inside_boundary_follows_grid_map_rule() -> None:
    # grid_map's crossing rule: a point is inside when x < crossing and the edge straddles y
    # (upper end exclusive); on the unit square this puts the left/bottom edges inside.
    poly = Polygon(SQUARE)
    assert poly.is_inside((0.0, 0.5))
    assert not poly.is_inside((1.0, 0.5))
    assert poly.is_inside((0.5, 0.0))
    assert not poly.is_inside((0.5, 1.0))


def test_degenerate_polygons_contain_nothing() -> None:
    assert not Polygon().is_inside((0.0, 0.0))
    assert not Polygon([(0, 0), (1, 1)]).is_inside((0.5, 0.5))


@settings(max_examples=60, deadline=None)
@given(st.lists(point, min_size=3, max_size=9), st.lists(point, min_size=1, max_size=30))
def test_vectorized_inside_equals_scalar(vertices: list, points: list) -> None:
    poly = Polygon(vertices)
    vector = poly.is_inside(np.array(points))
    assert vector.tolist() == [poly.is_inside(p) for p in points]


def _convex_reference(hull: np.ndarray, p: np.ndarray) -> int:
    """+1 strictly inside, −1 strictly outside, 0 too close to an edge to tell."""
    nxt = np.roll(hull, -1, axis=0)
    edge = nxt - hull
    rel = p - hull
    cross = edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0]
    scale = np.linalg.norm(edge, axis=1)
    if np.all(cross > 1e-9 * scale):
        return 1
    if np.any(cross < -1e-9 * scale):
        return -1
    return 0


@settings(max_examples=60, deadline=None)
@given(st.lists(point, min_size=4, max_size=12), st.lists(point, min_size=1, max_size=20))
def test_convex_hull_inside_matches_half_plane_reference(cloud: list, points: list) -> None:
    hull = Polygon.monotone_chain_convex_hull_of_points(cloud)
    assume(hull.n_vertices >= 3 and hull.area() > 1e-6)
    for p in points:
        expected = _convex_reference(hull.vertices, np.array(p))
        if expected != 0:
            assert hull.is_inside(p) == (expected > 0)


# ------------------------------------------------------------------------- hulls


def test_monotone_chain_values_from_grid_map() -> None:
    square = Polygon.monotone_chain_convex_hull_of_points(SQUARE)
    assert square.n_vertices == 4
    points = [(0, 0), (1, 0), (2, 1), (1, 2), (-1, 2), (-1, -2), (0, 1), (1, 1)]
    hull = Polygon.monotone_chain_convex_hull_of_points(points)
    assert hull.n_vertices == 4
    np.testing.assert_array_equal(hull.vertices, [(-1, -2), (2, 1), (1, 2), (-1, 2)])
    inside = hull.is_inside(np.array([(0.5, 0.5), (0, 1), (-0.5, -0.5)]))
    outside = hull.is_inside(np.array([(2, 0), (-0.5, -2), (1.75, 1.75)]))
    assert inside.all() and not outside.any()


def test_convex_hull_of_two_polygons() -> None:
    p1 = Polygon([(0, 0), (1, 1), (0, 1), (1, 0)])
    p2 = Polygon([(0.5, 0.5), (0.5, 1.5), (1.5, 0.5), (1.5, 1.5)])
    hull = Polygon.convex_hull(p1, p2)
    assert hull.n_vertices == 6
    assert hull.is_inside((0.5, 0.5))
    assert not hull.is_inside((0.01, 1.49))
    assert hull.area() == pytest.approx(1.5**2 - 2 * (0.5 * 0.5 / 2))


@settings(max_examples=60, deadline=None)
@given(st.lists(lattice_point, min_size=4, max_size=25, unique=True))
def test_hull_is_convex_counter_clockwise_and_covers_points(points: list) -> None:
    hull = Polygon.monotone_chain_convex_hull_of_points(points)
    v = hull.vertices
    assume(v.shape[0] >= 3)
    # every vertex is an input point
    assert all(any(np.array_equal(h, p) for p in points) for h in v)
    # strictly counter-clockwise turns (collinear points are dropped)
    a, b, c = v, np.roll(v, -1, axis=0), np.roll(v, -2, axis=0)
    turns = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert np.all(turns > 0)
    # no input point lies clearly outside
    assert all(_convex_reference(v, np.array(p)) >= 0 for p in points)


def test_three_points_or_fewer_are_returned_as_given() -> None:
    pts = [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0)]
    np.testing.assert_array_equal(Polygon.monotone_chain_convex_hull_of_points(pts).vertices, pts)


# ------------------------------------------------------------------------- circles


def test_from_circle_has_distinct_vertices_on_the_circle() -> None:
    poly = Polygon.from_circle((1.0, -2.0), 0.5)
    v = poly.vertices
    assert v.shape == (20, 2)
    np.testing.assert_allclose(np.hypot(v[:, 0] - 1.0, v[:, 1] + 2.0), 0.5)
    np.testing.assert_allclose(v[0], [1.5, -2.0])
    # no repeated vertex (grid_map repeats the first one at the end)
    gaps = np.linalg.norm(v - np.roll(v, -1, axis=0), axis=1)
    np.testing.assert_allclose(gaps, 2 * 0.5 * math.sin(math.pi / 20))
    # regular n-gon area ½·n·r²·sin(2π/n), counter-clockwise
    assert poly.area() == pytest.approx(0.5 * 20 * 0.25 * math.sin(2 * math.pi / 20))
    assert poly.centroid() == pytest.approx([1.0, -2.0])
    # grid_map's test points
    hull = Polygon.from_circle((0, 0), 0.5, 15)
    assert hull.n_vertices == 15
    assert hull.is_inside((-0.25, 0.0)) and hull.is_inside((0.49, 0.0))
    assert not hull.is_inside((0.5, 0.4)) and not hull.is_inside((1.0, 0.0))


def test_convex_hull_of_two_circles_values_from_grid_map() -> None:
    hull = Polygon.convex_hull_of_two_circles((0, 0), (1, 0), 0.5)
    assert hull.n_vertices == 20
    assert Polygon.convex_hull_of_two_circles((0, 0), (1, 0), 0.5, 15).n_vertices == 16
    ins = hull.is_inside(np.array([(-0.25, 0.0), (0.5, 0.0), (0.5, 0.4)]))
    outs = hull.is_inside(np.array([(0.5, 0.6), (1.5, 0.2)]))
    assert ins.all() and not outs.any()
    # every vertex on one of the two circles, the stadium area ≈ rectangle + circle
    v = hull.vertices
    d = np.minimum(np.hypot(v[:, 0], v[:, 1]), np.hypot(v[:, 0] - 1, v[:, 1]))
    np.testing.assert_allclose(d, 0.5)
    same = Polygon.convex_hull_of_two_circles((0, 0), (0, 0), 0.5)
    assert same == Polygon.from_circle((0, 0), 0.5)


# ------------------------------------------------------------------------- modifiers


def test_offset_inward_square_and_grid_map_triangle() -> None:
    square = Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)])
    assert square.offset_inward(0.1) is square
    np.testing.assert_allclose(
        square.vertices, 0.9 * np.array([(-1, -1), (1, -1), (1, 1), (-1, 1)])
    )
    tri = Polygon([(1.0, 1.0), (0.0, 0.0), (1.0, -1.0)]).offset_inward(0.1)
    np.testing.assert_allclose(
        tri.vertices, [(0.9, 0.758579), (0.141421, 0.0), (0.9, -0.758579)], atol=1e-6
    )


def test_thicken_line() -> None:
    poly = Polygon([(0, 0), (2, 0)]).thicken_line(0.5)
    np.testing.assert_allclose(poly.vertices, [(0, -0.5), (0, 0.5), (2, 0.5), (2, -0.5)])
    assert poly.area() == pytest.approx(2.0)


def test_triangulate_fan() -> None:
    tri = Polygon([(1.0, 1.0), (0.0, 0.0), (1.0, -1.0)])
    parts = tri.triangulate()
    assert len(parts) == 1 and parts[0] == tri
    rect = Polygon([(-2, -1), (-2, 2), (1, 2), (1, -1)])
    parts = rect.triangulate()
    assert len(parts) == 2
    assert sum(p.area() for p in parts) == pytest.approx(rect.area())
    np.testing.assert_array_equal(parts[1].vertices, [(-2, -1), (1, 2), (1, -1)])


def test_inequality_constraints_values_from_grid_map() -> None:
    a, b = Polygon([(1.0, 1.0), (0.0, 0.0), (1.1, -1.1)]).convert_to_inequality_constraints()
    np.testing.assert_allclose(a, [(-1.3636, 1.3636), (-1.5, -1.5), (2.8636, 0.1364)], atol=1e-4)
    np.testing.assert_allclose(b, [0.0, 0.0, 3.0], atol=1e-4)
    a, b = Polygon([(-1.0, 0.5), (-1.0, -0.5), (1.0, -0.5)]).convert_to_inequality_constraints()
    np.testing.assert_allclose(a, [(-1.5, 0.0), (0.0, -3.0), (1.5, 3.0)], atol=1e-4)
    np.testing.assert_allclose(b, [1.5, 1.5, 0.0], atol=1e-4)


@settings(max_examples=40, deadline=None)
@given(st.lists(point, min_size=4, max_size=12), st.lists(point, min_size=1, max_size=20))
def test_inequality_constraints_describe_the_convex_polygon(cloud: list, points: list) -> None:
    hull = Polygon.monotone_chain_convex_hull_of_points(cloud)
    assume(hull.n_vertices >= 3 and hull.area() > 1e-3)
    a, b = hull.convert_to_inequality_constraints()
    for p in points:
        expected = _convex_reference(hull.vertices, np.array(p))
        if expected != 0:
            assert bool(np.all(a @ np.array(p) <= b)) == (expected > 0)


# ------------------------------------------------------------------------- bad input


def test_bad_input_raises_value_error() -> None:
    with pytest.raises(ValueError, match="at least 3 vertices"):
        Polygon([(0, 0), (1, 1)]).centroid()
    with pytest.raises(ValueError, match="at least 3 vertices"):
        Polygon([(0, 0), (1, 1)]).triangulate()
    with pytest.raises(ValueError, match="at least 3 vertices"):
        Polygon([(0, 0)]).offset_inward(0.1)
    with pytest.raises(ValueError, match="at least 3 vertices"):
        Polygon([(0, 0), (1, 0)]).convert_to_inequality_constraints()
    with pytest.raises(ValueError, match="zero area"):
        Polygon([(0, 0), (1, 1), (2, 2)]).centroid()
    with pytest.raises(ValueError, match="exactly 2 vertices"):
        Polygon(SQUARE).thicken_line(0.1)
    with pytest.raises(ValueError, match="radius must not be negative"):
        Polygon.from_circle((0, 0), -1.0)
    with pytest.raises(ValueError, match="n_vertices"):
        Polygon.from_circle((0, 0), 1.0, 2)
    with pytest.raises(ValueError, match="shape"):
        Polygon([(0, 0, 0), (1, 1, 1)])
    with pytest.raises(ValueError, match="finite"):
        Polygon([(0, 0), (float("nan"), 1), (1, 0)])
    with pytest.raises(ValueError, match="vertex"):
        Polygon().add_vertex((1, 2, 3))
    with pytest.raises(ValueError, match="shape"):
        Polygon(SQUARE).is_inside(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="bounding_box"):
        Polygon().bounding_box()


def test_vertices_are_read_only_and_add_vertex_appends() -> None:
    poly = Polygon()
    for v in SQUARE:
        poly.add_vertex(v)
    assert len(poly) == 4
    np.testing.assert_array_equal(poly.vertices, SQUARE)
    with pytest.raises(ValueError):
        poly.vertices[0, 0] = 5.0
    np.testing.assert_array_equal(poly[2], (1.0, 1.0))
    with pytest.raises(IndexError):
        poly.get_vertex(4)
