"""TraversabilityFilter: slope, step height and roughness against critical values, combined
into a traversability in [0, 1] (not in grid_map; after traversability_estimation)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gridmap.filters import Filter, Parameter
from gridmap.filters.ops import disk_offsets, finite_extreme, local_planes

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap


def terrain_measures(
    height: np.ndarray, resolution: float, radius: float, step_radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(slope [rad], step height [m], roughness [m]) for every finite cell.

    Slope is the angle between the normal of the plane fitted to the finite points within
    ``radius`` and +z; roughness the standard deviation of those points from the plane (square
    root of the smallest covariance eigenvalue); step height the difference between the highest
    and lowest finite cell within ``step_radius``. NaN where the cell is not finite or fewer
    than 3 points support the plane.
    """
    valid = np.isfinite(height)
    slope = np.full(height.shape, np.nan)
    roughness = np.full(height.shape, np.nan)
    _count, eigenvalues, normal = local_planes(
        height, resolution, disk_offsets(radius, resolution), valid
    )
    with np.errstate(invalid="ignore"):
        slope[valid] = np.arccos(np.clip(np.abs(normal[:, 2]), 0.0, 1.0))
        roughness[valid] = np.sqrt(np.maximum(eigenvalues[:, 0], 0.0))
    footprint = disk_offsets(step_radius, resolution)
    step = finite_extreme(height, footprint, largest=True) - finite_extreme(
        height, footprint, largest=False
    )
    step[~valid] = np.nan
    return slope, step, roughness


class TraversabilityFilter(Filter):
    """Traversability in [0, 1] from slope, step height and roughness with critical values."""

    plugin_names = ("gridmap/TraversabilityFilter",)
    parameters = (
        Parameter("input_layer", "str", "elevation", "height layer", role="input"),
        Parameter("output_layer", "str", "traversability", "result layer", role="output"),
        Parameter("radius", "float", 0.1, "plane-fit radius for slope and roughness [m]"),
        Parameter("step_radius", "float", None, "radius for the step height [m] (default radius)"),
        Parameter("critical_slope", "float", 0.5, "slope at which the terrain is blocked [rad]"),
        Parameter("critical_step_height", "float", 0.15, "blocking step height [m]"),
        Parameter("critical_roughness", "float", 0.05, "blocking roughness [m]"),
        Parameter("slope_weight", "float", 1.0 / 3.0, "weight of the slope term"),
        Parameter("step_weight", "float", 1.0 / 3.0, "weight of the step term"),
        Parameter("roughness_weight", "float", 1.0 / 3.0, "weight of the roughness term"),
        Parameter("slope_layer", "str", "slope", "also store the slope here ('' to skip)"),
        Parameter("step_height_layer", "str", "step_height", "also store the step height"),
        Parameter("roughness_layer", "str", "roughness", "also store the roughness"),
    )

    def configure(self) -> None:
        p = self.params
        for key in ("radius", "critical_slope", "critical_step_height", "critical_roughness"):
            if not p[key] > 0:
                raise self.config_error(key, f"must be > 0, got {p[key]}")
        if p["step_radius"] is not None and not p["step_radius"] >= 0:
            raise self.config_error("step_radius", "must be >= 0")
        weights = [p["slope_weight"], p["step_weight"], p["roughness_weight"]]
        if min(weights) < 0 or not sum(weights) > 0:
            raise self.config_error("slope_weight", "weights must be >= 0 and not all zero")

    def output_layers(self) -> list[str]:
        p = self.params
        extra = [p[k] for k in ("slope_layer", "step_height_layer", "roughness_layer") if p[k]]
        return [p["output_layer"], *extra]

    def apply(self, grid_map: GridMap) -> None:
        p = self.params
        height = grid_map.get_unwrapped(p["input_layer"]).astype(np.float64)
        step_radius = p["radius"] if p["step_radius"] is None else p["step_radius"]
        slope, step, roughness = terrain_measures(
            height, grid_map.resolution, p["radius"], step_radius
        )
        weights = np.array([p["slope_weight"], p["step_weight"], p["roughness_weight"]])
        weights = weights / weights.sum()
        terms = [
            1.0 - slope / p["critical_slope"],
            1.0 - step / p["critical_step_height"],
            1.0 - roughness / p["critical_roughness"],
        ]
        with np.errstate(invalid="ignore"):
            total = sum(w * t for w, t in zip(weights, terms, strict=True))
            blocked = np.zeros(height.shape, dtype=bool)
            for term in terms:
                blocked |= term <= 0.0
        traversability = np.where(blocked, 0.0, np.clip(total, 0.0, 1.0))
        traversability[~(np.isfinite(slope) & np.isfinite(step) & np.isfinite(roughness))] = np.nan
        grid_map.set_unwrapped(p["output_layer"], traversability.astype(np.float32))
        for key, values in (
            ("slope_layer", slope),
            ("step_height_layer", step),
            ("roughness_layer", roughness),
        ):
            if p[key]:
                grid_map.set_unwrapped(p[key], values.astype(np.float32))
