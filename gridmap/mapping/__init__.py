"""Robot-centric probabilistic elevation mapping (ANYbotics/elevation_mapping's method).

>>> from gridmap.mapping import ElevationMapper, MappingConfig
>>> mapper = ElevationMapper(MappingConfig(length_in_x=2.5, length_in_y=2.5, resolution=0.01))
"""

from __future__ import annotations

from gridmap.mapping.config import (
    InputSource,
    MappingConfig,
    MotionUpdateConfig,
    SensorProcessorConfig,
)
from gridmap.mapping.mapper import FUSED_LAYERS, RAW_LAYERS, ElevationMapper, UpdateStats
from gridmap.mapping.sensor_models import SENSOR_PRESETS, sensor_preset

__all__ = [
    "FUSED_LAYERS",
    "RAW_LAYERS",
    "SENSOR_PRESETS",
    "ElevationMapper",
    "InputSource",
    "MappingConfig",
    "MotionUpdateConfig",
    "SensorProcessorConfig",
    "UpdateStats",
    "sensor_preset",
]
