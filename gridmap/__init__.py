"""gridmap: grid maps for mobile robotics, following the C++ grid_map library's conventions."""

from __future__ import annotations

from gridmap.errors import (
    ConfigError,
    FilterError,
    GridMapError,
    LogReadError,
    MappingError,
    MessageConversionError,
    OutputError,
)

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "FilterError",
    "GridMapError",
    "LogReadError",
    "MappingError",
    "MessageConversionError",
    "OutputError",
    "__version__",
]
