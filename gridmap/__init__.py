"""gridmap: grid maps for mobile robotics, following the C++ grid_map library's conventions."""

from __future__ import annotations

from gridmap import geometry, iterators
from gridmap.errors import (
    ConfigError,
    FilterError,
    GridMapError,
    LogReadError,
    MappingError,
    MessageConversionError,
    OutputError,
)
from gridmap.grid_map import BufferRegion, GridMap, Quadrant
from gridmap.polygon import Polygon

__version__ = "0.1.0"


__all__ = [
    "BufferRegion",
    "ConfigError",
    "FilterError",
    "GridMap",
    "GridMapError",
    "LogReadError",
    "MappingError",
    "MessageConversionError",
    "OutputError",
    "Polygon",
    "Quadrant",
    "__version__",
    "geometry",
    "iterators",
]
