"""Each built-in filter against a deliberately simple per-cell reference (plain loops over the
cells, positions from the map itself) on small random maps with holes, on a map with the
default start index and on a moved one (so the circular-buffer seam is crossed), plus
hand-computed cases."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from gridmap import GridMap
from gridmap.errors import FilterError
from gridmap.filters import Expression, load_filter_class

RES = 0.1


def make_map(moved: bool, seed: int = 0, holes: float = 0.2, layers=("elevation",)) -> GridMap:
    """A 12x9 map with random heights and NaN holes, optionally moved so start index != 0."""
    m = GridMap(list(layers))
    m.set_geometry((1.2, 0.9), RES)
    if moved:
        m.move((0.35, -0.2))
        assert not m.is_default_start_index()
    rng = np.random.default_rng(seed)
    for layer in layers:
        x, y = m.cell_positions()
        z = 0.3 * x - 0.2 * y + rng.normal(0.0, 0.05, x.shape)
        z[rng.random(z.shape) < holes] = np.nan
        m.add(layer, z)
    m.timestamp = 123
    return m


def run(type_name: str, m: GridMap, **params) -> GridMap:
    return load_filter_class(type_name)(name="under_test", params=params).update(m)


def cells(m: GridMap):
    n0, n1 = (int(v) for v in m.size)
    for i in range(n0):
        for j in range(n1):
            yield (i, j), m.get_position((i, j))


def in_circle(m: GridMap, centre, radius: float):
    for idx, p in cells(m):
        if (p[0] - centre[0]) ** 2 + (p[1] - centre[1]) ** 2 <= radius * radius + 1e-12:
            yield idx, p


def assert_layer(actual: np.ndarray, expected: np.ndarray, atol: float = 1e-5) -> None:
    np.testing.assert_array_equal(np.isnan(actual), np.isnan(expected))
    np.testing.assert_allclose(actual, expected, atol=atol, equal_nan=True)


moved_or_not = pytest.mark.parametrize("moved", [False, True], ids=["default", "moved"])


# ---------------------------------------------------------------------------------------
# radius filters


@moved_or_not
@pytest.mark.parametrize("radius", [0.0, 0.1, 0.25, 0.5])
def test_mean_min_max_in_radius_match_loops(moved, radius):
    m = make_map(moved)
    z = m["elevation"]
    outs = {
        kind: run(
            f"{kind}InRadiusFilter", m, input_layer="elevation", output_layer="o", radius=radius
        )["o"]
        for kind in ("Mean", "Min", "Max")
    }
    mean = np.full(z.shape, np.nan)
    low = np.full(z.shape, np.nan)
    high = np.full(z.shape, np.nan)
    for idx, centre in cells(m):
        values = [z[k] for k, _ in in_circle(m, centre, radius) if math.isfinite(z[k])]
        if values:
            mean[idx] = sum(values) / len(values)
        if math.isfinite(z[idx]):
            low[idx], high[idx] = min(values), max(values)
    assert_layer(outs["Mean"], mean)
    assert_layer(outs["Min"], low)
    assert_layer(outs["Max"], high)


def test_mean_in_radius_fills_holes_and_keeps_input():
    m = make_map(False)
    out = run("MeanInRadiusFilter", m, input_layer="elevation", output_layer="o", radius=0.3)
    assert np.isfinite(out["o"]).all()
    np.testing.assert_array_equal(out["elevation"], m["elevation"])


# ---------------------------------------------------------------------------------------
# threshold (grid_map's threshold_filter_test)


def test_threshold_grid_map_case():
    m = GridMap(["standard_deviation", "standard_deviation_filtered"])
    m.set_geometry((0.4, 0.4), 0.02, (1.0, 5.0))
    condition = m["standard_deviation"]
    condition[:] = 0.03
    condition[-5:, -5:] = 0.06
    condition[:3, :3] = np.nan
    m["standard_deviation_filtered"][:] = 1.0
    out = run(
        "gridMapFilters/ThresholdFilter",
        m,
        condition_layer="standard_deviation",
        output_layer="standard_deviation_filtered",
        upper_threshold=0.05,
        set_to=float("nan"),
    )
    expected = np.ones((20, 20), dtype=np.float32)
    expected[:3, :3] = np.nan
    expected[-5:, -5:] = np.nan
    assert out.layers == ["standard_deviation", "standard_deviation_filtered"]
    assert_layer(out["standard_deviation_filtered"], expected, atol=0)
    assert_layer(out["standard_deviation"], m["standard_deviation"], atol=0)


def test_threshold_lower_and_legacy_layer():
    m = make_map(False)
    z = m["elevation"]
    out = run("ThresholdFilter", m, layer="elevation", lower_threshold=0.0, set_to=-1.0)
    expected = np.where(np.isfinite(z) & (z < 0.0), -1.0, z)
    assert_layer(out["elevation"], expected, atol=0)


def test_threshold_needs_exactly_one_threshold():
    cls = load_filter_class("ThresholdFilter")
    with pytest.raises(FilterError, match="lower_threshold"):
        cls(params={"layer": "a", "lower_threshold": 0.0, "upper_threshold": 1.0, "set_to": 0.0})
    with pytest.raises(FilterError, match="output_layer"):
        cls(params={"condition_layer": "a", "upper_threshold": 1.0, "set_to": 0.0})


# ---------------------------------------------------------------------------------------
# median fill


def _morph_ref(mask: np.ndarray, erode: bool) -> np.ndarray:
    n0, n1 = mask.shape
    out = np.zeros_like(mask)
    for i in range(n0):
        for j in range(n1):
            block = [
                mask[a, b]
                for a in range(i - 1, i + 2)
                for b in range(j - 1, j + 2)
                if 0 <= a < n0 and 0 <= b < n1
            ]
            out[i, j] = all(block) if erode else any(block)
    return out


@moved_or_not
@pytest.mark.parametrize("iterations", [0, 1, 3])
def test_median_fill_matches_loops(moved, iterations):
    m = make_map(moved, seed=3, holes=0.35)
    z = m.get_unwrapped("elevation")
    out = run(
        "MedianFillFilter",
        m,
        input_layer="elevation",
        output_layer="filled",
        fill_hole_radius=0.25,
        num_erode_dilation_iterations=iterations,
        fill_mask_layer="mask",
        filter_existing_values=True,
        existing_value_radius=0.1,
    )
    valid = np.isfinite(z)
    cleaned = _morph_ref(_morph_ref(valid, erode=True), erode=False)
    fill = cleaned
    for _ in range(max(iterations, 1)):
        fill = _morph_ref(fill, erode=False)
    for _ in range(iterations):
        fill = _morph_ref(fill, erode=True)

    def median(i, j, r):
        values = sorted(
            z[a, b]
            for a in range(i - r, i + r + 1)
            for b in range(j - r, j + r + 1)
            if 0 <= a < z.shape[0] and 0 <= b < z.shape[1] and math.isfinite(z[a, b])
        )
        return values[len(values) // 2] if values else math.nan

    expected = z.copy()
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            if fill[i, j]:
                expected[i, j] = median(i, j, 2 if not valid[i, j] else 1)
    assert_layer(out.get_unwrapped("filled"), expected, atol=0)
    np.testing.assert_array_equal(out.get_unwrapped("mask"), fill.astype(np.float32))


def test_median_fill_reuses_existing_mask():
    m = make_map(False, holes=0.3)
    m.add("mask", 0.0)
    out = run(
        "MedianFillFilter",
        m,
        input_layer="elevation",
        output_layer="filled",
        fill_hole_radius=0.2,
        num_erode_dilation_iterations=2,
        fill_mask_layer="mask",
    )
    assert_layer(out["filled"], m["elevation"], atol=0)  # mask all zero: nothing filled


# ---------------------------------------------------------------------------------------
# normals and curvature


def _area_normal_ref(m, layer, idx, radius, axis):
    z = m[layer]
    centre = m.get_position(idx)
    points = [(p[0], p[1], z[k]) for k, p in in_circle(m, centre, radius) if math.isfinite(z[k])]
    normal = np.array([0.0, 0.0, 1.0])
    if len(points) >= 3:
        pts = np.array(points)
        cov = np.cov(pts.T, bias=True)
        w, v = np.linalg.eigh(cov)
        if w[1] > 1e-8:
            normal = v[:, 0]
    return -normal if normal @ axis < 0 else normal


@moved_or_not
@pytest.mark.parametrize("axis", ["x", "z"])
def test_area_normals_match_loops(moved, axis):
    m = make_map(moved, seed=5)
    out = run(
        "NormalVectorsFilter",
        m,
        input_layer="elevation",
        output_layers_prefix="n_",
        radius=0.25,
        normal_vector_positive_axis=axis,
    )
    unit = {"x": np.array([1.0, 0, 0]), "z": np.array([0, 0, 1.0])}[axis]
    expected = np.full((*tuple(m.size), 3), np.nan)
    for idx, _ in cells(m):
        if math.isfinite(m["elevation"][idx]):
            expected[idx] = _area_normal_ref(m, "elevation", idx, 0.25, unit)
    for k, name in enumerate("xyz"):
        assert_layer(out["n_" + name], expected[:, :, k], atol=1e-4)


def test_area_normal_of_a_plane_is_exact():
    m = GridMap(["elevation"])
    m.set_geometry((2.0, 1.5), 0.05)
    x, y = m.cell_positions()
    m.add("elevation", 0.5 * x - 0.25 * y + 2.0)
    out = run(
        "NormalVectorsFilter",
        m,
        input_layer="elevation",
        output_layers_prefix="n_",
        radius=0.2,
        normal_vector_positive_axis="z",
    )
    expected = np.array([-0.5, 0.25, 1.0]) / np.linalg.norm([-0.5, 0.25, 1.0])
    for k, name in enumerate("xyz"):
        np.testing.assert_allclose(out["n_" + name], expected[k], atol=1e-5)


def _raster_ref(z: np.ndarray, r: float) -> np.ndarray:
    """grid_map's computeWithRaster per cell, on unwrapped arrays."""
    n0, n1 = z.shape
    out = np.full((n0, n1, 3), np.nan)
    for i in range(1, n0 - 1):
        for j in range(1, n1 - 1):
            c = z[i, j]
            t, b, lft, rgt = z[i - 1, j], z[i + 1, j], z[i, j - 1], z[i, j + 1]
            fin = math.isfinite
            cx = fin(t) + 2 * fin(c) + 4 * fin(b)
            cy = fin(lft) + 2 * fin(c) + 4 * fin(rgt)
            if cx not in (7, 6, 5, 3) or cy not in (7, 6, 5, 3):
                continue
            dx = r if cx in (6, 3) else 2 * r
            dy = r if cy in (6, 3) else 2 * r
            t = c if cx == 6 else t
            b = c if cx == 3 else b
            lft = c if cy == 6 else lft
            rgt = c if cy == 3 else rgt
            v = np.array([(b - t) / dx, (rgt - lft) / dy, 1.0])
            out[i, j] = v / np.linalg.norm(v)
    return out


