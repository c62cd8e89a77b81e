# ruff: noqa: PLR0917  (the signatures mirror grid_map's GridMapMath)
"""grid_map's GridMapMath as plain functions: index ↔ position conversions and buffer helpers.

Conventions (identical to grid_map_core): index (i, j) runs along −x / −y; the unwrapped index
(0, 0) is the cell at max x, max y; each axis of a map is the half-open interval
(P − L/2, P + L/2]. Storage is a circular buffer: ``buffer_start_index`` is the buffer cell that
holds the unwrapped index (0, 0). The order of floating-point operations follows the C++ code so
that results agree bit for bit.

Scalar functions take any 2-sequence and return numpy arrays (float64 positions, int indices) or
``None`` where the C++ function returns ``false``. The ``*_vectorized`` helpers work on (N, 2)
arrays.
"""

from __future__ import annotations

import enum
import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "BufferRegion",
    "Quadrant",
    "SubmapInformation",
    "bound_index_to_range",
    "bound_position_to_range",
    "check_if_index_in_range",
    "check_if_position_within_map",
    "get_buffer_index_from_index",
    "get_buffer_regions_for_submap",
    "get_index_from_buffer_index",
    "get_index_from_linear_index",
    "get_index_from_position",
    "get_index_shift_from_position_shift",
    "get_indices_from_positions",
    "get_linear_index_from_index",
    "get_position_from_index",
    "get_position_of_data_structure_origin",
    "get_position_shift_from_index_shift",
    "get_positions_from_indices",
    "get_submap_information",
    "get_submap_size_from_corner_indices",
    "increment_index",
    "increment_index_for_submap",
    "wrap_index_to_range",
]

_EPS = float(np.finfo(np.float64).eps)
_CHUNK = 1 << 15  # positions per block in the vectorized conversions (fits the CPU caches)


class Quadrant(enum.Enum):
    """Which part of the circular buffer a region lies in, relative to the start index."""

    UNDEFINED = 0
    TOP_LEFT = 1
    TOP_RIGHT = 2
    BOTTOM_LEFT = 3
    BOTTOM_RIGHT = 4


class BufferRegion:
    """A rectangular block of the storage buffer: start (buffer) index, size and quadrant."""

    __slots__ = ("_quadrant", "_size", "_start")

    def __init__(
        self,
        start_index: Sequence[int] = (0, 0),
        size: Sequence[int] = (0, 0),
        quadrant: Quadrant = Quadrant.UNDEFINED,
    ) -> None:
        self._start = _int_pair(start_index, "start_index")
        self._size = _int_pair(size, "size")
        if not isinstance(quadrant, Quadrant):
            raise ValueError(f"quadrant must be a Quadrant, got {quadrant!r}")
        self._quadrant = quadrant

    @property
    def start_index(self) -> np.ndarray:
        """Buffer index of the region's first cell."""
        return np.array(self._start, dtype=int)

    @property
    def size(self) -> np.ndarray:
        """Number of cells (along x, along y)."""
        return np.array(self._size, dtype=int)

    @property
    def quadrant(self) -> Quadrant:
        """The buffer quadrant the region lies in."""
        return self._quadrant

    def slices(self) -> tuple[slice, slice]:
        """Numpy slices selecting the region in a layer array (buffer order)."""
        (i, j), (n, m) = self._start, self._size
        return slice(i, i + n), slice(j, j + m)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BufferRegion):
            return NotImplemented
        return (self._start, self._size, self._quadrant) == (
            other._start,
            other._size,
            other._quadrant,
        )

    def __hash__(self) -> int:
        return hash((self._start, self._size, self._quadrant))

    def __repr__(self) -> str:
        return (
            f"BufferRegion(start_index={self._start}, size={self._size}, "
            f"quadrant=Quadrant.{self._quadrant.name})"
        )


def _make_region(i: int, j: int, ni: int, nj: int, quadrant: Quadrant) -> BufferRegion:
    """A BufferRegion from trusted ints, skipping argument parsing (hot paths)."""
    region = object.__new__(BufferRegion)
    region._start, region._size, region._quadrant = (i, j), (ni, nj), quadrant
    return region


