"""Benchmark of the region iterators' vectorized masks against simple references.

Run: ``python benchmarks/core_regions.py [--repeats N]``. On a 1000 × 1000 map at 0.01 m it
times ``mask()`` / ``indices()`` of the circle (r = 2 m), a 12-vertex polygon covering about
a quarter of the map, an ellipse, a line and a spiral, on a plain and on a moved map, and
compares with, measured in the same run:

* a plain per-cell Python loop over the bounding submap (what grid_map's iterators do per
  cell), timed on every k-th row and scaled up to the whole submap, and
* a naive numpy version that tests every cell centre of the map.

Targets (issue 2): circle mask ≤ 0.3 ms, polygon mask ≤ 2 ms.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from timing import median_time

from gridmap.grid_map import GridMap
from gridmap.iterators import (
    CircleIterator,
    EllipseIterator,
    LineIterator,
    PolygonIterator,
    SpiralIterator,
)
from gridmap.polygon import Polygon


def make_map(moved: bool) -> GridMap:
    m = GridMap(["elevation"])
    m.set_geometry((10.0, 10.0), 0.01, (0.0, 0.0))
    if moved:
        m.move((0.37, -0.52))  # start index away from (0, 0): regions cross the buffer seam
        m.move((0.0, 0.0))
    return m


def quarter_polygon() -> Polygon:
    """12 vertices, alternating radius (non-convex star-ish), area ≈ 25 m² of the 100 m² map."""
    theta = np.arange(12) * (2.0 * math.pi / 12)
    radius = np.where(np.arange(12) % 2 == 0, 3.3, 2.6)
    return Polygon(np.column_stack([2.2 + radius * np.cos(theta), 1.9 + radius * np.sin(theta)]))


def sampled_rows(start: np.ndarray, size: np.ndarray, row_step: int) -> range:
    """Every ``row_step``-th unwrapped row of a bounding submap (the loop's subsample)."""
    return range(int(start[0]), int(start[0] + size[0]), row_step)


def loop_rows(
    m: GridMap,
    rows: range,
    start: np.ndarray,
    size: np.ndarray,
    inside: Callable[[float, float], bool],
) -> np.ndarray:
    """Per-cell Python loop over the given unwrapped rows of a bounding submap (as grid_map's
    iterators test each cell), filling a buffer-order mask."""
    n0, n1 = (int(v) for v in m.size)
    s0, s1 = (int(v) for v in m.start_index)
    r = m.resolution
    fx = float(m.position[0]) + (0.5 * float(m.length[0]) - 0.5 * r)
    fy = float(m.position[1]) + (0.5 * float(m.length[1]) - 0.5 * r)
    mask = np.zeros((n0, n1), dtype=bool)
    for ui in rows:
        x = fx - r * ui
        bi = (ui + s0) % n0
        for uj in range(int(start[1]), int(start[1] + size[1])):
            if inside(x, fy - r * uj):
                mask[bi, (uj + s1) % n1] = True
    return mask


def loop_over_submap(
    m: GridMap,
    start: np.ndarray,
    size: np.ndarray,
    inside: Callable[[float, float], bool],
    row_step: int,
) -> float:
    """Seconds for the per-cell loop over the whole submap, scaled from every
    ``row_step``-th row."""
    rows = sampled_rows(start, size, row_step)
    t0 = time.perf_counter()
    loop_rows(m, rows, start, size, inside)
    return (time.perf_counter() - t0) * (size[0] / max(1, len(rows)))


def polygon_inside_scalar(vertices: np.ndarray) -> Callable[[float, float], bool]:
    vs = [tuple(map(float, v)) for v in vertices]

    def inside(px: float, py: float) -> bool:
        crossings = 0
        j = len(vs) - 1
        for i in range(len(vs)):
            xi, yi = vs[i]
            xj, yj = vs[j]
            if (yi > py) != (yj > py) and px < (xj - xi) * (py - yi) / (yj - yi) + xi:
                crossings += 1
            j = i
        return crossings % 2 == 1

    return inside


Row = tuple[str, str, float, float, "float | None", "float | None"]


def record(
    rows: list[Row],
    name: str,
    cells: int,
    t: float,
    *,
    loop_t: float | None = None,
    naive_t: float | None = None,
    extent: str = "",
) -> None:
    rows.append((name, extent, t, cells / t if t else float("inf"), loop_t, naive_t))


def bench_map(moved: bool, repeats: int, rows: list[Row]) -> None:
    """All measurements on one map (plain or moved)."""
    tag = " (moved)" if moved else ""
    m = make_map(moved)
    x, y = m.cell_positions()
    few = max(5, repeats // 3)

    # circle r = 2 m
    centre, radius = (0.3, 0.2), 2.0
    it = CircleIterator(m, centre, radius)
    naive = (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= radius * radius
    assert np.array_equal(it.mask(), naive), "circle mask differs from the naive reference"
    t = median_time(lambda: CircleIterator(m, centre, radius).mask(), repeats, warmup=1)
    t_naive = median_time(
        lambda: (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= radius * radius, few, warmup=1
    )
    t_loop = loop_over_submap(
        m,
        it._start,
        it._size,
        lambda px, py: (px - centre[0]) ** 2 + (py - centre[1]) ** 2 <= radius * radius,
        row_step=10,
    )
    extent = f"{it.submap_size[0]}x{it.submap_size[1]}"
    cells = int(np.prod(it.submap_size))
    record(rows, "circle r=2 m mask" + tag, cells, t, loop_t=t_loop, naive_t=t_naive,
           extent=extent)  # fmt: skip
    t = median_time(lambda: CircleIterator(m, centre, radius).indices(), few, warmup=1)
    record(rows, "circle r=2 m indices" + tag, cells, t, loop_t=t_loop, extent=extent)

    # polygon, 12 vertices, ≈ a quarter of the map
    poly = quarter_polygon()
    it = PolygonIterator(m, poly)
    pts = np.column_stack([x.ravel(), y.ravel()])
    naive = poly.is_inside(pts).reshape(x.shape)
    assert np.array_equal(it.mask(), naive), "polygon mask differs from the naive reference"
    t = median_time(lambda: PolygonIterator(m, poly).mask(), repeats, warmup=1)
    t_naive = median_time(lambda: poly.is_inside(pts), 3, warmup=1)
    t_loop = loop_over_submap(
        m, it._start, it._size, polygon_inside_scalar(poly.vertices), row_step=25
    )
    extent = f"{it.submap_size[0]}x{it.submap_size[1]}"
    cells = int(np.prod(it.submap_size))
    name = f"polygon 12 v. ({poly.area():.0f} m2) mask" + tag
    record(rows, name, cells, t, loop_t=t_loop, naive_t=t_naive, extent=extent)
    t = median_time(lambda: PolygonIterator(m, poly).indices(), few, warmup=1)
    record(rows, "polygon 12 v. indices" + tag, cells, t, loop_t=t_loop, extent=extent)

    # ellipse 4 × 2 m rotated 0.5 rad
    it = EllipseIterator(m, (-1.0, 0.5), (4.0, 2.0), 0.5)
    t = median_time(
        lambda: EllipseIterator(m, (-1.0, 0.5), (4.0, 2.0), 0.5).mask(), repeats, warmup=1
    )
    c, s = math.cos(0.5), math.sin(0.5)
    dx, dy = x + 1.0, y - 0.5

    def ellipse_naive() -> np.ndarray:
        return (c * dx + s * dy) ** 2 / 4.0 + (s * dx - c * dy) ** 2 / 1.0 <= 1.0

    assert np.array_equal(it.mask(), ellipse_naive())
    t_naive = median_time(ellipse_naive, 3, warmup=1)
    extent = f"{it.submap_size[0]}x{it.submap_size[1]}"
    record(rows, "ellipse 4x2 m mask" + tag, int(np.prod(it.submap_size)), t, naive_t=t_naive,
           extent=extent)  # fmt: skip

    # line across the map, from outside to outside
    t = median_time(lambda: LineIterator(m, (-6.0, -4.0), (6.0, 3.5)).indices(), repeats, warmup=1)
    record(rows, "line 12 m indices" + tag, len(LineIterator(m, (-6.0, -4.0), (6.0, 3.5))), t)

    # spiral r = 1 m (ring shapes cached after the first call)
    it = SpiralIterator(m, (0.1, 0.2), 1.0)
    t = median_time(lambda: SpiralIterator(m, (0.1, 0.2), 1.0).indices(), few, warmup=1)
    record(rows, "spiral r=1 m indices" + tag, len(it), t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=60)
    args = parser.parse_args()
    rows: list[Row] = []
    for moved in (False, True):
        bench_map(moved, args.repeats, rows)

    print(f"{'operation':38s} {'submap':>9s} {'median':>10s} {'cells/s':>10s} "
          f"{'loop':>10s} {'xloop':>8s} {'naive np':>10s} {'xnaive':>7s}")  # fmt: skip
    for name, extent, t, throughput, t_loop, t_naive in rows:
        loop_s = f"{t_loop * 1e3:8.1f}ms" if t_loop else f"{'-':>10s}"
        loop_r = f"{t_loop / t:7.0f}x" if t_loop else f"{'-':>8s}"
        naive_s = f"{t_naive * 1e3:8.2f}ms" if t_naive else f"{'-':>10s}"
        naive_r = f"{t_naive / t:6.1f}x" if t_naive else f"{'-':>7s}"
        print(
            f"{name:38s} {extent:>9s} {t * 1e3:8.3f}ms {throughput:10.3g} "
            f"{loop_s} {loop_r} {naive_s} {naive_r}"
        )
    print("targets: circle mask <= 0.3 ms, polygon mask <= 2 ms (1000x1000 map at 0.01 m)")
    print("cells/s = bounding-submap cells (or yielded cells) per second")
    print("loop = per-cell Python loop over the bounding submap (sampled rows, scaled);")
    print("naive np = numpy test of every cell centre of the map; x = reference / ours")


if __name__ == "__main__":
    main()
