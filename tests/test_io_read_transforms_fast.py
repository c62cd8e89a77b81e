"""The single-stamp fast paths of transforms / poses equal the vectorized paths, bit for bit."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gridmap.io.poses import Pose, PoseTrack
from gridmap.io.transforms import (
    TransformBuffer,
    TransformLookupError,
    TransformSeries,
    matrix_to_quaternion,
    pose_msg_to_matrix,
    quaternion_to_matrix,
    transform_matrix,
    transform_msg_to_matrix,
)

S = 1_000_000_000
T0 = 1_700_000_000 * S


def _random_series(rng: np.random.Generator, count: int, kind: int) -> TransformSeries:
    stamps = np.unique(rng.integers(0, S, size=count)) + T0
    quaternions = rng.normal(size=(len(stamps), 4))
    if kind == 1:  # slowly turning, as a 100 Hz pose stream
        quaternions = quaternions[:1] + np.cumsum(rng.normal(scale=1e-4, size=(len(stamps), 4)), 0)
    elif kind == 2 and len(stamps) > 1:  # neighbours with opposite signs (the same rotation)
        quaternions[1::2] = -quaternions[: len(quaternions) // 2 * 2 : 2]
    elif kind == 3:  # steps so small that slerp takes its linear branch
        quaternions = quaternions[:1] + rng.normal(scale=1e-12, size=(len(stamps), 4))
    translations = rng.normal(scale=10.0 ** rng.integers(-3, 5), size=(len(stamps), 3))
    series = TransformSeries()
    for stamp, t, q in zip(stamps.tolist(), translations, quaternions, strict=True):
        series.add(stamp, transform_matrix(t, q))
    return series


def _queries(rng: np.random.Generator, stamps: np.ndarray, tolerance: int) -> list[int]:
    chosen = rng.choice(stamps, size=min(5, len(stamps))).tolist()
    near = [s + d for s in chosen for d in (-1, 1)]
    between = rng.integers(stamps[0] - 2 * tolerance - 5, stamps[-1] + 2 * tolerance + 5, 12)
    ends = [stamps[0] - tolerance, stamps[-1] + tolerance, stamps[0] - tolerance - 1]
    return [int(s) for s in [*chosen, *near, *between.tolist(), *ends, int(stamps[-1]) + 1]]


def _vectorized(series: TransformSeries, stamp: int, tolerance: int, max_gap: int | None):
    # Two equal stamps: at() takes its vectorized path (the fast one is for one stamp only).
    return series.at([stamp, stamp], tolerance, "link", max_gap)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_stamp_equals_the_vectorized_interpolation_bit_for_bit(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    vectorized_calls = []
    interpolate = TransformSeries._interpolate

    def counted(self: TransformSeries, *args: object) -> np.ndarray:
        vectorized_calls.append(len(args[0]))
        return interpolate(self, *args)

    monkeypatch.setattr(TransformSeries, "_interpolate", counted)
    rng = np.random.default_rng(seed)
    compared = refused = 0
    for trial in range(100):
        series = _random_series(rng, int(rng.choice([1, 2, 3, 20])), trial % 4)
        stamps = series.arrays()[0]
        tolerance = int(rng.choice([0, 1000, S // 10]))
        max_gap = None if trial % 3 else int(rng.choice([S // 1000, S // 10]))
        for stamp in _queries(rng, stamps, tolerance):
            try:
                expected = _vectorized(series, stamp, tolerance, max_gap)
            except TransformLookupError as error:
                with pytest.raises(TransformLookupError) as fast_error:
                    series.at_one(stamp, tolerance, "link", max_gap)
                assert (str(fast_error.value), fast_error.value.reason) == (
                    str(error),
                    error.reason,
                )
                refused += 1
                continue
            vectorized_calls.clear()
            one = series.at_one(stamp, tolerance, "link", max_gap)
            batch_of_one = series.at([stamp], tolerance, "link", max_gap)
            assert not vectorized_calls  # both took the fast path
            np.testing.assert_array_equal(one, expected[0])
            np.testing.assert_array_equal(batch_of_one, expected[:1])
            compared += 1
    assert compared > 1000 and refused > 50  # both branches were exercised


def test_one_stamp_of_a_single_sample_and_of_an_empty_series() -> None:
    series = TransformSeries()
    with pytest.raises(TransformLookupError) as error:
        series.at_one(T0, 10)
    assert error.value.reason == "no_data"
    matrix = transform_matrix([1.0, -2.0, 3.0], [0.1, 0.2, 0.3, 0.9])
    series.add(T0, matrix)
    for stamp in (T0 - 10, T0, T0 + 10):
        np.testing.assert_array_equal(
            series.at_one(stamp, 10), _vectorized(series, stamp, 10, None)[0]
        )
        np.testing.assert_allclose(series.at_one(stamp, 10), matrix, atol=1e-15)
    with pytest.raises(TransformLookupError) as error:
        series.at_one(T0 + 11, 10)
    assert error.value.reason == "after"


def test_pose_track_one_stamp_and_covariance_against_references() -> None:
    rng = np.random.default_rng(7)
    track = PoseTrack(tolerance=S // 10, max_gap=S)
    stamps = T0 + np.arange(0, 2 * S, S // 100)
    covariances = rng.normal(size=(len(stamps), 6, 6))
    for k, stamp in enumerate(stamps.tolist()):
        q = [0.0, 0.0, math.sin(0.01 * k), math.cos(0.01 * k)]
        track.add(
            Pose(stamp, transform_matrix([0.01 * k, 0.0, 0.0], q), covariances[k], "odom", "b")
        )
    queries = [*stamps[::17].tolist(), *(rng.integers(stamps[0], stamps[-1], 50)).tolist()]
    queries += [int(stamps[0]) - S // 20, int(stamps[-1]) + S // 20]
    for stamp in queries:
        np.testing.assert_array_equal(track.at(stamp), track.at_many([stamp, stamp])[0])
        # covariance: element-wise linear interpolation, clamped at the ends (relative stamps:
        # float64 holds them to the ns)
        expected = np.array(
            [
                np.interp(stamp - T0, stamps - T0, covariances[:, i, j])
                for i in range(6)
                for j in range(6)
            ]
        ).reshape(6, 6)
        np.testing.assert_allclose(track.covariance_at(stamp), expected, rtol=1e-12, atol=1e-12)
    with pytest.raises(TransformLookupError) as error:
        track.at(int(stamps[-1]) + S)
    assert error.value.reason == "after" and "pose odom -> b" in str(error.value)


def _reference_matrix_to_quaternion(m: np.ndarray) -> np.ndarray:
    # the former numpy-scalar implementation
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def test_matrix_to_quaternion_equals_the_numpy_reference_in_every_branch() -> None:
    rng = np.random.default_rng(11)
    quaternions = rng.normal(size=(4000, 4))
    quaternions[::2, 3] *= 1e-3  # small w: the three non-trace branches
    branches = set()
    for q in quaternions:
        m = quaternion_to_matrix(q)
        np.testing.assert_array_equal(matrix_to_quaternion(m), _reference_matrix_to_quaternion(m))
        branches.add(-1 if np.trace(m) > 0 else int(np.argmax(np.diag(m))))
    assert branches == {-1, 0, 1, 2}
    nan = matrix_to_quaternion(np.full((3, 3), np.nan))
    assert np.isnan(nan).all()


def test_message_matrices_equal_the_batched_transform_matrix() -> None:
    rng = np.random.default_rng(5)
    for t, q in zip(rng.normal(size=(200, 3)), rng.normal(size=(200, 4)), strict=True):
        expected = transform_matrix(t[None], q[None])[0]  # the batched (N, 4, 4) path
        xyz = SimpleNamespace(x=t[0], y=t[1], z=t[2])
        quat = SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3])
        np.testing.assert_array_equal(transform_matrix(t, q), expected)
        np.testing.assert_array_equal(
            transform_msg_to_matrix(SimpleNamespace(translation=xyz, rotation=quat)), expected
        )
        np.testing.assert_array_equal(
            pose_msg_to_matrix(SimpleNamespace(position=xyz, orientation=quat)), expected
        )
    zero = SimpleNamespace(x=0.0, y=0.0, z=0.0, w=0.0)
    with pytest.raises(ValueError, match="zero quaternion"):
        pose_msg_to_matrix(SimpleNamespace(position=zero, orientation=zero))


def _yaw(angle: float, x: float = 0.0, y: float = 0.0) -> np.ndarray:
    return transform_matrix([x, y, 0.0], [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)])


def test_static_chain_lookups_follow_every_change_of_the_tree() -> None:
    buffer = TransformBuffer(tolerance=S // 10)
    buffer.set_transform("odom", "base", T0, _yaw(0.0), static=False)
    buffer.set_transform("odom", "base", T0 + S, _yaw(0.5, 1.0), static=False)
    buffer.set_transform("base", "camera", 0, _yaw(0.3, 0.2), static=True)
    buffer.set_transform("camera", "optical", 0, _yaw(-1.0, 0.0, 0.1), static=True)

    def uncached(target: str, source: str, stamp: int) -> np.ndarray:
        return buffer.lookup_many(target, source, [stamp])[0]

    first = buffer.lookup("base", "optical", T0)
    np.testing.assert_allclose(first, _yaw(0.3, 0.2) @ _yaw(-1.0, 0.0, 0.1), atol=1e-15)
    first[:] = 0.0  # the caller owns what it gets
    again = buffer.lookup("/base", "optical", T0 + S // 2)
    np.testing.assert_array_equal(again, uncached("base", "optical", T0))
    # inverse direction, and a dynamic sample (which leaves the static chain alone)
    np.testing.assert_array_equal(buffer.lookup("optical", "base"), uncached("optical", "base", 0))
    buffer.set_transform("odom", "base", T0 + 2 * S, _yaw(0.7, 2.0), static=False)
    np.testing.assert_array_equal(buffer.lookup("base", "optical", T0), again)

    # a new /tf_static for a link of the chain
    buffer.add_tf_message(_tf_message("camera", "optical", 0.25), static=True)
    moved = buffer.lookup("base", "optical", T0)
    np.testing.assert_allclose(moved, _yaw(0.3, 0.2) @ _yaw(0.0, 0.25), atol=1e-15)
    np.testing.assert_array_equal(moved, uncached("base", "optical", T0))

    # the link becomes dynamic: the lookup now depends on the stamp
    buffer.set_transform("camera", "optical", T0, _yaw(0.0, 1.0), static=False)
    buffer.set_transform("camera", "optical", T0 + S, _yaw(0.0, 3.0), static=False)
    half = buffer.lookup("base", "optical", T0 + S // 2)
    np.testing.assert_allclose(half, _yaw(0.3, 0.2) @ _yaw(0.0, 2.0), atol=1e-12)
    with pytest.raises(TransformLookupError):
        buffer.lookup("base", "optical", T0 + 5 * S)
    buffer.forget_samples()
    with pytest.raises(TransformLookupError):
        buffer.lookup("base", "optical", T0)

    # static again, then re-parented: the chain to base is gone
    buffer.set_transform("camera", "optical", 0, _yaw(0.0, 0.5), static=True)
    np.testing.assert_allclose(
        buffer.lookup("base", "optical"), _yaw(0.3, 0.2) @ _yaw(0.0, 0.5), atol=1e-15
    )
    buffer.set_transform("elsewhere", "camera", 0, _yaw(0.0), static=True)
    with pytest.raises(TransformLookupError) as error:
        buffer.lookup("base", "optical")
    assert error.value.reason == "not_connected"


def _tf_message(parent: str, child: str, x: float) -> SimpleNamespace:
    header = SimpleNamespace(frame_id=parent, stamp=SimpleNamespace(sec=0, nanosec=0))
    transform = SimpleNamespace(
        translation=SimpleNamespace(x=x, y=0.0, z=0.0),
        rotation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0),
    )
    item = SimpleNamespace(header=header, child_frame_id=child, transform=transform)
    return SimpleNamespace(transforms=[item])
