"""OccupancyGrid, GridCells, PointCloud2 and foxglove Grid conversions against hand-made answers."""

from __future__ import annotations

import numpy as np
import pytest

from gridmap.colors import pack_rgb
from gridmap.errors import MessageConversionError
from gridmap.grid_map import GridMap
from gridmap.io.conversions import (
    FOXGLOVE_GRID_MSGTYPE,
    GRID_CELLS_MSGTYPE,
    OCCUPANCY_GRID_MSGTYPE,
    POINTCLOUD2_MSGTYPE,
    from_occupancy_grid,
    to_foxglove_grid,
    to_grid_cells,
    to_occupancy_grid,
    to_point_cloud,
)
from gridmap.io.typestore import get_typestore


def _roundtrip(store, msg, msgtype, version):
    if version == 1:
        return store.deserialize_ros1(store.serialize_ros1(msg, msgtype), msgtype)
    return store.deserialize_cdr(store.serialize_cdr(msg, msgtype), msgtype)


def _small_map() -> GridMap:
    """3 x 2 cells of 0.1 m centred at (0.5, -0.2); unwrapped values [[nan, 1], [2, 3], [4, 5]]."""
    m = GridMap(["elevation"])
    m.set_geometry((0.3, 0.2), 0.1, (0.5, -0.2))
    m.set_unwrapped("elevation", np.array([[np.nan, 1], [2, 3], [4, 5]], dtype=np.float32))
    m.frame_id = "map"
    m.timestamp = 42_000_000_007
    return m


@pytest.mark.parametrize("version", [1, 2])
def test_occupancy_grid_by_hand(version: int) -> None:
    store = get_typestore(version)
    msg = _roundtrip(
        store, to_occupancy_grid(_small_map(), "elevation", store), OCCUPANCY_GRID_MSGTYPE, version
    )
    assert (msg.info.width, msg.info.height) == (3, 2)
    assert msg.info.origin.position.x == pytest.approx(0.35)
    assert msg.info.origin.position.y == pytest.approx(-0.3)
    assert msg.info.origin.orientation.w == 1.0
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (42, 7)
    # OccupancyGrid cell (x, y) at data[x + 3 y], x from the min-x edge, y from the min-y edge.
    # min-x row is unwrapped i = 2 and min-y column is j = 1: range 1..5 → 0..100.
    grid = np.asarray(msg.data).reshape(2, 3)  # [y, x]
    assert grid[0].tolist() == [100, 50, 0]  # y = min: j = 1 → values 5, 3, 1
    assert grid[1].tolist() == [75, 25, -1]  # j = 0 → values 4, 2, nan


@pytest.mark.parametrize("version", [1, 2])
def test_occupancy_grid_round_trip(version: int) -> None:
    store = get_typestore(version)
    m = GridMap(["occupancy"])
    m.set_geometry((1.0, 0.7), 0.1, (2.0, 3.0))
    values = np.random.default_rng(3).integers(0, 101, size=m.size).astype(np.float32)
    values[0, 0], values[4, 2] = 0, 100  # fix the range to 0..100
    values[2, 5] = np.nan
    m["occupancy"][:] = values
    m.move((2.2, 2.81))  # a moved map converts through the unwrapped order
    msg = to_occupancy_grid(m, "occupancy", store, 0.0, 100.0)
    back = from_occupancy_grid(_roundtrip(store, msg, OCCUPANCY_GRID_MSGTYPE, version), "occupancy")
    np.testing.assert_array_equal(back.size, m.size)
    np.testing.assert_allclose(back.position, m.position, atol=1e-12)
    assert back.is_default_start_index()
    np.testing.assert_array_equal(back.get_unwrapped("occupancy"), m.get_unwrapped("occupancy"))
    assert back.frame_id == m.frame_id and back.timestamp == m.timestamp


def test_occupancy_grid_clamps_to_range() -> None:
    store = get_typestore(2)
    m = _small_map()
    msg = to_occupancy_grid(m, "elevation", store, 2.0, 4.0)
    assert sorted(set(np.asarray(msg.data).tolist())) == [-1, 0, 50, 100]


def test_rotated_or_inconsistent_occupancy_grid_is_refused() -> None:
    store = get_typestore(2)
    msg = to_occupancy_grid(_small_map(), "elevation", store)
    msg.info.origin.orientation.z, msg.info.origin.orientation.w = 0.7071, 0.7071
    with pytest.raises(MessageConversionError, match="rotated"):
        from_occupancy_grid(msg)
    msg = to_occupancy_grid(_small_map(), "elevation", store)
    msg.data = np.zeros(5, dtype=np.int8)
    with pytest.raises(MessageConversionError, match="5 cells"):
        from_occupancy_grid(msg, source="x.bag /map")


