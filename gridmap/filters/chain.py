"""Filter chains read from grid_map_filters' YAML formats.

ROS 1 (a list under a key, as loaded by ``filters::FilterChain``)::

    grid_map_filters:
      - name: smooth
        type: gridMapFilters/MeanInRadiusFilter
        params: {input_layer: elevation, output_layer: elevation_smooth, radius: 0.06}

ROS 2 (``filter1 … filterN`` under ``<node>: ros__parameters: <chain>:``)::

    filters_demo:
      ros__parameters:
        filters:
          filter1:
            name: smooth
            type: gridMapFilters/MeanInRadiusFilter
            params: {input_layer: elevation, output_layer: elevation_smooth, radius: 0.06}

Usage::

    chain = FilterChain.from_yaml("chain.yaml")     # every error is raised here
    filtered = chain.update(grid_map)               # the input map is not changed
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gridmap.errors import FilterError
from gridmap.filters.base import Filter
from gridmap.filters.registry import load_filter_class

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap

_FILTER_KEY = re.compile(r"^filter(\d+)$")
_ENTRY_KEYS = ("name", "type", "params")


class FilterChain:
    """An ordered list of configured filters run one after the other on a copy of a map."""

    def __init__(self, filters: Sequence[Filter] = (), source: str = "<chain>") -> None:
        self.filters: list[Filter] = list(filters)
        self.source = source
        names = [f.name for f in self.filters]
        for name in names:
            if names.count(name) > 1:
                raise FilterError(f"{source}: two filters are named {name!r}; names must differ")

    def __len__(self) -> int:
        return len(self.filters)

    def __iter__(self) -> Iterator[Filter]:
        return iter(self.filters)

    def __repr__(self) -> str:
        inner = ", ".join(f"{f.name}:{f.type_name}" for f in self.filters)
        return f"FilterChain([{inner}], source={self.source!r})"

    # -------------------------------------------------------------------------------------
    # construction

    @classmethod
    def from_yaml(
        cls, path: str | Path, key: str | None = None, layers: Sequence[str] | None = None
    ) -> FilterChain:
        """Read a chain file (ROS 1 or ROS 2 layout); ``key`` picks the chain when the file
        holds several (``grid_map_filters``, or ``node/chain`` for ROS 2). With ``layers``
        (the layers the maps will have), missing input layers are reported here too."""
        from gridmap.yaml_files import read_yaml

        data = read_yaml(path, FilterError, "filter chain")
        return cls.from_config(data, key=key, source=str(path), layers=layers)

    @classmethod
    def from_config(
        cls,
        data: Any,
        key: str | None = None,
        source: str = "<chain>",
        layers: Sequence[str] | None = None,
    ) -> FilterChain:
        """Build from already-loaded YAML data (any of the accepted layouts); ``layers`` as in
        :meth:`from_yaml`."""
        entries = _find_entries(data, key, source)
        filters = []
        for position, entry in enumerate(entries, start=1):
            filters.append(_build_filter(entry, position, source))
        chain = cls(filters, source=source)
        if layers is not None:
            chain.check_layers(layers)
        return chain

    def color_layers(self) -> list[str]:
        """Output layers holding packed colours (0xRRGGBB floats), for viewers and exporters
        that would otherwise show them as numbers."""
        names: list[str] = []
        for f in self.filters:
            if f.writes_colors:
                names.extend(n for n in f.output_layers() if n not in names)
        return names

    # -------------------------------------------------------------------------------------
    # running

    def check_layers(self, layers: Sequence[str]) -> list[str]:
        """Raise FilterError if some filter's input layer would be missing; the final layers."""
        available = list(layers)
        try:
            for f in self.filters:
                available = f.check_layers(available)
        except FilterError as error:
            raise FilterError(f"{self.source}: {error}") from None
        return available

    def update(self, grid_map: GridMap, *, copy: bool = True) -> GridMap:
        """The map after every filter: a copy, ``grid_map`` is left unchanged (with
        ``copy=False`` the filters work on ``grid_map`` itself).

        Raises FilterError naming the failing filter and the map timestamp; with the default
        ``copy=True`` the caller can then keep using the unfiltered ``grid_map``.
        """
        self.check_layers(grid_map.layers)
        out = grid_map.copy() if copy else grid_map
        for f in self.filters:
            f.update(out, copy=False)
        return out

    def try_update(self, grid_map: GridMap) -> tuple[GridMap, FilterError | None]:
        """``(filtered, None)``, or ``(grid_map, error)`` when a filter failed."""
        try:
            return self.update(grid_map), None
        except FilterError as error:
            return grid_map, error