@dataclass(frozen=True)
class SubmapInformation:
    """Result of :func:`get_submap_information` (grid_map's getSubmapInformation outputs)."""

    top_left_index: np.ndarray
    size: np.ndarray
    position: np.ndarray
    length: np.ndarray
    requested_index_in_submap: np.ndarray


# --------------------------------------------------------------------------------------------
# argument parsing (plain Python floats/ints: the scalar paths must stay cheap)


def _float_pair(value: Any, name: str) -> tuple[float, float]:
    """Two finite-or-infinite floats from a 2-sequence; NaN and wrong shapes → ValueError."""
    try:
        a, b = value
        x, y = float(a), float(b)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of numbers, got {value!r}") from None
    if math.isnan(x) or math.isnan(y):
        raise ValueError(f"{name} contains NaN: {value!r}")
    return x, y


def _positive_pair(value: Any, name: str) -> tuple[float, float]:
    x, y = _float_pair(value, name)
    if not (0.0 < x < math.inf and 0.0 < y < math.inf):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return x, y


def _resolution(value: Any) -> float:
    try:
        r = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"resolution must be a number, got {value!r}") from None
    if not 0.0 < r < math.inf:
        raise ValueError(f"resolution must be positive and finite, got {value!r}")
    return r


def _int_pair(value: Any, name: str) -> tuple[int, int]:
    try:
        a, b = value
        return operator.index(a), operator.index(b)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of integers, got {value!r}") from None


def _size_pair(value: Any, name: str = "buffer_size") -> tuple[int, int]:
    n0, n1 = _int_pair(value, name)
    if n0 <= 0 or n1 <= 0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return n0, n1


def _positive_size(value: Any) -> int:
    n = operator.index(value)
    if n <= 0:
        raise ValueError(f"buffer_size must be positive, got {value!r}")
    return n


def _int_array(values: Any, name: str = "index") -> np.ndarray:
    arr = np.asarray(values)
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must be integers, got dtype {arr.dtype}")
    return arr


def _int_points(values: Any, name: str) -> np.ndarray:
    arr = _int_array(values, name)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {arr.shape}")
    return arr


def _map_args(
    map_length: Any, map_position: Any, resolution: Any, buffer_size: Any, buffer_start_index: Any
) -> tuple[float, float, float, float, float, int, int, int, int]:
    """The checked map geometry (lx, ly, cx, cy, r, n0, n1, s0, s1) the private helpers take."""
    lx, ly = _positive_pair(map_length, "map_length")
    cx, cy = _float_pair(map_position, "map_position")
    r = _resolution(resolution)
    n0, n1 = _size_pair(buffer_size)
    s0, s1 = _int_pair(buffer_start_index, "buffer_start_index")
    return lx, ly, cx, cy, r, n0, n1, s0, s1


def _index_array(i: int, j: int) -> np.ndarray:
    return np.array((i, j), dtype=int)


def _position_array(x: float, y: float) -> np.ndarray:
    return np.array((x, y), dtype=np.float64)


# --------------------------------------------------------------------------------------------
# core conversions on plain numbers (used by GridMap directly)


def _within_map(px: float, py: float, lx: float, ly: float, cx: float, cy: float) -> bool:
    # checkIfPositionWithinMap: −((p − P) − L/2) ∈ [0, L)
    tx = -((px - cx) - 0.5 * lx)
    ty = -((py - cy) - 0.5 * ly)
    return 0.0 <= tx < lx and 0.0 <= ty < ly


def _index_from_position(
    px: float,
    py: float,
    lx: float,
    ly: float,
    cx: float,
    cy: float,
    r: float,
    n0: int,
    n1: int,
    s0: int,
    s1: int,
) -> tuple[int, int] | None:
    if not _within_map(px, py, lx, ly, cx, cy):
        return None
    # getIndexFromPosition: truncate −((p − L/2) − P)/r, in this order of operations.
    i = int(-(((px - 0.5 * lx) - cx) / r))
    j = int(-(((py - 0.5 * ly) - cy) / r))
    # A position just inside the min edge can round to index == size; keep it in the map.
    i = n0 - 1 if i >= n0 else i
    j = n1 - 1 if j >= n1 else j
    if s0 or s1:
        i = (i + s0) % n0
        j = (j + s1) % n1
    return i, j


