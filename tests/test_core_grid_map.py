"""GridMap: geometry, layers, cell access, the circular buffer and move, against hand values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridmap import BufferRegion, GridMap, Quadrant


def make_map(length=(0.5, 0.4), resolution=0.1, position=(0.0, 0.0), layers=("a",)):
    m = GridMap(list(layers))
    m.set_geometry(length, resolution, position)
    return m


# ---------------------------------------------------------------------------------------------
# geometry


def test_set_geometry_rounds_half_away_from_zero():
    m = make_map((0.45, 0.25), 0.1)
    assert m.size.tolist() == [5, 3]  # 4.5 → 5 and 2.5 → 3 (Python's round gives 4 and 2)
    assert m.length.tolist() == [5 * 0.1, 3 * 0.1]
    assert m.resolution == 0.1


def test_set_geometry_resets_and_fills_nan():
    m = make_map()
    m["a"][:] = 1.0
    m.move((0.1, 0.1))
    m.set_geometry((0.3, 0.3), 0.1, (1.0, 2.0))
    assert m.size.tolist() == [3, 3]
    assert m.start_index.tolist() == [0, 0]
    assert m.position.tolist() == [1.0, 2.0]
    assert np.isnan(m["a"]).all()
    assert m["a"].dtype == np.float32
    assert m["a"].shape == (3, 3)


@pytest.mark.parametrize(
    ("length", "resolution", "position", "word"),
    [
        ((0.0, 1.0), 0.1, (0, 0), "length"),
        ((-1.0, 1.0), 0.1, (0, 0), "length"),
        ((1.0, 1.0), 0.0, (0, 0), "resolution"),
        ((1.0, 1.0), -0.1, (0, 0), "resolution"),
        ((1.0, 1.0), 0.1, (np.nan, 0), "position"),
        ((1.0,), 0.1, (0, 0), "length"),
        ((0.04, 1.0), 0.1, (0, 0), "length"),
    ],
)
def test_set_geometry_bad_input(length, resolution, position, word):
    with pytest.raises(ValueError, match=word):
        GridMap(["a"]).set_geometry(length, resolution, position)


def test_frame_id_and_timestamp():
    m = make_map()
    assert m.frame_id == ""
    assert m.timestamp == 0
    m.frame_id = "odom"
    m.timestamp = 1_700_000_000_123_456_789
    assert m.frame_id == "odom"
    assert m.timestamp == 1_700_000_000_123_456_789
    with pytest.raises(ValueError, match="timestamp"):
        m.timestamp = 1.5
    with pytest.raises(ValueError, match="frame_id"):
        m.frame_id = 3


# ---------------------------------------------------------------------------------------------
# layers


def test_layers_add_get_erase():
    m = make_map(layers=("a", "b"))
    assert m.layers == ["a", "b"]
    m.add("c", 2.0)
    assert m.layers == ["a", "b", "c"]
    assert (m["c"] == 2.0).all()
    view = m.get("a")
    m.add("a", np.arange(20).reshape(5, 4))  # replace keeps order and existing views
    assert m.layers == ["a", "b", "c"]
    assert view[1, 2] == 6.0
    assert m["a"].dtype == np.float32
    assert "a" in m
    assert m.exists("b")
    assert not m.exists("zz")
    m.set_basic_layers(["a", "b"])
    assert m.erase("a")
    assert not m.erase("a")
    assert m.layers == ["b", "c"]
    assert m.basic_layers == ["b"]


def test_get_unknown_layer_is_key_error():
    m = make_map()
    with pytest.raises(KeyError, match="nope"):
        m.get("nope")
    with pytest.raises(KeyError):
        m["nope"]
    with pytest.raises(KeyError):
        m.at("nope", (0, 0))
    with pytest.raises(KeyError):
        m.clear("nope")


def test_add_wrong_shape_is_value_error():
    m = make_map()
    with pytest.raises(ValueError, match="shape"):
        m.add("b", np.zeros((4, 5)))


def test_get_returns_writable_view():
    m = make_map()
    m["a"][2, 3] = 7.5
    assert m.at("a", (2, 3)) == 7.5
    assert m.get("a") is m["a"]


def test_is_valid_and_basic_layers():
    m = make_map(layers=("a", "b"))
    m["a"][0, 0] = 1.0
    assert not m.is_valid((0, 0))  # no basic layers → never valid
    assert m.is_valid((0, 0), "a")
    assert not m.is_valid((0, 0), ["a", "b"])
    m.set_basic_layers(["a"])
    assert m.is_valid((0, 0))
    assert not m.is_valid((1, 0))
    m["b"][0, 0] = np.inf
    assert not m.is_valid((0, 0), ["a", "b"])
    assert m.valid_mask().sum() == 1
    with pytest.raises(IndexError):
        m.is_valid((5, 0))


def test_clear_functions():
    m = make_map(layers=("a", "b", "c"))
    for name in m.layers:
        m[name][:] = 1.0
    m.set_basic_layers(["b"])
    m.clear("a")
    assert np.isnan(m["a"]).all()
    assert not np.isnan(m["b"]).any()
    m.clear_basic()
    assert np.isnan(m["b"]).all()
    assert not np.isnan(m["c"]).any()
    m.clear_all()
    assert np.isnan(m["c"]).all()


def test_copy_is_deep():
    m = make_map()
    m.frame_id, m.timestamp = "map", 5
    m.set_basic_layers(["a"])
    m.move((0.1, 0.0))
    c = m.copy()
    c["a"][0, 0] = 3.0
    assert np.isnan(m["a"][0, 0])
    assert c.frame_id == "map"
    assert c.timestamp == 5
    assert c.basic_layers == ["a"]
    assert c.start_index.tolist() == m.start_index.tolist()
    assert c.position.tolist() == m.position.tolist()


# ---------------------------------------------------------------------------------------------
# index / position


def test_get_index_and_position_hand_computed():
    # 5×4 cells at 0.25 centred at (1, 2): x ∈ (0.375, 1.625], y ∈ (1.5, 2.5] (binary-exact).
    m = make_map((1.25, 1.0), 0.25, (1.0, 2.0))
    assert m.get_position((0, 0)).tolist() == [1.5, 2.375]
    assert m.get_position((4, 3)).tolist() == [0.5, 1.625]
    assert m.get_index((1.625, 2.5)).tolist() == [0, 0]  # max edges inside
    assert m.get_index((0.375, 2.0)) is None  # min x edge outside
    assert m.get_index((1.0, 1.5)) is None  # min y edge outside
    assert m.get_index((0.376, 1.501)).tolist() == [4, 3]
    assert m.get_index((1.0, 2.0)).tolist() == [2, 2]  # y = 2.0 is the max-y edge of cell 2
    assert m.is_inside((1.625, 2.5))
    assert not m.is_inside((0.375, 2.2))
    assert m.get_position((5, 0)) is None
    assert m.get_position((0, -1)) is None
    m.set_start_index((3, 1))
    assert m.get_position((3, 1)).tolist() == [1.5, 2.375]
    assert m.get_position((2, 0)).tolist() == [0.5, 1.625]
    assert m.get_index((0.4, 1.6)).tolist() == [2, 0]


def test_get_index_bad_input():
    m = make_map()
    with pytest.raises(ValueError, match="position"):
        m.get_index((np.nan, 0.0))
    with pytest.raises(ValueError, match="position"):
        m.get_index((0.0,))
    with pytest.raises(ValueError, match="position"):
        m.is_inside("xy")
    with pytest.raises(IndexError):
        m.at("a", (5, 0))


def test_cell_positions_and_unwrapped():
    m = make_map((0.3, 0.2), 0.1)
    x, y = m.cell_positions()
    assert x.shape == (3, 2)
    assert np.allclose(x[:, 0], (0.1, 0.0, -0.1))
    assert np.allclose(y[0], (0.05, -0.05))
    m["a"][:] = np.arange(6).reshape(3, 2)
    m.move((0.1, 0.0))  # start index becomes (2, 0); buffer row 2 enters the map (+x side)
    assert m.start_index.tolist() == [2, 0]
    x, y = m.cell_positions()
    for i in range(3):
        for j in range(2):
            assert np.allclose((x[i, j], y[i, j]), m.get_position((i, j)))
    unwrapped = m.get_unwrapped("a")
    assert np.isnan(unwrapped[0]).all()
    assert unwrapped[1:].tolist() == [[0, 1], [2, 3]]
    m.set_unwrapped("a", np.array([[10, 11], [12, 13], [14, 15]]))
    assert m.at("a", (2, 0)) == 10  # buffer (2, 0) holds unwrapped (0, 0)
    assert m.at("a", (0, 1)) == 13
    assert m.get_unwrapped("a").tolist() == [[10, 11], [12, 13], [14, 15]]


# ---------------------------------------------------------------------------------------------
# move


def test_move_hand_computed_regions():
    m = make_map((0.5, 0.3), 0.1)  # 5×3
    m["a"][:] = 1.0
    regions = m.move((0.1, 0.05))  # x by one cell, y by half a cell → rounds to one cell
    assert regions == [
        BufferRegion((4, 0), (1, 3), Quadrant.UNDEFINED),
        BufferRegion((0, 2), (5, 1), Quadrant.UNDEFINED),
    ]
    assert m.start_index.tolist() == [4, 2]
    assert np.allclose(m.position, (0.1, 0.1))
    assert np.isnan(m["a"][4, :]).all()
    assert np.isnan(m["a"][:, 2]).all()
    assert np.isfinite(m["a"][:4, :2]).all()


def test_move_negative_and_wrapping_regions():
    m = make_map((0.5, 0.3), 0.1)
    m.set_start_index((1, 0))
    regions = m.move((-0.2, 0.0))  # two cells towards −x: start 1 → 3; rows 1, 2 enter
    assert regions == [BufferRegion((1, 0), (2, 3))]
    assert m.start_index.tolist() == [3, 0]
    regions = m.move((0.1, 0.0))  # three cells towards +x: start 3 → 0, rows 0..2 enter
    assert regions == [BufferRegion((0, 0), (3, 3))]
    assert m.start_index.tolist() == [0, 0]
    m.set_start_index((1, 1))
    regions = m.move((0.3, 0.0))  # two cells towards +x from start 1: rows 4 and 0 (wraps)
    assert regions == [BufferRegion((4, 0), (1, 3)), BufferRegion((0, 0), (1, 3))]
    assert m.start_index.tolist() == [4, 1]
    regions = m.move((0.3, 0.2))  # two cells towards +y from start 1: cols 2 and 0
    assert regions == [BufferRegion((0, 2), (5, 1)), BufferRegion((0, 0), (5, 1))]
    assert m.start_index.tolist() == [4, 2]


def test_move_whole_map_and_no_move():
    m = make_map((0.5, 0.3), 0.1)
    m["a"][:] = 1.0
    assert m.move((0.04, -0.049)) == []
    assert (m["a"] == 1.0).all()
    regions = m.move((1.0, 0.0))
    assert regions == [BufferRegion((0, 0), (5, 3))]
    assert np.isnan(m["a"]).all()
    assert np.allclose(m.position, (1.0, 0.0))


def test_move_does_not_copy_layers():
    m = make_map((0.5, 0.3), 0.1)
    arr = m["a"]
    m.move((0.2, -0.1))
    assert m["a"] is arr


def test_set_position_keeps_data():
    m = make_map()
    m["a"][:] = 4.0
    m.set_position((3.0, 4.0))
    assert m.position.tolist() == [3.0, 4.0]
    assert (m["a"] == 4.0).all()


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 12),
    st.integers(1, 12),
    st.integers(-14, 14),
    st.integers(-14, 14),
    st.integers(0, 11),
    st.integers(0, 11),
)
def test_move_and_back_keeps_exactly_the_overlap(n0, n1, di, dj, s0, s1):  # noqa: PLR0917
    r = 0.25  # exact in binary: positions stay exact
    m = GridMap(["a", "b"])
    m.set_geometry((n0 * r, n1 * r), r, (1.0, -2.0))
    m.set_start_index((s0 % n0, s1 % n1))
    rng = np.random.default_rng(n0 * 100 + n1)
    m["a"][:] = rng.random((n0, n1))
    m["b"][:] = -m["a"]
    before = m.copy()
    m.move((1.0 + di * r, -2.0 + dj * r))
    m.move((1.0, -2.0))
    assert m.position.tolist() == [1.0, -2.0]
    # A cell keeps its value iff it stayed inside the map all the time.
    x, y = before.cell_positions()
    keep = (np.abs(x - (1.0 + di * r)) < n0 * r / 2) & (np.abs(y - (-2.0 + dj * r)) < n1 * r / 2)
    keep = np.broadcast_to(keep, (n0, n1))
    pts = np.column_stack([x.ravel(), y.ravel()])
    idx, inside = m.get_indices(pts)
    assert inside.all()
    after = m["a"][idx[:, 0], idx[:, 1]].reshape(n0, n1)
    assert np.array_equal(after[keep], before["a"][keep])
    assert np.isnan(after[~keep]).all()
    after_b = m["b"][idx[:, 0], idx[:, 1]].reshape(n0, n1)
    assert np.isnan(after_b[~keep]).all()


def test_move_bad_input():
    m = make_map()
    with pytest.raises(ValueError, match="position"):
        m.move((math.nan, 0.0))
    with pytest.raises(ValueError, match="set_geometry"):
        GridMap(["a"]).move((1.0, 0.0))


# ---------------------------------------------------------------------------------------------
# vectorized access


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 15), st.integers(1, 15), st.integers(0, 14), st.integers(0, 14), st.data())
def test_get_indices_equals_get_index(n0, n1, s0, s1, data):
    m = GridMap(["a"])
    m.set_geometry((n0 * 0.1, n1 * 0.1), 0.1, (0.3, -0.7))
    m.set_start_index((s0 % n0, s1 % n1))
    rng = np.random.default_rng(data.draw(st.integers(0, 1000)))
    pts = rng.uniform(-2, 2, (50, 2))
    idx, inside = m.get_indices(pts)
    for p, row, ok in zip(pts, idx, inside, strict=True):
        single = m.get_index(p)
        assert ok == (single is not None) == m.is_inside(p)
        if ok:
            assert row.tolist() == single.tolist()
    cells = np.argwhere(np.ones((n0, n1), dtype=bool))
    positions = m.get_positions(cells)
    for c, p in zip(cells, positions, strict=True):
        assert p.tolist() == m.get_position(c).tolist()
    back, ok = m.get_indices(positions)
    assert ok.all()
    assert np.array_equal(back, cells)


def test_get_indices_bad_shapes():
    m = make_map()
    with pytest.raises(ValueError, match="positions"):
        m.get_indices(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="indices"):
        m.get_positions(np.zeros((4, 2)))
    with pytest.raises(IndexError):
        m.get_positions([(0, 4)])


# ---------------------------------------------------------------------------------------------
# start index


def test_set_start_index_and_convert_to_default():
    m = make_map((0.3, 0.2), 0.1)
    m["a"][:] = np.arange(6).reshape(3, 2)
    assert m.is_default_start_index()
    m.set_start_index((1, 1))
    assert not m.is_default_start_index()
    # buffer (1, 1) now holds unwrapped (0, 0): value 3; unwrapped order rolls by (−1, −1)
    assert m.get_unwrapped("a").tolist() == [[3, 2], [5, 4], [1, 0]]
    view = m["a"]
    m.convert_to_default_start_index()
    assert m.is_default_start_index()
    assert m["a"] is view
    assert m["a"].tolist() == [[3, 2], [5, 4], [1, 0]]
    with pytest.raises(ValueError, match="index"):
        m.set_start_index((3, 0))


# ---------------------------------------------------------------------------------------------
# submaps


def test_get_submap_hand_computed():
    # 4×4 cells at 1 m centred at 0: cell i covers x ∈ (1 − i, 2 − i].
    m = make_map((4.0, 4.0), 1.0)
    m["a"][:] = np.arange(16).reshape(4, 4)
    m.frame_id, m.timestamp = "map", 42
    m.set_basic_layers(["a"])
    sub = m.get_submap((0.5, -0.5), (1.5, 1.5))
    # corners (1.25, 0.25) → cell (0, 1); (−0.25, −1.25) → cell (2, 3)
    assert sub.size.tolist() == [3, 3]
    assert sub.position.tolist() == [0.5, -0.5]
    assert sub.length.tolist() == [3.0, 3.0]
    assert sub["a"].tolist() == [[1, 2, 3], [5, 6, 7], [9, 10, 11]]
    assert sub.is_default_start_index()
    assert (sub.frame_id, sub.timestamp, sub.basic_layers) == ("map", 42, ["a"])
    sub["a"][0, 0] = -1.0
    assert m["a"][0, 1] == 1.0  # deep copy


def test_get_submap_on_wrapped_map_hand_computed():
    m = make_map((4.0, 4.0), 1.0)
    m["a"][:] = np.arange(16).reshape(4, 4)
    m.move((1.0, 1.0))  # start index (3, 3); x ∈ (−1, 3]: row 3 / column 3 are new (NaN)
    m["a"][3, :] = 100 + np.arange(4)
    m["a"][:, 3] = 200 + np.arange(4)
    # corners x = 2 (max edge of unwrapped cell 1, which covers (1, 2]) and x = 0 (cell 3):
    # unwrapped 1..3 → buffer rows/cols 0..2, no wrap
    sub = m.get_submap((1.0, 1.0), (2.0, 2.0))
    assert sub["a"].tolist() == [[0, 1, 2], [4, 5, 6], [8, 9, 10]]
    # corners 3 → unwrapped 0, 1 → unwrapped 2: buffer rows/cols 3, 0, 1 (wraps on both axes)
    sub = m.get_submap((2.0, 2.0), (2.0, 2.0))
    assert sub["a"].tolist() == [[203, 100, 101], [200, 0, 1], [201, 4, 5]]
    # corners away from cell edges: (2.7, 2.7) → unwrapped 0, (1.3, 1.3) → unwrapped 1
    sub = m.get_submap((2.0, 2.0), (1.4, 1.4))
    assert sub["a"].tolist() == [[203, 100], [200, 0]]
    assert sub.position.tolist() == [2.0, 2.0]


def test_get_submap_failures():
    m = make_map((4.0, 4.0), 1.0)
    with pytest.raises(ValueError, match="submap"):
        m.get_submap((5.0, 0.0), (1.0, 1.0))  # centre outside the map
    with pytest.raises(ValueError, match="length"):
        m.get_submap((0.0, 0.0), (-1.0, 1.0))
    with pytest.raises(ValueError, match="position"):
        m.get_submap((np.nan, 0.0), (1.0, 1.0))


@settings(max_examples=60, deadline=None)
@given(
    st.integers(2, 14),
    st.integers(2, 14),
    st.tuples(st.integers(-20, 20), st.integers(-20, 20)),
    st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
    st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 2.0)),
)
def test_get_submap_equals_cells_read_one_by_one(n0, n1, shift, centre, length):
    r = 0.2
    m = GridMap(["a", "b"])
    m.set_geometry((n0 * r, n1 * r), r, (0.1, -0.3))
    m["a"][:] = np.arange(n0 * n1).reshape(n0, n1)
    m["b"][:] = 1.0
    m.move((0.1 + shift[0] * 0.1, -0.3 + shift[1] * 0.1))
    pos = (m.position[0] + centre[0] * m.length[0] / 3, m.position[1] + centre[1] * m.length[1] / 3)
    try:
        sub = m.get_submap(pos, length)
    except ValueError:
        # grid_map fails only when the rounded corners exclude the centre: it lies outside the
        # map or on a cell edge
        if not m.is_inside(pos):
            return
        frac = (np.asarray(pos) - m.position + m.length / 2) / r
        assert np.abs(frac - np.round(frac)).min() < 1e-6
        return
    assert sub.resolution == r
    assert (sub.size <= m.size).all()
    for i in range(sub.size[0]):
        for j in range(sub.size[1]):
            p = sub.get_position((i, j))
            k = m.get_index(p)
            assert k is not None
            for layer in ("a", "b"):
                assert np.array_equal(sub.at(layer, (i, j)), m.at(layer, k), equal_nan=True)
    # The submap covers the requested rectangle clipped to the map (up to rounding at its edges).
    top = np.minimum(np.asarray(pos) + np.asarray(length) / 2, m.position + m.length / 2)
    bottom = np.maximum(np.asarray(pos) - np.asarray(length) / 2, m.position - m.length / 2)
    assert (sub.position + sub.length / 2 >= top - 1e-9).all()
    assert (sub.position - sub.length / 2 <= bottom + 1e-9).all()


# ---------------------------------------------------------------------------------------------
# other cell queries


def test_get_position3_and_vector():
    m = make_map((1.25, 1.0), 0.25, (1.0, 2.0), layers=("h", "nx", "ny", "nz"))
    m["h"][1, 2] = 3.5
    assert m.get_position3("h", (1, 2)).tolist() == [1.25, 1.875, 3.5]
    assert m.get_position3("h", (0, 0)) is None
    m["nx"][0, 0], m["ny"][0, 0], m["nz"][0, 0] = 0.0, 0.6, 0.8
    assert np.allclose(m.get_vector("n", (0, 0)), (0.0, 0.6, 0.8))
    assert m.get_vector("n", (1, 1)) is None
    with pytest.raises(KeyError):
        m.get_vector("q", (0, 0))
    with pytest.raises(IndexError):
        m.get_position3("h", (9, 0))


def test_get_closest_position_in_map():
    m = make_map((1.25, 1.0), 0.25, (1.0, 2.0))  # x ∈ (0.375, 1.625], y ∈ (1.5, 2.5]
    assert m.get_closest_position_in_map((1.0, 2.0)).tolist() == [1.0, 2.0]
    eps = np.finfo(float).eps
    out = m.get_closest_position_in_map((5.0, 0.0))
    assert out.tolist() == [1.625 - eps, 1.5 + eps]
    assert m.get_index(out).tolist() == [0, 3]
    out = m.get_closest_position_in_map((-5.0, 9.0))
    assert out.tolist() == [0.375 + eps, 2.5 - eps]
    assert m.is_inside(out)


# ---------------------------------------------------------------------------------------------
# combining maps


def test_extend_to_include_hand_computed():
    m = make_map((2.0, 2.0), 1.0, (0.0, 0.0))  # x ∈ (−1, 1]
    m["a"][:] = np.arange(4).reshape(2, 2)
    other = make_map((2.0, 2.0), 1.0, (2.0, 0.0))  # x ∈ (1, 3]
    assert m.extend_to_include(other)
    # x grows to (−1, 3]: length 4, centre 1; y unchanged
    assert m.size.tolist() == [4, 2]
    assert m.position.tolist() == [1.0, 0.0]
    assert m.start_index.tolist() == [0, 0]
    # old cells (x = 0.5, −0.5) are unwrapped rows 2, 3; new rows 0, 1 are empty
    assert np.isnan(m["a"][:2]).all()
    assert m["a"][2:].tolist() == [[0, 1], [2, 3]]
    # already covering: nothing changes
    before = m.copy()
    assert m.extend_to_include(make_map((1.0, 1.0), 1.0, (0.5, 0.5)))
    assert m.size.tolist() == before.size.tolist()
    assert np.array_equal(m["a"], before["a"], equal_nan=True)


def test_extend_to_include_keeps_cell_alignment():
    m = make_map((1.0, 1.0), 0.25, (0.0, 0.0))  # x, y ∈ (−0.5, 0.5]
    m["a"][:] = 7.0
    other = make_map((1.0, 1.0), 0.25, (1.1, -0.6))  # x ∈ (0.6, 1.6], y ∈ (−1.1, −0.1]
    m.extend_to_include(other)
    # By hand: +x side passes by 1.1 m = 4.4 cells → 5 cells (top 1.75); −y side by 0.6 m =
    # 2.4 cells → 3 cells (bottom −1.25): 9 × 7 cells centred at (0.625, −0.375).
    assert m.size.tolist() == [9, 7]
    assert np.allclose(m.position, (0.625, -0.375))
    assert m.is_inside((1.6, -1.1 + 1e-9))  # all of `other` is covered (grid_map: not)
    x, y = m.cell_positions()
    for v in (x, y):
        frac = np.abs((v - 0.125) / 0.25 - np.round((v - 0.125) / 0.25))
        assert frac.max() < 1e-9
    assert np.nansum(m["a"]) == 7.0 * 16
    assert (m["a"][(np.abs(x) < 0.5) & (np.abs(y) < 0.5)] == 7.0).all()


def test_add_data_from():
    base = make_map((2.0, 2.0), 1.0, (0.0, 0.0), layers=("a",))
    base.set_basic_layers(["a"])
    base["a"][0, 0] = 5.0  # valid cell at (0.5, 0.5)
    other = make_map((2.0, 2.0), 1.0, (1.0, 0.0), layers=("a", "b"))  # x ∈ (0, 2]
    other["a"][:] = 9.0
    other["a"][1, 1] = np.nan  # cell centred (0.5, −0.5) in other
    other["b"][:] = 2.0
    out = base.copy()
    assert out.add_data_from(other, extend_map=False, overwrite_data=False, copy_all_layers=True)
    assert out.layers == ["a", "b"]
    # base cells with x = 0.5 lie in other; (0,0) is valid and kept; (0,1) ← other's (1,1) = NaN
    assert out["a"][0].tolist()[0] == 5.0
    assert np.isnan(out["a"][0, 1])
    assert np.isnan(out["a"][1]).all()  # x = −0.5 is outside other
    assert np.isnan(out["b"][0, 0])  # a valid cell is skipped entirely without overwrite_data
    assert out["b"][0, 1] == 2.0
    over = base.copy()
    over.add_data_from(
        other, extend_map=False, overwrite_data=True, copy_all_layers=False, layers=["a"]
    )
    assert over.layers == ["a"]
    assert over["a"][0, 0] == 9.0
    ext = base.copy()
    ext.add_data_from(other, extend_map=True, overwrite_data=False, copy_all_layers=True)
    assert ext.size.tolist() == [3, 2]
    assert np.nansum(ext["b"]) == 2.0 * 3  # 4 cell centres lie in other, one is valid already
    with pytest.raises(KeyError):
        base.copy().add_data_from(other, False, False, False, layers=["zz"])


# ---------------------------------------------------------------------------------------------
# transformed map


def _transform(yaw=0.0, t=(0.0, 0.0, 0.0)):
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[:3, 3] = t
    return out


def test_get_transformed_map_translation():
    m = make_map((1.0, 0.5), 0.25, (0.0, 0.0), layers=("h", "c"))
    m["h"][:] = np.arange(8).reshape(4, 2)
    m["c"][:] = 10 + np.arange(8).reshape(4, 2)
    m["h"][3, 1] = np.nan
    out = m.get_transformed_map(_transform(t=(2.0, -1.0, 0.5)), "h", "world")
    assert out.frame_id == "world"
    assert out.size.tolist() == [4, 2]
    assert np.allclose(out.position, (2.0, -1.0))
    expected = np.arange(8).reshape(4, 2) + 0.5
    expected[3, 1] = np.nan
    assert np.array_equal(out["h"], expected.astype(np.float32), equal_nan=True)
    assert out["c"][0].tolist() == [10, 11]
    assert np.isnan(out["c"][3, 1])  # invalid height: not transferred


def test_get_transformed_map_rotation_quarter_turn():
    m = make_map((1.0, 0.5), 0.25, (0.0, 0.0), layers=("h",))  # 4×2
    m["h"][:] = np.arange(8).reshape(4, 2)
    out = m.get_transformed_map(_transform(yaw=math.pi / 2), "h", "rot")
    assert out.size.tolist() == [2, 4]
    # cell (0, 0) of m is at (0.375, 0.125) → (−0.125, 0.375): out's cell (1, 0)
    assert out.at("h", out.get_index((-0.125, 0.375))) == 0.0
    # m's (3, 1) at (−0.375, −0.125) → (0.125, −0.375)
    assert out.at("h", out.get_index((0.125, -0.375))) == 7.0
    assert np.isfinite(out["h"]).all()


def _reference_transformed(m, t, layer, ratio):
    """grid_map's getTransformedMap loop, cell by cell, as the reference."""
    out = GridMap(m.layers)
    corners = [
        t @ (m.position[0] + sx * m.length[0] / 2, m.position[1] + sy * m.length[1] / 2, 0, 1)
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1))
    ]
    centre = sum(c[:3] for c in corners) * 0.25
    half = np.max([np.abs(c[:3] - centre) for c in corners], axis=0)
    out.set_geometry(2 * half[:2], m.resolution, centre[:2])
    n0, n1 = m.size
    for j in range(n1):
        for i in range(n0):  # storage order: column-major
            p3 = m.get_position3(layer, (i, j))
            if p3 is None:
                continue
            d = m.resolution * ratio
            offsets = [(0, 0), (-d, 0), (d, 0), (0, -d), (0, d)] if ratio > 0 else [(0, 0)]
            for dx, dy in offsets:
                q = t @ (p3[0] + dx, p3[1] + dy, p3[2], 1.0)
                k = out.get_index(q[:2])
                if k is None:
                    continue
                existing = out.at(layer, k)
                if not np.isnan(existing) and existing > q[2]:
                    continue
                for name in m.layers:
                    out[name][tuple(k)] = q[2] if name == layer else m.at(name, (i, j))
    return out


