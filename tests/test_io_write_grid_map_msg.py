"""GridMap ↔ grid_map_msgs/GridMap: layouts, round trips, the C++-written demo bag, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader

from gridmap.errors import MessageConversionError
from gridmap.grid_map import GridMap
from gridmap.io.grid_map_msg import (
    GRID_MAP_MSGTYPE,
    grid_map_to_message,
    message_ros_version,
    message_to_grid_map,
)
from gridmap.io.typestore import get_typestore


def _serialize(store, msg, version):
    if version == 1:
        return store.serialize_ros1(msg, GRID_MAP_MSGTYPE)
    return store.serialize_cdr(msg, GRID_MAP_MSGTYPE)


def _deserialize(store, raw, version):
    if version == 1:
        return store.deserialize_ros1(raw, GRID_MAP_MSGTYPE)
    return store.deserialize_cdr(raw, GRID_MAP_MSGTYPE)


def _sample_map(moved: bool) -> GridMap:
    m = GridMap(["elevation", "variance", "color"])
    m.set_geometry((2.0, 3.0), 0.1, (0.5, -0.2))
    rng = np.random.default_rng(1)
    m["elevation"][:] = rng.normal(size=m.size)
    m["variance"][:] = rng.random(m.size)
    m["color"][:] = (
        np.arange(m.size[0] * m.size[1], dtype=np.uint32).reshape(m.size).view(np.float32)
    )
    m["elevation"][3, 4] = np.nan
    m.set_basic_layers(["elevation"])
    m.frame_id = "odom"
    m.timestamp = 1_700_000_000_123_456_789
    if moved:
        m.move((0.83, -0.55))
        assert not m.is_default_start_index()
    return m


@pytest.mark.parametrize("version", [1, 2])
@pytest.mark.parametrize("moved", [False, True])
def test_round_trip_is_exact(version: int, moved: bool) -> None:
    store = get_typestore(version)
    original = _sample_map(moved)
    msg = _deserialize(
        store, _serialize(store, grid_map_to_message(original, store), version), version
    )
    back = message_to_grid_map(msg)
    assert message_ros_version(msg) == version
    np.testing.assert_array_equal(back.size, original.size)
    np.testing.assert_array_equal(back.start_index, original.start_index)
    np.testing.assert_array_equal(back.position, original.position)
    np.testing.assert_array_equal(back.length, original.length)
    assert back.resolution == original.resolution
    assert back.frame_id == "odom"
    assert back.timestamp == 1_700_000_000_123_456_789
    assert back.layers == original.layers
    assert back.basic_layers == ["elevation"]
    for layer in original.layers:
        # bit-exact, including NaN cells and the packed colour bits
        assert back[layer].tobytes() == original[layer].tobytes()


@pytest.mark.parametrize("version", [1, 2])
def test_message_layout_matches_grid_map_ros(version: int) -> None:
    store = get_typestore(version)
    m = GridMap(["a"])
    m.set_geometry((0.3, 0.2), 0.1)  # 3 x 2 cells
    m["a"][:] = [[0, 1], [2, 3], [4, 5]]
    m.set_start_index((2, 1))
    m.frame_id = "map"
    m.timestamp = 5_000_000_123
    msg = grid_map_to_message(m, store)
    header = msg.header if version == 2 else msg.info.header
    assert (header.stamp.sec, header.stamp.nanosec, header.frame_id) == (5, 123, "map")
    assert version == 2 or not hasattr(msg, "header")
    dims = msg.data[0].layout.dim
    assert [(d.label, d.size, d.stride) for d in dims] == [
        ("column_index", 2, 6),
        ("row_index", 3, 3),
    ]
    # Eigen column-major storage of the buffer as it is
    np.testing.assert_array_equal(msg.data[0].data, [0, 2, 4, 1, 3, 5])
    assert (msg.outer_start_index, msg.inner_start_index) == (2, 1)
    assert (msg.info.pose.position.x, msg.info.pose.position.y) == (0.0, 0.0)
    assert msg.info.pose.orientation.w == 1.0


def test_row_major_data_is_read() -> None:
    store = get_typestore(2)
    m = GridMap(["a"])
    m.set_geometry((0.3, 0.2), 0.1)
    m["a"][:] = [[0, 1], [2, 3], [4, 5]]
    msg = grid_map_to_message(m, store)
    types = store.types
    dim = types["std_msgs/msg/MultiArrayDimension"]
    msg.data[0] = types["std_msgs/msg/Float32MultiArray"](
        layout=types["std_msgs/msg/MultiArrayLayout"](
            dim=[
                dim(label="row_index", size=3, stride=6),
                dim(label="column_index", size=2, stride=2),
            ],
            data_offset=0,
        ),
        data=np.array([0, 1, 2, 3, 4, 5], dtype=np.float32),
    )
    np.testing.assert_array_equal(message_to_grid_map(msg)["a"], [[0, 1], [2, 3], [4, 5]])


def test_data_length_mismatch_is_named() -> None:
    store = get_typestore(2)
    m = GridMap(["elevation"])
    m.set_geometry((0.3, 0.2), 0.1)
    msg = grid_map_to_message(m, store)
    msg.data[0].data = np.zeros(5, dtype=np.float32)
    with pytest.raises(MessageConversionError, match=r"log\.bag /map: .*'elevation'.*5 values"):
        message_to_grid_map(msg, source="log.bag /map")


def test_geometry_mismatch_is_named() -> None:
    store = get_typestore(1)
    m = GridMap(["elevation"])
    m.set_geometry((0.3, 0.2), 0.1)
    msg = grid_map_to_message(m, store)
    msg.info.length_x = 0.5  # 5 x 2 cells, data holds 3 x 2
    with pytest.raises(MessageConversionError, match="does not match the geometry"):
        message_to_grid_map(msg)


def test_layers_and_data_count_mismatch() -> None:
    store = get_typestore(2)
    m = GridMap(["a", "b"])
    m.set_geometry((0.3, 0.2), 0.1)
    msg = grid_map_to_message(m, store)
    msg.layers = ["a"]
    with pytest.raises(MessageConversionError, match="1 layer names but 2 data arrays"):
        message_to_grid_map(msg)


def test_wrong_layout_typestore_is_refused() -> None:
    m = GridMap(["a"])
    m.set_geometry((0.3, 0.2), 0.1)
    with pytest.raises(MessageConversionError, match="ROS 2 GridMap layout"):
        grid_map_to_message(m, get_typestore(2), ros_version=1)


def test_cpp_written_demo_bag(shared_data: Path) -> None:
    """The bag written by grid_map's C++ converter: geometry, values, and byte-exact re-encoding."""
    store = get_typestore(1)
    with AnyReader([shared_data / "real" / "grid_map_demo.bag"], default_typestore=store) as reader:
        (connection,) = reader.connections
        ((_, _, raw),) = list(reader.messages())
        msg = reader.deserialize(raw, connection.msgtype)
    m = message_to_grid_map(msg)
    assert tuple(m.size) == (40, 120)
    assert m.resolution == pytest.approx(0.03)
    assert m.layers == ["elevation"] and m.basic_layers == ["elevation"]
    assert m.frame_id == "map"
    assert m.timestamp == 1462890071 * 10**9 + 571275949
    # independent decoding of the Float32MultiArray: column-major, 40 rows
    flat = np.asarray(msg.data[0].data)
    expected = flat.reshape((120, 40)).T
    np.testing.assert_array_equal(m["elevation"], expected)
    assert 0 < np.isfinite(expected).sum() < expected.size
    # encoding it again gives the C++ library's bytes and the same md5 definition
    again = store.serialize_ros1(grid_map_to_message(m, store), GRID_MAP_MSGTYPE)
    assert bytes(again) == bytes(raw)
    assert store.generate_msgdef(GRID_MAP_MSGTYPE)[1] == connection.digest


