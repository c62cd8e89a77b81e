"""open_log on real logs of every format, on broken inputs, and on small logs written here."""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import Writer as Ros2Writer

from gridmap.errors import LogReadError
from gridmap.io.reader import open_log
from gridmap.io.typestore import get_typestore, make_header

ROSBAG2 = [
    "mcap_cdr_test",
    "mcap_talker",
    "mcap_bag_with_topics_and_service_events",
    "sqlite3_talker",
    "sqlite3_cdr_test",
    "mcap_wrong_rmw_test",
]


def test_grid_map_demo_bag(shared_data: Path) -> None:
    with open_log(shared_data / "real" / "grid_map_demo.bag") as log:
        assert log.ros_version == 1
        assert log.topics["/grid_map"].msgtype == "grid_map_msgs/msg/GridMap"
        record = log.first_message("/grid_map")
    msg = record.msg
    assert msg.layers == ["elevation"]
    assert msg.info.resolution == pytest.approx(0.03)
    size = (
        round(msg.info.length_x / msg.info.resolution),
        round(msg.info.length_y / msg.info.resolution),
    )
    assert size == (40, 120)
    dims = msg.data[0].layout.dim
    assert [d.label for d in dims] == ["column_index", "row_index"]
    assert [d.size for d in dims] == [120, 40]
    assert len(msg.data[0].data) == 40 * 120
    assert msg.info.header.frame_id == "map"
    # ROS 1 GridMap keeps its header in info; the record's stamp comes from there
    stamp = msg.info.header.stamp
    assert record.stamp == stamp.sec * 10**9 + stamp.nanosec


@pytest.mark.parametrize("name", ROSBAG2)
def test_rosbag2_corpus_opens_or_fails_clearly(shared_data: Path, name: str) -> None:
    path = shared_data / "formats" / "rosbag2" / name
    if name == "mcap_wrong_rmw_test":
        # rosbags refuses the folder's metadata; its storage file opens, the folder through it,
        # and the topics are reported unreadable
        for target in (path, next(path.glob("*.mcap"))):
            with open_log(target) as log:
                assert set(log.unreadable) == {"/test_topic", "/array_topic"}
                assert all("wrong_format" in r for r in log.unreadable.values())
                assert log.message_count == 7
        return
    with open_log(path) as log:
        assert log.ros_version == 2
        decoded = sum(1 for _ in log.messages())
        unreadable = sum(log.topics[t].count for t in log.unreadable)
        # every message is decoded or belongs to a topic reported unreadable
        assert decoded + unreadable == log.message_count
        assert log.skipped == 0
        assert decoded > 0
        assert log.duration == log.end_time - log.start_time > 0


def test_service_events_decode_from_their_srv_definition(shared_data: Path) -> None:
    """rosbag2 stores 'request --- response' as the definition of service event topics; the
    events decode as ServiceEventInfo + request/response sequences of at most one element."""
    path = shared_data / "formats" / "rosbag2" / "mcap_bag_with_topics_and_service_events"
    with open_log(path) as log:
        assert log.unreadable == {}
        for topic in ("/test_service1/_service_event", "/test_service2/_service_event"):
            events = [r.msg for r in log.messages(topic)]
            assert [e.info.event_type for e in events] == [0, 3, 0, 3]  # sent, received
            assert [e.info.sequence_number for e in events] == [1, 1, 2, 2]
            for event in events:
                sent = event.info.event_type == 0
                assert (len(event.request), len(event.response)) == ((1, 0) if sent else (0, 1))
            assert events[0].request[0].string_value == ""
        assert log.skipped == 0


def test_single_storage_files_equal_their_folder(shared_data: Path) -> None:
    for name, suffix in (("mcap_talker", ".mcap"), ("sqlite3_talker", ".db3")):
        folder = shared_data / "formats" / "rosbag2" / name
        with open_log(folder) as log:
            from_folder = [(r.topic, r.log_time) for r in log.messages()]
        with open_log(next(folder.glob("*" + suffix))) as log:
            from_file = [(r.topic, r.log_time) for r in log.messages()]
            assert log.files[0].storage == suffix.lstrip(".").replace("db3", "sqlite3")
        assert from_folder == from_file
        assert len(from_folder) == 20
        assert [t for _, t in from_folder] == sorted(t for _, t in from_folder)


