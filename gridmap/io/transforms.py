"""Rigid transforms: quaternion helpers and a tf2-like buffer filled from ``/tf`` + ``/tf_static``.

Quaternions are (x, y, z, w) as in ROS messages. A 4×4 matrix ``T_a_b`` maps points from frame
``b`` into frame ``a`` (``p_a = T_a_b @ p_b``); ``lookup(target, source)`` returns
``T_target_source``, as tf2's ``lookupTransform(target_frame, source_frame, time)`` does.
"""

from __future__ import annotations

import logging
import math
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
_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1


class TransformLookupError(GridMapError, LookupError):
    """A transform is not available (unknown frame, disconnected tree, time out of range).

    ``reason`` says which: ``"unknown_frame"``, ``"not_connected"``, ``"loop"``, ``"no_data"``
    (a link without samples), ``"before"`` (before the first sample ever added), ``"dropped"``
    (before the oldest kept sample of a bounded history), ``"after"`` (after the last sample),
    ``"gap"`` (inside a gap longer than the buffer's ``max_gap``).
    """

    def __init__(self, message: str, reason: str = "") -> None:
        super().__init__(message)
        self.reason = reason


# --- quaternion and matrix helpers ---------------------------------------------------------
def quaternion_to_matrix(q: ArrayLike) -> np.ndarray:
    """(x, y, z, w) quaternion(s) → 3×3 rotation matrix (shape (..., 3, 3)); normalizes."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape == (4,):  # one quaternion (every message): plain floats, ~15× faster
        return _quaternion_to_matrix_1(*q.tolist())
    if q.shape == (1, 4):  # one lookup
        return _quaternion_to_matrix_1(*q[0].tolist())[None]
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


def _quaternion_to_matrix_1(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array(_rotation_rows(x, y, z, w))


def _rotation_rows(x: float, y: float, z: float, w: float) -> list[list[float]]:
    """The rows of the rotation of one quaternion, in plain floats (normalizes)."""
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm == 0:
        raise ValueError("zero quaternion")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def _transform_matrix_1(
    translation: Sequence[float], x: float, y: float, z: float, w: float
) -> np.ndarray:
    """:func:`transform_matrix` of one translation and one quaternion, in one array build."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = _rotation_rows(x, y, z, w)
    tx, ty, tz = translation
    flat = [r00, r01, r02, tx, r10, r11, r12, ty, r20, r21, r22, tz, 0.0, 0.0, 0.0, 1.0]
    return np.array(flat, dtype=np.float64).reshape(4, 4)


