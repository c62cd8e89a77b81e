"""Colour layers (packed 0xRRGGBB floats): NormalColorMap, LightIntensity, ColorFill, ColorMap,
ColorBlending (grid_map_filters)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gridmap.filters import Filter, Parameter
from gridmap.filters.ops import pack_colors, unpack_colors

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap


def _normals(grid_map: GridMap, prefix: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return tuple(grid_map[prefix + axis].astype(np.float64) for axis in "xyz")


class NormalColorMapFilter(Filter):
    """Colour from a normal vector: x to red, y to green (-1..1), z to blue (0..1 -> 128..255)."""

    plugin_names = ("gridMapFilters/NormalColorMapFilter",)
    writes_colors = True
    parameters = (
        Parameter("input_layers_prefix", "str", doc="reads <prefix>x, y, z", role="input_prefix"),
        Parameter("output_layer", "str", doc="colour layer", role="output"),
    )

    def apply(self, grid_map: GridMap) -> None:
        nx, ny, nz = _normals(grid_map, self.params["input_layers_prefix"])
        color = pack_colors((nx + 1.0) / 2.0, (ny + 1.0) / 2.0, nz / 2.0 + 0.5)
        grid_map.add(self.params["output_layer"], color)


class LightIntensityFilter(Filter):
    """Grey shading max(-n·l, 0) of the normals under a light direction l."""

    plugin_names = ("gridMapFilters/LightIntensityFilter",)
    writes_colors = True
    parameters = (
        Parameter("input_layers_prefix", "str", doc="reads <prefix>x, y, z", role="input_prefix"),
        Parameter("output_layer", "str", doc="colour layer", role="output"),
        Parameter("light_direction", "list[float]", doc="direction of the light (3 values)"),
    )

    def configure(self) -> None:
        direction = np.asarray(self.params["light_direction"], dtype=np.float64)
        if direction.shape != (3,) or not np.linalg.norm(direction) > 0:
            raise self.config_error("light_direction", "needs 3 values, not all zero")
        self.direction = direction / np.linalg.norm(direction)

    def apply(self, grid_map: GridMap) -> None:
        nx, ny, nz = _normals(grid_map, self.params["input_layers_prefix"])
        lx, ly, lz = self.direction.astype(np.float32)
        dot = nx.astype(np.float32) * lx + ny.astype(np.float32) * ly + nz.astype(np.float32) * lz
        intensity = np.maximum(-dot, np.float32(0.0))
        intensity[~np.isfinite(dot)] = np.nan
        grid_map.add(self.params["output_layer"], pack_colors(intensity, intensity, intensity))


class ColorFillFilter(Filter):
    """A constant colour, everywhere or where the mask layer is finite."""

    plugin_names = ("gridMapFilters/ColorFillFilter",)
    writes_colors = True
    parameters = (
        Parameter("red", "float", doc="0..1"),
        Parameter("green", "float", doc="0..1"),
        Parameter("blue", "float", doc="0..1"),
        Parameter(
            "mask_layer", "str", None, "colour only where this layer is finite", role="input"
        ),
        Parameter("output_layer", "str", doc="colour layer", role="output"),
    )

    def apply(self, grid_map: GridMap) -> None:
        p = self.params
        value = pack_colors(np.float32(p["red"]), np.float32(p["green"]), np.float32(p["blue"]))
        if p["mask_layer"] is None:
            grid_map.add(p["output_layer"], float(value))
            return
        mask = np.isfinite(grid_map[p["mask_layer"]])
        out = np.where(mask, value, np.float32(np.nan)).astype(np.float32)
        grid_map.add(p["output_layer"], out)


class ColorMapFilter(Filter):
    """Linear colour map from min/value (min/color) to max/value (max/color), clamped."""

    plugin_names = ("gridMapFilters/ColorMapFilter",)
    writes_colors = True
    parameters = (
        Parameter("input_layer", "str", doc="layer to colour", role="input"),
        Parameter("output_layer", "str", doc="colour layer", role="output"),
        Parameter("min/value", "float", doc="value mapped to min/color"),
        Parameter("max/value", "float", doc="value mapped to max/color"),
        Parameter("min/color", "list[float]", doc="RGB 0..1 at min/value"),
        Parameter("max/color", "list[float]", doc="RGB 0..1 at max/value"),
    )

    def configure(self) -> None:
        for key in ("min/color", "max/color"):
            if len(self.params[key]) != 3:
                raise self.config_error(key, "needs 3 values (red, green, blue)")

    def apply(self, grid_map: GridMap) -> None:
        p = self.params
        low, high = p["min/value"], p["max/value"]
        data = grid_map[p["input_layer"]]
        value = np.minimum(np.maximum(data, np.float32(low)), np.float32(high)).astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            factor = (value - low) / (high - low)
        c0 = np.asarray(p["min/color"], dtype=np.float32)
        c1 = np.asarray(p["max/color"], dtype=np.float32)
        channels = [(c0[k] + factor * (c1[k] - c0[k])).astype(np.float32) for k in range(3)]
        color = pack_colors(*channels)
        color[~np.isfinite(data)] = np.nan
        grid_map.add(p["output_layer"], color)


class ColorBlendingFilter(Filter):
    """Blend a foreground colour layer over a background one (normal, hard/soft light)."""

    plugin_names = ("gridMapFilters/ColorBlendingFilter",)
    writes_colors = True
    parameters = (
        Parameter("background_layer", "str", doc="colour layer below", role="input"),
        Parameter("foreground_layer", "str", doc="colour layer on top", role="input"),
        Parameter(
            "blend_mode",
            "str",
            "normal",
            "blend mode",
            choices=("normal", "hard_light", "soft_light"),
        ),
        Parameter("opacity", "float", doc="0..1 weight of the blended colour"),
        Parameter("output_layer", "str", doc="colour layer", role="output"),
    )

    def apply(self, grid_map: GridMap) -> None:
        p = self.params
        background = grid_map[p["background_layer"]]
        foreground = grid_map[p["foreground_layer"]]
        bg = np.stack(unpack_colors(background)).astype(np.float32)
        fg = np.stack(unpack_colors(foreground)).astype(np.float32)
        opacity = np.float32(p["opacity"])
        mode = p["blend_mode"]
        if mode == "normal":
            blended = fg
        elif mode == "hard_light":
            dark = fg.mean(axis=0) < 0.5
            blended = np.where(dark, 2.0 * bg * fg, 1.0 - 2.0 * (1.0 - bg) * (1.0 - fg))
        else:  # soft light, Pegtop's formula as grid_map
            blended = (1.0 - 2.0 * fg) * bg * bg + 2.0 * bg * fg
        mixed = (np.float32(1.0) - opacity) * bg + opacity * blended
        out = pack_colors(*mixed.astype(np.float32))
        out = np.where(np.isnan(foreground), background, out)
        out = np.where(np.isnan(background), foreground, out)
        grid_map.add(p["output_layer"], out.astype(np.float32))
