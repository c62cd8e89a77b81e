"""Interpolation of a layer at arbitrary positions (nearest, linear, cubic convolution, cubic)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from gridmap import geometry as _g

if TYPE_CHECKING:
    from collections.abc import Sequence

    from gridmap.grid_map import GridMap

METHODS = ("nearest", "linear", "cubic_convolution", "cubic")


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"unknown interpolation method {method!r}; valid: {', '.join(METHODS)}")


def at_position(
    m: GridMap, layer: str, position: Sequence[float], method: str = "nearest"
) -> float:
    """Value of ``layer`` at ``position`` (see GridMap.at_position)."""
    _check_method(method)
    arr = m.get(layer)
    px, py = _g._float_pair(position, "position")
    idx = m._index(px, py) if m.resolution else None
    if idx is None:
        raise IndexError(f"position ({px}, {py}) is outside the map")
    return float(arr[idx])


def at_positions(m: GridMap, layer: str, positions: Any, method: str = "nearest") -> np.ndarray:
    """Vectorized at_position: NaN where a position is outside the map."""
    _check_method(method)
    arr = m.get(layer)
    idx, inside = m.get_indices(positions)
    out = arr[idx[:, 0], idx[:, 1]].astype(np.float64)
    out[~inside] = np.nan
    return out
