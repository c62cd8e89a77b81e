"""grid_map's tutorial_demo: noise and outliers added to a surface, a mean filter restores it.

Run it::

    python -m gridmap.demos.tutorial --rrd tutorial.rrd     # or: gridmap demo tutorial ...

Every step (as in grid_map's tutorial_demo.cpp):

1. ``elevation`` = the simple demo's surface at time t, ``normal_x/y/z`` its unit normals;
2. ``noise`` uniform in ±0.015 m, ``elevation_noisy`` = elevation + noise;
3. 500 random positions in [−1, 1]² set to +∞ (outliers; those inside the map);
4. ``elevation_filtered``: over the submap from (1.0, 0.4) of 1.2 × 0.8 m, each cell is the mean
   of the valid (finite) noisy cells within 0.1 m, weighted by (0.1 − distance)² — computed as
   one correlation with the circle's weight kernel instead of a circle iterator per cell;
5. ``error`` = |elevation_filtered − elevation| and the RMSE.

``--smoother mean_in_radius`` uses the MeanInRadiusFilter plugin (plain mean) for step 4.

The RMSE is logged per step over the filtered region, for the noisy layer (outliers left out,
since they are infinite) and for the filtered one, so the plot shows the filter's gain.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from gridmap.demos._common import (
    SIM_TIMELINE,
    DemoResult,
    check_output,
    close_recording,
    load_config,
    main_for,
    open_recording,
    visualize_config,
)
from gridmap.demos.simple import VALUE_RANGE, elevation
from gridmap.geometry import bound_position_to_range
from gridmap.grid_map import GridMap

RADIUS = 0.1
NOISE = 0.015
N_OUTLIERS = 500
SUBMAP_CORNER = (1.0, 0.4)
SUBMAP_LENGTH = (1.2, 0.8)

#: the layers a step leaves in the map
LAYERS = (
    "elevation",
    "normal_x",
    "normal_y",
    "normal_z",
    "noise",
    "elevation_noisy",
    "elevation_filtered",
    "error",
)
#: grid_map's tutorial_demo.yaml ``surface_normals`` (vectors) parameters
SURFACE_NORMALS = {
    "layer_prefix": "normal_",
    "position_layer": "elevation",
    "scale": 0.06,
    "line_width": 0.005,
    "color": 15600153,
}

DESCRIPTION = """\
### grid_map tutorial_demo

Noise (±0.015 m) and 500 infinite outliers are added to the wavy surface; a mean filter
(radius 0.1 m, weights (0.1 − d)²) over the submap at (1.0, 0.4) of 1.2 × 0.8 m reconstructs it.

3-D: the filtered elevation (mesh). Right: the noisy, filtered and error layers, and the RMSE of
the noisy and the filtered layer per step.
"""


def make_map() -> GridMap:
    """The tutorial's map: 1.2 × 2.0 m at 0.03 m, centred at (0, −0.1)."""
    grid_map = GridMap(["elevation", "normal_x", "normal_y", "normal_z"])
    grid_map.frame_id = "map"
    grid_map.set_geometry((1.2, 2.0), 0.03, (0.0, -0.1))
    return grid_map


def circle_kernel(radius: float, resolution: float) -> np.ndarray:
    """Weights (radius − d)² of the cells whose centre lies within ``radius`` of the centre."""
    n = int(np.floor(radius / resolution))
    offsets = np.arange(-n, n + 1) * resolution
    distance = np.hypot(offsets[:, None], offsets[None, :])
    return np.where(distance <= radius, (radius - distance) ** 2, 0.0)


def weighted_mean_in_radius(values: np.ndarray, radius: float, resolution: float) -> np.ndarray:
    """For every cell, the (radius − d)²-weighted mean of the finite cells within ``radius``.

    Cells outside the map do not count (zero padding), so edges average what the map holds;
    a cell with no finite neighbour (or only zero weights) is NaN. Works in unwrapped order.
    """
    kernel = circle_kernel(radius, resolution)
    valid = np.isfinite(values)
    weighted = ndimage.correlate(np.where(valid, values, 0.0), kernel, mode="constant")
    weights = ndimage.correlate(valid.astype(np.float64), kernel, mode="constant")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(weights > 0, weighted / weights, np.nan)


