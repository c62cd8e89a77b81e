"""gridmap: grid maps for mobile robotics, following the C++ grid_map library's conventions."""

from __future__ import annotations

from gridmap import geometry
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

__version__ = "0.1.0"


def __getattr__(name: str) -> object:
    # Polygon and the iterators live in modules owned by another area; import them on first use
    # so the core stays importable on its own.
    if name == "Polygon":
        from gridmap.polygon import Polygon

        return Polygon
    if name == "iterators":
        import importlib

        return importlib.import_module("gridmap.iterators")
    raise AttributeError(f"module 'gridmap' has no attribute {name!r}")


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
