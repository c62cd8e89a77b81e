"""Benchmark every built-in filter on a 500x500 map and the grid_map_demos chain.

For each filter: the median time of repeated runs on the whole map, and the time of a plain
per-cell Python reference (the way grid_map's C++ loops are written) measured on a random
subsample of cells in the same run and scaled to the whole map; the ratio is reference / ours.

    python benchmarks/filters.py [--size 500] [--repeats 5] [--sample 400]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import struct
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gridmap import GridMap
from gridmap.filters import Expression, FilterChain, load_filter_class
from gridmap.filters.ops import disk_offsets

REPO = Path(__file__).resolve().parent.parent
RES = 0.01


def make_map(size: int) -> GridMap:
    m = GridMap(["elevation"])
    m.set_geometry((size * RES, size * RES), RES)
    m.move((0.123, -0.071))  # a wrapped buffer, as maps that follow a robot
    x, y = m.cell_positions()
    rng = np.random.default_rng(0)
    z = 0.3 * np.sin(x) * np.cos(0.7 * y) + 0.2 * (x > 1.0) + rng.normal(0, 0.005, x.shape)
    z[rng.random(z.shape) < 0.1] = np.nan
    m.add("elevation", z)
    m.set_basic_layers(["elevation"])
    normals = load_filter_class("NormalVectorsFilter")(
        params={
            "input_layer": "elevation",
            "output_layers_prefix": "n_",
            "radius": 0.03,
            "normal_vector_positive_axis": "z",
        }
    )
    m = normals.update(m)
    colours = load_filter_class("NormalColorMapFilter")(
        params={"input_layers_prefix": "n_", "output_layer": "color"}
    )
    m = colours.update(m)
    m.add("color2", np.roll(m["color"], 7, axis=0))
    return m


# -----------------------------------------------------------------------------------------
# per-cell references (plain loops over one cell's neighbourhood)


def _pack(r: float, g: float, b: float) -> float:
    if not all(map(math.isfinite, (r, g, b))):
        return math.nan
    bits = 0
    for c in (r, g, b):
        bits = (bits << 8) | min(max(int(c * 255.0), 0), 255)
    return struct.unpack("<f", struct.pack("<I", bits))[0]


def _unpack(v: float) -> tuple[float, float, float]:
    bits = struct.unpack("<I", struct.pack("<f", v))[0]
    return ((bits >> 16) & 255) / 255, ((bits >> 8) & 255) / 255, (bits & 255) / 255


class Ref:
    """Unwrapped arrays and per-cell reference functions."""

    def __init__(self, m: GridMap) -> None:
        self.z = m.get_unwrapped("elevation").astype(float).tolist()
        self.n = [m.get_unwrapped("n_" + a).astype(float).tolist() for a in "xyz"]
        self.c1 = m.get_unwrapped("color").tolist()
        self.c2 = m.get_unwrapped("color2").tolist()
        self.n0, self.n1 = (int(v) for v in m.size)

    def disk(self, radius: float) -> list[tuple[int, int]]:
        fp = disk_offsets(radius, RES)
        k = fp.shape[0] // 2
        return [(a - k, b - k) for a, b in zip(*np.nonzero(fp), strict=True)]

    def around(
        self, i: int, j: int, offsets: list[tuple[int, int]]
    ) -> list[tuple[int, int, float]]:
        out = []
        for di, dj in offsets:
            a, b = i + di, j + dj
            if 0 <= a < self.n0 and 0 <= b < self.n1:
                v = self.z[a][b]
                if math.isfinite(v):
                    out.append((a, b, v))
        return out


def references(ref: Ref) -> dict[str, Callable[[int, int], object]]:
    disk6, disk5, disk3 = ref.disk(0.06), ref.disk(0.05), ref.disk(0.03)
    window = [(a, b) for a in range(-2, 3) for b in range(-2, 3)]
    window_expr = Expression(
        "sqrt(sumOfFinites(square(e - meanOfFinites(e))) ./ numberOfFinites(e))"
    )
    light = np.array([-1.0, -1.0, -1.0]) / math.sqrt(3)

    def mean(i: int, j: int) -> object:
        v = [x for _, _, x in ref.around(i, j, disk6)]
        return sum(v) / len(v) if v else math.nan

    def extreme(i: int, j: int, fn: Callable[..., float] = min) -> object:
        if not math.isfinite(ref.z[i][j]):
            return math.nan
        return fn(x for _, _, x in ref.around(i, j, disk6))

    def median(i: int, j: int) -> object:
        if math.isfinite(ref.z[i][j]):
            return ref.z[i][j]
        v = sorted(x for _, _, x in ref.around(i, j, window))
        return v[len(v) // 2] if v else math.nan

    def normal_area(i: int, j: int) -> object:
        if not math.isfinite(ref.z[i][j]):
            return None
        pts = np.array([(-RES * a, -RES * b, x) for a, b, x in ref.around(i, j, disk5)])
        w, v = np.linalg.eigh(np.cov(pts.T, bias=True))
        return v[:, 0] if w[1] > 1e-8 else (0.0, 0.0, 1.0)

    def normal_raster(i: int, j: int) -> object:
        if not (0 < i < ref.n0 - 1 and 0 < j < ref.n1 - 1):
            return None
        z = ref.z
        t, b, lft, r = z[i - 1][j], z[i + 1][j], z[i][j - 1], z[i][j + 1]
        if not all(map(math.isfinite, (t, b, lft, r))):
            return None
        v = ((b - t) / (2 * RES), (r - lft) / (2 * RES), 1.0)
        s = math.sqrt(sum(c * c for c in v))
        return tuple(c / s for c in v)

    def curvature(i: int, j: int) -> object:
        z = ref.z
        c = z[i][j]
        if not math.isfinite(c):
            return math.nan
        d = (z[i][max(j - 1, 0)] + z[i][min(j + 1, ref.n1 - 1)]) / 2 - c
        e = (z[max(i - 1, 0)][j] + z[min(i + 1, ref.n0 - 1)][j]) / 2 - c
        d = d if math.isfinite(d) else 0.0
        e = e if math.isfinite(e) else 0.0
        return -2 * (d + e) / RES**2

    def normal_color(i: int, j: int) -> object:
        nx, ny, nz = (ref.n[k][i][j] for k in range(3))
        return _pack((nx + 1) / 2, (ny + 1) / 2, nz / 2 + 0.5)

    def light_intensity(i: int, j: int) -> object:
        nx, ny, nz = (ref.n[k][i][j] for k in range(3))
        s = max(-(nx * light[0] + ny * light[1] + nz * light[2]), 0.0)
        return _pack(s, s, s) if math.isfinite(s) else math.nan

    def color_map(i: int, j: int) -> object:
        v = ref.z[i][j]
        if not math.isfinite(v):
            return math.nan
        f = (min(max(v, -0.3), 0.5) + 0.3) / 0.8
        return _pack(f, 0.5 * f, 1 - f)

    def blend(i: int, j: int) -> object:
        b, f = _unpack(ref.c1[i][j]), _unpack(ref.c2[i][j])
        return _pack(
            *(0.5 * x + 0.5 * ((1 - 2 * y) * x * x + 2 * x * y) for x, y in zip(b, f, strict=True))
        )

    def math_expr(i: int, j: int) -> object:
        nz = ref.n[2][i][j]
        return max(1.0 - math.acos(nz) / 0.4, 0.0) if math.isfinite(nz) else math.nan

    def sliding(i: int, j: int) -> object:
        a0, a1 = max(i - 2, 0), min(i + 2, ref.n0 - 1)
        b0, b1 = max(j - 2, 0), min(j + 2, ref.n1 - 1)
        block = [row[b0 : b1 + 1] for row in ref.z[a0 : a1 + 1]]
        return window_expr.evaluate({"e": np.array(block)})[0, 0]

    def traversability(i: int, j: int) -> object:
        a = normal_area(i, j)
        if a is None:
            return math.nan
        near = [x for _, _, x in ref.around(i, j, disk3)]
        return (max(near) - min(near)) + math.acos(min(abs(a[2]), 1.0))

    occupied = [
        (-RES * a, -RES * b)
        for a in range(ref.n0)
        for b in range(ref.n1)
        if math.isfinite(ref.z[a][b]) and ref.z[a][b] >= 0.2
    ]
    occ = np.array(occupied)

    def sdf(i: int, j: int) -> object:
        return float(np.sqrt(((occ - (-RES * i, -RES * j)) ** 2).sum(axis=1)).min())

    def threshold(i: int, j: int) -> object:
        v = ref.z[i][j]
        return v if v >= 0.0 else math.nan

    def copy(i: int, j: int) -> object:
        return ref.z[i][j]

    return {
        "Threshold": threshold,
        "Duplication": copy,
        "BufferNormalizer": copy,
        "MeanInRadius": mean,
        "MinInRadius": extreme,
        "MaxInRadius": lambda i, j: extreme(i, j, max),
        "MedianFill": median,
        "NormalVectors (area)": normal_area,
        "NormalVectors (raster)": normal_raster,
        "Curvature": curvature,
        "NormalColorMap": normal_color,
        "LightIntensity": light_intensity,
        "ColorFill": lambda i, j: _pack(1.0, 0.5, 0.0),
        "ColorMap": color_map,
        "ColorBlending (soft light)": blend,
        "MathExpression": math_expr,
        "SlidingWindowMathExpression": sliding,
        "Traversability": traversability,
        "SignedDistanceField": sdf,
    }


# -----------------------------------------------------------------------------------------
# the filters under test

FILTERS: dict[str, tuple[str, dict]] = {
    "Threshold": (
        "ThresholdFilter",
        {
            "condition_layer": "elevation",
            "output_layer": "elevation",
            "lower_threshold": 0.0,
            "set_to": float("nan"),
        },
    ),
    "Duplication": ("DuplicationFilter", {"input_layer": "elevation", "output_layer": "copy"}),
    "Deletion": ("DeletionFilter", {"layers": ["color2"]}),
    "SetBasicLayers": ("SetBasicLayersFilter", {"layers": ["elevation"]}),
    "BufferNormalizer": ("BufferNormalizerFilter", {}),
    "Mock": ("MockFilter", {"processing_time": 0}),
    "MeanInRadius": (
        "MeanInRadiusFilter",
        {"input_layer": "elevation", "output_layer": "o", "radius": 0.06},
    ),
    "MinInRadius": (
        "MinInRadiusFilter",
        {"input_layer": "elevation", "output_layer": "o", "radius": 0.06},
    ),
    "MaxInRadius": (
        "MaxInRadiusFilter",
        {"input_layer": "elevation", "output_layer": "o", "radius": 0.06},
    ),
    "MedianFill": (
        "MedianFillFilter",
        {
            "input_layer": "elevation",
            "output_layer": "o",
            "fill_hole_radius": 0.02,
            "fill_mask_layer": "mask",
            "num_erode_dilation_iterations": 2,
        },
    ),
    "NormalVectors (area)": (
        "NormalVectorsFilter",
        {
            "input_layer": "elevation",
            "output_layers_prefix": "a_",
            "radius": 0.05,
            "normal_vector_positive_axis": "z",
        },
    ),
    "NormalVectors (raster)": (
        "NormalVectorsFilter",
        {
            "input_layer": "elevation",
            "output_layers_prefix": "r_",
            "algorithm": "raster",
            "normal_vector_positive_axis": "z",
        },
    ),
    "Curvature": ("CurvatureFilter", {"input_layer": "elevation", "output_layer": "o"}),
    "NormalColorMap": ("NormalColorMapFilter", {"input_layers_prefix": "n_", "output_layer": "o"}),
    "LightIntensity": (
        "LightIntensityFilter",
        {"input_layers_prefix": "n_", "output_layer": "o", "light_direction": [-1.0, -1.0, -1.0]},
    ),
    "ColorFill": ("ColorFillFilter", {"red": 1.0, "green": 0.5, "blue": 0.0, "output_layer": "o"}),
    "ColorMap": (
        "ColorMapFilter",
        {
            "input_layer": "elevation",
            "output_layer": "o",
            "min": {"value": -0.3, "color": [0.0, 0.0, 1.0]},
            "max": {"value": 0.5, "color": [1.0, 0.5, 0.0]},
        },
    ),
    "ColorBlending (soft light)": (
        "ColorBlendingFilter",
        {
            "background_layer": "color",
            "foreground_layer": "color2",
            "blend_mode": "soft_light",
            "opacity": 0.5,
            "output_layer": "o",
        },
    ),
    "MathExpression": (
        "MathExpressionFilter",
        {"expression": "cwiseMax(1.0 - acos(n_z) / 0.4, 0.0)", "output_layer": "o"},
    ),
    "SlidingWindowMathExpression": (
        "SlidingWindowMathExpressionFilter",
        {
            "input_layer": "elevation",
            "output_layer": "o",
            "window_size": 5,
            "edge_handling": "crop",
            "expression": "sqrt(sumOfFinites(square(elevation - meanOfFinites(elevation))) ./ "
            "numberOfFinites(elevation))",
        },
    ),
    "Inpaint": ("InpaintFilter", {"input_layer": "elevation", "output_layer": "o", "radius": 0.05}),
    "Traversability": (
        "TraversabilityFilter",
        {"input_layer": "elevation", "radius": 0.05, "step_radius": 0.03},
    ),
    "SignedDistanceField": (
        "SignedDistanceFieldFilter",
        {"input_layer": "elevation", "height": 0.2},
    ),
}


def median_time(fn: Callable[[], object], repeats: int) -> float:
    return median_times(fn, repeats)[0]


def median_times(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median wall-clock and median CPU (process) time of ``repeats`` calls."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu)


def grid_map_style_inpaint(m: GridMap) -> None:
    """grid_map_cv's InpaintFilter: quantise to an 8-bit 3-channel image, inpaint, convert back."""
    import cv2

    z = m.get_unwrapped("elevation")
    finite = np.isfinite(z)
    low, high = z[finite].min(), z[finite].max()
    grey = np.where(finite, (z - low) / (high - low) * 255, 0).astype(np.uint8)
    image = cv2.merge([grey, grey, grey])
    filled = cv2.inpaint(image, (~finite).astype(np.uint8), 5.0, cv2.INPAINT_NS)
    _ = filled[:, :, 0].astype(np.float32) / 255 * (high - low) + low


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sample", type=int, default=400, help="cells for the reference")
    args = parser.parse_args()

    m = make_map(args.size)
    cells = args.size * args.size
    ref = Ref(m)
    refs = references(ref)
    rng = np.random.default_rng(1)
    sample = list(
        zip(
            rng.integers(0, args.size, args.sample).tolist(),
            rng.integers(0, args.size, args.sample).tolist(),
            strict=True,
        )
    )

    print(
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (2 shared cores: wall "
        "times swing with the load, CPU times much less)"
    )
    print(
        f"map {args.size}x{args.size} ({cells} cells, {m.resolution} m, wrapped buffer), "
        f"median of {args.repeats}; reference: per-cell Python loop on {args.sample} cells, "
        "scaled; ratio = reference CPU / our CPU"
    )
    header = (
        f"{'filter':30s} {'wall [ms]':>10s} {'CPU [ms]':>9s} {'Mcells/s':>9s} "
        f"{'reference [s]':>14s} {'ratio':>8s}"
    )
    print(header)
    print("-" * len(header))
    for label, (type_name, params) in FILTERS.items():
        f = load_filter_class(type_name)(name=label, params=params)
        wall, cpu = median_times(lambda f=f: f.update(m), args.repeats)
        shown = label
        if label in refs:
            fn = refs[label]
            start = time.process_time()
            for i, j in sample:
                fn(i, j)
            reference = (time.process_time() - start) / len(sample) * cells
            ref_text, ratio = f"{reference:14.2f}", f"{reference / max(cpu, 1e-6):8.0f}x"
        elif label == "Inpaint":
            reference = median_times(lambda: grid_map_style_inpaint(m), args.repeats)[1]
            ref_text, ratio = f"{reference:14.3f}", f"{reference / max(cpu, 1e-6):8.2f}x"
            shown = "Inpaint (ref: grid_map 8-bit)"
        else:
            ref_text, ratio = f"{'-':>14s}", f"{'-':>8s}"
        print(
            f"{shown:30s} {wall * 1e3:10.2f} {cpu * 1e3:9.2f} {cells / wall / 1e6:9.1f} "
            f"{ref_text} {ratio}"
        )

    plain = make_map(args.size)
    for layer in ("n_x", "n_y", "n_z", "color", "color2"):
        plain.erase(layer)
    for name in ("filters_demo.yaml", "filters_demo_ros2.yaml"):
        chain = FilterChain.from_yaml(REPO / "docs" / "examples" / name)
        chain.update(plain)  # warm-up
        wall, cpu = median_times(lambda chain=chain: chain.update(plain), args.repeats)
        verdict = "meets" if wall <= 0.5 else "misses"
        print(
            f"\ngrid_map_demos chain ({name}, {len(chain)} filters): {wall * 1e3:.0f} ms median "
            f"wall, {cpu * 1e3:.0f} ms CPU ({verdict} the 0.5 s target; load average "
            f"{os.getloadavg()[0]:.2f})"
        )
        if name == "filters_demo.yaml":
            out = plain.copy()
            for f in chain:
                wall, cpu = median_times(lambda f=f, out=out: f.update(out), 3)
                f.update(out, copy=False)
                print(f"    {f.name:32s} {wall * 1e3:8.1f} ms wall {cpu * 1e3:8.1f} ms CPU")


if __name__ == "__main__":
    main()
