"""`gridmap demo` and `gridmap view` from the command line (click's CliRunner)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap.viz import RecordingContents
from gridmap_cli.main import cli


def run(*args):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def test_demo_without_name_lists_the_demos():
    result = run("demo")
    assert result.exit_code == 0
    for name in ("simple", "tutorial", "iterators", "image", "move"):
        assert name in result.output


def test_demo_simple_writes_the_recording(tmp_path):
    out = tmp_path / "simple.rrd"
    result = run("demo", "simple", "--rrd", str(out), "--duration", "0.1")
    assert result.exit_code == 0, result.output
    assert "Created map with size 1.200000 x 2.010000 m (40 x 67 cells)." in result.output
    assert "/world/map/mesh" in RecordingContents(out).entities


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["demo", "sunset"], "unknown demo 'sunset'; the demos are: simple, tutorial"),
        (["demo", "simple", "--steps", "3"], "demo 'simple' does not take --steps"),
        (["demo", "image", "--image", "/no/such.png"], "/no/such.png: no such image"),
        (["demo", "simple", "--rate", "0"], "'--rate': 0.0 is not in the range x>0.0"),
        (["demo", "move", "--duration", "-1"], "'--duration': -1.0 is not in the range x>0.0"),
        (["demo", "tutorial", "--steps", "0"], "'--steps': 0 is not in the range x>=1"),
        (["demo", "iterators", "--cells-per-frame", "0"], "'--cells-per-frame': 0 is not"),
        (
            ["demo", "image", "--min-height", "2", "--max-height", "1"],
            "--min-height 2 must be below --max-height 1",
        ),
    ],
)
def test_demo_bad_input_is_one_line(tmp_path, args, message):
    result = run(*args, "--rrd", str(tmp_path / "x.rrd"))
    assert result.exit_code != 0
    assert message in result.output
    assert "Traceback" not in result.output
    assert list(tmp_path.iterdir()) == []  # nothing half-written


def test_demo_refuses_to_overwrite(tmp_path):
    out = tmp_path / "s.rrd"
    out.write_bytes(b"keep")
    result = run("demo", "simple", "--rrd", str(out), "--duration", "0.1")
    assert result.exit_code == 1
    assert "--overwrite" in result.output
    assert out.read_bytes() == b"keep"


def test_demo_failing_half_way_keeps_the_old_recording_and_leaves_no_partial_file(
    tmp_path, monkeypatch
):
    import gridmap.viz
    from gridmap.errors import GridMapError

    real_log_grid_map = gridmap.viz.log_grid_map
    calls = []

    def log_twice_then_fail(*args, **kwargs):
        calls.append(1)
        if len(calls) > 2:
            raise GridMapError("simulated failure in the third frame")
        return real_log_grid_map(*args, **kwargs)

    monkeypatch.setattr(gridmap.viz, "log_grid_map", log_twice_then_fail)
    out = tmp_path / "s.rrd"
    out.write_bytes(b"keep")
    result = run("demo", "simple", "--rrd", str(out), "--duration", "0.2", "--overwrite")
    assert result.exit_code == 1
    assert "simulated failure" in result.output
    assert out.read_bytes() == b"keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.rrd"]  # no temporary left behind


def grid_map_message_values(bag):
    """The elevation values of the bag's GridMap, read with rosbags only (no gridmap code)."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        connection = next(c for c in reader.connections if c.topic == "/grid_map")
        _, _, raw = next(reader.messages([connection]))
        msg = reader.deserialize(raw, connection.msgtype)
    k = list(msg.layers).index("elevation")
    return np.asarray(msg.data[k].data, dtype=np.float32), msg.info.resolution


def test_view_of_grid_maps_demo_bag(shared_data, tmp_path):
    bag = shared_data / "real" / "grid_map_demo.bag"
    out = tmp_path / "view.rrd"
    config = tmp_path / "vis.yaml"
    config.write_text(
        "grid_map_visualizations:\n"
        "  - {name: mesh, type: height_field, params: {height_layer: elevation}}\n"
        "  - {name: points, type: point_cloud, params: {layer: elevation}}\n"
        "  - {name: occupancy, type: occupancy_grid,"
        " params: {layer: elevation, data_min: -0.2, data_max: 0.2}}\n"
        "  - {name: region, type: map_region}\n"
    )
    result = run("view", str(bag), "--config", str(config), "--rrd", str(out))
    assert result.exit_code == 0, result.output
    assert "1 GridMap message(s) from /grid_map" in result.output
    contents = RecordingContents(out)
    for entity in ("mesh", "points", "occupancy", "region", "layers/elevation"):
        assert f"/world/grid_map/{entity}" in contents.entities
    values, resolution = grid_map_message_values(bag)
    finite = np.sort(values[np.isfinite(values)])
    points = contents.array("/world/grid_map/points", "Points3D:positions")
    np.testing.assert_allclose(np.sort(points[:, 2]), finite)
    vertices = contents.array("/world/grid_map/mesh", "Mesh3D:vertex_positions")
    np.testing.assert_allclose(np.sort(vertices[:, 2]), finite)
    assert contents.scalar("/world/grid_map/occupancy", "GridMap:cell_size") == pytest.approx(
        resolution
    )
    # on the log's timeline at the map's header stamp (grid_map wrote it in 2016)
    times = contents.times("/world/grid_map/mesh", "Mesh3D:vertex_positions", "log_time")
    assert times[0] // 10**9 == 1462890071


