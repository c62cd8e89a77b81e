"""Rigid transforms: quaternion helpers and a tf2-like buffer filled from ``/tf`` + ``/tf_static``.

Quaternions are (x, y, z, w) as in ROS messages. A 4×4 matrix ``T_a_b`` maps points from frame
``b`` into frame ``a`` (``p_a = T_a_b @ p_b``); ``lookup(target, source)`` returns
``T_target_source``, as tf2's ``lookupTransform(target_frame, source_frame, time)`` does.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from gridmap.errors import GridMapError
from gridmap.io.typestore import time_to_ns

logger = logging.getLogger(__name__)

STATIC_TOPICS = ("/tf_static",)
TF_TOPICS = ("/tf", "/tf_static")


class TransformLookupError(GridMapError, LookupError):
    """A transform is not available (unknown frame, disconnected tree, time out of range)."""


# --- quaternion and matrix helpers ---------------------------------------------------------
def quaternion_to_matrix(q: ArrayLike) -> np.ndarray:
    """(x, y, z, w) quaternion(s) → 3×3 rotation matrix (shape (..., 3, 3)); normalizes."""
    q = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("zero quaternion")
    x, y, z, w = np.moveaxis(q / norm, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def matrix_to_quaternion(matrix: ArrayLike) -> np.ndarray:
    """3×3 (or 4×4) rotation matrix → unit quaternion (x, y, z, w) with w ≥ 0."""
    m = np.asarray(matrix, dtype=np.float64)[:3, :3]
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


def transform_matrix(translation: ArrayLike, quaternion: ArrayLike) -> np.ndarray:
    """Translation (3,) and quaternion (x, y, z, w) → 4×4 matrix (also batched: (..., 4, 4))."""
    t = np.asarray(translation, dtype=np.float64)
    rotation = quaternion_to_matrix(quaternion)
    out = np.zeros((*rotation.shape[:-2], 4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def matrix_to_translation_quaternion(matrix: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """4×4 matrix → (translation (3,), quaternion (x, y, z, w))."""
    m = np.asarray(matrix, dtype=np.float64)
    return m[:3, 3].copy(), matrix_to_quaternion(m)


def invert_transform(matrix: ArrayLike) -> np.ndarray:
    """Inverse of rigid 4×4 transform(s), using Rᵀ (also batched)."""
    m = np.asarray(matrix, dtype=np.float64)
    out = np.zeros_like(m)
    rt = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def slerp(q0: ArrayLike, q1: ArrayLike, fraction: ArrayLike) -> np.ndarray:
    """Spherical linear interpolation of (x, y, z, w) quaternions (batched), shortest path."""
    a = np.asarray(q0, dtype=np.float64)
    b = np.asarray(q1, dtype=np.float64)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    t = np.asarray(fraction, dtype=np.float64)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    near = sin < 1e-9
    safe = np.where(near, 1.0, sin)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    out = wa * a + wb * b
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def transform_msg_to_matrix(transform: Any) -> np.ndarray:
    """geometry_msgs/Transform → 4×4."""
    t, r = transform.translation, transform.rotation
    return transform_matrix([t.x, t.y, t.z], [r.x, r.y, r.z, r.w])


def pose_msg_to_matrix(pose: Any) -> np.ndarray:
    """geometry_msgs/Pose → 4×4."""
    p, r = pose.position, pose.orientation
    return transform_matrix([p.x, p.y, p.z], [r.x, r.y, r.z, r.w])


# --- time series of one transform ----------------------------------------------------------
class TransformSeries:
    """Timestamped transforms of one link, interpolated in time (linear + slerp).

    Samples live in growable numpy arrays: in-order appends (the usual case when streaming a
    log) are amortized O(1), so interleaving ``add`` and ``at`` stays linear overall.
    """

    def __init__(self) -> None:
        self._size = 0
        self._stamps = np.empty(16, dtype=np.int64)
        self._translations = np.empty((16, 3))
        self._quaternions = np.empty((16, 4))

    def add(self, stamp: int, matrix: ArrayLike) -> None:
        """Insert a transform at ``stamp`` [ns] (out of order is fine; equal stamps replace)."""
        translation, quaternion = matrix_to_translation_quaternion(matrix)
        stamp = int(stamp)
        size = self._size
        if size and stamp <= self._stamps[size - 1]:
            position = int(np.searchsorted(self._stamps[:size], stamp))
            if self._stamps[position] == stamp:
                self._translations[position] = translation
                self._quaternions[position] = quaternion
                return
        else:
            position = size
        if size == self._stamps.shape[0]:
            capacity = 2 * size
            self._stamps = np.resize(self._stamps, capacity)
            self._translations = np.resize(self._translations, (capacity, 3))
            self._quaternions = np.resize(self._quaternions, (capacity, 4))
        if position < size:  # shift the later samples up by one
            self._stamps[position + 1 : size + 1] = self._stamps[position:size].copy()
            self._translations[position + 1 : size + 1] = self._translations[position:size].copy()
            self._quaternions[position + 1 : size + 1] = self._quaternions[position:size].copy()
        self._stamps[position] = stamp
        self._translations[position] = translation
        self._quaternions[position] = quaternion
        self._size = size + 1

    def __len__(self) -> int:
        return self._size

    @property
    def first(self) -> int:
        """Stamp of the first sample [ns]."""
        if not self._size:
            raise TransformLookupError("no data")
        return int(self._stamps[0])

    @property
    def last(self) -> int:
        """Stamp of the last sample [ns]."""
        if not self._size:
            raise TransformLookupError("no data")
        return int(self._stamps[self._size - 1])

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Views (stamps (M,) int64, translations (M, 3), quaternions (M, 4)), sorted by stamp."""
        size = self._size
        return self._stamps[:size], self._translations[:size], self._quaternions[:size]

    def at(self, stamps: ArrayLike, tolerance: int, name: str = "transform") -> np.ndarray:
        """Transforms (N, 4, 4) at ``stamps`` [ns].

        Between two samples: linear translation and slerp rotation. Before the first or after
        the last sample by at most ``tolerance`` ns: that end sample (no extrapolation).
        Further out: :class:`TransformLookupError`.
        """
        times, translations, quaternions = self.arrays()
        query = np.atleast_1d(np.asarray(stamps, dtype=np.int64))
        if times.size == 0:
            raise TransformLookupError(f"{name}: no data")
        outside = (query < times[0] - tolerance) | (query > times[-1] + tolerance)
        if outside.any():
            bad = int(query[outside][0])
            raise TransformLookupError(
                f"{name}: no data at {bad / 1e9:.9f} s; available from {times[0] / 1e9:.9f} s "
                f"to {times[-1] / 1e9:.9f} s (tolerance {tolerance / 1e9:g} s)"
            )
        clamped = np.clip(query, times[0], times[-1])
        upper = np.clip(np.searchsorted(times, clamped, side="left"), 1, max(times.size - 1, 1))
        lower = upper - 1
        if times.size == 1:
            upper = lower = np.zeros_like(query)
        span = (times[upper] - times[lower]).astype(np.float64)
        fraction = np.where(span > 0, (clamped - times[lower]) / np.where(span > 0, span, 1), 0.0)
        translation = translations[lower] + fraction[:, None] * (
            translations[upper] - translations[lower]
        )
        quaternion = slerp(quaternions[lower], quaternions[upper], fraction)
        return transform_matrix(translation, quaternion)


