"""End to end: `gridmap replay` on every sample log; outputs read back with independent readers.

Bags are decoded with rosbags and the grid_map message layout is undone here by hand (column-
major data, circular buffer start index, cell centre formula of design.md §2); the .rrd is read
with rerun's own reader; PNGs with Pillow.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image
from rosbags.highlevel import AnyReader
from scipy.ndimage import maximum_filter, minimum_filter

from gridmap_cli.main import cli

SAMPLE_LOGS = Path(__file__).resolve().parent.parent / "sample_logs"
CLOUD_ENTITY = "/world/robot/camera_link/camera_depth_optical_frame/cloud"
SAMPLES = {
    "ros1_bag": "sample_walk.bag",
    "ros2_mcap": "sample_walk_mcap",
    "ros2_sqlite3": "sample_walk_sqlite3",
}
RAW_LAYERS = [
    "elevation",
    "variance",
    "horizontal_variance_x",
    "horizontal_variance_y",
    "horizontal_variance_xy",
    "color",
    "time",
    "lowest_scan_point",
    "sensor_x_at_lowest_scan",
    "sensor_y_at_lowest_scan",
    "sensor_z_at_lowest_scan",
]


def decode_grid_map(msg) -> dict:
    """Geometry and unwrapped layers of a grid_map_msgs/GridMap, decoded independently."""
    info = msg.info
    header = msg.header if hasattr(msg, "header") else info.header
    resolution = float(info.resolution)
    length = np.array([info.length_x, info.length_y])
    size = np.rint(length / resolution).astype(int)
    position = np.array([info.pose.position.x, info.pose.position.y])
    start = np.array([msg.outer_start_index, msg.inner_start_index])
    layers = {}
    for name, array in zip(msg.layers, msg.data, strict=True):
        labels = [d.label for d in array.layout.dim]
        assert labels == ["column_index", "row_index"]
        cols, rows = (int(d.size) for d in array.layout.dim)
        assert (rows, cols) == tuple(size)
        buffer = np.asarray(array.data, dtype=np.float32).reshape(cols, rows).T  # column-major
        layers[name] = np.roll(buffer, (-start[0], -start[1]), axis=(0, 1))
    i = np.arange(size[0])[:, None]
    j = np.arange(size[1])[None, :]
    cx = position[0] + 0.5 * length[0] - 0.5 * resolution - resolution * i
    cy = position[1] + 0.5 * length[1] - 0.5 * resolution - resolution * j
    return {
        "frame": header.frame_id,
        "stamp": int(header.stamp.sec) * 10**9 + int(header.stamp.nanosec),
        "resolution": resolution,
        "size": size,
        "position": position,
        "start": start,
        "layers": layers,
        "x": np.broadcast_to(cx, tuple(size)),
        "y": np.broadcast_to(cy, tuple(size)),
        "basic": list(msg.basic_layers),
    }


def read_topic(path: Path, topic: str) -> list[tuple[int, object]]:
    """(log time, decoded message) of every message on ``topic``."""
    with AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [
            (t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(connections)
        ]


def cloud_stamps(path: Path) -> list[int]:
    msgs = read_topic(path, "/camera/depth/points")
    return [int(m.header.stamp.sec) * 10**9 + int(m.header.stamp.nanosec) for _, m in msgs]


@pytest.fixture(scope="module", params=sorted(SAMPLES))
def replayed(request, tmp_path_factory):
    """Replay one sample log once with every output; yields the paths and the CLI result."""
    log = SAMPLE_LOGS / SAMPLES[request.param]
    out = tmp_path_factory.mktemp(request.param)
    out_bag = out / ("maps.bag" if request.param == "ros1_bag" else "maps_ros2")
    args = [
        "replay",
        str(log),
        "--config",
        str(SAMPLE_LOGS / "mapping.yaml"),
        "--rrd",
        str(out / "replay.rrd"),
        "--bag",
        str(out_bag),
        "--png",
        str(out / "png"),
        "--fuse-rate",
        "0.5",
    ]
    if request.param == "ros2_sqlite3":
        args += ["--storage", "sqlite3"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    return {
        "log": log,
        "rrd": out / "replay.rrd",
        "bag": out_bag,
        "png": out / "png",
        "output": result.output,
        "kind": request.param,
    }


def test_summary_reports_frames_points_and_outputs(replayed):
    out = replayed["output"]
    assert "frames: 41 used, 0 skipped of 41 clouds" in out
    assert "time per stage:" in out
    assert str(replayed["rrd"]) in out
    # "replayed 10.0 s of log in W s (R× real time, F frames/s; S s of it setup)", S < W
    match = re.search(r"in ([\d.]+) s \(.*; ([\d.]+) s of it setup\)", out)
    assert match and float(match.group(2)) <= float(match.group(1))


def test_output_bag_format_follows_the_options(replayed):
    bag = replayed["bag"]
    if replayed["kind"] == "ros1_bag":
        assert bag.is_file() and bag.read_bytes()[:13] == b"#ROSBAG V2.0\n"
        return
    metadata = (bag / "metadata.yaml").read_text()
    storage = "sqlite3" if replayed["kind"] == "ros2_sqlite3" else "mcap"
    assert f"storage_identifier: {storage}" in metadata
    assert list(bag.glob("*.db3" if storage == "sqlite3" else "*.mcap"))


def test_bag_holds_raw_map_per_update_and_fused_maps(replayed):
    log_stamps = cloud_stamps(replayed["log"])
    raw = read_topic(replayed["bag"], "/elevation_map_raw")
    fused = read_topic(replayed["bag"], "/elevation_map")
    # One raw map per cloud, stamped (log time and header) with the cloud's stamp.
    assert [t for t, _ in raw] == log_stamps
    decoded = [decode_grid_map(m) for _, m in raw[-3:]]
    for (_, msg), d in zip(raw[-3:], decoded, strict=True):
        assert list(msg.layers) == RAW_LAYERS
        assert d["frame"] == "odom"
        assert d["resolution"] == pytest.approx(0.03)
        assert tuple(d["size"]) == (267, 133)  # 8 m x 4 m at 3 cm, rounded as grid_map does
    assert decoded[-1]["stamp"] == log_stamps[-1]
    # Fused at 0.5 Hz over 10 s, plus the final fusion.
    assert 5 <= len(fused) <= 7
    final = decode_grid_map(fused[-1][1])
    assert {"elevation", "upper_bound", "lower_bound"} <= set(final["layers"])
    assert final["stamp"] == log_stamps[-1]
    # The robot-centric map moved with the robot: the start index is no longer (0, 0).
    assert tuple(decoded[-1]["start"]) != (0, 0)
    elevation = final["layers"]["elevation"]
    lower, upper = final["layers"]["lower_bound"], final["layers"]["upper_bound"]
    ok = np.isfinite(elevation) & np.isfinite(lower) & np.isfinite(upper)
    assert ok.sum() > 3000
    # The fused elevation is the weighted mean, the bounds the 1 % / 99 % weighted quantiles:
    # a neighbour with under 1 % of the weight far below (above) the rest can pull the mean out
    # of the band, so a handful of cells may lie outside; almost all must lie inside.
    outside = (lower[ok] > elevation[ok] + 1e-4) | (elevation[ok] > upper[ok] + 1e-4)
    assert outside.mean() < 0.001


def test_fused_map_matches_ground_truth(replayed):
    """Accuracy: fused elevation against the log's own /ground_truth over observed cells."""
    ((_, truth_msg),) = read_topic(replayed["log"], "/ground_truth")
    truth = decode_grid_map(truth_msg)
    final = decode_grid_map(read_topic(replayed["bag"], "/elevation_map")[-1][1])
    elevation = final["layers"]["elevation"]
    observed = np.isfinite(elevation)
    # Nearest ground-truth cell of each observed cell centre (truth is unmoved: start (0, 0)).
    r = truth["resolution"]
    top_x = truth["position"][0] + 0.5 * truth["size"][0] * r
    top_y = truth["position"][1] + 0.5 * truth["size"][1] * r
    ti = np.floor((top_x - final["x"][observed]) / r).astype(int)
    tj = np.floor((top_y - final["y"][observed]) / r).astype(int)
    inside = (ti >= 0) & (ti < truth["size"][0]) & (tj >= 0) & (tj < truth["size"][1])
    assert inside.mean() > 0.99
    truth_z = truth["layers"]["elevation"]
    error = elevation[observed][inside] - truth_z[ti[inside], tj[inside]]
    rmse = float(np.sqrt(np.mean(error**2)))
    median = float(np.median(np.abs(error)))
    # Cells within 6 cm of a vertical edge (risers, the gap's walls) hold mixed heights; find
    # them from the truth itself: the height varies by more than 5 cm in a 13 cm window.
    spread = maximum_filter(truth_z, size=7) - minimum_filter(truth_z, size=7)
    smooth = spread[ti[inside], tj[inside]] < 0.05
    rmse_smooth = float(np.sqrt(np.mean(error[smooth] ** 2)))
    lower = final["layers"]["lower_bound"][observed][inside]
    upper = final["layers"]["upper_bound"][observed][inside]
    z = truth_z[ti[inside], tj[inside]]
    within = float(np.mean((z >= lower - 1e-6) & (z <= upper + 1e-6)))
    print(
        f"{replayed['kind']}: RMSE {rmse:.4f} m (median |error| {median:.4f} m) over "
        f"{error.size} observed cells; away from edges RMSE {rmse_smooth:.4f} m over "
        f"{int(smooth.sum())} cells; truth inside [lower, upper] for {100 * within:.1f} %"
    )
    # Step edges, the gap's walls and the estimator's drift make up the tail of the errors.
    assert median < 0.015
    assert rmse < 0.05
    assert smooth.mean() > 0.8
    assert rmse_smooth < 0.015
    # The bounds are the 1 % / 99 % quantiles: about 98 % of the cells should hold the truth.
    assert within > 0.9


