"""Exact interpolation values against a transcription of grid_map_core's arithmetic.

grid_map's own tests (GridMapTest's ValueAtPosition, CubicInterpolationTest,
CubicConvolutionInterpolationTest) only pin a few values or an accuracy of 1e-3. Here a plain,
loop-based reference written from grid_map_core's GridMap.cpp (atPositionLinearInterpolated)
and CubicInterpolation.cpp (bicubic_conv::*, bicubic::*) gives the value the C++ library
returns (double arithmetic on the float cells, cast to float) for query points whose whole
stencil lies inside an unmoved map -- the region where grid_map has none of the edge/seam bugs
listed in docs/divergences.md, so our result must be the same number.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gridmap import GridMap

KEYS = np.array(
    [[0.0, 2.0, 0.0, 0.0], [-1.0, 0.0, 1.0, 0.0], [2.0, -5.0, 4.0, -1.0], [-1.0, 3.0, -3.0, 1.0]]
)
BICUBIC = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [-3.0, 3.0, -2.0, -1.0], [2.0, -2.0, 1.0, 1.0]]
)


class _Ref:
    """grid_map's index/position conversions on an unmoved map, written out by hand."""

    def __init__(self, data, length, resolution, centre):
        self.f = data.astype(np.float64)
        self.lx, self.ly = length
        self.r = resolution
        self.cx, self.cy = centre

    def at(self, i, j):
        """getLayerValue / bindIndexToRange: indices clamped to the map (unmoved map)."""
        n0, n1 = self.f.shape
        return self.f[min(max(i, 0), n0 - 1), min(max(j, 0), n1 - 1)]

    def index(self, x, y):
        i = int(-((x - 0.5 * self.lx) - self.cx) / self.r)
        j = int(-((y - 0.5 * self.ly) - self.cy) / self.r)
        return i, j

    def position(self, i, j):
        # getPositionFromIndex: mapPosition + (0.5 * length - 0.5 * resolution) + resolution * (-i)
        return (
            (self.cx + (0.5 * self.lx - 0.5 * self.r)) + self.r * -i,
            (self.cy + (0.5 * self.ly - 0.5 * self.r)) + self.r * -j,
        )

    def linear(self, x, y):
        i, j = self.index(x, y)
        px, py = self.position(i, j)
        di = -1 if x >= px else 1  # the second cell lies towards the query point
        dj = -1 if y >= py else 1
        # corner with the smallest x and y of the 2x2 block is the origin
        i0 = i if di == -1 else i + 1
        j0 = j if dj == -1 else j + 1
        ox, oy = self.position(i0, j0)
        tx, ty = (x - ox) / self.r, (y - oy) / self.r
        f00, f10 = self.f[i0, j0], self.f[i0 - 1, j0]
        f01, f11 = self.f[i0, j0 - 1], self.f[i0 - 1, j0 - 1]
        value = (
            f00 * (1 - tx) * (1 - ty) + f10 * tx * (1 - ty) + f01 * (1 - tx) * ty + f11 * tx * ty
        )
        return float(np.float32(value))

    def cubic_convolution(self, x, y):
        i, j = self.index(x, y)
        kx, ky = self.position(i, j)
        tx, ty = (x - kx) / self.r, (y - ky) / self.r

        def conv(t, values):
            return 0.5 * float(np.array([1.0, t, t * t, t**3]) @ (KEYS @ np.asarray(values)))

        # stencil offsets -1, 0, 1, 2 along +x are indices i+1, i, i-1, i-2 (same along y)
        rows = [[self.at(i - a, j - b) for a in (-1, 0, 1, 2)] for b in (-1, 0, 1, 2)]
        return float(np.float32(conv(ty, [conv(tx, row) for row in rows])))

    def cubic(self, x, y):
        i, j = self.index(x, y)
        px, py = self.position(i, j)
        # origin (bottom-left) of the unit square: the corner with the smaller x and y
        i0 = i if x > px else i + 1
        j0 = j if y > py else j + 1
        n0, n1 = self.f.shape

        def clamp(a, b):
            return min(max(a, 0), n0 - 1), min(max(b, 0), n1 - 1)

        f = self.at

        def dfx(a, b):
            return (f(a - 1, b) - f(a + 1, b)) / 2.0

        def dfy(a, b):
            return (f(a, b - 1) - f(a, b + 1)) / 2.0

        def dfxy(a, b):
            return (f(a - 1, b - 1) - f(a - 1, b + 1) - f(a + 1, b - 1) + f(a + 1, b + 1)) / 4.0

        # (x, y) = 00, 01, 10, 11; bindIndicesToRange clamps the corners themselves
        corners = [clamp(i0, j0), clamp(i0, j0 - 1), clamp(i0 - 1, j0), clamp(i0 - 1, j0 - 1)]

        def block(g):
            v = [g(a, b) for a, b in corners]
            return np.array([[v[0], v[1]], [v[2], v[3]]])

        values = np.zeros((4, 4))
        values[:2, :2] = block(f)
        values[:2, 2:] = block(dfy)
        values[2:, :2] = block(dfx)
        values[2:, 2:] = block(dfxy)
        coeffs = BICUBIC @ (values @ BICUBIC.T)
        ox, oy = self.position(*corners[0])  # computeNormalizedCoordinates(bottomLeft_)
        tx, ty = (x - ox) / self.r, (y - oy) / self.r
        value = np.array([1.0, tx, tx * tx, tx**3]) @ coeffs @ np.array([1.0, ty, ty * ty, ty**3])
        return float(np.float32(value))