@moved_or_not
def test_raster_normals_match_loops(moved):
    m = make_map(moved, seed=7, holes=0.3)
    out = run(
        "NormalVectorsFilter",
        m,
        input_layer="elevation",
        output_layers_prefix="n_",
        algorithm="raster",
        normal_vector_positive_axis="z",
    )
    expected = _raster_ref(m.get_unwrapped("elevation").astype(float), RES)
    for k, name in enumerate("xyz"):
        assert_layer(out.get_unwrapped("n_" + name), expected[:, :, k], atol=1e-5)


def test_normals_without_radius_use_raster():
    f = load_filter_class("NormalVectorsFilter")(
        params={
            "input_layer": "e",
            "output_layers_prefix": "n_",
            "normal_vector_positive_axis": "z",
        }
    )
    assert f.method == "raster"


@moved_or_not
def test_curvature_matches_loops(moved):
    m = make_map(moved, seed=2)
    out = run("CurvatureFilter", m, input_layer="elevation", output_layer="c")
    z = m.get_unwrapped("elevation").astype(float)
    n0, n1 = z.shape
    l2 = float(np.float32(RES) * np.float32(RES))
    expected = np.full(z.shape, np.nan)
    for i in range(n0):
        for j in range(n1):
            if not math.isfinite(z[i, j]):
                continue
            d = ((z[i, max(j - 1, 0)] + z[i, min(j + 1, n1 - 1)]) / 2 - z[i, j]) / l2
            e = ((z[max(i - 1, 0), j] + z[min(i + 1, n0 - 1), j]) / 2 - z[i, j]) / l2
            expected[i, j] = -2 * ((d if math.isfinite(d) else 0) + (e if math.isfinite(e) else 0))
    assert_layer(out.get_unwrapped("c"), expected, atol=1e-3)


