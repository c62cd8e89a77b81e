"""Benchmark of the io-write conversions against plain per-cell loops and raw rosbags/OpenCV.

Run: ``python benchmarks/io_write.py [--size N] [--repeats R]``. Prints, per operation, the
median time, throughput in cells/s, the reference time measured in the same run, and the ratio
reference / ours (> 1: ours is faster).
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Rosbag2Writer
from timing import median_time

from gridmap.grid_map import GridMap
from gridmap.io.conversions import to_occupancy_grid, to_point_cloud
from gridmap.io.grid_map_msg import GRID_MAP_MSGTYPE, grid_map_to_message, message_to_grid_map
from gridmap.io.images import save_layer_png
from gridmap.io.typestore import get_typestore
from gridmap.io.writer import BagWriter


def make_map(n: int) -> GridMap:
    m = GridMap(["elevation", "variance", "upper_bound", "lower_bound", "color"])
    m.set_geometry((n * 0.05, n * 0.05), 0.05)
    rng = np.random.default_rng(0)
    for layer in m.layers:
        m[layer][:] = rng.random(m.size, dtype=np.float32)
    m["elevation"][rng.random(m.size) < 0.2] = np.nan
    m.set_basic_layers(["elevation"])
    m.move((1.23, -0.71))
    return m


# -- references: straightforward per-cell loops, as a C++-style port would do it --------------


def loop_to_columns(m: GridMap) -> list[list[float]]:
    n0, n1 = (int(v) for v in m.size)
    out = []
    for layer in m.layers:
        values = m[layer]
        out.append([float(values[k % n0, k // n0]) for k in range(n0 * n1)])
    return out


def loop_from_columns(m: GridMap, columns: list[list[float]]) -> None:
    n0, n1 = (int(v) for v in m.size)
    for layer, data in zip(m.layers, columns, strict=True):
        target = m[layer]
        for k in range(n0 * n1):
            target[k % n0, k // n0] = data[k]


def loop_occupancy(m: GridMap, layer: str) -> list[int]:
    values = m.get_unwrapped(layer)
    low, high = float(np.nanmin(values)), float(np.nanmax(values))
    n0, n1 = values.shape
    data = [0] * (n0 * n1)
    for j in range(n1):
        for i in range(n0):
            t = (values[i, j] - low) / (high - low)
            cell = -1 if np.isnan(t) else round(min(max(t, 0.0), 1.0) * 100)
            data[n0 * n1 - (i + j * n0) - 1] = cell
    return data


def loop_point_cloud(m: GridMap, layer: str) -> list[tuple[float, ...]]:
    n0, n1 = (int(v) for v in m.size)
    points = []
    values = {name: m[name] for name in m.layers}
    for k in range(n0 * n1):
        index = (k % n0, k // n0)
        z = values[layer][index]
        if np.isnan(z):
            continue
        x, y = m.get_position(index)
        points.append((x, y, z, *(values[name][index] for name in m.layers if name != layer)))
    return points


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--size", type=int, default=300, help="cells per side")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    n, repeats = args.size, args.repeats
    m = make_map(n)
    cells = n * n * len(m.layers)
    store = get_typestore(2)
    msg = grid_map_to_message(m, store)
    raw = store.serialize_cdr(msg, GRID_MAP_MSGTYPE)
    columns = loop_to_columns(m)
    rows = []

    def row(name: str, ours: Callable[[], object], reference: Callable[[], object], ref: str):
        t_ours = median_time(ours, repeats)
        t_ref = median_time(reference, max(1, repeats // 2))
        rows.append((name, t_ours, cells / t_ours, ref, t_ref, t_ref / t_ours))

    row(
        "GridMap → message (+ CDR)",
        lambda: store.serialize_cdr(grid_map_to_message(m, store), GRID_MAP_MSGTYPE),
        lambda: loop_to_columns(m),
        "per-cell loop copy",
    )
    row(
        "CDR → message → GridMap",
        lambda: message_to_grid_map(store.deserialize_cdr(raw, GRID_MAP_MSGTYPE)),
        lambda: loop_from_columns(m.copy(), columns),
        "per-cell loop copy",
    )
    row(
        "to_occupancy_grid",
        lambda: to_occupancy_grid(m, "elevation", store),
        lambda: loop_occupancy(m, "elevation"),
        "per-cell loop",
    )
    row(
        "to_point_cloud (5 layers)",
        lambda: to_point_cloud(m, "elevation", store),
        lambda: loop_point_cloud(m, "elevation"),
        "per-cell loop",
    )
    with tempfile.TemporaryDirectory() as folder:
        base = Path(folder)
        grey = (np.nan_to_num(m.get_unwrapped("variance")) * 65535).astype(np.uint16)
        counter = iter(range(10**6))
        row(
            "save_layer_png grey16 (1 layer)",
            lambda: save_layer_png(m, "variance", base / f"a{next(counter)}.png"),
            lambda: cv2.imwrite(str(base / f"b{next(counter)}.png"), grey),
            "cv2.imwrite, no metadata",
        )

        def ours_bag() -> None:
            with BagWriter(base / f"o{next(counter)}", typestore=store) as bag:
                for k in range(10):
                    bag.write("/map", k, msg)

        def raw_bag() -> None:
            path = base / f"r{next(counter)}"
            with Rosbag2Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
                connection = writer.add_connection("/map", GRID_MAP_MSGTYPE, typestore=store)
                for k in range(10):
                    writer.write(connection, k, store.serialize_cdr(msg, GRID_MAP_MSGTYPE))

        row("BagWriter mcap, 10 maps", ours_bag, raw_bag, "raw rosbags Writer")

    print(f"map {n}x{n} cells, {len(m.layers)} layers (moved), median of {repeats}")
    header = (
        f"{'operation':34} {'time [ms]':>10} {'cells/s':>10}  "
        f"{'reference':26} {'ref [ms]':>9} {'ratio':>7}"
    )
    print(header)
    print("-" * len(header))
    for name, t_ours, rate, ref, t_ref, ratio in rows:
        print(
            f"{name:34} {t_ours * 1e3:10.2f} {rate:10.3g}  {ref:26} {t_ref * 1e3:9.2f} {ratio:7.1f}"
        )


if __name__ == "__main__":
    main()
