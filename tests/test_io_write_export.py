"""``gridmap export`` end to end through click's CliRunner; outputs read back independently."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image
from rosbags.highlevel import AnyReader

from gridmap.grid_map import GridMap
from gridmap.io.grid_map_msg import GRID_MAP_MSGTYPE, grid_map_to_message, message_to_grid_map
from gridmap.io.images import grid_map_from_image
from gridmap.io.npz import load_npz
from gridmap.io.typestore import get_typestore
from gridmap.io.writer import BagWriter
from gridmap_cli.main import cli


def _run(*args: str | Path):
    return CliRunner().invoke(cli, ["export", *map(str, args)])


def _messages(path: Path, version: int) -> dict[str, list]:
    out: dict[str, list] = {}
    with AnyReader([path], default_typestore=get_typestore(version)) as reader:
        for connection, stamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            out.setdefault(connection.topic, []).append((stamp, connection.msgtype, msg))
    return out


def _raw_messages(path: Path) -> list[bytes]:
    with AnyReader([path]) as reader:
        return [bytes(raw) for _, _, raw in reader.messages()]


def _map(k: int) -> GridMap:
    m = GridMap(["elevation", "variance"])
    m.set_geometry((0.6, 0.4), 0.1, (k * 0.1, 0.0))
    m["elevation"][:] = np.arange(24, dtype=np.float32).reshape(6, 4) + k
    m["elevation"][1, 2] = np.nan
    m["variance"][:] = 0.01 * k
    m.frame_id = "odom"
    m.timestamp = (k + 1) * 1_000_000_000
    return m


@pytest.fixture
def multi_log(tmp_path: Path) -> Path:
    """A ROS 2 log: 3 maps on /a, 1 map on /b."""
    path = tmp_path / "multi.mcap"
    with BagWriter(path) as bag:
        for k in range(3):
            bag.write("/a", (k + 1) * 10**9, grid_map_to_message(_map(k), bag.typestore))
        bag.write("/b", 5 * 10**9, grid_map_to_message(_map(9), bag.typestore))
    return path


def test_demo_bag_to_everything(shared_data: Path, tmp_path: Path) -> None:
    demo = shared_data / "real" / "grid_map_demo.bag"
    result = _run(
        demo,
        "--png", tmp_path / "png",
        "--bag", tmp_path / "ros2",
        "--occupancy-grid", "--pointcloud", "--foxglove-grid",
        "--npz", tmp_path / "m.npz",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    original = message_to_grid_map(_messages(demo, 1)["/grid_map"][0][2])
    elevation = original.get_unwrapped("elevation")

    with Image.open(tmp_path / "png" / "elevation.png") as pil:
        pixels = np.asarray(pil)
    assert pixels.shape == (40, 120) and pixels.dtype == np.uint16
    np.testing.assert_array_equal(pixels == 0, np.isnan(elevation))

    got = _messages(tmp_path / "ros2", 2)
    assert sorted(got) == [
        "/grid_map",
        "/grid_map/foxglove_grid",
        "/grid_map/occupancy_grid",
        "/grid_map/point_cloud",
    ]
    (_stamp, msgtype, msg) = got["/grid_map"][0]
    assert msgtype == GRID_MAP_MSGTYPE and hasattr(msg, "header")  # ROS 2 layout
    converted = message_to_grid_map(msg)
    assert converted["elevation"].tobytes() == original["elevation"].tobytes()
    cloud = got["/grid_map/point_cloud"][0][2]
    assert cloud.width == np.isfinite(elevation).sum()
    occupancy = got["/grid_map/occupancy_grid"][0][2]
    assert (occupancy.info.width, occupancy.info.height) == (40, 120)
    assert (np.asarray(occupancy.data) == -1).sum() == np.isnan(elevation).sum()

    (from_npz,) = load_npz(tmp_path / "m.npz")
    np.testing.assert_array_equal(from_npz.get_unwrapped("elevation"), elevation)
    assert from_npz.frame_id == "map" and from_npz.timestamp == original.timestamp


def test_ros1_to_ros2_and_back_is_byte_exact(shared_data: Path, tmp_path: Path) -> None:
    demo = shared_data / "real" / "grid_map_demo.bag"
    assert _run(demo, "--bag", tmp_path / "two.db3").exit_code == 0
    result = _run(tmp_path / "two.db3", "--bag", tmp_path / "back.bag")
    assert result.exit_code == 0, result.output
    assert _raw_messages(tmp_path / "back.bag") == _raw_messages(demo)


def test_topic_choice_and_selection(multi_log: Path, tmp_path: Path) -> None:
    result = _run(multi_log, "--npz", tmp_path / "x.npz")
    assert result.exit_code == 1
    assert "several GridMap topics (/a, /b); choose one with --topic" in result.output
    assert not (tmp_path / "x.npz").exists()

    result = _run(
        multi_log, "--topic", "/a", "--all", "--png", tmp_path / "png", "--layer", "elevation"
    )
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "png").iterdir()) == [
        "elevation_00000.png",
        "elevation_00001.png",
        "elevation_00002.png",
    ]

    result = _run(multi_log, "--topic", "/a", "--range", "1:", "--npz", tmp_path / "r.npz")
    assert result.exit_code == 0, result.output
    assert f"exported {multi_log} /a (2 of 3 messages: range 1:)" in result.output
    maps = load_npz(tmp_path / "r.npz")
    assert [m.timestamp for m in maps] == [2 * 10**9, 3 * 10**9]
    np.testing.assert_array_equal(
        maps[0].get_unwrapped("elevation"), _map(1).get_unwrapped("elevation")
    )

    result = _run(multi_log, "--topic", "/a", "--bag", tmp_path / "one.bag")  # default: the last
    assert result.exit_code == 0, result.output
    assert f"exported {multi_log} /a (1 of 3 messages: the last)" in result.output
    ((stamp, _, msg),) = _messages(tmp_path / "one.bag", 1)["/a"]
    assert stamp == 3 * 10**9 and msg.info.header.stamp.sec == 3  # ROS 1 layout

    result = _run(multi_log, "--topic", "/a", "--index", "5", "--npz", tmp_path / "y.npz")
    assert result.exit_code == 1 and result.output.strip() == (
        f"Error: {multi_log} /a: --index 5 is out of range: the topic has 3 messages "
        "(use 0..2, or -3..-1 from the end)"
    )
    result = _run(multi_log, "--topic", "/a", "--index", "-4", "--npz", tmp_path / "y.npz")
    assert result.exit_code == 1 and "--index -4 is out of range" in result.output
    assert (
        _run(multi_log, "--topic", "/a", "--index", "-3", "--npz", tmp_path / "first.npz").exit_code
        == 0
    )
    assert [m.timestamp for m in load_npz(tmp_path / "first.npz")] == [10**9]  # -3 is the first
    result = _run(multi_log, "--topic", "/b", "--range", "1:", "--npz", tmp_path / "w.npz")
    assert result.exit_code == 1 and result.output.strip() == (
        f"Error: {multi_log} /b: --range 1: selects nothing: the topic has 1 message (0..0)"
    )
    assert not (tmp_path / "w.npz").exists()
    result = _run(multi_log, "--topic", "b", "--npz", tmp_path / "relative.npz")
    assert result.exit_code == 0 and f"exported {multi_log} /b " in result.output
    result = _run(multi_log, "--topic", "/nope", "--npz", tmp_path / "y.npz")
    assert result.exit_code == 1 and "no topic /nope (GridMap topics: /a, /b)" in result.output
    result = _run(multi_log, "--topic", "/b", "--layer", "height", "--npz", tmp_path / "y.npz")
    assert (
        result.exit_code == 1 and "no layer height (layers: elevation, variance)" in result.output
    )


def test_refuses_to_overwrite(multi_log: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.bag"
    args = (multi_log, "--topic", "/b", "--bag", out, "--png", tmp_path / "png")
    assert _run(*args).exit_code == 0
    before = out.read_bytes()
    result = _run(*args)
    assert result.exit_code == 1
    assert (
        result.output.strip().splitlines()[-1]
        == f"Error: {out} exists; pass --overwrite to replace it"
    )
    assert out.read_bytes() == before
    result = _run(*args, "--overwrite")
    assert result.exit_code == 0, result.output


def test_failure_mid_export_leaves_no_bag(
    multi_log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from gridmap.io import conversions

    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("disk on fire")
        return original(*args, **kwargs)

    original = conversions.to_point_cloud
    monkeypatch.setattr(conversions, "to_point_cloud", failing)
    result = _run(multi_log, "--topic", "/a", "--all", "--bag", tmp_path / "out", "--pointcloud")
    assert result.exit_code != 0 and len(calls) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["multi.mcap"]  # no bag, no temporary


def test_image_to_bag(shared_data: Path, tmp_path: Path) -> None:
    terrain = shared_data / "real" / "grid_map_terrain.png"
    result = _run(
        terrain, "--resolution", "0.03", "--min", "-0.5", "--max", "1.0", "--position", "1", "2",
        "--color", "--bag", tmp_path / "terrain.bag", "--png", tmp_path / "png",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    ((_stamp, _, msg),) = _messages(tmp_path / "terrain.bag", 1)["/grid_map"]
    with AnyReader([tmp_path / "terrain.bag"]) as reader:  # latched, as image_to_gridmap's
        assert [c.ext.latching for c in reader.connections] == [1]
    m = message_to_grid_map(msg)
    expected = grid_map_from_image(terrain, 0.03, -0.5, 1.0, (1.0, 2.0), color_layer="color")
    assert m.layers == ["elevation", "color"]
    np.testing.assert_allclose(m.position, (1.0, 2.0))
    assert m["elevation"].tobytes() == expected["elevation"].tobytes()
    assert m["color"].tobytes() == expected["color"].tobytes()
    assert sorted(p.name for p in (tmp_path / "png").iterdir()) == ["color.png", "elevation.png"]

    # the gridmap-written PNG carries its geometry and range: no options needed to read it back
    result = _run(tmp_path / "png" / "elevation.png", "--npz", tmp_path / "again.npz")
    assert result.exit_code == 0, result.output
    (again,) = load_npz(tmp_path / "again.npz")
    np.testing.assert_allclose(again.position, (1.0, 2.0))
    step = 1.5 / 65534
    diff = np.abs(again.get_unwrapped("elevation") - expected.get_unwrapped("elevation"))
    assert np.nanmax(diff) <= step / 2 + 1e-6
    np.testing.assert_array_equal(np.isnan(diff), np.isnan(expected.get_unwrapped("elevation")))


def test_image_needs_resolution_and_range(tmp_path: Path) -> None:
    path = tmp_path / "plain.png"
    Image.fromarray(np.zeros((3, 2), dtype=np.uint8)).save(path)
    result = _run(path, "--bag", tmp_path / "x.bag")
    assert result.exit_code == 1 and "resolution" in result.output
    result = _run(path, "--resolution", "0.1", "--bag", tmp_path / "x.bag")
    assert result.exit_code == 1 and "--min and --max" in result.output
    assert not (tmp_path / "x.bag").exists()


def test_usage_errors(multi_log: Path, tmp_path: Path) -> None:
    result = _run(multi_log, "--topic", "/a")
    assert result.exit_code == 2 and "nothing to export" in result.output
    result = _run(multi_log, "--topic", "/a", "--all", "--index", "0", "--npz", tmp_path / "z.npz")
    assert result.exit_code == 2 and "only one of --index, --all and --range" in result.output
    result = _run(multi_log, "--pointcloud", "--npz", tmp_path / "z.npz")
    assert result.exit_code == 2 and "need --bag" in result.output
    not_a_log = tmp_path / "notes.txt"
    not_a_log.write_text("hello")
    result = _run(not_a_log, "--npz", tmp_path / "z.npz")
    assert (
        result.exit_code == 1 and "notes.txt" in result.output and "Traceback" not in result.output
    )


def test_filters_hook(multi_log: Path, tmp_path: Path) -> None:
    filters = pytest.importorskip("gridmap.filters")
    try:
        filters.load_filter_class("gridMapFilters/MathExpressionFilter")
    except Exception:
        pytest.skip("MathExpressionFilter plugin not installed")
    chain = tmp_path / "chain.yaml"
    chain.write_text(
        "grid_map_filters:\n"
        "  - name: double\n"
        "    type: gridMapFilters/MathExpressionFilter\n"
        "    params: {output_layer: double, expression: 2*elevation}\n"
    )
    result = _run(multi_log, "--topic", "/b", "--filters", chain, "--npz", tmp_path / "f.npz")
    assert result.exit_code == 0, result.output
    (m,) = load_npz(tmp_path / "f.npz")
    assert m.layers == ["elevation", "variance", "double"]
    np.testing.assert_array_equal(m.get_unwrapped("double"), 2 * _map(9).get_unwrapped("elevation"))
    # --layer selects after the filters ran
    result = _run(
        multi_log,
        "--topic",
        "/b",
        "--filters",
        chain,
        "--layer",
        "double",
        "--npz",
        tmp_path / "d.npz",
    )
    assert result.exit_code == 0, result.output
    assert load_npz(tmp_path / "d.npz")[0].layers == ["double"]
    chain.write_text("grid_map_filters: 3\n")
    result = _run(multi_log, "--topic", "/b", "--filters", chain, "--npz", tmp_path / "e.npz")
    assert (
        result.exit_code == 1 and "chain.yaml" in result.output and "Traceback" not in result.output
    )


def test_png_folder_that_cannot_be_made_is_one_line(multi_log: Path, tmp_path: Path) -> None:
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    result = _run(multi_log, "--topic", "/b", "--png", blocker / "sub" / "png")
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert result.output.strip() == (
        f"Error: {blocker / 'sub' / 'png'}: cannot create the PNG folder "
        f"({blocker} is not a folder)"
    )


def test_failed_export_removes_the_pngs_it_wrote(tmp_path: Path) -> None:
    log = tmp_path / "log.mcap"
    with BagWriter(log) as bag:
        bag.write("/a", 10**9, grid_map_to_message(_map(0), bag.typestore))
        broken = grid_map_to_message(_map(1), bag.typestore)
        broken.data[0].data = broken.data[0].data[:-1]  # 23 values for 24 cells
        bag.write("/a", 2 * 10**9, broken)
    kept = tmp_path / "out" / "keep.txt"
    kept.parent.mkdir()
    kept.write_text("user file")
    result = _run(log, "--all", "--png", tmp_path / "out" / "png", "--bag", tmp_path / "o.bag")
    assert result.exit_code == 1 and "message 1" in result.output
    # message 0's PNGs were written before message 1 failed; they are gone again, as is the
    # folder the run created; what was there before stays
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.mcap", "out"]
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["keep.txt"]


def test_latched_topics_stay_latched(tmp_path: Path) -> None:
    from rosbags.interfaces import QosDurability

    latched_log = tmp_path / "latched"
    with BagWriter(latched_log) as bag:
        bag.add_topic("/map", GRID_MAP_MSGTYPE, latched=True)
        bag.write("/map", 10**9, grid_map_to_message(_map(0), bag.typestore))
    result = _run(latched_log, "--bag", tmp_path / "one.bag", "--occupancy-grid")
    assert result.exit_code == 0, result.output
    with AnyReader([tmp_path / "one.bag"]) as reader:
        assert {c.topic: c.ext.latching for c in reader.connections} == {
            "/map": 1,
            "/map/occupancy_grid": 1,
        }
    result = _run(tmp_path / "one.bag", "--bag", tmp_path / "two")
    assert result.exit_code == 0, result.output
    with AnyReader([tmp_path / "two"]) as reader:
        (connection,) = reader.connections
        (qos,) = connection.ext.offered_qos_profiles
        assert qos.durability == QosDurability.TRANSIENT_LOCAL
    # a volatile input stays volatile
    plain = tmp_path / "plain.mcap"
    with BagWriter(plain) as bag:
        bag.write("/map", 10**9, grid_map_to_message(_map(0), bag.typestore))
    assert _run(plain, "--bag", tmp_path / "three.bag").exit_code == 0
    with AnyReader([tmp_path / "three.bag"]) as reader:
        assert [c.ext.latching for c in reader.connections] == [0]


def test_bad_numbers_are_refused_before_anything_is_written(
    multi_log: Path, shared_data: Path, tmp_path: Path
) -> None:
    png = tmp_path / "png"
    for args, message in (
        (("--min", "1", "--max", "0"), "--min 1 must be below --max 0"),
        (("--min", "0.5", "--max", "0.5"), "--min 0.5 must be below --max 0.5"),
        (("--min", "nan", "--max", "1"), "--min nan is not a finite number"),
        (("--max", "inf"), "--max inf is not a finite number"),
    ):
        result = _run(multi_log, "--topic", "/b", "--png", png, *args)
        assert result.exit_code == 2 and message in result.output, result.output
    assert not png.exists()
    # an inverted range on a log would have painted every cell black; a valid one does not
    assert (
        _run(multi_log, "--topic", "/b", "--png", png, "--min", "0", "--max", "30").exit_code == 0
    )
    with Image.open(png / "elevation.png") as pil:
        assert len(np.unique(np.asarray(pil))) > 20

    terrain = shared_data / "real" / "grid_map_terrain.png"
    base = (terrain, "--min", "0", "--max", "1", "--npz", tmp_path / "t.npz")
    result = _run(*base, "--resolution", "inf")
    assert result.exit_code == 2 and "--resolution inf is not a finite number" in result.output
    result = _run(*base, "--resolution", "0.1", "--layer", "a", "--layer", "b")
    assert result.exit_code == 2 and "give --layer once" in result.output
    assert not (tmp_path / "t.npz").exists()
    # for an image an inverted range is grid_map's inverted height mapping: white → --max
    inverted = (terrain, "--resolution", "0.1", "--min", "1", "--max", "0")
    assert _run(*inverted, "--npz", tmp_path / "inv.npz").exit_code == 0
    (m,) = load_npz(tmp_path / "inv.npz")
    expected = grid_map_from_image(terrain, 0.1, 1.0, 0.0)
    np.testing.assert_array_equal(m.get_unwrapped("elevation"), expected.get_unwrapped("elevation"))


def test_out_topic_must_be_a_ros_name(multi_log: Path, tmp_path: Path) -> None:
    for bad in ("my map", "/map/", "//map", "/2d/map", "map-1", ""):
        result = _run(multi_log, "--topic", "/b", "--out-topic", bad, "--bag", tmp_path / "o")
        assert result.exit_code == 2 and "is not a ROS topic name" in result.output, bad
    assert not (tmp_path / "o").exists()
    result = _run(multi_log, "--topic", "/b", "--out-topic", "robot_1/map", "--bag", tmp_path / "o")
    assert result.exit_code == 0, result.output
    assert list(_messages(tmp_path / "o", 2)) == ["/robot_1/map"]  # made absolute


def test_outputs_never_replace_the_input(multi_log: Path, tmp_path: Path) -> None:
    before = multi_log.read_bytes()
    for flag in ("--bag", "--npz", "--png"):
        result = _run(multi_log, "--topic", "/b", flag, multi_log, "--overwrite")
        assert result.exit_code == 1, result.output
        assert f"{flag} would replace the input {multi_log}" in result.output
    assert multi_log.read_bytes() == before
    # a bag folder named as the folder holding the input storage file
    folder = tmp_path / "bag"
    folder.mkdir()
    inner = folder / "inner.mcap"
    inner.write_bytes(before)
    result = _run(inner, "--topic", "/b", "--bag", folder, "--overwrite")
    assert result.exit_code == 1 and "would replace the input" in result.output
    assert inner.read_bytes() == before
    # a PNG folder around the input is fine: the input stays
    result = _run(inner, "--topic", "/b", "--png", folder)
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in folder.iterdir()) == [
        "elevation.png",
        "inner.mcap",
        "variance.png",
    ]


def test_no_grid_map_topic_says_what_the_log_holds(shared_data: Path, tmp_path: Path) -> None:
    result = _run(shared_data / "real" / "luminar_lidar_odom.bag", "--png", tmp_path / "p")
    assert result.exit_code == 1
    assert result.output.strip().endswith(
        "no grid_map_msgs/GridMap topic in the log (it holds LaserScan, Odometry, PointCloud2); "
        "`gridmap replay` builds elevation maps from its point clouds"
    )
    # a GridMap topic that cannot be decoded is named with the reason
    from mcap.writer import Writer

    path = tmp_path / "json.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("grid_map_msgs/msg/GridMap", "ros2msg", b"")
        channel = writer.register_channel("/map", "json", schema)
        writer.add_message(channel, log_time=1, data=b"{}", publish_time=1)
        writer.finish()
    result = _run(path, "--png", tmp_path / "p")
    assert result.exit_code == 1 and (
        "GridMap topic /map cannot be read: serialization format 'json' is not supported"
        in result.output
    )
    assert not (tmp_path / "p").exists()


def test_layers_with_colliding_file_names_get_distinct_pngs(tmp_path: Path) -> None:
    m = GridMap(["a/b", "a_b", "A_B", "elevation"])
    m.set_geometry((0.3, 0.2), 0.1, (0.0, 0.0))
    for k, name in enumerate(m.layers):
        m[name][:] = k
        m[name][0, 0] = 10.0  # a range, so every layer's grey levels show its value
    log = tmp_path / "log.mcap"
    with BagWriter(log) as bag:
        bag.write("/map", 1, grid_map_to_message(m, bag.typestore))
    result = _run(log, "--png", tmp_path / "png")
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in (tmp_path / "png").iterdir())
    assert names == ["A_B-3.png", "a_b-2.png", "a_b.png", "elevation.png"]
    for file, layer in (("a_b.png", "a/b"), ("a_b-2.png", "a_b"), ("A_B-3.png", "A_B")):
        back = grid_map_from_image(tmp_path / "png" / file)
        assert back.layers == [layer]
        assert float(back.get_unwrapped(layer)[1, 1]) == pytest.approx(m.layers.index(layer))


def test_png_of_a_moved_map_is_oriented_up_x_left_y(tmp_path: Path) -> None:
    m = GridMap(["elevation"])
    m.set_geometry((0.6, 0.4), 0.1, (0.0, 0.0))  # 6 x 4 cells
    m.move((0.23, -0.12))  # wraps the buffer; the centre snaps to (0.2, -0.1)
    assert tuple(m.start_index) != (0, 0)
    x, y = m.cell_positions()
    m["elevation"][:] = x + 10 * y  # every cell a distinct value, from its position only
    log = tmp_path / "moved.mcap"
    with BagWriter(log) as bag:
        bag.write("/map", 1, grid_map_to_message(m, bag.typestore))
    assert _run(log, "--png", tmp_path / "png").exit_code == 0
    with Image.open(tmp_path / "png" / "elevation.png") as pil:
        grey = np.asarray(pil).astype(np.float64)
    assert grey.shape == (6, 4)
    # pixel (r, c) is the cell at x = x_max - r·res, y = y_max - c·res (image up = +x, left = +y)
    rows, cols = np.meshgrid(np.arange(6), np.arange(4), indexing="ij")
    cx, cy = 0.2 + 0.25 - 0.1 * rows, -0.1 + 0.15 - 0.1 * cols
    value = cx + 10 * cy
    expected = np.rint((value - value.min()) / (value.max() - value.min()) * 65535)
    np.testing.assert_allclose(grey, expected, atol=1)


def test_npz_round_trip_and_bad_archives(tmp_path: Path) -> None:
    from gridmap.errors import LogReadError
    from gridmap.io.npz import save_npz

    maps = [_map(0), _map(1)]
    maps[1].move((0.25, 0.0))  # a wrapped buffer: the archive holds unwrapped layers
    save_npz(maps, tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as archive:  # the documented layout, read independently
        assert archive["layers/elevation"].shape == (2, 6, 4)
        np.testing.assert_array_equal(
            archive["layers/elevation"][1], maps[1].get_unwrapped("elevation")
        )
        np.testing.assert_array_equal(archive["timestamp"], [10**9, 2 * 10**9])
    back = load_npz(tmp_path / "m.npz")
    for a, b in zip(back, maps, strict=True):
        np.testing.assert_allclose(a.position, b.position)
        np.testing.assert_array_equal(a.get_unwrapped("elevation"), b.get_unwrapped("elevation"))
    junk = tmp_path / "junk.npz"
    junk.write_text("not an archive")
    with pytest.raises(LogReadError) as info:
        load_npz(junk)
    assert str(info.value) == f"{junk}: not a gridmap .npz archive (not a zip file)"
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(
        LogReadError, match=r"other\.npz: not a gridmap \.npz archive \(layer_names"
    ):
        load_npz(other)


def test_colour_layers_of_filters_export_as_rgb_pngs(tmp_path: Path) -> None:
    from gridmap.colors import pack_rgb

    m = GridMap(["elevation", "normal_color"])
    m.set_geometry((0.3, 0.2), 0.1, (0.0, 0.0))
    rgb = np.random.default_rng(3).integers(0, 256, (*m.size, 3))
    m["elevation"][:] = 1.0
    m.set_unwrapped("normal_color", pack_rgb(rgb))
    log = tmp_path / "log.mcap"
    with BagWriter(log) as bag:
        bag.write("/map", 1, grid_map_to_message(m, bag.typestore))
    result = _run(log, "--png", tmp_path / "png", "--png-mode", "color")
    assert result.exit_code == 0, result.output
    image = np.asarray(Image.open(tmp_path / "png" / "normal_color.png").convert("RGB"))
    # image up = +x (unwrapped row 0), left = +y (unwrapped column 0): the colours themselves
    np.testing.assert_array_equal(image, rgb)
