"""The simulated log, read back with rosbags: topics, frames, stamps, geometry against the truth."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from rosbags.highlevel import AnyReader
from scipy.spatial.transform import Rotation

from gridmap.simulation import Terrain, WalkConfig
from gridmap.simulation.log import SimulationConfig, write_simulated_log
from gridmap_cli.main import cli

SAMPLE_LOGS = Path(__file__).resolve().parent.parent / "sample_logs"
PACKAGE_SAMPLE = Path(__file__).resolve().parent.parent / "gridmap" / "data" / "sample_walk.bag"
S = 10**9


def stamp_ns(header) -> int:
    return int(header.stamp.sec) * S + int(header.stamp.nanosec)


def matrix(translation, rotation) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat([rotation.x, rotation.y, rotation.z, rotation.w]).as_matrix()
    out[:3, 3] = [translation.x, translation.y, translation.z]
    return out


def read_all(path: Path) -> list[tuple[str, int, object]]:
    with AnyReader([path]) as reader:
        return [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]


@pytest.fixture(scope="module", params=["bag", "mcap"])
def exact_log(request, tmp_path_factory):
    """A short noise-free walk whose estimate does not drift, as ROS 1 bag and ROS 2 MCAP."""
    walk = WalkConfig(
        drift_position=0.0, drift_z=0.0, drift_yaw=0.0, attitude_sigma=0.0, initial_sigma=0.0
    )
    config = SimulationConfig(width=40, height=30, rate=2.0, duration=3.0, noise=None, walk=walk)
    folder = tmp_path_factory.mktemp("sim")
    path = folder / ("walk.bag" if request.param == "bag" else "walk_ros2")
    result = write_simulated_log(path, config, fmt=request.param)
    return path, result


def test_topics_types_and_counts(exact_log):
    path, _ = exact_log
    with AnyReader([path]) as reader:
        found = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    assert found == {
        "/camera/depth/points": ("sensor_msgs/msg/PointCloud2", 7),
        "/tf": ("tf2_msgs/msg/TFMessage", 61),
        "/tf_static": ("tf2_msgs/msg/TFMessage", 1),
        "/state_estimator/pose_in_odom": ("geometry_msgs/msg/PoseWithCovarianceStamped", 61),
        "/ground_truth": ("grid_map_msgs/msg/GridMap", 1),
    }


def test_stamps_and_log_times(exact_log):
    path, _ = exact_log
    messages = read_all(path)
    times = [t for _, t, _ in messages]
    assert times == sorted(times)
    clouds = [(t, m) for topic, t, m in messages if topic == "/camera/depth/points"]
    for k, (log_time, msg) in enumerate(clouds):
        assert stamp_ns(msg.header) == 1_700_000_000 * S + k * S // 2
        assert log_time - stamp_ns(msg.header) == 15_000_000  # transport latency
        assert msg.header.frame_id == "camera_depth_optical_frame"
        assert (msg.height, msg.width) == (30, 40)


def test_cloud_points_lie_on_the_terrain(exact_log):
    """Points taken through the log's own TF chain land on the analytic terrain."""
    path, result = exact_log
    messages = read_all(path)
    (static,) = [m for topic, _, m in messages if topic == "/tf_static"]
    links = {
        tf.child_frame_id: (
            tf.header.frame_id,
            matrix(tf.transform.translation, tf.transform.rotation),
        )
        for tf in static.transforms
    }
    assert links["camera_depth_optical_frame"][0] == "camera_link"
    assert links["camera_link"][0] == "base"
    optical_in_base = links["camera_link"][1] @ links["camera_depth_optical_frame"][1]
    poses = {
        stamp_ns(m.header): matrix(m.pose.pose.position, m.pose.pose.orientation)
        for topic, _, m in messages
        if topic == "/state_estimator/pose_in_odom"
    }
    terrain = result.terrain
    errors = []
    for topic, _, msg in messages:
        if topic != "/camera/depth/points":
            continue
        xyz = np.frombuffer(bytes(msg.data), dtype="<f4").reshape(-1, 3)
        xyz = xyz[np.isfinite(xyz).all(axis=1)]
        base_in_odom = poses[stamp_ns(msg.header)]  # poses at 20 Hz include every frame time
        world = (
            xyz @ (base_in_odom @ optical_in_base)[:3, :3].T
            + (base_in_odom @ optical_in_base)[:3, 3]
        )
        # Skip points within 2 cm of a riser or gap wall (the raster edges are 5 mm wide).
        edges = np.asarray(terrain.discontinuities())
        away = np.min(np.abs(world[:, :1] - edges[None, :]), axis=1) > 0.02
        errors.append(world[away, 2] - terrain.height(world[away, 0], world[away, 1]))
    errors = np.concatenate(errors)
    assert errors.size > 5000
    assert np.percentile(np.abs(errors), 99) < 0.005


def test_pose_covariance_is_the_drift_models(exact_log):
    path, result = exact_log
    poses = [m for topic, _, m in read_all(path) if topic == "/state_estimator/pose_in_odom"]
    last = poses[-1]
    t = (stamp_ns(last.header) - 1_700_000_000 * S) / S
    expected = result.trajectory.estimated_covariance(t)
    np.testing.assert_allclose(np.asarray(last.pose.covariance).reshape(6, 6), expected)


