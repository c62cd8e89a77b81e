"""Planar polygons, as grid_map's ``Polygon``: point-in-polygon, area, hulls, offsets.

Vertices are stored as a float64 array of shape (n, 2) in metres. The inside test is the
even-odd crossing rule with grid_map's exact formula (so a point on an edge is classified as
the C++ library classifies it) and is vectorized over many points.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Polygon"]

_MIN_VERTICES = 3


def _as_point(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """A finite 2-vector from any 2-sequence, or ValueError naming the argument."""
    try:
        point = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a pair of numbers, got {value!r}") from error
    if point.shape != (2,):
        raise ValueError(f"{name} must be a pair of numbers, got shape {point.shape}")
    if not np.all(np.isfinite(point)):
        raise ValueError(f"{name} must be finite, got {point.tolist()}")
    return point


def _as_points(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """A finite (n, 2) float64 array from a sequence of pairs, or ValueError naming it."""
    try:
        points = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a sequence of (x, y) pairs") from error
    if points.size == 0:
        return np.empty((0, 2), dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError(f"{name} must be finite")
    return points


def _cross(o: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """z of (a - o) × (b - o): positive for a counter-clockwise turn o → a → b."""
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


class Polygon:
    """A polygon given by its vertices in order (grid_map expects counter-clockwise).

    ``frame_id`` and ``timestamp`` (int, ns) are carried along as in grid_map.
    """

    def __init__(self, vertices: ArrayLike = (), frame_id: str = "", timestamp: int = 0) -> None:
        self._vertices = _as_points(vertices, "vertices")
        self.frame_id = frame_id
        self.timestamp = int(timestamp)

    # ------------------------------------------------------------------ vertices
    @property
    def vertices(self) -> NDArray[np.float64]:
        """The vertices, shape (n, 2) (a read-only view; use add_vertex to change them)."""
        view = self._vertices.view()
        view.flags.writeable = False
        return view

    @vertices.setter
    def vertices(self, value: ArrayLike) -> None:
        self._vertices = _as_points(value, "vertices")

    def add_vertex(self, vertex: ArrayLike) -> None:
        """Append a vertex at the end."""
        self._vertices = np.vstack([self._vertices, _as_point(vertex, "vertex")[None, :]])

    def remove_vertices(self) -> None:
        """Remove all vertices."""
        self._vertices = np.empty((0, 2), dtype=np.float64)

    def get_vertex(self, index: int) -> NDArray[np.float64]:
        """Vertex ``index`` (IndexError when out of range, as std::vector::at)."""
        if not -len(self) <= index < len(self):
            raise IndexError(f"vertex index {index} out of range for {len(self)} vertices")
        return self._vertices[index].copy()

    @property
    def n_vertices(self) -> int:
        """Number of vertices."""
        return int(self._vertices.shape[0])

    def __len__(self) -> int:
        return self.n_vertices

    def __getitem__(self, index: int) -> NDArray[np.float64]:
        return self.get_vertex(index)

    def __repr__(self) -> str:
        return f"Polygon({self._vertices.tolist()!r})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Polygon):
            return NotImplemented
        return bool(np.array_equal(self._vertices, other._vertices))

    __hash__ = None  # type: ignore[assignment]  # mutable

    def copy(self) -> Polygon:
        """A deep copy."""
        return Polygon(self._vertices.copy(), self.frame_id, self.timestamp)

    def _require_vertices(self, what: str, minimum: int = _MIN_VERTICES) -> None:
        if self.n_vertices < minimum:
            raise ValueError(
                f"{what} needs a polygon with at least {minimum} vertices, "
                f"this one has {self.n_vertices}"
            )

    # ------------------------------------------------------------------ queries
    def is_inside(self, point: ArrayLike) -> bool | NDArray[np.bool_]:
        """Even-odd test of a point (2,) → bool, or of points (N, 2) → bool array (N,).

        Uses grid_map's crossing formula, so boundary points fall on the same side as there.
        A polygon with fewer than three vertices contains nothing.
        """
        pts = np.asarray(point, dtype=np.float64)
        if pts.shape == (2,):
            return bool(self._inside_points(pts[None, :])[0])
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"point must have shape (2,) or (N, 2), got {pts.shape}")
        return self._inside_points(pts)

    def _inside_points(self, pts: NDArray[np.float64]) -> NDArray[np.bool_]:
        px = pts[:, 0]
        py = pts[:, 1]
        inside = np.zeros(pts.shape[0], dtype=bool)
        v = self._vertices
        n = v.shape[0]
        if n < _MIN_VERTICES:
            return inside
        # One numpy pass per edge (i, j = i - 1), not per point.
        for i in range(n):
            xi, yi = v[i]
            xj, yj = v[i - 1]
            straddles = (yi > py) != (yj > py)
            if yj == yi or not straddles.any():
                continue
            crossing = (xj - xi) * (py - yi) / (yj - yi) + xi
            inside ^= straddles & (px < crossing)
        return inside

    def area(self) -> float:
        """Unsigned area (shoelace formula); 0 for fewer than three vertices."""
        v = self._vertices
        if v.shape[0] < _MIN_VERTICES:
            return 0.0
        prev = np.roll(v, 1, axis=0)
        return abs(float(np.sum((prev[:, 0] + v[:, 0]) * (prev[:, 1] - v[:, 1]))) / 2.0)

    def centroid(self) -> NDArray[np.float64]:
        """Area centroid; ValueError for fewer than three vertices or zero area."""
        self._require_vertices("centroid()")
        v = self._vertices
        nxt = np.roll(v, -1, axis=0)
        a = v[:, 0] * nxt[:, 1] - nxt[:, 0] * v[:, 1]
        signed_area = 0.5 * float(np.sum(a))
        if signed_area == 0.0:
            raise ValueError("centroid() is undefined for a polygon with zero area")
        cx = float(np.sum(a * (v[:, 0] + nxt[:, 0])))
        cy = float(np.sum(a * (v[:, 1] + nxt[:, 1])))
        return np.array([cx, cy]) / (6.0 * signed_area)

    def bounding_box(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Axis-aligned bounding box as (center, length); ValueError without vertices."""
        self._require_vertices("bounding_box()", minimum=1)
        lo = self._vertices.min(axis=0)
        hi = self._vertices.max(axis=0)
        return (lo + hi) / 2.0, hi - lo

    def convert_to_inequality_constraints(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Half-planes (A, b) with A·x ≤ b inside; assumes a convex counter-clockwise polygon.

        As grid_map: each edge whose two (mean-centred) end points are linearly independent
        gives one row; degenerate edges are skipped.
        """
        self._require_vertices("convert_to_inequality_constraints()")
        v = self._vertices
        c = v.mean(axis=0)
        centred = v - c
        f = np.stack([centred, np.roll(centred, -1, axis=0)], axis=1)  # (n, 2, 2) edge ends
        full_rank = np.linalg.matrix_rank(f) == 2
        if not np.any(full_rank):
            return np.empty((0, 2)), np.empty(0)
        a = np.linalg.solve(f[full_rank], np.ones((int(full_rank.sum()), 2, 1)))[:, :, 0]
        b = 1.0 + a @ c
        return a, b

    # ------------------------------------------------------------------ modifiers
    def offset_inward(self, margin: float) -> Polygon:
        """Move every vertex inward by ``margin`` (convex counter-clockwise polygon assumed).

        Changes this polygon in place, like grid_map, and returns it for chaining.
        """
        self._require_vertices("offset_inward()")
        v = self._vertices
        v1 = np.roll(v, 1, axis=0) - v
        v2 = np.roll(v, -1, axis=0) - v
        v1 = v1 / np.linalg.norm(v1, axis=1, keepdims=True)
        v2 = v2 / np.linalg.norm(v2, axis=1, keepdims=True)
        angle = np.arccos(np.clip(np.sum(v1 * v2, axis=1), -1.0, 1.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            shift = (float(margin) / np.sin(angle))[:, None] * (v1 + v2)
        self._vertices = v + shift
        return self

    def thicken_line(self, thickness: float) -> Polygon:
        """Turn a two-vertex line into a rectangle reaching ``thickness`` to either side.

        Changes this polygon in place, like grid_map, and returns it; ValueError unless the
        polygon has exactly two vertices.
        """
        if self.n_vertices != 2:
            raise ValueError(
                f"thicken_line() needs exactly 2 vertices, this polygon has {self.n_vertices}"
            )
        p0, p1 = self._vertices
        connection = p1 - p0
        norm = math.hypot(connection[0], connection[1])
        if norm == 0.0:
            raise ValueError("thicken_line() needs two distinct vertices")
        orthogonal = float(thickness) * np.array([connection[1], -connection[0]]) / norm
        self._vertices = np.array(
            [p0 + orthogonal, p0 - orthogonal, p1 - orthogonal, p1 + orthogonal]
        )
        return self

    def triangulate(self) -> list[Polygon]:
        """Fan triangulation from the first vertex (correct for convex polygons)."""
        self._require_vertices("triangulate()")
        v = self._vertices
        return [Polygon([v[0], v[i + 1], v[i + 2]]) for i in range(v.shape[0] - 2)]

    # ------------------------------------------------------------------ factories
    @classmethod
    def from_circle(cls, center: ArrayLike, radius: float, n_vertices: int = 20) -> Polygon:
        """Regular polygon with ``n_vertices`` distinct vertices on the circle, counter-clockwise.

        grid_map divides the full turn by n - 1 and so repeats the first vertex at the end;
        here the n vertices are distinct (see docs/divergences.md).
        """
        c = _as_point(center, "center")
        _check_radius(radius)
        n = _check_n_vertices(n_vertices)
        theta = np.arange(n) * (2.0 * math.pi / n)
        return cls(c + radius * np.column_stack([np.cos(theta), np.sin(theta)]))

    @classmethod
    def convex_hull_of_two_circles(
        cls, center1: ArrayLike, center2: ArrayLike, radius: float, n_vertices: int = 20
    ) -> Polygon:
        """Stadium around two equal circles: a half circle of ceil(n/2) vertices around each.

        Equal centres give ``from_circle``.
        """
        c1 = _as_point(center1, "center1")
        c2 = _as_point(center2, "center2")
        _check_radius(radius)
        n = _check_n_vertices(n_vertices)
        if np.array_equal(c1, c2):
            return cls.from_circle(c1, radius, n)
        direction = c2 - c1
        to_vertex = radius * direction / math.hypot(direction[0], direction[1])
        half = math.ceil(n / 2.0)
        steps = np.arange(half) * (math.pi / (half - 1))
        parts = []
        for centre, start in ((c1, math.pi / 2.0), (c2, 3.0 * math.pi / 2.0)):
            theta = start + steps
            cos, sin = np.cos(theta), np.sin(theta)
            rotated = np.column_stack(
                [cos * to_vertex[0] - sin * to_vertex[1], sin * to_vertex[0] + cos * to_vertex[1]]
            )
            parts.append(centre + rotated)
        return cls(np.vstack(parts))

    @classmethod
    def convex_hull(cls, polygon1: Polygon, polygon2: Polygon) -> Polygon:
        """Convex hull of the vertices of two polygons (counter-clockwise)."""
        return cls.monotone_chain_convex_hull_of_points(
            np.vstack([polygon1.vertices, polygon2.vertices])
        )

    @classmethod
    def monotone_chain_convex_hull_of_points(
        cls, points: ArrayLike | Iterable[Sequence[float]]
    ) -> Polygon:
        """Andrew's monotone chain hull, counter-clockwise from the lowest-x point.

        Collinear points are dropped. As grid_map, three points or fewer are returned as given.
        """
        pts = _as_points(list(points) if not isinstance(points, np.ndarray) else points, "points")
        if pts.shape[0] <= _MIN_VERTICES:
            return cls(pts)
        ordered = pts[np.lexsort((pts[:, 1], pts[:, 0]))]
        hull: list[NDArray[np.float64]] = []
        for p in ordered:  # lower hull
            while len(hull) >= 2 and _cross(hull[-2], hull[-1], p) <= 0.0:
                hull.pop()
            hull.append(p)
        lower_size = len(hull) + 1
        for p in ordered[-2::-1]:  # upper hull
            while len(hull) >= lower_size and _cross(hull[-2], hull[-1], p) <= 0.0:
                hull.pop()
            hull.append(p)
        return cls(np.array(hull[:-1]))


def _check_radius(radius: float) -> None:
    if not (isinstance(radius, (int, float, np.floating, np.integer)) and math.isfinite(radius)):
        raise ValueError(f"radius must be a finite number, got {radius!r}")
    if radius < 0:
        raise ValueError(f"radius must not be negative, got {radius}")


def _check_n_vertices(n_vertices: int) -> int:
    n = int(n_vertices)
    if n != n_vertices or n < _MIN_VERTICES:
        raise ValueError(f"n_vertices must be an integer >= 3, got {n_vertices!r}")
    return n
