"""grid_map's iterators_demo: each of the eight iterators stepping over a map, in Rerun.

Run it::

    python -m gridmap.demos.iterators --rrd iterators.rrd   # or: gridmap demo iterators ...

The map is 1.0 × 1.0 m at 0.05 m (20 × 20 cells) and the regions are those of grid_map's
IteratorsDemo.cpp: the whole map, the submap at index (3, 5) of 12 × 7 cells, a circle and a
spiral of radius 0.4 m at (0, −0.15), an ellipse of 0.45 × 0.9 m turned by 45°, the line from
index (18, 2) to (2, 13), a star-shaped polygon, and a 3 × 3 sliding window that blurs the
polygon. Each step colours the visited cells by visiting order (the current cell white) on the
``step`` timeline; the sliding window shows the blurred values instead.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gridmap import iterators as it
from gridmap.demos._common import (
    DemoResult,
    check_output,
    close_recording,
    main_for,
    open_recording,
)
from gridmap.grid_map import GridMap
from gridmap.polygon import Polygon

TIMELINE = "step"
CENTER = (0.0, -0.15)
RADIUS = 0.4
ELLIPSE_LENGTH = (0.45, 0.9)
SUBMAP_START, SUBMAP_SIZE = (3, 5), (12, 7)
LINE_START, LINE_END = (18, 2), (2, 13)
POLYGON = [
    (0.480, 0.000),
    (0.164, 0.155),
    (0.116, 0.500),
    (-0.133, 0.250),
    (-0.480, 0.399),
    (-0.316, 0.000),
    (-0.480, -0.399),
    (-0.133, -0.250),
    (0.116, -0.500),
    (0.164, -0.155),
    (0.480, 0.000),
]
WINDOW_SIZE = 3

DESCRIPTION = """\
### grid_map iterators_demo

Each iterator of grid_map steps over a 20 × 20 map (0.05 m): grid map, submap, circle,
ellipse, spiral, line, polygon, sliding window — with the regions of grid_map's demo.
Visited cells are coloured by visiting order (dark → bright), the current cell is white; the
region's outline is drawn on top. The sliding window blurs the polygon (mean of finite values).
"""


def make_map() -> GridMap:
    """The demo's map: layer ``type``, 1.0 × 1.0 m at 0.05 m."""
    grid_map = GridMap(["type"])
    grid_map.frame_id = "map"
    grid_map.set_geometry((1.0, 1.0), 0.05)
    return grid_map


def _circle(center: Sequence[float], radius: float, n: int = 64) -> np.ndarray:
    angles = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return np.stack([center[0] + radius * np.cos(angles), center[1] + radius * np.sin(angles)], 1)


def _ellipse(center: Sequence[float], length: Sequence[float], angle: float) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * np.pi, 65)
    local = np.stack([0.5 * length[0] * np.cos(t), 0.5 * length[1] * np.sin(t)], 1)
    c, s = np.cos(angle), np.sin(angle)
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(center)


def _cell_box(grid_map: GridMap, start: Sequence[int], size: Sequence[int]) -> np.ndarray:
    """Outline of the cells from unwrapped ``start`` spanning ``size`` cells."""
    r = grid_map.resolution
    top_left = grid_map.get_position(start) + 0.5 * r
    x0, y0 = top_left
    x1, y1 = x0 - r * size[0], y0 - r * size[1]
    return np.array([[x0, y0], [x0, y1], [x1, y1], [x1, y0], [x0, y0]])