def submap_mask(grid_map: GridMap) -> np.ndarray:
    """Unwrapped mask of the tutorial's submap (corner (1.0, 0.4) bounded into the map)."""
    corner = bound_position_to_range(SUBMAP_CORNER, grid_map.length, grid_map.position)
    start = np.asarray(grid_map.get_index(corner))
    size = (np.asarray(SUBMAP_LENGTH) / grid_map.resolution).astype(int)
    mask = np.zeros(tuple(int(v) for v in grid_map.size), dtype=bool)
    mask[start[0] : start[0] + size[0], start[1] : start[1] + size[1]] = True
    return mask


FILTERS = ("tutorial", "mean_in_radius")


def mean_in_radius_plugin(grid_map: GridMap, layer: str, radius: float) -> np.ndarray:
    """The unweighted mean of the finite cells within ``radius``, by the filter plugin
    ``gridMapFilters/MeanInRadiusFilter`` run as a one-filter chain."""
    from gridmap.filters import FilterChain

    chain = FilterChain.from_config(
        [
            {
                "name": "mean_in_radius",
                "type": "gridMapFilters/MeanInRadiusFilter",
                "params": {"input_layer": layer, "output_layer": "smoothed", "radius": radius},
            }
        ],
        source="tutorial demo",
    )
    return np.asarray(chain.update(grid_map)["smoothed"], dtype=np.float64)


def step(
    grid_map: GridMap, t: float, rng: np.random.Generator, smoother: str = "tutorial"
) -> dict[str, float]:
    """One tutorial step at time ``t`` on ``grid_map`` (unwrapped start); returns the RMSEs.

    ``smoother``: ``tutorial`` (the demo's (r − d)²-weighted mean) or ``mean_in_radius`` (the
    MeanInRadiusFilter plugin's plain mean).
    """
    x, y = grid_map.cell_positions()
    phase = 3.0 * t + 5.0 * y
    grid_map["elevation"][...] = elevation(x, y, t)
    normal = np.stack([-0.2 * np.sin(phase), -x * np.cos(phase), np.ones_like(x)])
    normal /= np.linalg.norm(normal, axis=0)
    for axis, name in enumerate(("normal_x", "normal_y", "normal_z")):
        grid_map[name][...] = normal[axis]

    grid_map.add("noise", rng.uniform(-NOISE, NOISE, size=tuple(grid_map.size)))
    grid_map.add("elevation_noisy", grid_map["elevation"] + grid_map["noise"])
    outliers = rng.uniform(-1.0, 1.0, size=(N_OUTLIERS, 2))
    indices, inside = grid_map.get_indices(outliers)
    noisy = grid_map["elevation_noisy"]
    noisy[indices[inside, 0], indices[inside, 1]] = np.inf

    region = submap_mask(grid_map)
    filtered = np.array(noisy, dtype=np.float64)
    if smoother == "mean_in_radius":
        smoothed = mean_in_radius_plugin(grid_map, "elevation_noisy", RADIUS)
    else:
        smoothed = weighted_mean_in_radius(noisy, RADIUS, grid_map.resolution)
    filtered[region] = smoothed[region]
    grid_map.add("elevation_filtered", filtered)
    truth = grid_map["elevation"].astype(np.float64)
    grid_map.add("error", np.abs(filtered - truth))

    finite_noisy = region & np.isfinite(noisy)
    return {
        "rmse_noisy": float(np.sqrt(np.mean((noisy[finite_noisy] - truth[finite_noisy]) ** 2))),
        "rmse_filtered": float(np.sqrt(np.mean((filtered[region] - truth[region]) ** 2))),
        "outliers": float(np.count_nonzero(np.isinf(noisy))),
    }


