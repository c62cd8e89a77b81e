"""Rerun logging of grid maps, point clouds, poses and grid_map_visualization types.

The public names are imported lazily, so ``import gridmap.viz.colormaps`` does not load rerun::

    from gridmap.viz import new_recording, set_time, log_grid_map, replay_blueprint
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "new_recording": "rerun_logging",
    "close_recording": "rerun_logging",
    "set_time": "rerun_logging",
    "log_grid_map": "rerun_logging",
    "log_height_field": "rerun_logging",
    "log_layer_image": "rerun_logging",
    "layer_entity": "rerun_logging",
    "log_point_cloud": "rerun_logging",
    "log_pose": "rerun_logging",
    "log_trajectory": "rerun_logging",
    "log_transform": "rerun_logging",
    "log_scalars": "rerun_logging",
    "log_text": "rerun_logging",
    "log_series_style": "rerun_logging",
    "replay_blueprint": "blueprints",
    "demo_blueprint": "blueprints",
    "load_visualization_config": "visualizations",
    "parse_visualization_config": "visualizations",
    "make_visualization": "visualizations",
    "VisualizationConfig": "visualizations",
    "VISUALIZATION_TYPES": "visualizations",
    "RecordingContents": "readback",
    "apply_colormap": "colormaps",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'gridmap.viz' has no attribute {name!r}")
    return getattr(importlib.import_module(f"gridmap.viz.{module}"), name)