def iterator_cases(grid_map: GridMap) -> list[tuple[str, Any, np.ndarray | None]]:
    """(name, iterator, outline in map coordinates or None) for the eight iterators."""
    polygon = Polygon(POLYGON)
    line = it.LineIterator.from_indices(grid_map, LINE_START, LINE_END)
    line_outline = np.array([grid_map.get_position(LINE_START), grid_map.get_position(LINE_END)])
    return [
        ("grid_map", it.GridMapIterator(grid_map), None),
        (
            "submap",
            it.SubmapIterator(grid_map, SUBMAP_START, SUBMAP_SIZE),
            _cell_box(grid_map, SUBMAP_START, SUBMAP_SIZE),
        ),
        ("circle", it.CircleIterator(grid_map, CENTER, RADIUS), _circle(CENTER, RADIUS)),
        (
            "ellipse",
            it.EllipseIterator(grid_map, CENTER, ELLIPSE_LENGTH, np.pi / 4),
            _ellipse(CENTER, ELLIPSE_LENGTH, np.pi / 4),
        ),
        ("spiral", it.SpiralIterator(grid_map, CENTER, RADIUS), _circle(CENTER, RADIUS)),
        ("line", line, line_outline),
        ("polygon", it.PolygonIterator(grid_map, polygon), np.asarray(POLYGON)),
    ]


class _Recorder:
    """Logs the demo's frames; a no-op without a recording."""

    def __init__(self, rec: Any, grid_map: GridMap) -> None:
        self.rec = rec
        self.grid_map = grid_map
        self.step = 0

    def _pixels(self, xy: np.ndarray) -> np.ndarray:
        """Map positions → image pixel coordinates (u = column along −y, v = row along −x)."""
        m = self.grid_map
        top = np.asarray(m.position) + 0.5 * np.asarray(m.length)
        return np.stack([(top[1] - xy[:, 1]) / m.resolution, (top[0] - xy[:, 0]) / m.resolution], 1)

    def frame(
        self, values: np.ndarray, value_range: tuple[float, float], current: Sequence[int] | None
    ) -> None:
        """Log one step: ``values`` as the layer image and 3-D cells, a marker on ``current``."""
        if self.rec is None:
            return
        import rerun as rr

        from gridmap.viz import log_layer_image, set_time

        m = self.grid_map
        set_time(self.rec, self.step, TIMELINE, kind="sequence")
        self.step += 1
        m["type"][...] = values
        log_layer_image(
            self.rec, "world/map/layers/type", m, "type", "viridis", value_range=value_range
        )
        if current is None:
            self.rec.log("world/map/layers/type/current", rr.Clear(recursive=False))
            self.rec.log("world/map/current", rr.Clear(recursive=False))
        else:
            # White marker on the current cell, in the image and in 3-D.
            x, y = m.get_position(current)
            self.rec.log(
                "world/map/layers/type/current",
                rr.Boxes2D(
                    centers=self._pixels(np.array([[x, y]])),
                    sizes=[(1.0, 1.0)],
                    colors=[(255, 255, 255, 255)],
                ),
            )
            self.rec.log(
                "world/map/current",
                rr.Boxes3D(
                    centers=[(x, y, 0.025)],
                    half_sizes=[(0.025, 0.025, 0.025)],
                    colors=[(255, 255, 255, 255)],
                    fill_mode="solid",
                ),
            )
        self._cells_3d(values, value_range)

    def _cells_3d(self, values: np.ndarray, value_range: tuple[float, float]) -> None:
        import rerun as rr

        from gridmap.viz.colormaps import apply_colormap

        m = self.grid_map
        x, y = m.cell_positions()
        finite = np.isfinite(values)
        colors = apply_colormap(values[finite], "viridis", value_range)
        half = 0.45 * m.resolution
        self.rec.log(
            "world/map/cells",
            rr.Boxes3D(
                centers=np.stack([x[finite], y[finite], np.zeros(finite.sum())], 1),
                half_sizes=[(half, half, 0.002)],
                colors=colors,
                fill_mode="solid",
            ),
        )

    def region(self, name: str, outline: np.ndarray | None) -> None:
        """Log the start of an iterator: its name and the outline of its region (if any)."""
        if self.rec is None:
            return
        import rerun as rr

        from gridmap.viz import set_time

        # Logged at the step it starts on: a row logged with no time would be static and hide
        # every later outline.
        set_time(self.rec, self.step, TIMELINE, kind="sequence")
        strips = [] if outline is None else [outline]
        self.rec.log("iterator", rr.TextLog(f"{name} iterator"))
        self.rec.log(
            "world/map/layers/type/outline",
            rr.LineStrips2D(
                [self._pixels(s) for s in strips], colors=[(255, 120, 60, 255)], radii=0.08
            ),
        )
        self.rec.log(
            "world/map/outline",
            rr.LineStrips3D(
                [np.column_stack([s, np.full(len(s), 0.01)]) for s in strips],
                colors=[(255, 120, 60, 255)],
                radii=0.004,
            ),
        )


