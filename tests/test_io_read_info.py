"""`gridmap info` through click's CliRunner on real logs and bad inputs."""

from __future__ import annotations

import re
from pathlib import Path

from click.testing import CliRunner

from gridmap_cli.main import cli


def run(*args: str):
    return CliRunner().invoke(cli, ["info", *args])


def test_info_grid_map_demo(shared_data: Path) -> None:
    result = run(str(shared_data / "real" / "grid_map_demo.bag"))
    assert result.exit_code == 0, result.output
    out = result.output
    assert "ROS version:  1" in out
    assert re.search(r"/grid_map\s+grid_map_msgs/msg/GridMap\s+1 msgs\s+ros1", out)
    assert "size 40 x 120 cells, resolution 0.03 m" in out
    assert "frame 'map'" in out
    assert "  layers (1): elevation\n" in out
    assert re.search(r"finite cells: \d+ of 4800\n", out)
    assert "Size:         30.8 KiB" in out  # 31589 bytes / 1024


def test_info_bag_folder_size_counts_its_files(tmp_path: Path, shared_data: Path) -> None:
    folder = tmp_path / "bag"
    folder.mkdir()
    source = shared_data / "formats" / "rosbag2" / "sqlite3_talker"
    total = 0
    for name in ("metadata.yaml", "talker.db3"):
        data = (source / name).read_bytes()
        (folder / name).write_bytes(data)
        total += len(data)
    out = run(str(folder)).output
    assert f"Size:         {total / 1024:.1f} KiB" in out


def test_group_help_lists_whole_short_help() -> None:
    out = CliRunner().invoke(cli, ["--help"]).output
    assert "info      Topics, counts and time span of a log; GridMap details." in out
    assert "export    GridMap messages of a log (or an image) to PNG, a bag or .npz." in out


def test_info_luminar_point_clouds(shared_data: Path) -> None:
    result = run(str(shared_data / "real" / "luminar_lidar_odom.bag"))
    assert result.exit_code == 0, result.output
    out = result.output
    assert "(rosbag1, lz4, 15 msgs)" in out
    assert "Duration:     7.588637635 s" in out
    assert re.search(r"/luminar_pointcloud\s+sensor_msgs/msg/PointCloud2\s+5 msgs", out)
    assert "fields: x:f32@0, y:f32@4, z:f32@8, intensity:f32@16" in out
    assert "points: 35707, point_step 32" in out
    size = (shared_data / "real" / "luminar_lidar_odom.bag").stat().st_size
    assert f"Size:         {size / 2**20:.1f} MiB" in out


def test_info_ouster_mcap_and_no_details(shared_data: Path) -> None:
    path = str(shared_data / "real" / "ouster_os1_ros1.mcap")
    out = run(path).output
    assert "points: 64 x 2048 = 131072 (organized), point_step 48" in out
    assert "Messages:     273" in out
    short = run(path, "--no-details")
    assert short.exit_code == 0
    assert "organized" not in short.output


def test_info_reports_unreadable_topics(shared_data: Path) -> None:
    folder = shared_data / "formats" / "rosbag2" / "mcap_wrong_rmw_test"
    for target in (next(folder.glob("*.mcap")), folder):  # the folder through its storage file
        result = run(str(target))
        assert result.exit_code == 0, result.output
        assert re.search(
            r"/test_topic\s+test_msgs/msg/BasicTypes\s+3 msgs\s+wrong_format\s+\[UNREADABLE\]",
            result.output,
        )
        assert "Unreadable topics:" in result.output
        assert "/array_topic: serialization format 'wrong_format' is not supported" in result.output
    assert "metadata.yaml not used: Serialization format {'wrong_format'}" in result.output


def test_info_service_events_bag(shared_data: Path) -> None:
    path = shared_data / "formats" / "rosbag2" / "mcap_bag_with_topics_and_service_events"
    result = run(str(path))
    assert result.exit_code == 0, result.output
    assert re.search(
        r"/test_service1/_service_event\s+test_msgs/srv/BasicTypes_Event\s+4 msgs", result.output
    )
    assert "Unreadable" not in result.output


def test_info_bad_inputs_exit_1_with_one_line(tmp_path: Path, shared_data: Path) -> None:
    junk = tmp_path / "junk.bag"
    junk.write_text("not a bag")
    cut = tmp_path / "cut.bag"
    cut.write_bytes((shared_data / "real" / "grid_map_demo.bag").read_bytes()[:5000])
    for path in (
        tmp_path / "missing.bag",
        junk,
        cut,
    ):
        result = run(str(path))
        assert result.exit_code == 1
        lines = result.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("Error: ")
        assert str(path) in lines[0]
        assert "Traceback" not in result.output


def test_info_point_cloud_file(shared_data: Path) -> None:
    result = run(str(shared_data / "real" / "outdoor_lidar_scan.pcd"))
    assert result.exit_code == 0, result.output
    assert "Points:       69088" in result.output
    assert "intensity" in result.output


