"""Benchmark of the grid map core against simple references measured in the same run.

Run: ``python benchmarks/core.py [--repeats N] [--only NAME]``. Each row times one operation
of ours (median of repeats) and compares it with

* a plain per-cell / per-point Python loop, timed on a subsample and scaled to the full size,
* a naive numpy version (the obvious array code: broadcasting, np.roll, fancy indexing).

Targets (issue 2): on a 1000 × 1000 map at 0.01 m, ``get_indices`` and bilinear
``at_positions`` for 10⁶ positions ≤ 15 ms and ≤ 40 ms; ``move`` by a small step on a 500 × 500
map with 5 layers ≤ 10 µs; ``get_submap`` 2 × 2 m on a wrapped map ≤ 30 µs.

Adding a row: write a function returning a :class:`Case` and decorate it with ``@case``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from timing import median_time

from gridmap import geometry
from gridmap.grid_map import GridMap


@dataclass
class Reference:
    """A reference implementation; its time is multiplied by ``scale`` (subsampled loops)."""

    name: str
    run: Callable[[], object]
    scale: float = 1.0
    number: int = 1


@dataclass
class Case:
    """One benchmark row: our operation, its size and target, and the references."""

    operation: str
    size: str
    items: int
    run: Callable[[], object]
    target_s: float | None = None
    number: int = 1  # calls per timed repeat (for operations of a few microseconds)
    references: list[Reference] = field(default_factory=list)


CASES: list[Callable[[], Case]] = []


def case(factory: Callable[[], Case]) -> Callable[[], Case]:
    """Register a benchmark row (the factory builds its data only when the row runs)."""
    CASES.append(factory)
    return factory


def big_map(moved: bool, layers: int = 1) -> GridMap:
    """1000 × 1000 cells at 0.01 m with random data; optionally moved so the buffer wraps."""
    m = GridMap([f"layer{k}" for k in range(layers)])
    m.set_geometry((10.0, 10.0), 0.01, (0.0, 0.0))
    rng = np.random.default_rng(0)
    for name in m.layers:
        m[name][:] = rng.random(tuple(m.size), dtype=np.float32)
    if moved:
        m.move((3.33, -2.71))
        for name in m.layers:
            m[name][:] = rng.random(tuple(m.size), dtype=np.float32)
    return m


def random_positions(m: GridMap, count: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    half = m.length / 2 * 0.999
    return rng.uniform(m.position - half, m.position + half, (count, 2))


# ---------------------------------------------------------------------------------------------
# get_indices


def naive_indices(m: GridMap, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The obvious numpy version: floor of the offset from the max corner, then wrap."""
    corner = m.position + m.length / 2
    idx = np.floor((corner - pts) / m.resolution).astype(int)
    inside = ((idx >= 0) & (idx < m.size)).all(axis=1)
    return (idx + m.start_index) % m.size, inside


def loop_indices(m: GridMap, pts: np.ndarray) -> list:
    """Per position in Python, as grid_map's getIndex does per call."""
    (cx, cy), (lx, ly), r = m.position.tolist(), m.length.tolist(), m.resolution
    (n0, n1), (s0, s1) = m.size.tolist(), m.start_index.tolist()
    out = []
    for x, y in pts.tolist():
        tx, ty = -((x - cx) - 0.5 * lx), -((y - cy) - 0.5 * ly)
        if 0.0 <= tx < lx and 0.0 <= ty < ly:
            i = int(-(((x - 0.5 * lx) - cx) / r))
            j = int(-(((y - 0.5 * ly) - cy) / r))
            out.append(((i + s0) % n0, (j + s1) % n1))
        else:
            out.append(None)
    return out


def _indices_case(moved: bool) -> Case:
    m = big_map(moved)
    pts = random_positions(m, 1_000_000)
    sub = pts[:10_000]
    return Case(
        operation="get_indices" + (" (moved map)" if moved else ""),
        size="10^6 positions, 1000x1000",
        items=len(pts),
        run=lambda: m.get_indices(pts),
        target_s=15e-3,
        references=[
            Reference("python loop", lambda: loop_indices(m, sub), scale=len(pts) / len(sub)),
            Reference("naive numpy", lambda: naive_indices(m, pts)),
        ],
    )


@case
def indices_plain() -> Case:
    return _indices_case(moved=False)


@case
def indices_moved() -> Case:
    return _indices_case(moved=True)


# ---------------------------------------------------------------------------------------------
# bilinear at_positions


def naive_bilinear(m: GridMap, layer: str, pts: np.ndarray) -> np.ndarray:
    """Unwrap the layer with np.roll, then bilinear with floor and fancy indexing."""
    data = m.get_unwrapped(layer)
    first = m.position + m.length / 2 - m.resolution / 2
    t = (first - pts) / m.resolution  # continuous unwrapped index
    i1 = np.ceil(t).astype(int)
    w = i1 - t  # weight of the lower-index (+x / +y) neighbour
    n = m.size
    i1 = np.clip(i1, 1, n - 1)
    i0 = i1 - 1
    a = data[i1[:, 0], i1[:, 1]] * (1 - w[:, 0]) + data[i0[:, 0], i1[:, 1]] * w[:, 0]
    b = data[i1[:, 0], i0[:, 1]] * (1 - w[:, 0]) + data[i0[:, 0], i0[:, 1]] * w[:, 0]
    return a * (1 - w[:, 1]) + b * w[:, 1]