# ---------------------------------------------------------------------------------------
# colours


def _pack(r: float, g: float, b: float) -> float:
    def channel(c: float) -> int:
        return min(max(int(np.float32(c) * np.float32(255.0)), 0), 255)

    bits = (channel(r) << 16) | (channel(g) << 8) | channel(b)
    return struct.unpack("<f", struct.pack("<I", bits))[0]


def _unpack(value: float) -> tuple[float, float, float]:
    bits = struct.unpack("<I", struct.pack("<f", value))[0]
    return ((bits >> 16) & 255) / 255, ((bits >> 8) & 255) / 255, (bits & 255) / 255


def _normal_map(moved: bool) -> GridMap:
    m = make_map(moved, seed=9)
    return run(
        "NormalVectorsFilter",
        m,
        input_layer="elevation",
        output_layers_prefix="n_",
        radius=0.2,
        normal_vector_positive_axis="z",
    )


def _same_bits(actual: np.ndarray, expected: np.ndarray) -> None:
    np.testing.assert_array_equal(np.isnan(actual), np.isnan(expected))
    ok = ~np.isnan(actual)
    np.testing.assert_array_equal(actual[ok].view(np.uint32), expected[ok].view(np.uint32))


@moved_or_not
def test_normal_color_and_light_intensity_match_loops(moved):
    m = _normal_map(moved)
    colored = run("NormalColorMapFilter", m, input_layers_prefix="n_", output_layer="c")
    lit = run(
        "LightIntensityFilter",
        m,
        input_layers_prefix="n_",
        output_layer="l",
        light_direction=[-1.0, -1.0, -1.0],
    )
    light = np.array([-1.0, -1.0, -1.0]) / math.sqrt(3)
    exp_c = np.full(m["n_x"].shape, np.nan, dtype=np.float32)
    exp_l = np.full(m["n_x"].shape, np.nan, dtype=np.float32)
    for idx, _ in cells(m):
        n = [float(m["n_" + a][idx]) for a in "xyz"]
        if not all(map(math.isfinite, n)):
            continue
        exp_c[idx] = _pack((n[0] + 1) / 2, (n[1] + 1) / 2, n[2] / 2 + 0.5)
        intensity = max(-float(np.dot(np.float32(n), np.float32(light))), 0.0)
        exp_l[idx] = _pack(intensity, intensity, intensity)
    _same_bits(colored["c"], exp_c)
    np.testing.assert_allclose(
        np.array([_unpack(v)[0] for v in lit["l"][np.isfinite(exp_l)]]),
        np.array([_unpack(v)[0] for v in exp_l[np.isfinite(exp_l)]]),
        atol=1.5 / 255,
    )


