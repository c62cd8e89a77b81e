"""Colours packed into float32 layer values, as grid_map and PCL store them.

A colour cell holds 0xRRGGBB in the bit pattern of its float32 value (PCL's ``rgb`` field); the
same bits read as uint32 are what a PointCloud2 ``rgb`` field carries.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["is_color_layer", "pack_rgb", "unpack_rgb"]

#: Layer names that hold packed colours in grid_map and elevation_mapping.
_COLOR_NAMES = frozenset({"color", "colors", "rgb", "rgba"})
_COLOR_SUFFIXES = tuple(f"_{name}" for name in sorted(_COLOR_NAMES))


def pack_rgb(rgb: ArrayLike) -> np.ndarray:
    """float32 values holding 0xRRGGBB in their bits, from (..., 3) integers in 0..255."""
    channels = np.asarray(rgb).astype(np.uint32)
    bits = np.asarray((channels[..., 0] << 16) | (channels[..., 1] << 8) | channels[..., 2])
    return bits.view(np.float32)


def unpack_rgb(values: ArrayLike) -> np.ndarray:
    """(..., 3) uint8 RGB of packed colours: float32 layer values (NaN cells give black) or
    their bit patterns as integers (PointCloud2 ``rgb`` fields)."""
    values = np.asarray(values)
    if np.issubdtype(values.dtype, np.integer):
        bits = values.astype(np.uint32, copy=False)
        empty = None
    else:
        values = np.ascontiguousarray(values, dtype=np.float32)
        bits = values.view(np.uint32)
        empty = np.isnan(values)
    rgb = np.stack([(bits >> 16) & 0xFF, (bits >> 8) & 0xFF, bits & 0xFF], axis=-1).astype(np.uint8)
    if empty is not None:
        rgb[empty] = 0
    return rgb


def is_color_layer(name: str) -> bool:
    """Whether a layer of this name holds packed colours: ``color``, ``rgb``, … or a name ending
    in one of them, such as the ``normal_color`` written by NormalColorMapFilter."""
    name = name.lower()
    return name in _COLOR_NAMES or name.endswith(_COLOR_SUFFIXES)
