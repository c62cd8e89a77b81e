"""Rerun logging speed: height-field mesh, colour mapping and a whole log_grid_map call.

Run: ``python benchmarks/viz.py``. Prints median times of repeats and ratios against references
measured in the same run: a per-cell Python loop for the mesh, float interpolation of the
colour map for the table lookup.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from timing import median_time

from gridmap.grid_map import GridMap
from gridmap.viz import close_recording, log_grid_map, new_recording, set_time
from gridmap.viz.colormaps import apply_colormap, get_colormap, normalize
from gridmap.viz.geometry import height_field_mesh


def loop_mesh(heights: np.ndarray) -> list[tuple[int, int, int]]:
    """The reference: the same triangles by a per-quad Python loop."""
    nx, ny = heights.shape
    index = {}
    for i in range(nx):
        for j in range(ny):
            if np.isfinite(heights[i, j]):
                index[i, j] = len(index)
    triangles = []
    for i in range(nx - 1):
        for j in range(ny - 1):
            quads = (((i, j), (i + 1, j), (i, j + 1)), ((i + 1, j), (i + 1, j + 1), (i, j + 1)))
            triangles.extend(
                tuple(index[c] for c in tri) for tri in quads if all(c in index for c in tri)
            )
    return triangles


def heights_of(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    heights = rng.normal(size=(n, n)).astype(np.float32)
    heights[rng.random((n, n)) < 0.1] = np.nan
    x, y = np.meshgrid(-0.05 * np.arange(n), -0.05 * np.arange(n), indexing="ij")
    return heights, x, y


def wavy_map(n: int) -> GridMap:
    m = GridMap(["elevation", "variance", "upper_bound", "lower_bound"])
    m.set_geometry((0.05 * n, 0.05 * n), 0.05)
    x, y = m.cell_positions()
    for k, layer in enumerate(m.layers):
        m[layer][...] = np.sin(x + k) * np.cos(y)
    m["elevation"][::7, ::5] = np.nan
    return m


def main() -> None:
    rows = []
    for n in (100, 200):
        heights, x, y = heights_of(n)
        fast = median_time(
            lambda h=heights, x=x, y=y: height_field_mesh(h, x, y, 0.05), 7, warmup=1
        )
        reference = median_time(lambda h=heights: loop_mesh(h), 3, warmup=1)
        rows.append((f"height_field_mesh {n}x{n}", fast, n * n / fast, reference / fast, "loop"))
    for n in (200, 500):
        values = np.random.default_rng(1).normal(size=(n, n))
        fast = median_time(lambda v=values: apply_colormap(v, "turbo", (-2.0, 2.0)), 7, warmup=1)
        reference = median_time(
            lambda v=values: get_colormap("turbo")(np.nan_to_num(normalize(v, (-2.0, 2.0)))),
            7,
            warmup=1,
        )
        rows.append((f"apply_colormap {n}x{n}", fast, n * n / fast, reference / fast, "interp"))
    with tempfile.TemporaryDirectory() as folder:
        rec = new_recording("bench", Path(folder) / "bench.rrd")
        for n in (100, 200, 400):
            m = wavy_map(n)
            stamp = [0]

            def log(m: GridMap = m, stamp: list[int] = stamp) -> None:
                stamp[0] += 1
                set_time(rec, stamp[0])
                log_grid_map(rec, "world/map", m)

            full = median_time(log, 7, warmup=1)
            rows.append((f"log_grid_map {n}x{n}, 4 layers", full, n * n / full, None, ""))
        close_recording(rec)
    print(f"{'operation':<34} {'median':>10} {'cells/s':>12} {'speed-up':>9}  reference")
    for name, seconds, rate, ratio, reference in rows:
        ratio_text = f"{ratio:8.1f}x" if ratio is not None else f"{'':>9}"
        print(f"{name:<34} {seconds * 1e3:8.2f}ms {rate:12.3g} {ratio_text}  {reference}")


if __name__ == "__main__":
    main()
