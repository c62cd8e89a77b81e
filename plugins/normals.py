"""Surface normals (area and raster methods) and curvature (grid_map_filters)."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from gridmap.filters import Filter, Parameter
from gridmap.filters.ops import disk_offsets, local_planes

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap

logger = logging.getLogger(__name__)

_AXES = {
    "x": np.array([1.0, 0.0, 0.0]),
    "y": np.array([0.0, 1.0, 0.0]),
    "z": np.array([0.0, 0.0, 1.0]),
}


def area_normals(
    height: np.ndarray, resolution: float, radius: float, axis: np.ndarray
) -> list[np.ndarray]:
    """Normal components [x, y, z] (float32, shape of ``height``) of the plane through the
    finite points within ``radius`` of each finite cell, oriented towards ``axis``; +z where
    fewer than 3 points or the points lie on a line (second eigenvalue <= 1e-8); NaN at
    non-finite cells."""
    valid = np.isfinite(height)
    count, eigenvalues, normal = local_planes(
        height, resolution, disk_offsets(radius, resolution), valid
    )
    degenerate = (count < 3) | ~(eigenvalues[:, 1] > 1e-8)
    normal[degenerate] = (0.0, 0.0, 1.0)
    sign = np.where(normal @ axis < 0.0, -1.0, 1.0)
    flat = None if valid.all() else np.flatnonzero(valid)
    components = []
    for k in range(3):
        values = (normal[:, k] * sign).astype(np.float32)
        if flat is None:
            components.append(values.reshape(height.shape))
        else:
            component = np.full(height.size, np.nan, dtype=np.float32)
            component[flat] = values
            components.append(component.reshape(height.shape))
    return components


def raster_normals(height: np.ndarray, resolution: float, axis: np.ndarray) -> list[np.ndarray]:
    """Normal components [x, y, z] (float32) from the neighbouring cells (grid_map's raster
    method): central differences, one-sided where one neighbour is missing; NaN on the map
    border and where both neighbours along an axis, or one neighbour and the cell, are
    missing."""
    n0, n1 = height.shape
    out = [np.full((n0, n1), np.nan, dtype=np.float32) for _ in range(3)]
    if n0 < 3 or n1 < 3:
        return out
    centre = height[1:-1, 1:-1]
    top, bottom = height[:-2, 1:-1].copy(), height[2:, 1:-1].copy()
    left, right = height[1:-1, :-2].copy(), height[1:-1, 2:].copy()
    fc = np.isfinite(centre)

    def one_axis(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fl, fh = np.isfinite(low), np.isfinite(high)
        config = fl.astype(int) + 2 * fc + 4 * fh
        distance = np.full(centre.shape, np.nan)
        distance[(config == 7) | (config == 5)] = 2.0 * resolution
        low_missing = config == 6
        high_missing = config == 3
        low[low_missing] = centre[low_missing]
        high[high_missing] = centre[high_missing]
        distance[low_missing | high_missing] = resolution
        return (high - low) / distance, np.isfinite(distance)

    with np.errstate(invalid="ignore"):
        gx, ok_x = one_axis(top, bottom)
        gy, ok_y = one_axis(left, right)
    inverse_norm = 1.0 / np.sqrt(gx * gx + gy * gy + 1.0)
    components = [gx * inverse_norm, gy * inverse_norm, inverse_norm]
    flip = components[0] * axis[0] + components[1] * axis[1] + components[2] * axis[2] < 0.0
    invalid = ~(ok_x & ok_y)
    for k, component in enumerate(components):
        oriented = np.where(flip, -component, component)
        oriented[invalid] = np.nan
        out[k][1:-1, 1:-1] = oriented
    return out


class NormalVectorsFilter(Filter):
    """Surface normals from a plane fit in a radius (area) or from neighbour cells (raster)."""

    plugin_names = ("gridMapFilters/NormalVectorsFilter",)
    parameters = (
        Parameter("input_layer", "str", doc="height layer", role="input"),
        Parameter(
            "output_layers_prefix", "str", doc="writes <prefix>x, y, z", role="output_prefix"
        ),
        Parameter(
            "normal_vector_positive_axis",
            "str",
            doc="normals point towards this axis",
            choices=("x", "y", "z"),
        ),
        Parameter(
            "algorithm", "str", "area", "area (plane fit) or raster", choices=("area", "raster")
        ),
        Parameter("radius", "float", None, "area method radius [m]; missing or <= 0: raster"),
        Parameter("parallelization_enabled", "bool", False, "accepted for grid_map compatibility"),
        Parameter("thread_number", "int", -1, "accepted for grid_map compatibility"),
    )

    def configure(self) -> None:
        p = self.params
        self.method = p["algorithm"]
        if self.method == "area" and (p["radius"] is None or not p["radius"] > 0):
            logger.warning("%s: no positive 'radius'; using the raster method", self.where)
            self.method = "raster"

    def apply(self, grid_map: GridMap) -> None:
        p = self.params
        height = grid_map.get_unwrapped(p["input_layer"]).astype(np.float64)
        axis = _AXES[p["normal_vector_positive_axis"]]
        if self.method == "area":
            if p["radius"] <= 0.5 * grid_map.resolution:
                logger.warning("%s: radius %.4g is at most half a cell", self.where, p["radius"])
            normals = area_normals(height, grid_map.resolution, p["radius"], axis)
        else:
            normals = raster_normals(height, grid_map.resolution, axis)
        prefix = p["output_layers_prefix"]
        for name, component in zip("xyz", normals, strict=True):
            grid_map.set_unwrapped(prefix + name, component)


def curvature(height: np.ndarray, resolution: float) -> np.ndarray:
    """-2 (D + E) with D, E the second differences along columns and rows over the squared
    resolution (neighbours clamped at the border; a missing neighbour makes its term 0)."""
    h = height.astype(np.float64)
    padded = np.pad(h, 1, mode="edge")
    l2 = np.float32(resolution) * np.float32(resolution)
    with np.errstate(invalid="ignore"):
        d = ((padded[1:-1, :-2] + padded[1:-1, 2:]) / 2.0 - h) / l2
        e = ((padded[:-2, 1:-1] + padded[2:, 1:-1]) / 2.0 - h) / l2
    d = np.where(np.isfinite(d), d, 0.0)
    e = np.where(np.isfinite(e), e, 0.0)
    return np.where(np.isfinite(h), -2.0 * (d + e), np.nan)


class CurvatureFilter(Filter):
    """Curvature of a height layer (ArcGIS' formula, as grid_map)."""

    plugin_names = ("gridMapFilters/CurvatureFilter",)
    parameters = (
        Parameter("input_layer", "str", doc="height layer", role="input"),
        Parameter("output_layer", "str", doc="curvature layer", role="output"),
    )

    def apply(self, grid_map: GridMap) -> None:
        out = curvature(grid_map.get_unwrapped(self.params["input_layer"]), grid_map.resolution)
        grid_map.set_unwrapped(self.params["output_layer"], out.astype(np.float32))
