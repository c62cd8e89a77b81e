"""Typestore: shipped grid_map_msgs / foxglove_msgs definitions and user msg paths."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Ros1Reader

from gridmap.errors import ConfigError
from gridmap.io.typestore import get_typestore, make_header, msg_type_name, time_to_ns


def _field_names(store, msgtype: str) -> list[str]:
    return [name for name, _ in store.fielddefs[msgtype][1]]


def test_ros1_grid_map_layout_has_header_in_info() -> None:
    store = get_typestore(1)
    assert _field_names(store, "grid_map_msgs/msg/GridMapInfo") == [
        "header",
        "resolution",
        "length_x",
        "length_y",
        "pose",
    ]
    assert _field_names(store, "grid_map_msgs/msg/GridMap") == [
        "info",
        "layers",
        "basic_layers",
        "data",
        "outer_start_index",
        "inner_start_index",
    ]


def test_ros2_grid_map_layout_has_header_in_grid_map() -> None:
    store = get_typestore(2)
    assert _field_names(store, "grid_map_msgs/msg/GridMapInfo") == [
        "resolution",
        "length_x",
        "length_y",
        "pose",
    ]
    assert _field_names(store, "grid_map_msgs/msg/GridMap")[:2] == ["header", "info"]
    assert _field_names(store, "foxglove_msgs/msg/Grid") == [
        "timestamp",
        "frame_id",
        "pose",
        "column_count",
        "cell_size",
        "row_stride",
        "cell_stride",
        "fields",
        "data",
    ]
    assert "foxglove_msgs/msg/PackedElementField" in store.fielddefs


def test_ros1_grid_map_md5_matches_the_bag_written_by_grid_map(shared_data: Path) -> None:
    """The md5sum of our ROS 1 definition equals the one the C++ library recorded."""
    with Ros1Reader(shared_data / "real" / "grid_map_demo.bag") as reader:
        digest = reader.connections[0].digest
    store = get_typestore(1)
    assert store.generate_msgdef("grid_map_msgs/msg/GridMap")[1] == digest


def test_ros1_md5_of_standard_type_is_rosbags_md5() -> None:
    # std_msgs/String md5 as published by ROS: md5("string data")
    store = get_typestore(1)
    assert (
        store.generate_msgdef("std_msgs/msg/String")[1] == hashlib.md5(b"string data").hexdigest()
    )


def test_msg_paths_file_and_folder(tmp_path: Path) -> None:
    folder = tmp_path / "my_msgs" / "msg"
    folder.mkdir(parents=True)
    (folder / "Thing.msg").write_text("float64 weight\nstd_msgs/Header header\n")
    (folder / "Pair.msg").write_text("Thing a\nThing b\n")
    store = get_typestore(2, [tmp_path / "my_msgs"])
    assert _field_names(store, "my_msgs/msg/Pair") == ["a", "b"]
    store = get_typestore(1, [folder / "Thing.msg"])
    assert _field_names(store, "my_msgs/msg/Thing") == ["weight", "header"]
    assert msg_type_name(folder / "Thing.msg") == "my_msgs/msg/Thing"


def test_msg_paths_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        get_typestore(2, [tmp_path / "missing.msg"])
    bad = tmp_path / "pkg" / "msg" / "Bad.msg"
    bad.parent.mkdir(parents=True)
    bad.write_text("float64[ x\n")
    with pytest.raises(ConfigError, match=r"Bad\.msg"):
        get_typestore(2, [bad])
    clash = tmp_path / "grid_map_msgs" / "msg" / "GridMapInfo.msg"
    clash.parent.mkdir(parents=True)
    clash.write_text("float32 resolution\n")
    with pytest.raises(ConfigError, match="GridMapInfo"):
        get_typestore(2, [clash])
    with pytest.raises(ValueError, match="ros_version"):
        get_typestore(3)


def test_header_round_trip() -> None:
    for version in (1, 2):
        store = get_typestore(version)
        header = make_header(store, 1_700_000_000_123_456_789, "map")
        assert header.frame_id == "map"
        assert time_to_ns(header.stamp) == 1_700_000_000_123_456_789
        raw = (store.serialize_ros1 if version == 1 else store.serialize_cdr)(
            header, "std_msgs/msg/Header"
        )
        assert len(raw) > 0


def test_msg_paths_idl(tmp_path: Path) -> None:
    idl = tmp_path / "Speed.idl"
    idl.write_text(
        "module my_msgs {\n  module msg {\n    struct Speed {\n      double value;\n"
        "      sequence<float> samples;\n    };\n  };\n};\n"
    )
    store = get_typestore(2, [idl])
    assert _field_names(store, "my_msgs/msg/Speed") == ["value", "samples"]
    msg = store.types["my_msgs/msg/Speed"](value=1.5, samples=np.array([1, 2], np.float32))
    raw = store.serialize_cdr(msg, "my_msgs/msg/Speed")
    assert store.deserialize_cdr(raw, "my_msgs/msg/Speed").value == 1.5


def test_ros1_store_ships_tf2_msgs_tfmessage() -> None:
    """rosbags' Noetic store lacks tf2_msgs/TFMessage; ours has it with ROS's md5sum (the one
    rosbag records for /tf), and a message survives a ROS 1 round trip."""
    store = get_typestore(1)
    assert store.generate_msgdef("tf2_msgs/msg/TFMessage")[1] == "94810edda583a504dfda3829e70d7eec"
    types = store.types
    transform = types["geometry_msgs/msg/TransformStamped"](
        header=make_header(store, 1_500_000_000, "odom", seq=3),
        child_frame_id="base",
        transform=types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](1.0, 2.0, 3.0),
            rotation=types["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0),
        ),
    )
    raw = store.serialize_ros1(
        types["tf2_msgs/msg/TFMessage"](transforms=[transform]), "tf2_msgs/msg/TFMessage"
    )
    back = store.deserialize_ros1(raw, "tf2_msgs/msg/TFMessage")
    assert back.transforms[0].child_frame_id == "base"
    assert time_to_ns(back.transforms[0].header.stamp) == 1_500_000_000
    assert back.transforms[0].transform.translation.z == 3.0