def test_view_default_without_config(shared_data, tmp_path):
    out = tmp_path / "view.rrd"
    result = run("view", str(shared_data / "real" / "grid_map_demo.bag"), "--rrd", str(out))
    assert result.exit_code == 0, result.output
    entities = RecordingContents(out).entities
    assert "/world/grid_map/height_field" in entities
    assert "/world/grid_map/map_region" in entities


@pytest.mark.parametrize(
    ("yaml_text", "messages"),
    [
        (
            "grid_map_visualizations:\n  - {name: x, type: heightmap}\n",
            ["unknown type 'heightmap'", "point_cloud", "map_region"],
        ),
        (
            "grid_map_visualizations:\n  - {name: p, type: point_cloud, params: {layer: slope}}\n",
            ["layer 'slope' is not in the map", "elevation"],
        ),
    ],
)
def test_view_bad_config_is_one_line(shared_data, tmp_path, yaml_text, messages):
    config = tmp_path / "vis.yaml"
    config.write_text(yaml_text)
    out = tmp_path / "view.rrd"
    result = run(
        "view",
        str(shared_data / "real" / "grid_map_demo.bag"),
        "--config",
        str(config),
        "--rrd",
        str(out),
    )
    assert result.exit_code == 1
    assert str(config) in result.output
    for message in messages:
        assert message in result.output
    assert not out.exists()
    assert not list(tmp_path.glob("*.part"))


def test_view_log_without_grid_maps(shared_data, tmp_path):
    result = run(
        "view",
        str(shared_data / "real" / "luminar_lidar_odom.bag"),
        "--rrd",
        str(tmp_path / "v.rrd"),
    )
    assert result.exit_code == 1
    assert "no grid_map_msgs/GridMap messages" in result.output


def test_view_missing_log(tmp_path):
    result = run("view", str(tmp_path / "none.bag"), "--rrd", str(tmp_path / "v.rrd"))
    assert result.exit_code == 1
    assert "none.bag" in result.output


def test_view_of_a_moving_map_in_a_ros2_bag_every_other_message(tmp_path):
    from gridmap.demos.simple import elevation, make_map
    from gridmap.io.writer import BagWriter

    bag = tmp_path / "maps.mcap"
    stamps = [1_700_000_000_000_000_000 + k * 100_000_000 for k in range(5)]
    with BagWriter(bag) as writer:
        m = make_map()
        for k, stamp in enumerate(stamps):
            m.move((0.07 * k, -0.05 * k))  # wraps the circular buffer
            x, y = m.cell_positions()
            m["elevation"][...] = elevation(x, y, 0.1 * k)
            m.timestamp = stamp
            writer.write_grid_map("/grid_map", m, stamp)
    out = tmp_path / "view.rrd"
    result = run("view", str(bag), "--rrd", str(out), "--every", "2", "--no-images")
    assert result.exit_code == 0, result.output
    assert "3 GridMap message(s)" in result.output
    contents = RecordingContents(out)
    times = contents.times("/world/grid_map/height_field", "Mesh3D:vertex_positions", "log_time")
    assert times == [stamps[0], stamps[2], stamps[4]]
    for k, batch in zip(
        (0, 2, 4),
        contents.values("/world/grid_map/height_field", "Mesh3D:vertex_positions"),
        strict=True,
    ):
        vertices = np.asarray(batch)
        assert len(vertices) == 40 * 67
        np.testing.assert_allclose(
            vertices[:, 2], elevation(vertices[:, 0], vertices[:, 1], 0.1 * k), atol=1e-6
        )
    assert not any(e.startswith("/world/grid_map/layers") for e in contents.entities)


def test_view_unknown_height_layer_names_the_log_and_the_option(shared_data, tmp_path):
    log = shared_data / "real" / "grid_map_demo.bag"
    rrd = tmp_path / "v.rrd"
    result = run("view", str(log), "--rrd", str(rrd), "--height-layer", "nolayer")
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: ")
    assert str(log) in lines[0] and "'nolayer'" in lines[0] and "--height-layer" in lines[0]
    assert "elevation" in lines[0]  # the layer the demo map has
    assert list(tmp_path.iterdir()) == []