def test_folder_without_metadata_reads_its_storage_files(shared_data: Path, tmp_path: Path) -> None:
    src = next((shared_data / "formats" / "rosbag2" / "mcap_talker").glob("*.mcap"))
    shutil.copy(src, tmp_path / src.name)
    with open_log(tmp_path) as log:
        assert sum(1 for _ in log.messages("/topic")) == 10


def test_ouster_ros1_mcap(shared_data: Path) -> None:
    with open_log(shared_data / "real" / "ouster_os1_ros1.mcap") as log:
        assert log.ros_version == 1
        assert log.files[0].storage == "mcap"
        assert log.topics["/os1_cloud_node/points"].count == 2
        assert log.topics["/os1_cloud_node/points"].serialization_format == "ros1"
        assert log.topics["/rosout"].latched
        assert log.unreadable == {}
        tf = log.first_message("/tf_static").msg
        assert tf.transforms[0].header.frame_id == "os1_sensor"
        times = [r.log_time for r in log.messages()]
        assert times == sorted(times)
        assert len(times) == log.message_count
        assert times[0] == log.start_time and times[-1] == log.end_time


def test_truncated_bags_raise_one_line_errors(shared_data: Path, tmp_path: Path) -> None:
    # (MCAP files cut after a complete chunk are read up to the cut: see the next test)
    for src, sizes in (
        (shared_data / "real" / "luminar_lidar_odom.bag", (1_900_000, 3_827_000, 20)),
        (shared_data / "real" / "ouster_os1_ros1.mcap", (2_000_000, 1000, 20)),
        (shared_data / "formats" / "rosbag2" / "mcap_talker" / "talker.mcap", (1000, 20, 5)),
    ):
        data = src.read_bytes()
        for size in sizes:
            broken = tmp_path / f"cut_{size}{src.suffix}"
            broken.write_bytes(data[:size])
            with pytest.raises(LogReadError) as info, open_log(broken) as log:
                list(log.messages())
            text = str(info.value)
            assert str(broken) in text
            assert "\n" not in text
            assert "truncated" in text


