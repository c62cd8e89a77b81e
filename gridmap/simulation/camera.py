"""A forward-down structured-light depth camera: vectorized ray casting against a height field.

Every pixel's ray is marched through the height field with a fixed step in depth (all rays of a
frame at once, dropping rays as they hit), and the first crossing is refined by bisection. The
measured depth then gets the structured-light noise of Nguyen et al. as used by
elevation_mapping's ``structured_light`` sensor processor (Kinect preset):
σ_z = a + b·(z − c)² + d·z^e along the optical axis and σ_l = lateral_factor·z across it.
Rays beyond the depth cutoffs or hitting the surface at a grazing angle give no return (NaN),
as a real depth camera does.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gridmap.simulation.terrain import HeightFunction

#: camera_link (x forward, y left, z up) → optical frame (z forward, x right, y down): the
#: columns are the optical axes expressed in camera_link.
LINK_TO_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class StructuredLightNoise:
    """Depth noise σ_z = a + b·(z − c)² + d·z^e and lateral noise σ_l = lateral_factor·z.

    Defaults are elevation_mapping's ``kinect_nguyen_et_al`` preset (Nguyen, Izadi & Lovell,
    2012), the same numbers as ``gridmap.mapping``'s preset of that name, so a map built with
    that preset models exactly the noise the simulator adds.
    """

    normal_factor_a: float = 0.0012
    normal_factor_b: float = 0.0019
    normal_factor_c: float = 0.4
    normal_factor_d: float = 0.0
    normal_factor_e: float = 1.0
    lateral_factor: float = 0.001376915

    def depth_sigma(self, z: np.ndarray) -> np.ndarray:
        """Standard deviation of the depth measurement at depth z (metres)."""
        z = np.asarray(z, dtype=np.float64)
        return (
            self.normal_factor_a
            + self.normal_factor_b * (z - self.normal_factor_c) ** 2
            + self.normal_factor_d * np.power(np.abs(z), self.normal_factor_e)
        )

    def lateral_sigma(self, z: np.ndarray) -> np.ndarray:
        """Standard deviation across the optical axis at depth z."""
        return self.lateral_factor * np.asarray(z, dtype=np.float64)


@dataclass(frozen=True)
class DepthCamera:
    """A pinhole depth camera; pixel (u, v) looks along ((u − cx)/f, (v − cy)/f, 1) in optical.

    ``march_step`` is the depth step of the ray march (features thinner than it along a ray can
    be missed); ``refine_iterations`` bisection steps follow, so depth errors of the caster are
    below march_step / 2**refine_iterations.
    """

    width: int = 160
    height: int = 120
    horizontal_fov: float = float(np.radians(58.0))
    cutoff_min_depth: float = 0.2
    cutoff_max_depth: float = 3.25
    max_incidence: float = float(np.radians(82.0))
    noise: StructuredLightNoise | None = field(default_factory=StructuredLightNoise)
    march_step: float = 0.01
    refine_iterations: int = 10

    @property
    def focal_length(self) -> float:
        """Focal length in pixels (square pixels)."""
        return 0.5 * self.width / np.tan(0.5 * self.horizontal_fov)

    @property
    def intrinsics(self) -> np.ndarray:
        """The 3×3 camera matrix K."""
        f = self.focal_length
        return np.array(
            [[f, 0.0, (self.width - 1) / 2.0], [0.0, f, (self.height - 1) / 2.0], [0, 0, 1.0]]
        )

    def pixel_rays(self) -> np.ndarray:
        """Rays (H·W, 3) in the optical frame with unit z, row-major over (v, u)."""
        f = self.focal_length
        u = (np.arange(self.width) - (self.width - 1) / 2.0) / f
        v = (np.arange(self.height) - (self.height - 1) / 2.0) / f
        uu, vv = np.meshgrid(u, v)
        return np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)

    def render_depth(
        self,
        terrain: HeightFunction,
        optical_to_world: np.ndarray,
        rng: np.random.Generator | None = None,
        max_height: float | None = None,
    ) -> np.ndarray:
        """Depth image (H, W) in metres of the terrain seen from the optical frame's pose.

        NaN marks no return. Without ``rng`` the depth is exact (noise-free).
        ``max_height`` (an upper bound of the terrain) lets rays start where they can first hit.
        """
        rot = np.asarray(optical_to_world, dtype=np.float64)[:3, :3]
        origin = np.asarray(optical_to_world, dtype=np.float64)[:3, 3]
        rays = self.pixel_rays() @ rot.T  # world direction per unit depth
        depth = cast_rays(
            terrain,
            origin,
            rays,
            self.cutoff_min_depth,
            self.cutoff_max_depth,
            step=self.march_step,
            refine_iterations=self.refine_iterations,
            max_height=max_height,
        )
        hit = np.isfinite(depth)
        if self.max_incidence < np.pi / 2 and np.any(hit):
            cos_limit = np.cos(self.max_incidence)
            idx = np.flatnonzero(hit)
            points = origin + depth[idx, None] * rays[idx]
            normals = _surface_normals(terrain, points[:, 0], points[:, 1])
            direction = rays[idx] / np.linalg.norm(rays[idx], axis=1, keepdims=True)
            grazing = np.abs(np.einsum("ij,ij->i", direction, normals)) < cos_limit
            depth[idx[grazing]] = np.nan
        if rng is not None and self.noise is not None:
            finite = np.isfinite(depth)
            z = depth[finite]
            depth[finite] = z + rng.standard_normal(z.size) * self.noise.depth_sigma(z)
            depth[(depth < self.cutoff_min_depth) | (depth > self.cutoff_max_depth)] = np.nan
        return depth.reshape(self.height, self.width)

    def depth_to_points(
        self, depth: np.ndarray, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """Organized cloud (H, W, 3) in the optical frame from a depth image (NaN stays NaN).

        With ``rng`` and a noise model, lateral noise σ_l(z) is added to x and y.
        """
        rays = self.pixel_rays().reshape(self.height, self.width, 3)
        points = rays * depth[..., None]
        if rng is not None and self.noise is not None:
            sigma = self.noise.lateral_sigma(np.nan_to_num(depth))
            points[..., 0] += rng.standard_normal(depth.shape) * sigma
            points[..., 1] += rng.standard_normal(depth.shape) * sigma
        return points


def _surface_normals(terrain: HeightFunction, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Unit upward normals of the height field by central differences over ±1 cm."""
    h = 0.01
    dzdx = (terrain(x + h, y) - terrain(x - h, y)) / (2 * h)
    dzdy = (terrain(x, y + h) - terrain(x, y - h)) / (2 * h)
    n = np.stack([-dzdx, -dzdy, np.ones_like(dzdx)], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def cast_rays(
    terrain: HeightFunction,
    origin: np.ndarray,
    directions: np.ndarray,
    min_depth: float,
    max_depth: float,
    *,
    step: float,
    refine_iterations: int = 12,
    max_height: float | None = None,
) -> np.ndarray:
    """First depth d in [min_depth, max_depth] where origin + d·direction meets the terrain.

    ``directions`` (N, 3) are world-frame ray directions per unit depth. Returns (N,) depths,
    NaN where a ray does not reach the surface within range. The march checks the sign of
    (ray height − terrain height) every ``step``; the bracket is then bisected.
    """
    origin = np.asarray(origin, dtype=np.float64)
    directions = np.asarray(directions, dtype=np.float64)
    n = directions.shape[0]
    start = np.full(n, float(min_depth))
    if max_height is not None and origin[2] > max_height:
        # Above the highest point, a ray cannot hit before it descends to max_height.
        dz = directions[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            entry = np.where(dz < 0.0, (origin[2] - max_height) / -dz, np.inf)
        start = np.maximum(start, entry)
    depth = np.full(n, np.nan)
    ox, oy, oz = origin
    wx, wy, wz = (np.ascontiguousarray(directions[:, k]) for k in range(3))

    def above(d: np.ndarray, sx: np.ndarray, sy: np.ndarray, sz: np.ndarray) -> np.ndarray:
        return oz + d * sz > terrain(ox + d * sx, oy + d * sy)

    # Active rays are kept compacted (their own direction arrays) so each march step touches
    # only the rays still in flight.
    idx = np.flatnonzero(start <= max_depth)
    d = start[idx]
    ax, ay, az = wx[idx], wy[idx], wz[idx]
    inside = ~above(d, ax, ay, az)  # a ray that starts below the surface hits at its start
    depth[idx[inside]] = d[inside]
    keep = ~inside
    idx, d, ax, ay, az = idx[keep], d[keep], ax[keep], ay[keep], az[keep]
    hit_idx: list[np.ndarray] = []
    hit_lo: list[np.ndarray] = []
    while idx.size:
        nxt = np.minimum(d + step, max_depth)
        is_above = above(nxt, ax, ay, az)
        crossed = ~is_above
        hit_idx.append(idx[crossed])
        hit_lo.append(d[crossed])
        keep = is_above & (nxt < max_depth)
        idx, d, ax, ay, az = idx[keep], nxt[keep], ax[keep], ay[keep], az[keep]
    if hit_idx:
        bracket = np.concatenate(hit_idx)
        a = np.concatenate(hit_lo)
        b = np.minimum(a + step, max_depth)
        bx, by, bz = wx[bracket], wy[bracket], wz[bracket]
        for _ in range(refine_iterations):
            mid = 0.5 * (a + b)
            up = above(mid, bx, by, bz)
            a = np.where(up, mid, a)
            b = np.where(up, b, mid)
        depth[bracket] = 0.5 * (a + b)
    return depth