def _position_from_index(
    i: int,
    j: int,
    lx: float,
    ly: float,
    cx: float,
    cy: float,
    r: float,
    n0: int,
    n1: int,
    s0: int,
    s1: int,
) -> tuple[float, float] | None:
    if not (0 <= i < n0 and 0 <= j < n1):
        return None
    if s0 or s1:
        i = (i - s0) % n0
        j = (j - s1) % n1
    # position + (L/2 − r/2) − r·unwrapped_index
    return (cx + (0.5 * lx - 0.5 * r)) - r * i, (cy + (0.5 * ly - 0.5 * r)) - r * j


def _index_shift(dx: float, dy: float, r: float) -> tuple[int, int]:
    # Rounds half away from zero, then flips to buffer order.
    tx, ty = dx / r, dy / r
    return -int(tx + (0.5 if tx > 0 else -0.5)), -int(ty + (0.5 if ty > 0 else -0.5))


# --------------------------------------------------------------------------------------------
# public scalar API


def get_position_from_index(
    index: Sequence[int],
    map_length: Sequence[float],
    map_position: Sequence[float],
    resolution: float,
    buffer_size: Sequence[int],
    buffer_start_index: Sequence[int] = (0, 0),
) -> np.ndarray | None:
    """Centre of the cell at buffer ``index``, or None when the index is out of range."""
    i, j = _int_pair(index, "index")
    args = _map_args(map_length, map_position, resolution, buffer_size, buffer_start_index)
    p = _position_from_index(i, j, *args)
    return None if p is None else _position_array(*p)


def get_index_from_position(
    position: Sequence[float],
    map_length: Sequence[float],
    map_position: Sequence[float],
    resolution: float,
    buffer_size: Sequence[int],
    buffer_start_index: Sequence[int] = (0, 0),
) -> np.ndarray | None:
    """Buffer index of the cell containing ``position``, or None when it is outside the map."""
    px, py = _float_pair(position, "position")
    args = _map_args(map_length, map_position, resolution, buffer_size, buffer_start_index)
    idx = _index_from_position(px, py, *args)
    return None if idx is None else _index_array(*idx)


def check_if_position_within_map(
    position: Sequence[float], map_length: Sequence[float], map_position: Sequence[float]
) -> bool:
    """True when ``position`` lies in the map: max edges inside, min edges outside.

    An (N, 2) array of positions gives an (N,) bool array (NaN positions are outside).
    """
    if np.ndim(position) == 2:
        pts = _as_points(position, "position", np.float64)
        lx, ly = _positive_pair(map_length, "map_length")
        cx, cy = _float_pair(map_position, "map_position")
        inside = np.ones(len(pts), dtype=bool)
        for axis, (length, centre) in enumerate(((lx, cx), (ly, cy))):
            t = (pts[:, axis] - centre) - 0.5 * length
            inside &= (t <= 0.0) & (t > -length)
        return inside
    px, py = _float_pair(position, "position")
    lx, ly = _positive_pair(map_length, "map_length")
    cx, cy = _float_pair(map_position, "map_position")
    return _within_map(px, py, lx, ly, cx, cy)


def get_position_of_data_structure_origin(
    position: Sequence[float], map_length: Sequence[float]
) -> np.ndarray:
    """The corner at max x / max y of a map centred at ``position``."""
    px, py = _float_pair(position, "position")
    lx, ly = _positive_pair(map_length, "map_length")
    return _position_array(px + 0.5 * lx, py + 0.5 * ly)


def get_index_shift_from_position_shift(
    position_shift: Sequence[float], resolution: float
) -> np.ndarray:
    """Index shift for a position shift: cells rounded half away from zero, buffer order."""
    dx, dy = _float_pair(position_shift, "position_shift")
    if math.isinf(dx) or math.isinf(dy):
        raise ValueError(f"position_shift must be finite, got {position_shift!r}")
    return _index_array(*_index_shift(dx, dy, _resolution(resolution)))