def _bilinear_case(moved: bool) -> Case:
    m = big_map(moved)
    pts = random_positions(m, 1_000_000)
    sub = pts[:5_000]
    return Case(
        operation="at_positions linear" + (" (moved map)" if moved else ""),
        size="10^6 positions, 1000x1000",
        items=len(pts),
        run=lambda: m.at_positions("layer0", pts, "linear"),
        target_s=40e-3,
        references=[
            Reference(
                "python loop",
                lambda: [m.at_position("layer0", p, "linear") for p in sub],
                scale=len(pts) / len(sub),
            ),
            Reference("naive numpy", lambda: naive_bilinear(m, "layer0", pts)),
        ],
    )


@case
def bilinear_plain() -> Case:
    return _bilinear_case(moved=False)


@case
def bilinear_moved() -> Case:
    return _bilinear_case(moved=True)


# ---------------------------------------------------------------------------------------------
# move


def _stepper(m: GridMap, step: float) -> Callable[[], object]:
    """Moves by one cell diagonally, alternating forwards and backwards."""
    state = {"sign": 1.0}
    base = m.position

    def run() -> object:
        state["sign"] = -state["sign"]
        offset = step if state["sign"] > 0 else 0.0
        return m.move((base[0] + offset, base[1] + offset))

    return run


def naive_move(layers: list[np.ndarray], di: int, dj: int) -> None:
    """np.roll every layer (copies all data) and clear the rows/columns that entered."""
    for k, arr in enumerate(layers):
        rolled = np.roll(arr, (di, dj), axis=(0, 1))
        rolled[:di] = np.nan
        rolled[:, :dj] = np.nan
        layers[k] = rolled


def loop_move(arr: list[list[float]], di: int, dj: int) -> list[list[float]]:
    """Shift a nested-list layer cell by cell."""
    n0, n1 = len(arr), len(arr[0])
    out = [[math.nan] * n1 for _ in range(n0)]
    for i in range(n0 - di):
        row_in, row_out = arr[i], out[i + di]
        for j in range(n1 - dj):
            row_out[j + dj] = row_in[j]
    return out


@case
def move_small_step() -> Case:
    m = GridMap([f"layer{k}" for k in range(5)])
    m.set_geometry((5.0, 5.0), 0.01, (0.0, 0.0))
    for name in m.layers:
        m[name][:] = 1.0
    layers = [m[name].copy() for name in m.layers]
    small = [[1.0] * 50 for _ in range(50)]
    cells = 500 * 500 * 5
    return Case(
        operation="move 1 cell diagonally",
        size="500x500, 5 layers",
        items=1,
        run=_stepper(m, 0.01),
        target_s=10e-6,
        number=500,
        references=[
            Reference("python loop", lambda: loop_move(small, 1, 1), scale=cells / (50 * 50)),
            Reference("naive numpy", lambda: naive_move(layers, 1, 1), number=3),
        ],
    )


# ---------------------------------------------------------------------------------------------
# get_submap


def loop_submap(
    m: GridMap, layer: str, top_left: tuple[int, int], size: tuple[int, int], step: int
) -> list:
    """Read every ``step``-th row of the submap cell by cell through index arithmetic."""
    data = m[layer]
    (n0, n1), (s0, s1) = m.size.tolist(), m.start_index.tolist()
    u0, v0 = top_left
    out = []
    for i in range(0, size[0], step):
        bi = (u0 + i + s0) % n0
        out.append([float(data[bi, (v0 + j + s1) % n1]) for j in range(size[1])])
    return out


def naive_submap(
    m: GridMap, layer: str, top_left: tuple[int, int], size: tuple[int, int]
) -> np.ndarray:
    """Unwrap the whole layer with np.roll, then slice."""
    data = m.get_unwrapped(layer)
    return data[top_left[0] : top_left[0] + size[0], top_left[1] : top_left[1] + size[1]].copy()


