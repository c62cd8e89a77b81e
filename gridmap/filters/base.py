"""The filter base class every built-in and third-party filter derives from.

A filter is a small class with a type name, the grid_map plugin names it answers to, declared
parameters (:class:`~gridmap.filters.parameters.Parameter`) and an :meth:`Filter.apply` that
changes a map in place. Parameters are checked when the filter is built, input layers before
it runs, and any failure while running becomes a :class:`~gridmap.errors.FilterError` naming
the filter and the map's timestamp.

Writing a plugin::

    from gridmap.filters import Filter, Parameter

    class ScaleFilter(Filter):
        \"\"\"Multiply a layer by a constant.\"\"\"

        plugin_names = ("myFilters/ScaleFilter",)
        parameters = (
            Parameter("input_layer", "str", doc="layer to scale", role="input"),
            Parameter("output_layer", "str", doc="result layer", role="output"),
            Parameter("factor", "float", 2.0, doc="scale factor"),
        )

        def apply(self, grid_map):
            p = self.params
            grid_map.add(p["output_layer"], grid_map[p["input_layer"]] * p["factor"])

and register it in the plugin package's ``pyproject.toml``::

    [project.entry-points."gridmap.filters"]
    ScaleFilter = "my_package.scale:ScaleFilter"
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any, ClassVar

from gridmap.errors import FilterError
from gridmap.filters.parameters import Parameter, close_matches, resolve_parameters

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap

logger = logging.getLogger(__name__)


class Filter:
    """Base class of grid map filters (grid_map's ``filters::FilterBase<GridMap>``)."""

    #: Short type name used in chain files; defaults to the class name.
    type_name: ClassVar[str] = ""
    #: Fully qualified plugin names this filter answers to (``gridMapFilters/...``).
    plugin_names: ClassVar[tuple[str, ...]] = ()
    #: The declared parameters.
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    #: True when the output layers hold colours packed as 0xRRGGBB floats (not scalars).
    writes_colors: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.__dict__.get("type_name"):
            cls.type_name = cls.__name__

    def __init__(
        self, name: str | None = None, params: Mapping[str, Any] | None = None, **kwargs: Any
    ) -> None:
        """Build the filter; ``params`` (and keyword arguments) are checked against
        :attr:`parameters`. Raises FilterError for unknown, missing or mistyped parameters."""
        self.name = name or self.type_name
        merged = dict(params or {})
        merged.update(kwargs)
        self.params: dict[str, Any] = resolve_parameters(self.parameters, merged, self.where)
        self.configure()

    # -------------------------------------------------------------------------------------
    # description

    @property
    def where(self) -> str:
        """How messages name this filter: ``filter 'smooth' (MeanInRadiusFilter)``."""
        return f"filter {self.name!r} ({self.type_name})"

    @classmethod
    def summary(cls) -> str:
        """The first line of the class docstring."""
        doc = (cls.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else ""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, params={self.params!r})"

    # -------------------------------------------------------------------------------------
    # hooks for subclasses

    def configure(self) -> None:
        """Check parameter combinations after the single values were checked (override)."""

    def apply(self, grid_map: GridMap) -> None:
        """Filter ``grid_map`` in place (override)."""
        raise NotImplementedError(f"{type(self).__name__} does not implement apply()")

    def config_error(self, key: str, message: str) -> FilterError:
        """A FilterError about parameter ``key`` of this filter."""
        return FilterError(f"{self.where}: parameter {key!r}: {message}")

    # -------------------------------------------------------------------------------------
    # layers

    def _layers_with_role(self, role: str) -> list[str]:
        names: list[str] = []
        for parameter in self.parameters:
            if parameter.role != role:
                continue
            value = self.params.get(parameter.name)
            if value is None:
                continue
            names.extend([value] if isinstance(value, str) else list(value))
        return names

    def _layers_of(self, role: str) -> list[str]:
        """Layers named by parameters with ``role``, then <prefix>x/y/z of ``role``_prefix."""
        names = self._layers_with_role(role)
        for prefix in self._layers_with_role(role + "_prefix"):
            names.extend(prefix + axis for axis in "xyz")
        return names

    def input_layers(self) -> list[str]:
        """Layers that must exist before the filter runs (from parameters with role input)."""
        return self._layers_of("input")

    def output_layers(self) -> list[str]:
        """Layers the filter adds or overwrites."""
        return self._layers_of("output")

    def removed_layers(self) -> list[str]:
        """Layers the filter erases."""
        return []

    def _key_of_layer(self, layer: str) -> str:
        """The parameter that names ``layer`` (for messages)."""
        for parameter in self.parameters:
            value = self.params.get(parameter.name)
            if value == layer or (isinstance(value, list) and layer in value):
                return parameter.name
            prefix = parameter.role in ("input_prefix", "output_prefix")
            if prefix and isinstance(value, str) and layer.startswith(value):
                return parameter.name
        for parameter in self.parameters:
            value = self.params.get(parameter.name)
            if isinstance(value, str) and layer in value:
                return parameter.name
        return "input layers"

    def check_layers(self, available: Iterable[str]) -> list[str]:
        """Raise FilterError if an input layer is missing; return the layers after the filter."""
        present = list(available)
        for layer in self.input_layers():
            if layer not in present:
                hint = close_matches(layer, present)
                did_you_mean = f"; did you mean {hint[0]!r}?" if hint else ""
                raise FilterError(
                    f"{self.where}: parameter {self._key_of_layer(layer)!r}: input layer "
                    f"{layer!r} is not in the map{did_you_mean} (layers: "
                    f"{', '.join(present) or 'none'})"
                )
        removed = set(self.removed_layers())
        after = [layer for layer in present if layer not in removed]
        after.extend(layer for layer in self.output_layers() if layer not in after)
        return after

    # -------------------------------------------------------------------------------------
    # running

    def update(self, grid_map: GridMap, *, copy: bool = True) -> GridMap:
        """The filtered map (a copy unless ``copy=False``); errors become FilterError."""
        self.check_layers(grid_map.layers)
        out = grid_map.copy() if copy else grid_map
        try:
            self.apply(out)
        except FilterError as error:
            raise FilterError(f"{error} (map timestamp {grid_map.timestamp} ns)") from error
        except Exception as error:
            raise FilterError(
                f"{self.where} failed on the map at timestamp {grid_map.timestamp} ns: "
                f"{type(error).__name__}: {error}"
            ) from error
        return out
