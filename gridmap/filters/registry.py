"""Filter discovery through the entry-point group ``gridmap.filters``.

Every installed distribution that declares an entry point in the group contributes a filter:
the entry point's name is the filter's short type name and its value points at a
:class:`~gridmap.filters.base.Filter` subclass. The built-in filters in ``gridmap_plugins``
register exactly the same way. A chain's ``type`` may be the short name
(``MeanInRadiusFilter``, also without the ``Filter`` suffix) or a grid_map plugin name
(``gridMapFilters/MeanInRadiusFilter``, ``gridMapCv/InpaintFilter``).
"""

from __future__ import annotations

import importlib.metadata
import logging
from typing import TYPE_CHECKING

from gridmap.errors import FilterError
from gridmap.filters.parameters import close_matches

if TYPE_CHECKING:
    from gridmap.filters.base import Filter

logger = logging.getLogger(__name__)

#: The entry-point group filters are registered in.
GROUP = "gridmap.filters"


def available_filters() -> dict[str, importlib.metadata.EntryPoint]:
    """Installed filters by short type name (the first registration of a name wins)."""
    found: dict[str, importlib.metadata.EntryPoint] = {}
    for entry_point in importlib.metadata.entry_points(group=GROUP):
        if entry_point.name in found:
            if found[entry_point.name].value != entry_point.value:
                logger.warning(
                    "filter %r is registered twice (%s and %s); using the first",
                    entry_point.name,
                    found[entry_point.name].value,
                    entry_point.value,
                )
            continue
        found[entry_point.name] = entry_point
    return found


def _load(entry_point: importlib.metadata.EntryPoint) -> type[Filter]:
    from gridmap.filters.base import Filter

    try:
        cls = entry_point.load()
    except Exception as error:
        dist = getattr(entry_point, "dist", None)
        origin = f" from {dist.name}" if dist is not None else ""
        raise FilterError(
            f"filter plugin {entry_point.name!r}{origin} ({entry_point.value}) cannot be "
            f"loaded: {type(error).__name__}: {error}"
        ) from error
    if not (isinstance(cls, type) and issubclass(cls, Filter)):
        raise FilterError(
            f"filter plugin {entry_point.name!r} ({entry_point.value}) is not a "
            "gridmap.filters.Filter subclass"
        )
    return cls


def load_filter_class(type_string: str) -> type[Filter]:
    """The filter class for a chain's ``type``; FilterError listing close names if unknown."""
    if not isinstance(type_string, str) or not type_string.strip():
        raise FilterError(f"filter type must be a non-empty string, got {type_string!r}")
    entries = available_filters()
    short = type_string.strip().rsplit("/", 1)[-1]
    for candidate in (short, f"{short}Filter"):
        if candidate in entries:
            cls = _load(entries[candidate])
            if "/" in type_string and type_string not in cls.plugin_names:
                logger.debug("filter type %r resolved by its short name %r", type_string, short)
            return cls
    # A plugin may answer to a fully qualified name that differs from its entry point name.
    if "/" in type_string:
        for entry_point in entries.values():
            cls = _load(entry_point)
            if type_string in cls.plugin_names:
                return cls
    names = sorted(entries)
    hint = close_matches(short, names)
    did_you_mean = f"; did you mean {' or '.join(hint)}?" if hint else ""
    raise FilterError(
        f"unknown filter type {type_string!r}{did_you_mean} "
        f"(installed filters: {', '.join(names) or 'none'})"
    )
