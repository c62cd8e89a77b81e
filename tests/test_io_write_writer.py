"""BagWriter and atomic_output: read-back with rosbags, ROS 2 metadata, refusal, atomicity."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Reader as Rosbag1Reader

from gridmap.errors import OutputError
from gridmap.grid_map import GridMap
from gridmap.io.conversions import to_occupancy_grid
from gridmap.io.grid_map_msg import GRID_MAP_MSGTYPE, grid_map_to_message, message_to_grid_map
from gridmap.io.typestore import get_typestore
from gridmap.io.writer import BagWriter, atomic_output

STAMPS = [1_000_000_000, 1_500_000_000, 2_250_000_001]


def _map(value: float) -> GridMap:
    m = GridMap(["elevation"])
    m.set_geometry((0.5, 0.4), 0.1, (1.0, 2.0))
    m["elevation"][:] = value
    m["elevation"][0, 0] = np.nan
    m.frame_id = "map"
    return m


def _write(path: Path, **options) -> BagWriter:
    with BagWriter(path, **options) as bag:
        store = bag.typestore
        bag.add_topic("/elevation_map", GRID_MAP_MSGTYPE, latched=True)
        bag.add_topic("/occupancy", "nav_msgs/msg/OccupancyGrid")
        for k, stamp in enumerate(STAMPS):
            m = _map(float(k))
            m.timestamp = stamp
            bag.write("/elevation_map", stamp, grid_map_to_message(m, store))
            if k == 0:
                bag.write("/occupancy", stamp, to_occupancy_grid(m, "elevation", store))
    return bag


def _read_back(path: Path, version: int) -> dict:
    result: dict = {"stamps": {}, "maps": []}
    with AnyReader([path], default_typestore=get_typestore(version)) as reader:
        result["types"] = {c.topic: c.msgtype for c in reader.connections}
        result["counts"] = {c.topic: c.msgcount for c in reader.connections}
        for connection, stamp, raw in reader.messages():
            result["stamps"].setdefault(connection.topic, []).append(stamp)
            if connection.topic == "/elevation_map":
                msg = reader.deserialize(raw, connection.msgtype)
                result["maps"].append(message_to_grid_map(msg))
    return result


@pytest.mark.parametrize(
    ("name", "options", "version"),
    [
        ("out.bag", {}, 1),
        ("out_mcap", {"storage": "mcap"}, 2),
        ("out_sqlite", {"storage": "sqlite3"}, 2),
        ("single.mcap", {}, 2),
        ("single.db3", {}, 2),
    ],
)
def test_written_bag_reads_back(tmp_path: Path, name: str, options: dict, version: int) -> None:
    path = tmp_path / name
    bag = _write(path, **options)
    assert bag.ros_version == version
    got = _read_back(path, version)
    assert got["types"] == {
        "/elevation_map": GRID_MAP_MSGTYPE,
        "/occupancy": "nav_msgs/msg/OccupancyGrid",
    }
    assert got["counts"] == {"/elevation_map": 3, "/occupancy": 1}
    assert got["stamps"] == {"/elevation_map": STAMPS, "/occupancy": STAMPS[:1]}
    for k, m in enumerate(got["maps"]):
        assert m.timestamp == STAMPS[k]
        assert np.isnan(m["elevation"][0, 0]) and m["elevation"][1, 1] == k
    # nothing but the output is left behind
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_ros2_metadata_is_what_ros2_bag_expects(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    _write(path, storage="mcap")
    assert sorted(p.name for p in path.iterdir()) == ["bag.mcap", "metadata.yaml"]
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag.mcap"]
    assert info["message_count"] == 4
    assert info["starting_time"]["nanoseconds_since_epoch"] == STAMPS[0]
    assert info["duration"]["nanoseconds"] == STAMPS[-1] - STAMPS[0]
    assert info["files"][0]["path"] == "bag.mcap"
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    grid = topics["/elevation_map"]
    assert grid["message_count"] == 3
    assert grid["topic_metadata"]["type"] == GRID_MAP_MSGTYPE
    assert grid["topic_metadata"]["serialization_format"] == "cdr"
    assert grid["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    (qos,) = grid["topic_metadata"]["offered_qos_profiles"]
    assert qos["durability"] == "transient_local" and qos["reliability"] == "reliable"
    (qos,) = topics["/occupancy"]["topic_metadata"]["offered_qos_profiles"]
    assert qos["durability"] == "volatile"


def test_ros1_latching_header(tmp_path: Path) -> None:
    path = tmp_path / "l.bag"
    _write(path)
    with Rosbag1Reader(path) as reader:
        latching = {c.topic: c.ext.latching for c in reader.connections}
    assert latching == {"/elevation_map": 1, "/occupancy": 0}


@pytest.mark.parametrize("name", ["x.bag", "x_folder"])
def test_existing_output_is_refused_and_untouched(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    _write(path)
    before = sorted(
        (p.name, p.stat().st_size) for p in ([path] if path.is_file() else path.iterdir())
    )
    with pytest.raises(OutputError, match="exists; pass --overwrite"):
        _write(path)
    after = sorted(
        (p.name, p.stat().st_size) for p in ([path] if path.is_file() else path.iterdir())
    )
    assert before == after
    with BagWriter(path, overwrite=True) as bag:
        bag.add_topic("/only", "std_msgs/msg/String")
        bag.write("/only", 5, bag.typestore.types["std_msgs/msg/String"](data="new"))
    got = _read_back(path, 1 if name.endswith(".bag") else 2)
    assert got["counts"] == {"/only": 1}
    assert [p.name for p in tmp_path.iterdir()] == [name]


@pytest.mark.parametrize("name", ["crash.bag", "crash_folder", "crash.mcap"])
def test_exception_mid_write_leaves_nothing(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    with pytest.raises(RuntimeError, match="boom"), BagWriter(path) as bag:
        bag.add_topic("/elevation_map", GRID_MAP_MSGTYPE)
        bag.write("/elevation_map", 1, grid_map_to_message(_map(1.0), bag.typestore))
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_exception_mid_write_keeps_previous_output(tmp_path: Path) -> None:
    path = tmp_path / "keep.bag"
    _write(path)
    before = path.read_bytes()
    with pytest.raises(RuntimeError), BagWriter(path, overwrite=True) as bag:
        bag.add_topic("/x", "std_msgs/msg/String")
        raise RuntimeError("boom")
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.bag"]


def test_interrupt_finalizes_what_was_written(tmp_path: Path) -> None:
    path = tmp_path / "partial"
    with pytest.raises(KeyboardInterrupt), BagWriter(path, storage="sqlite3") as bag:
        bag.add_topic("/elevation_map", GRID_MAP_MSGTYPE)
        bag.write("/elevation_map", 7, grid_map_to_message(_map(1.0), bag.typestore))
        raise KeyboardInterrupt
    got = _read_back(path, 2)
    assert got["counts"] == {"/elevation_map": 1} and got["stamps"]["/elevation_map"] == [7]


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"ROS 1 bag needs a \.bag name"):
        BagWriter(tmp_path / "x", ros_version=1)
    with pytest.raises(ValueError, match="typestore holds ROS 2 types, the bag is ROS 1"):
        BagWriter(tmp_path / "x.bag", typestore=get_typestore(2))
    with pytest.raises(ValueError, match="unknown storage"):
        BagWriter(tmp_path / "x", storage="zip")
    with BagWriter(tmp_path / "y") as bag:
        with pytest.raises(ValueError, match="not in the typestore"):
            bag.add_topic("/a", "nope_msgs/msg/Nothing")
        bag.add_topic("/a", "std_msgs/msg/String")
        with pytest.raises(ValueError, match="already holds"):
            bag.add_topic("/a", "std_msgs/msg/Int32")


def test_atomic_output(tmp_path: Path) -> None:
    target = tmp_path / "maps.npz"
    with pytest.raises(ZeroDivisionError), atomic_output(target) as tmp:
        tmp.write_bytes(b"half")
        _ = 1 / 0
    assert list(tmp_path.iterdir()) == []
    with atomic_output(target) as tmp:
        assert tmp.parent != tmp_path and not target.exists()
        tmp.write_bytes(b"whole")
    assert target.read_bytes() == b"whole"
    with pytest.raises(OutputError, match="exists"), atomic_output(target):
        pass
    with atomic_output(target, overwrite=True) as tmp:
        tmp.write_bytes(b"new")
    assert target.read_bytes() == b"new"
    assert [p.name for p in tmp_path.iterdir()] == ["maps.npz"]


@pytest.mark.parametrize("name", ["g.bag", "g.mcap"])
def test_write_grid_map(tmp_path: Path, name: str) -> None:
    m = _map(3.0)
    m.add("extra", 1.0)
    m.timestamp = 77
    with BagWriter(tmp_path / name) as bag:
        bag.write_grid_map("/elevation_map", m, layers=["elevation"], latched=True)
        bag.write_grid_map("/elevation_map", m, stamp_ns=99)
    got = _read_back(tmp_path / name, 1 if name.endswith(".bag") else 2)
    assert got["stamps"] == {"/elevation_map": [77, 99]}
    assert [x.layers for x in got["maps"]] == [["elevation"], ["elevation", "extra"]]


def test_mcap_reads_with_the_mcap_package(tmp_path: Path) -> None:
    """An independent reader (what Foxglove uses): ros2msg schemas, cdr channels, QoS metadata."""
    from mcap.reader import make_reader

    _write(tmp_path / "f.mcap")
    with (tmp_path / "f.mcap").open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        channels = {c.topic: c for c in summary.channels.values()}
        stamps = [m.log_time for _, _, m in reader.iter_messages(topics=["/elevation_map"])]
    assert schemas == {GRID_MAP_MSGTYPE: "ros2msg", "nav_msgs/msg/OccupancyGrid": "ros2msg"}
    assert {t: c.message_encoding for t, c in channels.items()} == {
        "/elevation_map": "cdr",
        "/occupancy": "cdr",
    }
    assert "transient_local" in channels["/elevation_map"].metadata["offered_qos_profiles"]
    assert summary.statistics.message_count == 4
    assert stamps == STAMPS


@pytest.mark.parametrize("name", ["out.bag", "out_folder", "m.npz"])
def test_output_below_a_file_names_the_file(tmp_path: Path, name: str) -> None:
    blocker = tmp_path / "notes.txt"
    blocker.write_text("a file, not a folder")
    target = blocker / "sub" / name
    with pytest.raises(OutputError) as info:
        if name.endswith(".npz"):
            with atomic_output(target) as tmp:
                tmp.write_bytes(b"x")
        else:
            with BagWriter(target):
                pass
    assert str(info.value) == f"{target}: cannot write here ({blocker} is not a folder)"
    assert blocker.read_text() == "a file, not a folder"