@settings(max_examples=25, deadline=None)
@given(
    st.floats(-np.pi, np.pi), st.floats(-0.6, 0.6), st.integers(0, 1000), st.sampled_from([0, 0.6])
)
def test_get_transformed_map_matches_reference(yaw, pitch, seed, ratio):
    rng = np.random.default_rng(seed)
    m = make_map((1.0, 0.75), 0.125, (0.3, -0.2), layers=("h", "id"))
    m["h"][:] = rng.normal(0.0, 0.2, m.size)
    m["h"][rng.random(m.size) < 0.1] = np.nan
    m["id"][:] = np.arange(m.size.prod()).reshape(m.size)
    m.move((0.55, -0.1))
    t = _transform(yaw, (0.2, 0.1, 0.3))
    c, s = math.cos(pitch), math.sin(pitch)
    t[:3, :3] = t[:3, :3] @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    out = m.get_transformed_map(t, "h", "f", sample_ratio=ratio)
    ref = _reference_transformed(m, t, "h", ratio)
    assert out.size.tolist() == ref.size.tolist()
    assert np.allclose(out.position, ref.position)
    assert np.allclose(out["h"], ref["h"], equal_nan=True, atol=1e-6)
    assert np.array_equal(out["id"], ref["id"], equal_nan=True)


