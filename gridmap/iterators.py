"""Iterators over the cells of a grid map, in grid_map's order, with vectorized fast paths.

Every iterator takes a snapshot of the map's geometry when it is created (as grid_map's do),
can be iterated any number of times, yields buffer index tuples ``(i, j)`` and offers
``indices()`` → (N, 2) int array in the same order and ``mask()`` → bool array of shape
``size`` in buffer order. Both are computed with whole-array numpy operations over the
region's bounding submap; iterating in Python simply walks ``indices()``.

Orders (identical to grid_map_core):

* :class:`GridMapIterator` walks the storage in column-major order (i fastest).
* :class:`SubmapIterator`, :class:`CircleIterator`, :class:`EllipseIterator` and
  :class:`PolygonIterator` walk their bounding submap row by row (j fastest) in unwrapped
  order and keep the cells whose centre is inside the shape.
* :class:`LineIterator` is Bresenham's line in unwrapped index space from the start cell to
  the end cell, both included; positions outside the map are first moved along the line
  into it, as grid_map does.
* :class:`SpiralIterator` yields the centre cell, then rings of growing index distance.
* :class:`SlidingWindowIterator` walks like :class:`GridMapIterator` and also yields the
  window of layer data around each cell.

Where grid_map has a bug (spiral on a moved map, the ellipse's oversized bounding box, an
empty spiral ring), the correct behaviour is implemented; see docs/divergences.md.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gridmap import geometry as _geometry
from gridmap.polygon import Polygon, _as_point

if TYPE_CHECKING:
    from gridmap.geometry import BufferRegion
    from gridmap.grid_map import GridMap

__all__ = [
    "CircleIterator",
    "EllipseIterator",
    "GridMapIterator",
    "LineIterator",
    "PolygonIterator",
    "SlidingWindowIterator",
    "SpiralIterator",
    "SubmapIterator",
]

_EPS = float(np.finfo(np.float64).eps)
_EDGE_HANDLINGS = ("crop", "inside", "empty", "mean")


# --------------------------------------------------------------------------------------------
# argument checks


def _int_pair(value: ArrayLike, name: str) -> NDArray[np.intp]:
    try:
        arr = np.asarray(value).reshape(-1)
        whole = arr.shape == (2,) and (
            np.issubdtype(arr.dtype, np.integer)
            or bool(np.all(np.isfinite(arr)) and np.all(np.mod(arr, 1) == 0))
        )
    except (TypeError, ValueError):
        whole = False
    if not whole:
        raise ValueError(f"{name} must be a pair of integers, got {value!r}")
    return arr.astype(np.intp)


def _finite_number(value: Any, name: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a number, got {value!r}") from error
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def _radius(value: Any) -> float:
    radius = _finite_number(value, "radius")
    if radius < 0:
        raise ValueError(f"radius must not be negative, got {radius}")
    return radius


# --------------------------------------------------------------------------------------------
# geometry snapshot


class _Geometry:
    """The map geometry an iterator works with, captured at construction."""

    def __init__(self, grid_map: GridMap) -> None:
        size = np.asarray(grid_map.size, dtype=np.intp)
        if size.shape != (2,) or np.any(size <= 0) or not grid_map.resolution > 0:
            raise ValueError("the map has no geometry; call set_geometry() before iterating")
        self.size = size
        self.start = np.asarray(grid_map.start_index, dtype=np.intp) % size
        self.resolution = float(grid_map.resolution)
        self.position = np.asarray(grid_map.position, dtype=np.float64)
        self.length = np.asarray(grid_map.length, dtype=np.float64)
        # Centre of unwrapped cell (0, 0); cell u is at first_cell − r·u (grid_map's order).
        self.first_cell = self.position + (0.5 * self.length - 0.5 * self.resolution)
        # Plain-number copies for the scalar corner computations and for array shapes.
        self._length_xy = (float(self.length[0]), float(self.length[1]))
        self._position_xy = (float(self.position[0]), float(self.position[1]))
        self.shape = (int(size[0]), int(size[1]))

    def row_x(self, first: int, count: int) -> NDArray[np.float64]:
        """x of the cell centres of unwrapped rows first … first + count − 1."""
        return self.first_cell[0] - self.resolution * np.arange(first, first + count)

    def col_y(self, first: int, count: int) -> NDArray[np.float64]:
        """y of the cell centres of unwrapped columns first … first + count − 1."""
        return self.first_cell[1] - self.resolution * np.arange(first, first + count)

    def to_buffer(self, unwrapped: NDArray[np.intp]) -> NDArray[np.intp]:
        """Buffer indices (N, 2) of unwrapped indices (N, 2)."""
        if not self.start.any():
            return unwrapped
        return (unwrapped + self.start) % self.size

    def buffer_cell(self, unwrapped: NDArray[np.intp]) -> tuple[int, int]:
        """Buffer index of one unwrapped index, as plain ints."""
        b0, b1 = ((unwrapped + self.start) % self.size).tolist()
        return b0, b1

    def to_unwrapped(self, buffer_index: NDArray[np.intp]) -> NDArray[np.intp]:
        """Unwrapped indices of buffer indices."""
        return (buffer_index - self.start) % self.size

    def raw_unwrapped_index(self, position: NDArray[np.float64]) -> NDArray[np.intp]:
        """grid_map's index of a position, without range check: trunc(−((p − L/2) − P)/r)."""
        v = -(((position - 0.5 * self.length) - self.position) / self.resolution)
        return np.trunc(v).astype(np.intp)

    def bounded_unwrapped_index(self, position: NDArray[np.float64]) -> tuple[int, int]:
        """Unwrapped index of a position first moved into the map (boundPositionToRange)."""
        bx, by = _geometry.bound_position_to_range(
            (float(position[0]), float(position[1])), self._length_xy, self._position_xy
        )
        index = []
        for p, length, centre, n in zip(
            (float(bx), float(by)), self._length_xy, self._position_xy, self.shape, strict=True
        ):
            i = math.trunc(-(((p - 0.5 * length) - centre) / self.resolution))
            index.append(min(max(i, 0), n - 1))
        return index[0], index[1]

    def corner_submap(
        self, max_corner: NDArray[np.float64], min_corner: NDArray[np.float64]
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Unwrapped start index and size of the submap between two corner positions."""
        s0, s1 = self.bounded_unwrapped_index(max_corner)
        e0, e1 = self.bounded_unwrapped_index(min_corner)
        return np.array((s0, s1), dtype=np.intp), np.array((e0 - s0 + 1, e1 - s1 + 1), np.intp)

    def inside_map(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """checkIfPositionWithinMap for (N, 2) points: −((p − P) − L/2) ∈ [0, L)."""
        t = -((points - self.position) - 0.5 * self.length)
        return np.all((t >= 0.0) & (t < self.length), axis=1)


def _scatter_block(
    geometry: _Geometry, block: NDArray[np.bool_], start: NDArray[np.intp]
) -> NDArray[np.bool_]:
    """Full buffer-order mask holding ``block`` at unwrapped ``start`` (≤ 4 slice copies)."""
    n0, n1 = geometry.shape
    mask = np.zeros((n0, n1), dtype=bool)
    b0, b1 = geometry.buffer_cell(start)
    rows = _wrapped_slices(b0, block.shape[0], n0)
    cols = _wrapped_slices(b1, block.shape[1], n1)
    for dst_rows, src_rows in rows:
        for dst_cols, src_cols in cols:
            mask[dst_rows, dst_cols] = block[src_rows, src_cols]
    return mask


def _wrapped_slices(first: int, count: int, size: int) -> list[tuple[slice, slice]]:
    """(destination, source) slice pairs covering ``count`` cells from ``first``, wrapping."""
    head = min(count, size - first)
    pieces = [(slice(first, first + head), slice(0, head))]
    if count > head:
        pieces.append((slice(0, count - head), slice(head, count)))
    return pieces


def _interval_offsets(
    first: NDArray[np.intp], stop: NDArray[np.intp], n_cols: int
) -> tuple[NDArray[np.unsignedinteger], NDArray[np.unsignedinteger]]:
    """Column offsets from each row's first inside column and the run widths, unsigned.

    ``offset < width`` is then the block mask: columns left of the run wrap around to large
    unsigned values. Small integer types keep this to one cheap pass over the block.
    """
    signed, unsigned = (np.int16, np.uint16) if n_cols < 2**15 else (np.int64, np.uint64)
    cols = np.arange(n_cols, dtype=signed)
    offset = (cols[None, :] - first.astype(signed)[:, None]).view(unsigned)
    width = np.maximum(stop - first, 0).astype(unsigned)[:, None]
    return offset, width


def _runs_mask(
    geometry: _Geometry, b0: int, b1: int, first: NDArray[np.intp], stop: NDArray[np.intp]
) -> NDArray[np.bool_]:
    """Full buffer-order mask from one run of columns per block row, written in one pass.

    Block row k is buffer row (b0 + k) mod n0 with True on buffer columns b1 + [first, stop);
    the columns must not wrap. The flat mask is then alternating False/True runs, which
    ``np.repeat`` writes directly (no zero fill, no temporary block).
    """
    n0, n1 = geometry.shape
    ni = first.shape[0]
    width = np.maximum(stop - first, 0)
    rows = np.arange(b0, b0 + ni)
    if b0 + ni > n0:  # rows wrap: emit the runs in increasing buffer row order
        head = n0 - b0
        order = np.concatenate([np.arange(head, ni), np.arange(head)])
        rows, first, width = rows[order] % n0, first[order], width[order]
    run_start = rows * n1 + (b1 + first)
    run_end = run_start + width
    counts = np.empty(2 * ni + 1, dtype=np.intp)
    counts[1::2] = width
    counts[0] = run_start[0]
    counts[2:-1:2] = run_start[1:] - run_end[:-1]
    counts[-1] = n0 * n1 - run_end[-1]
    values = np.zeros(2 * ni + 1, dtype=bool)
    values[1::2] = True
    return np.repeat(values, counts).reshape(n0, n1)


def _storage_order(n0: int, n1: int) -> NDArray[np.intp]:
    """Every buffer index (N, 2) in storage (column-major, i fastest) order."""
    linear = np.arange(n0 * n1)
    return np.column_stack([linear % n0, linear // n0])


def _readonly(array: NDArray[Any]) -> NDArray[Any]:
    array.flags.writeable = False
    return array


# --------------------------------------------------------------------------------------------
# base classes


class _CellIterator:
    """Common behaviour: lazily computed, cached ``indices()``; iteration walks them."""

    def __init__(self, grid_map: GridMap) -> None:
        self._geometry = _Geometry(grid_map)
        self._indices: NDArray[np.intp] | None = None

    def _compute_indices(self) -> NDArray[np.intp]:
        raise NotImplementedError

    def indices(self) -> NDArray[np.intp]:
        """Buffer indices (N, 2) in iteration order (read-only array)."""
        if self._indices is None:
            self._indices = _readonly(np.ascontiguousarray(self._compute_indices(), np.intp))
        return self._indices

    def mask(self) -> NDArray[np.bool_]:
        """Bool array of shape ``size`` (buffer order), True on the visited cells."""
        n0, n1 = self._geometry.shape
        mask = np.zeros((n0, n1), dtype=bool)
        idx = self.indices()
        mask[idx[:, 0], idx[:, 1]] = True
        return mask

    def __iter__(self) -> Iterator[tuple[int, int]]:
        yield from map(tuple, self.indices().tolist())

    def __len__(self) -> int:
        return int(self.indices().shape[0])

    def __repr__(self) -> str:
        g = self._geometry
        return (
            f"{type(self).__name__}(map size {g.size.tolist()}, "
            f"start index {g.start.tolist()}, {len(self)} cells)"
        )


class _SubmapRegion(_CellIterator):
    """A region walked over its bounding submap (unwrapped ``_start``, ``_size``)."""

    _start: NDArray[np.intp]
    _size: NDArray[np.intp]

    def _block(self) -> NDArray[np.bool_] | None:
        """Inside test of every cell of the bounding submap (None: all inside)."""
        raise NotImplementedError

    @property
    def submap_start_index(self) -> NDArray[np.intp]:
        """Buffer index of the bounding submap's first (max x, max y) cell."""
        return (self._start + self._geometry.start) % self._geometry.size

    @property
    def submap_size(self) -> NDArray[np.intp]:
        """Size of the bounding submap."""
        return self._size.copy()

    def _row_intervals(self) -> tuple[NDArray[np.intp], NDArray[np.intp]] | None:
        """Optional fast path: per submap row the inside columns [first, stop)."""
        return None

    def _inside_block(self) -> NDArray[np.bool_]:
        """``_block()`` with None (all inside) made explicit."""
        block = self._block()
        return np.ones(tuple(int(v) for v in self._size), dtype=bool) if block is None else block

    def _full_block(self) -> NDArray[np.bool_]:
        intervals = self._row_intervals()
        if intervals is not None:
            offset, width = _interval_offsets(*intervals, int(self._size[1]))
            return offset < width
        return self._inside_block()

    def _compute_indices(self) -> NDArray[np.intp]:
        if np.any(self._size <= 0):
            return np.empty((0, 2), dtype=np.intp)
        nj = int(self._size[1])
        intervals = self._row_intervals()
        if intervals is not None:
            first, stop = intervals
            counts = np.maximum(stop - first, 0)
            ii = np.repeat(np.arange(counts.shape[0]), counts)
            # column = first of the row + position within the row's run
            run_start = np.cumsum(counts) - counts
            jj = np.arange(ii.shape[0]) - np.repeat(run_start - first, counts)
        else:
            block = self._inside_block()
            ii, jj = np.divmod(np.flatnonzero(block), nj)  # row-major: j fastest, as grid_map
        unwrapped = np.empty((ii.shape[0], 2), dtype=np.intp)
        unwrapped[:, 0] = ii
        unwrapped[:, 0] += self._start[0]
        unwrapped[:, 1] = jj
        unwrapped[:, 1] += self._start[1]
        return self._geometry.to_buffer(unwrapped)

    def mask(self) -> NDArray[np.bool_]:
        """Bool array of shape ``size`` (buffer order), True on the region's cells."""
        if np.any(self._size <= 0):
            return np.zeros(self._geometry.shape, dtype=bool)
        intervals = self._row_intervals()
        if intervals is None:
            return _scatter_block(self._geometry, self._full_block(), self._start)
        g = self._geometry
        b0, b1 = g.buffer_cell(self._start)
        if b1 + int(self._size[1]) <= g.shape[1]:
            return _runs_mask(g, b0, b1, *intervals)
        # Compare straight into the (up to four) buffer pieces of the mask: no block copy.
        offset, width = _interval_offsets(*intervals, int(self._size[1]))
        mask = np.zeros(g.shape, dtype=bool)
        for dst_rows, src_rows in _wrapped_slices(b0, offset.shape[0], g.shape[0]):
            for dst_cols, src_cols in _wrapped_slices(b1, offset.shape[1], g.shape[1]):
                np.less(offset[src_rows, src_cols], width[src_rows], out=mask[dst_rows, dst_cols])
        return mask


# --------------------------------------------------------------------------------------------
# whole map and submap


class GridMapIterator(_CellIterator):
    """Every cell, in storage (column-major buffer) order, as grid_map's GridMapIterator."""

    def _compute_indices(self) -> NDArray[np.intp]:
        return _storage_order(*self._geometry.shape)

    def mask(self) -> NDArray[np.bool_]:
        """All True."""
        return np.ones(self._geometry.shape, dtype=bool)


class SubmapIterator(_SubmapRegion):
    """The cells of a rectangular submap, row by row in unwrapped order.

    ``start_index`` is the buffer index of the submap's max-x/max-y corner cell and ``size``
    its number of cells. As in grid_map, a submap reaching past the map's last unwrapped row or
    column continues at the first one (so the regions ``GridMap.move`` returns can be walked);
    ValueError for a start index outside the map or a size larger than the map.
    """

    def __init__(self, grid_map: GridMap, start_index: ArrayLike, size: ArrayLike) -> None:
        super().__init__(grid_map)
        geometry = self._geometry
        buffer_start = _int_pair(start_index, "start_index")
        submap_size = _int_pair(size, "size")
        if np.any(buffer_start < 0) or np.any(buffer_start >= geometry.size):
            raise ValueError(
                f"start_index {buffer_start.tolist()} is outside the map of size "
                f"{geometry.size.tolist()}"
            )
        if np.any(submap_size < 0) or np.any(submap_size > geometry.size):
            raise ValueError(
                f"size must be between 0 and the map size {geometry.size.tolist()}, "
                f"got {submap_size.tolist()}"
            )
        self._start = geometry.to_unwrapped(buffer_start)
        self._size = submap_size

    def _compute_indices(self) -> NDArray[np.intp]:
        ni, nj = (int(v) for v in self._size)
        n0, n1 = self._geometry.shape
        rows = (np.arange(ni) + self._start[0]) % n0
        cols = (np.arange(nj) + self._start[1]) % n1
        unwrapped = np.empty((ni * nj, 2), dtype=np.intp)
        unwrapped[:, 0] = np.repeat(rows, nj)
        unwrapped[:, 1] = np.tile(cols, ni)
        return self._geometry.to_buffer(unwrapped)

    @classmethod
    def from_buffer_region(cls, grid_map: GridMap, region: BufferRegion) -> SubmapIterator:
        """The cells of one buffer region (e.g. one returned by ``GridMap.move``)."""
        return cls(grid_map, region.start_index, region.size)

    def _block(self) -> None:
        return None


# --------------------------------------------------------------------------------------------
# circle, ellipse, polygon


class CircleIterator(_SubmapRegion):
    """Cells whose centre lies within ``radius`` of ``center`` (distance² ≤ radius²)."""

    def __init__(self, grid_map: GridMap, center: ArrayLike, radius: float) -> None:
        super().__init__(grid_map)
        self.center = _as_point(center, "center")
        self.radius = _radius(radius)
        self._start, self._size = self._geometry.corner_submap(
            self.center + self.radius, self.center - self.radius
        )

    def _row_intervals(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """First and one-past-last inside column of every row of the bounding submap.

        For a fixed row, dx² + dy² is unimodal along the row, so the inside cells form one
        run. Its ends come from ``searchsorted`` on the two sorted halves of dy², corrected
        by evaluating the exact predicate fl(dx² + dy²) ≤ r² at the boundary.
        """
        g = self._geometry
        ni, nj = (int(v) for v in self._size)
        dx = g.row_x(int(self._start[0]), ni) - self.center[0]
        dy = g.col_y(int(self._start[1]), nj) - self.center[1]
        dx2 = dx * dx
        dy2 = dy * dy
        limit = self.radius * self.radius
        split = int(np.count_nonzero(dy >= 0.0))  # dy decreases along the row
        first_half = dy2[:split][::-1]  # ascending
        second_half = dy2[split:]  # ascending
        approximate = limit - dx2
        n_first = _count_within(first_half, dx2, approximate, limit)
        n_second = _count_within(second_half, dx2, approximate, limit)
        return split - n_first, split + n_second


def _count_within(
    ascending: NDArray[np.float64],
    offset: NDArray[np.float64],
    approximate: NDArray[np.float64],
    limit: float,
) -> NDArray[np.intp]:
    """Per row: how many leading values v of ``ascending`` satisfy fl(offset + v) ≤ limit."""
    count = np.searchsorted(ascending, approximate, side="right")
    # Padding makes padded[count] the last value counted and padded[count + 1] the next one.
    padded = np.concatenate(([-np.inf], ascending, [np.inf]))
    while True:  # the estimate is off by at most a cell or so; step until exact
        drop = offset + padded[count] > limit
        grow = offset + padded[count + 1] <= limit  # exclusive with drop (sorted values)
        if not (drop.any() or grow.any()):
            return count
        count = count - drop + grow


class EllipseIterator(_SubmapRegion):
    """Cells whose centre lies inside an ellipse of full axis ``length`` rotated by ``rotation``.

    The inside test is grid_map's: with T = [[cos θ, sin θ], [sin θ, −cos θ]] and
    d = p − center, Σ (T·d)² / (length/2)² ≤ 1. The bounding submap is the ellipse's tight
    box (grid_map's is twice too large; the cells visited are the same).
    """

    def __init__(
        self, grid_map: GridMap, center: ArrayLike, length: ArrayLike, rotation: float = 0.0
    ) -> None:
        super().__init__(grid_map)
        self.center = _as_point(center, "center")
        self.length = _as_point(length, "length")
        if np.any(self.length <= 0):
            raise ValueError(f"length must be positive, got {self.length.tolist()}")
        self.rotation = _finite_number(rotation, "rotation")
        semi = 0.5 * self.length
        cos, sin = math.cos(self.rotation), math.sin(self.rotation)
        half = (
            np.sqrt((semi[0] * cos) ** 2 + (semi[1] * sin) ** 2),
            np.sqrt((semi[0] * sin) ** 2 + (semi[1] * cos) ** 2),
        )
        # A hair of margin so that rounding in the inside test can never reach past the box;
        # extra rows/columns only contain outside cells, so the order is unaffected.
        half_box = np.array(half) * (1.0 + 1e-9) + 1e-12
        self._start, self._size = self._geometry.corner_submap(
            self.center + half_box, self.center - half_box
        )

    def _block(self) -> NDArray[np.bool_]:
        g = self._geometry
        dx = g.row_x(int(self._start[0]), int(self._size[0])) - self.center[0]
        dy = g.col_y(int(self._start[1]), int(self._size[1])) - self.center[1]
        cos, sin = math.cos(self.rotation), math.sin(self.rotation)
        semi_square = (0.5 * self.length) ** 2
        u = cos * dx[:, None] + sin * dy[None, :]
        v = sin * dx[:, None] + (-cos) * dy[None, :]
        u *= u
        u /= semi_square[0]
        v *= v
        v /= semi_square[1]
        u += v
        return u <= 1.0


class PolygonIterator(_SubmapRegion):
    """Cells whose centre is inside ``polygon`` by grid_map's even-odd crossing test.

    The mask is evaluated per column of the bounding submap: each edge crossing the column's
    y gives the x where the inside parity flips, turned into a row with one ``searchsorted``;
    a cumulative XOR down the rows then yields the parity of every cell.
    """

    def __init__(self, grid_map: GridMap, polygon: Polygon | ArrayLike) -> None:
        super().__init__(grid_map)
        self.polygon = polygon if isinstance(polygon, Polygon) else Polygon(polygon)
        vertices = self.polygon.vertices
        if vertices.shape[0] < 3:
            raise ValueError(
                f"PolygonIterator needs a polygon with at least 3 vertices, got {vertices.shape[0]}"
            )
        self._start, self._size = self._geometry.corner_submap(
            vertices.max(axis=0), vertices.min(axis=0)
        )

    def _toggles(self) -> NDArray[np.uint8]:
        """(rows + 1, columns) of the bounding submap: 1 where the inside parity flips."""
        g = self._geometry
        ni, nj = (int(v) for v in self._size)
        px = g.row_x(int(self._start[0]), ni)  # decreasing with the row
        py = g.col_y(int(self._start[1]), nj)
        v = self.polygon.vertices
        vi = v
        vj = np.roll(v, 1, axis=0)  # grid_map pairs vertex i with i − 1
        yi, yj = vi[:, 1:2], vj[:, 1:2]
        xi, xj = vi[:, 0:1], vj[:, 0:1]
        straddles = (yi > py) != (yj > py)  # (edges, columns)
        edge, col = np.nonzero(straddles)
        yi_e, yj_e = yi[edge, 0], yj[edge, 0]
        xi_e, xj_e = xi[edge, 0], xj[edge, 0]
        crossing = (xj_e - xi_e) * (py[col] - yi_e) / (yj_e - yi_e) + xi_e
        # Rows whose x is < crossing count this edge: all rows from the first with px < X on.
        first_row = ni - np.searchsorted(px[::-1], crossing, side="left")
        first_row[np.isnan(crossing)] = ni  # x < NaN is false: no cell counts that edge
        toggles = np.zeros((ni + 1, nj), dtype=np.uint8)
        np.bitwise_xor.at(toggles, (first_row, col), 1)
        return toggles

    def _block(self) -> NDArray[np.bool_]:
        toggles = self._toggles()
        return np.bitwise_xor.accumulate(toggles[:-1], axis=0).view(np.bool_)

    def mask(self) -> NDArray[np.bool_]:
        """Bool array of shape ``size`` (buffer order), True on the polygon's cells.

        The cumulative XOR is written straight into the (up to four) buffer pieces.
        """
        g = self._geometry
        n0, n1 = g.shape
        mask = np.zeros((n0, n1), dtype=bool)
        if np.any(self._size <= 0):
            return mask
        toggles = self._toggles()
        ni, nj = (int(v) for v in self._size)
        b0, b1 = g.buffer_cell(self._start)
        out = mask.view(np.uint8)
        for dst_cols, src_cols in _wrapped_slices(b1, nj, n1):
            carry = None
            for dst_rows, src_rows in _wrapped_slices(b0, ni, n0):
                piece = toggles[src_rows, src_cols]
                if carry is not None:  # continue the parity across the buffer seam
                    piece[0] ^= carry
                target = out[dst_rows, dst_cols]
                np.bitwise_xor.accumulate(piece, axis=0, out=target)
                carry = target[-1]
        return mask


# --------------------------------------------------------------------------------------------
# line


class LineIterator(_CellIterator):
    """Bresenham line between two positions, both end cells included.

    A start or end outside the map is first moved along the line into it in steps of just
    under one cell, as grid_map does; ValueError when the line does not cross the map.
    """

    def __init__(self, grid_map: GridMap, start: ArrayLike, end: ArrayLike) -> None:
        super().__init__(grid_map)
        start_position = _as_point(start, "start")
        end_position = _as_point(end, "end")
        start_index = self._index_limited_to_map(start_position, end_position)
        end_index = (
            None
            if start_index is None
            else self._index_limited_to_map(end_position, start_position)
        )
        if start_index is None or end_index is None:
            raise ValueError(
                f"the line from {start_position.tolist()} to {end_position.tolist()} "
                "does not cross the map"
            )
        self._set_ends(start_index, end_index)

    @classmethod
    def from_indices(
        cls, grid_map: GridMap, start_index: ArrayLike, end_index: ArrayLike
    ) -> LineIterator:
        """Line between two buffer indices of ``grid_map`` (ValueError when out of range)."""
        self = cls.__new__(cls)
        _CellIterator.__init__(self, grid_map)
        size = self._geometry.size
        ends = []
        for name, value in (("start_index", start_index), ("end_index", end_index)):
            index = _int_pair(value, name)
            if np.any(index < 0) or np.any(index >= size):
                raise ValueError(
                    f"{name} {index.tolist()} is outside the map of size {size.tolist()}"
                )
            ends.append(index)
        self._set_ends(ends[0], ends[1])
        return self

    def _set_ends(self, start_index: NDArray[np.intp], end_index: NDArray[np.intp]) -> None:
        self.start_index = start_index
        self.end_index = end_index

    def _index_limited_to_map(
        self, start: NDArray[np.float64], end: NDArray[np.float64]
    ) -> NDArray[np.intp] | None:
        """grid_map's getIndexLimitedToMapRange, with the stepping evaluated in chunks."""
        g = self._geometry
        if g.inside_map(start[None, :])[0]:
            return self._buffer_index_of(start)
        delta = end - start
        norm = math.sqrt(delta[0] * delta[0] + delta[1] * delta[1])
        if norm == 0.0:
            return None
        step_length = g.resolution - _EPS
        increment = step_length * (delta / norm)
        position = start
        chunk = 256
        # Within this many steps the walk passes the end. (grid_map keeps walking when the end
        # is closer to the start than rounding; the segment has then missed the map.)
        max_steps = int(norm / step_length) + 2
        chunk = min(chunk, max_steps)
        done = 0
        while done < max_steps:
            count = min(chunk, max_steps - done)
            steps = np.empty((count + 1, 2))
            steps[0] = position
            steps[1:] = increment
            walk = np.add.accumulate(steps, axis=0)[1:]  # sequential sums, as the C++ loop
            rest = end - walk
            fails = np.sqrt(rest[:, 0] * rest[:, 0] + rest[:, 1] * rest[:, 1]) < step_length
            inside = g.inside_map(walk)
            events = np.flatnonzero(fails | inside)
            if events.size:
                first = int(events[0])
                return None if fails[first] else self._buffer_index_of(walk[first])
            position = walk[-1]
            done += count
            chunk = min(chunk * 4, 1 << 20)
        return None

    def _buffer_index_of(self, position: NDArray[np.float64]) -> NDArray[np.intp]:
        g = self._geometry
        unwrapped = np.clip(g.raw_unwrapped_index(position), 0, g.size - 1)
        return g.to_buffer(unwrapped[None, :])[0]

    def _compute_indices(self) -> NDArray[np.intp]:
        g = self._geometry
        start = g.to_unwrapped(self.start_index)
        end = g.to_unwrapped(self.end_index)
        delta = np.abs(end - start)
        sign = np.where(end >= start, 1, -1)
        major = 0 if delta[0] >= delta[1] else 1
        minor = 1 - major
        denominator = int(delta[major])
        count = denominator + 1
        k = np.arange(count)
        unwrapped = np.empty((count, 2), dtype=np.intp)
        unwrapped[:, major] = start[major] + sign[major] * k
        if denominator == 0:
            unwrapped[:, minor] = start[minor]
        else:
            # numerator starts at denominator // 2 and gains delta[minor] per step; the minor
            # coordinate advances each time it overflows the denominator.
            overflows = (denominator // 2 + k * int(delta[minor])) // denominator
            unwrapped[:, minor] = start[minor] + sign[minor] * overflows
        return g.to_buffer(unwrapped)


# --------------------------------------------------------------------------------------------
# spiral


def _signum(value: int) -> int:
    return (value > 0) - (value < 0)


@functools.lru_cache(maxsize=2048)
def _ring_offsets(distance: int) -> NDArray[np.int32]:
    """Offsets of grid_map's spiral ring at ``distance``, in the order grid_map builds them.

    A property of the integer distance alone, so it is computed once per distance; the walk
    is sequential by nature (each step depends on the last).
    """
    x, y = distance, 0
    points = []
    while True:
        points.append((x, y))
        nx, ny = -_signum(y), _signum(x)
        if nx != 0 and int(math.sqrt((x + nx) ** 2 + y * y)) == distance:
            x += nx
        elif ny != 0 and int(math.sqrt(x * x + (y + ny) ** 2)) == distance:
            y += ny
        else:
            x += nx
            y += ny
        if x == distance and y == 0:
            break
        if len(points) > 16 * distance + 16:  # pragma: no cover - defensive
            raise RuntimeError(f"spiral ring {distance} does not close")
    return _readonly(np.array(points, dtype=np.int32))


class SpiralIterator(_CellIterator):
    """The cell at ``center``, then rings of cells at growing index distance, as grid_map.

    ``ceil(radius / resolution)`` rings are walked; only the two outermost are tested against
    the radius. Each ring is yielded in the reverse of the order it is built (grid_map pops
    from the back). The rings are formed in unwrapped index space, so the result is also
    right on a moved map (grid_map's is not).
    """

    def __init__(self, grid_map: GridMap, center: ArrayLike, radius: float) -> None:
        super().__init__(grid_map)
        self.center = _as_point(center, "center")
        self.radius = _radius(radius)
        self.n_rings = math.ceil(self.radius / self._geometry.resolution)
        self._center_index = self._geometry.raw_unwrapped_index(self.center)

    def _compute_indices(self) -> NDArray[np.intp]:
        g = self._geometry
        centre = self._center_index
        # Ring d holds offsets of norm in [d, d + 1): rings wholly outside the map are empty
        # and need not be built.
        n0, n1 = g.shape
        near = [max(0 - c, 0, c - (n - 1)) for c, n in zip(centre.tolist(), (n0, n1), strict=True)]
        far = [
            max(abs(c), abs(c - (n - 1))) for c, n in zip(centre.tolist(), (n0, n1), strict=True)
        ]
        first_ring = max(1, math.floor(math.hypot(*near)) - 1)
        last_ring = min(self.n_rings, math.floor(math.hypot(*far)))
        offsets, ring = _spiral_table(first_ring, last_ring)
        # Column by column: (N, 2) reductions along the short axis are slow in numpy.
        ui = np.empty(offsets.shape[0] + 1, dtype=np.intp)
        uj = np.empty_like(ui)
        ui[0], uj[0] = centre
        np.add(offsets[:, 0], centre[0], out=ui[1:])
        np.add(offsets[:, 1], centre[1], out=uj[1:])
        keep = (ui >= 0) & (ui < n0) & (uj >= 0) & (uj < n1)
        # Only the two outermost rings are tested against the radius, as in grid_map.
        first_outer = 1 + int(np.searchsorted(ring, self.n_rings - 1, side="left"))
        if first_outer < ui.shape[0]:
            dx = g.first_cell[0] - g.resolution * ui[first_outer:] - self.center[0]
            dy = g.first_cell[1] - g.resolution * uj[first_outer:] - self.center[1]
            keep[first_outer:] &= dx * dx + dy * dy <= self.radius * self.radius
        unwrapped = np.column_stack([ui[keep], uj[keep]])
        return g.to_buffer(unwrapped)


@functools.lru_cache(maxsize=8)
def _spiral_table(first: int, last: int) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Offsets of rings first … last in yield order (each ring reversed), and ring numbers."""
    if last < first:
        return np.empty((0, 2), dtype=np.int32), np.empty(0, dtype=np.int32)
    rings = [_ring_offsets(d)[::-1] for d in range(first, last + 1)]
    numbers = np.repeat(np.arange(first, last + 1, dtype=np.int32), [r.shape[0] for r in rings])
    return _readonly(np.concatenate(rings)), _readonly(numbers)


# --------------------------------------------------------------------------------------------
# sliding window


class SlidingWindowIterator(_CellIterator):
    """Every cell in storage order together with the window of ``layer`` around it.

    ``edge_handling``: "crop" (windows shrink at the map edges), "inside" (only cells whose
    whole window lies in the map), "empty" (full-size windows, NaN outside the map), "mean"
    (full-size windows, outside filled with the mean of the finite values inside).
    ``window_size`` is the odd number of cells per side. The window is taken in unwrapped
    order, so it is also right on a moved map (grid_map refuses those).
    """

    def __init__(
        self,
        grid_map: GridMap,
        layer: str,
        edge_handling: str = "crop",
        window_size: int = 3,
    ) -> None:
        super().__init__(grid_map)
        if edge_handling not in _EDGE_HANDLINGS:
            raise ValueError(
                f"edge_handling must be one of {', '.join(_EDGE_HANDLINGS)}, got {edge_handling!r}"
            )
        if (
            isinstance(window_size, bool)
            or int(window_size) != window_size
            or window_size < 1
            or window_size % 2 == 0
        ):
            raise ValueError(f"window_size must be an odd positive integer, got {window_size!r}")
        self._data = grid_map.get(layer)  # KeyError for a missing layer, as GridMap.get
        self.layer = layer
        self.edge_handling = edge_handling
        self.window_size = int(window_size)
        self.window_margin = (self.window_size - 1) // 2

    def _compute_indices(self) -> NDArray[np.intp]:
        g = self._geometry
        indices = _storage_order(*g.shape)
        if self.edge_handling == "inside":
            unwrapped = g.to_unwrapped(indices)
            margin = self.window_margin
            keep = np.all((unwrapped >= margin) & (unwrapped < g.size - margin), axis=1)
            indices = indices[keep]
        return indices

    def window(self, index: ArrayLike) -> NDArray[np.float32]:
        """The window of layer data around buffer ``index`` (a copy)."""
        g = self._geometry
        buffer_index = _int_pair(index, "index")
        if np.any(buffer_index < 0) or np.any(buffer_index >= g.size):
            raise IndexError(f"index {buffer_index.tolist()} out of range for {g.size.tolist()}")
        centre = g.to_unwrapped(buffer_index)
        margin = self.window_margin
        low = np.maximum(centre - margin, 0)
        high = np.minimum(centre + margin, g.size - 1)
        rows = np.arange(low[0], high[0] + 1)
        cols = np.arange(low[1], high[1] + 1)
        if g.start.any():
            block = self._data[
                np.ix_((rows + g.start[0]) % g.size[0], (cols + g.start[1]) % g.size[1])
            ]
        else:
            block = self._data[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1].copy()
        if self.edge_handling in ("crop", "inside"):
            return block
        fill = np.nan
        if self.edge_handling == "mean":
            finite = block[np.isfinite(block)]
            fill = float(finite.mean(dtype=np.float64)) if finite.size else np.nan
        full = np.full((self.window_size, self.window_size), fill, dtype=block.dtype)
        shift = low - (centre - margin)
        full[shift[0] : shift[0] + block.shape[0], shift[1] : shift[1] + block.shape[1]] = block
        return full

    def __iter__(self) -> Iterator[tuple[tuple[int, int], NDArray[np.float32]]]:  # type: ignore[override]
        for i, j in self.indices().tolist():
            yield (i, j), self.window((i, j))
