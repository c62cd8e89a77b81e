"""Values of a layer at arbitrary positions: nearest, bilinear, cubic convolution, bicubic.

Semantics follow grid_map's ``GridMap::atPosition`` and ``CubicInterpolation.cpp``:

- ``nearest``: the cell containing the position.
- ``linear``: bilinear between the four cell centres around the position; where that 2×2 block
  leaves the map the nearest cell is used. A NaN among the four gives NaN (as in grid_map).
- ``cubic_convolution``: Keys' cubic convolution (a = −0.5) on the 4×4 cells around the cell
  containing the position (grid_map's stencil: samples at t = −1, 0, 1, 2 with t measured from
  that cell's centre towards +x / +y).
- ``cubic``: bicubic Hermite interpolation on the unit square of cell centres around the
  position, derivatives by central differences.

Both cubic methods clamp neighbours to the map's edge cells and fall back to ``linear`` when the
result is not finite; ``linear`` falls back to ``nearest``. Neighbours are taken in unwrapped
index space, so results are the same on a moved map as on an unmoved one (grid_map reads
neighbours across the buffer seam and wraps index −1 to the far edge; see docs/divergences.md).
Arithmetic is done in float64 from the float32 layer values and the result is rounded to
float32, as grid_map returns a float.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from gridmap import geometry as _g

if TYPE_CHECKING:
    from collections.abc import Sequence

    from gridmap.grid_map import GridMap

__all__ = ["METHODS", "at_position", "at_positions"]

METHODS = ("nearest", "linear", "cubic_convolution", "cubic")

# Keys' cubic convolution with a = −0.5, times 2 (grid_map multiplies the result by 0.5).
_CONVOLUTION = np.array(
    [[0.0, 2.0, 0.0, 0.0], [-1.0, 0.0, 1.0, 0.0], [2.0, -5.0, 4.0, -1.0], [-1.0, 3.0, -3.0, 1.0]]
)
_CONVOLUTION_ROWS = _CONVOLUTION.tolist()
# Bicubic Hermite coefficient matrix (coefficients = B · F · Bᵀ).
_BICUBIC = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [-3.0, 3.0, -2.0, -1.0], [2.0, -2.0, 1.0, 1.0]]
)
_BICUBIC_ROWS = _BICUBIC.tolist()
_PAD = 2  # how far beyond the map the cubic stencils reach (in cells)


def _check_method(method: Any) -> None:
    if method not in METHODS:
        raise ValueError(f"unknown interpolation method {method!r}; valid: {', '.join(METHODS)}")


class _Grid:
    """Geometry of a map in unwrapped index space, and reads of one layer through it."""

    def __init__(self, m: GridMap, layer: str) -> None:
        self.data = m.get(layer)
        self.flat = self.data.reshape(-1)
        self.n0, self.n1 = m._size
        self.s0, self.s1 = m._start
        self.r = m._resolution
        lx, ly = m._length
        self.length = (lx, ly)
        self.position = m._position
        # Centre of unwrapped cell (0, 0); cell u is at first − r·u.
        self.first_x = m._position[0] + (0.5 * lx - 0.5 * self.r)
        self.first_y = m._position[1] + (0.5 * ly - 0.5 * self.r)

    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Lookup tables unwrapped index k → buffer offset of cell k and of cell k − 1.

        Row offsets are multiplied by n1. Indices −1 and n (and n + 1) map to the edge cells:
        clamped, never wrapped.
        """
        k0 = np.arange(self.n0 + 1)
        k1 = np.arange(self.n1 + 1)

        def rows(k: np.ndarray) -> np.ndarray:
            return ((np.clip(k, 0, self.n0 - 1) + self.s0) % self.n0) * self.n1

        def cols(k: np.ndarray) -> np.ndarray:
            return (np.clip(k, 0, self.n1 - 1) + self.s1) % self.n1

        return rows(k0), rows(k0 - 1), cols(k1), cols(k1 - 1)

    def read(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Values at unwrapped indices (already in range), as float64."""
        if self.s0:
            u = u + self.s0
            u -= self.n0 * (u >= self.n0)
        if self.s1:
            v = v + self.s1
            v -= self.n1 * (v >= self.n1)
        return self.flat[u * self.n1 + v].astype(np.float64)

    def padded_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """Buffer offsets of unwrapped indices −PAD … n − 1 + PAD, clamped to the map's edges.

        Entry k + PAD is the flat-offset contribution of index k (rows × n1, columns × 1).
        """
        k0 = np.clip(np.arange(-_PAD, self.n0 + _PAD), 0, self.n0 - 1)
        k1 = np.clip(np.arange(-_PAD, self.n1 + _PAD), 0, self.n1 - 1)
        return ((k0 + self.s0) % self.n0) * self.n1, (k1 + self.s1) % self.n1


def _locate(g: _Grid, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    (lx, ly), (cx, cy) = g.length, g.position
    return _g._indices_from_points(pts, lx, ly, cx, cy, g.r, g.n0, g.n1, 0, 0)


def _block_corner(
    p: np.ndarray, first: float, r: float, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Along one axis: (index of the 2×2 block's min corner, offset from its centre in cells).

    The corner is the cell itself when the position is at or above its centre (the other
    corner is then the + neighbour, index − 1), else the − neighbour (index + 1).
    """
    d = p - (first - r * u)  # offset from the cell centre, in cells after the division
    d /= r
    below = d < 0.0
    d += below
    return u + below, d


def _linear(g: _Grid, px: np.ndarray, py: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear values; the nearest cell where the 2×2 block leaves the map."""
    u0, rx = _block_corner(px, g.first_x, g.r, u)
    v0, ry = _block_corner(py, g.first_y, g.r, v)
    row, row_plus_x, col, col_plus_y = g.tables()
    r0 = np.take(row, u0)
    r1 = np.take(row_plus_x, u0)
    c0 = np.take(col, v0)
    c1 = np.take(col_plus_y, v0)
    flat = g.flat
    f00 = np.take(flat, r0 + c0)
    f10 = np.take(flat, r1 + c0)
    f01 = np.take(flat, r0 + c1)
    f11 = np.take(flat, r1 + c1)
    fx = 1.0 - rx
    out = f00 * fx
    out += f10 * rx
    out *= 1.0 - ry
    lower = f01 * fx
    lower += f11 * rx
    lower *= ry
    out += lower
    # Where the 2×2 block leaves the map: the nearest cell (grid_map's fallback).
    if u0.min() < 1 or u0.max() >= g.n0 or v0.min() < 1 or v0.max() >= g.n1:
        edge = (u0 < 1) | (u0 >= g.n0) | (v0 < 1) | (v0 >= g.n1)
        out[edge] = g.read(u[edge], v[edge])
    return out


_CHUNK = 1 << 13  # positions per block: keeps the temporaries in cache and reuses them


class _Scratch:
    """The temporaries of one block of positions in :func:`_linear_blocked`, reused per block.

    ``weight`` holds the +x/+y neighbours' weights (rx, ry), ``flip`` the origin's (fx, fy),
    ``corner`` the origin's unwrapped index per axis and ``offsets`` the flat offsets of the
    origin's row, its +x row, its column and its +y column.
    """

    __slots__ = (
        "acc",
        "below",
        "corner",
        "edge",
        "flat_index",
        "flip",
        "lower",
        "offsets",
        "scratch",
        "value",
        "weight",
    )

    def __init__(self, size: int) -> None:
        self.weight = [np.empty(size), np.empty(size)]
        self.flip = [np.empty(size), np.empty(size)]
        self.corner = [np.empty(size, dtype=np.intp), np.empty(size, dtype=np.intp)]
        self.offsets = [np.empty(size, dtype=np.intp) for _ in range(4)]
        self.flat_index = np.empty(size, dtype=np.intp)
        self.value = np.empty(size, dtype=np.float32)
        self.acc, self.lower, self.scratch = np.empty(size), np.empty(size), np.empty(size)
        self.edge, self.below = np.empty(size, dtype=bool), np.empty(size, dtype=bool)

    def head(self, k: int) -> _Scratch:
        """Views of the first ``k`` entries (for the last, shorter block)."""
        out = object.__new__(_Scratch)
        for name in self.__slots__:
            value = getattr(self, name)
            setattr(out, name, [a[:k] for a in value] if isinstance(value, list) else value[:k])
        return out


def _block_corners(g: _Grid, block: np.ndarray, w: _Scratch) -> bool:
    """Origins and weights of a block; False (and nothing usable) unless strictly inside the map.

    The origin is ceil(t) of the continuous unwrapped index t = (first − p)/r. ``w.edge`` marks
    positions whose 2×2 block leaves the map (origin 0 or n).
    """
    for axis, (first, n) in enumerate(((g.first_x, g.n0), (g.first_y, g.n1))):
        t, origin = w.weight[axis], w.flip[axis]
        np.subtract(first, block[:, axis], out=t)
        t /= g.r
        # continuous unwrapped index: strictly inside the map ⇔ −0.5 < t < n − 0.5
        if not (t.min() > -0.5 + 1e-6 and t.max() < n - 0.5 - 1e-6):  # False for NaN
            return False
        np.ceil(t, out=origin)
        np.copyto(w.corner[axis], origin, casting="unsafe")
        np.subtract(origin, t, out=t)  # weight of the +x (+y) neighbour: (p − origin)/r
        # The block leaves the map where the origin is 0 or n: (origin − 1) as unsigned ≥ n − 1.
        np.subtract(w.corner[axis], 1, out=w.flat_index)
        np.greater_equal(w.flat_index.view(np.uintp), n - 1, out=w.below if axis else w.edge)
        if axis:
            w.edge |= w.below
    return True


def _corner_offsets(g: _Grid, row: np.ndarray, col: np.ndarray, w: _Scratch) -> None:
    """Flat offsets of the origins' rows/columns and of their +x/+y neighbours into ``w``."""
    n0, n1 = g.n0, g.n1
    offsets = w.offsets
    if g.s0 == 0 and g.s1 == 0:
        np.multiply(w.corner[0], n1, out=offsets[0])
        np.subtract(offsets[0], n1, out=offsets[1])
        np.copyto(offsets[2], w.corner[1])
        np.subtract(w.corner[1], 1, out=offsets[3])
        return
    # Buffer row/column of the origin from the table; its +x/+y neighbour is the one before it
    # in the buffer, except across the seam (origin in buffer row/column 0).
    for origin, table, step, wrap in ((0, row, n1, n0 * n1), (2, col, 1, n1)):
        np.take(table, w.corner[origin // 2], out=offsets[origin])
        np.subtract(offsets[origin], step, out=offsets[origin + 1])
        np.equal(offsets[origin], 0, out=w.below)
        if w.below.any():
            offsets[origin + 1][w.below] += wrap


def _bilinear_sum(flat: np.ndarray, w: _Scratch) -> np.ndarray:
    """(f00·fx + f10·rx)·fy + (f01·fx + f11·rx)·ry of the block, in ``w.acc``."""
    (rx, ry), (fx, fy), (r0, r1, c0, c1) = w.weight, w.flip, w.offsets
    np.subtract(1.0, rx, out=fx)
    np.subtract(1.0, ry, out=fy)
    for col, total, weight in ((c0, w.acc, fy), (c1, w.lower, ry)):
        np.add(r0, col, out=w.flat_index)
        np.take(flat, w.flat_index, out=w.value)
        np.multiply(w.value, fx, out=total)
        np.add(r1, col, out=w.flat_index)
        np.take(flat, w.flat_index, out=w.value)
        np.multiply(w.value, rx, out=w.scratch)
        np.add(total, w.scratch, out=total)
        np.multiply(total, weight, out=total)
    w.acc += w.lower
    return w.acc


def _linear_blocked(g: _Grid, pts: np.ndarray, out: np.ndarray) -> None:
    """Bilinear into ``out`` (NaN outside the map).

    The fast path for blocks of positions strictly inside the map (others: the general path),
    in cache-sized blocks with preallocated temporaries: the block's origin
    (min-x/min-y corner) is ceil(t) of the continuous unwrapped index t = (first − p)/r. This
    equals grid_map's choice except within rounding of a cell centre, where the other corner
    has weight ~0 and the value agrees unless that corner is NaN. So positions there (when the
    layer has NaN), and positions whose block leaves the map (grid_map: nearest cell), are
    redone by the exact general path. The sum is ordered differently from grid_map's: results
    can differ from the scalar form by one float32 ulp.
    """
    row, _, col, _ = g.tables()
    flat = g.flat
    n0, n1 = g.n0, g.n1
    has_nan = bool(np.isnan(flat).any())
    size = min(_CHUNK, len(pts))
    scratch = _Scratch(size)
    redo = []
    general = []  # blocks with positions outside or on an edge: the general path
    for start in range(0, len(pts), size):
        block = pts[start : start + size]
        k = len(block)
        w = scratch if k == size else scratch.head(k)
        if not _block_corners(g, block, w):
            general.append((start, k))
            continue
        _corner_offsets(g, row, col, w)
        edge, below = w.edge, w.below
        if has_nan:
            # Within rounding of a cell centre grid_map may pick the other block; with NaN in
            # the layer that can matter (NaN · 0), so redo those positions exactly.
            for axis in (0, 1):
                np.subtract(w.weight[axis], 0.5, out=w.scratch)
                np.abs(w.scratch, out=w.scratch)
                np.greater(w.scratch, 0.5 - 1e-9, out=below)
                edge |= below
        if edge.any():  # keep the gathers in range; these positions are redone below
            for offset in w.offsets[:2]:  # rows
                np.clip(offset, 0, n0 * n1 - n1, out=offset)
            for offset in w.offsets[2:]:  # columns
                np.clip(offset, 0, n1 - 1, out=offset)
            redo.append(start + np.flatnonzero(edge))
        out[start : start + k] = _bilinear_sum(flat, w)
    if redo:
        where = np.unique(np.concatenate(redo))
        sel = pts[where]
        idx, _ = _locate(g, sel)
        out[where] = _linear(g, sel[:, 0], sel[:, 1], idx[:, 0], idx[:, 1])
    for start, k in general:
        out[start : start + k] = _evaluate_all(g, "linear", pts[start : start + k])


def _keys_weights(t: np.ndarray) -> list[np.ndarray]:
    """Weights of the samples at −1, 0, 1, 2: ½ (1, t, t², t³) · M (Keys, a = −0.5)."""
    t2 = t * t
    t3 = t2 * t
    return [
        0.5 * (-t + 2.0 * t2 - t3),
        0.5 * (2.0 - 5.0 * t2 + 3.0 * t3),
        0.5 * (t + 4.0 * t2 - 3.0 * t3),
        0.5 * (t3 - t2),
    ]


def _hermite_weights(t: np.ndarray) -> list[np.ndarray]:
    """Weights of (f0, f1, f0', f1'): (1, t, t², t³) · B, the cubic Hermite basis."""
    t2 = t * t
    t3 = t2 * t
    return [1.0 - 3.0 * t2 + 2.0 * t3, 3.0 * t2 - 2.0 * t3, t - 2.0 * t2 + t3, t3 - t2]


def _weighted_sum(values: list[np.ndarray], weights: list[np.ndarray]) -> np.ndarray:
    out = values[0] * weights[0]
    for value, weight in zip(values[1:], weights[1:], strict=True):
        out += value * weight
    return out


def _cubic_convolution(
    g: _Grid, px: np.ndarray, py: np.ndarray, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    r = g.r
    tx = (px - (g.first_x - r * u)) / r
    ty = (py - (g.first_y - r * v)) / r
    rows, cols = g.padded_tables()
    flat = g.flat
    # samples t = −1, 0, 1, 2 are the indices +1, 0, −1, −2 (index decreases towards +x / +y);
    # offsets clamp to the map's edges, never wrap
    row_off = [np.take(rows, u + (_PAD + d)) for d in (1, 0, -1, -2)]
    col_off = [np.take(cols, v + (_PAD + d)) for d in (1, 0, -1, -2)]
    # grid_map: b_ky = ½ tᵀ (M f_ky) along x for each of the 4 rows, then the same along y;
    # ½ tᵀ M are the weights of Keys' kernel (written out: no small-matrix BLAS calls).
    weight_x, weight_y = _keys_weights(tx), _keys_weights(ty)
    per_row = [
        _weighted_sum([np.take(flat, ro + co).astype(np.float64) for ro in row_off], weight_x)
        for co in col_off
    ]
    return _weighted_sum(per_row, weight_y)


def _cubic(g: _Grid, px: np.ndarray, py: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    r = g.r
    # Unit square of cell centres around the position: "left" = lower x (higher index).
    above_x = px > g.first_x - r * u
    above_y = py > g.first_y - r * v
    left = np.clip(np.where(above_x, u, u + 1), 0, g.n0 - 1)
    right = np.clip(np.where(above_x, u - 1, u), 0, g.n0 - 1)
    bottom = np.clip(np.where(above_y, v, v + 1), 0, g.n1 - 1)
    top = np.clip(np.where(above_y, v - 1, v), 0, g.n1 - 1)
    rows, cols = g.padded_tables()
    # Offsets of each corner's index and its ±1 neighbours (clamped): [corner][−1, 0, +1].
    row_off = [[np.take(rows, c + d + _PAD) for d in (-1, 0, 1)] for c in (left, right)]
    col_off = [[np.take(cols, c + d + _PAD) for d in (-1, 0, 1)] for c in (bottom, top)]
    flat = g.flat

    def rd(a: int, da: int, b: int, db: int) -> np.ndarray:
        return np.take(flat, row_off[a][da + 1] + col_off[b][db + 1]).astype(np.float64)

    # F = [[f, f_y], [f_x, f_xy]] at the corners (a: left/right, b: bottom/top), central
    # differences in scaled coordinates as grid_map computes them
    f: list[list[Any]] = [[None] * 4 for _ in range(4)]
    for a in (0, 1):
        for b in (0, 1):
            f[a][b] = rd(a, 0, b, 0)
            f[2 + a][b] = (rd(a, -1, b, 0) - rd(a, 1, b, 0)) / (2.0 * r) * r
            f[a][2 + b] = (rd(a, 0, b, -1) - rd(a, 0, b, 1)) / (2.0 * r) * r
            mixed = rd(a, -1, b, -1) - rd(a, -1, b, 1) - rd(a, 1, b, -1) + rd(a, 1, b, 1)
            f[2 + a][2 + b] = mixed / (4.0 * r * r) * r * r
    tx = (px - (g.first_x - r * left)) / r
    ty = (py - (g.first_y - r * bottom)) / r
    # xᵀ (B F Bᵀ) y = (Bᵀ x)ᵀ F (Bᵀ y)
    weight_x, weight_y = _hermite_weights(tx), _hermite_weights(ty)
    return _weighted_sum([_weighted_sum(f[i], weight_y) for i in range(4)], weight_x)


def _evaluate(  # noqa: PLR0917
    g: _Grid, method: str, px: np.ndarray, py: np.ndarray, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """Values for positions inside the map, with grid_map's fallback chain."""
    if method == "nearest":
        return g.read(u, v)
    if method == "linear":
        return _linear(g, px, py, u, v)
    with np.errstate(invalid="ignore", over="ignore"):
        fn = _cubic if method == "cubic" else _cubic_convolution
        out = fn(g, px, py, u, v)
    bad = ~np.isfinite(out)
    if bad.any():
        out[bad] = _linear(g, px[bad], py[bad], u[bad], v[bad])
    return out


def at_positions(m: GridMap, layer: str, positions: Any, method: str = "nearest") -> np.ndarray:
    """Vectorized ``at_position``: float32 values for (N, 2) positions, NaN outside the map."""
    _check_method(method)
    pts = _g._as_points(positions, "positions", np.float64)
    g = _Grid(m, layer)
    out = np.full(len(pts), np.nan, dtype=np.float32)
    if m._resolution == 0.0 or len(pts) == 0:
        return out
    if method == "linear":
        _linear_blocked(g, pts, out)
    else:
        out[:] = _evaluate_all(g, method, pts)
    return out


def _evaluate_all(g: _Grid, method: str, pts: np.ndarray) -> np.ndarray:
    """The general (exact) path: values for (N, 2) positions, NaN outside the map."""
    out = np.full(len(pts), np.nan)
    idx, inside = _locate(g, pts)
    if inside.all():
        out[:] = _evaluate(g, method, pts[:, 0], pts[:, 1], idx[:, 0], idx[:, 1])
    elif inside.any():
        sel = pts[inside]
        out[inside] = _evaluate(g, method, sel[:, 0], sel[:, 1], idx[inside, 0], idx[inside, 1])
    return out


def at_position(
    m: GridMap, layer: str, position: Sequence[float], method: str = "nearest"
) -> float:
    """Value of ``layer`` at ``position``; IndexError when the position is outside the map."""
    _check_method(method)
    arr = m.get(layer)
    px, py = _g._float_pair(position, "position")
    idx = m._index(px, py) if m._resolution else None
    if idx is None:
        raise IndexError(f"position ({px}, {py}) is outside the map")
    if method == "nearest":
        return float(arr[idx])
    if method == "linear":
        return _linear_scalar(m, arr, px, py)
    cubic = _cubic_scalar if method == "cubic" else _cubic_convolution_scalar
    value = cubic(_ScalarGrid(m, arr), px, py)
    if math.isfinite(value):
        return float(np.float32(value))
    return _linear_scalar(m, arr, px, py)


class _ScalarGrid:
    """One layer read in unwrapped index space, clamped to the map (pure Python, one position)."""

    def __init__(self, m: GridMap, arr: np.ndarray) -> None:
        self.arr = arr
        (self.n0, self.n1), (self.s0, self.s1), self.r = m._size, m._start, m._resolution
        (lx, ly), (cx, cy) = m._length, m._position
        self.length, self.position = (lx, ly), (cx, cy)
        self.first_x = cx + (0.5 * lx - 0.5 * self.r)
        self.first_y = cy + (0.5 * ly - 0.5 * self.r)

    def cell(self, px: float, py: float) -> tuple[int, int]:
        (lx, ly), (cx, cy) = self.length, self.position
        idx = _g._index_from_position(px, py, lx, ly, cx, cy, self.r, self.n0, self.n1, 0, 0)
        assert idx is not None
        return idx

    def __call__(self, u: int, v: int) -> float:
        u = 0 if u < 0 else (self.n0 - 1 if u >= self.n0 else u)
        v = 0 if v < 0 else (self.n1 - 1 if v >= self.n1 else v)
        return float(self.arr[(u + self.s0) % self.n0, (v + self.s1) % self.n1])


def _convolve(t: float, f: Sequence[float]) -> float:
    """Keys' cubic convolution on samples at t = −1, 0, 1, 2 (grid_map's convolve1D)."""
    temp = [sum(c * x for c, x in zip(row, f, strict=True)) for row in _CONVOLUTION_ROWS]
    return 0.5 * (temp[0] + t * temp[1] + t * t * temp[2] + t * t * t * temp[3])


def _cubic_convolution_scalar(g: _ScalarGrid, px: float, py: float) -> float:
    u, v = g.cell(px, py)
    r = g.r
    tx = (px - (g.first_x - r * u)) / r
    ty = (py - (g.first_y - r * v)) / r
    rows = [
        _convolve(tx, [g(u + 1, vv), g(u, vv), g(u - 1, vv), g(u - 2, vv)])
        for vv in (v + 1, v, v - 1, v - 2)
    ]
    return _convolve(ty, rows)


def _cubic_scalar(g: _ScalarGrid, px: float, py: float) -> float:
    u, v = g.cell(px, py)
    r = g.r
    n0, n1 = g.n0, g.n1
    above_x = px > g.first_x - r * u
    above_y = py > g.first_y - r * v
    left = min(max(u if above_x else u + 1, 0), n0 - 1)
    right = min(max(u - 1 if above_x else u, 0), n0 - 1)
    bottom = min(max(v if above_y else v + 1, 0), n1 - 1)
    top = min(max(v - 1 if above_y else v, 0), n1 - 1)
    f = [[0.0] * 4 for _ in range(4)]
    for a, ua in enumerate((left, right)):
        for b, vb in enumerate((bottom, top)):
            f[a][b] = g(ua, vb)
            f[2 + a][b] = (g(ua - 1, vb) - g(ua + 1, vb)) / (2.0 * r) * r
            f[a][2 + b] = (g(ua, vb - 1) - g(ua, vb + 1)) / (2.0 * r) * r
            mixed = g(ua - 1, vb - 1) - g(ua - 1, vb + 1) - g(ua + 1, vb - 1) + g(ua + 1, vb + 1)
            f[2 + a][2 + b] = mixed / (4.0 * r * r) * r * r
    tx = (px - (g.first_x - r * left)) / r
    ty = (py - (g.first_y - r * bottom)) / r
    b = _BICUBIC_ROWS
    # coefficients = B · F · Bᵀ
    fb = [[sum(f[i][k] * b[j][k] for k in range(4)) for j in range(4)] for i in range(4)]
    coeff = [[sum(b[i][k] * fb[k][j] for k in range(4)) for j in range(4)] for i in range(4)]
    xs = (1.0, tx, tx * tx, tx * tx * tx)
    ys = (1.0, ty, ty * ty, ty * ty * ty)
    return sum(xs[i] * sum(coeff[i][j] * ys[j] for j in range(4)) for i in range(4))


def _linear_scalar(m: GridMap, arr: np.ndarray, px: float, py: float) -> float:
    """Pure-Python bilinear for one position (same arithmetic as the vectorized form)."""
    (n0, n1), (s0, s1), r = m._size, m._start, m._resolution
    (lx, ly), (cx, cy) = m._length, m._position
    unwrapped = _g._index_from_position(px, py, lx, ly, cx, cy, r, n0, n1, 0, 0)
    assert unwrapped is not None
    u, v = unwrapped
    first_x = cx + (0.5 * lx - 0.5 * r)
    first_y = cy + (0.5 * ly - 0.5 * r)
    u0 = u + (px < first_x - r * u)
    v0 = v + (py < first_y - r * v)

    def read(i: int, j: int) -> float:
        return float(arr[(i + s0) % n0, (j + s1) % n1])

    if not (1 <= u0 < n0 and 1 <= v0 < n1):
        return read(u, v)
    rx = (px - (first_x - r * u0)) / r
    ry = (py - (first_y - r * v0)) / r
    fx, fy = 1.0 - rx, 1.0 - ry
    value = (
        read(u0, v0) * fx * fy
        + read(u0 - 1, v0) * rx * fy
        + read(u0, v0 - 1) * fx * ry
        + read(u0 - 1, v0 - 1) * rx * ry
    )
    return float(np.float32(value)) if math.isfinite(value) else value
