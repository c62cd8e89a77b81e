"""Circular-neighbourhood filters: MeanInRadius, MinInRadius (grid_map) and MaxInRadius."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gridmap.filters import Filter, Parameter
from gridmap.filters.ops import disk_offsets, finite_extreme, finite_mean

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap


class _RadiusFilter(Filter):
    parameters = (
        Parameter("input_layer", "str", doc="layer to filter", role="input"),
        Parameter("output_layer", "str", doc="result layer", role="output"),
        Parameter("radius", "float", doc="radius of the circle around each cell centre [m]"),
    )

    def configure(self) -> None:
        if not self.params["radius"] >= 0.0:
            raise self.config_error("radius", f"must be >= 0, got {self.params['radius']}")

    def _inputs(self, grid_map: GridMap) -> tuple[np.ndarray, np.ndarray]:
        data = grid_map.get_unwrapped(self.params["input_layer"]).astype(np.float64)
        return data, disk_offsets(self.params["radius"], grid_map.resolution)


class MeanInRadiusFilter(_RadiusFilter):
    """Mean of the finite cells within a radius, for every cell (fills holes)."""

    plugin_names = ("gridMapFilters/MeanInRadiusFilter",)

    def apply(self, grid_map: GridMap) -> None:
        data, footprint = self._inputs(grid_map)
        out = finite_mean(data, footprint)
        grid_map.set_unwrapped(self.params["output_layer"], out.astype(np.float32))


class MinInRadiusFilter(_RadiusFilter):
    """Minimum of the finite cells within a radius, for every finite cell."""

    plugin_names = ("gridMapFilters/MinInRadiusFilter",)
    _largest = False

    def apply(self, grid_map: GridMap) -> None:
        data, footprint = self._inputs(grid_map)
        out = finite_extreme(data, footprint, largest=self._largest)
        out[~np.isfinite(data)] = np.nan
        grid_map.set_unwrapped(self.params["output_layer"], out.astype(np.float32))


class MaxInRadiusFilter(MinInRadiusFilter):
    """Maximum of the finite cells within a radius, for every finite cell (not in grid_map)."""

    plugin_names = ("gridmap/MaxInRadiusFilter",)
    _largest = True
