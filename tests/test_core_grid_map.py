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