def get_position_shift_from_index_shift(
    index_shift: Sequence[int], resolution: float
) -> np.ndarray:
    """Position shift corresponding to an index shift (buffer order → map frame)."""
    i, j = _int_pair(index_shift, "index_shift")
    r = _resolution(resolution)
    return _position_array(float(-i) * r, float(-j) * r)


def check_if_index_in_range(index: Sequence[int], buffer_size: Sequence[int]) -> bool:
    """True when 0 ≤ index < buffer_size on both axes ((N, 2) indices → (N,) bool)."""
    if np.ndim(index) == 2:
        idx = _int_points(index, "index")
        n0, n1 = _int_pair(buffer_size, "buffer_size")
        return (idx >= 0).all(axis=1) & (idx[:, 0] < n0) & (idx[:, 1] < n1)
    i, j = _int_pair(index, "index")
    n0, n1 = _int_pair(buffer_size, "buffer_size")
    return 0 <= i < n0 and 0 <= j < n1


def bound_index_to_range(index: Any, buffer_size: Any) -> Any:
    """Clamp an index (int with int size, or pair with pair) to [0, size − 1].

    Vectorized: an int array with an int size, or (N, 2) indices with a pair.
    """
    if np.ndim(index) == 2 or (np.ndim(index) == 1 and np.ndim(buffer_size) == 0):
        idx = _int_points(index, "index") if np.ndim(index) == 2 else _int_array(index)
        size = np.asarray(buffer_size if np.ndim(index) == 1 else _int_pair(buffer_size, "size"))
        return np.clip(idx, 0, size - 1)
    if isinstance(buffer_size, (int, np.integer)):
        i, n = operator.index(index), operator.index(buffer_size)
        return 0 if i < 0 else (n - 1 if i >= n else i)
    i, j = _int_pair(index, "index")
    n0, n1 = _int_pair(buffer_size, "buffer_size")
    return _index_array(bound_index_to_range(i, n0), bound_index_to_range(j, n1))


def wrap_index_to_range(index: Any, buffer_size: Any) -> Any:
    """Wrap an index (int with int size, or pair with pair) into [0, size).

    Unlike some grid_map versions this is correct for negative multiples of the size.
    Vectorized: an int array with an int size, or (N, 2) indices with a pair.
    """
    if np.ndim(index) == 2 or (np.ndim(index) == 1 and np.ndim(buffer_size) == 0):
        idx = _int_points(index, "index") if np.ndim(index) == 2 else _int_array(index)
        if np.ndim(index) == 1:
            return np.mod(idx, _positive_size(buffer_size))
        return np.mod(idx, np.array(_size_pair(buffer_size)))
    if isinstance(buffer_size, (int, np.integer)):
        return operator.index(index) % _positive_size(buffer_size)
    i, j = _int_pair(index, "index")
    n0, n1 = _size_pair(buffer_size)
    return _index_array(i % n0, j % n1)


def bound_position_to_range(
    position: Sequence[float], map_length: Sequence[float], map_position: Sequence[float]
) -> np.ndarray:
    """Move a position to just inside the map (grid_map's boundPositionToRange, same epsilon)."""
    px, py = _float_pair(position, "position")
    lx, ly = _positive_pair(map_length, "map_length")
    cx, cy = _float_pair(map_position, "map_position")
    return _position_array(*_bound_position(px, py, lx, ly, cx, cy))


def _bound_axis(p: float, length: float, c: float) -> float:
    half = 0.5 * length
    shifted = p - c + half
    epsilon = 10.0 * _EPS
    if abs(p) > 1.0:
        epsilon *= abs(p)
    if shifted <= 0:
        shifted = epsilon
    elif shifted >= length:
        shifted = length - epsilon
    return shifted + c - half  # also inside: grid_map round-trips the position (exact order)


def _bound_position(
    px: float, py: float, lx: float, ly: float, cx: float, cy: float
) -> tuple[float, float]:
    return _bound_axis(px, lx, cx), _bound_axis(py, ly, cy)


