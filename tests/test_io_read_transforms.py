"""TransformBuffer and pose helpers against hand-computed transforms."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gridmap.errors import MessageConversionError
from gridmap.io.poses import PoseTrack, pose_from_message
from gridmap.io.reader import open_log
from gridmap.io.transforms import (
    TransformBuffer,
    TransformLookupError,
    invert_transform,
    matrix_to_quaternion,
    quaternion_to_matrix,
    slerp,
    transform_matrix,
)
from gridmap.io.typestore import get_typestore, make_header

S = 1_000_000_000


def yaw_quaternion(angle: float) -> list[float]:
    return [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]


def rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_quaternion_matrix_round_trip_and_known_values() -> None:
    np.testing.assert_allclose(
        quaternion_to_matrix(yaw_quaternion(math.pi / 2)), rz(math.pi / 2), atol=1e-12
    )
    # 180° about x
    np.testing.assert_allclose(quaternion_to_matrix([1, 0, 0, 0]), np.diag([1, -1, -1]), atol=1e-12)
    rng = np.random.default_rng(3)
    samples = rng.normal(size=(200, 4))
    for q in samples / np.linalg.norm(samples, axis=1, keepdims=True):
        back = matrix_to_quaternion(quaternion_to_matrix(q))
        assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-9
        assert back[3] >= 0


def test_slerp_halfway_and_shortest_path() -> None:
    q = slerp(yaw_quaternion(0.0), yaw_quaternion(math.pi / 2), 0.5)
    np.testing.assert_allclose(q, yaw_quaternion(math.pi / 4), atol=1e-12)
    # -q1 is the same rotation: slerp must take the short way
    q = slerp(yaw_quaternion(0.0), -np.array(yaw_quaternion(0.2)), 0.5)
    np.testing.assert_allclose(quaternion_to_matrix(q), rz(0.1), atol=1e-12)
    np.testing.assert_allclose(
        slerp(yaw_quaternion(0.3), yaw_quaternion(0.3), 0.7), yaw_quaternion(0.3)
    )


def test_invert_transform() -> None:
    t = transform_matrix([1, 2, 3], yaw_quaternion(0.7))
    np.testing.assert_allclose(invert_transform(t) @ t, np.eye(4), atol=1e-12)


def _buffer() -> TransformBuffer:
    buffer = TransformBuffer(tolerance=S // 10)
    buffer.set_transform(
        "map", "odom", 0, transform_matrix([1, 0, 0], yaw_quaternion(math.pi / 2)), static=True
    )
    buffer.set_transform("odom", "base", 0, transform_matrix([0, 0, 0], yaw_quaternion(0.0)))
    buffer.set_transform(
        "odom", "base", 10 * S, transform_matrix([10, 0, 0], yaw_quaternion(math.pi / 2))
    )
    buffer.set_transform(
        "base", "lidar", 0, transform_matrix([0, 2, 0], yaw_quaternion(0.0)), static=True
    )
    buffer.set_transform(
        "map", "gps", 0, transform_matrix([0, 0, 5], yaw_quaternion(0.0)), static=True
    )
    return buffer


def test_chain_lookup_hand_computed() -> None:
    buffer = _buffer()
    # at t=0 base = odom; lidar at (0,2,0) in odom → rotated 90° → (-2,0,0) + (1,0,0) in map
    t = buffer.lookup("map", "lidar", 0)
    np.testing.assert_allclose(t[:3, 3], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], rz(math.pi / 2), atol=1e-12)
    np.testing.assert_allclose(buffer.lookup("lidar", "map", 0), invert_transform(t), atol=1e-12)
    # sibling branch through the common ancestor map: gps is 5 m above map
    t = buffer.lookup("gps", "lidar", 0)
    np.testing.assert_allclose(t[:3, 3], [-1, 0, -5], atol=1e-12)
    np.testing.assert_allclose(buffer.lookup("odom", "odom", 3), np.eye(4))
    assert buffer.parent("lidar") == "base"
    assert buffer.frames == ["base", "gps", "lidar", "map", "odom"]


def test_interpolation_in_time_with_slerp() -> None:
    buffer = _buffer()
    t = buffer.lookup("odom", "base", 5 * S)
    np.testing.assert_allclose(t[:3, 3], [5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], rz(math.pi / 4), atol=1e-12)
    # lidar at 2.5 s: base at (2.5,0,0) yawed 22.5°; lidar 2 m along base's y
    t = buffer.lookup("odom", "lidar", int(2.5 * S))
    angle = math.pi / 8
    np.testing.assert_allclose(
        t[:3, 3], [2.5 - 2 * math.sin(angle), 2 * math.cos(angle), 0], atol=1e-12
    )
    many = buffer.lookup_many("odom", "base", [0, 5 * S, 10 * S])
    np.testing.assert_allclose(many[1], buffer.lookup("odom", "base", 5 * S))
    np.testing.assert_allclose(many[2][:3, 3], [10, 0, 0], atol=1e-12)
    # None: the latest sample
    np.testing.assert_allclose(buffer.lookup("odom", "base")[:3, 3], [10, 0, 0], atol=1e-12)


def test_extrapolation_tolerance_and_errors() -> None:
    buffer = _buffer()
    # 50 ms after the last sample: within the 100 ms tolerance → the last sample
    np.testing.assert_allclose(buffer.lookup("odom", "base", 10 * S + S // 20)[:3, 3], [10, 0, 0])
    with pytest.raises(TransformLookupError, match=r"no data at 11\.0+ s"):
        buffer.lookup("odom", "base", 11 * S)
    assert not buffer.can_transform("odom", "base", -S)
    assert buffer.can_transform("map", "lidar", 10 * S)
    # static links are valid at any time
    np.testing.assert_allclose(buffer.lookup("map", "gps", 10**18)[:3, 3], [0, 0, 5])
    with pytest.raises(TransformLookupError, match="frame nowhere does not exist"):
        buffer.lookup("map", "nowhere", 0)
    buffer.set_transform("world", "island", 0, np.eye(4), static=True)
    with pytest.raises(TransformLookupError, match="not connected"):
        buffer.lookup("map", "island", 0)


def test_tf_static_from_real_log(shared_data: Path) -> None:
    with open_log(shared_data / "real" / "ouster_os1_ros1.mcap") as log:
        buffer = TransformBuffer.from_log(log)
        msg = log.first_message("/tf_static").msg
    for transform in msg.transforms:
        parent, child = transform.header.frame_id, transform.child_frame_id
        assert buffer.is_static(child)
        t = buffer.lookup(parent, child, 0)  # static: any time works
        tr = transform.transform.translation
        np.testing.assert_allclose(t[:3, 3], [tr.x, tr.y, tr.z])
        r = transform.transform.rotation
        np.testing.assert_allclose(t[:3, :3], quaternion_to_matrix([r.x, r.y, r.z, r.w]))


def _odometry(store, stamp: int, x: float, yaw: float):
    types = store.types
    pose = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=x, y=0.0, z=0.0),
        orientation=types["geometry_msgs/msg/Quaternion"](*yaw_quaternion(yaw)),
    )
    covariance = np.arange(36, dtype=np.float64) * (1 + x)
    vector = types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    twist = types["geometry_msgs/msg/TwistWithCovariance"](
        twist=types["geometry_msgs/msg/Twist"](linear=vector, angular=vector),
        covariance=np.zeros(36),
    )
    return types["nav_msgs/msg/Odometry"](
        header=make_header(store, stamp, "odom"),
        child_frame_id="base",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=covariance),
        twist=twist,
    )


@pytest.mark.parametrize("version", [1, 2])
def test_pose_from_messages(version: int) -> None:
    store = get_typestore(version)
    odom = _odometry(store, 7 * S, 2.0, math.pi / 2)
    pose = pose_from_message(odom)
    assert (pose.stamp, pose.frame_id, pose.child_frame_id) == (7 * S, "odom", "base")
    np.testing.assert_allclose(pose.matrix[:3, 3], [2, 0, 0])
    np.testing.assert_allclose(pose.matrix[:3, :3], rz(math.pi / 2), atol=1e-12)
    assert pose.covariance[1, 0] == 6 * 3.0  # row-major 6×6
    types = store.types
    stamped = types["geometry_msgs/msg/PoseStamped"](header=odom.header, pose=odom.pose.pose)
    assert pose_from_message(stamped).covariance is None
    with_cov = types["geometry_msgs/msg/PoseWithCovarianceStamped"](
        header=odom.header, pose=odom.pose
    )
    np.testing.assert_array_equal(pose_from_message(with_cov).covariance, pose.covariance)
    np.testing.assert_array_equal(pose_from_message(odom.pose).covariance, pose.covariance)
    transform = types["geometry_msgs/msg/TransformStamped"](
        header=odom.header,
        child_frame_id="base",
        transform=types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](x=2.0, y=0.0, z=0.0),
            rotation=odom.pose.pose.orientation,
        ),
    )
    np.testing.assert_allclose(pose_from_message(transform).matrix, pose.matrix)
    with pytest.raises(MessageConversionError, match="not a pose"):
        pose_from_message(types["std_msgs/msg/String"](data="x"))


def test_pose_track_interpolates() -> None:
    store = get_typestore(2)
    track = PoseTrack(tolerance=S // 10)
    track.add_message(_odometry(store, 2 * S, 4.0, math.pi / 2))
    track.add_message(_odometry(store, 0, 0.0, 0.0))
    assert len(track) == 2 and track.span() == (0, 2 * S)
    t = track.at(S // 2)
    np.testing.assert_allclose(t[:3, 3], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], rz(math.pi / 8), atol=1e-12)
    cov = track.covariance_at(S)  # halfway between factor 1 and 5
    np.testing.assert_allclose(cov.reshape(-1), np.arange(36) * 3.0)
    with pytest.raises(TransformLookupError):
        track.at(3 * S)
    assert track.frame_id == "odom" and track.child_frame_id == "base"


def test_pose_track_from_real_odometry(shared_data: Path) -> None:
    with open_log(shared_data / "real" / "luminar_lidar_odom.bag") as log:
        poses = [pose_from_message(r.msg) for r in log.messages("/base_pose_ground_truth")]
    track = PoseTrack.from_poses(poses)
    assert len(track) == 5
    mid = (poses[0].stamp + poses[1].stamp) // 2
    expected = (poses[0].matrix[:3, 3] + poses[1].matrix[:3, 3]) / 2
    np.testing.assert_allclose(track.at(mid)[:3, 3], expected, atol=1e-6)
    np.testing.assert_allclose(track.at(poses[3].stamp), poses[3].matrix, atol=1e-12)


def test_series_out_of_order_inserts_match_sorted_reference() -> None:
    rng = np.random.default_rng(5)
    stamps = rng.permutation(np.arange(0, 200) * 10)
    x = {int(t): float(t) * 0.5 for t in stamps}
    buffer = TransformBuffer(tolerance=0)
    for t in stamps:
        buffer.set_transform(
            "a", "b", int(t), transform_matrix([x[int(t)], 0, 0], yaw_quaternion(t * 1e-3))
        )
    buffer.set_transform(
        "a", "b", 500, transform_matrix([-1, 0, 0], yaw_quaternion(0.5))
    )  # replaces
    assert buffer.time_range("b") == (0, 1990)
    queries = np.array([0, 5, 495, 500, 505, 1985, 1990])
    result = buffer.lookup_many("a", "b", queries)
    # x(t) = t / 2 except the replaced sample x(500) = -1
    expected_x = [0.0, 2.5, (245 - 1) / 2, -1.0, (-1 + 255) / 2, 992.5, 995.0]
    np.testing.assert_allclose(result[:, 0, 3], expected_x)
    np.testing.assert_allclose(result[0, :3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(result[-1, :3, :3], rz(1.99), atol=1e-12)


def _reference_at(stamps: list[int], matrices: list[np.ndarray], stamp: int) -> np.ndarray:
    """Brute force: scan for the bracketing samples, lerp the translation, slerp the rotation."""
    upper = next(k for k, t in enumerate(stamps) if t >= stamp)
    if stamps[upper] == stamp or upper == 0:
        return matrices[upper]
    t0, t1 = stamps[upper - 1], stamps[upper]
    w = (stamp - t0) / (t1 - t0)
    m0, m1 = matrices[upper - 1], matrices[upper]
    q = slerp(matrix_to_quaternion(m0), matrix_to_quaternion(m1), w)
    return transform_matrix((1 - w) * m0[:3, 3] + w * m1[:3, 3], q)


def test_streaming_many_appends_with_bounded_history_match_a_reference() -> None:
    from gridmap.io.poses import Pose

    rng = np.random.default_rng(11)
    step = S // 100  # 100 Hz for 30 s
    full = TransformBuffer(tolerance=0)
    bounded = TransformBuffer(tolerance=0, max_history=S)
    track = PoseTrack(tolerance=0, max_history=S)
    stamps: list[int] = []
    matrices: list[np.ndarray] = []
    covariances: list[np.ndarray] = []
    yaw = 0.0
    for k in range(3000):
        yaw += rng.normal(0, 0.05)
        matrix = transform_matrix(
            rng.normal(size=3) + np.array([k * 0.01, 0, 0]), yaw_quaternion(yaw)
        )
        covariance = np.diag(rng.uniform(0.1, 1.0, 6))
        stamp = k * step
        stamps.append(stamp)
        matrices.append(matrix)
        covariances.append(covariance)
        for buffer in (full, bounded):
            buffer.set_transform("odom", "base", stamp, matrix)
        track.add(Pose(stamp, matrix, covariance, "odom", "base"))
        if k >= 2 and k % 7 == 0:  # streaming use: look up between the latest samples
            query = stamp - int(rng.uniform(0, 2 * step))
            expected = _reference_at(stamps, matrices, query)
            np.testing.assert_allclose(bounded.lookup("odom", "base", query), expected, atol=1e-9)
            np.testing.assert_allclose(track.at(query), expected, atol=1e-9)
    # The bounded history holds one second (+ the sample before it), the full one everything.
    assert bounded.time_range("base") == (stamps[-1] - S - step, stamps[-1])
    assert len(track) == 102 and full.time_range("base") == (0, stamps[-1])
    queries = np.sort(rng.integers(stamps[-1] - S, stamps[-1], 50))
    expected = np.stack([_reference_at(stamps, matrices, int(q)) for q in queries])
    np.testing.assert_allclose(full.lookup_many("odom", "base", queries), expected, atol=1e-9)
    np.testing.assert_allclose(bounded.lookup_many("odom", "base", queries), expected, atol=1e-9)
    np.testing.assert_allclose(track.at_many(queries), expected, atol=1e-9)
    # Covariances: linear between the neighbours.
    query = stamps[-1] - S // 2 + step // 4
    k = query // step
    expected_cov = 0.75 * covariances[k] + 0.25 * covariances[k + 1]
    np.testing.assert_allclose(track.covariance_at(query), expected_cov, atol=1e-12)
    # Older than the kept window: refused and said so; the full buffer still has it.
    with pytest.raises(TransformLookupError, match="dropped") as error:
        bounded.lookup("odom", "base", S)
    assert error.value.reason == "dropped"
    np.testing.assert_allclose(full.lookup("odom", "base", S), matrices[100], atol=1e-9)
    with pytest.raises(TransformLookupError) as error:
        full.lookup("odom", "base", -1)
    assert error.value.reason == "before"


def test_max_gap_refuses_the_middle_of_a_dropout() -> None:
    buffer = TransformBuffer(tolerance=S // 10, max_gap=S)
    buffer.set_transform("odom", "base", 0, transform_matrix([0, 0, 0], yaw_quaternion(0.0)))
    buffer.set_transform("odom", "base", 10 * S, transform_matrix([10, 0, 0], yaw_quaternion(0)))
    with pytest.raises(TransformLookupError, match="inside a gap") as error:
        buffer.lookup("odom", "base", 5 * S)
    assert error.value.reason == "gap"
    # within the tolerance of either end of the gap: interpolated as usual
    np.testing.assert_allclose(buffer.lookup("odom", "base", S // 20)[:3, 3], [0.05, 0, 0])
    np.testing.assert_allclose(buffer.lookup("odom", "base", 10 * S - S // 20)[:3, 3], [9.95, 0, 0])


def test_streaming_helpers_skip_bad_transforms_override_stamps_and_forget_samples() -> None:
    from types import SimpleNamespace

    def tf(parent: str, child: str, sec: int, x: float, w: float = 1.0) -> SimpleNamespace:
        return SimpleNamespace(
            header=SimpleNamespace(frame_id=parent, stamp=SimpleNamespace(sec=sec, nanosec=0)),
            child_frame_id=child,
            transform=SimpleNamespace(
                translation=SimpleNamespace(x=x, y=0.0, z=0.0),
                rotation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=w),
            ),
        )

    buffer = TransformBuffer(tolerance=0)
    bad = SimpleNamespace(transforms=[tf("odom", "base", 1, 1.0), tf("odom", "odom", 1, 0.0)])
    with pytest.raises(ValueError):
        buffer.add_tf_message(bad)
    message = SimpleNamespace(
        transforms=[
            tf("odom", "base", 1, 1.0),
            tf("odom", "odom", 1, 0.0),  # to itself
            tf("", "lidar", 1, 0.0),  # no parent
            tf("base", "cam", 1, 0.0, w=0.0),  # zero quaternion
        ]
    )
    assert buffer.add_tf_message(message, strict=False) == 1
    assert buffer.frames == ["base", "odom"]
    # the stamp argument replaces the header stamps (e.g. log time)
    assert (
        buffer.add_tf_message(SimpleNamespace(transforms=[tf("odom", "base", 1, 3.0)]), stamp=3 * S)
        == 1
    )
    np.testing.assert_allclose(buffer.lookup("odom", "base", 2 * S)[:3, 3], [2, 0, 0])
    assert buffer.dynamic_links() == {"base": "odom"}
    buffer.forget_samples()
    assert buffer.dynamic_links() == {"base": "odom"} and buffer.time_range("base") is None
    assert buffer.chain("base") == ["base", "odom"] and buffer.chain("nowhere") == ["nowhere"]
    with pytest.raises(TransformLookupError) as error:
        buffer.lookup("odom", "base", 2 * S)
    assert error.value.reason == "no_data"
    assert "no samples" in buffer.describe()
