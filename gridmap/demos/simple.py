"""grid_map's simple_demo: a wavy elevation layer, recomputed at 30 Hz, shown in Rerun.

Run it::

    python -m gridmap.demos.simple --rrd simple.rrd      # or: gridmap demo simple --rrd simple.rrd
    rerun simple.rrd

A 1.2 × 2.0 m map at 0.03 m resolution has 40 × 67 cells (the 2.0 m side rounds to 67 cells, so
the map is 1.2 × 2.01 m, which the demo prints as the paper does). Every frame sets
``elevation = −0.04 + 0.2·sin(3t + 5y)·x`` at each cell centre (x, y) — one numpy expression
over :meth:`GridMap.cell_positions` instead of grid_map's per-cell iterator loop.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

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
from gridmap.grid_map import GridMap

LENGTH = (1.2, 2.0)
RESOLUTION = 0.03
#: The demo's colour range: the formula's extremes on this map, −0.04 ± 0.2·0.6.
VALUE_RANGE = (-0.16, 0.08)

DESCRIPTION = """\
### grid_map simple_demo

A 1.2 × 2.0 m map at 0.03 m (40 × 67 cells, 1.2 × 2.01 m). At 30 Hz every cell gets

`elevation = −0.04 + 0.2 · sin(3t + 5y) · x`

3-D: the elevation as a height-field mesh (turbo colours, −0.16…0.08 m) and the map border.
Right: the elevation layer top-down (+x up, +y left).
"""


def elevation(x: np.ndarray, y: np.ndarray, t: float) -> np.ndarray:
    """The simple demo's surface at time ``t`` (s)."""
    return -0.04 + 0.2 * np.sin(3.0 * t + 5.0 * y) * x


def make_map() -> GridMap:
    """The demo's map: layer ``elevation``, frame ``map``, 1.2 × 2.0 m at 0.03 m."""
    grid_map = GridMap(["elevation"])
    grid_map.frame_id = "map"
    grid_map.set_geometry(LENGTH, RESOLUTION)
    return grid_map


def size_line(grid_map: GridMap) -> str:
    """grid_map's ``Created map with size %f x %f m (%i x %i cells).``"""
    lx, ly = grid_map.length
    nx, ny = grid_map.size
    return f"Created map with size {lx:f} x {ly:f} m ({nx} x {ny} cells)."


def run(
    rrd: str | Path | None = None,
    duration: float = 3.0,
    rate: float = 30.0,
    overwrite: bool = False,
    config: str | Path | None = None,
) -> DemoResult:
    """Update the map at ``rate`` Hz for ``duration`` s of simulated time; record to ``rrd``.

    ``config``: a grid_map_visualization YAML (e.g. grid_map's simple_demo.yaml) whose
    visualizations are logged too, at ``world/map/<name>``.
    """
    visualizations = load_config(config, ["elevation"])
    rrd = check_output(rrd, overwrite)
    result = DemoResult("simple", rrd=rrd)
    grid_map = make_map()
    result.report(size_line(grid_map))
    x, y = grid_map.cell_positions()
    rec = open_recording(
        "simple", rrd, DESCRIPTION, layers=["elevation"], eye=((1.6, 1.2, 0.9), (0.0, 0.0, -0.1))
    )
    n_frames = max(1, round(duration * rate))
    for frame in range(n_frames):
        t = frame / rate
        grid_map.timestamp = round(t * 1e9)
        grid_map["elevation"][...] = elevation(x, y, t)
        if rec is not None:
            from gridmap.viz import log_grid_map, set_time

            set_time(rec, grid_map.timestamp, SIM_TIMELINE, kind="duration")
            log_grid_map(rec, "world/map", grid_map, value_range=VALUE_RANGE)
            visualize_config(rec, visualizations, "world/map", grid_map)
    close_recording(rec)
    result.report(f"{n_frames} updates at {rate:g} Hz over {n_frames / rate:g} s simulated time")
    result.grid_map = grid_map
    return result


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds")
    parser.add_argument("--rate", type=float, default=30.0, help="updates per second")


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point."""
    return main_for(run, "grid_map's simple_demo in Rerun", _arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