# -----------------------------------------------------------------------------------------
# layouts


def _is_ros1_list(value: Any) -> bool:
    return isinstance(value, list) and all(isinstance(v, Mapping) and "type" in v for v in value)


def _is_ros2_chain(value: Any) -> bool:
    return (
        isinstance(value, Mapping)
        and bool(value)
        and all(isinstance(k, str) and _FILTER_KEY.match(k) for k in value)
    )


def _ros2_entries(chain: Mapping[str, Any], source: str) -> list[Any]:
    numbered = sorted((int(_FILTER_KEY.match(k).group(1)), k) for k in chain)
    expected = list(range(1, len(numbered) + 1))
    if [n for n, _ in numbered] != expected:
        keys = ", ".join(k for _, k in numbered)
        raise FilterError(
            f"{source}: ROS 2 filter keys must be filter1 … filter{len(numbered)} without gaps, "
            f"got {keys}"
        )
    return [chain[k] for _, k in numbered]


def _candidates(data: Any, path: str = "") -> list[tuple[str, Any]]:
    """Every (key path, chain) pair in the loaded YAML."""
    found: list[tuple[str, Any]] = []
    if not isinstance(data, Mapping):
        return found
    for k, v in data.items():
        here = f"{path}/{k}" if path else str(k)
        if k == "ros__parameters":
            here = path
        if _is_ros1_list(v) or _is_ros2_chain(v):
            found.append((here, v))
        elif isinstance(v, Mapping):
            found.extend(_candidates(v, here))
    return found


def _find_entries(data: Any, key: str | None, source: str) -> list[Any]:
    if data is None:
        raise FilterError(f"{source}: the filter chain file is empty")
    if isinstance(data, list):
        if key is not None:
            raise FilterError(f"{source}: the file is a bare list; it has no key {key!r}")
        return _entries_of(data, source)
    if not isinstance(data, Mapping):
        raise FilterError(f"{source}: expected a mapping or a list of filters at the top level")
    found = _candidates(data)
    if key is not None:
        wanted = key.strip("/")
        matches = [c for c in found if c[0] == wanted or c[0].endswith("/" + wanted)]
        if len(matches) != 1:
            valid = ", ".join(p for p, _ in found) or "none"
            problem = "no" if not matches else "more than one"
            raise FilterError(f"{source}: {problem} filter chain under {key!r} (chains: {valid})")
        return _entries_of(matches[0][1], source)
    if not found:
        raise FilterError(
            f"{source}: no filter chain found (expected a list of {{name, type, params}} under a "
            "key, or filter1 … filterN under <node>: ros__parameters: <chain>:)"
        )
    if len(found) > 1:
        raise FilterError(
            f"{source}: several filter chains ({', '.join(p for p, _ in found)}); choose one"
        )
    return _entries_of(found[0][1], source)


def _entries_of(chain: Any, source: str) -> list[Any]:
    if isinstance(chain, list):
        return chain
    return _ros2_entries(chain, source)


def _build_filter(entry: Any, position: int, source: str) -> Filter:
    if not isinstance(entry, Mapping):
        raise FilterError(f"{source}: filter #{position} must be a mapping with name, type, params")
    unknown = [k for k in entry if k not in _ENTRY_KEYS]
    if unknown:
        raise FilterError(
            f"{source}: filter #{position}: unknown key {unknown[0]!r} (valid keys: "
            f"{', '.join(_ENTRY_KEYS)})"
        )
    if "type" not in entry:
        raise FilterError(f"{source}: filter #{position}: missing key 'type'")
    name = entry.get("name", f"filter{position}")
    if not isinstance(name, str):
        raise FilterError(f"{source}: filter #{position}: 'name' must be a string")
    params = entry.get("params") or {}
    if not isinstance(params, Mapping):
        raise FilterError(f"{source}: {name!r}: 'params' must be a mapping")
    try:
        cls = load_filter_class(entry["type"])
    except FilterError as error:
        raise FilterError(f"{source}: filter {name!r}: {error}") from None
    try:
        return cls(name=name, params=params)
    except FilterError as error:
        raise FilterError(f"{source}: {error}") from None
