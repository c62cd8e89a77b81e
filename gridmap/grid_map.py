"""GridMap: a multi-layer 2-D grid stored as a circular buffer, as grid_map_core's GridMap.

Each layer is a float32 array of shape ``size`` in buffer order; ``start_index`` is the buffer
cell holding the unwrapped index (0, 0), i.e. the cell at max x / max y. ``move`` only changes
the start index and clears the rows/columns that enter the map, so it never copies layer data.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np

from gridmap import geometry as _g
from gridmap.geometry import BufferRegion, Quadrant

__all__ = ["BufferRegion", "GridMap", "Quadrant"]

logger = logging.getLogger(__name__)

_EPS = float(np.finfo(np.float64).eps)
_NAN = math.nan


def _region(i: int, j: int, ni: int, nj: int) -> BufferRegion:
    """A cleared region of move(), built without argument parsing (move is a hot path)."""
    return _g._make_region(i, j, ni, nj, Quadrant.UNDEFINED)


def _roll_into(target: np.ndarray, source: np.ndarray, shift: tuple[int, int]) -> None:
    """target = np.roll(source, shift, axis=(0, 1)) without the temporary (≤ 4 block copies)."""
    (s0, s1), (n0, n1) = shift, source.shape
    for src_rows, dst_rows in (
        (slice(0, n0 - s0), slice(s0, n0)),
        (slice(n0 - s0, n0), slice(0, s0)),
    ):
        for src_cols, dst_cols in (
            (slice(0, n1 - s1), slice(s1, n1)),
            (slice(n1 - s1, n1), slice(0, s1)),
        ):
            target[dst_rows, dst_cols] = source[src_rows, src_cols]


def _rigid(
    rot: np.ndarray, trans: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray
) -> np.ndarray:
    """R·p + t as Eigen evaluates it, ((r0·x + r1·y) + r2·z) + t, for (N,) coordinates → (N, 3).

    Written out rather than a matmul, which may reorder or fuse the sums (last-ulp changes).
    """
    out = np.empty((len(x), 3))
    for row in range(3):
        r0, r1, r2 = (float(v) for v in rot[row])
        out[:, row] = ((r0 * x + r1 * y) + r2 * z) + float(trans[row])
    return out


def _finite_position(position: Any) -> tuple[float, float]:
    """A map position: two finite floats (ValueError naming the problem otherwise)."""
    px, py = _g._float_pair(position, "position")
    if math.isinf(px) or math.isinf(py):
        raise ValueError(f"position must be finite, got {position!r}")
    return px, py


def _last_of_groups(sort: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The last entry of ``sort`` (an argsort with ``keys`` as primary key) for each key."""
    sorted_keys = keys[sort]
    last = np.ones(sort.size, dtype=bool)
    last[:-1] = sorted_keys[1:] != sorted_keys[:-1]
    return sort[last]


def _round_half_away(value: float) -> int:
    """C's round(): halves go away from zero (Python's round() goes to even)."""
    magnitude = abs(value)
    whole = math.floor(magnitude)
    if magnitude - whole >= 0.5:  # exact: no rounding in the subtraction
        whole += 1
    return int(math.copysign(whole, value))


