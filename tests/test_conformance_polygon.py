"""Conformance with grid_map_core's PolygonTest.cpp.

Vertices and expected values are those of the C++ library's Polygon unit tests, asserted
against our `Polygon` (design.md §3).
"""

from __future__ import annotations

import numpy as np
import pytest

from gridmap import Polygon


def test_centroid_of_triangle():
    triangle = Polygon([(0.0, 0.0), (1.0, 0.0), (0.5, 1.0)])
    centroid = triangle.centroid()
    assert centroid[0] == pytest.approx((1.0 + 0.5) / 3.0, rel=1e-15)
    assert centroid[1] == pytest.approx(1.0 / 3.0, rel=1e-15)


def test_centroid_of_rectangle():
    rectangle = Polygon([(-2.0, -1.0), (-2.0, 2.0), (1.0, 2.0), (1.0, -1.0)])
    assert tuple(rectangle.centroid()) == pytest.approx((-0.5, 0.5), rel=1e-15)


def test_bounding_box():
    triangle = Polygon([(0.0, 0.0), (0.5, -1.2), (1.0, 0.0)])
    center, length = triangle.bounding_box()
    assert tuple(center) == pytest.approx((0.5, -0.6), rel=1e-15)
    assert tuple(length) == pytest.approx((1.0, 1.2), rel=1e-15)


def test_monotone_chain_hull_of_square_points():
    points = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    hull = Polygon.monotone_chain_convex_hull_of_points(points)
    assert hull.n_vertices == 4
    assert hull.is_inside((0.5, 0.5))
    assert not hull.is_inside((-0.01, 0.5))


def test_monotone_chain_hull_of_scattered_points():
    points = [
        (0.0, 0.0),
        (1.0, 0.0),
        (2.0, 1.0),
        (1.0, 2.0),
        (-1.0, 2.0),
        (-1.0, -2.0),
        (0.0, 1.0),
        (1.0, 1.0),
    ]
    hull = Polygon.monotone_chain_convex_hull_of_points(points)
    assert hull.n_vertices == 4
    for point in [(0.5, 0.5), (0.0, 1.0), (-0.5, -0.5)]:
        assert hull.is_inside(point)
    for point in [(2.0, 0.0), (-0.5, -2.0), (1.75, 1.75)]:
        assert not hull.is_inside(point)


def test_convex_hull_of_two_polygons():
    first = Polygon([(0.0, 0.0), (1.0, 1.0), (0.0, 1.0), (1.0, 0.0)])
    second = Polygon([(0.5, 0.5), (0.5, 1.5), (1.5, 0.5), (1.5, 1.5)])
    hull = Polygon.convex_hull(first, second)
    assert hull.n_vertices == 6
    assert hull.is_inside((0.5, 0.5))
    assert not hull.is_inside((0.01, 1.49))


def _check_capsule(hull):
    for point in [(-0.25, 0.0), (0.5, 0.0), (0.5, 0.4)]:
        assert hull.is_inside(point)
    for point in [(0.5, 0.6), (1.5, 0.2)]:
        assert not hull.is_inside(point)


def _check_disc(hull):
    for point in [(-0.25, 0.0), (0.25, 0.0), (0.0, 0.25), (0.0, -0.25)]:
        assert hull.is_inside(point)
    for point in [(0.5, 0.5), (0.6, 0.0), (-0.6, 0.0), (0.0, 0.6), (0.0, -0.6)]:
        assert not hull.is_inside(point)


def test_convex_hull_of_two_circles():
    c1, c2, radius = (0.0, 0.0), (1.0, 0.0), 0.5
    hull = Polygon.convex_hull_of_two_circles(c1, c2, radius)
    assert hull.n_vertices == 20
    _check_capsule(hull)

    hull = Polygon.convex_hull_of_two_circles(c1, c2, radius, 15)
    assert hull.n_vertices == 16
    _check_capsule(hull)


def test_convex_hull_of_two_equal_circles():
    c, radius = (0.0, 0.0), 0.5
    hull = Polygon.convex_hull_of_two_circles(c, c, radius)
    assert hull.n_vertices == 20
    _check_disc(hull)

    hull = Polygon.convex_hull_of_two_circles(c, c, radius, 15)
    assert hull.n_vertices == 15
    _check_disc(hull)


def test_from_circle():
    # grid_map's test expects n vertices; ours are n *distinct* vertices spaced 2*pi/n
    # (docs/divergences.md: fromCircle's repeated vertex), so the count is the same.
    center, radius = (0.0, 0.0), 0.5
    for n, hull in [
        (20, Polygon.from_circle(center, radius)),
        (15, Polygon.from_circle(center, radius, 15)),
    ]:
        assert hull.n_vertices == n
        assert hull.is_inside((-0.25, 0.0))
        assert hull.is_inside((0.49, 0.0))
        assert not hull.is_inside((0.5, 0.4))
        assert not hull.is_inside((1.0, 0.0))
        # our divergence: no vertex repeats
        assert len(np.unique(np.round(hull.vertices, 12), axis=0)) == n


def test_inequality_constraints_triangle1():
    polygon = Polygon([(1.0, 1.0), (0.0, 0.0), (1.1, -1.1)])
    a, b = polygon.convert_to_inequality_constraints()
    expected_a = [[-1.3636, 1.3636], [-1.5, -1.5], [2.8636, 0.1364]]
    np.testing.assert_allclose(a, expected_a, atol=1e-4, rtol=0)
    np.testing.assert_allclose(np.ravel(b), [0.0, 0.0, 3.0], atol=1e-4, rtol=0)


def test_inequality_constraints_triangle2():
    polygon = Polygon([(-1.0, 0.5), (-1.0, -0.5), (1.0, -0.5)])
    a, b = polygon.convert_to_inequality_constraints()
    expected_a = [[-1.5, 0.0], [0.0, -3.0], [1.5, 3.0]]
    np.testing.assert_allclose(a, expected_a, atol=1e-4, rtol=0)
    np.testing.assert_allclose(np.ravel(b), [1.5, 1.5, 0.0], atol=1e-4, rtol=0)


def test_offset_inward_triangle():
    polygon = Polygon([(1.0, 1.0), (0.0, 0.0), (1.0, -1.0)])
    polygon.offset_inward(0.1)
    expected = [(0.9, 0.758579), (0.141421, 0.0), (0.9, -0.758579)]
    for k, vertex in enumerate(expected):
        assert tuple(polygon.get_vertex(k)) == pytest.approx(vertex, abs=1e-4)


def test_triangulate_triangle_is_itself():
    polygon = Polygon([(1.0, 1.0), (0.0, 0.0), (1.0, -1.0)])
    triangles = polygon.triangulate()
    assert len(triangles) == 1
    for k in range(3):
        assert tuple(triangles[0].get_vertex(k)) == tuple(polygon.get_vertex(k))


def test_triangulate_rectangle_gives_two_triangles():
    rectangle = Polygon([(-2.0, -1.0), (-2.0, 2.0), (1.0, 2.0), (1.0, -1.0)])
    triangles = rectangle.triangulate()
    assert len(triangles) == 2
    # beyond the C++ test (which stops at the count): the pieces tile the rectangle
    assert sum(t.area() for t in triangles) == pytest.approx(rectangle.area(), rel=1e-12)