def _nudge_inside(
    px: float, py: float, lx: float, ly: float, cx: float, cy: float
) -> tuple[float, float]:
    """Step a position that is (by round-off) just outside the map inwards until it is inside.

    The inside test rounds at the scale of max(|p|, |P|, L), so steps of that ulp (doubling)
    reach the inside quickly, however small p itself is.
    """
    for attempt in range(64):
        if _within_map(px, py, lx, ly, cx, cy):
            break
        scale = 2.0**attempt
        if not 0.0 <= -((px - cx) - 0.5 * lx) < lx:
            px += math.copysign(scale * math.ulp(max(abs(px), abs(cx), lx)), cx - px)
        if not 0.0 <= -((py - cy) - 0.5 * ly) < ly:
            py += math.copysign(scale * math.ulp(max(abs(py), abs(cy), ly)), cy - py)
    return px, py


def _bound_inside(
    px: float, py: float, lx: float, ly: float, cx: float, cy: float
) -> tuple[float, float]:
    """boundPositionToRange, plus a nudge towards the centre where its epsilon is too small.

    grid_map's epsilon can leave a corner exactly on the (outside) min edge when the map length
    is not exact in binary (e.g. 3·0.2); its getSubmap then fails. We step inwards instead.
    """
    bx, by = _bound_position(px, py, lx, ly, cx, cy)
    return _nudge_inside(bx, by, lx, ly, cx, cy)


def get_index_from_buffer_index(
    buffer_index: Sequence[int], buffer_size: Sequence[int], buffer_start_index: Sequence[int]
) -> np.ndarray:
    """Unwrapped index of a buffer index."""
    i, j = _int_pair(buffer_index, "buffer_index")
    n0, n1 = _size_pair(buffer_size)
    s0, s1 = _int_pair(buffer_start_index, "buffer_start_index")
    return _index_array((i - s0) % n0, (j - s1) % n1)


def get_buffer_index_from_index(
    index: Sequence[int], buffer_size: Sequence[int], buffer_start_index: Sequence[int]
) -> np.ndarray:
    """Buffer index of an unwrapped index."""
    i, j = _int_pair(index, "index")
    n0, n1 = _size_pair(buffer_size)
    s0, s1 = _int_pair(buffer_start_index, "buffer_start_index")
    return _index_array((i + s0) % n0, (j + s1) % n1)


def get_submap_size_from_corner_indices(
    top_left_index: Sequence[int],
    bottom_right_index: Sequence[int],
    buffer_size: Sequence[int],
    buffer_start_index: Sequence[int],
) -> np.ndarray:
    """Size of the submap spanned by two buffer corner indices (both included)."""
    a = get_index_from_buffer_index(top_left_index, buffer_size, buffer_start_index)
    b = get_index_from_buffer_index(bottom_right_index, buffer_size, buffer_start_index)
    return b - a + 1


def _submap_information(
    qx: float,
    qy: float,
    qlx: float,
    qly: float,
    lx: float,
    ly: float,
    cx: float,
    cy: float,
    r: float,
    n0: int,
    n1: int,
    s0: int,
    s1: int,
) -> tuple[tuple[int, int], tuple[int, int], tuple[float, float], tuple[float, float], Any] | None:
    tlx, tly = _bound_inside(qx + 0.5 * qlx, qy + 0.5 * qly, lx, ly, cx, cy)
    top_left = _index_from_position(tlx, tly, lx, ly, cx, cy, r, n0, n1, s0, s1)
    if top_left is None:
        return None
    brx, bry = _bound_inside(qx - 0.5 * qlx, qy - 0.5 * qly, lx, ly, cx, cy)
    bottom_right = _index_from_position(brx, bry, lx, ly, cx, cy, r, n0, n1, s0, s1)
    if bottom_right is None:
        return None
    u0, u1 = (top_left[0] - s0) % n0, (top_left[1] - s1) % n1
    v0, v1 = (bottom_right[0] - s0) % n0, (bottom_right[1] - s1) % n1
    corner = _position_from_index(top_left[0], top_left[1], lx, ly, cx, cy, r, n0, n1, s0, s1)
    assert corner is not None
    corner_x, corner_y = corner[0] + 0.5 * r, corner[1] + 0.5 * r
    m0, m1 = v0 - u0 + 1, v1 - u1 + 1
    slx, sly = m0 * r, m1 * r
    spx, spy = corner_x - 0.5 * slx, corner_y - 0.5 * sly
    requested = _index_from_position(qx, qy, slx, sly, spx, spy, r, m0, m1, 0, 0)
    if requested is None:
        return None
    return top_left, (m0, m1), (spx, spy), (slx, sly), requested