class GridMap:
    """A grid map with named float32 layers over a common geometry (see design.md §2)."""

    def __init__(self, layers: Iterable[str] = ()) -> None:
        if isinstance(layers, str):
            raise ValueError("layers must be a sequence of layer names, not a single string")
        # Layers are views into a few 3-D float32 blocks (layer, i, j), so that move() clears
        # a row or column of all layers in one numpy call per block.
        self._data: dict[str, np.ndarray] = {}
        self._blocks: list[np.ndarray] = []
        self._free: list[np.ndarray] = []
        self._basic_layers: list[str] = []
        self._position = (0.0, 0.0)
        self._length = (0.0, 0.0)
        self._resolution = 0.0
        self._size = (0, 0)
        self._start = (0, 0)
        self._frame_id = ""
        self._timestamp = 0
        names = list(layers)
        for layer in names:
            self._check_name(layer)
        if len(set(names)) != len(names):
            raise ValueError(f"layer names must be unique, got {names}")
        self._reset_storage(names)

    # ---------------------------------------------------------------------------------------
    # storage

    def _reset_storage(self, names: Sequence[str], fill: float | None = math.nan) -> None:
        """Fresh storage of shape ``size`` for ``names`` in one block (``fill=None``: uninit)."""
        shape = (len(names), *self._size)
        block = np.empty(shape, dtype=np.float32)
        if fill is not None:
            block.fill(fill)
        self._blocks = [block] if names else []
        self._free = []
        self._data = {name: block[k] for k, name in enumerate(names)}
        self._packed = True  # one block holding the layers in order

    def _packed_block(self) -> np.ndarray | None:
        """The single block holding all layers in order, if storage is that simple."""
        return self._blocks[0] if self._packed and self._blocks else None

    def _new_layer_view(self) -> np.ndarray:
        """An unused layer array: a free slot, or a slot of a newly allocated block."""
        self._packed = False
        if not self._free:
            used = sum(b.shape[0] for b in self._blocks)
            block = np.empty((max(2, used // 2), *self._size), dtype=np.float32)
            self._blocks.append(block)
            self._free.extend(reversed(list(block)))
        return self._free.pop()

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_data"] = {name: arr.copy() for name, arr in self._data.items()}
        del state["_blocks"], state["_free"], state["_packed"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        data = state.pop("_data")
        self.__dict__.update(state)
        self._reset_storage(list(data), fill=None)
        for name, arr in data.items():
            self._data[name][...] = arr

    # ---------------------------------------------------------------------------------------
    # geometry

    def set_geometry(
        self,
        length: Sequence[float],
        resolution: float,
        position: Sequence[float] = (0.0, 0.0),
    ) -> None:
        """Set length (rounded to whole cells, half away from zero), resolution and position.

        Resets the start index and fills every layer with NaN.
        """
        lx, ly = _g._positive_pair(length, "length")
        r = _g._resolution(resolution)
        px, py = _finite_position(position)
        n0, n1 = _round_half_away(lx / r), _round_half_away(ly / r)
        if n0 < 1 or n1 < 1:
            raise ValueError(f"length {tuple(length)!r} is less than half a cell at resolution {r}")
        self._size = (n0, n1)
        self._reset_storage(list(self._data))
        self._resolution = r
        self._length = (n0 * r, n1 * r)
        self._position = (px, py)
        self._start = (0, 0)

    @property
    def length(self) -> np.ndarray:
        """Side lengths (x, y) in metres (= size · resolution)."""
        return np.array(self._length, dtype=np.float64)

    @property
    def size(self) -> np.ndarray:
        """Number of cells (along x, along y)."""
        return np.array(self._size, dtype=int)

    @property
    def resolution(self) -> float:
        """Cell side length in metres."""
        return self._resolution

    @property
    def position(self) -> np.ndarray:
        """Centre of the map (x, y) in the map frame."""
        return np.array(self._position, dtype=np.float64)

    @property
    def start_index(self) -> np.ndarray:
        """Buffer index of the cell at max x / max y (the unwrapped index (0, 0))."""
        return np.array(self._start, dtype=int)

    @property
    def frame_id(self) -> str:
        """Frame the map is expressed in."""
        return self._frame_id

    @frame_id.setter
    def frame_id(self, value: str) -> None:
        if not isinstance(value, str):
            raise ValueError(f"frame_id must be a string, got {value!r}")
        self._frame_id = value

    @property
    def timestamp(self) -> int:
        """Time of the map in integer nanoseconds."""
        return self._timestamp

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"timestamp must be an integer number of nanoseconds, got {value!r}")
        self._timestamp = int(value)

    def set_position(self, position: Sequence[float]) -> None:
        """Set the map's position without moving the data (grid_map's setPosition)."""
        self._position = _finite_position(position)

    def set_start_index(self, index: Sequence[int]) -> None:
        """Set the buffer start index (the data is not moved)."""
        i, j = _g._int_pair(index, "index")
        if not (0 <= i < self._size[0] and 0 <= j < self._size[1]):
            raise ValueError(f"index {index!r} out of range for size {self._size}")
        self._start = (i, j)

    def is_default_start_index(self) -> bool:
        """True when the start index is (0, 0), i.e. buffer order equals unwrapped order."""
        return self._start == (0, 0)

    def convert_to_default_start_index(self) -> None:
        """Reorder every layer into unwrapped order (in place) and reset the start index."""
        if self.is_default_start_index():
            return
        s0, s1 = self._start
        for arr in self._data.values():
            arr[...] = np.roll(arr, (-s0, -s1), axis=(0, 1))
        self._start = (0, 0)

    # ---------------------------------------------------------------------------------------
    # layers

    @staticmethod
    def _check_name(layer: Any) -> None:
        if not isinstance(layer, str):
            raise ValueError(f"layer names must be strings, got {layer!r}")

    @property
    def layers(self) -> list[str]:
        """Layer names in insertion order."""
        return list(self._data)

    @property
    def basic_layers(self) -> list[str]:
        """Layers that must all be finite for a cell to be valid."""
        return list(self._basic_layers)

    def set_basic_layers(self, names: Iterable[str]) -> None:
        """Set the basic layers (they need not exist yet, as in grid_map)."""
        if isinstance(names, str):
            raise ValueError("names must be a sequence of layer names, not a single string")
        names = list(names)
        for name in names:
            self._check_name(name)
        self._basic_layers = names

    def add(self, layer: str, value: Any = math.nan) -> None:
        """Add a layer filled with ``value`` (a number or an array of shape ``size``).

        An existing layer is overwritten in place (its position in ``layers`` is kept and arrays
        returned earlier by ``get`` see the new data).
        """
        self._check_name(layer)
        if np.ndim(value) == 0:
            try:
                fill = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"value must be a number or an array, got {value!r}") from None
            if layer not in self._data:
                self._data[layer] = self._new_layer_view()
            self._data[layer].fill(fill)
            return
        try:
            arr = np.asarray(value, dtype=np.float32)
        except (TypeError, ValueError):
            raise ValueError(f"value for layer '{layer}' must be numeric") from None
        if arr.shape != self._size:
            raise ValueError(
                f"value for layer '{layer}' has shape {arr.shape}, map size is {self._size}"
            )
        if layer not in self._data:
            self._data[layer] = self._new_layer_view()
        self._data[layer][...] = arr

    def get(self, layer: str) -> np.ndarray:
        """The layer's float32 array in buffer order (writable, not a copy)."""
        try:
            return self._data[layer]
        except KeyError:
            raise KeyError(f"no map layer '{layer}' (layers: {list(self._data)})") from None
        except TypeError:
            raise KeyError(f"layer names are strings, got {layer!r}") from None

    def __getitem__(self, layer: str) -> np.ndarray:
        return self.get(layer)

    def __setitem__(self, layer: str, value: Any) -> None:
        self.add(layer, value)

    def exists(self, layer: str) -> bool:
        """True when the map has ``layer``."""
        return isinstance(layer, str) and layer in self._data

    def __contains__(self, layer: object) -> bool:
        return isinstance(layer, str) and layer in self._data

    def erase(self, layer: str) -> bool:
        """Remove a layer (also from the basic layers); False when it did not exist."""
        if not self.exists(layer):
            return False
        # The slot is reused by a later add(); an array obtained earlier by get() then shows it.
        self._free.append(self._data.pop(layer))
        self._packed = False
        if layer in self._basic_layers:
            self._basic_layers.remove(layer)
        return True

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._data))

    def __repr__(self) -> str:
        return (
            f"GridMap(layers={self.layers}, size={self._size}, resolution={self._resolution}, "
            f"position={self._position}, start_index={self._start}, frame_id={self._frame_id!r})"
        )

    # ---------------------------------------------------------------------------------------
    # cell access

    def _buffer_index(self, index: Sequence[int]) -> tuple[int, int]:
        i, j = _g._int_pair(index, "index")
        if not (0 <= i < self._size[0] and 0 <= j < self._size[1]):
            raise IndexError(f"index {tuple(index)!r} out of range for map size {self._size}")
        return i, j

    def at(self, layer: str, index: Sequence[int]) -> float:
        """Value of ``layer`` at buffer ``index``."""
        arr = self.get(layer)
        return float(arr[self._buffer_index(index)])

    def _index(self, px: float, py: float) -> tuple[int, int] | None:
        lx, ly = self._length
        cx, cy = self._position
        return _g._index_from_position(
            px, py, lx, ly, cx, cy, self._resolution, *self._size, *self._start
        )

    def get_index(self, position: Sequence[float]) -> np.ndarray | None:
        """Buffer index of the cell containing ``position``, or None when outside the map."""
        if self._resolution == 0.0:
            return None
        idx = self._index(*_g._float_pair(position, "position"))
        return None if idx is None else np.array(idx, dtype=int)

    def _position_of(self, i: int, j: int) -> tuple[float, float] | None:
        lx, ly = self._length
        cx, cy = self._position
        return _g._position_from_index(
            i, j, lx, ly, cx, cy, self._resolution, *self._size, *self._start
        )

    def get_position(self, index: Sequence[int]) -> np.ndarray | None:
        """Centre of the cell at buffer ``index``, or None when the index is out of range."""
        p = self._position_of(*_g._int_pair(index, "index"))
        return None if p is None else np.array(p, dtype=np.float64)

    def is_inside(self, position: Sequence[float]) -> bool:
        """True when ``position`` lies in the map (max edges inside, min edges outside)."""
        px, py = _g._float_pair(position, "position")
        if self._resolution == 0.0:
            return False
        lx, ly = self._length
        cx, cy = self._position
        return _g._within_map(px, py, lx, ly, cx, cy)

    def _layer_names(self, layers: str | Sequence[str] | None) -> list[str]:
        if layers is None:
            return self._basic_layers
        return [layers] if isinstance(layers, str) else list(layers)

    def is_valid(self, index: Sequence[int], layers: str | Sequence[str] | None = None) -> bool:
        """True when all ``layers`` (default: the basic layers) are finite at ``index``.

        With no layers to check the cell is not valid, as in grid_map.
        """
        names = self._layer_names(layers)
        if not names:
            return False
        ij = self._buffer_index(index)
        return all(math.isfinite(self.get(name)[ij]) for name in names)

    def valid_mask(self, layers: str | Sequence[str] | None = None) -> np.ndarray:
        """Vectorized ``is_valid`` for every cell: bool array of shape ``size`` (buffer order)."""
        names = self._layer_names(layers)
        if not names:
            return np.zeros(self._size, dtype=bool)
        mask = np.isfinite(self.get(names[0]))
        for name in names[1:]:
            mask &= np.isfinite(self.get(name))
        return mask

    def get_position3(self, layer: str, index: Sequence[int]) -> np.ndarray | None:
        """(x, y, value) of a cell, or None when the value is not finite."""
        arr = self.get(layer)
        i, j = self._buffer_index(index)
        value = float(arr[i, j])
        if not math.isfinite(value):
            return None
        p = self._position_of(i, j)
        assert p is not None
        return np.array((p[0], p[1], value), dtype=np.float64)

    def get_vector(self, prefix: str, index: Sequence[int]) -> np.ndarray | None:
        """(prefix+'x', prefix+'y', prefix+'z') at a cell, or None when one is not finite."""
        arrays = [self.get(prefix + axis) for axis in "xyz"]
        ij = self._buffer_index(index)
        values = [float(a[ij]) for a in arrays]
        if not all(math.isfinite(v) for v in values):
            return None
        return np.array(values, dtype=np.float64)

    def get_closest_position_in_map(self, position: Sequence[float]) -> np.ndarray:
        """``position`` if inside, else the nearest position just inside the map's edges."""
        px, py = _g._float_pair(position, "position")
        if self._size[0] < 1 or self._size[1] < 1:
            return self.position
        if self.is_inside((px, py)):
            return np.array((px, py), dtype=np.float64)
        cx, cy = self._position
        hx, hy = self._length[0] * 0.5, self._length[1] * 0.5
        max_x, min_x, max_y, min_y = cx + hx, cx - hx, cy + hy, cy - hy
        px = max(min(px, max_x - _EPS), min_x + _EPS)
        py = max(min(py, max_y - _EPS), min_y + _EPS)
        # grid_map's absolute epsilon vanishes for coordinates beyond ±1 (e.g. min_x = −5): step
        # such a position inwards until it is inside.
        px, py = _g._nudge_inside(px, py, *self._length, cx, cy)
        return np.array((px, py), dtype=np.float64)

    # ---------------------------------------------------------------------------------------
    # vectorized access

    def get_indices(self, positions: Any) -> tuple[np.ndarray, np.ndarray]:
        """Buffer indices of (N, 2) positions: (indices (N, 2) int, inside (N,) bool).

        Rows outside the map (including NaN positions) are −1 and not inside.
        """
        pts = _g._as_points(positions, "positions", np.float64)
        if self._resolution == 0.0:
            return np.full(pts.shape, -1, dtype=np.intp), np.zeros(len(pts), dtype=bool)
        lx, ly = self._length
        cx, cy = self._position
        return _g._indices_from_points(
            pts, lx, ly, cx, cy, self._resolution, *self._size, *self._start
        )

    def get_positions(self, indices: Any) -> np.ndarray:
        """Cell centres (N, 2) of buffer indices (N, 2); out-of-range indices → IndexError."""
        idx = _g._as_points(indices, "indices", None)
        if not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"indices must be integers, got dtype {idx.dtype}")
        lx, ly = self._length
        cx, cy = self._position
        return _g._points_from_indices(
            idx, lx, ly, cx, cy, self._resolution, *self._size, *self._start
        )

    def cell_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """x of each buffer row (size[0],) and y of each buffer column (size[1],), cell centres."""
        n0, n1 = self._size
        s0, s1 = self._start
        r = self._resolution
        ui = (np.arange(n0) - s0) % n0
        uj = (np.arange(n1) - s1) % n1
        x = (self._position[0] + (0.5 * self._length[0] - 0.5 * r)) - r * ui
        y = (self._position[1] + (0.5 * self._length[1] - 0.5 * r)) - r * uj
        return x, y

    def cell_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) arrays of shape ``size`` with every cell centre, in buffer order."""
        x, y = self.cell_axes()
        shape = self._size
        return (
            np.broadcast_to(x[:, None], shape).copy(),
            np.broadcast_to(y[None, :], shape).copy(),
        )

    def get_unwrapped(self, layer: str) -> np.ndarray:
        """A copy of ``layer`` in unwrapped order (row i = i-th cell from the +x edge)."""
        arr = self.get(layer)
        if self._start == (0, 0):
            return arr.copy()
        return np.roll(arr, (-self._start[0], -self._start[1]), axis=(0, 1))

    def set_unwrapped(self, layer: str, array: Any) -> None:
        """Write ``array`` given in unwrapped order into ``layer`` (added if missing)."""
        try:
            arr = np.asarray(array, dtype=np.float32)
        except (TypeError, ValueError):
            raise ValueError("array must be numeric") from None
        if arr.shape != self._size:
            raise ValueError(f"array has shape {arr.shape}, map size is {self._size}")
        if layer not in self._data:
            self.add(layer)
        _roll_into(self._data[layer], arr, self._start)

    def unwrapped_to_buffer(self, indices: Any) -> np.ndarray:
        """Buffer indices of unwrapped indices (N, 2) (or a single pair)."""
        idx = np.asarray(indices)
        return (idx + np.array(self._start)) % np.array(self._size)

    def buffer_to_unwrapped(self, indices: Any) -> np.ndarray:
        """Unwrapped indices of buffer indices (N, 2) (or a single pair)."""
        idx = np.asarray(indices)
        return (idx - np.array(self._start)) % np.array(self._size)

    # ---------------------------------------------------------------------------------------
    # interpolation

    def at_position(self, layer: str, position: Sequence[float], method: str = "nearest") -> float:
        """Value at ``position``; ``method`` is nearest, linear, cubic_convolution or cubic.

        Both cubic methods clamp their stencil to the map's edge cells and fall back to linear
        where the result is not finite; linear falls back to nearest where its 2×2 block leaves
        the map. A position outside the map raises IndexError.
        """
        from gridmap import interpolation

        return interpolation.at_position(self, layer, position, method)

    def at_positions(self, layer: str, positions: Any, method: str = "nearest") -> np.ndarray:
        """Vectorized ``at_position`` for (N, 2) positions; NaN where outside the map."""
        from gridmap import interpolation

        return interpolation.at_positions(self, layer, positions, method)

    # ---------------------------------------------------------------------------------------
    # moving

    def move(self, position: Sequence[float]) -> list[BufferRegion]:
        """Move the map to ``position`` in whole cells, keeping the data that stays in the map.

        The shift is rounded half away from zero; rows/columns entering the map are cleared to
        NaN in all layers. Returns the cleared regions (buffer indices), [] when nothing moved.
        """
        try:
            px, py = position
            px, py = float(px), float(py)
        except (TypeError, ValueError):
            raise ValueError(f"position must be a pair of numbers, got {position!r}") from None
        if not (math.isfinite(px) and math.isfinite(py)):
            raise ValueError(f"position must be finite (no NaN), got {position!r}")
        r = self._resolution
        if r == 0.0:
            raise ValueError("move() needs a geometry: call set_geometry() first")
        cx, cy = self._position
        # Index shift: cells rounded half away from zero, flipped to buffer order.
        tx, ty = (px - cx) / r, (py - cy) / r
        k0 = -int(tx + (0.5 if tx > 0 else -0.5))
        k1 = -int(ty + (0.5 if ty > 0 else -0.5))
        if k0 == 0 and k1 == 0:
            return []
        regions: list[BufferRegion] = []
        blocks = self._blocks  # (layer, i, j): one call clears all layers of a block
        (n0, n1), (s0, s1) = self._size, self._start
        if k0:
            if abs(k0) >= n0:
                self._clear_arrays(blocks)
                regions.append(_region(0, 0, n0, n1))
            else:
                # First buffer row that enters the map, as in grid_map's move.
                first = (s0 if k0 > 0 else s0 + k0) % n0
                count = abs(k0)
                end = first + count
                if end <= n0:
                    for block in blocks:
                        block[:, first:end] = _NAN
                    regions.append(_region(first, 0, count, n1))
                else:
                    for block in blocks:
                        block[:, first:] = _NAN
                        block[:, : end - n0] = _NAN
                    regions.append(_region(first, 0, n0 - first, n1))
                    regions.append(_region(0, 0, end - n0, n1))
        if k1:
            if abs(k1) >= n1:
                self._clear_arrays(blocks)
                regions.append(_region(0, 0, n0, n1))
            else:
                first = (s1 if k1 > 0 else s1 + k1) % n1
                count = abs(k1)
                end = first + count
                if end <= n1:
                    for block in blocks:
                        block[:, :, first:end] = _NAN
                    regions.append(_region(0, first, n0, count))
                else:
                    for block in blocks:
                        block[:, :, first:] = _NAN
                        block[:, :, : end - n1] = _NAN
                    regions.append(_region(0, first, n0, n1 - first))
                    regions.append(_region(0, 0, n0, end - n1))
        self._start = ((s0 + k0) % n0, (s1 + k1) % n1)
        self._position = (cx + float(-k0) * r, cy + float(-k1) * r)
        return regions

    @staticmethod
    def _clear_arrays(blocks: Iterable[np.ndarray]) -> None:
        for block in blocks:
            block.fill(_NAN)

    # ---------------------------------------------------------------------------------------
    # submaps and combining maps

    def get_submap(self, position: Sequence[float], length: Sequence[float]) -> GridMap:
        """A deep copy of the cells covering the rectangle ``length`` centred at ``position``.

        The rectangle is clipped to the map and snapped to whole cells as grid_map does; the
        result has the default start index. ValueError where grid_map's getSubmap fails (e.g.
        the requested centre is outside the map).
        """
        qx, qy = _g._float_pair(position, "position")
        qlx, qly = _g._float_pair(length, "length")
        if not (0.0 <= qlx < math.inf and 0.0 <= qly < math.inf):
            raise ValueError(f"length must be non-negative and finite, got {length!r}")
        if self._resolution == 0.0:
            raise ValueError("get_submap() needs a geometry: call set_geometry() first")
        lx, ly = self._length
        cx, cy = self._position
        n0, n1 = self._size
        s0, s1 = self._start
        r = self._resolution
        info = _g._submap_information(qx, qy, qlx, qly, lx, ly, cx, cy, r, n0, n1, s0, s1)
        if info is None:
            raise ValueError(
                f"cannot cut a submap at {(qx, qy)} of length {(qlx, qly)} from a map at "
                f"{self._position} of length {self._length}"
            )
        top_left, (m0, m1), sub_position, sub_length, _ = info
        regions = _g._buffer_regions(*top_left, m0, m1, n0, n1, s0, s1)
        if regions is None:  # cannot happen for a clipped submap; kept as grid_map checks it
            raise ValueError("cannot access a submap of this size")
        out = self._empty_like_meta()
        out._resolution, out._size = r, (m0, m1)
        out._length, out._position = sub_length, sub_position
        # Region (i, j, ni, nj) goes to the top/left of the submap before the wrap, bottom/right
        # after it: rows [0, ni) when i is the first piece on its axis, [m0 − ni, m0) otherwise.
        blocks = []
        for region in regions:
            (i, j), (ni, nj) = region._start, region._size
            di = 0 if i == top_left[0] else m0 - ni
            dj = 0 if j == top_left[1] else m1 - nj
            blocks.append(
                (slice(di, di + ni), slice(dj, dj + nj), slice(i, i + ni), slice(j, j + nj))
            )
        out._reset_storage(list(self._data), fill=None)
        source = self._packed_block()
        if source is not None:  # all layers at once
            target = out._blocks[0]
            for di, dj, si, sj in blocks:
                target[:, di, dj] = source[:, si, sj]
            return out
        for name, arr in self._data.items():
            sub = out._data[name]
            for di, dj, si, sj in blocks:
                sub[di, dj] = arr[si, sj]
        return out

    def add_data_from(
        self,
        other: GridMap,
        extend_map: bool,
        overwrite_data: bool,
        copy_all_layers: bool,
        layers: Sequence[str] = (),
    ) -> bool:
        """Copy cells of ``other`` into this map where their centres fall inside ``other``.

        As grid_map's addDataFrom: optionally extends this map first, adds missing layers, skips
        cells that are valid here unless ``overwrite_data``, and copies only finite values.
        """
        if not isinstance(other, GridMap):
            raise ValueError(f"other must be a GridMap, got {type(other).__name__}")
        names = other.layers if copy_all_layers else list(layers)
        for name in names:
            other.get(name)  # KeyError for a layer the other map lacks
        if extend_map:
            self.extend_to_include(other)
        for name in names:
            if name not in self._data:
                self.add(name)
        if self._resolution == 0.0 or other._resolution == 0.0:
            return True
        target = np.ones(self._size, dtype=bool) if overwrite_data else ~self.valid_mask()
        x, y = self.cell_positions()
        pts = np.column_stack([x[target], y[target]])
        idx, inside = other.get_indices(pts)
        ti = np.nonzero(target)
        ti = (ti[0][inside], ti[1][inside])
        oi = (idx[inside, 0], idx[inside, 1])
        for name in names:
            values = other._data[name][oi]
            finite = np.isfinite(values)
            self._data[name][ti[0][finite], ti[1][finite]] = values[finite]
        return True

    def extend_to_include(self, other: GridMap) -> bool:
        """Grow this map (keeping its data and cell alignment) so that it covers ``other``.

        Each side that ``other`` passes is moved out by the smallest whole number of cells that
        covers it (grid_map rounds the new size half away from zero and realigns with a sign
        error, which can leave parts of ``other`` and even of this map outside; see
        docs/divergences.md). The start index becomes (0, 0).
        """
        if not isinstance(other, GridMap):
            raise ValueError(f"other must be a GridMap, got {type(other).__name__}")
        if other._resolution == 0.0:
            return True
        if self._resolution == 0.0:
            raise ValueError("extend_to_include() needs a geometry: call set_geometry() first")
        r = self._resolution
        position, length, grow = [], [], False
        for axis in (0, 1):
            p, half = self._position[axis], self._length[axis] / 2.0
            o, other_half = other._position[axis], other._length[axis] / 2.0
            top, bottom = p + half, p - half
            other_top, other_bottom = o + other_half, o - other_half
            # whole cells beyond each edge (a hair of tolerance for round-off in the division)
            up = math.ceil((other_top - top) / r - 1e-9) if other_top > top else 0
            down = math.ceil((bottom - other_bottom) / r - 1e-9) if other_bottom < bottom else 0
            grow = grow or up > 0 or down > 0
            position.append(p + (up - down) * r / 2.0)
            length.append(self._length[axis] + (up + down) * r)
        if not grow:
            return True
        old = self.copy()
        self.set_geometry(length, r, position)
        # Every cell is empty now: copy all layers (NaN included) wherever the cell centre lies
        # in the old map.
        x, y = self.cell_positions()
        idx, inside = old.get_indices(np.column_stack([x.ravel(), y.ravel()]))
        flat = np.flatnonzero(inside)
        oi = (idx[inside, 0], idx[inside, 1])
        for name, arr in self._data.items():
            arr.reshape(-1)[flat] = old._data[name][oi]
        return True

    def get_transformed_map(
        self,
        transform: Any,
        height_layer: str,
        new_frame_id: str,
        sample_ratio: float = 0.0,
    ) -> GridMap:
        """Re-grid the map after a rigid 3-D transform (4×4) of the valid ``height_layer`` cells.

        As grid_map's getTransformedMap: the new map is axis-aligned around the transformed
        corners at the same resolution; each target cell takes the highest transformed point
        (later cells in storage order win ties) and copies all layers from its source cell.
        ``sample_ratio`` > 0 also projects four points at ± ratio·resolution around each centre.
        """
        t = np.asarray(transform, dtype=np.float64)
        if t.shape != (4, 4) or not np.isfinite(t).all():
            raise ValueError(f"transform must be a finite 4x4 matrix, got shape {t.shape}")
        heights = self.get(height_layer)
        ratio = float(sample_ratio)
        if not math.isfinite(ratio) or ratio < 0.0:
            raise ValueError(f"sample_ratio must be non-negative, got {sample_ratio!r}")
        if not isinstance(new_frame_id, str):
            raise ValueError(f"new_frame_id must be a string, got {new_frame_id!r}")
        rot, trans = t[:3, :3], t[:3, 3]
        centre, half = self._transformed_extent(rot, trans)
        out = self._empty_like_meta(frame_id=new_frame_id)
        out._reset_storage(list(self._data))
        out.set_geometry((2.0 * half[0], 2.0 * half[1]), self._resolution, centre[:2])
        # Source cells in grid_map's iteration order (storage, column-major).
        valid_t = np.isfinite(heights).T
        jj, ii = np.nonzero(valid_t)
        x, y = self.cell_positions()
        z = heights[ii, jj].astype(np.float64)
        cx, cy = x[ii, jj], y[ii, jj]
        if ratio > 0.0:
            d = self._resolution * ratio
            cx = np.stack([cx, cx - d, cx + d, cx, cx], axis=1).ravel()
            cy = np.stack([cy, cy, cy, cy - d, cy + d], axis=1).ravel()
            z = np.repeat(z, 5)
            ii, jj = np.repeat(ii, 5), np.repeat(jj, 5)
        pts = _rigid(rot, trans, cx, cy, z)
        new_idx, inside = out.get_indices(pts[:, :2])
        order = np.flatnonzero(inside)
        if order.size == 0:
            return out
        tz = pts[order, 2].astype(np.float32)
        target = new_idx[order, 0] * out._size[1] + new_idx[order, 1]
        # Winner per target: highest z (compared as stored, float32), then the latest sample.
        win = _last_of_groups(np.lexsort((order, tz, target)), target)
        win_targets = target[win]
        src = (ii[order[win]], jj[order[win]])
        for name, arr in out._data.items():
            flat = arr.reshape(-1)
            flat[win_targets] = tz[win] if name == height_layer else self._data[name][src]
        return out

    def _transformed_extent(self, rot: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, ...]:
        """Centre (3,) and half extent (3,) of the map's four corners after R·p + t."""
        (px, py), (lx, ly) = self._position, self._length
        hx, hy = lx * 0.5, ly * 0.5
        corners = np.array(
            [
                (px + hx, py + hy, 0.0),
                (px + hx, py - hy, 0.0),
                (px - hx, py + hy, 0.0),
                (px - hx, py - hy, 0.0),
            ]
        )
        edges = _rigid(rot, trans, corners[:, 0], corners[:, 1], corners[:, 2])
        centre = ((edges[0] + edges[1]) + edges[2]) + edges[3]  # grid_map's order
        centre = centre * 0.25
        return centre, np.abs(edges - centre).max(axis=0)

    # ---------------------------------------------------------------------------------------
    # clearing and copying

    def clear(self, layer: str) -> None:
        """Set every cell of ``layer`` to NaN."""
        self.get(layer).fill(np.nan)

    def clear_basic(self) -> None:
        """Set every cell of the basic layers to NaN."""
        for layer in self._basic_layers:
            self.clear(layer)

    def clear_all(self) -> None:
        """Set every cell of every layer to NaN."""
        for block in self._blocks:
            block.fill(np.nan)

    def copy(self) -> GridMap:
        """A deep copy (layers, geometry, start index, frame id, timestamp)."""
        out = self._empty_like_meta()
        out._position, out._length = self._position, self._length
        out._resolution, out._size, out._start = self._resolution, self._size, self._start
        out._reset_storage(list(self._data), fill=None)
        block = self._packed_block()
        if block is not None:
            out._blocks[0][...] = block
        else:
            for name, arr in self._data.items():
                out._data[name][...] = arr
        return out

    def __copy__(self) -> GridMap:
        return self.copy()

    def __deepcopy__(self, memo: dict) -> GridMap:
        return self.copy()

    def _empty_like_meta(self, frame_id: str | None = None) -> GridMap:
        out = GridMap.__new__(GridMap)
        out._data, out._blocks, out._free, out._packed = {}, [], [], True
        out._basic_layers = list(self._basic_layers)
        out._position, out._length, out._resolution = (0.0, 0.0), (0.0, 0.0), 0.0
        out._size, out._start = (0, 0), (0, 0)
        out._frame_id = self._frame_id if frame_id is None else frame_id
        out._timestamp = self._timestamp
        return out
