"""Synthetic terrain for the simulator: an analytic height field with steps, ramp, rocks, gap.

The terrain is a function ``height(x, y)`` of world coordinates (metres, vectorized over arrays).
It is analytic, so it serves both as the ground truth of a simulated walk and as the surface the
depth camera casts rays against. :meth:`Terrain.rasterize` turns it into a :class:`HeightField`
(a fine regular raster looked up by nearest cell), which is much cheaper to evaluate when a frame
has hundreds of thousands of rays, and :meth:`Terrain.to_grid_map` samples it at the cell centres
of a :class:`~gridmap.grid_map.GridMap` (the ``/ground_truth`` topic).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from gridmap.grid_map import GridMap


class HeightFunction(Protocol):
    """Anything that maps world (x, y) arrays to terrain heights (same shape, metres)."""

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Rock:
    """A half-ellipsoid boulder sitting on the ground: centre (x, y), radii (rx, ry), height h."""

    x: float
    y: float
    rx: float
    ry: float
    h: float

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Height of the rock above the ground under it (0 outside its footprint)."""
        q = 1.0 - ((x - self.x) / self.rx) ** 2 - ((y - self.y) / self.ry) ** 2
        return self.h * np.sqrt(np.clip(q, 0.0, None))


@dataclass(frozen=True)
class Terrain:
    """A walkable course along +x: flat floor, a flight of steps, a gap, a ramp down, rocks.

    The profile along x is piecewise: ``steps`` lists (x_start, height) pairs that take effect
    from x_start on (vertical risers), ``ramp`` = (x0, x1) blends linearly from the height at x0
    down/up to ``ramp_end_height`` at x1, and ``gap`` = (x0, x1, depth) cuts a trench across the
    whole width. Rocks are added on top of the profile.
    """

    steps: tuple[tuple[float, float], ...] = ((1.0, 0.08), (1.3, 0.16), (1.6, 0.24))
    gap: tuple[float, float, float] | None = (2.2, 2.45, -0.30)
    ramp: tuple[float, float] | None = (2.8, 3.8)
    ramp_end_height: float = 0.0
    rocks: tuple[Rock, ...] = field(
        default_factory=lambda: (
            Rock(0.55, 0.35, 0.12, 0.10, 0.08),
            Rock(0.75, -0.30, 0.15, 0.12, 0.12),
            Rock(0.45, -0.05, 0.06, 0.06, 0.04),
            Rock(4.2, 0.05, 0.10, 0.14, 0.10),
            Rock(4.6, -0.35, 0.18, 0.12, 0.15),
            Rock(5.0, 0.30, 0.12, 0.12, 0.07),
            Rock(3.3, 0.40, 0.10, 0.08, 0.06),
        )
    )
    base_height: float = 0.0

    @classmethod
    def flat(cls, height: float = 0.0) -> Terrain:
        """A flat floor at ``height`` (for tests with an analytic answer)."""
        return cls(steps=(), gap=None, ramp=None, rocks=(), base_height=height)

    def profile(self, x: np.ndarray) -> np.ndarray:
        """The height of the course as a function of x alone (steps, gap, ramp; no rocks)."""
        x = np.asarray(x, dtype=np.float64)
        z = np.full(x.shape, self.base_height, dtype=np.float64)
        for x_start, height in self.steps:
            z = np.where(x >= x_start, self.base_height + height, z)
        if self.ramp is not None:
            x0, x1 = self.ramp
            top = self._profile_before(x0)
            frac = np.clip((x - x0) / (x1 - x0), 0.0, 1.0)
            ramp_z = top + frac * (self.base_height + self.ramp_end_height - top)
            z = np.where(x >= x0, ramp_z, z)
        if self.gap is not None:
            g0, g1, depth = self.gap
            z = np.where((x >= g0) & (x < g1), self.base_height + depth, z)
        return z

    def _profile_before(self, x0: float) -> float:
        """The step height in force just before x0 (the ramp starts from there)."""
        z = self.base_height
        for x_start, height in self.steps:
            if x_start <= x0:
                z = self.base_height + height
        return z

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Terrain height at world (x, y) (arrays broadcast together)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        z = self.profile(x)
        for rock in self.rocks:
            z = z + rock.height(x, y)
        return z

    __call__ = height

    def color(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Surface colour (..., 3) uint8 at world (x, y): sand floor, grey steps (darker
        higher up), green ramp, dark gap floor, brown-grey rocks."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        rgb = np.empty((*x.shape, 3), dtype=np.uint8)
        rgb[...] = (194, 178, 128)
        for k, (x_start, _) in enumerate(self.steps):
            shade = max(0, 160 - 20 * k)
            rgb[x >= x_start] = (shade, shade, shade + 15)
        if self.ramp is not None:
            rgb[x >= self.ramp[0]] = (90, 140, 90)
            rgb[x >= self.ramp[1]] = (194, 178, 128)
        if self.gap is not None:
            rgb[(x >= self.gap[0]) & (x < self.gap[1])] = (40, 40, 40)
        on_rock = np.zeros(x.shape, dtype=bool)
        for rock in self.rocks:
            on_rock |= rock.height(x, y) > 1e-3
        rgb[on_rock] = (105, 100, 95)
        return rgb

    def discontinuities(self) -> list[float]:
        """x positions of vertical edges (risers and gap walls), where cell errors concentrate."""
        edges = [x for x, _ in self.steps]
        if self.gap is not None:
            edges += [self.gap[0], self.gap[1]]
        return sorted(edges)

    def rasterize(
        self,
        bounds: Sequence[float] = (-2.0, 7.0, -3.0, 3.0),
        resolution: float = 0.005,
    ) -> HeightField:
        """Sample the terrain on a regular raster covering (x_min, x_max, y_min, y_max)."""
        return HeightField.from_function(self.height, bounds, resolution)

    def to_grid_map(
        self,
        length: Sequence[float],
        resolution: float,
        position: Sequence[float] = (0.0, 0.0),
        *,
        frame_id: str = "odom",
        timestamp: int = 0,
        layer: str = "elevation",
    ) -> GridMap:
        """A GridMap whose ``layer`` holds the terrain height at every cell centre."""
        from gridmap.grid_map import GridMap

        grid = GridMap([layer])
        grid.set_geometry(length, resolution, position)
        grid.frame_id = frame_id
        grid.timestamp = int(timestamp)
        x, y = grid.cell_positions()
        grid[layer][...] = self.height(x, y).astype(np.float32)
        return grid


@dataclass(frozen=True)
class HeightField:
    """A height raster: ``z[ix, iy]`` at x = x_min + (ix + 0.5)·r, y = y_min + (iy + 0.5)·r.

    Lookups take the nearest sample; points outside the raster get the edge value.
    """

    z: np.ndarray
    x_min: float
    y_min: float
    resolution: float

    @classmethod
    def from_function(
        cls, function: HeightFunction, bounds: Sequence[float], resolution: float
    ) -> HeightField:
        """Sample ``function`` at the centres of a raster covering ``bounds``."""
        x_min, x_max, y_min, y_max = (float(b) for b in bounds)
        nx = max(1, round((x_max - x_min) / resolution))
        ny = max(1, round((y_max - y_min) / resolution))
        xs = x_min + (np.arange(nx) + 0.5) * resolution
        ys = y_min + (np.arange(ny) + 0.5) * resolution
        z = function(xs[:, None], ys[None, :]).astype(np.float32)
        return cls(z=np.ascontiguousarray(z), x_min=x_min, y_min=y_min, resolution=resolution)

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Height at (x, y) by nearest raster sample (clamped to the raster)."""
        nx, ny = self.z.shape
        inv = 1.0 / self.resolution
        ix = np.clip(((np.asarray(x) - self.x_min) * inv).astype(np.int64), 0, nx - 1)
        iy = np.clip(((np.asarray(y) - self.y_min) * inv).astype(np.int64), 0, ny - 1)
        return self.z[ix, iy]

    @property
    def max_height(self) -> float:
        """The highest sample (an upper bound for ray marching)."""
        return float(np.max(self.z))