def matrix_to_quaternion(matrix: ArrayLike) -> np.ndarray:
    """3×3 (or 4×4) rotation matrix → unit quaternion (x, y, z, w) with w ≥ 0."""
    # Plain floats (~5× faster than numpy scalars for one matrix). No division by zero: each
    # branch's square root argument exceeds 1 (or is nan).
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(matrix, dtype=np.float64)[
        :3, :3
    ].tolist()
    trace = m00 + m11 + m22
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, s / 4]
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = [s / 4, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s]
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = [(m01 + m10) / s, s / 4, (m12 + m21) / s, (m02 - m20) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = [(m02 + m20) / s, (m12 + m21) / s, s / 4, (m10 - m01) / s]
    quaternion = np.array(q, dtype=np.float64)
    quaternion /= math.sqrt(quaternion.dot(quaternion))  # as np.linalg.norm, bit for bit
    return -quaternion if quaternion[3] < 0 else quaternion


def transform_matrix(translation: ArrayLike, quaternion: ArrayLike) -> np.ndarray:
    """Translation (3,) and quaternion (x, y, z, w) → 4×4 matrix (also batched: (..., 4, 4))."""
    t = np.asarray(translation, dtype=np.float64)
    q = np.asarray(quaternion, dtype=np.float64)
    if t.shape == (3,) and q.shape == (4,):  # one pose: one array build
        return _transform_matrix_1(t.tolist(), *q.tolist())
    rotation = quaternion_to_matrix(q)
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


def _slerp_1(a: Sequence[float], b: Sequence[float], t: float) -> list[float]:
    """:func:`slerp` of two quaternions in plain floats, with the same operations in the same
    order (numpy's ``arccos`` / ``sin`` on the floats), so the result is the same to the bit."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    norm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    a0, a1, a2, a3 = a0 / norm, a1 / norm, a2 / norm, a3 / norm
    norm = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
    b0, b1, b2, b3 = b0 / norm, b1 / norm, b2 / norm, b3 / norm
    dot = a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3
    if dot < 0:
        b0, b1, b2, b3 = -b0, -b1, -b2, -b3
    dot = abs(dot)
    # numpy's arccos may differ from math.acos in the last bit (SIMD builds)
    theta = float(np.arccos(min(max(dot, -1.0), 1.0)))
    sin = float(np.sin(theta))
    if sin < 1e-9:
        wa, wb = 1.0 - t, t
    else:
        wa = float(np.sin((1.0 - t) * theta)) / sin
        wb = float(np.sin(t * theta)) / sin
    o0, o1, o2, o3 = wa * a0 + wb * b0, wa * a1 + wb * b1, wa * a2 + wb * b2, wa * a3 + wb * b3
    norm = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2 + o3 * o3)
    return [o0 / norm, o1 / norm, o2 / norm, o3 / norm]


def transform_msg_to_matrix(transform: Any) -> np.ndarray:
    """geometry_msgs/Transform → 4×4."""
    t, r = transform.translation, transform.rotation
    return _transform_matrix_1(
        [float(t.x), float(t.y), float(t.z)], float(r.x), float(r.y), float(r.z), float(r.w)
    )


def pose_msg_to_matrix(pose: Any) -> np.ndarray:
    """geometry_msgs/Pose → 4×4."""
    p, r = pose.position, pose.orientation
    return _transform_matrix_1(
        [float(p.x), float(p.y), float(p.z)], float(r.x), float(r.y), float(r.z), float(r.w)
    )


# --- time series of one transform ----------------------------------------------------------
class SortedSamples:
    """Stamps [ns] kept sorted, each with rows of float values, in growable numpy arrays.

    Appending at the end (the usual case when streaming a log) is amortized O(1); an older
    stamp is inserted in order and an equal stamp replaces its sample. ``drop_front`` forgets
    the oldest samples in O(1): the live part is moved to the front only when the arrays grow.
    """

    def __init__(self, widths: Sequence[int]) -> None:
        self._start = 0
        self._end = 0
        self._stamps = np.empty(16, dtype=np.int64)
        self._values = [np.empty((16, width)) for width in widths]

    def __len__(self) -> int:
        return self._end - self._start

    @property
    def stamps(self) -> np.ndarray:
        """View of the stamps (M,), sorted."""
        return self._stamps[self._start : self._end]

    def values(self, which: int) -> np.ndarray:
        """View of the ``which``-th value array (M, width)."""
        return self._values[which][self._start : self._end]

    def add(self, stamp: int, *rows: ArrayLike) -> None:
        """Insert one sample (one row per value array)."""
        start, end = self._start, self._end
        if end > start and stamp <= self._stamps[end - 1]:
            position = start + int(np.searchsorted(self._stamps[start:end], stamp))
            if self._stamps[position] == stamp:
                for array, row in zip(self._values, rows, strict=True):
                    array[position] = row
                return
        else:
            position = end
        if end == self._stamps.shape[0]:
            position -= start
            self._regrow()
            start, end = self._start, self._end
            position += start
        if position < end:  # shift the later samples up by one
            for array in (self._stamps, *self._values):
                array[position + 1 : end + 1] = array[position:end].copy()
        self._stamps[position] = stamp
        for array, row in zip(self._values, rows, strict=True):
            array[position] = row
        self._end = end + 1

    def _regrow(self) -> None:
        # Room for twice the live samples: the next move comes after as many appends again.
        size = len(self)
        capacity = max(16, 2 * (size + 1))
        stamps = np.empty(capacity, dtype=np.int64)
        stamps[:size] = self.stamps
        values = []
        for which, array in enumerate(self._values):
            grown = np.empty((capacity, array.shape[1]))
            grown[:size] = self.values(which)
            values.append(grown)
        self._stamps, self._values = stamps, values
        self._start, self._end = 0, size

    def drop_front(self, count: int) -> None:
        """Forget the ``count`` oldest samples."""
        self._start += max(0, min(count, len(self)))

    def drop_older_than(self, window: int) -> None:
        """Forget the samples more than ``window`` ns older than the newest one, except the
        newest of those (so every stamp of the window stays bracketed) and the last two."""
        start, end = self._start, self._end
        if end - start <= 2:
            return
        cutoff = int(self._stamps[end - 1]) - int(window)
        if self._stamps[start + 1] >= cutoff:  # (called on every append: no views)
            return
        older = int(self.stamps.searchsorted(cutoff, side="left")) - 1
        self.drop_front(min(older, end - start - 2))


class TransformSeries:
    """Timestamped transforms of one link, interpolated in time (linear + slerp).

    Samples live in :class:`SortedSamples` (amortized O(1) in-order appends), so interleaving
    ``add`` and ``at`` over a streamed log stays linear. With ``max_history`` [ns] only the
    samples of the last ``max_history`` ns before the newest one are kept (plus the one just
    before them), so memory stays bounded on any log length.
    """

    def __init__(self, max_history: int | None = None) -> None:
        self.max_history = None if max_history is None else int(max_history)
        self._samples = SortedSamples((3, 4))
        #: The earliest stamp ever added (also after older samples were dropped).
        self.first_stamp: int | None = None

    def add(self, stamp: int, matrix: ArrayLike) -> None:
        """Insert a transform at ``stamp`` [ns] (out of order is fine; equal stamps replace)."""
        translation, quaternion = matrix_to_translation_quaternion(matrix)
        stamp = int(stamp)
        if self.first_stamp is None or stamp < self.first_stamp:
            self.first_stamp = stamp
        self._samples.add(stamp, translation, quaternion)
        if self.max_history is not None:
            self._samples.drop_older_than(self.max_history)

    def __len__(self) -> int:
        return len(self._samples)

    @property
    def first(self) -> int:
        """Stamp of the first (kept) sample [ns]."""
        if not len(self._samples):
            raise TransformLookupError("no data", reason="no_data")
        return int(self._samples.stamps[0])

    @property
    def last(self) -> int:
        """Stamp of the last sample [ns]."""
        if not len(self._samples):
            raise TransformLookupError("no data", reason="no_data")
        return int(self._samples.stamps[-1])

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Views (stamps (M,) int64, translations (M, 3), quaternions (M, 4)), sorted by stamp."""
        samples = self._samples
        return samples.stamps, samples.values(0), samples.values(1)

    def at(
        self,
        stamps: ArrayLike,
        tolerance: int,
        name: str = "transform",
        max_gap: int | None = None,
    ) -> np.ndarray:
        """Transforms (N, 4, 4) at ``stamps`` [ns].

        Between two samples: linear translation and slerp rotation. Before the first or after
        the last sample by at most ``tolerance`` ns: that end sample (no extrapolation).
        Further out: :class:`TransformLookupError`. With ``max_gap`` [ns], a stamp inside a
        gap between samples longer than that, and further than ``tolerance`` from both of its
        ends, raises too (reason ``"gap"``).
        """
        query = np.atleast_1d(np.asarray(stamps, dtype=np.int64))
        if query.shape == (1,):
            one = self._interpolate_one(int(query[0]), tolerance, max_gap)
            if one is not None:
                return one[None]
        return self._interpolate(query, tolerance, name, max_gap)

    def at_one(
        self, stamp: int, tolerance: int, name: str = "transform", max_gap: int | None = None
    ) -> np.ndarray:
        """The transform (4, 4) at one stamp: ``at([stamp], ...)[0]``, without the arrays."""
        one = self._interpolate_one(int(stamp), tolerance, max_gap)
        if one is None:
            one = self._interpolate(np.array([stamp], dtype=np.int64), tolerance, name, max_gap)[0]
        return one

    def _interpolate_one(
        self, stamp: int, tolerance: int, max_gap: int | None
    ) -> np.ndarray | None:
        """:meth:`_interpolate` of one stamp in plain floats, the same operations in the same
        order; None where that would raise (outside the tolerance, in a gap, no data): the
        errors are made in one place, :meth:`_interpolate`."""
        samples = self._samples
        count = len(samples)
        if count == 0:
            return None
        times = samples.stamps
        first, last = int(times[0]), int(times[-1])
        low, high = first - tolerance, last + tolerance
        if not (_INT64_MIN <= low <= stamp <= high <= _INT64_MAX):  # (int64 as numpy computes)
            return None
        clamped = min(max(stamp, first), last)
        if count == 1:
            lower = upper = 0
        else:
            upper = min(max(int(times.searchsorted(clamped)), 1), count - 1)
            lower = upper - 1
        t0, t1 = int(times[lower]), int(times[upper])
        span = t1 - t0
        if max_gap is not None and span > max_gap and min(clamped - t0, t1 - clamped) > tolerance:
            return None
        fraction = float(clamped - t0) / float(span) if span > 0 else 0.0
        translations, quaternions = samples.values(0), samples.values(1)
        (x0, y0, z0), (x1, y1, z1) = translations[lower].tolist(), translations[upper].tolist()
        translation = [
            x0 + fraction * (x1 - x0),
            y0 + fraction * (y1 - y0),
            z0 + fraction * (z1 - z0),
        ]
        try:
            quaternion = _slerp_1(
                quaternions[lower].tolist(), quaternions[upper].tolist(), fraction
            )
        except ZeroDivisionError:  # a zero quaternion: numpy's nan
            return None
        return _transform_matrix_1(translation, *quaternion)

    def _interpolate(
        self, query: np.ndarray, tolerance: int, name: str, max_gap: int | None
    ) -> np.ndarray:
        times, translations, quaternions = self.arrays()
        if times.size == 0:
            raise TransformLookupError(f"{name}: no data", reason="no_data")
        before = query < times[0] - tolerance
        after = query > times[-1] + tolerance
        outside = before | after
        if outside.any():
            first_bad = int(np.flatnonzero(outside)[0])
            bad = int(query[first_bad])
            if after[first_bad]:
                reason, note = "after", ""
            elif self.first_stamp is not None and self.first_stamp < times[0]:
                reason, note = "dropped", "; older samples were dropped"
            else:
                reason, note = "before", ""
            raise TransformLookupError(
                f"{name}: no data at {bad / 1e9:.9f} s; available from {times[0] / 1e9:.9f} s "
                f"to {times[-1] / 1e9:.9f} s (tolerance {tolerance / 1e9:g} s){note}",
                reason=reason,
            )
        clamped = np.clip(query, times[0], times[-1])
        upper = np.clip(np.searchsorted(times, clamped, side="left"), 1, max(times.size - 1, 1))
        lower = upper - 1
        if times.size == 1:
            upper = lower = np.zeros_like(query)
        span = times[upper] - times[lower]
        if max_gap is not None:
            in_gap = (span > max_gap) & (
                np.minimum(clamped - times[lower], times[upper] - clamped) > tolerance
            )
            if in_gap.any():
                k = int(np.flatnonzero(in_gap)[0])
                raise TransformLookupError(
                    f"{name}: no data at {query[k] / 1e9:.9f} s, inside a gap from "
                    f"{times[lower[k]] / 1e9:.9f} s to {times[upper[k]] / 1e9:.9f} s",
                    reason="gap",
                )
        span = span.astype(np.float64)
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
    matrix: np.ndarray | None = None  # a static link's transform


class TransformBuffer:
    """A tree of frames filled from tf2_msgs/TFMessage messages (``/tf``, ``/tf_static``).

    Static transforms are kept forever and valid at every time; dynamic ones are interpolated
    between samples and may be read up to ``tolerance`` ns before the first / after the last
    sample (clamped, not extrapolated). For streaming a long log, ``max_history`` [ns] keeps
    only the last ``max_history`` ns of each dynamic link (as tf2's cache time), and
    ``max_gap`` [ns] refuses to interpolate across longer gaps between samples (except within
    ``tolerance`` of either end).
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
        self._links: dict[str, _Link] = {}
        # T_target_source of the (target, source) pairs joined only by static links; emptied
        # whenever the tree or a static link changes (see set_transform)
        self._static_lookups: dict[tuple[str, str], np.ndarray] = {}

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
            link = _Link(parent, static, TransformSeries(None if static else self.max_history))
            self._links[child] = link
            self._static_lookups.clear()
        if static:
            self._static_lookups.clear()
            link.series = TransformSeries()
        link.series.add(int(stamp), matrix)
        if static:
            link.matrix = link.series.at([link.series.last], 0)[0]

    def add_tf_message(
        self, msg: Any, static: bool = False, stamp: int | None = None, strict: bool = True
    ) -> int:
        """Add every transform of a tf2_msgs/TFMessage; returns how many were added.

        ``stamp`` [ns] replaces the header stamps (e.g. the log time). With ``strict=False`` a
        transform without frame names, from a frame to itself or with a zero quaternion is
        skipped (logged at debug level) instead of raising ``ValueError``.
        """
        added = 0
        for transform in msg.transforms:
            try:
                if not strict and not (transform.header.frame_id and transform.child_frame_id):
                    raise ValueError("transform without a frame name")
                self.set_transform(
                    transform.header.frame_id,
                    transform.child_frame_id,
                    time_to_ns(transform.header.stamp) if stamp is None else stamp,
                    transform_msg_to_matrix(transform.transform),
                    static=static,
                )
            except ValueError as error:
                if strict:
                    raise
                logger.debug("skipped a transform to %s: %s", transform.child_frame_id, error)
                continue
            added += 1
        return added

    def forget_samples(self) -> None:
        """Drop every dynamic sample but keep the tree (the links and their parents)."""
        for link in self._links.values():
            if not link.static:
                link.series = TransformSeries(self.max_history)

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

    def dynamic_links(self) -> dict[str, str]:
        """child → parent of every dynamic link."""
        return {child: link.parent for child, link in self._links.items() if not link.static}

    def time_range(self, frame: str) -> tuple[int, int] | None:
        """(first, last) stamp [ns] of the dynamic link above ``frame`` (None: static, unknown
        or no samples)."""
        link = self._links.get(_strip(frame))
        if link is None or link.static or not len(link.series):
            return None
        return link.series.first, link.series.last

    def chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to the root (just ``[frame]`` for an unknown frame;
        stops before a frame would repeat)."""
        chain = [_strip(frame)]
        while (link := self._links.get(chain[-1])) is not None and link.parent not in chain:
            chain.append(link.parent)
        return chain

    def lookup(self, target_frame: str, source_frame: str, stamp: int | None = None) -> np.ndarray:
        """``T_target_source`` (4×4) at ``stamp`` [ns]; None → each link's latest sample."""
        key = (_strip(target_frame), _strip(source_frame))
        known = self._static_lookups.get(key)
        if known is not None:
            return known.copy()
        matrices, static = self._compose(*key, [stamp])
        if static:  # the same at every stamp until a link changes
            self._static_lookups[key] = matrices[0].copy()
        return matrices[0]

    def lookup_many(
        self, target_frame: str, source_frame: str, stamps: Sequence[int | None] | np.ndarray
    ) -> np.ndarray:
        """``T_target_source`` at many stamps: (N, 4, 4), vectorized over the stamps."""
        return self._compose(_strip(target_frame), _strip(source_frame), stamps)[0]

    def _compose(
        self, target: str, source: str, stamps: Sequence[int | None] | np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """``T_target_source`` (N, 4, 4), and whether every link between is static."""
        count = len(stamps)
        if target == source:
            return np.broadcast_to(np.eye(4), (count, 4, 4)).copy(), False
        up_source = self._chain(source)
        up_target = self._chain(target)
        common = next((f for f in up_source if f in set(up_target)), None)
        if common is None:
            raise TransformLookupError(
                f"cannot transform {source} to {target}: the frames are not connected "
                f"(trees rooted at {up_source[-1]} and {up_target[-1]})",
                reason="not_connected",
            )
        between = up_source[: up_source.index(common)] + up_target[: up_target.index(common)]
        static = all(self._links[f].static and self._links[f].matrix is not None for f in between)
        t_common_source = self._to_ancestor(up_source, common, stamps)
        t_common_target = self._to_ancestor(up_target, common, stamps)
        return invert_transform(t_common_target) @ t_common_source, static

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
                f"frame {frame} does not exist (known frames: {', '.join(self.frames) or 'none'})",
                reason="unknown_frame",
            )
        chain = [frame]
        while chain[-1] in self._links:
            parent = self._links[chain[-1]].parent
            if parent in chain:
                raise TransformLookupError(
                    f"the frames {' -> '.join(chain)} form a loop", reason="loop"
                )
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
            if link.static and link.matrix is not None:
                step = np.broadcast_to(link.matrix, (count, 4, 4))
            else:
                query = np.array(
                    [series.last if s is None else int(s) for s in stamps], dtype=np.int64
                )
                step = series.at(query, self.tolerance, name, self.max_gap)
            out = step @ out
        return out

    def describe(self) -> str:
        """One line per link: ``parent -> child (static | N samples, t0..t1 s)``."""
        lines = []
        for child, link in sorted(self._links.items()):
            if link.static:
                lines.append(f"{link.parent} -> {child} (static)")
            elif not len(link.series):
                lines.append(f"{link.parent} -> {child} (no samples)")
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
