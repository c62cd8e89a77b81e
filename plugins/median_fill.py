"""MedianFillFilter: fill holes with the median of the finite neighbours (grid_map_filters)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gridmap.filters import Filter, Parameter

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap

_CHUNK_ELEMENTS = 1 << 22


def _morph(mask: np.ndarray, erode: bool, iterations: int) -> np.ndarray:
    import cv2

    if iterations <= 0:
        return mask
    kernel = np.ones((3, 3), np.uint8)
    op = cv2.erode if erode else cv2.dilate
    # OpenCV's default border for erode/dilate never changes the result at the map edge.
    return op(mask.astype(np.uint8), kernel, iterations=iterations).astype(bool)


def fill_mask(valid: np.ndarray, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """(cells to fill, valid cells with sparse outliers removed) as grid_map computes them:
    an opening of the valid mask, then ``iterations`` dilations (at least one) and erosions."""
    cleaned = _morph(_morph(valid, erode=True, iterations=1), erode=False, iterations=1)
    closed = _morph(cleaned, erode=False, iterations=max(iterations, 1))
    closed = _morph(closed, erode=True, iterations=iterations)
    return closed, cleaned


def window_medians(data: np.ndarray, rows: np.ndarray, cols: np.ndarray, radius: int) -> np.ndarray:
    """Median of the finite values in the (2r+1)² square (cut at the map edge) around cells.

    As grid_map (``nth_element`` at n/2), an even number of values gives the upper median.
    """
    from numpy.lib.stride_tricks import sliding_window_view

    k = 2 * radius + 1
    padded = np.pad(data.astype(np.float32), radius, constant_values=np.nan)
    windows = sliding_window_view(padded, (k, k))
    out = np.full(rows.size, np.nan, dtype=np.float32)
    step = max(1, _CHUNK_ELEMENTS // (k * k))
    for start in range(0, rows.size, step):
        r, c = rows[start : start + step], cols[start : start + step]
        values = np.sort(windows[r, c].reshape(r.size, k * k), axis=1)  # NaN sorts last
        count = np.count_nonzero(np.isfinite(values), axis=1)
        picked = np.take_along_axis(values, (count // 2)[:, None], axis=1)[:, 0]
        out[start : start + step] = np.where(count > 0, picked, np.nan)
    return out


class MedianFillFilter(Filter):
    """Fill holes (inside the closed valid area) with the median of finite neighbours."""

    plugin_names = ("gridMapFilters/MedianFillFilter",)
    parameters = (
        Parameter("input_layer", "str", doc="layer with holes", role="input"),
        Parameter("output_layer", "str", doc="filled layer", role="output"),
        Parameter("fill_hole_radius", "float", doc="half width of the median window [m]"),
        Parameter("filter_existing_values", "bool", False, "also median-filter finite cells"),
        Parameter("existing_value_radius", "float", None, "window half width for finite cells [m]"),
        Parameter(
            "num_erode_dilation_iterations", "int", doc="closing iterations of the fill mask"
        ),
        Parameter(
            "fill_mask_layer",
            "str",
            doc="layer holding the fill mask (reused if present)",
            role="output",
        ),
        Parameter("debug", "bool", False, "also store the outlier-free valid mask"),
        Parameter(
            "debug_infill_mask_layer", "str", None, "layer for the debug mask", role="output"
        ),
    )

    def configure(self) -> None:
        p = self.params
        if not p["fill_hole_radius"] >= 0:
            raise self.config_error("fill_hole_radius", "must be >= 0")
        if p["filter_existing_values"]:
            if p["existing_value_radius"] is None:
                raise self.config_error(
                    "existing_value_radius", "missing (needed with filter_existing_values)"
                )
            if not p["existing_value_radius"] >= 0:
                raise self.config_error("existing_value_radius", "must be >= 0")
        if p["debug"] and p["debug_infill_mask_layer"] is None:
            raise self.config_error("debug_infill_mask_layer", "missing (needed with debug)")
        if p["num_erode_dilation_iterations"] < 0:
            raise self.config_error("num_erode_dilation_iterations", "must be >= 0")

    def apply(self, grid_map: GridMap) -> None:
        p = self.params
        data = grid_map.get_unwrapped(p["input_layer"])
        finite = np.isfinite(data)
        if grid_map.exists(p["fill_mask_layer"]):
            should_fill = grid_map.get_unwrapped(p["fill_mask_layer"]) != 0
        else:
            should_fill, cleaned = fill_mask(finite, p["num_erode_dilation_iterations"])
            grid_map.set_unwrapped(p["fill_mask_layer"], should_fill.astype(np.float32))
            if p["debug"]:
                grid_map.set_unwrapped(p["debug_infill_mask_layer"], cleaned.astype(np.float32))
        out = data.copy()
        resolution = grid_map.resolution
        # static_cast<size_t>(radius / resolution): truncation, as grid_map.
        holes = np.nonzero(~finite & should_fill)
        out[holes] = window_medians(data, *holes, int(p["fill_hole_radius"] / resolution))
        if p["filter_existing_values"]:
            known = np.nonzero(finite & should_fill)
            radius = int(p["existing_value_radius"] / resolution)
            out[known] = window_medians(data, *known, radius)
        grid_map.set_unwrapped(p["output_layer"], out)
