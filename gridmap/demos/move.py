"""grid_map's move_demo: the circular buffer following a moving point (paper, Fig. 5).

Run it::

    python -m gridmap.demos.move --rrd move.rrd        # or: gridmap demo move --rrd move.rrd

A 0.7 × 0.7 m map at 0.01 m (70 × 70 cells) follows the point 0.03·t·(cos t, sin t) at 10 Hz,
as grid_map's move_demo. The layer holds a pattern fixed in the world (grid_map fills it with
random numbers; a pattern shows better that the data stays put): with ``move``, the data in the
overlap keeps its place in the world and the cells that enter the map are empty (NaN) — no data
is copied, only the buffer's start index changes, which the raw-buffer view shows. With
``set_position`` (the demo's second phase) the data travels with the map instead.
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
from gridmap.errors import ConfigError
from gridmap.grid_map import GridMap

LENGTH = (0.7, 0.7)
RESOLUTION = 0.01
METHODS = ("move", "set_position")

DESCRIPTION = """\
### grid_map move_demo

The map (0.7 × 0.7 m, 0.01 m) follows the red point along 0.03·t·(cos t, sin t).
`move`: the pattern stays where it is in the world, cells entering the map are empty, and the
raw buffer (right, bottom) is never copied — only its start index (white) moves.
`set_position`: the data travels with the map.
"""


def pattern(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The world-fixed pattern written into the layer at start: rings around the origin."""
    return 0.5 + 0.5 * np.cos(2.0 * np.pi * np.hypot(x, y) / 0.15) * np.cos(2.0 * np.pi * x / 0.35)


def target(t: float) -> np.ndarray:
    """The point the map follows at time ``t`` (s), as in grid_map's move_demo."""
    return 0.03 * t * np.array([np.cos(t), np.sin(t)])


def make_map() -> GridMap:
    """The demo's map with the pattern in layer ``layer`` (and ``height`` for the 3-D view)."""
    grid_map = GridMap(["layer"])
    grid_map.frame_id = "map"
    grid_map.set_geometry(LENGTH, RESOLUTION)
    x, y = grid_map.cell_positions()
    grid_map["layer"][...] = pattern(x, y)
    return grid_map


def size_line(grid_map: GridMap) -> str:
    """grid_map's ``Created map with size … The center of the map is located at …``."""
    lx, ly = grid_map.length
    nx, ny = grid_map.size
    px, py = grid_map.position
    return (
        f"Created map with size {lx:f} x {ly:f} m ({nx} x {ny} cells). The center of the map "
        f"is located at ({px:f}, {py:f}) in the {grid_map.frame_id} frame."
    )


def run(
    rrd: str | Path | None = None,
    duration: float = 10.0,
    rate: float = 10.0,
    *,
    methods: Sequence[str] | None = None,
    overwrite: bool = False,
    config: str | Path | None = None,
) -> DemoResult:
    """Run each of ``methods`` (default: move, then set_position, as grid_map's demo) for
    ``duration`` s at ``rate`` Hz from the initial map.

    ``config``: a grid_map_visualization YAML (e.g. grid_map's move_demo.yaml) whose
    visualizations are logged too, at ``world/map/<name>``.
    """
    visualizations = load_config(config, ["layer"])
    methods = list(methods) if methods else list(METHODS)
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        raise ConfigError(f"unknown method(s) {', '.join(unknown)}; choose from move, set_position")
    rrd = check_output(rrd, overwrite)
    result = DemoResult("move", rrd=rrd)
    initial = make_map()
    result.report(size_line(initial))
    rec = open_recording(
        "move",
        rrd,
        DESCRIPTION,
        layers=["layer"],
        eye=((0.9, 0.7, 0.8), (0.0, 0.0, 0.0)),
        extra_2d=["buffer"],
    )
    n_frames = max(1, round(duration * rate))
    offset = 0.0
    for method in methods:
        result.report(f"Using the `{method}(...)` method.")
        grid_map = initial.copy()
        path: list[np.ndarray] = []
        for frame in range(n_frames + 1):
            t = frame / rate
            position = target(t)
            if method == "move":
                grid_map.move(position)
            else:
                grid_map.set_position(position)
            grid_map.timestamp = round((offset + t) * 1e9)
            path.append(position)
            if rec is not None:
                _log_frame(rec, grid_map, position, np.asarray(path))
                visualize_config(rec, visualizations, "world/map", grid_map)
        offset += n_frames / rate + 1.0 / rate
        result.figures[f"{method}_nan_cells"] = [float(np.isnan(grid_map["layer"]).sum())]
        result.report(
            f"  final position ({grid_map.position[0]:f}, {grid_map.position[1]:f}), start index "
            f"({grid_map.start_index[0]}, {grid_map.start_index[1]}), "
            f"{int(result.figures[f'{method}_nan_cells'][0])} empty cells"
        )
        result.grid_map = grid_map
    close_recording(rec)
    return result


def _log_frame(rec: object, grid_map: GridMap, position: np.ndarray, path: np.ndarray) -> None:
    import rerun as rr

    from gridmap.viz import log_grid_map, log_trajectory, set_time
    from gridmap.viz.colormaps import apply_colormap

    set_time(rec, grid_map.timestamp, SIM_TIMELINE, kind="duration")  # type: ignore[arg-type]
    grid_map.add("height", 0.02 * grid_map["layer"])
    log_grid_map(
        rec,  # type: ignore[arg-type]
        "world/map",
        grid_map,
        "height",
        "layer",
        "viridis",
        value_range=(0.0, 1.0),
        layers=["layer"],
    )
    grid_map.erase("height")
    rec.log(  # type: ignore[attr-defined]
        "world/target",
        rr.Points3D([(*position, 0.03)], radii=0.012, colors=[(230, 60, 50, 255)]),
    )
    points = np.column_stack([path, np.full(len(path), 0.03)])
    log_trajectory(rec, "world/target_path", points, color=(230, 60, 50, 255), radius=0.002)  # type: ignore[arg-type]
    # The raw buffer, storage order: it never shifts; the start index (white) walks around.
    rec.log(  # type: ignore[attr-defined]
        "buffer",
        rr.Image(apply_colormap(grid_map["layer"], "viridis", (0.0, 1.0))),
    )
    start = np.asarray(grid_map.start_index, dtype=float)
    rec.log(  # type: ignore[attr-defined]
        "buffer/start_index",
        rr.Boxes2D(
            centers=[(start[1] + 0.5, start[0] + 0.5)],
            sizes=[(3.0, 3.0)],
            colors=[(255, 255, 255, 255)],
            labels=["start index"],
        ),
    )


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per method")
    parser.add_argument("--rate", type=float, default=10.0, help="updates per second")
    parser.add_argument(
        "--method",
        dest="methods",
        action="append",
        choices=METHODS,
        help="move or set_position (repeatable; default: both, as grid_map's demo)",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point."""

    return main_for(run, "grid_map's move_demo in Rerun", _arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
