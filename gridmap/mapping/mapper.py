"""ElevationMapper: the robot-centric elevation mapping pipeline on a GridMap.

Per point cloud (``add_point_cloud``), in the order of ``ElevationMapping::pointCloudCallback``:
time check (``time_tolerance``), map move to the track point, motion update, the per-point
front end (point filters, transform, point variances, cell indices: one compiled pass in
``point_kernels``), measurement update, clean-up, and — at ``visibility_cleanup_rate``
in log time — the visibility clean-up. Every call returns an :class:`UpdateStats`; counters of
rejected input accumulate in :attr:`ElevationMapper.summary`.
"""

from __future__ import annotations

import functools
import logging
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gridmap.colors import pack_rgb, unpack_rgb
from gridmap.errors import MappingError
from gridmap.grid_map import GridMap
from gridmap.mapping import fusion, point_filter, visibility
from gridmap.mapping.config import MappingConfig, SensorProcessorConfig
from gridmap.mapping.measurement_update import (
    UpdateParams,
    UpdateScratch,
    clean,
    measurement_update,
)
from gridmap.mapping.motion_update import MotionIncrement, RobotMotionMapUpdater, nearest_psd
from gridmap.mapping.point_kernels import FrontEndResult, process_points
from gridmap.mapping.sensor_models import check_sensor_config

logger = logging.getLogger(__name__)

RAW_LAYERS = (
    "elevation",
    "variance",
    "horizontal_variance_x",
    "horizontal_variance_y",
    "horizontal_variance_xy",
    "color",
    "time",
    "lowest_scan_point",
    "sensor_x_at_lowest_scan",
    "sensor_y_at_lowest_scan",
    "sensor_z_at_lowest_scan",
)
_MOTION_LAYERS = (
    "elevation",
    "variance",
    "horizontal_variance_x",
    "horizontal_variance_y",
    "horizontal_variance_xy",
)
FUSED_LAYERS = ("elevation", "upper_bound", "lower_bound", "color")
# layers held at once while mapping: raw + fused (+ variance) + fusion/visibility temporaries
# + the measurement update's per-cell scratch (48 bytes a cell: 12 float32 layers' worth)
_MEMORY_LAYERS = len(RAW_LAYERS) + len(FUSED_LAYERS) + 1 + 8 + 12


@dataclass
class UpdateStats:
    """What one ``add_point_cloud`` / ``update_motion`` call did (for run summaries)."""

    stamp: int
    points_in: int = 0
    points_finite: int = 0
    points_after_voxel: int = 0
    points_after_depth: int = 0
    points_after_height: int = 0
    points_valid_variance: int = 0
    points_in_map: int = 0
    points_used: int = 0
    cells_updated: int = 0
    cells_initialized: int = 0
    cells_fused: int = 0
    cells_ignored: int = 0
    cells_raised: int = 0
    cells_noise: int = 0
    cells_over_max_variance: int = 0
    cells_removed_visibility: int = 0
    motion_updated: bool = False
    skipped: str = ""  # non-empty: why the cloud was not used
    warnings: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)  # seconds per stage

    @property
    def total_time(self) -> float:
        """Sum of the stage times (s)."""
        return float(sum(self.timings.values()))


def _as_transform(matrix: Any, name: str) -> np.ndarray:
    t = np.asarray(matrix, dtype=np.float64)
    if t.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 matrix, got shape {t.shape}")
    return t


def _transform_problem(t: np.ndarray) -> str:
    if not np.isfinite(t).all():
        return "contains NaN or infinity"
    r = t[:3, :3]
    if np.abs(r.T @ r - np.eye(3)).max() > 1e-3 or np.linalg.det(r) < 0:
        return "its rotation is not orthonormal"
    return ""


