"""GridMapMath results equal a transcription of grid_map_core's GridMapMath.cpp arithmetic.

GridMapMathTest pins a few dozen values; the C++ library's exact floating-point behaviour
decides every cell on a boundary, so here a plain transcription of GridMapMath.cpp (same
operations in the same order, Python floats are IEEE doubles like C++'s) is compared with our
`gridmap.geometry` and `GridMap` on many random and adversarial inputs, including geometries
whose lengths and positions are not exact in binary and moved maps (non-zero start index).
Where docs/divergences.md lists a deliberate difference, the test asserts our documented
behaviour instead and says so.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from gridmap import GridMap, Quadrant
from gridmap import geometry as g

EPS = sys.float_info.epsilon


# ------------------------------------------------------------------------------------------
# transcription of GridMapMath.cpp (scalar, per axis where the C++ code is per coefficient)


def cpp_wrap(index, size):
    if index < 0:
        index += ((-index // size) + 1) * size  # C++ int division truncates; -index > 0 here
    return index % size


def cpp_unwrapped(buffer_index, size, start):
    if start == (0, 0):
        return tuple(buffer_index)
    return tuple(cpp_wrap(b - s, n) for b, s, n in zip(buffer_index, start, size, strict=True))


def cpp_buffer(index, size, start):
    if start == (0, 0):
        return tuple(index)
    return tuple(cpp_wrap(i + s, n) for i, s, n in zip(index, start, size, strict=True))


def cpp_within(p, length, centre):
    # positionTransformed = -(position - mapPosition - 0.5 * mapLength)
    t = [-((p[k] - centre[k]) - 0.5 * length[k]) for k in (0, 1)]
    return t[0] >= 0.0 and t[1] >= 0.0 and t[0] < length[0] and t[1] < length[1]


def cpp_position(index, length, centre, r, size, start=(0, 0)):  # noqa: PLR0917
    if not (0 <= index[0] < size[0] and 0 <= index[1] < size[1]):
        return None
    u = cpp_unwrapped(index, size, start)
    return tuple((centre[k] + (0.5 * length[k] - 0.5 * r)) + r * float(-u[k]) for k in (0, 1))


def cpp_index(p, length, centre, r, size, start=(0, 0)):  # noqa: PLR0917
    """(index, success) exactly as getIndexFromPosition (index is set even on failure)."""
    vec = [((p[k] - 0.5 * length[k]) - centre[k]) / r for k in (0, 1)]
    unwrapped = tuple(-math.trunc(v) for v in vec)  # cast<int> truncates, then times -1
    return cpp_buffer(unwrapped, size, start), cpp_within(p, length, centre)


def cpp_raw_unwrapped(p, length, centre, r):
    return tuple(-math.trunc(((p[k] - 0.5 * length[k]) - centre[k]) / r) for k in (0, 1))


def cpp_bound(p, length, centre):
    out = []
    for k in (0, 1):
        shifted = (p[k] - centre[k]) + 0.5 * length[k]
        eps = 10.0 * EPS
        if abs(p[k]) > 1.0:
            eps *= abs(p[k])
        if shifted <= 0:
            shifted = eps
        elif shifted >= length[k]:
            shifted = length[k] - eps
        out.append((shifted + centre[k]) - 0.5 * length[k])
    return tuple(out)


def cpp_submap_information(q, ql, length, centre, r, size, start=(0, 0)):  # noqa: PLR0917
    top_left_p = cpp_bound((q[0] + 0.5 * ql[0], q[1] + 0.5 * ql[1]), length, centre)
    top_left, ok = cpp_index(top_left_p, length, centre, r, size, start)
    if not ok:
        return None
    u_tl = cpp_unwrapped(top_left, size, start)
    bottom_right_p = cpp_bound((q[0] - 0.5 * ql[0], q[1] - 0.5 * ql[1]), length, centre)
    bottom_right, ok = cpp_index(bottom_right_p, length, centre, r, size, start)
    if not ok:
        return None
    u_br = cpp_unwrapped(bottom_right, size, start)
    corner = cpp_position(top_left, length, centre, r, size, start)
    corner = (corner[0] + 0.5 * r, corner[1] + 0.5 * r)
    sub_size = (u_br[0] - u_tl[0] + 1, u_br[1] - u_tl[1] + 1)
    sub_length = (sub_size[0] * r, sub_size[1] * r)
    sub_pos = (corner[0] - 0.5 * sub_length[0], corner[1] - 0.5 * sub_length[1])
    requested, ok = cpp_index(q, sub_length, sub_pos, r, sub_size)
    if not ok:
        return None
    return top_left, sub_size, sub_pos, sub_length, requested


# ------------------------------------------------------------------------------------------
# geometries: (length, resolution, position) -- set_geometry stores size * resolution

GEOMETRIES = [
    ((8.0, 5.0), 1.0, (0.0, 0.0)),
    ((2.4, 1.8), 0.1, (0.37, -1.21)),
    ((3.0, 3.0), 0.2, (-12.3, 4.7)),  # 15 * 0.2 is not 3.0 exactly
    ((4.98, 4.98), 0.06, (-4.98, -5.76)),
    ((1.0, 0.7), 0.05, (1e3 + 0.1, -2e3 + 0.3)),
    ((3.4, 1.8), 0.1, (0.83, -6.5)),  # has a point one ulp inside the min edge at index 34
    ((3.6, 11.4), 0.3, (8.62, -0.8)),
]


def _stored(length, resolution, position):
    m = GridMap(["a"])
    m.set_geometry(length, resolution, position)
    return m, tuple(float(v) for v in m.length), tuple(int(v) for v in m.size)


def _starts(size):
    return [(0, 0), (1, 0), (0, size[1] - 1), (size[0] // 2, size[1] // 3)]


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_position_from_index_every_cell(geometry):
    _, res, pos = geometry
    _, length, size = _stored(*geometry)
    for start in _starts(size):
        for i in range(size[0]):
            for j in range(size[1]):
                want = cpp_position((i, j), length, pos, res, size, start)
                got = g.get_position_from_index((i, j), length, pos, res, size, start)
                assert tuple(got) == want, (i, j, start)
        assert g.get_position_from_index(size, length, pos, res, size, start) is None


def _probe_points(length, pos, res, rng, n=400):
    """Random points, cell edges and the map's own edges with one-ulp neighbours."""
    half = (0.5 * length[0], 0.5 * length[1])
    xs = rng.uniform(pos[0] - half[0] - res, pos[0] + half[0] + res, n)
    ys = rng.uniform(pos[1] - half[1] - res, pos[1] + half[1] + res, n)
    pts = [(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]
    k = np.arange(-1, round(length[0] / res) + 2)
    edges_x = (pos[0] + half[0]) - res * k
    k = np.arange(-1, round(length[1] / res) + 2)
    edges_y = (pos[1] + half[1]) - res * k
    for x in edges_x[::2]:
        for y in edges_y[::3]:
            for dx in (-1, 0, 1):
                px = x if dx == 0 else math.nextafter(x, math.inf * dx)
                pts.append((float(px), float(y)))
    return pts


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_within_map_and_index_from_position(geometry):
    _, res, pos = geometry
    _, length, size = _stored(*geometry)
    rng = np.random.default_rng(GEOMETRIES.index(geometry))
    points = _probe_points(length, pos, res, rng)
    for start in _starts(size)[:3]:
        for p in points:
            inside = cpp_within(p, length, pos)
            assert g.check_if_position_within_map(p, length, pos) is inside, p
            want, ok = cpp_index(p, length, pos, res, size, start)
            got = g.get_index_from_position(p, length, pos, res, size, start)
            if not ok:
                assert got is None, p
                continue
            raw = cpp_raw_unwrapped(p, length, pos, res)
            if raw[0] >= size[0] or raw[1] >= size[1]:
                # documented divergence "Positions just inside the min edge": grid_map's
                # unwrapped index rounds to the size here (out of range, or wrapped to the
                # opposite edge on a moved map); we clamp to the last cell.
                clamped = (min(raw[0], size[0] - 1), min(raw[1], size[1] - 1))
                assert tuple(got) == cpp_buffer(clamped, size, start)
                continue
            assert tuple(got) == want, (p, start)


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_grid_map_get_index_and_position_match_geometry(geometry):
    _, res, pos = geometry
    m, length, size = _stored(*geometry)
    start = _starts(size)[3]
    m.set_start_index(start)
    rng = np.random.default_rng(1)
    for p in _probe_points(length, pos, res, rng, n=100)[:300]:
        want, ok = cpp_index(p, length, pos, res, size, start)
        got = m.get_index(p)
        assert (got is not None) == ok, p
        if ok and all(
            0 <= w < n for w, n in zip(cpp_unwrapped(want, size, start), size, strict=True)
        ):
            assert tuple(got) == want, p
        assert m.is_inside(p) is ok
    for i in range(0, size[0], 3):
        for j in range(0, size[1], 2):
            assert tuple(m.get_position((i, j))) == cpp_position(
                (i, j), length, pos, res, size, start
            )


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_bound_position_to_range(geometry):
    _, res, pos = geometry
    _, length, _ = _stored(*geometry)
    rng = np.random.default_rng(2)
    for p in _probe_points(length, pos, res, rng, n=200):
        assert tuple(g.bound_position_to_range(p, length, pos)) == cpp_bound(p, length, pos), p


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_submap_information(geometry):
    _, res, pos = geometry
    _, length, size = _stored(*geometry)
    rng = np.random.default_rng(3)
    half = (0.5 * length[0], 0.5 * length[1])
    for start in _starts(size)[::2]:
        for _ in range(150):
            q = (
                float(rng.uniform(pos[0] - half[0], pos[0] + half[0])),
                float(rng.uniform(pos[1] - half[1], pos[1] + half[1])),
            )
            ql = tuple(float(v) for v in rng.uniform(0.0, 1.2 * max(length), 2))
            if rng.random() < 0.3:  # whole-cell requests hit edges exactly
                ql = (res * int(rng.integers(0, size[0] + 2)), res * int(rng.integers(1, 4)))
            want = cpp_submap_information(q, ql, length, pos, res, size, start)
            got = g.get_submap_information(q, ql, length, pos, res, size, start)
            if want is None:
                # grid_map fails when a bounded corner sits on the (outside) min edge; our
                # documented divergence "Submap corners on the min edge" steps it inwards.
                continue
            assert got is not None, (q, ql, start)
            assert tuple(got.top_left_index) == want[0]
            assert tuple(got.size) == want[1]
            assert tuple(got.position) == want[2]
            assert tuple(got.length) == want[3]
            assert tuple(got.requested_index_in_submap) == want[4]


def test_index_shift_rounding():
    # static_cast<int>(v + 0.5 * sign(v)), sign(0) = -1, then negated into buffer order
    rng = np.random.default_rng(4)
    for _ in range(500):
        res = float(rng.choice([1.0, 0.1, 0.05, 0.3]))
        shift = tuple(float(v) for v in rng.uniform(-5, 5, 2))
        if rng.random() < 0.5:  # exact half cells
            shift = tuple(res * (int(v) + 0.5) for v in rng.integers(-8, 8, 2))
        want = []
        for s in shift:
            t = s / res
            want.append(-math.trunc(t + 0.5 * (1 if t > 0 else -1)))
        assert tuple(g.get_index_shift_from_position_shift(shift, res)) == tuple(want)


def _cpp_move_regions(size, start, shift):
    """The BufferRegions grid_map's move() reports for an index shift (start, size)."""
    regions = []
    for axis in (0, 1):
        if shift[axis] == 0:
            continue
        if abs(shift[axis]) >= size[axis]:
            regions.append(((0, 0), tuple(size)))
            continue
        sign = 1 if shift[axis] > 0 else -1
        first = start[axis] - (1 if sign < 0 else 0)
        last = first - sign + shift[axis]
        n = abs(shift[axis])
        index = cpp_wrap(first if sign > 0 else last, size[axis])
        spans = [(index, n)]
        if index + n > size[axis]:
            spans = [(index, size[axis] - index), (0, n - (size[axis] - index))]
        for a, b in spans:
            if axis == 0:
                regions.append(((a, 0), (b, size[1])))
            else:
                regions.append(((0, a), (size[0], b)))
    return regions


@pytest.mark.parametrize("size", [(8, 5), (7, 6)])
def test_move_regions_start_index_position_and_kept_data(size):
    rng = np.random.default_rng(5)
    res, centre = 0.1, (0.37, -1.21)
    for _ in range(120):
        m = GridMap(["a"])
        m.set_geometry((size[0] * res, size[1] * res), res, centre)
        start = tuple(int(v) for v in rng.integers(0, size))
        m.set_start_index(start)
        m["a"][:] = np.arange(size[0] * size[1], dtype=np.float32).reshape(size)
        before = m["a"].copy()
        target = tuple(float(v) for v in np.asarray(centre) + rng.uniform(-1.0, 1.0, 2))
        # getIndexShiftFromPositionShift, then the aligned position shift
        shift_cells = []
        for k in (0, 1):
            t = (target[k] - centre[k]) / res
            shift_cells.append(-math.trunc(t + 0.5 * (1 if t > 0 else -1)))
        regions = m.move(target)
        want = _cpp_move_regions(size, start, shift_cells)
        assert [(tuple(r.start_index), tuple(r.size)) for r in regions] == want
        assert all(r.quadrant is Quadrant.UNDEFINED for r in regions)
        cleared = np.zeros(size, dtype=bool)
        for (a, b), (na, nb) in want:
            cleared[a : a + na, b : b + nb] = True
        expected_start = tuple(
            cpp_wrap(s + d, n) for s, d, n in zip(start, shift_cells, size, strict=True)
        )
        assert tuple(m.start_index) == expected_start
        expected_position = tuple(centre[k] + float(-shift_cells[k]) * res for k in (0, 1))
        assert tuple(m.position) == expected_position
        assert np.isnan(m["a"][cleared]).all()
        np.testing.assert_array_equal(m["a"][~cleared], before[~cleared])  # never copied


@pytest.mark.parametrize("start", [(0, 0), (5, 1)])
def test_position_just_inside_min_edge_gets_last_cell(start):
    # Found by search: 34 cells of 0.1 m around x = 0.83; p is one ulp inside the min-x edge.
    # grid_map computes unwrapped index 34 == size there (getIndexFromPosition still succeeds:
    # out of range on an unmoved map, the opposite edge cell on a moved one). Our documented
    # divergence (docs/divergences.md, "Positions just inside the min edge") clamps to 33.
    m = GridMap(["a"])
    m.set_geometry((3.4, 0.5), 0.1, (0.83, 0.0))
    m.set_start_index(start)
    p = (-0.8699999999999999, 0.0)
    length = tuple(float(v) for v in m.length)
    assert cpp_within(p, length, (0.83, 0.0))
    assert cpp_raw_unwrapped(p, length, (0.83, 0.0), 0.1)[0] == 34
    index = m.get_index(p)
    assert index is not None
    assert tuple(m.buffer_to_unwrapped([index])[0]) == (33, 2)


def test_submap_corner_on_min_edge_near_zero_is_stepped_inside():
    # Found by fuzzing: the bounded bottom-right corner lands at x = 1.78e-15 on this (0, 16.5]
    # map, on the (outside) min edge after rounding, so grid_map's getSubmapInformation fails.
    m = GridMap(["a"])
    m.set_geometry((16.5, 1.2), 0.3, (8.25, -15.84))
    length = tuple(float(v) for v in m.length)
    centre = tuple(float(v) for v in m.position)
    q = (10.998279105611179, -16.069005075611805)
    ql = (23.346625122664577, 2.385363915973382)
    size = tuple(int(v) for v in m.size)
    # grid_map fails for this valid request (documented divergence "Submap corners on the min
    # edge"); ours must succeed with the whole map
    assert cpp_submap_information(q, ql, length, centre, 0.3, size) is None
    info = g.get_submap_information(q, ql, length, centre, 0.3, size)
    assert info is not None
    assert tuple(info.size) == size
    assert tuple(m.get_submap(q, ql).size) == size


def test_submap_information_corner_index_clamped_at_min_edge():
    # Found by fuzzing: the bounded bottom-right corner of this request lies just inside the
    # min-x edge, where grid_map's index rounds to the size (38): its getSubmapInformation then
    # reports 24 rows from row 15, one more than the map has (and getSubmap fails). Ours clamps
    # the corner index (documented divergence "Positions just inside the min edge").
    length, res, centre, size = (11.4, 6.8999999999999995), 0.3, (5.7, -99.51), (38, 23)
    q, ql = (2.936285065451702, -96.14062759387221), (7.640394760729022, 8.130758606430026)
    m = GridMap(["a"])
    m.set_geometry((11.4, 6.9), res, centre)
    assert tuple(float(v) for v in m.length) == length and tuple(m.size) == size
    want = cpp_submap_information(q, ql, length, centre, res, size)
    assert want[0] == (15, 0) and want[1] == (24, 14)  # 15 + 24 > 38
    got = g.get_submap_information(q, ql, length, centre, res, size)
    assert tuple(got.top_left_index) == (15, 0)
    assert tuple(got.size) == (23, 14)
    assert tuple(m.get_submap(q, ql).size) == (23, 14)