def get_submap_information(
    requested_position: Sequence[float],
    requested_length: Sequence[float],
    map_length: Sequence[float],
    map_position: Sequence[float],
    resolution: float,
    buffer_size: Sequence[int],
    buffer_start_index: Sequence[int] = (0, 0),
) -> SubmapInformation | None:
    """Geometry of the submap grid_map's getSubmap would cut, or None where it fails.

    The requested rectangle is clipped to the map; the result is None when the requested centre
    does not lie in the clipped submap (e.g. it is outside the map).
    """
    qx, qy = _float_pair(requested_position, "requested_position")
    qlx, qly = _float_pair(requested_length, "requested_length")
    if qlx < 0 or qly < 0 or math.isinf(qlx) or math.isinf(qly):
        raise ValueError(f"requested_length must be non-negative, got {requested_length!r}")
    args = _map_args(map_length, map_position, resolution, buffer_size, buffer_start_index)
    info = _submap_information(qx, qy, qlx, qly, *args)
    if info is None:
        return None
    top_left, size, pos, length, requested = info
    return SubmapInformation(
        top_left_index=_index_array(*top_left),
        size=_index_array(*size),
        position=_position_array(*pos),
        length=_position_array(*length),
        requested_index_in_submap=_index_array(*requested),
    )


def _buffer_regions(
    b0: int, b1: int, m0: int, m1: int, n0: int, n1: int, s0: int, s1: int
) -> list[BufferRegion] | None:
    if (b0 - s0) % n0 + m0 > n0 or (b1 - s1) % n1 + m1 > n1:
        return None
    # Split each axis where the block runs past the end of the buffer; grid_map lists the
    # regions top (axis 0 before the wrap) first, left (axis 1 before the wrap) first.
    rows = [(b0, m0)] if b0 + m0 <= n0 else [(b0, n0 - b0), (0, b0 + m0 - n0)]
    cols = [(b1, m1)] if b1 + m1 <= n1 else [(b1, n1 - b1), (0, b1 + m1 - n1)]
    regions = []
    for i, ni in rows:
        for j, nj in cols:
            top, left = i >= s0, j >= s1
            quadrant = (
                (Quadrant.TOP_LEFT if left else Quadrant.TOP_RIGHT)
                if top
                else (Quadrant.BOTTOM_LEFT if left else Quadrant.BOTTOM_RIGHT)
            )
            regions.append(_make_region(i, j, ni, nj, quadrant))
    return regions


def get_buffer_regions_for_submap(
    submap_index: Sequence[int],
    submap_size: Sequence[int],
    buffer_size: Sequence[int],
    buffer_start_index: Sequence[int] = (0, 0),
) -> list[BufferRegion] | None:
    """The up to four buffer blocks that make up a submap, in grid_map's order.

    ``submap_index`` is the buffer index of the submap's top-left cell. None when the submap does
    not fit into the map.
    """
    b0, b1 = _int_pair(submap_index, "submap_index")
    m0, m1 = _int_pair(submap_size, "submap_size")
    if m0 < 0 or m1 < 0:
        raise ValueError(f"submap_size must be non-negative, got {submap_size!r}")
    n0, n1 = _size_pair(buffer_size)
    s0, s1 = _int_pair(buffer_start_index, "buffer_start_index")
    if not (0 <= b0 < n0 and 0 <= b1 < n1):
        return None
    return _buffer_regions(b0, b1, m0, m1, n0, n1, s0, s1)


