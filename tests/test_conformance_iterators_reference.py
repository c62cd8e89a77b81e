"""Region and line iterators equal a transcription of grid_map_core's iterator code.

grid_map's iterator tests check a handful of cells on 8 x 5 maps of 1 m cells, where no cell
centre is ever close to a shape's boundary. The C++ library's answer for a boundary cell is
decided by its floating-point formulas, so this file transcribes CircleIterator.cpp,
EllipseIterator.cpp, PolygonIterator.cpp (with Polygon::isInside), SpiralIterator.cpp and
LineIterator.cpp (each on top of GridMapMath.cpp's conversions and SubmapIterator's row-by-row
walk) and compares the cells *and their order* with ours, on geometries that are not exact in
binary, moved maps, and shapes placed so that many cell centres lie on their boundaries.
Cases that hit a documented divergence (docs/divergences.md) are skipped or asserted as ours.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from gridmap import GridMap, Polygon
from gridmap.iterators import (
    CircleIterator,
    EllipseIterator,
    LineIterator,
    PolygonIterator,
    SpiralIterator,
)

EPS = sys.float_info.epsilon


# ------------------------------------------------------------------------------------------
# GridMapMath.cpp transcription (per axis)


class Geo:
    def __init__(self, m: GridMap):
        self.length = tuple(float(v) for v in m.length)
        self.centre = tuple(float(v) for v in m.position)
        self.r = float(m.resolution)
        self.size = tuple(int(v) for v in m.size)
        self.start = tuple(int(v) for v in m.start_index)

    def unwrapped(self, b):
        if self.start == (0, 0):
            return tuple(b)
        return tuple((b[k] - self.start[k]) % self.size[k] for k in (0, 1))

    def buffer(self, u):
        if self.start == (0, 0):
            return tuple(u)
        return tuple((u[k] + self.start[k]) % self.size[k] for k in (0, 1))

    def in_range(self, b):
        return 0 <= b[0] < self.size[0] and 0 <= b[1] < self.size[1]

    def position(self, b, use_start=True):
        u = self.unwrapped(b) if use_start else tuple(b)
        return tuple(
            (self.centre[k] + (0.5 * self.length[k] - 0.5 * self.r)) + self.r * float(-u[k])
            for k in (0, 1)
        )

    def within(self, p):
        t = [-((p[k] - self.centre[k]) - 0.5 * self.length[k]) for k in (0, 1)]
        return 0.0 <= t[0] < self.length[0] and 0.0 <= t[1] < self.length[1]

    def raw(self, p):
        return tuple(
            -math.trunc(((p[k] - 0.5 * self.length[k]) - self.centre[k]) / self.r) for k in (0, 1)
        )

    def index(self, p):
        """(buffer index, success); the index is set even when the position is outside."""
        return self.buffer(self.raw(p)), self.within(p)

    def bound(self, p):
        out = []
        for k in (0, 1):
            shifted = (p[k] - self.centre[k]) + 0.5 * self.length[k]
            eps = 10.0 * EPS
            if abs(p[k]) > 1.0:
                eps *= abs(p[k])
            if shifted <= 0:
                shifted = eps
            elif shifted >= self.length[k]:
                shifted = self.length[k] - eps
            out.append((shifted + self.centre[k]) - 0.5 * self.length[k])
        return tuple(out)


class DivergentError(Exception):
    """The C++ code takes a path that docs/divergences.md lists as fixed in our port."""


def cpp_bounding_walk(geo, top_left, bottom_right):
    """SubmapIterator over the box spanned by two corner positions (findSubmapParameters)."""
    tl_p, br_p = geo.bound(top_left), geo.bound(bottom_right)
    for p in (tl_p, br_p):
        raw = geo.raw(p)
        if raw[0] >= geo.size[0] or raw[1] >= geo.size[1]:
            raise DivergentError("bounded corner lands on the min edge (index == size)")
    start, _ = geo.index(tl_p)
    end, _ = geo.index(br_p)
    us, ue = geo.unwrapped(start), geo.unwrapped(end)
    n = (ue[0] - us[0] + 1, ue[1] - us[1] + 1)
    for a in range(n[0]):
        for b in range(n[1]):
            yield geo.buffer((us[0] + a, us[1] + b))


def cpp_circle(geo, centre, radius):
    r2 = radius**2
    tl = (centre[0] + radius, centre[1] + radius)
    br = (centre[0] - radius, centre[1] - radius)
    out = []
    for cell in cpp_bounding_walk(geo, tl, br):
        p = geo.position(cell)
        if (p[0] - centre[0]) ** 2 + (p[1] - centre[1]) ** 2 <= r2:
            out.append(cell)
    return out


def cpp_ellipse(geo, centre, length, rotation):
    a2 = (0.5 * length[0]) ** 2
    b2 = (0.5 * length[1]) ** 2
    s, c = math.sin(rotation), math.cos(rotation)
    # grid_map's (oversized) box: rotated full lengths -- same cells, more work
    ux, uy = c * length[0] - s * 0.0, s * length[0] + c * 0.0
    vx, vy = c * 0.0 - s * length[1], s * 0.0 + c * length[1]
    half = (math.sqrt(ux * ux + vx * vx), math.sqrt(uy * uy + vy * vy))
    tl = (centre[0] + half[0], centre[1] + half[1])
    br = (centre[0] - half[0], centre[1] - half[1])
    out = []
    for cell in cpp_bounding_walk(geo, tl, br):
        p = geo.position(cell)
        dx, dy = p[0] - centre[0], p[1] - centre[1]
        t0 = c * dx + s * dy
        t1 = s * dx + (-c) * dy
        if (t0 * t0) / a2 + (t1 * t1) / b2 <= 1:
            out.append(cell)
    return out


def cpp_polygon_inside(vertices, p):
    cross = 0
    n = len(vertices)
    j = n - 1
    for i in range(n):
        vi, vj = vertices[i], vertices[j]
        if (vi[1] > p[1]) != (vj[1] > p[1]) and p[0] < (vj[0] - vi[0]) * (p[1] - vi[1]) / (
            vj[1] - vi[1]
        ) + vi[0]:
            cross += 1
        j = i
    return cross % 2 == 1


def cpp_polygon(geo, vertices):
    tl = (max(v[0] for v in vertices), max(v[1] for v in vertices))
    br = (min(v[0] for v in vertices), min(v[1] for v in vertices))
    return [
        cell
        for cell in cpp_bounding_walk(geo, tl, br)
        if cpp_polygon_inside(vertices, geo.position(cell))
    ]


def cpp_spiral(geo, centre, radius):
    """SpiralIterator on an unmoved map; Divergent where grid_map reads an empty ring."""
    assert geo.start == (0, 0)
    r2 = radius * radius
    centre_index, _ = geo.index(centre)
    n_rings = math.ceil(radius / geo.r)

    def inside(cell):
        p = geo.position(cell, use_start=False)
        return (p[0] - centre[0]) ** 2 + (p[1] - centre[1]) ** 2 <= r2

    def ring(d):
        pts = []
        x, y = d, 0
        while True:
            cell = (x + centre_index[0], y + centre_index[1])
            if geo.in_range(cell) and (d not in (n_rings, n_rings - 1) or inside(cell)):
                pts.append(cell)
            nx = -((y > 0) - (y < 0))
            ny = (x > 0) - (x < 0)
            if nx != 0 and int(math.sqrt((x + nx) ** 2 + y * y)) == d:
                x += nx
            elif ny != 0 and int(math.sqrt(x * x + (y + ny) ** 2)) == d:
                y += ny
            else:
                x, y = x + nx, y + ny
            if x == d and y == 0:
                return pts

    out = []
    distance = 0
    if geo.in_range(centre_index):
        pts = [centre_index]
    else:
        distance = 1
        pts = ring(1)
    while True:
        if not pts:
            if distance == n_rings:
                return out
            raise DivergentError("empty ring")
        out.extend(reversed(pts))
        if distance == n_rings:
            return out
        distance += 1
        pts = ring(distance)


def cpp_line_from_indices(geo, start, end):
    us, ue = geo.unwrapped(start), geo.unwrapped(end)
    delta = (abs(ue[0] - us[0]), abs(ue[1] - us[1]))
    inc1 = [1 if ue[0] >= us[0] else -1, 1 if ue[1] >= us[1] else -1]
    inc2 = list(inc1)
    if delta[0] >= delta[1]:
        inc1[0], inc2[1] = 0, 0
        den, num, add, n = delta[0], delta[0] // 2, delta[1], delta[0] + 1
    else:
        inc2[0], inc1[1] = 0, 0
        den, num, add, n = delta[1], delta[1] // 2, delta[0], delta[1] + 1
    cell = tuple(start)
    out = []
    for _ in range(n):
        out.append(cell)
        num += add
        if num >= den:
            num -= den
            u = geo.unwrapped(cell)
            cell = geo.buffer((u[0] + inc1[0], u[1] + inc1[1]))
        u = geo.unwrapped(cell)
        cell = geo.buffer((u[0] + inc2[0], u[1] + inc2[1]))
    return out


def cpp_limited_index(geo, start, end):
    d = (end[0] - start[0], end[1] - start[1])
    norm = math.hypot(*d)
    direction = (d[0] / norm, d[1] / norm)
    p = start
    step = geo.r - EPS
    while True:
        index, ok = geo.index(p)
        if ok:
            raw = geo.raw(p)
            if raw[0] >= geo.size[0] or raw[1] >= geo.size[1]:
                raise DivergentError("line end just inside the min edge")
            return index
        p = (p[0] + step * direction[0], p[1] + step * direction[1])
        if math.hypot(end[0] - p[0], end[1] - p[1]) < step:
            return None


# ------------------------------------------------------------------------------------------

MAPS = [
    ((8.0, 5.0), 1.0, (0.0, 0.0)),
    ((2.4, 1.8), 0.1, (0.37, -1.21)),
    ((3.0, 2.2), 0.2, (-12.3, 4.7)),
    ((1.5, 1.05), 0.05, (100.1, -0.3)),
]


def _maps():
    rng = np.random.default_rng(11)
    for length, res, pos in MAPS:
        for moved in (False, True):
            m = GridMap(["a"])
            m.set_geometry(length, res, pos)
            if moved:
                m.set_start_index(tuple(int(v) for v in rng.integers(1, m.size)))
            yield m


def _cells(iterator):
    return [tuple(c) for c in iterator.indices().tolist()]


def _boundary_centre(geo, rng):
    """A centre on a cell centre, a cell edge or anywhere (boundary cells are likely)."""
    cell = (int(rng.integers(-2, geo.size[0] + 2)), int(rng.integers(-2, geo.size[1] + 2)))
    p = geo.position(cell, use_start=False)
    kind = rng.integers(0, 3)
    if kind == 1:
        p = (p[0] + 0.5 * geo.r, p[1] - 0.5 * geo.r)
    elif kind == 2:
        p = (
            p[0] + float(rng.uniform(-0.5, 0.5)) * geo.r,
            p[1] + float(rng.uniform(-0.5, 0.5)) * geo.r,
        )
    return p


def test_circle_iterator():
    rng = np.random.default_rng(21)
    compared = 0
    for m in _maps():
        geo = Geo(m)
        for _ in range(60):
            centre = _boundary_centre(geo, rng)
            radius = geo.r * (0.5 * int(rng.integers(1, 16)))  # multiples of half a cell
            try:
                want = cpp_circle(geo, centre, radius)
            except DivergentError:
                continue
            assert _cells(CircleIterator(m, centre, radius)) == want, (centre, radius)
            compared += 1
    assert compared > 300


def test_ellipse_iterator():
    rng = np.random.default_rng(22)
    compared = 0
    for m in _maps():
        geo = Geo(m)
        for _ in range(50):
            centre = _boundary_centre(geo, rng)
            length = tuple(geo.r * int(v) for v in rng.integers(1, 14, 2))
            rotation = float(rng.choice([0.0, math.pi / 2, math.pi / 4, rng.uniform(-3, 3)]))
            try:
                want = cpp_ellipse(geo, centre, length, rotation)
            except DivergentError:
                continue
            got = _cells(EllipseIterator(m, centre, length, rotation))
            assert got == want, (centre, length, rotation)
            compared += 1
    assert compared > 250


def test_polygon_iterator():
    rng = np.random.default_rng(23)
    compared = 0
    for m in _maps():
        geo = Geo(m)
        for _ in range(50):
            n = int(rng.integers(3, 7))
            # vertices on a half-cell lattice around a random point: many centres on edges
            base = _boundary_centre(geo, rng)
            offsets = rng.integers(-8, 9, size=(n, 2)) * (0.5 * geo.r)
            vertices = [(base[0] + float(dx), base[1] + float(dy)) for dx, dy in offsets]
            if len({v[1] for v in vertices}) < 2:
                continue
            try:
                want = cpp_polygon(geo, vertices)
            except DivergentError:
                continue
            polygon = Polygon(vertices)
            assert _cells(PolygonIterator(m, polygon)) == want, vertices
            centres = [geo.position(c) for c in want]
            if centres:
                assert polygon.is_inside(np.array(centres)).all()
            compared += 1
    assert compared > 250


def test_polygon_is_inside_matches_crossing_test():
    rng = np.random.default_rng(24)
    for _ in range(200):
        n = int(rng.integers(3, 8))
        vertices = [tuple(float(v) for v in p) for p in rng.integers(-4, 5, size=(n, 2)) * 0.5]
        if len({v[1] for v in vertices}) < 2:
            continue
        points = rng.integers(-10, 11, size=(60, 2)) * 0.25  # many on edges and vertices
        points = np.vstack([points, rng.uniform(-2.5, 2.5, size=(20, 2))])
        polygon = Polygon(vertices)
        want = np.array([cpp_polygon_inside(vertices, tuple(p)) for p in points])
        np.testing.assert_array_equal(polygon.is_inside(points), want)
        for p, w in zip(points[:10], want[:10], strict=True):
            assert polygon.is_inside(tuple(p)) == w


def test_spiral_iterator_on_unmoved_maps():
    rng = np.random.default_rng(25)
    compared = 0
    for m in _maps():
        geo = Geo(m)
        if geo.start != (0, 0):
            continue  # grid_map ignores the start index here (documented divergence)
        for _ in range(80):
            centre = _boundary_centre(geo, rng)
            radius = geo.r * (0.5 * int(rng.integers(0, 12)))
            try:
                want = cpp_spiral(geo, centre, radius)
            except DivergentError:
                continue
            assert _cells(SpiralIterator(m, centre, radius)) == want, (centre, radius)
            compared += 1
    assert compared > 200


def test_line_iterator_from_indices():
    rng = np.random.default_rng(26)
    for m in _maps():
        geo = Geo(m)
        for _ in range(60):
            a = tuple(int(v) for v in rng.integers(0, geo.size))
            b = tuple(int(v) for v in rng.integers(0, geo.size))
            want = cpp_line_from_indices(geo, a, b)
            assert _cells(LineIterator.from_indices(m, a, b)) == want, (a, b)


def test_line_iterator_from_positions():
    rng = np.random.default_rng(27)
    compared = 0
    for m in _maps():
        geo = Geo(m)
        half = (0.5 * geo.length[0], 0.5 * geo.length[1])
        for _ in range(60):
            pts = [
                (
                    geo.centre[0] + float(rng.uniform(-1.6, 1.6)) * half[0],
                    geo.centre[1] + float(rng.uniform(-1.6, 1.6)) * half[1],
                )
                for _ in range(2)
            ]
            if math.hypot(pts[1][0] - pts[0][0], pts[1][1] - pts[0][1]) < 2 * geo.r:
                continue
            try:
                start = cpp_limited_index(geo, pts[0], pts[1])
                end = cpp_limited_index(geo, pts[1], pts[0]) if start is not None else None
            except DivergentError:
                continue
            if start is None or end is None:
                # grid_map throws (or leaves the iterator empty): ours raises ValueError
                with pytest.raises(ValueError):
                    LineIterator(m, pts[0], pts[1])
                continue
            want = cpp_line_from_indices(geo, start, end)
            assert _cells(LineIterator(m, pts[0], pts[1])) == want, pts
            compared += 1
    assert compared > 200