def test_ground_truth_map_samples_the_terrain(exact_log):
    path, result = exact_log
    (truth,) = [m for topic, _, m in read_all(path) if topic == "/ground_truth"]
    info = truth.info
    assert (info.resolution, info.length_x, info.length_y) == (0.02, 7.0, 3.0)
    cols, rows = (int(d.size) for d in truth.data[0].layout.dim)
    grid = np.asarray(truth.data[0].data, dtype=np.float32).reshape(cols, rows).T
    # Unwrapped (i, j) is the cell at max x / max y minus i, j cells (start index is 0, 0).
    i, j = 10, 120
    x = info.pose.position.x + info.length_x / 2 - 0.01 - 0.02 * i
    y = info.pose.position.y + info.length_y / 2 - 0.01 - 0.02 * j
    assert grid[i, j] == pytest.approx(float(result.terrain.height(x, y)), abs=1e-6)


def test_same_seed_same_log(tmp_path):
    config = SimulationConfig(width=16, height=12, rate=2.0, duration=1.0)
    a = write_simulated_log(tmp_path / "a.bag", config)
    b = write_simulated_log(tmp_path / "b.bag", config)
    assert a.counts == b.counts
    assert (tmp_path / "a.bag").read_bytes() == (tmp_path / "b.bag").read_bytes()


def test_sample_logs_are_small_and_identical_walks():
    sizes = {}
    for name in ("sample_walk.bag", "sample_walk_mcap", "sample_walk_sqlite3"):
        path = SAMPLE_LOGS / name
        files = [path] if path.is_file() else list(path.iterdir())
        sizes[name] = sum(f.stat().st_size for f in files)
    assert all(size <= 3_000_000 for size in sizes.values()), sizes
    # The packaged default is the ROS 1 sample, byte for byte.
    digest = hashlib.sha256((SAMPLE_LOGS / "sample_walk.bag").read_bytes()).hexdigest()
    assert hashlib.sha256(PACKAGE_SAMPLE.read_bytes()).hexdigest() == digest
    # The three formats carry the same clouds.
    clouds = {}
    for name in sizes:
        msgs = [
            m for topic, _, m in read_all(SAMPLE_LOGS / name) if topic == "/camera/depth/points"
        ]
        clouds[name] = [hashlib.sha256(bytes(m.data)).hexdigest() for m in msgs]
    assert clouds["sample_walk.bag"] == clouds["sample_walk_mcap"] == clouds["sample_walk_sqlite3"]
    assert len(clouds["sample_walk.bag"]) == 41


def test_simulate_command(tmp_path):
    runner = CliRunner()
    out = tmp_path / "walk.db3"
    result = runner.invoke(
        cli,
        ["simulate", str(out), "--duration", "1", "--rate", "2", "--width", "16", "--height", "12"],
    )
    assert result.exit_code == 0, result.output
    assert "(sqlite3)" in result.output
    with AnyReader([out]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/camera/depth/points"] == 3
    result = runner.invoke(cli, ["simulate", str(out), "--duration", "1"])
    assert result.exit_code == 1 and "--overwrite" in result.output
    result = runner.invoke(cli, ["simulate", str(tmp_path / "x.mcap"), "--format", "bag"])
    assert result.exit_code == 2 and ".bag" in result.output


@pytest.mark.parametrize(("name", "fmt"), [("x.mcap", "sqlite3"), ("x.db3", "mcap")])
def test_simulate_format_contradicting_the_suffix_is_refused(tmp_path, name, fmt):
    result = CliRunner().invoke(cli, ["simulate", str(tmp_path / name), "--format", fmt])
    assert result.exit_code == 2
    assert f"--format {fmt}" in result.output and name in result.output
    assert list(tmp_path.iterdir()) == []


def test_terrain_features_have_their_heights():
    terrain = Terrain()
    x = np.array([0.0, 1.1, 1.4, 1.9, 2.3, 2.6, 3.3, 3.9])
    np.testing.assert_allclose(
        terrain.profile(x), [0.0, 0.08, 0.16, 0.24, -0.30, 0.24, 0.12, 0.0], atol=1e-12
    )
    # A rock adds its height at its centre.
    rock = terrain.rocks[1]
    assert terrain.height(rock.x, rock.y) == pytest.approx(rock.h)


def test_terrain_colours_and_colour_clouds(tmp_path):
    terrain = Terrain()
    colors = terrain.color(np.array([0.0, 1.1, 2.3, 3.3]), np.array([0.0, 0.0, 0.0, 0.0]))
    assert colors.tolist() == [[194, 178, 128], [160, 160, 175], [40, 40, 40], [90, 140, 90]]
    rock = terrain.rocks[0]
    assert terrain.color(rock.x, rock.y).tolist() == [105, 100, 95]
    config = SimulationConfig(width=16, height=12, rate=2.0, duration=1.0, color=True)
    write_simulated_log(tmp_path / "rgbd.bag", config)
    clouds = [m for topic, _, m in read_all(tmp_path / "rgbd.bag") if "points" in topic]
    fields = [(f.name, f.offset, f.datatype) for f in clouds[0].fields]
    assert fields == [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("rgb", 12, 7)]
    assert clouds[0].point_step == 16
