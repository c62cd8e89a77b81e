"""grid_map_visualization's visualization types, logged to Rerun, configured from its YAML.

The YAML is grid_map_visualization's own, in either ROS flavour::

    # ROS 1
    grid_map_topic: /grid_map
    grid_map_visualizations:
      - name: elevation_points
        type: point_cloud
        params: {layer: elevation}

    # ROS 2
    grid_map_visualization:
      ros__parameters:
        grid_map_topic: /grid_map
        grid_map_visualizations: [elevation_points]
        elevation_points:
          type: point_cloud
          params: {layer: elevation}

Types and parameters (grid_map's names and defaults; ``*`` = required; extensions in brackets):

- ``point_cloud``: layer*, flat (false) [colormap, color_layer, radius]
- ``flat_point_cloud``: height (0.0) [colormap, color_layer, radius]
- ``vectors``: layer_prefix*, position_layer*, scale (1.0), line_width (0.003), color (0x00ff00)
- ``occupancy_grid``: layer*, data_min*, data_max*
- ``grid_cells``: layer*, lower_threshold (-inf), upper_threshold (+inf) [color]
- ``map_region``: line_width (0.003), color (0xffffff)
- ``height_field`` (ours: the mesh used by replay): [height_layer (elevation), color_layer,
  colormap (turbo), data_min, data_max]
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import rerun as rr

from gridmap.errors import ConfigError
from gridmap.viz.colormaps import COLORMAPS, color_value_to_rgba
from gridmap.viz.geometry import (
    map_border,
    to_occupancy,
    to_row_major_from_lower_left,
    unwrapped_cell_centres,
    unwrapped_layer,
)
from gridmap.viz.rerun_logging import layer_colors, log_height_field
from gridmap.yaml_files import read_yaml

_REQUIRED = object()


@dataclass
class Visualization:
    """One configured visualization: a name (its entity below the map's), a type and params."""

    name: str
    params: dict[str, Any] = field(default_factory=dict)

    type_name: ClassVar[str] = ""
    #: parameter name -> (default or _REQUIRED, accepted Python types)
    parameters: ClassVar[dict[str, tuple[Any, tuple[type, ...]]]] = {}

    @classmethod
    def from_params(cls, name: str, params: Mapping[str, Any] | None) -> Visualization:
        """Validate ``params`` (unknown, missing or mistyped → ConfigError) and fill defaults."""
        params = dict(params or {})
        where = f"visualization {name!r} ({cls.type_name})"
        unknown = sorted(set(params) - set(cls.parameters))
        if unknown:
            raise ConfigError(
                f"{where}: unknown parameter(s) {', '.join(unknown)}; valid parameters: "
                f"{', '.join(cls.parameters)}"
            )
        resolved: dict[str, Any] = {}
        for key, (default, types) in cls.parameters.items():
            if key not in params:
                if default is _REQUIRED:
                    raise ConfigError(f"{where}: missing required parameter {key!r}")
                resolved[key] = default
                continue
            value = params[key]
            if isinstance(value, bool) and bool not in types:
                raise ConfigError(f"{where}: parameter {key!r} must be a number, got {value!r}")
            if value is not None and not isinstance(value, types):
                if float in types and isinstance(value, str):
                    try:
                        value = float(value)  # YAML 1.1 reads "-.inf" as a float, "-inf" not
                    except ValueError:
                        value = None
                if value is None or not isinstance(value, types):
                    names = " or ".join(t.__name__ for t in types)
                    raise ConfigError(
                        f"{where}: parameter {key!r} must be {names}, got {params[key]!r}"
                    )
            resolved[key] = value
        if "colormap" in resolved and resolved["colormap"] not in COLORMAPS:
            raise ConfigError(
                f"{where}: unknown colormap {resolved['colormap']!r}; choose one of "
                f"{', '.join(sorted(COLORMAPS))}"
            )
        return cls(name, resolved)

    def required_layers(self) -> list[str]:
        """The map layers this visualization reads."""
        return []

    def check(self, grid_map: Any) -> None:
        """ConfigError naming the visualization, the missing layer and the map's layers."""
        for layer in self.required_layers():
            if layer not in grid_map.layers:
                raise ConfigError(
                    f"visualization {self.name!r} ({self.type_name}): layer {layer!r} is not in "
                    f"the map; its layers are: {', '.join(grid_map.layers) or '(none)'}"
                )

    def visualize(self, rec: rr.RecordingStream, entity_path: str, grid_map: Any) -> None:
        """Log this visualization of ``grid_map`` at ``entity_path``."""
        raise NotImplementedError


def _color_layers(params: Mapping[str, Any]) -> list[str]:
    """The optional ``color_layer`` parameter as a list of required layers."""
    return [params["color_layer"]] if params["color_layer"] else []


def _color_layer_or(params: Mapping[str, Any], default: str) -> str:
    return params.get("color_layer") or default


def _points(
    rec: rr.RecordingStream,
    entity_path: str,
    grid_map: Any,
    z: np.ndarray,
    mask: np.ndarray,
    *,
    params: Mapping[str, Any],
    color_layer: str | None,
) -> None:
    x, y = unwrapped_cell_centres(grid_map)
    positions = np.stack([x[mask], y[mask], z[mask]], axis=-1)
    if color_layer is None:
        colors = np.tile(np.array([[200, 200, 200, 255]], np.uint8), (len(positions), 1))
    else:
        colors = layer_colors(
            unwrapped_layer(grid_map, color_layer)[mask], color_layer, params["colormap"]
        )
        colors[colors[:, 3] == 0] = (128, 128, 128, 255)
    radius = params["radius"] if params["radius"] is not None else 0.4 * grid_map.resolution
    rec.log(entity_path, rr.Points3D(positions, colors=colors, radii=radius))


_POINT_EXTRAS = {
    "colormap": ("turbo", (str,)),
    "color_layer": (None, (str,)),
    "radius": (None, (int, float)),
}


class PointCloudVisualization(Visualization):
    """Every cell where ``layer`` is finite as a point at (x, y, value) — or z = 0 if ``flat``."""

    type_name = "point_cloud"
    parameters: ClassVar = {"layer": (_REQUIRED, (str,)), "flat": (False, (bool,)), **_POINT_EXTRAS}

    def required_layers(self) -> list[str]:
        return [self.params["layer"], *_color_layers(self.params)]

    def visualize(self, rec: rr.RecordingStream, entity_path: str, grid_map: Any) -> None:
        self.check(grid_map)
        values = unwrapped_layer(grid_map, self.params["layer"])
        mask = np.isfinite(values)
        z = np.zeros_like(values) if self.params["flat"] else values
        color_layer = _color_layer_or(self.params, self.params["layer"])
        _points(rec, entity_path, grid_map, z, mask, params=self.params, color_layer=color_layer)


class FlatPointCloudVisualization(Visualization):
    """Every cell as a point at the constant ``height`` (grid_map adds a constant layer)."""

    type_name = "flat_point_cloud"
    parameters: ClassVar = {"height": (0.0, (int, float)), **_POINT_EXTRAS}

    def required_layers(self) -> list[str]:
        return _color_layers(self.params)

    def visualize(self, rec: rr.RecordingStream, entity_path: str, grid_map: Any) -> None:
        self.check(grid_map)
        shape = tuple(int(v) for v in grid_map.size)
        z = np.full(shape, float(self.params["height"]))
        mask = np.ones(shape, dtype=bool)
        _points(
            rec,
            entity_path,
            grid_map,
            z,
            mask,
            params=self.params,
            color_layer=self.params["color_layer"],
        )


class VectorVisualization(Visualization):
    """Arrows from (x, y, position_layer) along (prefix+x, prefix+y, prefix+z) · scale."""

    type_name = "vectors"
    parameters: ClassVar = {
        "layer_prefix": (_REQUIRED, (str,)),
        "position_layer": (_REQUIRED, (str,)),
        "scale": (1.0, (int, float)),
        "line_width": (0.003, (int, float)),
        "color": (65280, (int,)),
    }

    def required_layers(self) -> list[str]:
        prefix = self.params["layer_prefix"]
        return [self.params["position_layer"], prefix + "x", prefix + "y", prefix + "z"]

    def visualize(self, rec: rr.RecordingStream, entity_path: str, grid_map: Any) -> None:
        self.check(grid_map)
        position_layer, *vector_layers = self.required_layers()
        z = unwrapped_layer(grid_map, position_layer)
        vectors = np.stack([unwrapped_layer(grid_map, layer) for layer in vector_layers], -1)
        mask = np.isfinite(z) & np.isfinite(vectors).all(axis=-1)
        x, y = unwrapped_cell_centres(grid_map)
        origins = np.stack([x[mask], y[mask], z[mask]], axis=-1)
        rec.log(
            entity_path,
            rr.Arrows3D(
                origins=origins,
                vectors=vectors[mask] * float(self.params["scale"]),
                radii=0.5 * float(self.params["line_width"]),
                colors=[color_value_to_rgba(self.params["color"])],
            ),
        )


class OccupancyGridVisualization(Visualization):
    """``layer`` scaled from [data_min, data_max] to occupancy 0…100 (NaN unknown), drawn as
    an rr.GridMap in the map plane with RViz's map colours, as nav_msgs/OccupancyGrid in RViz.
    """

    type_name = "occupancy_grid"
    parameters: ClassVar = {
        "layer": (_REQUIRED, (str,)),
        "data_min": (_REQUIRED, (int, float)),
        "data_max": (_REQUIRED, (int, float)),
    }

    def required_layers(self) -> list[str]:
        return [self.params["layer"]]

    def visualize(self, rec: rr.RecordingStream, entity_path: str, grid_map: Any) -> None:
        self.check(grid_map)
        occupancy = to_occupancy(
            unwrapped_layer(grid_map, self.params["layer"]),
            float(self.params["data_min"]),
            float(self.params["data_max"]),
        )
        grid = to_row_major_from_lower_left(occupancy)
        height, width = grid.shape
        px, py = (float(v) for v in grid_map.position)
        lx, ly = (float(v) for v in grid_map.length)
        rec.log(
            entity_path,
            rr.GridMap(
                data=grid.tobytes(),
                format=rr.components.ImageFormat(
                    width=width, height=height, color_model="L", channel_datatype="U8"
                ),
                cell_size=float(grid_map.resolution),
                translation=[px - 0.5 * lx, py - 0.5 * ly, 0.0],
                colormap=rr.components.Colormap.RvizMap,
                opacity=0.7,
            ),
        )


class GridCellsVisualization(Visualization):
    """Cells with lower_threshold ≤ value ≤ upper_threshold as flat squares at z = 0."""

    type_name = "grid_cells"
    parameters: ClassVar = {
        "layer": (_REQUIRED, (str,)),
        "lower_threshold": (-math.inf, (int, float)),
        "upper_threshold": (math.inf, (int, float)),
        "color": (0x19FF00, (int,)),
    }

    def required_layers(self) -> list[str]:
        return [self.params["layer"]]

    def visualize(self, rec: rr.RecordingStream, entity_path: str, grid_map: Any) -> None:
        self.check(grid_map)
        values = unwrapped_layer(grid_map, self.params["layer"])
        with np.errstate(invalid="ignore"):
            mask = (
                np.isfinite(values)
                & (values >= self.params["lower_threshold"])
                & (values <= self.params["upper_threshold"])
            )
        x, y = unwrapped_cell_centres(grid_map)
        centres = np.stack([x[mask], y[mask], np.zeros(int(mask.sum()))], axis=-1)
        half = 0.5 * float(grid_map.resolution)
        rec.log(
            entity_path,
            rr.Boxes3D(
                centers=centres,
                half_sizes=[(half, half, 0.0)],
                colors=[color_value_to_rgba(self.params["color"], 200)],
                fill_mode="solid",
            ),
        )


class MapRegionVisualization(Visualization):
    """The map's border as a closed line strip at z = 0."""

    type_name = "map_region"
    parameters: ClassVar = {"line_width": (0.003, (int, float)), "color": (16777215, (int,))}

    def visualize(self, rec: rr.RecordingStream, entity_path: str, grid_map: Any) -> None:
        rec.log(
            entity_path,
            rr.LineStrips3D(
                [map_border(grid_map)],
                radii=0.5 * float(self.params["line_width"]),
                colors=[color_value_to_rgba(self.params["color"])],
            ),
        )


class HeightFieldVisualization(Visualization):
    """The height layer as a triangle mesh coloured through a colour map (NaN cells left out)."""

    type_name = "height_field"
    parameters: ClassVar = {
        "height_layer": ("elevation", (str,)),
        "color_layer": (None, (str,)),
        "colormap": ("turbo", (str,)),
        "data_min": (None, (int, float)),
        "data_max": (None, (int, float)),
    }

    def required_layers(self) -> list[str]:
        return [self.params["height_layer"], *_color_layers(self.params)]

    def visualize(self, rec: rr.RecordingStream, entity_path: str, grid_map: Any) -> None:
        self.check(grid_map)
        low, high = self.params["data_min"], self.params["data_max"]
        log_height_field(
            rec,
            entity_path,
            grid_map,
            self.params["height_layer"],
            self.params["color_layer"],
            self.params["colormap"],
            value_range=None if low is None or high is None else (float(low), float(high)),
        )


VISUALIZATION_TYPES: dict[str, type[Visualization]] = {
    cls.type_name: cls
    for cls in (
        PointCloudVisualization,
        FlatPointCloudVisualization,
        VectorVisualization,
        OccupancyGridVisualization,
        GridCellsVisualization,
        MapRegionVisualization,
        HeightFieldVisualization,
    )
}


@dataclass
class VisualizationConfig:
    """The visualizations of one grid_map_visualization config and its ``grid_map_topic``."""

    visualizations: list[Visualization]
    grid_map_topic: str | None = None

    def check(self, grid_map: Any) -> None:
        """ConfigError for the first visualization that reads a layer the map lacks."""
        for visualization in self.visualizations:
            visualization.check(grid_map)

    def visualize(self, rec: rr.RecordingStream, entity_path: str, grid_map: Any) -> None:
        """Log every visualization at ``{entity_path}/{name}``."""
        for visualization in self.visualizations:
            visualization.visualize(rec, f"{entity_path}/{visualization.name}", grid_map)


def make_visualization(
    name: str, type_name: str, params: Mapping[str, Any] | None = None
) -> Visualization:
    """One visualization of a grid_map_visualization type; ConfigError naming valid types."""
    cls = VISUALIZATION_TYPES.get(str(type_name))
    if cls is None:
        raise ConfigError(
            f"visualization {name!r}: unknown type {type_name!r}; valid types: "
            f"{', '.join(VISUALIZATION_TYPES)}"
        )
    return cls.from_params(name, params)


def parse_visualization_config(data: Any, source: str = "config") -> VisualizationConfig:
    """Build the visualizations from parsed YAML (ROS 1 list or ROS 2 name list + sections)."""
    try:
        return _parse(data)
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None


def _parse(data: Any) -> VisualizationConfig:
    if not isinstance(data, Mapping):
        raise ConfigError("expected a mapping with 'grid_map_visualizations'")
    if "grid_map_visualizations" not in data:
        # A node's section: ROS 2 `<node>: ros__parameters: ...` or ROS 1 `<node>: ...`.
        sections = [v.get("ros__parameters", v) for v in data.values() if isinstance(v, Mapping)]
        sections = [v for v in sections if isinstance(v, Mapping)]
        nodes = [v for v in sections if "grid_map_visualizations" in v]
        if not nodes:
            raise ConfigError("no 'grid_map_visualizations' list (at the top or in a node section)")
        data = nodes[0]
    entries = data.get("grid_map_visualizations")
    if not isinstance(entries, Sequence) or isinstance(entries, str):
        raise ConfigError("'grid_map_visualizations' must be a list")
    visualizations: list[Visualization] = []
    for position, item in enumerate(entries):
        entry = item
        if isinstance(item, str):  # ROS 2: a name whose section holds type and params
            section = data.get(item)
            if not isinstance(section, Mapping):
                raise ConfigError(f"visualization {item!r} has no section with 'type'")
            entry = {"name": item, **section}
        if not isinstance(entry, Mapping):
            raise ConfigError(f"visualization #{position + 1} must be a mapping")
        unknown = sorted(set(entry) - {"name", "type", "params"})
        if unknown:
            raise ConfigError(
                f"visualization #{position + 1}: unknown key(s) {', '.join(unknown)}; "
                "valid keys: name, type, params"
            )
        if "name" not in entry or "type" not in entry:
            raise ConfigError(f"visualization #{position + 1} needs a 'name' and a 'type'")
        visualizations.append(
            make_visualization(str(entry["name"]), entry["type"], entry.get("params"))
        )
    names = [v.name for v in visualizations]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ConfigError(f"duplicate visualization name(s): {', '.join(duplicates)}")
    topic = data.get("grid_map_topic")
    return VisualizationConfig(visualizations, str(topic) if topic else None)


def load_visualization_config(path: str | Path) -> VisualizationConfig:
    """Read a grid_map_visualization YAML file; ConfigError naming the file on any problem."""
    data = read_yaml(path, ConfigError, "visualization config")
    return parse_visualization_config(data, str(path))


def default_visualization_config(height_layer: str = "elevation") -> VisualizationConfig:
    """What `gridmap view` shows without --config: the height field and the map border."""
    return VisualizationConfig(
        [
            HeightFieldVisualization.from_params("height_field", {"height_layer": height_layer}),
            MapRegionVisualization.from_params("map_region", {}),
        ]
    )