def test_get_transformed_map_bad_input():
    m = make_map((0.5, 0.25), 0.25, (0.0, 0.0), layers=("h",))
    with pytest.raises(ValueError, match="transform"):
        m.get_transformed_map(np.eye(3), "h", "f")
    with pytest.raises(KeyError):
        m.get_transformed_map(np.eye(4), "zz", "f")


# ---------------------------------------------------------------------------------------------
# storage details


def test_layers_added_later_are_moved_and_copied_like_the_first():
    m = make_map((0.5, 0.3), 0.1, layers=("a",))
    for k in range(6):  # spread over several storage blocks
        m.add(f"extra{k}", float(k))
    m.erase("extra2")
    m.add("late", 9.0)  # reuses the erased slot
    assert m.layers == ["a", "extra0", "extra1", "extra3", "extra4", "extra5", "late"]
    assert (m["late"] == 9.0).all()
    assert (m["extra3"] == 3.0).all()
    m.move((0.1, 0.1))
    for name in m.layers[1:]:
        assert np.isnan(m[name][m.start_index[0], :]).all(), name
        assert np.isnan(m[name][:, m.start_index[1]]).all(), name
        assert np.isfinite(m[name]).sum() == 4 * 2, name
    c = m.copy()
    for name in m.layers:
        assert np.array_equal(c[name], m[name], equal_nan=True)
        assert not np.shares_memory(c[name], m[name])
    sub = m.get_submap(m.position, (0.3, 0.2))
    for name in m.layers:
        x, y = sub.cell_positions()
        idx, _ = m.get_indices(np.column_stack([x.ravel(), y.ravel()]))
        assert np.array_equal(sub[name].ravel(), m[name][idx[:, 0], idx[:, 1]], equal_nan=True), (
            name
        )


