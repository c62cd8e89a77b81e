"""at_position / at_positions: hand-computed values, edges, the buffer seam, planes, fallbacks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridmap import GridMap

METHODS = ["nearest", "linear", "cubic_convolution", "cubic"]


def grid(n0=6, n1=5, r=0.25, position=(0.0, 0.0), layers=("z",)):
    m = GridMap(list(layers))
    m.set_geometry((n0 * r, n1 * r), r, position)
    return m


def fill(m, fn, layer="z"):
    x, y = m.cell_positions()
    m[layer][:] = fn(x, y)


def test_unknown_method_lists_valid_ones():
    m = grid()
    with pytest.raises(ValueError, match="nearest, linear, cubic_convolution, cubic"):
        m.at_position("z", (0.0, 0.0), "bilinear")
    with pytest.raises(ValueError, match="valid"):
        m.at_positions("z", [(0.0, 0.0)], "spline")


def test_outside_and_bad_input():
    m = grid()
    for method in METHODS:
        with pytest.raises(IndexError):
            m.at_position("z", (5.0, 0.0), method)
    with pytest.raises(KeyError):
        m.at_position("nope", (0.0, 0.0))
    with pytest.raises(ValueError, match="position"):
        m.at_position("z", (np.nan, 0.0), "linear")
    with pytest.raises(ValueError, match="positions"):
        m.at_positions("z", np.zeros((3, 3)))
    out = m.at_positions("z", [(5.0, 0.0), (np.nan, 0.0)], "linear")
    assert np.isnan(out).all()


def test_nearest_hand_computed():
    m = grid(2, 2, 1.0)  # cells centred at (±0.5, ±0.5); unwrapped (0, 0) at (0.5, 0.5)
    m["z"][:] = [[1.0, 2.0], [3.0, 4.0]]
    assert m.at_position("z", (0.9, 0.1)) == 1.0
    assert m.at_position("z", (0.9, -0.1)) == 2.0
    assert m.at_position("z", (-0.2, 0.7)) == 3.0
    assert m.at_position("z", (1.0, 1.0)) == 1.0  # max edges belong to the map


def test_linear_hand_computed():
    m = grid(3, 3, 1.0)  # centres x, y ∈ {1, 0, −1}; unwrapped i ↔ x = 1 − i
    m["z"][:] = np.arange(9, dtype=float).reshape(3, 3)  # z = 3i + j
    # (0.25, −0.5): between x = 1 (i = 0) and x = 0 (i = 1) at 3/4 towards i = 1 → i = 0.75;
    # between y = 0 (j = 1) and y = −1 (j = 2) halfway → j = 1.5; z = 3·0.75 + 1.5 = 3.75
    assert m.at_position("z", (0.25, -0.5), "linear") == pytest.approx(3.75)
    # exactly at a cell centre: that cell's value
    assert m.at_position("z", (0.0, 0.0), "linear") == 4.0
    # non-linear data: bilinear of the four corners
    m["z"][:] = [[0.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 0.0]]
    assert m.at_position("z", (0.5, 0.5), "linear") == pytest.approx(1.0)
    assert m.at_position("z", (0.25, 0.0), "linear") == pytest.approx(3.0)


def test_linear_falls_back_to_nearest_at_edges():
    m = grid(3, 3, 1.0)
    m["z"][:] = np.arange(9, dtype=float).reshape(3, 3)
    # Beyond the outermost cell centres the 2×2 block leaves the map → nearest cell.
    assert m.at_position("z", (1.4, 0.3), "linear") == m.at("z", (0, 1))
    assert m.at_position("z", (-1.3, -1.4), "linear") == m.at("z", (2, 2))
    assert m.at_position("z", (0.5, 1.2), "linear") == m.at(
        "z", (1, 0)
    )  # x = 0.5: max edge of i = 1
    # y beyond the +y centres, x between centres: also nearest (grid_map needs the whole block)
    assert m.at_position("z", (0.6, 1.2), "linear") == m.at("z", (0, 0))


def test_linear_nan_corner_gives_nan():
    m = grid(3, 3, 1.0)
    m["z"][:] = 1.0
    m["z"][1, 1] = np.nan
    assert np.isnan(m.at_position("z", (0.6, 0.6), "linear"))
    assert m.at_position("z", (0.6, 0.6), "nearest") == 1.0


def test_cubic_convolution_edge_hand_computed():
    # z = unwrapped index i, constant along y. At the +x edge (x = max) the stencil t = −1, 0, 1, 2
    # reads cells i = 1, 0, 0, 0 (clamped, not wrapped): Keys at t = 0.5 gives
    # p0 + (p0 − p−1)/16 = 0 − 1/16.
    for start in [(0, 0), (2, 3)]:
        m = grid(6, 5, 0.25)
        m.set_start_index(start)
        m.set_unwrapped("z", np.repeat(np.arange(6.0)[:, None], 5, axis=1))
        x_edge = m.position[0] + m.length[0] / 2
        value = m.at_position("z", (x_edge, 0.1), "cubic_convolution")
        assert value == pytest.approx(-1 / 16)
        # Hermite at the edge: corners clamp to the same cell, slopes −1/2 at both → 0 at t = ½
        assert m.at_position("z", (x_edge, 0.1), "cubic") == pytest.approx(0.0, abs=1e-7)
        assert m.at_position("z", (x_edge, 0.1), "linear") == 0.0  # nearest fallback


def test_cubic_falls_back_to_linear_on_nan():
    m = grid(8, 8, 0.25)
    fill(m, lambda x, y: x**2 + y)  # quadratic: cubic convolution is exact, linear is not
    p = (0.1, 0.05)
    exact = p[0] ** 2 + p[1]
    assert m.at_position("z", p, "cubic_convolution") == pytest.approx(exact, abs=1e-6)
    linear = m.at_position("z", p, "linear")
    assert abs(linear - exact) > 1e-3
    # NaN in both cubic stencils but outside the 2×2 block (centres x = ±0.125): the cell
    # centred at x = 0.375 → cubic → linear
    k = m.get_index((0.4, p[1]))
    m["z"][tuple(k)] = np.nan
    assert m.at_position("z", p, "cubic_convolution") == pytest.approx(linear)
    assert m.at_position("z", p, "cubic") == pytest.approx(linear)


@settings(max_examples=30, deadline=None)
@given(
    st.floats(-2, 2),
    st.floats(-2, 2),
    st.floats(-5, 5),
    st.integers(-9, 9),
    st.integers(-9, 9),
    st.integers(0, 10_000),
)
def test_plane_reproduced_away_from_edges_on_moved_map(a, b, c, di, dj, seed):  # noqa: PLR0917
    m = grid(12, 10, 0.25, position=(0.3, -0.2))
    m.move((0.3 + di * 0.25, -0.2 + dj * 0.25))
    fill(m, lambda x, y: a * x + b * y + c)
    rng = np.random.default_rng(seed)
    # at least two cells from every edge
    lo = m.position - m.length / 2 + 2 * 0.25
    hi = m.position + m.length / 2 - 2 * 0.25
    pts = rng.uniform(lo, hi, (200, 2))
    expected = a * pts[:, 0] + b * pts[:, 1] + c
    tol = 1e-5 * (1 + abs(a) + abs(b) + abs(c) + 4)
    for method in ("linear", "cubic_convolution", "cubic"):
        got = m.at_positions("z", pts, method)
        assert np.abs(got - expected).max() < tol, method


@settings(max_examples=25, deadline=None)
@given(st.integers(-7, 7), st.integers(-7, 7), st.integers(0, 10_000))
def test_moved_map_equals_unmoved_map(di, dj, seed):
    # The same data at the same positions gives the same values whatever the start index,
    # including at the edges and across the buffer seam.
    def f(x, y):
        return np.sin(3 * x) + np.cos(2 * y) + x * y

    moved = grid(9, 7, 0.25, position=(0.0, 0.0))
    moved.move((di * 0.25, dj * 0.25))
    fill(moved, f)
    plain = grid(9, 7, 0.25, position=tuple(moved.position))
    fill(plain, f)
    assert plain.is_default_start_index()
    rng = np.random.default_rng(seed)
    half = moved.length / 2
    pts = rng.uniform(moved.position - half * 0.999, moved.position + half * 0.999, (300, 2))
    for method in METHODS:
        a = moved.at_positions("z", pts, method)
        b = plain.at_positions("z", pts, method)
        assert np.array_equal(a, b), method


@settings(max_examples=20, deadline=None)
@given(st.integers(-5, 5), st.integers(-5, 5), st.integers(0, 10_000))
def test_vectorized_equals_scalar(di, dj, seed):
    m = grid(7, 6, 0.25)
    m.move((di * 0.25, dj * 0.25))
    rng = np.random.default_rng(seed)
    m["z"][:] = rng.normal(size=m.size)
    m["z"][rng.random(m.size) < 0.05] = np.nan
    pts = rng.uniform(m.position - m.length / 2, m.position + m.length / 2, (40, 2))
    for method in METHODS:
        vec = m.at_positions("z", pts, method)
        for p, v in zip(pts, vec, strict=True):
            if not m.is_inside(p):
                assert np.isnan(v)
                continue
            s = m.at_position("z", p, method)
            if np.isnan(s):
                assert np.isnan(v), method
            else:  # the vectorized sums may round differently: one float32 ulp
                assert v == pytest.approx(s, rel=3e-7, abs=1e-30), method


def test_cubic_methods_interpolate_smooth_data():
    m = grid(40, 40, 0.05)
    fill(m, lambda x, y: np.sin(2 * x) * np.cos(y))
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.8, 0.8, (500, 2))
    exact = np.sin(2 * pts[:, 0]) * np.cos(pts[:, 1])
    err = {k: np.abs(m.at_positions("z", pts, k) - exact).max() for k in METHODS}
    assert err["cubic_convolution"] < err["linear"] < err["nearest"]
    assert err["cubic"] < err["linear"]
    assert err["cubic_convolution"] < 1e-3


@pytest.mark.parametrize("moved", [False, True])
def test_vectorized_linear_at_cell_centres_and_corners_with_nan(moved):
    # Positions at (and within rounding of) cell centres and corners, next to NaN cells: the
    # vectorized fast path must pick grid_map's block (NaN · 0 is NaN) exactly as the scalar form.
    rng = np.random.default_rng(3)
    m = grid(60, 40, 0.05, position=(0.2, 0.1))
    if moved:
        m.move((0.57, -0.33))
    m["z"][:] = rng.random(tuple(m.size))
    m["z"][rng.random(tuple(m.size)) < 0.2] = np.nan
    x, y = m.cell_positions()
    centres = np.column_stack([x.ravel(), y.ravel()])
    pts = np.concatenate([centres, centres + 0.025, centres * (1 + 1e-15), centres - 1e-16])
    pts = pts[[m.is_inside(p) for p in pts]]
    vec = m.at_positions("z", pts, "linear")
    ref = np.array([m.at_position("z", p, "linear") for p in pts], dtype=np.float32)
    assert np.array_equal(np.isnan(vec), np.isnan(ref))
    finite = ~np.isnan(ref)
    assert np.allclose(vec[finite], ref[finite], rtol=3e-7, atol=0)
