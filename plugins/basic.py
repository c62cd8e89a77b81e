"""Layer bookkeeping filters: Threshold, Duplication, Deletion, SetBasicLayers,
BufferNormalizer and Mock (grid_map_filters)."""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING

import numpy as np

from gridmap.filters import Filter, Parameter

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap

logger = logging.getLogger(__name__)


class ThresholdFilter(Filter):
    """Set the output layer to ``set_to`` where the condition layer is below/above a threshold."""

    plugin_names = ("gridMapFilters/ThresholdFilter",)
    parameters = (
        Parameter(
            "condition_layer", "str", None, "layer compared with the threshold", role="input"
        ),
        Parameter("output_layer", "str", None, "existing layer whose cells are set", role="input"),
        Parameter(
            "layer",
            "str",
            None,
            "older grid_map form: condition and output layer at once; non-finite cells kept",
            role="input",
        ),
        Parameter("lower_threshold", "float", None, "cells below are set (give one threshold)"),
        Parameter("upper_threshold", "float", None, "cells above are set (give one threshold)"),
        Parameter("set_to", "float", doc="value written where the threshold is exceeded"),
    )

    def configure(self) -> None:
        p = self.params
        if (p["lower_threshold"] is None) == (p["upper_threshold"] is None):
            raise self.config_error(
                "lower_threshold", "set either 'lower_threshold' or 'upper_threshold', not both"
            )
        if p["layer"] is None and (p["condition_layer"] is None or p["output_layer"] is None):
            missing = "condition_layer" if p["condition_layer"] is None else "output_layer"
            raise self.config_error(
                missing, "missing; give 'condition_layer' and 'output_layer' (or 'layer')"
            )

    def apply(self, grid_map: GridMap) -> None:
        p = self.params
        legacy = p["layer"] is not None and p["condition_layer"] is None
        condition = grid_map[p["condition_layer"] or p["layer"]]
        output = grid_map[p["output_layer"] or p["layer"]]
        with np.errstate(invalid="ignore"):
            if p["lower_threshold"] is not None:
                # !(c >= t): a NaN condition also triggers, as in grid_map's current filter.
                hit = ~(condition >= p["lower_threshold"])
            else:
                hit = ~(condition <= p["upper_threshold"])
        if legacy:
            hit &= np.isfinite(condition)
        output[hit] = p["set_to"]


class DuplicationFilter(Filter):
    """Copy a layer under a new name."""

    plugin_names = ("gridMapFilters/DuplicationFilter",)
    parameters = (
        Parameter("input_layer", "str", doc="layer to copy", role="input"),
        Parameter("output_layer", "str", doc="name of the copy", role="output"),
    )

    def apply(self, grid_map: GridMap) -> None:
        grid_map.add(self.params["output_layer"], grid_map[self.params["input_layer"]])


class DeletionFilter(Filter):
    """Erase layers (layers that do not exist are skipped with a warning)."""

    plugin_names = ("gridMapFilters/DeletionFilter",)
    parameters = (Parameter("layers", "list[str]", doc="layers to erase"),)

    def removed_layers(self) -> list[str]:
        return list(self.params["layers"])

    def apply(self, grid_map: GridMap) -> None:
        for layer in self.params["layers"]:
            if not grid_map.erase(layer):
                logger.warning("%s: layer %r does not exist and is not deleted", self.where, layer)


class SetBasicLayersFilter(Filter):
    """Set the map's basic layers (layers that do not exist are left out with a warning)."""

    plugin_names = ("gridMapFilters/SetBasicLayersFilter",)
    parameters = (Parameter("layers", "list[str]", doc="the new basic layers"),)

    def apply(self, grid_map: GridMap) -> None:
        present = []
        for layer in self.params["layers"]:
            if grid_map.exists(layer):
                present.append(layer)
            else:
                logger.warning("%s: layer %r does not exist, not a basic layer", self.where, layer)
        grid_map.set_basic_layers(present)


class BufferNormalizerFilter(Filter):
    """Reorder the circular buffer so the start index is (0, 0)."""

    plugin_names = ("gridMapFilters/BufferNormalizerFilter",)

    def apply(self, grid_map: GridMap) -> None:
        grid_map.convert_to_default_start_index()


class MockFilter(Filter):
    """Do nothing for ``processing_time`` milliseconds (for testing chains)."""

    plugin_names = ("gridMapFilters/MockFilter",)
    parameters = (
        Parameter("processing_time", "int", doc="milliseconds to wait"),
        Parameter("print_name", "bool", False, "log the filter name on every update"),
    )

    def configure(self) -> None:
        if self.params["processing_time"] < 0:
            raise self.config_error("processing_time", "must be >= 0")

    def apply(self, grid_map: GridMap) -> None:
        if self.params["print_name"]:
            logger.info("%s: update()", self.name)
        time.sleep(self.params["processing_time"] / 1000.0)