def test_pickle_round_trip():
    import pickle

    m = make_map((0.5, 0.3), 0.1, layers=("a", "b"))
    m["a"][:] = np.arange(15).reshape(5, 3)
    m.add("c", 2.0)
    m.move((0.1, 0.0))
    m.frame_id, m.timestamp = "odom", 7
    m.set_basic_layers(["a"])
    back = pickle.loads(pickle.dumps(m))
    assert back.layers == m.layers
    assert back.basic_layers == ["a"]
    assert (back.frame_id, back.timestamp) == ("odom", 7)
    assert back.start_index.tolist() == m.start_index.tolist()
    for name in m.layers:
        assert np.array_equal(back[name], m[name], equal_nan=True)
    back.move((0.2, 0.0))  # storage is usable after unpickling
    assert np.isnan(back["c"][back.start_index[0]]).all()


def test_duplicate_layer_names_rejected():
    with pytest.raises(ValueError, match="unique"):
        GridMap(["a", "a"])


def test_non_numeric_input_is_value_error_naming_the_argument():
    m = make_map()
    with pytest.raises(ValueError, match="positions"):
        m.get_indices([("a", "b")])
    with pytest.raises(ValueError, match="value"):
        m.add("b", np.full((5, 4), "x"))
    with pytest.raises(ValueError, match="array"):
        m.set_unwrapped("a", [["x"] * 4] * 5)
    with pytest.raises(ValueError, match="index"):
        m.at("a", (1.5, 0))
    with pytest.raises(ValueError, match="layer"):
        m.add(3, 1.0)