def get_linear_index_from_index(
    index: Sequence[int], buffer_size: Sequence[int], row_major: bool = False
) -> int:
    """Linear storage index (column-major by default, as Eigen stores matrices).

    (N, 2) indices give an (N,) int array.
    """
    if np.ndim(index) == 2:
        idx = _int_points(index, "index")
        n0, n1 = _int_pair(buffer_size, "buffer_size")
        return idx[:, 0] * n1 + idx[:, 1] if row_major else idx[:, 1] * n0 + idx[:, 0]
    i, j = _int_pair(index, "index")
    n0, n1 = _int_pair(buffer_size, "buffer_size")
    return i * n1 + j if row_major else j * n0 + i


def get_index_from_linear_index(
    linear_index: int, buffer_size: Sequence[int], row_major: bool = False
) -> np.ndarray:
    """Index of a linear storage index (column-major by default); an (N,) array → (N, 2)."""
    if np.ndim(linear_index) == 1:
        k = _int_array(linear_index)
        n0, n1 = _size_pair(buffer_size)
        if row_major:
            return np.column_stack(np.divmod(k, n1))
        return np.column_stack([k % n0, k // n0])
    k = operator.index(linear_index)
    n0, n1 = _size_pair(buffer_size)
    return _index_array(*divmod(k, n1)) if row_major else _index_array(k % n0, k // n0)


def increment_index(
    index: Sequence[int], buffer_size: Sequence[int], buffer_start_index: Sequence[int] = (0, 0)
) -> np.ndarray | None:
    """The next buffer index in unwrapped row-major order, or None after the last cell."""
    i, j = _int_pair(index, "index")
    n0, n1 = _size_pair(buffer_size)
    s0, s1 = _int_pair(buffer_start_index, "buffer_start_index")
    u, v = (i - s0) % n0, (j - s1) % n1
    if v + 1 < n1:
        v += 1
    else:
        u, v = u + 1, 0
    if u >= n0:
        return None
    return _index_array((u + s0) % n0, (v + s1) % n1)


def increment_index_for_submap(
    submap_index: Sequence[int],
    submap_top_left_index: Sequence[int],
    submap_buffer_size: Sequence[int],
    buffer_size: Sequence[int],
    buffer_start_index: Sequence[int] = (0, 0),
) -> tuple[np.ndarray, np.ndarray] | None:
    """Next (submap index, buffer index) walking a submap row by row, or None at its end."""
    a, b = _int_pair(submap_index, "submap_index")
    t0, t1 = _int_pair(submap_top_left_index, "submap_top_left_index")
    m0, m1 = _int_pair(submap_buffer_size, "submap_buffer_size")
    n0, n1 = _size_pair(buffer_size)
    s0, s1 = _int_pair(buffer_start_index, "buffer_start_index")
    if b + 1 < m1:
        b += 1
    else:
        a, b = a + 1, 0
    if not (0 <= a < m0 and 0 <= b < m1):
        return None
    u, v = (t0 - s0) % n0 + a, (t1 - s1) % n1 + b
    return _index_array(a, b), _index_array((u + s0) % n0, (v + s1) % n1)


# --------------------------------------------------------------------------------------------
# vectorized conversions


def _as_points(values: Any, name: str, dtype: Any) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=dtype)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (N, 2) array of numbers") from None
    if arr.ndim == 1 and arr.shape[0] == 2:
        arr = arr.reshape(1, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {np.shape(values)}")
    return arr


def _indices_from_points(
    points: np.ndarray,
    lx: float,
    ly: float,
    cx: float,
    cy: float,
    r: float,
    n0: int,
    n1: int,
    s0: int,
    s1: int,
) -> tuple[np.ndarray, np.ndarray]:
    # Column by column (broadcasting over a length-2 inner axis is several times slower), in
    # cache-sized blocks with reused temporaries.
    count = len(points)
    out = np.empty((2, count), dtype=np.intp)
    inside = np.empty(count, dtype=bool)
    chunk = max(1, min(count, _CHUNK))
    work_buffer = np.empty(chunk, dtype=np.float64)
    ok_buffer = np.empty(chunk, dtype=bool)
    axes = ((lx, cx, n0, s0), (ly, cy, n1, s1))
    tables = []
    for _, _, n, start in axes:
        # One gather does the wrap and the clamp of index == size (just inside the min edge).
        table = None
        if start:
            table = np.arange(start, start + n, dtype=np.intp)
            table[n - start :] -= n
        tables.append(table)
    for first in range(0, count, chunk):
        last = min(first + chunk, count)
        work, ok = work_buffer[: last - first], ok_buffer[: last - first]
        ins = inside[first:last]
        for axis, (length, centre, n, _) in enumerate(axes):
            p = points[first:last, axis]
            half = 0.5 * length
            # inside: −((p − P) − L/2) ∈ [0, L)  ⇔  (p − P) − L/2 ∈ (−L, 0]
            np.subtract(p, centre, out=work)
            work -= half
            np.less_equal(work, 0.0, out=ok if axis else ins)
            if axis:
                ins &= ok
            np.greater(work, -length, out=ok)
            ins &= ok
            # index: trunc(−((p − L/2) − P)/r) == trunc(((p − L/2) − P)/(−r)) exactly.
            np.subtract(p, half, out=work)
            work -= centre
            work /= -r
            row = out[axis, first:last]
            with np.errstate(invalid="ignore"):
                np.copyto(row, work, casting="unsafe")  # truncates towards zero, as C++ does
            table = tables[axis]
            if table is not None:
                unwrapped = work.view(np.intp)  # reuse the scratch buffer
                unwrapped[...] = row
                np.take(table, unwrapped, mode="clip", out=row)
            else:
                # Truncation gives ≥ 0 inside the map; only index == size needs clamping.
                np.minimum(row, n - 1, out=row)
    if not inside.all():
        outside = ~inside
        out[0][outside] = -1
        out[1][outside] = -1
    return out.T, inside


def get_indices_from_positions(
    positions: Any,
    map_length: Sequence[float],
    map_position: Sequence[float],
    resolution: float,
    buffer_size: Sequence[int],
    buffer_start_index: Sequence[int] = (0, 0),
) -> tuple[np.ndarray, np.ndarray]:
    """Vectorized :func:`get_index_from_position` for (N, 2) positions.

    Returns (indices (N, 2) int, inside (N,) bool); rows outside the map (or NaN) hold −1.
    """
    pts = _as_points(positions, "positions", np.float64)
    lx, ly, cx, cy, r, n0, n1, s0, s1 = _map_args(
        map_length, map_position, resolution, buffer_size, buffer_start_index
    )
    return _indices_from_points(pts, lx, ly, cx, cy, r, n0, n1, s0 % n0, s1 % n1)


def _points_from_indices(
    idx: np.ndarray,
    lx: float,
    ly: float,
    cx: float,
    cy: float,
    r: float,
    n0: int,
    n1: int,
    s0: int,
    s1: int,
) -> np.ndarray:
    if idx.size and (idx.min() < 0 or int(idx[:, 0].max()) >= n0 or int(idx[:, 1].max()) >= n1):
        raise IndexError(f"indices out of range for a map of size ({n0}, {n1})")
    if s0 or s1:
        idx = (idx - np.array((s0, s1))) % np.array((n0, n1))
    first = np.array((cx + (0.5 * lx - 0.5 * r), cy + (0.5 * ly - 0.5 * r)))
    return first - r * idx


def get_positions_from_indices(
    indices: Any,
    map_length: Sequence[float],
    map_position: Sequence[float],
    resolution: float,
    buffer_size: Sequence[int],
    buffer_start_index: Sequence[int] = (0, 0),
) -> np.ndarray:
    """Vectorized :func:`get_position_from_index`; out-of-range indices raise IndexError."""
    idx = _as_points(indices, "indices", None)
    if not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"indices must be integers, got dtype {idx.dtype}")
    lx, ly, cx, cy, r, n0, n1, s0, s1 = _map_args(
        map_length, map_position, resolution, buffer_size, buffer_start_index
    )
    return _points_from_indices(idx, lx, ly, cx, cy, r, n0, n1, s0 % n0, s1 % n1)