# --- the buffer ----------------------------------------------------------------------------
@dataclass
class _Link:
    parent: str
    static: bool
    series: TransformSeries


class TransformBuffer:
    """A tree of frames filled from tf2_msgs/TFMessage messages (``/tf``, ``/tf_static``).

    Static transforms are kept forever and valid at every time; dynamic ones are interpolated
    between samples and may be read up to ``tolerance`` ns before the first / after the last
    sample (clamped, not extrapolated).
    """

    def __init__(self, tolerance: int = 100_000_000) -> None:
        self.tolerance = int(tolerance)
        self._links: dict[str, _Link] = {}

    # filling ---------------------------------------------------------------------------
    def set_transform(
        self, parent: str, child: str, stamp: int, matrix: ArrayLike, static: bool = False
    ) -> None:
        """Add ``T_parent_child`` at ``stamp`` [ns]."""
        parent, child = _strip(parent), _strip(child)
        if parent == child:
            raise ValueError(f"transform from {child!r} to itself")
        link = self._links.get(child)
        if link is None or link.parent != parent or link.static != static:
            if link is not None and link.parent != parent:
                logger.warning("frame %s changes parent from %s to %s", child, link.parent, parent)
            link = _Link(parent, static, TransformSeries())
            self._links[child] = link
        if static:
            link.series = TransformSeries()
        link.series.add(int(stamp), matrix)

    def add_tf_message(self, msg: Any, static: bool = False) -> int:
        """Add every transform of a tf2_msgs/TFMessage; returns how many."""
        for transform in msg.transforms:
            self.set_transform(
                transform.header.frame_id,
                transform.child_frame_id,
                time_to_ns(transform.header.stamp),
                transform_msg_to_matrix(transform.transform),
                static=static,
            )
        return len(msg.transforms)

    def add_record(self, record: Any, latched: bool = False) -> int:
        """Add a log record (``gridmap.io.reader.LogMessage``) of ``/tf`` or ``/tf_static``.

        The record is static when its topic is ``/tf_static`` (or ``latched`` is true, e.g.
        from ``TopicInfo.latched``).
        """
        static = latched or record.topic in STATIC_TOPICS
        return self.add_tf_message(record.msg, static=static)

    @classmethod
    def from_log(cls, log: Any, tolerance: int = 100_000_000) -> TransformBuffer:
        """Read every ``/tf`` and ``/tf_static`` message of an opened log into a new buffer."""
        buffer = cls(tolerance)
        topics = [
            name
            for name, info in log.topics.items()
            if info.msgtype == "tf2_msgs/msg/TFMessage" and info.readable
        ]
        if topics:
            for record in log.messages(topics):
                buffer.add_record(record, latched=record.topic in STATIC_TOPICS)
        return buffer

    # queries ---------------------------------------------------------------------------
    @property
    def frames(self) -> list[str]:
        """Every frame known to the buffer."""
        names = set(self._links) | {link.parent for link in self._links.values()}
        return sorted(names)

    def parent(self, frame: str) -> str | None:
        """The parent of ``frame``, or None for a root / unknown frame."""
        link = self._links.get(_strip(frame))
        return link.parent if link else None

    def is_static(self, frame: str) -> bool:
        """Whether the link from ``frame`` to its parent is static."""
        link = self._links.get(_strip(frame))
        return bool(link and link.static)

    def time_range(self, frame: str) -> tuple[int, int] | None:
        """(first, last) stamp [ns] of the dynamic link above ``frame`` (None: static, unknown)."""
        link = self._links.get(_strip(frame))
        if link is None or link.static:
            return None
        return link.series.first, link.series.last

    def lookup(self, target_frame: str, source_frame: str, stamp: int | None = None) -> np.ndarray:
        """``T_target_source`` (4×4) at ``stamp`` [ns]; None → each link's latest sample."""
        return self.lookup_many(target_frame, source_frame, [stamp])[0]

    def lookup_many(
        self, target_frame: str, source_frame: str, stamps: Sequence[int | None] | np.ndarray
    ) -> np.ndarray:
        """``T_target_source`` at many stamps: (N, 4, 4), vectorized over the stamps."""
        target, source = _strip(target_frame), _strip(source_frame)
        count = len(stamps)
        if target == source:
            return np.broadcast_to(np.eye(4), (count, 4, 4)).copy()
        up_source = self._chain(source)
        up_target = self._chain(target)
        common = next((f for f in up_source if f in set(up_target)), None)
        if common is None:
            raise TransformLookupError(
                f"cannot transform {source} to {target}: the frames are not connected "
                f"(trees rooted at {up_source[-1]} and {up_target[-1]})"
            )
        t_common_source = self._to_ancestor(up_source, common, stamps)
        t_common_target = self._to_ancestor(up_target, common, stamps)
        return invert_transform(t_common_target) @ t_common_source

    def can_transform(self, target_frame: str, source_frame: str, stamp: int | None = None) -> bool:
        """Whether :meth:`lookup` would succeed."""
        try:
            self.lookup(target_frame, source_frame, stamp)
        except TransformLookupError:
            return False
        return True

    def _chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to the root."""
        known = frame in self._links or any(link.parent == frame for link in self._links.values())
        if not known:
            raise TransformLookupError(
                f"frame {frame} does not exist (known frames: {', '.join(self.frames) or 'none'})"
            )
        chain = [frame]
        while chain[-1] in self._links:
            parent = self._links[chain[-1]].parent
            if parent in chain:
                raise TransformLookupError(f"the frames {' -> '.join(chain)} form a loop")
            chain.append(parent)
        return chain

    def _to_ancestor(
        self, chain: list[str], ancestor: str, stamps: Sequence[int | None] | np.ndarray
    ) -> np.ndarray:
        count = len(stamps)
        out = np.broadcast_to(np.eye(4), (count, 4, 4)).copy()
        for frame in chain[: chain.index(ancestor)]:
            link = self._links[frame]
            name = f"transform {link.parent} -> {frame}"
            series = link.series
            if link.static:
                step = np.broadcast_to(series.at([series.last], 0, name), (count, 4, 4))
            else:
                query = np.array(
                    [series.last if s is None else int(s) for s in stamps], dtype=np.int64
                )
                step = series.at(query, self.tolerance, name)
            out = step @ out
        return out

    def describe(self) -> str:
        """One line per link: ``parent -> child (static | N samples, t0..t1 s)``."""
        lines = []
        for child, link in sorted(self._links.items()):
            if link.static:
                lines.append(f"{link.parent} -> {child} (static)")
            else:
                first, last = link.series.first, link.series.last
                lines.append(
                    f"{link.parent} -> {child} ({len(link.series)} samples, "
                    f"{first / 1e9:.3f}..{last / 1e9:.3f} s)"
                )
        return "\n".join(lines)


def _strip(frame: str) -> str:
    # tf2 rejects a leading slash but ROS 1 logs often carry one ("/map"); treat both alike
    return frame[1:] if frame.startswith("/") else frame


def tf_topics(topics: Iterable[str]) -> list[str]:
    """The tf topics among ``topics``."""
    return [t for t in topics if t in TF_TOPICS]