def test_color_fill_with_and_without_mask():
    m = make_map(False)
    full = run("ColorFillFilter", m, red=1.0, green=0.5, blue=0.0, output_layer="c")
    value = _pack(1.0, 0.5, 0.0)
    assert (full["c"].view(np.uint32) == np.float32(value).view(np.uint32)).all()
    masked = run(
        "ColorFillFilter", m, red=1.0, green=0.5, blue=0.0, mask_layer="elevation", output_layer="c"
    )
    expected = np.where(np.isfinite(m["elevation"]), np.float32(value), np.float32(np.nan))
    _same_bits(masked["c"], expected)
    assert _unpack(value) == (1.0, 127 / 255, 0.0)


def test_color_map_matches_loops():
    m = make_map(True, seed=4)
    out = load_filter_class("ColorMapFilter")(
        params={
            "input_layer": "elevation",
            "output_layer": "c",
            "min": {"value": -0.2, "color": [0.0, 0.0, 1.0]},
            "max": {"value": 0.3, "color": [1.0, 0.5, 0.0]},
        }
    ).update(m)
    expected = np.full(m["elevation"].shape, np.nan, dtype=np.float32)
    for idx, _ in cells(m):
        v = float(m["elevation"][idx])
        if not math.isfinite(v):
            continue
        f = (min(max(v, -0.2), 0.3) + 0.2) / 0.5
        expected[idx] = _pack(f, 0.5 * f, 1.0 - f)
    got = [_unpack(v) for v in out["c"][np.isfinite(expected)]]
    want = [_unpack(v) for v in expected[np.isfinite(expected)]]
    np.testing.assert_allclose(got, want, atol=1.01 / 255)
    assert np.isnan(out["c"][~np.isfinite(expected)]).all()