def _setup(seed, length=(2.4, 1.8), resolution=0.1, centre=(0.37, -1.21)):
    rng = np.random.default_rng(seed)
    m = GridMap(["z"])
    m.set_geometry(length, resolution, centre)
    m["z"][:] = rng.normal(0.0, 1.0, size=tuple(m.size)).astype(np.float32)
    ref = _Ref(m["z"], tuple(m.length), m.resolution, tuple(m.position))
    return m, ref, rng


def _interior_points(ref, rng, n, margin):
    """Random points whose cell index lies at least `margin` cells from every edge."""
    nx, ny = round(ref.lx / ref.r), round(ref.ly / ref.r)
    points = []
    while len(points) < n:
        x = rng.uniform(ref.cx - ref.lx / 2, ref.cx + ref.lx / 2)
        y = rng.uniform(ref.cy - ref.ly / 2, ref.cy + ref.ly / 2)
        i, j = ref.index(x, y)
        if margin <= i < nx - margin and margin <= j < ny - margin:
            points.append((x, y))
    return np.array(points)


def _assert_same_float(got, want, what):
    # grid_map returns float(double result); allow one float32 ulp for summation order
    tol = float(np.spacing(np.float32(abs(want)))) if want != 0 else 1e-30
    assert abs(float(got) - want) <= tol, f"{what}: ours {float(got)!r}, grid_map {want!r}"


@pytest.mark.parametrize(
    ("method", "margin"), [("linear", 1), ("cubic_convolution", 2), ("cubic", 3)]
)
@pytest.mark.parametrize("seed", [0, 1])
def test_interior_values_equal_grid_map_arithmetic(method, margin, seed):
    m, ref, rng = _setup(seed)
    points = _interior_points(ref, rng, 300, margin)
    want = [getattr(ref, method)(x, y) for x, y in points]
    got = m.at_positions("z", points, method=method)
    for k, (x, y) in enumerate(points):
        _assert_same_float(got[k], want[k], f"{method} at_positions({x!r}, {y!r})")
    for k in range(0, len(points), 15):
        x, y = points[k]
        _assert_same_float(
            m.at_position("z", (x, y), method=method), want[k], f"{method} at_position"
        )


@pytest.mark.parametrize("method", ["linear", "cubic_convolution", "cubic"])
def test_values_on_cell_centres_and_half_cells(method):
    # Positions exactly on cell centres and on the half-cell lines between them: the branches
    # (x >= centre, x > centre) of grid_map's stencil choice are exercised exactly.
    m, ref, _ = _setup(5)
    margin = 3
    nx, ny = (int(v) for v in m.size)
    for i in range(margin, nx - margin, 3):
        for j in range(margin, ny - margin, 3):
            x, y = ref.position(i, j)
            for dx, dy in [(0.0, 0.0), (0.25, 0.0), (0.0, -0.25), (-0.25, 0.25)]:
                px, py = x + dx * ref.r, y + dy * ref.r
                want = getattr(ref, method)(px, py)
                got = m.at_position("z", (px, py), method=method)
                _assert_same_float(got, want, f"{method} at ({px!r}, {py!r})")
    assert math.isfinite(want)


@pytest.mark.parametrize("method", ["cubic_convolution", "cubic"])
@pytest.mark.parametrize("seed", [0, 3])
def test_cubic_values_up_to_the_edges_of_an_unmoved_map(method, seed):
    # grid_map_core's CubicInterpolation.cpp clamps stencil indices to the map
    # (bindIndexToRange / getLayerValue); on an unmoved map that is exactly what we do.
    m, ref, rng = _setup(seed)
    points = _interior_points(ref, rng, 400, 0)
    want = [getattr(ref, method)(x, y) for x, y in points]
    got = m.at_positions("z", points, method=method)
    for k, (x, y) in enumerate(points):
        _assert_same_float(got[k], want[k], f"{method} at ({x!r}, {y!r})")


@pytest.mark.parametrize("method", ["cubic_convolution", "cubic"])
def test_nan_in_cubic_stencil_falls_back_to_linear(method):
    # atPosition: a non-finite cubic result falls through to INTER_LINEAR. Cell (i-2, j+1) is
    # outside the linear method's 2x2 block but can be in the cubic stencils.
    m, ref, rng = _setup(9)
    data = m["z"]
    fallbacks = 0
    for x, y in _interior_points(ref, rng, 60, 3):
        i, j = ref.index(x, y)
        saved = float(data[i - 2, j + 1])
        data[i - 2, j + 1] = np.nan
        ref.f[i - 2, j + 1] = np.nan
        cubic_ref = getattr(ref, method)(x, y)
        got = m.at_position("z", (x, y), method=method)
        if math.isfinite(cubic_ref):  # the cell is not in this method's stencil here
            _assert_same_float(got, cubic_ref, method)
        else:
            fallbacks += 1
            _assert_same_float(got, ref.linear(x, y), f"{method} -> linear")
        data[i - 2, j + 1] = saved
        ref.f[i - 2, j + 1] = saved
    assert fallbacks >= 10