@case
def submap_wrapped() -> Case:
    m = big_map(moved=True)
    # Buffer cell (0, 0) lies at the buffer seam on both axes: a square centred there is copied
    # from four buffer regions.
    centre = tuple(m.get_position((0, 0)).tolist())
    info = geometry.get_submap_information(
        centre, (2.0, 2.0), m.length, m.position, m.resolution, m.size, m.start_index
    )
    assert info is not None
    regions = geometry.get_buffer_regions_for_submap(
        info.top_left_index, info.size, m.size, m.start_index
    )
    assert regions is not None and len(regions) == 4
    size = tuple(info.size.tolist())
    top_left = tuple(m.buffer_to_unwrapped(info.top_left_index).tolist())
    step = 20
    return Case(
        operation="get_submap 2x2 m (4 regions)",
        size=f"{size[0]}x{size[1]} of 1000x1000",
        items=1,
        run=lambda: m.get_submap(centre, (2.0, 2.0)),
        target_s=30e-6,
        number=200,
        references=[
            Reference(
                "python loop",
                lambda: loop_submap(m, "layer0", top_left, size, step),
                scale=step,
            ),
            Reference("naive numpy", lambda: naive_submap(m, "layer0", top_left, size), number=3),
        ],
    )


# ---------------------------------------------------------------------------------------------
# region masks (regions helper; the helpers live in benchmarks/core_regions.py)


def _circle_case(moved: bool) -> Case:
    from core_regions import loop_rows, sampled_rows

    from gridmap.iterators import CircleIterator

    m = big_map(moved)
    x, y = m.cell_positions()
    cx, cy, radius = float(m.position[0]) + 0.3, float(m.position[1]) + 0.2, 2.0
    it = CircleIterator(m, (cx, cy), radius)
    rows = sampled_rows(it._start, it._size, 10)
    return Case(
        operation="circle r=2 m mask()" + (" (moved map)" if moved else ""),
        size=f"{it.submap_size[0]}x{it.submap_size[1]} of 1000x1000",
        items=int(np.prod(it.submap_size)),
        run=lambda: CircleIterator(m, (cx, cy), radius).mask(),
        target_s=0.3e-3,
        number=20,
        references=[
            Reference(
                "python loop",
                lambda: loop_rows(
                    m, rows, it._start, it._size,
                    lambda px, py: (px - cx) ** 2 + (py - cy) ** 2 <= radius * radius,
                ),
                scale=int(it._size[0]) / len(rows),
            ),
            Reference("naive numpy", lambda: (x - cx) ** 2 + (y - cy) ** 2 <= radius * radius),
        ],
    )  # fmt: skip


def _polygon_case(moved: bool) -> Case:
    from core_regions import loop_rows, polygon_inside_scalar, quarter_polygon, sampled_rows

    from gridmap.iterators import PolygonIterator
    from gridmap.polygon import Polygon

    m = big_map(moved)
    x, y = m.cell_positions()
    pts = np.column_stack([x.ravel(), y.ravel()])
    poly = Polygon(quarter_polygon().vertices + m.position)  # same place relative to the map
    inside = polygon_inside_scalar(poly.vertices)
    it = PolygonIterator(m, poly)
    rows = sampled_rows(it._start, it._size, 25)
    return Case(
        operation="polygon 12 v. mask()" + (" (moved map)" if moved else ""),
        size=f"{poly.area():.0f} m2, {it.submap_size[0]}x{it.submap_size[1]}",
        items=int(np.prod(it.submap_size)),
        run=lambda: PolygonIterator(m, poly).mask(),
        target_s=2e-3,
        number=5,
        references=[
            Reference(
                "python loop",
                lambda: loop_rows(m, rows, it._start, it._size, inside),
                scale=int(it._size[0]) / len(rows),
            ),
            Reference("naive numpy", lambda: poly.is_inside(pts)),
        ],
    )  # fmt: skip


@case
def circle_mask_plain() -> Case:
    return _circle_case(moved=False)


@case
def circle_mask_moved() -> Case:
    return _circle_case(moved=True)


@case
def polygon_mask_plain() -> Case:
    return _polygon_case(moved=False)


@case
def polygon_mask_moved() -> Case:
    return _polygon_case(moved=True)


# ---------------------------------------------------------------------------------------------


def format_time(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.1f} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats per row")
    parser.add_argument("--only", default="", help="run only rows whose name contains this")
    args = parser.parse_args(argv)
    header = (
        f"{'operation':<32} {'size':<28} {'ours':>10} {'target':>9} {'throughput':>14}"
        f" {'python loop':>12} {'ratio':>8} {'naive numpy':>12} {'ratio':>8}"
    )
    print(header)
    print("-" * len(header))
    for factory in CASES:
        if args.only and args.only not in factory.__name__:
            continue
        row = factory()
        ours = median_time(row.run, args.repeats, number=row.number, warmup=row.number)
        cells = [
            f"{row.operation:<32} {row.size:<28} {format_time(ours):>10}",
            f"{format_time(row.target_s) if row.target_s else '-':>9}",
            f"{row.items / ours:>11.3g}/s",
        ]
        for ref in row.references:
            t = median_time(
                ref.run, max(3, args.repeats // 2), number=ref.number, warmup=ref.number
            )
            t *= ref.scale
            cells.append(f"{format_time(t):>12} {t / ours:>7.1f}x")
        print(" ".join(cells))
    print("ratio = reference time / our time (higher is better); loops are timed on a subsample")
    print("and scaled to the full size.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