@pytest.mark.parametrize("mode", ["normal", "hard_light", "soft_light"])
def test_color_blending_matches_loops(mode):
    rng = np.random.default_rng(11)
    m = make_map(False, layers=("a",))
    bg = np.array([_pack(*rng.random(3)) for _ in range(108)], dtype=np.float32).reshape(12, 9)
    fg = np.array([_pack(*rng.random(3)) for _ in range(108)], dtype=np.float32).reshape(12, 9)
    bg[0, :3] = np.nan
    fg[1, :3] = np.nan
    m.add("bg", bg)
    m.add("fg", fg)
    out = run(
        "ColorBlendingFilter",
        m,
        background_layer="bg",
        foreground_layer="fg",
        blend_mode=mode,
        opacity=0.7,
        output_layer="o",
    )
    expected = np.empty_like(bg)
    for idx, _ in cells(m):
        if math.isnan(bg[idx]):
            expected[idx] = fg[idx]
            continue
        if math.isnan(fg[idx]):
            expected[idx] = bg[idx]
            continue
        b, f = np.array(_unpack(bg[idx])), np.array(_unpack(fg[idx]))
        if mode == "normal":
            blend = f
        elif mode == "hard_light":
            blend = 2 * b * f if f.mean() < 0.5 else 1 - 2 * (1 - b) * (1 - f)
        else:
            blend = (1 - 2 * f) * b * b + 2 * b * f
        expected[idx] = _pack(*(0.3 * b + 0.7 * blend))
    got = np.array([_unpack(v) for v in out["o"].ravel()])
    want = np.array([_unpack(v) for v in expected.ravel()])
    np.testing.assert_allclose(got, want, atol=1.01 / 255)


# ---------------------------------------------------------------------------------------
# math expressions


@moved_or_not
def test_math_expression_on_layers(moved):
    m = make_map(moved, layers=("a", "b"))
    out = run(
        "MathExpressionFilter",
        m,
        expression="cwiseMax(1.0 - abs(a) ./ 0.4, 0.0) + b .* b",
        output_layer="o",
    )
    a, b = m["a"].astype(float), m["b"].astype(float)
    first = 1.0 - np.abs(a) / 0.4
    expected = np.where(first < 0.0, 0.0, first) + b * b
    assert_layer(out["o"], expected)


def test_math_expression_scalar_result_fills_layer():
    m = make_map(False, layers=("a",))
    out = run("MathExpressionFilter", m, expression="meanOfFinites(a)", output_layer="o")
    np.testing.assert_allclose(out["o"], np.nanmean(m["a"]), rtol=1e-5)


def _window_ref(z: np.ndarray, i: int, j: int, k: int, mode: str):
    """grid_map's SlidingWindowIterator::getData for one cell (None: not visited)."""
    n0, n1 = z.shape
    m = (k - 1) // 2
    top, left = i - m, j - m
    inside = top >= 0 and left >= 0 and i + m < n0 and j + m < n1
    if mode == "inside" and not inside:
        return None
    r0, r1 = max(top, 0), min(i + m, n0 - 1)
    c0, c1 = max(left, 0), min(j + m, n1 - 1)
    block = z[r0 : r1 + 1, c0 : c1 + 1]
    if mode in ("inside", "crop"):
        return block
    finite = block[np.isfinite(block)]
    fill = finite.mean() if (mode == "mean" and finite.size) else np.nan
    window = np.full((k, k), fill)
    window[r0 - top : r0 - top + block.shape[0], c0 - left : c0 - left + block.shape[1]] = block
    return window