@settings(max_examples=40, deadline=None)
@given(
    size=st.tuples(st.integers(1, 12), st.integers(1, 12)),
    resolution=st.sampled_from([0.01, 0.03, 0.05, 0.1, 0.25]),
    position=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    shift=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    version=st.sampled_from([1, 2]),
)
def test_round_trip_property(size, resolution, position, shift, version) -> None:
    """Any geometry, any move: message → map gives back the same buffer, start and geometry."""
    store = _STORES[version]
    m = GridMap(["a", "b"])
    m.set_geometry((size[0] * resolution, size[1] * resolution), resolution, position)
    rng = np.random.default_rng(0)
    m["a"][:] = rng.normal(size=m.size)
    m["b"][:] = np.where(rng.random(m.size) < 0.3, np.nan, 1.0)
    m.move((position[0] + shift[0], position[1] + shift[1]))
    back = message_to_grid_map(
        _deserialize(store, _serialize(store, grid_map_to_message(m, store), version), version)
    )
    np.testing.assert_array_equal(back.size, m.size)
    np.testing.assert_array_equal(back.start_index, m.start_index)
    np.testing.assert_array_equal(back.position, m.position)
    np.testing.assert_array_equal(back.length, m.length)
    for layer in ("a", "b"):
        assert back[layer].tobytes() == m[layer].tobytes()
        np.testing.assert_array_equal(back.get_unwrapped(layer), m.get_unwrapped(layer))


_STORES = {1: get_typestore(1), 2: get_typestore(2)}
