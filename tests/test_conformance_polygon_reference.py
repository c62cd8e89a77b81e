"""Polygon results equal a transcription of grid_map_core's Polygon.cpp.

PolygonTest.cpp checks a few shapes; here each Polygon method is compared on many random
polygons with a direct transcription of the C++ code (sequential sums, Eigen's normalized(),
std::sort + Andrew's monotone chain with the same clockwise-turn test, the per-edge 2x2 solve
of convertToInequalityConstraints). fromCircle's vertex spacing is a documented divergence and
is asserted as ours.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gridmap import Polygon


def cpp_area(v):
    area = 0.0
    j = len(v) - 1
    for i in range(len(v)):
        area += (v[j][0] + v[i][0]) * (v[j][1] - v[i][1])
        j = i
    return abs(area / 2.0)


def cpp_centroid(v):
    w = [*v, v[0]]
    area = cx = cy = 0.0
    for i in range(len(w) - 1):
        a = w[i][0] * w[i + 1][1] - w[i + 1][0] * w[i][1]
        area += a
        cx += a * (w[i][0] + w[i + 1][0])
        cy += a * (w[i][1] + w[i + 1][1])
    area *= 0.5
    return cx / (6.0 * area), cy / (6.0 * area)


def cpp_bounding_box(v):
    xs, ys = [p[0] for p in v], [p[1] for p in v]
    return ((min(xs) + max(xs)) / 2.0, (min(ys) + max(ys)) / 2.0), (
        max(xs) - min(xs),
        max(ys) - min(ys),
    )


def cpp_clockwise(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]) <= 0


def cpp_hull(points):
    if len(points) <= 3:
        return list(points)
    pts = sorted(points)  # sortVertices: x, then y
    hull = [None] * (2 * len(pts))
    k = 0
    for p in pts:
        while k >= 2 and cpp_clockwise(hull[k - 2], hull[k - 1], p):
            k -= 1
        hull[k] = p
        k += 1
    t = k + 1
    for p in pts[-2::-1]:
        while k >= t and cpp_clockwise(hull[k - 2], hull[k - 1], p):
            k -= 1
        hull[k] = p
        k += 1
    return hull[: k - 1]


def cpp_offset_inward(v, margin):
    n = len(v)
    out = []
    for i in range(n):
        prev, nxt = v[i - 1 if i > 0 else n - 1], v[(i + 1) % n]
        v1 = (prev[0] - v[i][0], prev[1] - v[i][1])
        v2 = (nxt[0] - v[i][0], nxt[1] - v[i][1])
        n1, n2 = math.sqrt(v1[0] ** 2 + v1[1] ** 2), math.sqrt(v2[0] ** 2 + v2[1] ** 2)
        v1, v2 = (v1[0] / n1, v1[1] / n1), (v2[0] / n2, v2[1] / n2)
        angle = math.acos(v1[0] * v2[0] + v1[1] * v2[1])
        s = margin / math.sin(angle)
        out.append((v[i][0] + s * (v1[0] + v2[0]), v[i][1] + s * (v1[1] + v2[1])))
    return out


def cpp_thicken(v, thickness):
    c = (v[1][0] - v[0][0], v[1][1] - v[0][1])
    o = (c[1], -c[0])
    norm = math.sqrt(o[0] ** 2 + o[1] ** 2)
    o = (thickness * (o[0] / norm), thickness * (o[1] / norm))
    return [
        (v[0][0] + o[0], v[0][1] + o[1]),
        (v[0][0] - o[0], v[0][1] - o[1]),
        (v[1][0] - o[0], v[1][1] - o[1]),
        (v[1][0] + o[0], v[1][1] + o[1]),
    ]


def cpp_inequalities(v):
    c = np.mean(np.array(v), axis=0)
    centred = np.array(v) - c
    rows = []
    for i in range(len(v)):
        f = np.array([centred[i], centred[(i + 1) % len(v)]])
        if np.linalg.matrix_rank(f) == 2:
            rows.append(np.linalg.solve(f, np.ones(2)))
    a = np.array(rows)
    return a, 1.0 + a @ c


def cpp_two_circles(c1, c2, radius, n):
    d = (c2[0] - c1[0], c2[1] - c1[1])
    norm = math.sqrt(d[0] ** 2 + d[1] ** 2)
    tv = (d[0] / norm * radius, d[1] / norm * radius)
    half = math.ceil(n / 2.0)
    out = []
    for centre, start in ((c1, math.pi / 2), (c2, 3 * math.pi / 2)):
        for j in range(half):
            theta = start + j * math.pi / (half - 1)
            cs, sn = math.cos(theta), math.sin(theta)
            out.append(
                (centre[0] + (cs * tv[0] - sn * tv[1]), centre[1] + (sn * tv[0] + cs * tv[1]))
            )
    return out


def _convex_ccw(rng, n):
    """A random convex counter-clockwise polygon (points on an ellipse, sorted by angle)."""
    angles = np.sort(rng.uniform(0, 2 * math.pi, n))
    a, b = rng.uniform(0.5, 3.0, 2)
    centre = rng.uniform(-5, 5, 2)
    return [
        (float(centre[0] + a * math.cos(t)), float(centre[1] + b * math.sin(t))) for t in angles
    ]


def _close(got, want, tol=1e-12):
    np.testing.assert_allclose(
        np.asarray(got, dtype=float), np.asarray(want, dtype=float), rtol=tol, atol=tol
    )


@pytest.mark.parametrize("seed", range(4))
def test_area_centroid_bounding_box(seed):
    rng = np.random.default_rng(seed)
    for _ in range(50):
        v = _convex_ccw(rng, int(rng.integers(3, 12)))
        if rng.random() < 0.3:
            v = v[::-1]  # clockwise: area stays positive, the centroid formula still holds
        p = Polygon(v)
        assert p.area() == pytest.approx(cpp_area(v), rel=1e-13)
        _close(p.centroid(), cpp_centroid(v), 1e-11)
        centre, length = p.bounding_box()
        want_c, want_l = cpp_bounding_box(v)
        assert tuple(centre) == want_c
        assert tuple(length) == want_l


@pytest.mark.parametrize("seed", range(4))
def test_monotone_chain_hull_order(seed):
    rng = np.random.default_rng(seed + 10)
    for _ in range(60):
        n = int(rng.integers(1, 25))
        if rng.random() < 0.5:
            pts = [tuple(float(c) for c in p) for p in rng.integers(-3, 4, size=(n, 2))]
        else:
            pts = [tuple(float(c) for c in p) for p in rng.uniform(-3, 3, size=(n, 2))]
        want = cpp_hull(pts)
        got = Polygon.monotone_chain_convex_hull_of_points(pts).vertices
        assert [tuple(p) for p in got.tolist()] == [tuple(p) for p in want], pts


def test_convex_hull_of_two_polygons_is_hull_of_all_vertices():
    rng = np.random.default_rng(30)
    for _ in range(40):
        a, b = _convex_ccw(rng, 5), _convex_ccw(rng, 7)
        got = Polygon.convex_hull(Polygon(a), Polygon(b)).vertices
        assert [tuple(p) for p in got.tolist()] == cpp_hull(a + b)


def test_offset_inward_thicken_line_triangulate():
    rng = np.random.default_rng(31)
    for _ in range(60):
        v = _convex_ccw(rng, int(rng.integers(3, 9)))
        margin = float(rng.uniform(0.01, 0.2))
        _close(Polygon(v).offset_inward(margin).vertices, cpp_offset_inward(v, margin))
        triangles = Polygon(v).triangulate()
        assert [[tuple(q) for q in t.vertices.tolist()] for t in triangles] == [
            [v[0], v[i + 1], v[i + 2]] for i in range(len(v) - 2)
        ]
        line = [tuple(float(c) for c in rng.uniform(-3, 3, 2)) for _ in range(2)]
        thickness = float(rng.uniform(0.05, 1.0))
        _close(Polygon(line).thicken_line(thickness).vertices, cpp_thicken(line, thickness))


def test_inequality_constraints():
    rng = np.random.default_rng(32)
    for _ in range(60):
        v = _convex_ccw(rng, int(rng.integers(3, 10)))
        a, b = Polygon(v).convert_to_inequality_constraints()
        want_a, want_b = cpp_inequalities(v)
        _close(a, want_a, 1e-9)
        _close(np.ravel(b), want_b, 1e-9)
        # and the constraints describe the polygon: its centroid satisfies all of them
        assert np.all(a @ np.array(cpp_centroid(v)) <= np.ravel(b) + 1e-12)


def test_convex_hull_of_two_circles_vertices():
    rng = np.random.default_rng(33)
    for _ in range(60):
        c1 = tuple(float(c) for c in rng.uniform(-3, 3, 2))
        c2 = tuple(float(c) for c in rng.uniform(-3, 3, 2))
        radius = float(rng.uniform(0.1, 2.0))
        n = int(rng.integers(3, 30))
        got = Polygon.convex_hull_of_two_circles(c1, c2, radius, n).vertices
        _close(got, cpp_two_circles(c1, c2, radius, n))


def test_from_circle_documented_spacing():
    # grid_map: theta_j = j * 2*pi / (n - 1), so vertex n-1 repeats vertex 0. Ours
    # (docs/divergences.md, "Polygon.from_circle repeated vertex"): theta_j = j * 2*pi / n.
    for n in (3, 7, 20):
        got = Polygon.from_circle((1.0, -2.0), 0.7, n).vertices
        want = [
            (1.0 + 0.7 * math.cos(j * 2 * math.pi / n), -2.0 + 0.7 * math.sin(j * 2 * math.pi / n))
            for j in range(n)
        ]
        _close(got, want)