def _per_window_ref(z, expression, k, mode):
    """The expression evaluated window by window with the plain reference windows."""
    single = Expression(expression)
    expected = np.full(z.shape, np.nan)
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            window = _window_ref(z, i, j, k, mode)
            if window is not None:
                expected[i, j] = single.evaluate({"e": window})[0, 0]
    return expected


@moved_or_not
@pytest.mark.parametrize("mode", ["inside", "crop", "empty", "mean"])
@pytest.mark.parametrize(
    "expression",
    [
        "meanOfFinites(e)",
        "sqrt(sumOfFinites(square(e - meanOfFinites(e))) ./ numberOfFinites(e))",
        "sumOfFinites([0,1,0;1,-4,1;0,1,0] .* e)",
    ],
)
def test_sliding_window_matches_per_window_loop(moved, mode, expression):
    m = make_map(moved, layers=("e",))
    if "[" in expression and mode in ("inside", "crop"):
        expression = "sumOfFinites(e) - 4 * minOfFinites(e)"  # a 3x3 kernel needs full windows
    out = run(
        "SlidingWindowMathExpressionFilter",
        m,
        input_layer="e",
        output_layer="o",
        expression=expression,
        window_size=3,
        edge_handling=mode,
        compute_empty_cells=True,
    )
    expected = _per_window_ref(m.get_unwrapped("e").astype(float), expression, 3, mode)
    assert_layer(out.get_unwrapped("o"), expected, atol=1e-5)


def test_sliding_window_mean_by_hand_and_empty_cells():
    m = make_map(False, layers=("e",))
    z = m.get_unwrapped("e").astype(float)
    out = run(
        "SlidingWindowMathExpressionFilter",
        m,
        input_layer="e",
        output_layer="o",
        expression="meanOfFinites(e)",
        window_length=0.5,
        edge_handling="crop",
        compute_empty_cells=False,
    )
    got = out.get_unwrapped("o")
    # window_length 0.5 m at 0.1 m: 5 cells; cell (4, 4) has a full window.
    block = z[2:7, 2:7]
    if np.isfinite(z[4, 4]):
        np.testing.assert_allclose(got[4, 4], np.nanmean(block), rtol=1e-5)
    assert np.isnan(got[~np.isfinite(z)]).all()


def test_sliding_window_rejects_non_scalar_result_and_other_layers():
    m = make_map(False, layers=("e",))
    with pytest.raises(FilterError, match=r"under_test.*scalar per window.*timestamp 123"):
        run(
            "SlidingWindowMathExpressionFilter",
            m,
            input_layer="e",
            output_layer="o",
            expression="e .* 2",
            edge_handling="crop",
        )
    with pytest.raises(FilterError, match="only the input layer"):
        run(
            "SlidingWindowMathExpressionFilter",
            m,
            input_layer="e",
            output_layer="o",
            expression="meanOfFinites(f)",
            edge_handling="crop",
        )


# ---------------------------------------------------------------------------------------
# layer bookkeeping


def test_duplication_deletion_basic_layers_buffer_normalizer():
    m = make_map(True, layers=("a", "b"))
    m.set_basic_layers(["a"])
    dup = run("DuplicationFilter", m, input_layer="a", output_layer="c")
    np.testing.assert_array_equal(dup["c"], m["a"])
    assert dup.layers == ["a", "b", "c"]
    deleted = run("DeletionFilter", dup, layers=["a", "missing"])
    assert deleted.layers == ["b", "c"]
    assert deleted.basic_layers == []
    basic = run("SetBasicLayersFilter", dup, layers=["b", "missing"])
    assert basic.basic_layers == ["b"]
    normalized = run("BufferNormalizerFilter", m)
    assert normalized.is_default_start_index()
    np.testing.assert_array_equal(normalized["a"], m.get_unwrapped("a"))


def test_mock_filter_waits(monkeypatch):
    import time

    slept = []
    monkeypatch.setattr(time, "sleep", slept.append)
    m = make_map(False)
    out = run("MockFilter", m, processing_time=20, print_name=True)
    assert slept == [0.02]
    np.testing.assert_array_equal(out["elevation"], m["elevation"])