def test_folder_with_unusable_metadata_reads_its_storage_files(
    sample_logs: Path, tmp_path: Path, caplog
) -> None:
    source = sample_logs / "sample_walk_mcap"
    with open_log(source) as log:
        expected = [(m.topic, m.log_time) for m in log.messages()]
    metadata = (source / "metadata.yaml").read_text()
    storage = (source / "sample_walk_mcap.mcap").read_bytes()
    cases = {
        "not_rosbag2": "just: [a, list]\n",
        "names_a_missing_file": metadata.replace("sample_walk_mcap.mcap", "gone.mcap"),
    }
    notes = {}
    for name, text in cases.items():
        folder = tmp_path / name
        folder.mkdir()
        (folder / "metadata.yaml").write_text(text)
        (folder / "sample_walk_mcap.mcap").write_bytes(storage)
        with open_log(folder) as log:
            assert [(m.topic, m.log_time) for m in log.messages()] == expected
            (file,) = log.files
            assert file.note.startswith("metadata.yaml not used: ")
            notes[name] = file.note
    assert notes["not_rosbag2"] == (
        "metadata.yaml not used: metadata.yaml has no 'rosbag2_bagfile_information' entry"
    )
    assert "gone.mcap" in notes["names_a_missing_file"]
    # metadata alone (no storage file) that is not rosbag2's: one line saying so
    alone = tmp_path / "alone"
    alone.mkdir()
    (alone / "metadata.yaml").write_text("just: [a, list]\n")
    with pytest.raises(LogReadError) as info:
        open_log(alone)
    assert str(info.value) == (
        f"{alone}: cannot read ROS 2 bag: metadata.yaml has no 'rosbag2_bagfile_information' entry"
    )
    # a broken storage file is reported once, as rosbags saw it, without a fallback warning
    sqlite = sample_logs / "sample_walk_sqlite3"
    broken = tmp_path / "broken_sqlite"
    broken.mkdir()
    (broken / "metadata.yaml").write_bytes((sqlite / "metadata.yaml").read_bytes())
    db = (sqlite / "sample_walk_sqlite3.db3").read_bytes()
    (broken / "sample_walk_sqlite3.db3").write_bytes(db[: len(db) // 2])
    caplog.clear()
    with pytest.raises(LogReadError) as info:
        open_log(broken)
    assert str(info.value).startswith(f"{broken}: cannot read ROS 2 bag: truncated or corrupt")
    assert "metadata.yaml not used" not in caplog.text
    # metadata without any storage file is still an error
    empty = tmp_path / "only_metadata"
    empty.mkdir()
    (empty / "metadata.yaml").write_text(metadata)
    with pytest.raises(LogReadError, match=r"only_metadata: .*missing"):
        open_log(empty)


def test_truncated_mcap_reads_the_complete_chunks(sample_logs: Path, tmp_path: Path) -> None:
    from mcap.reader import make_reader

    folder = sample_logs / "sample_walk_mcap"
    source = folder / "sample_walk_mcap.mcap"
    data = source.read_bytes()
    with source.open("rb") as stream:
        first = make_reader(stream).get_summary().chunk_indexes[0]
    with open_log(folder) as log:
        full = [(m.topic, m.log_time, m.stamp) for m in log.messages()]
    # the messages of chunk 1 (the recorder writes chunks in time order)
    expected = [m for m in full if m[1] <= first.message_end_time]
    assert 0 < len(expected) < len(full)

    chunk_end = first.chunk_start_offset + first.chunk_length
    for size in (chunk_end + 10, chunk_end + 500_000, len(data) - 10):
        cut = tmp_path / f"cut_{size}.mcap"
        cut.write_bytes(data[:size])
        with open_log(cut) as log:
            got = [(m.topic, m.log_time, m.stamp) for m in log.messages()]
            (file,) = log.files
            assert log.message_count == len(got)
            assert f"truncated at byte {size}" in file.note
            window = [m.log_time for m in log.messages("/tf", start=full[10][1], end=full[60][1])]
        if size < len(data) - 1000:
            assert got == expected
        else:  # only the summary section is cut: everything is there
            assert got == full
        low, high = full[10][1], full[60][1]
        assert window == [m[1] for m in full if m[0] == "/tf" and low <= m[1] <= high]

    # a bag folder whose storage file was cut (metadata.yaml written, say, by a copy)
    cut_folder = tmp_path / "cut_folder"
    cut_folder.mkdir()
    (cut_folder / "metadata.yaml").write_bytes((folder / "metadata.yaml").read_bytes())
    (cut_folder / source.name).write_bytes(data[: chunk_end + 10])
    with open_log(cut_folder) as log:
        assert [(m.topic, m.log_time, m.stamp) for m in log.messages()] == expected

    # cut inside the first chunk: nothing complete to read
    early = tmp_path / "early.mcap"
    early.write_bytes(data[: chunk_end - 10])
    with pytest.raises(LogReadError) as info:
        open_log(early)
    assert str(info.value) == (
        f"{early}: MCAP file is truncated (ends at byte {chunk_end - 10} without its footer) "
        "and holds no complete message or chunk"
    )


def test_truncated_ros1_mcap_decodes_like_the_whole(shared_data: Path, tmp_path: Path) -> None:
    source = shared_data / "real" / "ouster_os1_ros1.mcap"
    cut = tmp_path / "ouster_cut.mcap"
    cut.write_bytes(source.read_bytes()[:-100])  # summary section lost, both chunks complete
    with open_log(source) as whole, open_log(cut) as part:
        assert part.ros_version == 1 and part.topics == whole.topics
        a = [(m.topic, m.log_time) for m in whole.messages()]
        b = [(m.topic, m.log_time) for m in part.messages()]
        assert a == b and len(a) == 273
        cloud_a = whole.first_message("/os1_cloud_node/points").msg
        cloud_b = part.first_message("/os1_cloud_node/points").msg
        assert bytes(cloud_a.data) == bytes(cloud_b.data)


def test_truncated_and_unindexed_ros1_bags_say_so(shared_data: Path, tmp_path: Path) -> None:
    data = (shared_data / "real" / "luminar_lidar_odom.bag").read_bytes()
    # cuts before the first chunk, inside a chunk's header, in the middle of a message record
    # (the file's index lies at the end: every cut loses it)
    for size in (5000, 760_700, 1_600_000, len(data) - 10):
        cut = tmp_path / f"cut_{size}.bag"
        cut.write_bytes(data[:size])
        with pytest.raises(LogReadError) as info:
            open_log(cut)
        text = str(info.value)
        assert text.startswith(f"{cut}: ROS 1 bag is truncated")
        assert "rosbag reindex" in text and "\n" not in text
        if size < len(data) - 1000:
            assert f"the file ends at byte {size}, before its index" in text
    # a bag whose recorder died before closing it: the header's index_pos is still 0
    where = data.index(b"index_pos=") + len(b"index_pos=")
    unindexed = tmp_path / "active.bag"
    unindexed.write_bytes(data[:where] + bytes(8) + data[where + 8 :])
    with pytest.raises(LogReadError, match=r"active\.bag: ROS 1 bag without index .*not closed"):
        open_log(unindexed)


def test_bad_inputs(tmp_path: Path, shared_data: Path) -> None:
    with pytest.raises(LogReadError, match="no such file"):
        open_log(tmp_path / "missing.bag")
    junk = tmp_path / "junk.bag"
    junk.write_text("hello")
    with pytest.raises(LogReadError, match="not a ROS log"):
        open_log(junk)
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(LogReadError, match="empty file"):
        open_log(tmp_path / "empty.mcap")
    (tmp_path / "folder").mkdir()
    with pytest.raises(LogReadError, match="not a ROS 2 bag folder"):
        open_log(tmp_path / "folder")
    with (
        open_log(shared_data / "real" / "grid_map_demo.bag") as log,
        pytest.raises(LogReadError, match=r"no topic /nope .*topics: /grid_map"),
    ):
        list(log.messages("/nope"))
    with pytest.raises(LogReadError, match="mixes ROS 1 and ROS 2"):
        open_log(
            [
                shared_data / "real" / "grid_map_demo.bag",
                shared_data / "formats" / "rosbag2" / "mcap_talker",
            ]
        )


def _string_bag(
    path: Path, stamps: list[int], topic: str = "/chatter", corrupt: int | None = None
) -> None:
    store = get_typestore(1)
    string = store.types["std_msgs/msg/String"]
    with Ros1Writer(path) as writer:
        conn = writer.add_connection(topic, "std_msgs/msg/String", typestore=store)
        for i, stamp in enumerate(stamps):
            raw = store.serialize_ros1(string(data=f"{topic}:{i}"), "std_msgs/msg/String")
            if i == corrupt:
                raw = bytes([200, 0, 0, 0]) + bytes(raw[4:])  # string length beyond the data
            writer.write(conn, stamp, bytes(raw))


def test_corrupt_message_is_skipped_and_counted(tmp_path: Path, caplog) -> None:
    path = tmp_path / "corrupt.bag"
    _string_bag(path, [10, 20, 30], corrupt=1)
    with open_log(path) as log, caplog.at_level(logging.WARNING):
        data = [r.msg.data for r in log.messages()]
        assert data == ["/chatter:0", "/chatter:2"]
        assert log.skipped == 1
    assert "skipped a message on /chatter at 20 ns" in caplog.text


def test_several_files_merge_in_time_order_with_window(tmp_path: Path) -> None:
    _string_bag(tmp_path / "a.bag", [1, 4, 7], "/a")
    _string_bag(tmp_path / "b.bag", [2, 3, 8], "/b")
    with open_log([tmp_path / "a.bag", tmp_path / "b.bag"]) as log:
        assert [r.log_time for r in log.messages()] == [1, 2, 3, 4, 7, 8]
        assert log.start_time == 1 and log.end_time == 8 and log.duration == 7
        assert [r.log_time for r in log.messages(start=3, end=7)] == [3, 4, 7]
        assert [r.msg.data for r in log.messages("/b", start=3)] == ["/b:1", "/b:2"]
        assert set(log.topics) == {"/a", "/b"}
        assert list(log.messages([])) == []
        assert list(log.messages(start=9)) == []


def test_header_stamp_window(tmp_path: Path) -> None:
    store = get_typestore(2)
    pose_type = store.types["geometry_msgs/msg/PoseStamped"]
    types = store.types
    pose = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    path = tmp_path / "poses"
    with Ros2Writer(path, version=8) as writer:
        conn = writer.add_connection("/pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        # header stamps run backwards relative to the log time
        for log_time, stamp in ((100, 30), (200, 20), (300, 10)):
            msg = pose_type(header=make_header(store, stamp, "map"), pose=pose)
            writer.write(
                conn, log_time, bytes(store.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))
            )
    with open_log(path) as log:
        records = list(log.messages(use_header_stamp=True, start=15, end=30))
        assert [(r.log_time, r.stamp) for r in records] == [(100, 30), (200, 20)]
        assert [r.log_time for r in log.messages(start=150)] == [200, 300]
        assert log.files[0].storage in ("sqlite3", "mcap")


def test_log_definition_differing_from_builtin_decodes_with_the_log_one(tmp_path: Path) -> None:
    """A bag whose std_msgs/String-like custom type shadows nothing still decodes; a custom
    type unknown to rosbags decodes from the definition stored in the bag."""
    store = get_typestore(1, [])
    defs = tmp_path / "my_msgs" / "msg"
    defs.mkdir(parents=True)
    (defs / "Reading.msg").write_text("Header header\nfloat32[] values\n")
    custom = get_typestore(1, [defs])
    reading = custom.types["my_msgs/msg/Reading"]
    path = tmp_path / "custom.bag"
    with Ros1Writer(path) as writer:
        conn = writer.add_connection("/r", "my_msgs/msg/Reading", typestore=custom)
        msg = reading(
            header=make_header(custom, 5_000_000_000, "s"), values=np.array([1.5, 2.5], np.float32)
        )
        writer.write(conn, 1, bytes(custom.serialize_ros1(msg, "my_msgs/msg/Reading")))
    assert "my_msgs/msg/Reading" not in store.fielddefs
    with open_log(path) as log:
        record = log.first_message("/r")
        assert record.stamp == 5_000_000_000
        np.testing.assert_array_equal(record.msg.values, [1.5, 2.5])
        assert "my_msgs/msg/Reading" in log.typestore.fielddefs


@pytest.mark.parametrize("mode", ["FILE", "MESSAGE"])
@pytest.mark.parametrize("storage", ["SQLITE3", "MCAP"])
def test_compressed_rosbag2_folders(tmp_path: Path, mode: str, storage: str) -> None:
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin

    store = get_typestore(2)
    string = store.types["std_msgs/msg/String"]
    path = tmp_path / "bag"
    writer = Ros2Writer(path, version=8, storage_plugin=getattr(StoragePlugin, storage))
    writer.set_compression(getattr(CompressionMode, mode), CompressionFormat.ZSTD)
    with writer:
        conn = writer.add_connection("/s", "std_msgs/msg/String", typestore=store)
        for i in range(5):
            raw = store.serialize_cdr(string(data=f"m{i}"), "std_msgs/msg/String")
            writer.write(conn, 100 + i, bytes(raw))
    with open_log(path) as log:
        assert [r.msg.data for r in log.messages()] == [f"m{i}" for i in range(5)]
        assert log.files[0].compression == f"zstd ({mode.lower()})"


def _write_mcap(path: Path, version: int, profile: str, with_summary: bool = True) -> np.ndarray:
    """An MCAP written with the plain mcap writer (not rosbags): 3 PointCloud2 messages."""
    from mcap.writer import IndexType, Writer

    from gridmap.io.pointcloud2 import array_to_pointcloud2

    store = get_typestore(version)
    msgtype = "sensor_msgs/msg/PointCloud2"
    xyz = np.arange(12, dtype=np.float32).reshape(4, 3) + 1
    with path.open("wb") as stream:
        options = (
            {}
            if with_summary
            else {
                "index_types": IndexType.NONE,
                "repeat_channels": False,
                "repeat_schemas": False,
                "use_statistics": False,
                "use_summary_offsets": False,
                "use_chunking": False,
            }
        )
        writer = Writer(stream, **options)
        writer.start(profile=profile)
        if version == 1:
            schema = writer.register_schema(
                "sensor_msgs/PointCloud2", "ros1msg", store.generate_msgdef(msgtype)[0].encode()
            )
            channel = writer.register_channel("/cloud", "ros1", schema, {"latching": "1"})
        else:
            definition = store.generate_msgdef(msgtype, ros_version=2)[0]
            schema = writer.register_schema(msgtype, "ros2msg", definition.encode())
            channel = writer.register_channel("/cloud", "cdr", schema)
        for i in range(3):
            msg = array_to_pointcloud2(store, xyz * (i + 1), frame_id="f", stamp=i * 10)
            raw = (store.serialize_ros1 if version == 1 else store.serialize_cdr)(msg, msgtype)
            writer.add_message(channel, log_time=100 + i, data=bytes(raw), publish_time=100 + i)
        writer.finish()
    return xyz


@pytest.mark.parametrize(
    ("version", "profile", "summary"),
    [(1, "ros1", True), (1, "ros1", False), (2, "", True), (2, "", False)],
)
def test_mcap_written_by_other_tools(
    tmp_path: Path, version: int, profile: str, summary: bool
) -> None:
    from gridmap.io.pointcloud2 import pointcloud2_to_array

    path = tmp_path / "cloud.mcap"
    xyz = _write_mcap(path, version, profile, summary)
    with open_log(path) as log:
        assert log.ros_version == version
        assert log.topics["/cloud"].count == 3
        assert log.topics["/cloud"].latched == (version == 1)
        records = list(log.messages())
        assert [r.log_time for r in records] == [100, 101, 102]
        assert [r.stamp for r in records] == [0, 10, 20]
        for i, record in enumerate(records):
            np.testing.assert_array_equal(pointcloud2_to_array(record.msg).xyz, xyz * (i + 1))
        assert (log.start_time, log.end_time) == (100, 102)


def test_sqlite3_bag_without_definitions_uses_builtin_and_msg_paths(tmp_path: Path) -> None:
    """Old (pre-Iron) sqlite3 bags store no definitions: known types decode from the built-in
    store, unknown ones are reported until --msg-path supplies them."""
    import sqlite3

    defs = tmp_path / "defs" / "my_msgs" / "msg"
    defs.mkdir(parents=True)
    (defs / "Level.msg").write_text("float64 value\nstring unit\n")
    store = get_typestore(2, [defs])
    path = tmp_path / "old"
    with Ros2Writer(path, version=8) as writer:
        a = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        b = writer.add_connection("/level", "my_msgs/msg/Level", typestore=store)
        string = store.types["std_msgs/msg/String"](data="hi")
        level = store.types["my_msgs/msg/Level"](value=2.5, unit="m")
        writer.write(a, 1, bytes(store.serialize_cdr(string, "std_msgs/msg/String")))
        writer.write(b, 2, bytes(store.serialize_cdr(level, "my_msgs/msg/Level")))
    database = next(path.glob("*.db3"))
    with sqlite3.connect(database) as connection:
        connection.execute("DELETE FROM message_definitions")
    with open_log(path) as log:
        assert list(log.unreadable) == ["/level"]
        assert "--msg-path" in log.unreadable["/level"]
        assert [r.msg.data for r in log.messages()] == ["hi"]
    with open_log(path, msg_paths=[tmp_path / "defs"]) as log:
        assert log.unreadable == {}
        record = log.first_message("/level")
        assert (record.msg.value, record.msg.unit) == (2.5, "m")
    # garbage stored definitions: the built-in one is used where there is one
    with sqlite3.connect(database) as connection:
        connection.execute(
            "INSERT INTO message_definitions (topic_type, encoding, encoded_message_definition,"
            " type_description_hash) VALUES (?, 'ros2msg', 'float64[ x', ''), (?, 'ros2msg',"
            " 'float64[ x', '')",
            ("std_msgs/msg/String", "my_msgs/msg/Level"),
        )
    with open_log(path) as log:
        assert list(log.unreadable) == ["/level"]
        assert "cannot be parsed" in log.unreadable["/level"]
        assert log.first_message("/chatter").msg.data == "hi"


def test_two_interleaved_iterators_on_one_log(shared_data: Path) -> None:
    """Replay reads /tf alongside the clouds: two live iterators must not disturb each other."""
    for name, first, second in (
        ("ouster_os1_ros1.mcap", "/os1_cloud_node/imu", "/os1_node/lidar_packets"),
        ("luminar_lidar_odom.bag", "/base_scan", "/luminar_pointcloud"),
    ):
        with open_log(shared_data / "real" / name) as log:
            a, b = log.messages(first), log.messages(second)
            got_a, got_b = [], []
            for x, y in zip(a, b, strict=False):  # the first topic is the shorter one
                got_a.append(x.log_time)
                got_b.append(y.log_time)
            got_a += [x.log_time for x in a]
            got_b += [y.log_time for y in b]
            assert got_a == [r.log_time for r in log.messages(first)]
            assert got_b == [r.log_time for r in log.messages(second)]
            assert len(got_a) == log.topics[first].count


def test_a_log_given_twice_is_read_once(sample_logs: Path, tmp_path: Path, caplog) -> None:
    bag = sample_logs / "sample_walk.bag"
    folder = sample_logs / "sample_walk_mcap"
    inner = folder / "sample_walk_mcap.mcap"
    with open_log(bag) as log:
        count = log.message_count
    assert count == 445  # sample_logs/README: 41 + 1 + 201 + 201 + 1
    relative = Path(os.path.relpath(bag))  # the same file spelled differently
    with open_log([bag, relative]) as log:
        assert log.message_count == count and len(log.files) == 1
        assert sum(1 for _ in log.messages()) == count
    assert "given twice" in caplog.text
    with open_log([folder, inner]) as log:
        assert log.message_count == count and [f.path for f in log.files] == [folder]
    with pytest.raises(LogReadError, match="give the folder or its files, not both"):
        open_log([inner, folder])


def test_files_cut_inside_their_magic_say_truncated(sample_logs: Path, tmp_path: Path) -> None:
    bag = (sample_logs / "sample_walk.bag").read_bytes()
    mcap = (sample_logs / "sample_walk_mcap" / "sample_walk_mcap.mcap").read_bytes()
    for data, kind, suffix in ((bag, "ROS 1 bag", ".bag"), (mcap, "MCAP file", ".mcap")):
        for size in (4, 7):
            path = tmp_path / f"cut{size}{suffix}"
            path.write_bytes(data[:size])
            with pytest.raises(LogReadError) as info:
                open_log(path)
            assert str(info.value) == f"{path}: {kind} truncated after {size} bytes"
    short = tmp_path / "hash.bag"
    short.write_bytes(b"#!")  # too short to tell: not claimed as a cut bag
    with pytest.raises(LogReadError, match="not a ROS log"):
        open_log(short)


def test_truncated_mcap_out_of_order_comes_out_sorted(tmp_path: Path) -> None:
    from mcap.writer import Writer

    store = get_typestore(2)
    string = store.types["std_msgs/msg/String"]
    times = [50, 30, 100, 80, 200, 190, 195, 300, 260, 400]  # at most 50 ns late
    path = tmp_path / "late.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream, chunk_size=64)  # a chunk every message or two
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        channel = writer.register_channel("/chatter", "cdr", schema)
        for k, time in enumerate(times):
            data = bytes(store.serialize_cdr(string(data=f"m{k}"), "std_msgs/msg/String"))
            writer.add_message(channel, log_time=time, data=data, publish_time=time)
        writer.finish()
    cut = tmp_path / "late_cut.mcap"
    cut.write_bytes(path.read_bytes()[:-20])  # the footer is gone, every chunk is complete
    with open_log(cut) as log:
        assert "truncated" in log.files[0].note
        got = [(m.log_time, m.msg.data) for m in log.messages()]
        assert got == sorted((t, f"m{k}") for k, t in enumerate(times))
        window = [m.log_time for m in log.messages(start=80, end=195)]
        assert window == [t for t in sorted(times) if 80 <= t <= 195]
        assert log.first_message("/chatter").log_time == 30


@pytest.mark.parametrize("compress", [False, True])
def test_mcap_overlapping_chunks_come_out_as_rosbags_orders_them(tmp_path: Path, compress) -> None:
    """Messages written out of time order land in chunks whose time ranges overlap; gridmap's
    chunk reader (memoryviews, only overlapping chunks open) yields exactly what rosbags' own
    MCAP storage yields, in the same order (ties included), for the whole log and a window."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
    from rosbags.rosbag2.storage_mcap import McapReader

    store = get_typestore(2)
    string = store.types["std_msgs/msg/String"]
    rng = np.random.default_rng(3)
    path = tmp_path / "jumbled"
    writer = Ros2Writer(path, version=8, storage_plugin=StoragePlugin.MCAP)
    if compress:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        a = writer.add_connection("/a", "std_msgs/msg/String", typestore=store)
        b = writer.add_connection("/b", "std_msgs/msg/String", typestore=store)
        for i in range(120):  # ~300 kB each: chunks of about four messages
            stamp = int(1_000 + 10 * i + rng.integers(-60, 60))  # jittered, with ties
            payload = f"{i}:" + "x" * int(rng.integers(200_000, 400_000))
            raw = store.serialize_cdr(string(data=payload), "std_msgs/msg/String")
            writer.write(a if i % 3 else b, stamp, bytes(raw))
    storage_file = next(path.glob("*.mcap"))
    reference = McapReader(storage_file)
    reference.open()
    try:
        for window in ((None, None), (1_300, 1_800), (None, 1_500)):
            with open_log(path) as log:
                start, end = window
                ours = [
                    (r.topic, r.log_time, r.msg.data.split(":")[0])
                    for r in log.messages(["/a", "/b"], start=start, end=end)
                ]
            stop = None if end is None else end + 1
            expected = [
                (c.topic, t, string_data.split(":")[0])
                for c, t, d in reference.messages(reference.connections, start, stop)
                for string_data in [store.deserialize_cdr(d, "std_msgs/msg/String").data]
            ]
            assert ours == expected
            assert len(ours) > 10
        with open_log(path) as log:  # the chunks really overlap
            times = [r.log_time for r in log.messages(["/a", "/b"])]
        assert times == sorted(times) and len(set(times)) < len(times)
    finally:
        reference.close()


def test_large_records_are_memory_mapped_and_truncation_is_still_an_error(tmp_path: Path) -> None:
    import io

    from rosbags.rosbag2 import storage_mcap

    from gridmap.io.reader import _MAP_MIN_BYTES, _read_at

    payload = np.random.default_rng(0).integers(0, 256, 3 * _MAP_MIN_BYTES, dtype=np.uint8)
    path = tmp_path / "records.bin"
    path.write_bytes(payload.tobytes())
    offset, size = 12_345, 2 * _MAP_MIN_BYTES  # not at a page boundary
    with path.open("rb") as bio:
        mapped = _read_at(bio, offset, size)
        assert isinstance(mapped, memoryview) and mapped.readonly
        assert bytes(mapped) == payload[offset : offset + size].tobytes()
        assert bytes(_read_at(bio, 7, 4)) == payload[7:11].tobytes()  # small: a plain read
        with pytest.raises(storage_mcap.ReaderError, match="Truncated record at offset"):
            _read_at(bio, 2 * _MAP_MIN_BYTES, 2 * _MAP_MIN_BYTES)
    # no file descriptor: read as before
    data = _read_at(io.BytesIO(payload.tobytes()), offset, size)
    assert bytes(data) == payload[offset : offset + size].tobytes()