def test_empty_vectorized_inputs():
    m = make_map()
    idx, inside = m.get_indices(np.zeros((0, 2)))
    assert idx.shape == (0, 2)
    assert inside.shape == (0,)
    assert m.get_positions(np.zeros((0, 2), dtype=int)).shape == (0, 2)
    for method in ("nearest", "linear", "cubic"):
        assert m.at_positions("a", np.zeros((0, 2)), method).shape == (0,)


@pytest.mark.parametrize(
    ("cells", "expected"),
    [(0.49999999999999994, None), (0.5, 1), (1.5, 2), (2.5, 3), (4.5, 5), (3.4999999999999996, 3)],
)
def test_set_geometry_rounding_like_c_round(cells, expected):
    # C's round(): halves away from zero, and 0.5 − ulp stays below (x + 0.5 would round up).
    m = GridMap(["a"])
    if expected is None:
        with pytest.raises(ValueError, match="length"):
            m.set_geometry((cells, 1.0), 1.0)
        return
    m.set_geometry((cells, 1.0), 1.0)
    assert m.size[0] == expected


def _reference_add_data_from(m, other, extend, overwrite, copy_all, layers):  # noqa: PLR0917
    """grid_map's addDataFrom loop, cell by cell, through the scalar API."""
    m = m.copy()
    names = other.layers if copy_all else list(layers)
    if extend:
        m.extend_to_include(other)
    for name in names:
        if name not in m:
            m.add(name)
    n0, n1 = m.size
    for j in range(n1):
        for i in range(n0):
            if m.is_valid((i, j)) and not overwrite:
                continue
            p = m.get_position((i, j))
            if not other.is_inside(p):
                continue
            k = other.get_index(p)
            for name in names:
                if other.is_valid(k, name):
                    m[name][i, j] = other.at(name, k)
    return m