def test_rrd_holds_maps_clouds_poses_and_stats(replayed):
    from gridmap.viz import RecordingContents

    rec = RecordingContents(replayed["rrd"])
    entities = set(rec.entities)
    for entity in (
        "/world/elevation_map/mesh",
        "/world/elevation_map/layers/elevation",
        "/world/elevation_map_raw/mesh",
        "/world/robot",
        "/world/robot/camera_link",
        CLOUD_ENTITY,
        "/world/trajectory",
        "/stats/points_in",
    ):
        assert entity in entities, entity
    assert rec.blueprint_count >= 1
    # The clouds are on the log's own timeline at the clouds' stamps.
    stamps = rec.times(CLOUD_ENTITY, "Points3D:positions", "log_time")
    assert stamps == cloud_stamps(replayed["log"])
    # The TF frames of the camera mount are entities with the log's /tf_static transforms.
    ((_, static),) = read_topic(replayed["log"], "/tf_static")
    mount = {tf.child_frame_id: tf.transform for tf in static.transforms}
    translation = rec.array("/world/robot/camera_link", "Transform3D:translation")
    t = mount["camera_link"].translation
    np.testing.assert_allclose(translation.reshape(-1), [t.x, t.y, t.z], atol=1e-6)
    flat = rec.array("/world/robot/camera_link/camera_depth_optical_frame", "Transform3D:mat3x3")
    rotation = flat.reshape(3, 3).T  # Rerun stores a Mat3x3 column by column
    # camera_link -> optical: z forward = link x, x right = -link y, y down = -link z.
    np.testing.assert_allclose(rotation, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-6)
    # The logged elevation equals the final fused map in the bag, cell by cell.
    final = decode_grid_map(read_topic(replayed["bag"], "/elevation_map")[-1][1])
    vertices = rec.array("/world/elevation_map/mesh", "Mesh3D:vertex_positions")
    r = final["resolution"]
    top = final["position"] + 0.5 * final["size"] * r
    i = np.floor((top[0] - vertices[:, 0]) / r).astype(int)
    j = np.floor((top[1] - vertices[:, 1]) / r).astype(int)
    elevation = final["layers"]["elevation"]
    assert len(vertices) == int(np.isfinite(elevation).sum())
    np.testing.assert_allclose(vertices[:, 2], elevation[i, j], atol=1e-6)