def run(
    rrd: str | Path | None = None,
    steps: int = 30,
    *,
    rate: float = 10.0,
    seed: int = 0,
    smoother: str = "tutorial",
    overwrite: bool = False,
    config: str | Path | None = None,
) -> DemoResult:
    """Run ``steps`` tutorial steps at ``rate`` Hz simulated time; record to ``rrd``.

    ``smoother`` picks the filter: ``tutorial`` or ``mean_in_radius`` (see :func:`step`).
    The surface normals are logged as arrows with grid_map's tutorial_demo.yaml parameters;
    ``config`` (e.g. that file) adds its visualizations at ``world/map/<name>``.
    """
    if smoother not in FILTERS:
        from gridmap.errors import ConfigError

        raise ConfigError(f"unknown smoother {smoother!r}; choose {' or '.join(FILTERS)}")
    visualizations = load_config(config, LAYERS)
    rrd = check_output(rrd, overwrite)
    result = DemoResult("tutorial", rrd=rrd)
    grid_map = make_map()
    rng = np.random.default_rng(seed)
    layers = ["elevation_noisy", "elevation_filtered", "error"]
    rec = open_recording(
        "tutorial",
        rrd,
        DESCRIPTION,
        layers=layers,
        stats_path="stats",
        eye=((1.6, 1.3, 0.9), (0.0, -0.1, -0.1)),
    )
    if rec is not None:
        from gridmap.viz import log_series_style

        log_series_style(rec, "stats/rmse_noisy", (230, 80, 60), "RMSE noisy (m)")
        log_series_style(rec, "stats/rmse_filtered", (80, 200, 120), "RMSE filtered (m)")
    from gridmap.viz.visualizations import make_visualization

    normals = make_visualization("surface_normals", "vectors", SURFACE_NORMALS)
    rmse_names = ("rmse_noisy", "rmse_filtered")
    for name in rmse_names:
        result.figures[name] = []
    for k in range(max(1, steps)):
        t = k / rate
        grid_map.timestamp = round(t * 1e9)
        figures = step(grid_map, t, rng, smoother)
        for name in rmse_names:
            result.figures[name].append(figures[name])
        if rec is not None:
            from gridmap.viz import log_scalars

            _log_map(rec, grid_map, layers)
            normals.visualize(rec, "world/map/surface_normals", grid_map)
            visualize_config(rec, visualizations, "world/map", grid_map)
            log_scalars(rec, {name: figures[name] for name in rmse_names})
    close_recording(rec)
    noisy, filtered = result.figures["rmse_noisy"][-1], result.figures["rmse_filtered"][-1]
    result.report(
        f"RMSE over the filtered region: noisy {noisy:.4f} m (outliers left out), "
        f"filtered {filtered:.4f} m"
    )
    result.grid_map = grid_map
    return result


def _log_map(rec: Any, grid_map: GridMap, layers: list[str]) -> None:
    """Log the map at its time: a mesh of the filtered elevation and ``layers`` as images."""
    from gridmap.viz import log_grid_map, set_time

    set_time(rec, grid_map.timestamp, SIM_TIMELINE, kind="duration")
    log_grid_map(
        rec,
        "world/map",
        grid_map,
        height_layer="elevation_filtered",
        value_range=VALUE_RANGE,
        layers=layers,
        layer_ranges={
            "elevation_noisy": VALUE_RANGE,
            "elevation_filtered": VALUE_RANGE,
            "error": (0.0, 0.02),
        },
    )


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=30, help="number of steps")
    parser.add_argument("--rate", type=float, default=10.0, help="steps per simulated second")
    parser.add_argument("--seed", type=int, default=0, help="random seed of noise and outliers")
    parser.add_argument(
        "--smoother",
        choices=FILTERS,
        default="tutorial",
        help="tutorial: (r − d)²-weighted mean as grid_map's demo; mean_in_radius: the filter",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point."""
    return main_for(run, "grid_map's tutorial_demo in Rerun", _arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