@pytest.mark.parametrize("version", [1, 2])
def test_grid_cells_match_brute_force(version: int) -> None:
    store = get_typestore(version)
    m = GridMap(["elevation"])
    m.set_geometry((0.6, 0.5), 0.1, (1.0, 0.0))
    m["elevation"][:] = np.random.default_rng(5).random(m.size)
    m["elevation"][1, 1] = np.nan
    m.move((1.13, 0.22))
    msg = _roundtrip(
        store, to_grid_cells(m, "elevation", store, 0.2, 0.7), GRID_CELLS_MSGTYPE, version
    )
    expected = []
    for linear in range(m.size[0] * m.size[1]):  # grid_map's GridMapIterator: column-major
        index = (linear % m.size[0], linear // m.size[0])
        value = m.at("elevation", index)
        if np.isfinite(value) and 0.2 <= value <= 0.7:
            expected.append(tuple(m.get_position(index)))
    assert len(expected) > 5
    np.testing.assert_allclose([(c.x, c.y) for c in msg.cells], expected, atol=1e-9)
    assert all(c.z == 0.0 for c in msg.cells)
    assert msg.cell_width == msg.cell_height == pytest.approx(0.1)


@pytest.mark.parametrize("version", [1, 2])
def test_point_cloud_fields_and_dropped_cells(version: int) -> None:
    store = get_typestore(version)
    m = _small_map()
    m.add("variance", 0.5)
    m.add("color", pack_rgb(np.full((3, 2, 3), (10, 20, 30))))
    msg = _roundtrip(store, to_point_cloud(m, "elevation", store), POINTCLOUD2_MSGTYPE, version)
    assert [f.name for f in msg.fields] == ["x", "y", "z", "variance", "rgb"]
    assert [f.offset for f in msg.fields] == [0, 4, 8, 12, 16]
    assert msg.point_step == 20 and msg.height == 1 and msg.width == 5  # the NaN cell is dropped
    points = np.frombuffer(bytes(msg.data), dtype="<f4").reshape(5, 5)
    # hand-computed: storage column-major, unwrapped (0,0) NaN is skipped
    assert points[:, 2].tolist() == [2.0, 4.0, 1.0, 3.0, 5.0]
    np.testing.assert_allclose(points[0, :2], [0.5, -0.15], atol=1e-6)  # index (1, 0)
    assert np.all(points[:, 3] == 0.5)
    rgb = points[:, 4].view(np.uint32)
    assert np.all(rgb == (10 << 16) | (20 << 8) | 30)


def test_point_cloud_respects_basic_layers() -> None:
    store = get_typestore(2)
    m = _small_map()
    m.add("variance", np.array([[1, 1], [np.nan, 1], [1, 1]], dtype=np.float32))
    m.set_basic_layers(["elevation", "variance"])
    msg = to_point_cloud(m, "elevation", store)
    assert msg.width == 4  # NaN elevation and the invalid variance cell dropped


@pytest.mark.parametrize("version", [1, 2])
def test_foxglove_grid_cells_follow_the_schema(version: int) -> None:
    """Decode as Foxglove's docs say: cell (row, col) at byte row·row_stride + col·cell_stride,
    its corner at pose + (col·dx, row·dy); compare with the map at that cell's centre."""
    store = get_typestore(version)
    m = GridMap(["elevation", "color"])
    m.set_geometry((0.5, 0.3), 0.1, (1.0, 2.0))
    m["elevation"][:] = np.random.default_rng(7).random(m.size)
    m["elevation"][0, 0] = np.nan
    m["color"][:] = pack_rgb(np.random.default_rng(8).integers(0, 256, (*m.size, 3)))
    m.move((1.12, 2.09))
    msg = _roundtrip(store, to_foxglove_grid(m, store), FOXGLOVE_GRID_MSGTYPE, version)
    fields = {f.name: (f.offset, f.type) for f in msg.fields}
    assert fields["elevation"][1] == 7 and all(
        fields[c][1] == 1 for c in ("red", "green", "blue", "alpha")
    )
    assert msg.column_count == 5 and msg.cell_size.x == pytest.approx(0.1)
    data = bytes(msg.data)
    rows = len(data) // msg.row_stride
    assert rows == 3
    for row in range(rows):
        for col in range(msg.column_count):
            base = row * msg.row_stride + col * msg.cell_stride
            centre = (
                msg.pose.position.x + (col + 0.5) * msg.cell_size.x,
                msg.pose.position.y + (row + 0.5) * msg.cell_size.y,
            )
            index = m.get_index(centre)
            off = fields["elevation"][0]
            value = np.frombuffer(data[base + off : base + off + 4], dtype="<f4")[0]
            expected = m.at("elevation", index)
            assert (np.isnan(value) and np.isnan(expected)) or value == expected
            colour = np.float32(m.at("color", index))
            rgb = [data[base + fields[c][0]] for c in ("red", "green", "blue")]
            alpha = data[base + fields["alpha"][0]]
            if np.isnan(colour):  # cells that entered the map when it moved
                assert (rgb, alpha) == ([0, 0, 0], 0)
            else:
                bits = int(colour.view(np.uint32))
                assert rgb == [(bits >> 16) & 255, (bits >> 8) & 255, bits & 255]
                assert alpha == 255