def test_png_layers_decode_to_the_fused_map(replayed):
    final = decode_grid_map(read_topic(replayed["bag"], "/elevation_map")[-1][1])
    elevation = final["layers"]["elevation"]
    grey = Image.open(replayed["png"] / "elevation_grey16.png")
    color = Image.open(replayed["png"] / "elevation.png")
    assert color.mode == "RGBA"
    assert grey.size == color.size == (final["size"][1], final["size"][0])  # width = y cells
    lo = float(grey.text["gridmap:min"]) if "gridmap:min" in grey.text else None
    hi = float(grey.text["gridmap:max"]) if "gridmap:max" in grey.text else None
    if lo is None:  # the key prefix is the writer's business; find the recorded range
        lo = float(next(v for k, v in grey.text.items() if k.endswith("min")))
        hi = float(next(v for k, v in grey.text.items() if k.endswith("max")))
    values = np.asarray(grey, dtype=np.float64)
    finite = np.isfinite(elevation)
    assert np.all(values[~finite] == 0)  # 0 is reserved for empty cells
    decoded = lo + (values[finite] - 1) / (65535 - 1) * (hi - lo)
    np.testing.assert_allclose(decoded, elevation[finite], atol=(hi - lo) / 65534)
    alpha = np.asarray(color)[..., 3]
    np.testing.assert_array_equal(alpha > 0, finite)


