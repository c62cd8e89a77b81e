"""InpaintFilter: fill holes with OpenCV's Navier-Stokes inpainting (grid_map_cv)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gridmap.filters import Filter, Parameter

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap


def inpaint(data: np.ndarray, radius_cells: float) -> np.ndarray:
    """``data`` with its non-finite cells filled by ``cv2.inpaint`` (INPAINT_NS).

    Unlike grid_map, which quantises the layer to an 8-bit image first, the layer is scaled to
    [0, 1] and inpainted as a 32-bit float image; finite cells keep their exact values.
    """
    import cv2

    finite = np.isfinite(data)
    if finite.all() or not finite.any():
        return data.astype(np.float32, copy=True)
    low = float(data[finite].min())
    span = float(data[finite].max()) - low
    scale = span if span > 0 else 1.0
    image = np.where(finite, (data - low) / scale, 0.0).astype(np.float32)
    mask = (~finite).astype(np.uint8)
    filled = cv2.inpaint(image, mask, float(radius_cells), cv2.INPAINT_NS)
    out = filled.astype(np.float64) * scale + low
    out[finite] = data[finite]
    return out.astype(np.float32)


class InpaintFilter(Filter):
    """Fill the holes of a layer by Navier-Stokes inpainting (OpenCV)."""

    plugin_names = ("gridMapCv/InpaintFilter",)
    parameters = (
        Parameter("input_layer", "str", doc="layer with holes", role="input"),
        Parameter("output_layer", "str", doc="filled layer", role="output"),
        Parameter("radius", "float", doc="inpainting neighbourhood radius [m]"),
    )

    def configure(self) -> None:
        if not self.params["radius"] >= 0:
            raise self.config_error("radius", f"must be >= 0, got {self.params['radius']}")

    def apply(self, grid_map: GridMap) -> None:
        data = grid_map.get_unwrapped(self.params["input_layer"])
        out = inpaint(data, self.params["radius"] / grid_map.resolution)
        grid_map.set_unwrapped(self.params["output_layer"], out)
