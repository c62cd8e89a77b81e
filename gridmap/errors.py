"""The exceptions gridmap raises for user-facing failures.

The core raises the built-in ``KeyError`` / ``IndexError`` / ``ValueError`` documented in
design.md; everything that concerns files, logs, configuration and plugins raises a subclass of
:class:`GridMapError`, which the CLI turns into one line on stderr and a non-zero exit.
"""

from __future__ import annotations


class GridMapError(Exception):
    """Base class of every user-facing gridmap failure."""


class LogReadError(GridMapError):
    """A log (bag, MCAP, PCD, PLY, image) cannot be opened or a message in it cannot be read."""


class MessageConversionError(GridMapError):
    """A message cannot be converted to or from a grid map or a point cloud."""


class ConfigError(GridMapError):
    """A configuration file or parameter is invalid (unknown key, wrong type, bad value)."""


class FilterError(GridMapError):
    """A filter chain cannot be built, or a filter failed while running."""


class OutputError(GridMapError):
    """An output cannot be written (exists without --overwrite, unwritable location)."""


class MappingError(GridMapError):
    """The elevation mapper cannot process an input (e.g. a map too large for memory)."""