class ElevationMapper:
    """Robot-centric probabilistic elevation mapping (elevation_mapping's method)."""

    def __init__(self, config: MappingConfig | None = None) -> None:
        self.config = cfg = config or MappingConfig()
        check_sensor_config(cfg.sensor_processor)
        for source in cfg.input_sources:
            check_sensor_config(source.sensor_processor)
        n0 = int(np.floor(cfg.length_in_x / cfg.resolution + 0.5))
        n1 = int(np.floor(cfg.length_in_y / cfg.resolution + 0.5))
        need = n0 * n1 * _MEMORY_LAYERS * 4
        if need > cfg.max_map_memory_bytes:
            raise MappingError(
                f"a map of {cfg.length_in_x} x {cfg.length_in_y} m at resolution "
                f"{cfg.resolution} m has {n0} x {n1} cells; with {_MEMORY_LAYERS} float32 layers "
                f"it needs {need / 1e9:.2f} GB, more than the limit of "
                f"{cfg.max_map_memory_bytes / 1e9:.2f} GB (max_map_memory_bytes); use a coarser "
                "resolution or a smaller length_in_x/length_in_y"
            )
        self._raw = GridMap(list(RAW_LAYERS))
        self._raw.set_geometry(cfg.length, cfg.resolution, cfg.position)
        self._raw.set_basic_layers(["elevation", "variance"])
        self._raw.frame_id = cfg.map_frame_id.lstrip("/") or "map"
        self._motion = RobotMotionMapUpdater(cfg.robot_motion_map_update)
        self._params = UpdateParams(
            mahalanobis_distance_threshold=cfg.mahalanobis_distance_threshold,
            scanning_duration=cfg.scanning_duration,
            increase_height_alpha=cfg.increase_height_alpha,
            multi_height_noise=cfg.multi_height_noise,
            min_horizontal_variance=cfg.min_horizontal_variance_value,
            min_variance=cfg.min_variance,
        )
        # per-cloud work buffers kept between clouds: fresh multi-MB temporaries every cloud
        # cost page faults (the allocator returns freed memory to the OS between clouds)
        self._work: dict[str, np.ndarray] = {}
        self._update_scratch = UpdateScratch(int(np.prod(self._raw.size)))
        _compile_kernels()
        self.initial_stamp: int | None = None
        self.last_update_stamp: int | None = None
        self.last_visibility_stamp: int | None = None
        self._initialized = False
        self.summary: Counter[str] = Counter()

    # -- properties ---------------------------------------------------------------------------

    @property
    def raw_map(self) -> GridMap:
        """The raw elevation map (layers as in elevation_mapping; shared, not a copy)."""
        return self._raw

    def clear(self) -> None:
        """Empty the map (keeps geometry and position)."""
        self._raw.clear_all()

    def _seconds(self, stamp: int) -> float:
        if self.initial_stamp is None:
            self.initial_stamp = int(stamp)
        return (int(stamp) - self.initial_stamp) * 1e-9

    def _buffer(self, name: str, shape: tuple[int, ...], dtype: Any) -> np.ndarray:
        """A reusable uninitialised work array (valid until the next request of ``name``)."""
        size = int(np.prod(shape))
        buf = self._work.get(name)
        if buf is None or buf.dtype != np.dtype(dtype) or buf.size < size:
            buf = self._work[name] = np.empty(max(size, 1), dtype=dtype)
        return buf[:size].reshape(shape)

    def _flat_layers(self) -> dict[str, np.ndarray]:
        """The raw layers as 1-D views (the measurement update's and clean()'s input)."""
        return {name: self._raw.get(name).reshape(-1) for name in RAW_LAYERS}

    def _clean(self, layers: dict[str, np.ndarray]) -> int:
        """clean() with the configured variance limits; the number of cells over the maximum."""
        cfg = self.config
        return clean(
            layers,
            cfg.min_variance,
            cfg.max_variance,
            cfg.min_horizontal_variance_value,
            cfg.max_horizontal_variance,
        )

    # -- input checks -------------------------------------------------------------------------

    def _transforms_ok(self, stats: UpdateStats, **transforms: np.ndarray) -> bool:
        """False (the cloud skipped, counted) when one of the named transforms is unusable."""
        for name, t in transforms.items():
            problem = _transform_problem(t)
            if problem:
                stats.skipped = f"{name} {problem}"
                self.summary["bad_transform"] += 1
                return False
        return True

    def _check_stamp(self, stamp: int, stats: UpdateStats) -> bool:
        """False when the stamp is older than the last update by more than time_tolerance."""
        if self.last_update_stamp is None:
            return True
        tolerance = round(self.config.time_tolerance * 1e9)
        if stamp + tolerance < self.last_update_stamp:
            stats.skipped = (
                f"stamp {stamp} is {(self.last_update_stamp - stamp) * 1e-9:.3f} s before the last "
                f"update (time_tolerance {self.config.time_tolerance} s)"
            )
            self.summary["stale_stamp"] += 1
            return False
        return True

    def _covariance(self, covariance: Any, stats: UpdateStats) -> np.ndarray | None:
        """A usable 6×6 PSD covariance, or None (missing or unusable; counted)."""
        if covariance is None:
            return None
        cov = np.asarray(covariance, dtype=np.float64)
        if cov.shape == (36,):
            cov = cov.reshape(6, 6)
        if cov.shape != (6, 6):
            raise ValueError(f"pose_covariance must be 6x6 (or 36 values), got shape {cov.shape}")
        if not np.isfinite(cov).all():
            stats.warnings.append("pose covariance contains NaN/inf: ignored")
            self.summary["bad_covariance"] += 1
            return None
        sym = 0.5 * (cov + cov.T)
        w = np.linalg.eigvalsh(sym)
        scale = max(1e-12, float(np.abs(w).max()))
        if w.min() < -1e-9 * scale or not np.allclose(cov, cov.T, atol=1e-12 * scale + 1e-15):
            stats.warnings.append("pose covariance not symmetric positive semi-definite: projected")
            self.summary["non_psd_covariance"] += 1
            return nearest_psd(sym)
        return sym

    # -- map location and motion --------------------------------------------------------------

    def _move_to_track_point(self, base_to_map: np.ndarray, stamp: int) -> None:
        cfg = self.config
        track = base_to_map @ np.array([cfg.track_point_x, cfg.track_point_y, cfg.track_point_z, 1])
        self._raw.move(track[:2])
        if cfg.initialize_elevation_map and not self._initialized:
            self._initialized = True
            self._initialize_floor(base_to_map, stamp)

    def _initialize_floor(self, base_to_map: np.ndarray, stamp: int) -> None:
        """elevation_mapping's planar floor initializer: a flat patch under the robot.

        A ``length_in_x_init_submap`` × ``length_in_y_init_submap`` rectangle (map axes) around
        the base gets the base height + ``init_submap_height_offset`` with
        ``init_submap_variance``. (The original reads the height of ``target_frame_init_submap``
        from TF; here the base frame stands in for it.)
        """
        cfg = self.config
        if cfg.initialization_method != 0:
            logger.warning(
                "initialization_method %d is unknown; no initialisation", cfg.initialization_method
            )
            return
        m = self._raw
        x, y = m.cell_positions()
        px, py, pz = base_to_map[:3, 3]
        patch = (np.abs(x - px) <= 0.5 * cfg.length_in_x_init_submap) & (
            np.abs(y - py) <= 0.5 * cfg.length_in_y_init_submap
        )
        m.get("elevation")[patch] = pz + cfg.init_submap_height_offset
        m.get("variance")[patch] = cfg.init_submap_variance
        m.get("horizontal_variance_x")[patch] = cfg.min_horizontal_variance_value
        m.get("horizontal_variance_y")[patch] = cfg.min_horizontal_variance_value
        m.get("horizontal_variance_xy")[patch] = 0.0
        m.get("time")[patch] = self._seconds(stamp)

    def _motion_update(
        self, base_to_map: np.ndarray, covariance: np.ndarray, stamp: int, stats: UpdateStats
    ) -> None:
        if self.last_update_stamp is not None and stamp < self.last_update_stamp:
            return  # within time_tolerance: elevation_mapping ignores the motion update
        increment = self._motion.step(base_to_map, covariance, stamp)
        if increment is None:
            return
        # valid cells only (finite elevation and variance); the others are left alone
        increment.apply(
            {name: self._raw.get(name) for name in _MOTION_LAYERS}, *self._raw.cell_axes()
        )
        stats.cells_over_max_variance += self._clean(self._flat_layers())
        stats.motion_updated = True

    def update_motion(self, base_to_map: Any, pose_covariance: Any, stamp: int) -> UpdateStats:
        """Motion-only update: move the map to the track point and grow the variances."""
        stats = UpdateStats(stamp=int(stamp))
        t0 = time.perf_counter()
        pose = _as_transform(base_to_map, "base_to_map")
        if not self._transforms_ok(stats, base_to_map=pose):
            return stats
        if not self._check_stamp(int(stamp), stats):
            return stats
        self._move_to_track_point(pose, int(stamp))
        cov = self._covariance(pose_covariance, stats)
        if cov is not None:
            self._motion_update(pose, cov, int(stamp), stats)
        if self.last_update_stamp is None or stamp > self.last_update_stamp:
            self.last_update_stamp = int(stamp)
            self._raw.timestamp = int(stamp)
        stats.timings["motion"] = time.perf_counter() - t0
        return stats

    # -- point clouds -------------------------------------------------------------------------

    def add_point_cloud(  # noqa: PLR0917 - the signature of design.md §3
        self,
        points: Any,
        stamp: int,
        sensor_to_base: Any,
        base_to_map: Any,
        pose_covariance: Any = None,
        colors: Any = None,
        source: str | None = None,
    ) -> UpdateStats:
        """Fuse one point cloud into the raw map.

        ``points``: (N, 3) in the sensor frame, or (H, W, 3) organized (needed by the stereo
        model; NaN or (0, 0, 0) for no return). ``stamp``: int ns. Transforms: 4×4 homogeneous.
        ``pose_covariance``: 6×6 (x y z rx ry rz) of the base in the map frame, or None.
        ``colors``: (N,) packed RGB float32/uint32 or (N, 3) uint8. ``source``: the name or
        topic of an ``input_sources`` entry whose sensor processor to use.
        """
        cfg = self.config
        stamp = int(stamp)
        stats = UpdateStats(stamp=stamp)
        timings = stats.timings
        sensor_cfg: SensorProcessorConfig = cfg.sensor_processor_for(source)

        pts, image_shape = _point_rows(points)
        organized = image_shape is not None
        stats.points_in = len(pts)
        sensor_to_base = _as_transform(sensor_to_base, "sensor_to_base")
        base_to_map = _as_transform(base_to_map, "base_to_map")
        if not self._transforms_ok(stats, sensor_to_base=sensor_to_base, base_to_map=base_to_map):
            return stats
        if not self._check_stamp(stamp, stats):
            return stats
        packed = _packed_colors(colors, len(pts))
        if sensor_cfg.type == "stereo" and not organized:
            raise MappingError(
                "the stereo sensor model needs an organized (H, W, 3) cloud for pixel coordinates"
            )

        # map location and motion prediction (before the measurement, as in the original)
        t0 = time.perf_counter()
        self._move_to_track_point(base_to_map, stamp)
        cov = self._covariance(pose_covariance, stats)
        if cov is not None:
            self._motion_update(base_to_map, cov, stamp, stats)
        if cfg.enable_continuous_cleanup:
            self._raw.clear_all()
        timings["motion"] = time.perf_counter() - t0

        # the per-point front end in one pass: filters, transform, variances, cell indices
        t0 = time.perf_counter()
        sensor_to_map = base_to_map @ sensor_to_base
        front = self._process_points(
            pts, packed, image_shape, sensor_cfg, sensor_to_map, base_to_map, cov, stats
        )
        timings["points"] = time.perf_counter() - t0
        dropped = stats.points_after_height - stats.points_valid_variance
        if dropped:
            stats.warnings.append(f"{dropped} points with invalid variance dropped")

        # measurement update
        t0 = time.perf_counter()
        if stats.points_in_map == 0:
            stats.skipped = "no valid points inside the map"
            self.summary["empty_cloud"] += 1
            timings["update"] = time.perf_counter() - t0
            self._finish(stamp, stats)
            return stats
        layers = self._flat_layers()
        counts = measurement_update(
            layers,
            front.cells,
            front.z,
            front.variances,
            front.colors,
            sensor_position=sensor_to_map[:3, 3],
            time_now=self._seconds(stamp),
            params=self._params,
            scratch=self._update_scratch,
        )
        timings["update"] = time.perf_counter() - t0
        stats.points_used = counts.points_used
        stats.cells_updated = counts.cells
        for name in ("initialized", "fused", "ignored", "raised", "noise"):
            setattr(stats, f"cells_{name}", getattr(counts, f"cells_{name}"))

        t0 = time.perf_counter()
        stats.cells_over_max_variance += self._clean(layers)
        timings["clean"] = time.perf_counter() - t0
        self._finish(stamp, stats)
        return stats

    def _process_points(  # noqa: PLR0917
        self,
        pts: np.ndarray,
        packed: np.ndarray | None,
        image_shape: tuple[int, int] | None,
        sensor_cfg: SensorProcessorConfig,
        sensor_to_map: np.ndarray,
        base_to_map: np.ndarray,
        cov: np.ndarray | None,
        stats: UpdateStats,
    ) -> FrontEndResult:
        """Sensor-frame points → the kept points' cells, heights, variances (counted in stats).

        One compiled pass (``point_kernels``); with the voxel grid on, the invalid points are
        removed and the voxel grid applied in numpy first.
        """
        pts = pts.astype(np.float32, copy=False)
        pixels: dict[str, np.ndarray | None] = {}
        if sensor_cfg.apply_voxelgrid_filter:
            width = image_shape[1] if image_shape else 0
            pts, packed, rows, cols = self._voxel_filter(pts, packed, width, sensor_cfg, stats)
            pixels = {"pixel_rows": rows, "pixel_cols": cols}
        n = len(pts)
        front = process_points(
            pts,
            packed,
            sensor_cfg,
            self._raw,
            sensor_to_map=sensor_to_map,
            base_to_map=base_to_map,
            rotation_covariance=None if cov is None else cov[3:, 3:],
            image_shape=image_shape,
            check_valid=not sensor_cfg.apply_voxelgrid_filter,
            buffers=(
                self._buffer("cells", (n,), np.int32),
                self._buffer("heights", (n,), np.float32),
                self._buffer("variances", (n,), np.float32),
                self._buffer("colors", (n if packed is not None else 0,), np.uint32),
            ),
            **pixels,
        )
        if not sensor_cfg.apply_voxelgrid_filter:
            stats.points_finite = stats.points_after_voxel = front.points_finite
        stats.points_after_depth = front.points_after_depth
        stats.points_after_height = front.points_after_height
        stats.points_valid_variance = front.points_valid_variance
        stats.points_in_map = front.points_in_map
        return front

    @staticmethod
    def _voxel_filter(
        pts: np.ndarray,
        packed: np.ndarray | None,
        width: int,
        sensor_cfg: SensorProcessorConfig,
        stats: UpdateStats,
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """Valid points, then the voxel grid (numpy); their colours and stereo pixel rows/cols."""
        keep = np.flatnonzero(point_filter.valid_point_mask(pts))
        stats.points_finite = len(keep)
        pts = pts[keep]
        col = None if packed is None else packed[keep]
        rows = cols = None
        if sensor_cfg.type == "stereo":
            rows, cols = np.divmod(keep, width)
        if len(pts):
            rgb = None if col is None else unpack_rgb(col.view(np.uint32)).astype(np.float64)
            pix = None if rows is None else np.stack([rows, cols], axis=1)
            pts, (rgb, pix) = point_filter.voxel_grid(
                pts, sensor_cfg.voxelgrid_filter_size, rgb, pix
            )
            col = None if rgb is None else pack_rgb(np.rint(rgb).astype(np.uint8))
            if pix is not None:
                rows, cols = pix[:, 0], pix[:, 1]
        stats.points_after_voxel = len(pts)
        return pts, col, rows, cols

    def _finish(self, stamp: int, stats: UpdateStats) -> None:
        if self.last_update_stamp is None or stamp > self.last_update_stamp:
            self.last_update_stamp = stamp
        self._raw.timestamp = int(self.last_update_stamp)
        cfg = self.config
        if cfg.enable_visibility_cleanup and not cfg.enable_continuous_cleanup:
            period = 1.0 / cfg.visibility_cleanup_rate if cfg.visibility_cleanup_rate > 0 else None
            if period is not None:
                if self.last_visibility_stamp is None:
                    self.last_visibility_stamp = stamp
                elif (stamp - self.last_visibility_stamp) * 1e-9 >= period:
                    t0 = time.perf_counter()
                    stats.cells_removed_visibility = self.visibility_cleanup(stamp)
                    stats.timings["visibility"] = time.perf_counter() - t0
                    self.last_visibility_stamp = stamp
        for key in ("points_in", "points_in_map", "points_used", "cells_updated"):
            self.summary[key] += getattr(stats, key)
        self.summary["clouds"] += 1

    # -- visibility clean-up and fusion -------------------------------------------------------

    def visibility_cleanup(self, stamp: int) -> int:
        """Remove cells that later rays passed beneath; returns the number of removed cells."""
        m = self._raw
        layers = {name: m.get(name) for name in (*visibility.CELL_LAYERS, *visibility.SCAN_LAYERS)}
        r = m.resolution
        origin = m.position + 0.5 * m.length - 0.5 * r  # unwrapped cell (0, 0)
        max_h = visibility.max_height_layer(
            layers,
            start_index=tuple(m.start_index),
            origin_x=float(origin[0]),
            origin_y=float(origin[1]),
            resolution=r,
        )
        n = visibility.remove_seen_through(
            layers,
            max_h,
            time_now=self._seconds(stamp),
            scanning_duration=self.config.scanning_duration,
        )
        for name in visibility.SCAN_LAYERS:
            m.clear(name)
        if n:
            self.summary["cells_removed_visibility"] += n
        return n

    def fuse(
        self,
        position: Any = None,
        length: Any = None,
        compute_variance: bool | None = None,
    ) -> GridMap:
        """The fused map (layers elevation, upper_bound, lower_bound, color [, variance]).

        Without arguments the whole map; with ``position`` and ``length`` the submap around it
        (fused from the whole raw map, returned with the submap's geometry).
        """
        m = self._raw
        want_var = (
            self.config.compute_fused_variance if compute_variance is None else compute_variance
        )
        target = None
        if (position is None) != (length is None):
            raise ValueError("fuse() needs both position and length, or neither")
        if position is not None:
            px, py = (float(v) for v in position)
            lx, ly = (float(v) for v in length)
            if not (lx > 0 and ly > 0):
                raise ValueError(f"length must be positive, got {length!r}")
            x, y = m.cell_positions()
            half = 0.5 * m.resolution  # a cell belongs when it overlaps the requested area
            inside = (np.abs(x - px) < 0.5 * lx + half) & (np.abs(y - py) < 0.5 * ly + half)
            target = np.roll(inside, (-m.start_index[0], -m.start_index[1]), axis=(0, 1))
        result = fusion.fuse_layers(
            m.get_unwrapped("elevation"),
            m.get_unwrapped("variance"),
            m.get_unwrapped("horizontal_variance_x"),
            m.get_unwrapped("horizontal_variance_y"),
            m.get_unwrapped("horizontal_variance_xy"),
            color=m.get_unwrapped("color"),
            resolution=m.resolution,
            target=target,
            compute_variance=want_var,
        )
        layers = list(FUSED_LAYERS) + (["variance"] if want_var else [])
        fused = GridMap(layers)
        fused.set_geometry(m.length, m.resolution, m.position)
        fused.set_start_index(m.start_index)
        fused.set_basic_layers(["elevation", "upper_bound", "lower_bound"])
        fused.frame_id = m.frame_id
        fused.timestamp = m.timestamp
        fused.set_unwrapped("elevation", result.elevation)
        fused.set_unwrapped("upper_bound", result.upper_bound)
        fused.set_unwrapped("lower_bound", result.lower_bound)
        fused.set_unwrapped("color", result.color)
        if want_var and result.variance is not None:
            fused.set_unwrapped("variance", result.variance)
        if position is not None:
            return fused.get_submap(position, length)
        return fused


# ------------------------------------------------------------------------------------------
# helpers


@functools.cache
def _compile_kernels() -> None:
    """Compile the update and motion kernels (or load them from numba's disk cache) on a
    one-cell map, so that the first cloud's stage times are its work, not the compilation
    (a few seconds, once per installation)."""
    layers = {name: np.full(1, np.nan, dtype=np.float32) for name in RAW_LAYERS}
    one = np.ones(1, dtype=np.float32)
    measurement_update(
        layers,
        np.zeros(1, dtype=np.int32),
        one,
        one,
        None,
        sensor_position=np.zeros(3),
        time_now=0.0,
        params=UpdateParams(),
    )
    grid = {name: np.ones((1, 1), dtype=np.float32) for name in _MOTION_LAYERS}
    MotionIncrement(np.zeros(3), 0.0, np.zeros(3), np.array([0.0, 0.0, 1.0])).apply(
        grid, np.zeros(1), np.zeros(1)
    )


def _point_rows(points: Any) -> tuple[np.ndarray, tuple[int, int] | None]:
    """(N, 3) rows of an (N, ≥3) or organized (H, W, ≥3) cloud, and (H, W) (None if flat)."""
    pts = np.asarray(points)
    if pts.ndim == 3:
        if pts.shape[2] < 3:
            raise ValueError(f"organized points must be (H, W, 3), got {pts.shape}")
        height, width = pts.shape[:2]
        return pts[:, :, :3].reshape(-1, 3), (int(height), int(width))
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise ValueError(f"points must be (N, 3) or (H, W, 3), got shape {pts.shape}")
    return pts[:, :3], None


def _packed_colors(colors: Any, n: int) -> np.ndarray | None:
    """Colours as float32 carrying packed 0xRRGGBB bits (PCL "rgb"), or None."""
    if colors is None:
        return None
    c = np.asarray(colors)
    if c.size == n:  # packed, (N,) or organized (H, W)
        c = c.reshape(-1)
    else:  # channels last: (N, 3|4) or (H, W, 3|4) uint8
        if c.ndim < 2 or c.shape[-1] not in (3, 4) or c.size != n * c.shape[-1]:
            raise ValueError(f"colors of shape {c.shape} do not match {n} points")
        return pack_rgb(c.reshape(n, c.shape[-1])[:, :3].astype(np.uint8))
    if len(c) != n:
        raise ValueError(f"colors has {len(c)} values for {n} points")
    if c.dtype == np.float32:
        return c
    if np.issubdtype(c.dtype, np.integer):
        return (c.astype(np.uint32) & np.uint32(0xFFFFFF)).view(np.float32)
    raise ValueError(f"colors must be packed float32/uint32 or (N, 3) uint8, got {c.dtype}")