def test_info_grid_map_layers_finite_counts_and_bad_lengths(tmp_path: Path) -> None:
    import numpy as np

    from gridmap.grid_map import GridMap
    from gridmap.io.grid_map_msg import grid_map_to_message
    from gridmap.io.writer import BagWriter

    names = [f"layer_with_a_long_name_{k}" for k in range(6)]
    m = GridMap(names)
    m.set_geometry((0.4, 0.3), 0.1, (0.0, 0.0))  # 4 x 3 = 12 cells
    for k, name in enumerate(names):
        m[name][:] = 1.0
        m[name].reshape(-1)[:k] = np.nan  # layer k has 12 - k finite cells
    path = tmp_path / "maps.bag"
    with BagWriter(path) as bag:
        msg = grid_map_to_message(m, bag.typestore)
        msg.data[5].data = msg.data[5].data[:10]
        bag.write("/map", 10**9, msg)
    out = run(str(path)).output
    lines = out.splitlines()
    (start,) = [k for k, line in enumerate(lines) if line.startswith("  layers (6): ")]
    assert all(len(line) <= 100 for line in lines[start:])
    # continuation lines are indented under the first item
    assert lines[start + 1].startswith(" " * len("  layers (6): ") + "layer_with_a_long_name_")
    text = " ".join(line.strip() for line in lines[start:])
    assert (
        "finite cells (of 12): layer_with_a_long_name_0 12, layer_with_a_long_name_1 11, "
        "layer_with_a_long_name_2 10, layer_with_a_long_name_3 9, layer_with_a_long_name_4 8, "
        "layer_with_a_long_name_5 5"
    ) in text  # the cut layer: its first 10 values hold 5 NaN
    assert "layer_with_a_long_name_5: 10 values for 12 cells!" in text


def test_info_on_images_says_what_export_would_make(shared_data: Path, tmp_path: Path) -> None:
    import numpy as np
    from PIL import Image

    terrain = shared_data / "real" / "grid_map_terrain.png"
    with Image.open(terrain) as pil:
        alpha = np.asarray(pil.convert("RGBA"))[..., 3]
    result = run(str(terrain))
    assert result.exit_code == 0, result.output
    out = result.output
    assert "Pixels:       500 x 500 (a map of 500 x 500 cells: rows along x)" in out
    assert "Kind:         8-bit colour with alpha" in out
    assert f"Transparent:  {int((alpha < 127).sum())} pixels (empty cells)" in out
    assert "none recorded: export needs --resolution, --min, --max" in out

    # a PNG written by export: 3 x 2 cells (rows along x), its recorded geometry and range
    log = tmp_path / "one.mcap"
    from gridmap.grid_map import GridMap
    from gridmap.io.grid_map_msg import grid_map_to_message
    from gridmap.io.writer import BagWriter

    m = GridMap(["elevation"])
    m.set_geometry((0.3, 0.2), 0.1, (1.5, -2.0))
    m["elevation"][:] = np.arange(6, dtype=np.float32).reshape(3, 2) * 0.25
    m.frame_id = "odom"
    with BagWriter(log) as bag:
        bag.write("/map", 1, grid_map_to_message(m, bag.typestore))
    exported = CliRunner().invoke(cli, ["export", str(log), "--png", str(tmp_path / "png")])
    assert exported.exit_code == 0, exported.output
    out = run(str(tmp_path / "png" / "elevation.png")).output
    assert "Pixels:       2 x 3 (a map of 3 x 2 cells: rows along x)" in out
    assert "Kind:         16-bit grey" in out
    assert "gridmap: layer 'elevation', grey16, values 0 .. 1.25" in out
    assert "Geometry:     0.1 m/px, centre (1.5, -2), frame 'odom'" in out

    mixed = run(str(terrain), str(log))
    assert mixed.exit_code == 2 and "not both" in mixed.output
    junk = tmp_path / "junk.png"
    junk.write_text("not an image")
    bad = run(str(junk))
    assert bad.exit_code == 1 and bad.output.startswith(f"Error: {junk}: not a readable image")


def test_info_still_summarizes_a_log_whose_first_cloud_is_corrupt(
    shared_data: Path, tmp_path: Path
) -> None:
    from rosbags.rosbag1 import Reader

    source = shared_data / "real" / "luminar_lidar_odom.bag"
    with Reader(source) as reader:
        first_chunk = reader.chunk_infos[0].pos
    data = bytearray(source.read_bytes())
    data[first_chunk + 3000 : first_chunk + 3100] = bytes(100)  # inside the lz4 payload
    broken = tmp_path / "broken.bag"
    broken.write_bytes(bytes(data))
    result = run(str(broken))
    assert result.exit_code == 0, result.output
    assert "Messages:     15" in result.output  # from the index, as ros2 bag info would
    assert re.search(
        r"PointCloud2 /luminar_pointcloud: first message cannot be read \(log is truncated or "
        r"corrupt \(.*LZ4.*\)\)",
        result.output,
    )
    assert "Traceback" not in result.output


def test_info_of_an_empty_log_has_no_start_and_end(tmp_path: Path) -> None:
    from gridmap.io.writer import BagWriter

    path = tmp_path / "empty"
    with BagWriter(path) as bag:
        bag.add_topic("/map", "grid_map_msgs/msg/GridMap")
    result = run(str(path))
    assert result.exit_code == 0, result.output
    assert "Start:        none (no messages)\nEnd:          none (no messages)\n" in result.output
    assert re.search(r"/map\s+grid_map_msgs/msg/GridMap\s+0 msgs", result.output)
