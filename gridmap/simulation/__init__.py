"""Synthetic logs: a terrain, a legged robot walking over it, and a depth camera looking ahead.

``gridmap simulate`` (and the sample logs in ``sample_logs/``) use this package; tests and
benchmarks use it to make logs with a known ground truth.
"""

from __future__ import annotations

from gridmap.simulation.camera import DepthCamera, StructuredLightNoise, cast_rays
from gridmap.simulation.robot import Trajectory, WalkConfig, simulate_walk
from gridmap.simulation.terrain import HeightField, Rock, Terrain

__all__ = [
    "DepthCamera",
    "HeightField",
    "Rock",
    "StructuredLightNoise",
    "Terrain",
    "Trajectory",
    "WalkConfig",
    "cast_rays",
    "simulate_walk",
]