# ---------------------------------------------------------------------------------------
# inpaint, traversability, signed distance


@moved_or_not
def test_inpaint_keeps_known_cells_and_fills_smoothly(moved):
    m = GridMap(["elevation"])
    m.set_geometry((3.0, 2.0), 0.05)
    if moved:
        m.move((0.42, 0.31))
    x, y = m.cell_positions()
    ramp = 0.2 * x + 0.1 * y
    z = ramp.copy()
    hole = (np.abs(x - 0.3) < 0.2) & (np.abs(y - 0.2) < 0.15)
    z[hole] = np.nan
    m.add("elevation", z)
    out = run(
        "gridMapCv/InpaintFilter", m, input_layer="elevation", output_layer="filled", radius=0.1
    )
    filled = out["filled"]
    assert np.isfinite(filled).all()
    np.testing.assert_array_equal(filled[~hole], m["elevation"][~hole])
    # Navier-Stokes on a linear ramp stays close to the ramp (far better than 8-bit steps).
    assert np.abs(filled[hole] - ramp[hole]).max() < 0.02


def test_traversability_matches_loops():
    m = make_map(True, seed=8, holes=0.15)
    params = {
        "input_layer": "elevation",
        "output_layer": "t",
        "radius": 0.25,
        "step_radius": 0.15,
        "critical_slope": 0.6,
        "critical_step_height": 0.3,
        "critical_roughness": 0.1,
    }
    out = run("TraversabilityFilter", m, **params)
    z = m["elevation"]
    expected = np.full(z.shape, np.nan)
    for idx, centre in cells(m):
        if not math.isfinite(z[idx]):
            continue
        pts = np.array(
            [(p[0], p[1], z[k]) for k, p in in_circle(m, centre, 0.25) if math.isfinite(z[k])]
        )
        if len(pts) < 3:
            continue
        w, v = np.linalg.eigh(np.cov(pts.T, bias=True))
        slope = math.acos(min(abs(v[2, 0]), 1.0))
        rough = math.sqrt(max(w[0], 0.0))
        near = [z[k] for k, _ in in_circle(m, centre, 0.15) if math.isfinite(z[k])]
        step = max(near) - min(near)
        terms = [1 - slope / 0.6, 1 - step / 0.3, 1 - rough / 0.1]
        expected[idx] = 0.0 if min(terms) <= 0 else min(max(sum(terms) / 3, 0.0), 1.0)
    assert_layer(out["t"], expected, atol=1e-4)
    assert set(out.layers) >= {"slope", "step_height", "roughness"}


@moved_or_not
def test_signed_distance_matches_brute_force(moved):
    m = make_map(moved, seed=6, holes=0.1)
    out = run(
        "SignedDistanceFieldFilter", m, input_layer="elevation", output_layer="sdf", height=0.1
    )
    z = m["elevation"]
    occupied = np.isfinite(z) & (z >= 0.1)
    expected = np.empty(z.shape)
    for idx, p in cells(m):
        others = [q for k, q in cells(m) if occupied[k] != occupied[idx]]
        d = min(math.dist(p, q) for q in others)
        expected[idx] = -d if occupied[idx] else d
    np.testing.assert_allclose(out["sdf"], expected, atol=1e-5)


@moved_or_not
@pytest.mark.parametrize("mode", ["inside", "crop", "empty", "mean"])
def test_sliding_window_5x5_matches_per_window_loop(moved, mode):
    m = make_map(moved, layers=("e",), seed=12)
    expression = "sqrt(sumOfFinites(square(e - meanOfFinites(e))) ./ numberOfFinites(e)) + max(e)"
    out = run(
        "SlidingWindowMathExpressionFilter",
        m,
        input_layer="e",
        output_layer="o",
        expression=expression,
        window_length=0.45,
        edge_handling=mode,
    )
    # round(0.45 / 0.1) = 4 -> 5 cells
    expected = _per_window_ref(m.get_unwrapped("e").astype(float), expression, 5, mode)
    assert_layer(out.get_unwrapped("o"), expected, atol=1e-5)
