"""SignedDistanceFieldFilter: planar signed distance to cells above a height (grid_map_sdf)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gridmap.filters import Filter, Parameter

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap


def signed_distance(occupied: np.ndarray, resolution: float) -> np.ndarray:
    """Signed distance [m] between cell centres: for a free cell the distance to the nearest
    occupied cell, for an occupied cell minus the distance to the nearest free cell; +inf
    everywhere without occupied cells, -inf everywhere without free cells."""
    from scipy.ndimage import distance_transform_edt

    if not occupied.any():
        return np.full(occupied.shape, np.inf)
    if occupied.all():
        return np.full(occupied.shape, -np.inf)
    outside = distance_transform_edt(~occupied)  # free cells: distance to an occupied cell
    inside = distance_transform_edt(occupied)  # occupied cells: distance to a free cell
    return resolution * np.where(occupied, -inside, outside)


class SignedDistanceFieldFilter(Filter):
    """Signed distance to the cells whose height is at least ``height`` (not in grid_map)."""

    plugin_names = ("gridmap/SignedDistanceFieldFilter",)
    parameters = (
        Parameter("input_layer", "str", "elevation", "height layer", role="input"),
        Parameter("output_layer", "str", "sdf", "signed distance layer [m]", role="output"),
        Parameter("height", "float", doc="cells at or above this height are obstacles"),
        Parameter(
            "unknown", "str", "free", "what empty (NaN) cells are", choices=("free", "obstacle")
        ),
    )

    def apply(self, grid_map: GridMap) -> None:
        p = self.params
        data = grid_map.get_unwrapped(p["input_layer"])
        finite = np.isfinite(data)
        with np.errstate(invalid="ignore"):
            occupied = finite & (data >= p["height"])
        if p["unknown"] == "obstacle":
            occupied |= ~finite
        out = signed_distance(occupied, grid_map.resolution)
        grid_map.set_unwrapped(p["output_layer"], out.astype(np.float32))
