"""Poses from ROS messages and a time-interpolated track of them.

Supported messages: geometry_msgs/PoseWithCovarianceStamped, PoseStamped, TransformStamped,
nav_msgs/Odometry (and bare Pose / PoseWithCovariance / Transform, with stamp 0). Covariances
are 6×6 over (x, y, z, rotation about x, y, z) as in the messages.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from gridmap.errors import MessageConversionError
from gridmap.io.transforms import (
    SortedSamples,
    TransformLookupError,
    TransformSeries,
    pose_msg_to_matrix,
    transform_msg_to_matrix,
)
from gridmap.io.typestore import time_to_ns

POSE_TYPES = (
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "geometry_msgs/msg/PoseStamped",
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/TransformStamped",
)


@dataclass(frozen=True)
class Pose:
    """A pose: ``matrix`` is ``T_frame_child`` (child/body pose in ``frame_id``)."""

    stamp: int
    matrix: np.ndarray
    covariance: np.ndarray | None
    frame_id: str
    child_frame_id: str


def pose_from_message(msg: Any) -> Pose:
    """A :class:`Pose` from any supported pose message object (ROS 1 or ROS 2).

    Raises:
        MessageConversionError: the message is not a pose type.
    """
    header = getattr(msg, "header", None)
    stamp = time_to_ns(header.stamp) if header is not None else 0
    frame = str(header.frame_id) if header is not None else ""
    child = str(getattr(msg, "child_frame_id", "") or "")
    if hasattr(msg, "transform"):  # TransformStamped / Transform
        inner = msg.transform
        return Pose(stamp, transform_msg_to_matrix(inner), None, frame, child)
    if hasattr(msg, "translation") and hasattr(msg, "rotation"):
        return Pose(stamp, transform_msg_to_matrix(msg), None, frame, child)
    pose = msg if hasattr(msg, "covariance") else getattr(msg, "pose", msg)
    covariance = None
    if hasattr(pose, "covariance") and hasattr(pose, "pose"):  # PoseWithCovariance
        covariance = np.asarray(pose.covariance, dtype=np.float64).reshape(6, 6).copy()
        pose = pose.pose
    if not (hasattr(pose, "position") and hasattr(pose, "orientation")):
        kind = getattr(msg, "__msgtype__", type(msg).__name__)
        raise MessageConversionError(
            f"{kind} is not a pose message (use one of {', '.join(POSE_TYPES)})"
        )
    return Pose(stamp, pose_msg_to_matrix(pose), covariance, frame, child)


class PoseTrack:
    """Poses over time, interpolated at any stamp (linear position, slerp orientation).

    ``at(stamp)`` accepts stamps up to ``tolerance`` ns outside the recorded span (clamped to
    the end pose). Covariances are interpolated linearly between neighbours. Appending poses in
    time order is amortized O(1). For streaming a long log, ``max_history`` [ns] keeps only the
    poses of the last ``max_history`` ns (plus the one before), and ``max_gap`` [ns] refuses to
    interpolate inside longer dropouts (further than ``tolerance`` from both ends), as
    :class:`~gridmap.io.transforms.TransformBuffer` does.
    """

    def __init__(
        self,
        tolerance: int = 100_000_000,
        max_history: int | None = None,
        max_gap: int | None = None,
    ) -> None:
        self.tolerance = int(tolerance)
        self.max_history = None if max_history is None else int(max_history)
        self.max_gap = None if max_gap is None else int(max_gap)
        self.frame_id = ""
        self.child_frame_id = ""
        self._series = TransformSeries(self.max_history)
        self._covariances = SortedSamples((36,))

    @classmethod
    def from_poses(cls, poses: Iterable[Pose], tolerance: int = 100_000_000) -> PoseTrack:
        """A track holding ``poses``."""
        track = cls(tolerance)
        for pose in poses:
            track.add(pose)
        return track

    def add(self, pose: Pose) -> None:
        """Add a pose (any order)."""
        if not self.frame_id:
            self.frame_id, self.child_frame_id = pose.frame_id, pose.child_frame_id
        self._series.add(pose.stamp, pose.matrix)
        if pose.covariance is not None:
            covariance = np.asarray(pose.covariance, dtype=np.float64).reshape(36)
            self._covariances.add(int(pose.stamp), covariance)
            if self.max_history is not None:
                self._covariances.drop_older_than(self.max_history)

    def add_message(self, msg: Any) -> Pose:
        """Add the pose of a pose message; returns it."""
        pose = pose_from_message(msg)
        self.add(pose)
        return pose

    def __len__(self) -> int:
        return len(self._series)

    @property
    def last_stamp(self) -> int | None:
        """Stamp [ns] of the newest pose, None when empty."""
        return self._series.last if len(self) else None

    @property
    def stamps(self) -> np.ndarray:
        """Stamps [ns] of the recorded poses, sorted."""
        return self._series.arrays()[0]

    def span(self) -> tuple[int, int]:
        """(first, last) stamp [ns]."""
        if not len(self):
            raise TransformLookupError("pose track is empty", reason="no_data")
        return self._series.first, self._series.last

    def at(self, stamp: int) -> np.ndarray:
        """The 4×4 pose at ``stamp`` [ns]."""
        return self._series.at_one(stamp, self.tolerance, self._name(), self.max_gap)

    def at_many(self, stamps: ArrayLike) -> np.ndarray:
        """Poses (N, 4, 4) at ``stamps`` [ns], vectorized."""
        return self._series.at(stamps, self.tolerance, self._name(), self.max_gap)

    def _name(self) -> str:
        return f"pose {self.frame_id} -> {self.child_frame_id}".strip()

    def covariance_at(self, stamp: int) -> np.ndarray | None:
        """6×6 covariance at ``stamp`` (linear between neighbours), None without covariances."""
        samples = self._covariances
        if not len(samples):
            return None
        keys, values = samples.stamps, samples.values(0)
        if stamp <= keys[0]:
            return values[0].reshape(6, 6).copy()
        if stamp >= keys[-1]:
            return values[-1].reshape(6, 6).copy()
        upper = int(keys.searchsorted(stamp))
        t0, t1 = int(keys[upper - 1]), int(keys[upper])
        fraction = (stamp - t0) / (t1 - t0)
        return ((1 - fraction) * values[upper - 1] + fraction * values[upper]).reshape(6, 6)

    def pose_at(self, stamp: int) -> Pose:
        """A :class:`Pose` at ``stamp`` (interpolated matrix and covariance)."""
        return Pose(
            int(stamp),
            self.at(stamp),
            self.covariance_at(stamp),
            self.frame_id,
            self.child_frame_id,
        )
