"""The replay's streaming pose history and TF tree (gridmap.io's PoseTrack and TransformBuffer
with a bounded history, and the replay's skip reasons) against hand-computed transforms."""

from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np
import pytest

from gridmap.io.poses import Pose, PoseTrack
from gridmap.io.transforms import TransformBuffer
from gridmap.replay import _map_size_for, _nice_up, pose_at, static_root, transform_at
from gridmap_cli.replay import ConsoleProgress

S = 1_000_000_000


def replay_track(tolerance_ns: int = S // 10, keep_ns: int = 30 * S) -> PoseTrack:
    """A pose track set up as ``Replay`` sets up its own."""
    return PoseTrack(tolerance_ns, max_history=keep_ns, max_gap=max(S, 2 * tolerance_ns))


def replay_tree() -> TransformBuffer:
    return TransformBuffer(S // 10, max_history=30 * S, max_gap=S)


def add(track: PoseTrack, stamp: int, matrix: np.ndarray, cov: np.ndarray | None = None) -> None:
    track.add(Pose(stamp, matrix, cov, "odom", "base"))


def pose(x: float, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    out = np.eye(4)
    out[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    out[:2, 3] = (x, y)
    return out


def tf_message(parent: str, child: str, stamp: int, x: float, yaw: float = 0.0):
    vec = SimpleNamespace(x=x, y=0.0, z=0.0)
    rot = SimpleNamespace(x=0.0, y=0.0, z=np.sin(yaw / 2), w=np.cos(yaw / 2))
    header = SimpleNamespace(
        frame_id=parent, stamp=SimpleNamespace(sec=stamp // S, nanosec=stamp % S)
    )
    return SimpleNamespace(
        transforms=[
            SimpleNamespace(
                header=header,
                child_frame_id=child,
                transform=SimpleNamespace(translation=vec, rotation=rot),
            )
        ]
    )


def test_interpolates_position_linearly_and_yaw_by_slerp():
    track = replay_track()
    add(track, 10 * S, pose(0.0, yaw=0.0), np.eye(6) * 1.0)
    add(track, 10 * S + S // 2, pose(2.0, yaw=np.pi / 2), np.eye(6) * 3.0)
    found, cov = pose_at(track, 10 * S + S // 4)
    np.testing.assert_allclose(found, pose(1.0, yaw=np.pi / 4), atol=1e-12)
    np.testing.assert_allclose(cov, np.eye(6) * 2.0)


def test_tolerance_at_the_ends_and_the_reasons():
    track = replay_track()
    assert pose_at(track, 5 * S) == "no_pose_yet"
    add(track, 10 * S, pose(1.0))
    add(track, 11 * S, pose(2.0))
    np.testing.assert_allclose(pose_at(track, 10 * S - S // 20)[0], pose(1.0), atol=1e-15)
    assert pose_at(track, 9 * S) == "no_pose_yet"
    np.testing.assert_allclose(pose_at(track, 11 * S + S // 20)[0], pose(2.0), atol=1e-15)
    assert pose_at(track, 12 * S) == "no_pose"


def test_a_long_gap_between_poses_is_out_of_tolerance():
    track = replay_track()
    add(track, 0, pose(0.0))
    add(track, 10 * S, pose(10.0))
    assert pose_at(track, 5 * S) == "out_of_tolerance"
    # Near one end of the gap the pose is still trusted (and interpolated).
    np.testing.assert_allclose(pose_at(track, S // 20)[0][:3, 3], [0.05, 0, 0])
    # A gap of up to a second is bridged anywhere.
    add(track, 11 * S, pose(11.0))
    np.testing.assert_allclose(pose_at(track, 10 * S + S // 2)[0][:3, 3], [10.5, 0, 0])


def test_history_is_pruned_so_memory_stays_bounded():
    track = replay_track(tolerance_ns=0, keep_ns=2 * S)
    for k in range(1000):
        add(track, k * S // 10, pose(k * 0.01))
    assert len(track) <= 2 * (2 * 10) + 2  # pruned in batches: at most twice the window
    # Before the kept window: out of tolerance (not "before the first pose").
    assert pose_at(track, 90 * S) == "out_of_tolerance"
    # Out-of-order samples are inserted in order.
    add(track, 99 * S + S // 20, pose(9.905))
    np.testing.assert_allclose(pose_at(track, 99 * S + S // 20)[0][0, 3], 9.905)


def test_frame_tree_chains_static_and_dynamic_links():
    tree = replay_tree()
    tree.add_tf_message(tf_message("base", "camera", 0, 0.5), static=True, strict=False)
    tree.add_tf_message(tf_message("odom", "base", 1 * S, 1.0), strict=False)
    tree.add_tf_message(tf_message("odom", "base", 1 * S + 400_000_000, 3.0, yaw=np.pi / 2))
    assert tree.chain("camera") == ["camera", "base", "odom"]
    assert static_root(tree, "camera") == "base"
    camera_in_odom = transform_at(tree, "odom", "camera", 1 * S + 200_000_000)
    # base at x = 2 with yaw 45°, camera 0.5 m ahead of the base along its x axis.
    expected = pose(2.0, yaw=np.pi / 4) @ pose(0.5)
    np.testing.assert_allclose(camera_in_odom, expected, atol=1e-12)
    odom_in_camera = transform_at(tree, "camera", "odom", 1 * S + 200_000_000)
    np.testing.assert_allclose(odom_in_camera, np.linalg.inv(expected), atol=1e-12)
    assert transform_at(tree, "odom", "camera", 10 * S) == "no_pose"
    assert transform_at(tree, "odom", "lidar", 2 * S) == "no_sensor_tf"


def test_nice_sizes():
    assert [_nice_up(v) for v in (0.013, 0.02, 0.021, 3.6, 7.0, 160.0)] == [
        0.02,
        0.02,
        0.05,
        5.0,
        10.0,
        200.0,
    ]


def test_map_size_from_a_cloud():
    from gridmap.io.pointcloud2 import array_to_pointcloud2
    from gridmap.io.typestore import get_typestore

    rng = np.random.default_rng(0)
    directions = rng.normal(size=(2000, 3))
    points = directions / np.linalg.norm(directions, axis=1, keepdims=True) * 4.0
    msg = array_to_pointcloud2(get_typestore(2), points.astype(np.float32))
    length, resolution, reach = _map_size_for(msg)
    assert reach == pytest.approx(4.0, rel=1e-5)
    assert (length, resolution) == (10.0, 0.05)  # 2 x 4 m -> 10 m; 10 / 300 -> 0.05


def test_progress_bar_on_a_terminal_and_lines_in_ci():
    stream = io.StringIO()
    bar = ConsoleProgress(stream, interactive=True)
    bar.start(10)
    for k in range(1, 11):
        bar.update(k)
    bar.finish()
    text = stream.getvalue()
    assert "\r[" in text and "10/10 frames" in text and "frames/s" in text and "ETA" in text
    stream = io.StringIO()
    lines = ConsoleProgress(stream, interactive=False)
    lines.start(100)
    for k in range(1, 101):
        lines.update(k)
    out = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert 10 <= len(out) <= 12  # about one line per tenth
    assert out[-1].startswith("replay: 100/100 frames")


def test_decimated_cloud_takes_every_nth_row_and_column():
    from gridmap.io.pointcloud2 import array_to_pointcloud2
    from gridmap.io.typestore import get_typestore
    from gridmap.replay import decimated_cloud

    rng = np.random.default_rng(1)
    organized = rng.normal(size=(6, 8, 3)).astype(np.float32)
    organized[2, 2] = np.nan  # a no-return pixel is kept: the mapper drops invalid points
    store = get_typestore(1)
    msg = array_to_pointcloud2(store, organized, frame_id="cam", stamp=5 * S)
    cloud = decimated_cloud(msg, 2)
    expected = organized[::2, ::2].reshape(-1, 3)
    assert len(expected) == 12 and np.isnan(expected[5]).all()
    np.testing.assert_array_equal(cloud.xyz, expected)
    assert (cloud.height, cloud.width, cloud.frame_id, cloud.stamp) == (3, 4, "cam", 5 * S)
    flat = array_to_pointcloud2(store, organized.reshape(-1, 3))
    np.testing.assert_array_equal(
        decimated_cloud(flat, 2).xyz,
        organized.reshape(-1, 3)[::4][np.isfinite(organized.reshape(-1, 3)[::4]).all(axis=1)],
    )