def run(
    rrd: str | Path | None = None,
    iterators: Sequence[str] | None = None,
    cells_per_frame: int = 1,
    overwrite: bool = False,
) -> DemoResult:
    """Run the iterators (default all eight; names as in :data:`ITERATOR_NAMES`)."""
    rrd = check_output(rrd, overwrite)
    unknown = sorted(set(iterators or ()) - set(ITERATOR_NAMES))
    if unknown:
        from gridmap.errors import ConfigError

        raise ConfigError(
            f"unknown iterator(s) {', '.join(unknown)}; choose from {', '.join(ITERATOR_NAMES)}"
        )
    selected = list(iterators if iterators else ITERATOR_NAMES)
    result = DemoResult("iterators", rrd=rrd)
    grid_map = make_map()
    rec = open_recording(
        "iterators",
        rrd,
        DESCRIPTION,
        layers=["type"],
        timeline=TIMELINE,
        eye=((1.0, 0.8, 1.3), (0, 0, 0)),
    )
    if rec is not None:
        from gridmap.viz import log_grid_map

        log_grid_map(rec, "world/map", grid_map, "type", mesh=False, images=False)
    recorder = _Recorder(rec, grid_map)
    stride = max(1, int(cells_per_frame))
    cases = {name: (iterator, outline) for name, iterator, outline in iterator_cases(grid_map)}
    for name in selected:
        if name == "sliding_window":
            _sliding_window(grid_map, recorder, stride, result)
            continue
        iterator, outline = cases[name]
        indices = iterator.indices()
        recorder.region(name, outline)
        order = np.full(tuple(grid_map.size), np.nan)
        value_range = (0.0, float(max(len(indices) - 1, 1)))
        for k, index in enumerate(indices):
            order[index[0], index[1]] = k
            if k % stride == stride - 1 or k == len(indices) - 1:
                recorder.frame(order, value_range, index)
        result.figures[name] = [float(len(indices))]
        result.report(f"{name} iterator: {len(indices)} cells")
    close_recording(rec)
    result.grid_map = grid_map
    return result


def _sliding_window(
    grid_map: GridMap, recorder: _Recorder, stride: int, result: DemoResult
) -> None:
    """The polygon as 1 inside / 0 outside, blurred cell by cell with the 3 × 3 window mean."""
    polygon_mask = it.PolygonIterator(grid_map, Polygon(POLYGON)).mask()
    grid_map.add("copy", np.where(polygon_mask, 1.0, 0.0))
    values = np.array(grid_map["copy"], dtype=np.float64)
    recorder.region("sliding_window", np.asarray(POLYGON))
    window_iterator = it.SlidingWindowIterator(grid_map, "copy", "crop", WINDOW_SIZE)
    for k, (index, window) in enumerate(window_iterator):
        finite = window[np.isfinite(window)]
        values[index[0], index[1]] = finite.mean() if finite.size else np.nan
        if k % stride == stride - 1:
            recorder.frame(values, (0.0, 1.0), index)
    recorder.frame(values, (0.0, 1.0), None)
    grid_map.add("type", values)
    count = len(window_iterator)
    result.figures["sliding_window"] = [float(count)]
    result.report(f"sliding_window iterator: {count} cells (3 × 3 mean of finites)")


ITERATOR_NAMES: tuple[str, ...] = (
    "grid_map",
    "submap",
    "circle",
    "ellipse",
    "spiral",
    "line",
    "polygon",
    "sliding_window",
)


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--iterator",
        dest="iterators",
        action="append",
        choices=ITERATOR_NAMES,
        help="run only this iterator (repeatable; default: all eight)",
    )
    parser.add_argument("--cells-per-frame", type=int, default=1, help="cells per logged frame")


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point."""
    return main_for(run, "grid_map's iterators_demo in Rerun", _arguments, argv)


if __name__ == "__main__":
    raise SystemExit(main())
