"""gridmap.geometry against hand-computed values and properties of grid_map's conventions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridmap import geometry as g
from gridmap.geometry import BufferRegion, Quadrant

# Map used in several hand computations: length (3, 2), centre (−1, −2), resolution 1, size (3, 2).
# x ∈ (−2.5, 0.5], y ∈ (−3, −1]; cell (0, 0) (unwrapped) is centred at (0, −1.5).
L, P, R, N = (3.0, 2.0), (-1.0, -2.0), 1.0, (3, 2)


@pytest.mark.parametrize(
    ("index", "expected"),
    [((0, 0), (0.0, -1.5)), ((1, 0), (-1.0, -1.5)), ((2, 1), (-2.0, -2.5)), ((0, 1), (0.0, -2.5))],
)
def test_position_from_index_default_start(index, expected):
    assert np.array_equal(g.get_position_from_index(index, L, P, R, N), expected)


def test_position_from_index_with_start_index():
    # Start index (1, 1): buffer (1, 1) holds unwrapped (0, 0), buffer (0, 0) unwrapped (2, 1).
    assert np.array_equal(g.get_position_from_index((1, 1), L, P, R, N, (1, 1)), (0.0, -1.5))
    assert np.array_equal(g.get_position_from_index((0, 0), L, P, R, N, (1, 1)), (-2.0, -2.5))
    assert np.array_equal(g.get_position_from_index((2, 1), L, P, R, N, (1, 1)), (-1.0, -1.5))


@pytest.mark.parametrize("index", [(-1, 0), (3, 0), (0, 2), (0, -1)])
def test_position_from_index_out_of_range(index):
    assert g.get_position_from_index(index, L, P, R, N) is None


@pytest.mark.parametrize(
    ("position", "expected"),
    [
        ((0.5, -1.0), (0, 0)),  # both max edges are inside
        ((0.0, -1.5), (0, 0)),
        ((-0.5, -2.0), (1, 1)),  # a cell's max edges belong to it: cell 1 is x ∈ (−1.5, −0.5]
        ((-0.50001, -2.00001), (1, 1)),
        ((-2.49999, -2.99999), (2, 1)),
        ((-1.7, -1.2), (2, 0)),
    ],
)
def test_index_from_position(position, expected):
    # Cell i covers x ∈ (0.5 − (i+1), 0.5 − i], cell j covers y ∈ (−1 − (j+1), −1 − j].
    got = g.get_index_from_position(position, L, P, R, N)
    assert np.array_equal(got, expected)


@pytest.mark.parametrize("position", [(-2.5, -2.0), (0.0, -3.0), (0.50001, -2.0), (0.0, -0.99)])
def test_index_from_position_outside(position):
    # The min edges (x = −2.5, y = −3) are outside; anything beyond the max edges too.
    assert g.get_index_from_position(position, L, P, R, N) is None
    assert not g.check_if_position_within_map(position, L, P)


def test_index_from_position_with_start_index():
    assert np.array_equal(g.get_index_from_position((0.0, -1.5), L, P, R, N, (1, 1)), (1, 1))
    assert np.array_equal(g.get_index_from_position((-2.0, -2.5), L, P, R, N, (1, 1)), (0, 0))


def test_nan_position_is_value_error():
    with pytest.raises(ValueError, match="position"):
        g.get_index_from_position((np.nan, 0.0), L, P, R, N)
    with pytest.raises(ValueError, match="position"):
        g.check_if_position_within_map((0.0, np.nan), L, P)


@pytest.mark.parametrize("resolution", [0.0, -0.1, np.nan, np.inf])
def test_bad_resolution(resolution):
    with pytest.raises(ValueError, match="resolution"):
        g.get_index_from_position((0.0, 0.0), L, P, resolution, N)


def test_bad_length_and_shapes():
    with pytest.raises(ValueError, match="map_length"):
        g.get_index_from_position((0.0, 0.0), (0.0, 1.0), P, R, N)
    with pytest.raises(ValueError, match="position"):
        g.get_index_from_position((0.0, 0.0, 0.0), L, P, R, N)
    with pytest.raises(ValueError, match="index"):
        g.get_position_from_index((0.5, 0), L, P, R, N)
    with pytest.raises(ValueError, match="positions"):
        g.get_indices_from_positions(np.zeros((3, 3)), L, P, R, N)


def test_index_shift_rounds_half_away_from_zero():
    assert np.array_equal(g.get_index_shift_from_position_shift((0.05, -0.05), 0.1), (-1, 1))
    assert np.array_equal(g.get_index_shift_from_position_shift((0.375, -0.625), 0.25), (-2, 3))
    assert np.array_equal(g.get_index_shift_from_position_shift((0.04, 0.0), 0.1), (0, 0))
    assert np.array_equal(g.get_index_shift_from_position_shift((0.14, -0.26), 0.1), (-1, 3))


def test_position_shift_from_index_shift():
    assert np.allclose(g.get_position_shift_from_index_shift((-1, 2), 0.1), (0.1, -0.2))


def test_index_range_helpers():
    assert g.check_if_index_in_range((0, 0), (3, 2))
    assert g.check_if_index_in_range((2, 1), (3, 2))
    assert not g.check_if_index_in_range((3, 1), (3, 2))
    assert not g.check_if_index_in_range((0, -1), (3, 2))
    assert g.bound_index_to_range(-4, 3) == 0
    assert g.bound_index_to_range(7, 3) == 2
    assert g.bound_index_to_range(1, 3) == 1
    assert np.array_equal(g.bound_index_to_range((-1, 5), (3, 2)), (0, 1))


@pytest.mark.parametrize(
    ("index", "size", "expected"),
    [(-3, 3, 0), (-6, 3, 0), (-1, 3, 2), (-4, 3, 2), (3, 3, 0), (7, 3, 1), (0, 3, 0)],
)
def test_wrap_index_to_range(index, size, expected):
    # Negative multiples of the size wrap to 0 (a grid_map version returned `size` here).
    assert g.wrap_index_to_range(index, size) == expected


def test_wrap_index_pair():
    assert np.array_equal(g.wrap_index_to_range((-2, 4), (2, 3)), (0, 1))


def test_bound_position_to_range():
    # Map x ∈ (−2.5, 0.5], y ∈ (−3, −1]; positions beyond an edge land just inside it.
    out = g.bound_position_to_range((5.0, -10.0), L, P)
    assert out[0] == pytest.approx(0.5, abs=1e-12)
    assert out[0] < 0.5
    assert out[1] == pytest.approx(-3.0, abs=1e-12)
    assert g.check_if_position_within_map(out, L, P)
    inside = g.bound_position_to_range((0.25, -2.0), L, P)
    assert np.array_equal(inside, (0.25, -2.0))


def test_linear_index_roundtrip():
    assert g.get_linear_index_from_index((1, 2), (3, 4)) == 7  # column-major: 2·3 + 1
    assert g.get_linear_index_from_index((1, 2), (3, 4), row_major=True) == 6  # 1·4 + 2
    assert np.array_equal(g.get_index_from_linear_index(7, (3, 4)), (1, 2))
    assert np.array_equal(g.get_index_from_linear_index(6, (3, 4), row_major=True), (1, 2))


def test_buffer_index_conversions():
    assert np.array_equal(g.get_index_from_buffer_index((0, 0), (3, 2), (1, 1)), (2, 1))
    assert np.array_equal(g.get_buffer_index_from_index((2, 1), (3, 2), (1, 1)), (0, 0))
    assert np.array_equal(
        g.get_submap_size_from_corner_indices((2, 1), (0, 0), (3, 2), (2, 1)), (2, 2)
    )


def test_position_of_data_structure_origin():
    assert np.array_equal(g.get_position_of_data_structure_origin(P, L), (0.5, -1.0))


# ---------------------------------------------------------------------------------------------
# submap information and buffer regions


def test_submap_information_hand_computed():
    # Map 10×10 cells at 1 m centred at 0: cell i covers x ∈ (4 − i, 5 − i]. Request a 3×3 m
    # submap at (0.5, 0.5): top-left corner x = 2 is the max edge of cell 3, bottom-right x = −1
    # that of cell 6 → 4 cells from x = 2 down to −2, centred at 0; 0.5 lies in its cell 1.
    info = g.get_submap_information((0.5, 0.5), (3.0, 3.0), (10.0, 10.0), (0.0, 0.0), 1.0, (10, 10))
    assert info is not None
    assert np.array_equal(info.top_left_index, (3, 3))
    assert np.array_equal(info.size, (4, 4))
    assert np.array_equal(info.length, (4.0, 4.0))
    assert np.array_equal(info.position, (0.0, 0.0))
    assert np.array_equal(info.requested_index_in_submap, (1, 1))


def test_submap_information_clipped_and_outside():
    info = g.get_submap_information((4.5, 0.0), (4.0, 1.0), (10.0, 10.0), (0.0, 0.0), 1.0, (10, 10))
    assert info is not None
    # x from 6.5 (clipped to 5 − ε → index 0) to 2.5 (index 2): 3 cells; y: 0.5 → 4, −0.5 → 5.
    assert np.array_equal(info.top_left_index, (0, 4))
    assert np.array_equal(info.size, (3, 2))
    assert np.array_equal(info.position, (3.5, 0.0))
    # The requested centre outside the map: grid_map fails.
    outside = g.get_submap_information((7.0, 0.0), (1.0, 1.0), (10.0, 10.0), (0, 0), 1.0, (10, 10))
    assert outside is None


def test_buffer_regions_single_and_split():
    assert g.get_buffer_regions_for_submap((1, 1), (2, 2), (5, 5), (0, 0)) == [
        BufferRegion((1, 1), (2, 2), Quadrant.TOP_LEFT)
    ]
    # Start index (3, 3): a 3×3 submap starting at buffer (4, 4) wraps on both axes.
    regions = g.get_buffer_regions_for_submap((4, 4), (3, 3), (5, 5), (3, 3))
    assert regions == [
        BufferRegion((4, 4), (1, 1), Quadrant.TOP_LEFT),
        BufferRegion((4, 0), (1, 2), Quadrant.TOP_RIGHT),
        BufferRegion((0, 4), (2, 1), Quadrant.BOTTOM_LEFT),
        BufferRegion((0, 0), (2, 2), Quadrant.BOTTOM_RIGHT),
    ]
    # In the bottom-right quadrant, no wrap.
    assert g.get_buffer_regions_for_submap((0, 1), (2, 2), (5, 5), (3, 3)) == [
        BufferRegion((0, 1), (2, 2), Quadrant.BOTTOM_RIGHT)
    ]
    # Does not fit: unwrapped start 3 + 3 > 5.
    assert g.get_buffer_regions_for_submap((1, 1), (3, 3), (5, 5), (3, 3)) is None


# ---------------------------------------------------------------------------------------------
# properties

maps = st.tuples(
    st.integers(1, 40),
    st.integers(1, 40),
    st.sampled_from([0.01, 0.05, 0.1, 0.3, 1.0, 0.07]),
    st.floats(-100, 100),
    st.floats(-100, 100),
)


@settings(max_examples=150, deadline=None)
@given(maps, st.data())
def test_index_position_index_identity(mapdef, data):
    n0, n1, r, cx, cy = mapdef
    length = (n0 * r, n1 * r)
    start = (data.draw(st.integers(0, n0 - 1)), data.draw(st.integers(0, n1 - 1)))
    i, j = data.draw(st.integers(0, n0 - 1)), data.draw(st.integers(0, n1 - 1))
    pos = g.get_position_from_index((i, j), length, (cx, cy), r, (n0, n1), start)
    assert pos is not None
    back = g.get_index_from_position(pos, length, (cx, cy), r, (n0, n1), start)
    assert back is not None
    assert tuple(back) == (i, j)


@settings(max_examples=100, deadline=None)
@given(maps, st.data())
def test_vectorized_equals_scalar(mapdef, data):
    n0, n1, r, cx, cy = mapdef
    length = (n0 * r, n1 * r)
    start = (data.draw(st.integers(0, n0 - 1)), data.draw(st.integers(0, n1 - 1)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    pts = np.column_stack(
        [
            cx + rng.uniform(-0.7, 0.7, 60) * length[0],
            cy + rng.uniform(-0.7, 0.7, 60) * length[1],
        ]
    )
    # Exactly on the edges and corners too.
    pts[:4] = [
        (cx + length[0] / 2, cy + length[1] / 2),
        (cx - length[0] / 2, cy),
        (cx, cy - length[1] / 2),
        (cx + length[0] / 2, cy - length[1] / 2),
    ]
    idx, inside = g.get_indices_from_positions(pts, length, (cx, cy), r, (n0, n1), start)
    for p, row, ok in zip(pts, idx, inside, strict=True):
        scalar = g.get_index_from_position(p, length, (cx, cy), r, (n0, n1), start)
        assert ok == (scalar is not None)
        assert ok == g.check_if_position_within_map(p, length, (cx, cy))
        if ok:
            assert tuple(row) == tuple(scalar)
        else:
            assert tuple(row) == (-1, -1)
    cells = np.column_stack([rng.integers(0, n0, 20), rng.integers(0, n1, 20)])
    vec = g.get_positions_from_indices(cells, length, (cx, cy), r, (n0, n1), start)
    for c, v in zip(cells, vec, strict=True):
        assert np.array_equal(v, g.get_position_from_index(c, length, (cx, cy), r, (n0, n1), start))


def test_vectorized_nan_positions_are_outside():
    idx, inside = g.get_indices_from_positions([(np.nan, 0.0), (0.0, -1.5)], L, P, R, N)
    assert inside.tolist() == [False, True]
    assert idx.tolist() == [[-1, -1], [0, 0]]


def test_vectorized_indices_out_of_range():
    with pytest.raises(IndexError):
        g.get_positions_from_indices([(3, 0)], L, P, R, N)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 9), st.integers(1, 9), st.integers(0, 10_000))
def test_vectorized_index_helpers_equal_scalar(n0, n1, seed):
    rng = np.random.default_rng(seed)
    idx = rng.integers(-25, 25, (30, 2))
    size = (n0, n1)
    assert g.check_if_index_in_range(idx, size).tolist() == [
        g.check_if_index_in_range(k, size) for k in idx
    ]
    assert g.bound_index_to_range(idx, size).tolist() == [
        g.bound_index_to_range(k, size).tolist() for k in idx
    ]
    assert g.wrap_index_to_range(idx, size).tolist() == [
        g.wrap_index_to_range(k, size).tolist() for k in idx
    ]
    assert g.wrap_index_to_range(idx[:, 0], n0).tolist() == [
        g.wrap_index_to_range(int(k), n0) for k in idx[:, 0]
    ]
    assert g.bound_index_to_range(idx[:, 0], n0).tolist() == [
        g.bound_index_to_range(int(k), n0) for k in idx[:, 0]
    ]
    cells = g.wrap_index_to_range(idx, size)
    for row_major in (False, True):
        linear = g.get_linear_index_from_index(cells, size, row_major)
        assert linear.tolist() == [g.get_linear_index_from_index(k, size, row_major) for k in cells]
        assert np.array_equal(g.get_index_from_linear_index(linear, size, row_major), cells)
    pts = rng.uniform(-3, 3, (30, 2))
    pts[0] = (n0 * 0.25, n1 * 0.25)  # the max corner: inside
    length = (n0 * 0.5, n1 * 0.5)
    assert g.check_if_position_within_map(pts, length, (0.0, 0.0)).tolist() == [
        g.check_if_position_within_map(p, length, (0.0, 0.0)) for p in pts
    ]
