"""GridMap operations equal a transcription of grid_map_core's GridMap.cpp.

GridMapTest.cpp checks getTransformedMap, addDataFrom and getSubmap on one or two tiny maps.
Here a cell-by-cell transcription of the C++ methods (getTransformedMap's per-cell sample loop,
extendToInclude + addDataFrom's copy loops, getSubmap's geometry and data) is run on random maps
-- moved ones included -- and compared with our vectorized GridMap, layer by layer, NaN-aware.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from gridmap import GridMap

EPS = sys.float_info.epsilon


def cpp_round(v):
    return int(math.copysign(math.floor(abs(v) + 0.5), v))


class Ref:
    """A plain grid_map GridMap: geometry + dict of float32 arrays, GridMapMath transcribed."""

    def __init__(self, length, resolution, position, layers):
        size = (cpp_round(length[0] / resolution), cpp_round(length[1] / resolution))
        self.size = size
        self.r = resolution
        self.length = (size[0] * resolution, size[1] * resolution)
        self.pos = tuple(position)
        self.start = (0, 0)
        self.data = {name: np.full(size, np.nan, dtype=np.float32) for name in layers}
        self.basic = []

    @classmethod
    def of(cls, m: GridMap):
        ref = cls.__new__(cls)
        ref.size = tuple(int(v) for v in m.size)
        ref.r = float(m.resolution)
        ref.length = tuple(float(v) for v in m.length)
        ref.pos = tuple(float(v) for v in m.position)
        ref.start = tuple(int(v) for v in m.start_index)
        ref.data = {name: m[name].copy() for name in m.layers}
        ref.basic = list(m.basic_layers)
        return ref

    def unwrapped(self, b):
        return tuple((b[k] - self.start[k]) % self.size[k] for k in (0, 1))

    def buffer(self, u):
        return tuple((u[k] + self.start[k]) % self.size[k] for k in (0, 1))

    def position(self, b):
        u = self.unwrapped(b)
        return tuple(
            (self.pos[k] + (0.5 * self.length[k] - 0.5 * self.r)) + self.r * float(-u[k])
            for k in (0, 1)
        )

    def inside(self, p):
        t = [-((p[k] - self.pos[k]) - 0.5 * self.length[k]) for k in (0, 1)]
        return 0.0 <= t[0] < self.length[0] and 0.0 <= t[1] < self.length[1]

    def index(self, p):
        raw = tuple(
            -math.trunc(((p[k] - 0.5 * self.length[k]) - self.pos[k]) / self.r) for k in (0, 1)
        )
        if raw[0] >= self.size[0] or raw[1] >= self.size[1]:
            raise AssertionError("position just inside the min edge (documented divergence)")
        return self.buffer(raw)

    def cells(self):
        """GridMapIterator: buffer storage order, column-major."""
        for k in range(self.size[0] * self.size[1]):
            yield (k % self.size[0], k // self.size[0])

    def is_valid(self, b):
        if not self.basic:
            return False
        return all(math.isfinite(self.data[name][b]) for name in self.basic)


def cpp_transformed(src: Ref, transform, height, sample_ratio):
    rot, t = transform[:3, :3], transform[:3, 3]

    def apply(p):
        return tuple(
            ((rot[i, 0] * p[0] + rot[i, 1] * p[1]) + rot[i, 2] * p[2]) + t[i] for i in range(3)
        )

    hx, hy = src.length[0] * 0.5, src.length[1] * 0.5
    x0, y0 = src.pos
    corners = [(x0 + hx, y0 + hy, 0.0), (x0 + hx, y0 - hy, 0.0)]
    corners += [(x0 - hx, y0 + hy, 0.0), (x0 - hx, y0 - hy, 0.0)]
    edges = [apply(c) for c in corners]
    centre = [0.0, 0.0, 0.0]
    for e in edges:
        centre = [centre[k] + e[k] for k in range(3)]
    centre = [c * 0.25 for c in centre]
    half = [0.0, 0.0]
    for e in edges:
        half = [max(abs(e[k] - centre[k]), half[k]) for k in (0, 1)]
    out = Ref((2.0 * half[0], 2.0 * half[1]), src.r, (centre[0], centre[1]), src.data)
    sl = src.r * sample_ratio
    for cell in src.cells():
        z = float(src.data[height][cell])
        if not math.isfinite(z):
            continue
        x, y = src.position(cell)
        samples = [(x, y, z)]
        if sample_ratio > 0.0:
            samples += [(x - sl, y, z), (x + sl, y, z), (x, y - sl, z), (x, y + sl, z)]
        for s in samples:
            p = apply(s)
            if not out.inside(p[:2]):
                continue
            target = out.index(p[:2])
            existing = float(out.data[height][target])
            if not math.isnan(existing) and existing > p[2]:
                continue
            for name, arr in out.data.items():
                arr[target] = p[2] if name == height else src.data[name][cell]
    return out


def _rotation(yaw, tilt):
    cz, sz = math.cos(yaw), math.sin(yaw)
    cx, sx = math.cos(tilt), math.sin(tilt)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rz @ rx


def _random_transform(rng):
    """A rigid 4x4 transform: any yaw, a tilt up to 0.3 rad, a shift up to 2 m per axis."""
    transform = np.eye(4)
    transform[:3, :3] = _rotation(
        float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(-0.3, 0.3))
    )
    transform[:3, 3] = rng.uniform(-2, 2, 3)
    return transform


def _random_map(rng, layers=("height", "other")):
    m = GridMap(list(layers))
    res = float(rng.choice([0.1, 0.05, 0.2]))
    length = tuple(float(v) for v in rng.uniform(0.6, 2.0, 2))
    m.set_geometry(length, res, tuple(float(v) for v in rng.uniform(-3, 3, 2)))
    for name in layers:
        values = rng.uniform(0.0, 5.0, size=tuple(m.size)).astype(np.float32)
        values[rng.random(values.shape) < 0.15] = np.nan
        m[name][:] = values
    if rng.random() < 0.5:
        m.set_start_index(tuple(int(v) for v in rng.integers(0, m.size)))
    return m


def _assert_layers_equal(got: GridMap, want: Ref, exact_position=True):
    assert tuple(got.size) == want.size
    assert tuple(got.length) == want.length
    if exact_position:
        assert tuple(got.position) == want.pos
    else:
        assert tuple(got.position) == pytest.approx(want.pos, rel=0, abs=1e-12)
    assert tuple(got.start_index) == (0, 0)
    for name, arr in want.data.items():
        np.testing.assert_array_equal(got[name], arr, err_msg=name)


@pytest.mark.parametrize("seed", range(6))
def test_get_transformed_map(seed):
    rng = np.random.default_rng(seed)
    m = _random_map(rng)
    transform = _random_transform(rng)
    for ratio in (0.0, 0.25):
        want = cpp_transformed(Ref.of(m), transform, "height", ratio)
        got = m.get_transformed_map(transform, "height", "target", ratio)
        assert got.frame_id == "target"
        _assert_layers_equal(got, want)


def test_get_transformed_map_centre_is_bit_exact():
    # grid_map evaluates Eigen's R*p + t as ((r0*x + r1*y) + r2*z) + t; a BLAS matmul (fused
    # multiply-adds, other order) once gave centres one ulp off -- keep them bit-exact
    mismatches = 0
    for seed in range(6):
        rng = np.random.default_rng(seed)
        m = _random_map(rng)
        transform = _random_transform(rng)
        want = cpp_transformed(Ref.of(m), transform, "height", 0.0)
        got = m.get_transformed_map(transform, "height", "target", 0.0)
        mismatches += tuple(got.position) != want.pos
    assert mismatches == 0


def test_get_transformed_map_quarter_turn_exact():
    # grid_map's GridMapTest case (cell (0, 0) -> (19, 0)) with every cell filled.
    m = GridMap(["height"])
    m.set_geometry((1.0, 2.0), 0.1, (0.0, 0.0))
    m["height"][:] = np.arange(200, dtype=np.float32).reshape(10, 20)
    transform = np.eye(4)
    transform[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    want = cpp_transformed(Ref.of(m), transform, "height", 0.25)
    _assert_layers_equal(m.get_transformed_map(transform, "height", "", 0.25), want)


def cpp_extend_to_include(ref: Ref, other: Ref):
    tl = (ref.pos[0] + ref.length[0] / 2.0, ref.pos[1] + ref.length[1] / 2.0)
    br = (ref.pos[0] - ref.length[0] / 2.0, ref.pos[1] - ref.length[1] / 2.0)
    otl = (other.pos[0] + other.length[0] / 2.0, other.pos[1] + other.length[1] / 2.0)
    obr = (other.pos[0] - other.length[0] / 2.0, other.pos[1] - other.length[1] / 2.0)
    pos, length, resize = list(ref.pos), list(ref.length), False
    for k in (0, 1):
        if otl[k] > tl[k]:
            pos[k] += (otl[k] - tl[k]) / 2.0
            length[k] += otl[k] - tl[k]
            resize = True
    for k in (0, 1):
        if obr[k] < br[k]:
            pos[k] -= (br[k] - obr[k]) / 2.0
            length[k] += br[k] - obr[k]
            resize = True
    if not resize:
        return ref
    old = ref
    new = Ref(length, old.r, pos, old.data)
    new.basic = list(old.basic)
    p = list(new.pos)
    for k in (0, 1):
        shift = math.fmod(p[k] - old.pos[k], old.r)
        if abs(shift) < old.r / 2.0:
            p[k] -= shift
        else:
            p[k] += old.r - shift
        if new.size[k] % 2 != old.size[k] % 2:
            p[k] += -math.copysign(old.r / 2.0, shift)
    new.pos = (p[0], p[1])
    for cell in new.cells():
        if new.is_valid(cell):
            continue
        position = new.position(cell)
        if not old.inside(position):
            continue
        src = old.index(position)
        for name in new.data:
            new.data[name][cell] = old.data[name][src]
    return new


def cpp_add_data_from(ref: Ref, other: Ref, extend, overwrite, copy_all, layers=()):  # noqa: PLR0917
    names = list(other.data) if copy_all else list(layers)
    if extend:
        ref = cpp_extend_to_include(ref, other)
    for name in names:
        if name not in ref.data:
            ref.data[name] = np.full(ref.size, np.nan, dtype=np.float32)
    for cell in ref.cells():
        if ref.is_valid(cell) and not overwrite:
            continue
        position = ref.position(cell)
        if not other.inside(position):
            continue
        src = other.index(position)
        for name in names:
            value = other.data[name][src]
            if math.isfinite(value):
                ref.data[name][cell] = value
    return ref


def _pair(rng, aligned):
    target = _random_map(rng, ("height", "other"))
    target.set_basic_layers(["height"] if rng.random() < 0.5 else [])
    target.convert_to_default_start_index()  # extend re-creates the map unmoved anyway
    other = _random_map(rng, ("height", "extra"))
    res = target.resolution
    if aligned:  # cells on the same lattice, as in grid_map's own AddDataFrom tests
        size = tuple(int(v) for v in rng.integers(3, 25, 2))
        offset = rng.integers(-12, 13, 2) * res
        if (np.asarray(size) % 2 != np.asarray(target.size) % 2).any():
            offset = offset + 0.5 * res * (np.asarray(size) % 2 != np.asarray(target.size) % 2)
        other.set_geometry(
            tuple(n * res for n in size), res, tuple(np.asarray(target.position) + offset)
        )
    else:
        other.set_geometry(
            tuple(float(v) for v in rng.uniform(0.5, 2.5, 2)),
            res,
            tuple(float(v) for v in np.asarray(target.position) + rng.uniform(-1.5, 1.5, 2)),
        )
    for name in other.layers:
        values = rng.uniform(0.0, 5.0, size=tuple(other.size)).astype(np.float32)
        values[rng.random(values.shape) < 0.2] = np.nan
        other[name][:] = values
    return target, other


def _check_against(target, want, exact_position=True):
    assert tuple(target.size) == want.size
    assert tuple(target.length) == want.length
    if exact_position:
        assert tuple(target.position) == want.pos
    else:
        assert tuple(target.position) == pytest.approx(want.pos, rel=0, abs=1e-12)
    assert set(target.layers) == set(want.data)
    for name, arr in want.data.items():
        np.testing.assert_array_equal(target.get_unwrapped(name), arr, err_msg=name)


@pytest.mark.parametrize("seed", range(8))
def test_add_data_from_without_extending(seed):
    rng = np.random.default_rng(100 + seed)
    target, other = _pair(rng, aligned=False)
    overwrite, copy_all = (bool(v) for v in rng.integers(0, 2, 2))
    layers = [] if copy_all else ["height"]
    want = cpp_add_data_from(Ref.of(target), Ref.of(other), False, overwrite, copy_all, layers)
    assert target.add_data_from(other, False, overwrite, copy_all, layers)
    _check_against(target, want)


@pytest.mark.parametrize("seed", range(16))
def test_add_data_from_extending_aligned_maps(seed):
    # docs/divergences.md: on aligned maps our extend_to_include gives grid_map's result
    rng = np.random.default_rng(300 + seed)
    target, other = _pair(rng, aligned=True)
    overwrite, copy_all = (bool(v) for v in rng.integers(0, 2, 2))
    layers = [] if copy_all else ["height"]
    before = Ref.of(target)
    want = cpp_add_data_from(Ref.of(target), Ref.of(other), True, overwrite, copy_all, layers)
    assert target.add_data_from(other, True, overwrite, copy_all, layers)
    if not _keeps_lattice_and_covers(Ref.of(other), want, before):
        # grid_map's realignment can move the centre by a whole cell when the misalignment is
        # near +-half a cell (documented divergence "extendToInclude can lose data")
        pytest.skip("grid_map's extended map drops cells here (documented divergence)")
    _check_against(target, want, exact_position=False)


def _keeps_lattice_and_covers(other: Ref, ext: Ref, old: Ref):
    r = old.r
    for k in (0, 1):
        lo, hi = ext.pos[k] - 0.5 * ext.length[k], ext.pos[k] + 0.5 * ext.length[k]
        cells = (hi - (old.pos[k] + 0.5 * old.length[k])) / r
        if abs(cells - round(cells)) > 1e-6:
            return False
        for m in (old, other):
            if m.pos[k] + 0.5 * m.length[k] > hi + 1e-9 or m.pos[k] - 0.5 * m.length[k] < lo - 1e-9:
                return False
    return True


@pytest.mark.parametrize("seed", range(8))
def test_add_data_from_extending_unaligned_maps_documented(seed):
    # docs/divergences.md "extendToInclude can lose data": we grow each side by the smallest
    # whole number of cells covering the other map. Geometry: asserted as documented. Data:
    # grid_map's copy loops (extendToInclude's, then addDataFrom's) run on our geometry.
    rng = np.random.default_rng(100 + seed)
    target, other = _pair(rng, aligned=False)
    overwrite, copy_all = (bool(v) for v in rng.integers(0, 2, 2))
    layers = [] if copy_all else ["height"]
    before, o = Ref.of(target), Ref.of(other)
    assert target.add_data_from(other, True, overwrite, copy_all, layers)
    r = before.r
    for k in (0, 1):
        old_max = before.pos[k] + 0.5 * before.length[k]
        old_min = before.pos[k] - 0.5 * before.length[k]
        new_max = target.position[k] + 0.5 * target.length[k]
        new_min = target.position[k] - 0.5 * target.length[k]
        o_max = o.pos[k] + 0.5 * o.length[k]
        o_min = o.pos[k] - 0.5 * o.length[k]
        grow_max = max(0, math.ceil((o_max - old_max) / r - 1e-9))
        grow_min = max(0, math.ceil((old_min - o_min) / r - 1e-9))
        assert new_max == pytest.approx(old_max + grow_max * r, abs=1e-9)
        assert new_min == pytest.approx(old_min - grow_min * r, abs=1e-9)
    ext = Ref(tuple(target.length), r, tuple(target.position), before.data)
    ext.pos = tuple(float(v) for v in target.position)
    ext.basic = list(before.basic)
    for cell in ext.cells():
        position = ext.position(cell)
        if before.inside(position):
            src = before.index(position)
            for name in ext.data:
                ext.data[name][cell] = before.data[name][src]
    want = cpp_add_data_from(ext, o, False, overwrite, copy_all, layers)
    _check_against(target, want)
    # no original cell is lost: every old cell centre is a cell of the extended map
    for cell in list(before.cells())[:: max(1, before.size[0])]:
        assert target.get_index(before.position(cell)) is not None


@pytest.mark.parametrize("seed", range(4))
def test_get_submap_geometry_and_data(seed):
    rng = np.random.default_rng(200 + seed)
    m = _random_map(rng)
    ref = Ref.of(m)
    for _ in range(25):
        q = tuple(float(v) for v in np.asarray(m.position) + rng.uniform(-0.6, 0.6, 2) * m.length)
        ql = tuple(float(v) for v in rng.uniform(0.05, 1.2, 2) * m.length)
        if not m.is_inside(q):
            continue
        sub = m.get_submap(q, ql)
        # getSubmapInformation (transcribed in test_conformance_geometry_reference.py) gives the
        # top-left cell; the submap holds the map's cells from there, unwrapped, start (0, 0).
        tl_p = (q[0] + 0.5 * ql[0], q[1] + 0.5 * ql[1])
        tl_p = tuple(
            min(max(tl_p[k], ref.pos[k] - 0.5 * ref.length[k]), ref.pos[k] + 0.5 * ref.length[k])
            for k in (0, 1)
        )
        assert tuple(sub.start_index) == (0, 0)
        n = tuple(int(v) for v in sub.size)
        top_left = m.get_index(sub.get_position((0, 0)))
        assert top_left is not None
        u0 = ref.unwrapped(tuple(int(v) for v in top_left))
        for name in m.layers:
            full = m.get_unwrapped(name)
            np.testing.assert_array_equal(
                sub[name], full[u0[0] : u0[0] + n[0], u0[1] : u0[1] + n[1]]
            )
        # the submap's cells coincide with the map's cells
        assert tuple(sub.get_position((0, 0))) == pytest.approx(
            ref.position(ref.buffer(u0)), abs=1e-9
        )
        assert sub.resolution == m.resolution
        assert tuple(sub.length) == (n[0] * m.resolution, n[1] * m.resolution)


def cpp_closest_position(ref: Ref, p):
    if ref.inside(p):
        return tuple(p)
    hx, hy = ref.length[0] * 0.5, ref.length[1] * 0.5
    max_x, min_x = ref.pos[0] + hx, ref.pos[0] - hx
    max_y, min_y = ref.pos[1] + hy, ref.pos[1] - hy
    x = min(p[0], max_x - EPS)
    y = min(p[1], max_y - EPS)
    return max(x, min_x + EPS), max(y, min_y + EPS)


@pytest.mark.parametrize(
    ("length", "res", "centre"),
    [
        ((1.0, 1.0), 0.05, (0.0, 0.0)),
        ((1.6, 1.2), 0.1, (0.1, -0.2)),
        ((6.0, 4.0), 0.2, (3.1, -5.0)),
    ],
)
def test_get_closest_position_in_map(length, res, centre):
    m = GridMap(["a"])
    m.set_geometry(length, res, centre)
    ref = Ref.of(m)
    rng = np.random.default_rng(7)
    half = np.asarray(m.length) / 2
    lo, hi = np.asarray(centre) - 2 * half, np.asarray(centre) + 2 * half
    for x, y in rng.uniform(lo, hi, (300, 2)):
        p = (float(x), float(y))
        want = cpp_closest_position(ref, p)
        got = tuple(float(v) for v in m.get_closest_position_in_map(p))
        assert m.is_inside(got)
        if ref.inside(want):
            assert got == want, p
        else:
            # documented divergence ("getClosestPositionInMap away from the origin"): grid_map's
            # absolute DBL_EPSILON vanishes beyond 1 m and leaves the point on the min edge; we
            # step it inwards, so it stays within a few ulps of grid_map's answer
            assert got == pytest.approx(want, rel=1e-14, abs=1e-15)


@pytest.mark.parametrize("centre_x", [3.0, 3.01, 2.99])
def test_closest_position_inside_for_min_edge_near_zero(centre_x):
    # Documented divergence "getClosestPositionInMap away from the origin": grid_map's clipped
    # x = min_x + DBL_EPSILON is still outside for a min edge near 0 on a map centred away from
    # 0 (e.g. 2.2e-16 on the (0, 6] map); ours must be inside and have an index.
    m = GridMap(["a"])
    m.set_geometry((6.0, 4.0), 0.2, (centre_x, -5.0))
    clipped = m.get_closest_position_in_map((-10.0, -5.0))
    ref = Ref.of(m)
    assert not ref.inside(cpp_closest_position(ref, (-10.0, -5.0)))  # grid_map's is outside
    assert m.is_inside(clipped)
    assert m.get_index(clipped) is not None