def test_time_window_and_png_every(tmp_path):
    log = SAMPLE_LOGS / "sample_walk.bag"
    out_bag = tmp_path / "window.bag"
    args = [
        "replay",
        str(log),
        "--config",
        str(SAMPLE_LOGS / "mapping.yaml"),
        "--start",
        "2",
        "--end",
        "5",
        "--bag",
        str(out_bag),
        "--png",
        str(tmp_path / "png"),
        "--png-every",
        "2",
        "--fuse-rate",
        "1",
        "--quiet",
    ]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    stamps = [t for t, _ in read_topic(out_bag, "/elevation_map_raw")]
    start = 1_700_000_000 * 10**9
    # Log times 2..5 s (clouds arrive 15 ms after capture): captures at 2.0 (log 2.015) ... 4.75.
    expected = [start + k * 250_000_000 for k in range(8, 20)]
    assert stamps == expected
    # The summary accounts for the 41 - 12 clouds left out by the window.
    assert "frames: 12 used, 0 skipped of 41 clouds" in result.output
    assert "outside the window --start 2 s --end 5 s: 29" in result.output
    fused = read_topic(out_bag, "/elevation_map")
    every_second = sorted(p.name for p in (tmp_path / "png").iterdir() if p.is_dir())
    # Fusions at 2.0, 3.0, 4.0 s and the final one: every 2nd in its own folder.
    assert len(fused) == 4
    assert every_second == ["00002", "00004"]
    assert (tmp_path / "png" / "00002" / "elevation_grey16.png").is_file()
    assert (tmp_path / "png" / "elevation.png").is_file()


def test_colors_survive_cloud_to_map_to_png(replayed):
    """The sample clouds carry the terrain's colours (PCL rgb); the fused color layer (packed
    0xRRGGBB in the float's bits) holds them unchanged, and color.png shows the same pixels."""
    final = decode_grid_map(read_topic(replayed["bag"], "/elevation_map")[-1][1])
    packed = final["layers"]["color"]
    seen = np.isfinite(final["layers"]["elevation"]) & np.isfinite(packed)
    bits = packed[seen].view(np.uint32)
    rgb = np.stack([(bits >> 16) & 255, (bits >> 8) & 255, bits & 255], axis=1)
    palette = {
        (194, 178, 128),
        (160, 160, 175),
        (140, 140, 155),
        (120, 120, 135),
        (90, 140, 90),
        (40, 40, 40),
        (105, 100, 95),
    }
    in_palette = np.array([tuple(c) in palette for c in rgb.tolist()])
    assert seen.sum() > 3000
    assert in_palette.mean() > 0.99  # colours are taken, not blended
    image = np.asarray(Image.open(replayed["png"] / "color.png"))
    assert image.shape[:2] == tuple(final["size"])
    np.testing.assert_array_equal(image[seen][:, :3], rgb)


def test_config_without_sensor_parameters_picks_the_model_from_the_cloud(tmp_path):
    import yaml

    from gridmap.mapping.sensor_models import sensor_preset
    from gridmap.replay import replay

    geometry = {"length_in_x": 3.0, "length_in_y": 3.0, "resolution": 0.05}
    bare, explicit = tmp_path / "bare.yaml", tmp_path / "explicit.yaml"
    bare.write_text(yaml.safe_dump(geometry))
    # What the pick should amount to: the depth camera's preset written out by hand.
    explicit.write_text(yaml.safe_dump({**geometry, **sensor_preset("kinect_nguyen_et_al")}))
    log = SAMPLE_LOGS / "sample_walk.bag"
    maps = {}
    for config in (bare, explicit):
        summary = replay(log=[log], config=config)
        maps[config.name] = summary.final_map.get_unwrapped("elevation")
        if config is bare:
            assert any("kinect_nguyen_et_al" in p and "bare.yaml" in p for p in summary.picked)
    assert np.isfinite(maps["bare.yaml"]).sum() > 1000
    np.testing.assert_array_equal(maps["bare.yaml"], maps["explicit.yaml"])


def test_progress_total_is_the_clouds_of_the_window():
    from gridmap.replay import Progress, replay

    class Record(Progress):
        total = None

        def start(self, total_frames: int) -> None:
            Record.total = total_frames

    log = SAMPLE_LOGS / "sample_walk.bag"
    summary = replay(log=[log], start=2.0, end=5.0, progress=Record())
    # 4 clouds a second over 3 s, not the log's 41 (the bar stopped at 12/41 with a wrong ETA).
    assert Record.total == 12 == summary.frames_used