@settings(max_examples=40, deadline=None)
@given(
    st.tuples(st.integers(1, 7), st.integers(1, 7), st.integers(-6, 6), st.integers(-6, 6)),
    st.tuples(st.integers(1, 7), st.integers(1, 7), st.integers(-6, 6), st.integers(-6, 6)),
    st.booleans(),
    st.booleans(),
    st.booleans(),
    st.integers(0, 1000),
)
def test_add_data_from_matches_reference(a, b, extend, overwrite, copy_all, seed):  # noqa: PLR0917
    rng = np.random.default_rng(seed)
    r = 0.25
    m = GridMap(["h", "c"])
    m.set_geometry((a[0] * r, a[1] * r), r, (a[2] * 0.125, a[3] * 0.125))
    m.set_start_index((seed % a[0], (seed // 7) % a[1]))
    other = GridMap(["h", "d"])
    other.set_geometry((b[0] * r, b[1] * r), r, (b[2] * 0.125, b[3] * 0.125))
    for g_map in (m, other):
        for name in g_map.layers:
            g_map[name][:] = rng.normal(size=tuple(g_map.size))
            g_map[name][rng.random(tuple(g_map.size)) < 0.3] = np.nan
    m.set_basic_layers(["h"])
    expected = _reference_add_data_from(m, other, extend, overwrite, copy_all, ["h"])
    got = m.copy()
    assert got.add_data_from(other, extend, overwrite, copy_all, ["h"])
    assert got.layers == expected.layers
    assert got.size.tolist() == expected.size.tolist()
    assert got.position.tolist() == expected.position.tolist()
    for name in got.layers:
        assert np.array_equal(got[name], expected[name], equal_nan=True), name


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(st.integers(1, 8), st.integers(1, 8), st.floats(-1, 1), st.floats(-1, 1)),
    st.tuples(st.integers(1, 8), st.integers(1, 8), st.floats(-1, 1), st.floats(-1, 1)),
    st.sampled_from([0.25, 0.1, 0.05, 0.3]),
    st.integers(0, 1000),
)
def test_extend_to_include_keeps_every_cell(a, b, r, seed):
    rng = np.random.default_rng(seed)
    m = GridMap(["h", "c"])
    m.set_geometry((a[0] * r, a[1] * r), r, (a[2], a[3]))
    m.set_start_index((seed % a[0], (seed // 5) % a[1]))
    for name in m.layers:
        m[name][:] = rng.normal(size=tuple(m.size))
    m["c"][rng.random(tuple(m.size)) < 0.3] = np.nan
    other = GridMap(["h"])
    other.set_geometry((b[0] * r, b[1] * r), r, (b[2], b[3]))
    before = m.copy()
    assert m.extend_to_include(other)
    assert (m.size >= before.size).all()
    # every old cell is still there, at the same place, with its values
    x, y = before.cell_positions()
    pts = np.column_stack([x.ravel(), y.ravel()])
    idx, inside = m.get_indices(pts)
    assert inside.all()
    for name in m.layers:
        assert np.array_equal(
            m[name][idx[:, 0], idx[:, 1]], before[name].ravel(), equal_nan=True
        ), name
    # the new cells are empty, and cell centres stay on the old lattice
    assert np.isfinite(m["h"]).sum() == before["h"].size
    # and all of `other` is covered (up to round-off)
    lo = np.maximum(m.position - m.length / 2, other.position - other.length / 2)
    hi = np.minimum(m.position + m.length / 2, other.position + other.length / 2)
    assert np.allclose(hi - lo, other.length)
    nx, ny = m.cell_positions()
    for new, old in ((nx, x), (ny, y)):
        offset = (new - old.flat[0]) / r
        assert np.abs(offset - np.round(offset)).max() < 1e-6


@settings(max_examples=60, deadline=None)
@given(
    st.tuples(st.floats(0.3, 20), st.floats(0.3, 20)),
    st.sampled_from([0.01, 0.1, 0.3]),
    st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)),
    st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
)
def test_closest_position_is_always_inside(length, resolution, position, offset):
    # grid_map's absolute epsilon fails beyond ±1 m (e.g. min edge −5 + eps == −5, outside)
    m = GridMap(["a"])
    m.set_geometry(length, resolution, position)
    query = m.position + np.asarray(offset) * m.length
    closest = m.get_closest_position_in_map(query)
    assert m.is_inside(closest)
    assert m.get_index(closest) is not None
    assert (
        np.abs(closest - np.clip(query, *(m.position + np.outer((-1, 1), m.length / 2)))).max()
        < 1e-9
    )


@pytest.mark.parametrize("centre_x", [3.0, 3.01, 2.99])
def test_closest_position_inside_for_min_edge_near_zero(centre_x):
    # min edge x = 0 (or ±0.01): grid_map's min_x + DBL_EPSILON is still on the outside edge at
    # the scale of the map's coordinates; our nudge steps at that scale
    m = GridMap(["a"])
    m.set_geometry((6.0, 4.0), 0.2, (centre_x, -5.0))
    clipped = m.get_closest_position_in_map((-10.0, -5.0))
    assert m.is_inside(clipped)
    assert tuple(m.get_index(clipped)) == (29, 10)
    assert abs(clipped[0] - (centre_x - 3.0)) < 1e-14


def test_get_transformed_map_corners_in_eigen_order():
    # the new centre is the mean of the corners transformed as ((r0·x + r1·y) + r2·z) + t
    m = make_map((1.3, 0.7), 0.1, (0.31, -2.17), layers=("h",))
    m["h"][:] = 1.0
    c, s = math.cos(0.7), math.sin(0.7)
    t = np.array([[c, -s, 0.0, 0.37], [s, c, 0.0, -1.9], [0.0, 0.0, 1.0, 0.2], [0, 0, 0, 1]])
    hx, hy = m.length / 2
    corners = [(hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy)]
    edges = [
        [
            ((t[i, 0] * (m.position[0] + a)) + t[i, 1] * (m.position[1] + b)) + t[i, 3]
            for i in (0, 1)
        ]
        for a, b in corners
    ]
    centre = [(((edges[0][k] + edges[1][k]) + edges[2][k]) + edges[3][k]) * 0.25 for k in (0, 1)]
    out = m.get_transformed_map(t, "h", "f")
    assert tuple(out.position) == tuple(centre)


def test_submap_corner_on_min_edge_near_zero():
    # map x ∈ (0, 16.5]: the clipped bottom-right corner rounds onto the outside min edge
    # (grid_map's getSubmap fails); ours steps it inside and returns the whole map
    m = GridMap(["a"])
    m.set_geometry((16.5, 1.2), 0.3, (8.25, -15.84))
    sub = m.get_submap((10.998279105611179, -16.069005075611805), (23.35, 2.39))
    assert tuple(sub.size) == tuple(m.size)
