"""Write a simulated walk as a ROS log: depth clouds, TF, a pose with covariance, ground truth.

The log looks like one recorded on a legged robot with a forward-down depth camera:

============================  ==========================================  ====================
topic                         type                                        frame
============================  ==========================================  ====================
/camera/depth/points          sensor_msgs/PointCloud2 (organized, NaN,    camera_depth_optical_frame
                              optional rgb)
/tf                           tf2_msgs/TFMessage                          odom → base
/tf_static                    tf2_msgs/TFMessage (latched, once)          base → camera_link →
                                                                          camera_depth_optical_frame
/state_estimator/pose_in_odom geometry_msgs/PoseWithCovarianceStamped     odom (child base)
/ground_truth                 grid_map_msgs/GridMap (latched, once)       odom, layer elevation
============================  ==========================================  ====================

The TF and pose topic carry the drifting *estimate*; the camera renders from the *true* pose, so
a map built from the log is off by the estimator's drift, as on a real robot. Header stamps are
the capture times; log (receive) times lag them by a fixed transport latency. Messages are
written in log-time order, one frame at a time, so memory stays bounded for long logs.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gridmap.simulation.camera import LINK_TO_OPTICAL, DepthCamera, StructuredLightNoise
from gridmap.simulation.robot import (
    Trajectory,
    WalkConfig,
    make_transform,
    quaternion_from_rotation,
    rotation_from_rpy,
    simulate_walk,
)
from gridmap.simulation.terrain import Terrain

logger = logging.getLogger(__name__)

FORMATS = ("bag", "mcap", "sqlite3")

CLOUD_TOPIC = "/camera/depth/points"
POSE_TOPIC = "/state_estimator/pose_in_odom"
GROUND_TRUTH_TOPIC = "/ground_truth"
ODOM_FRAME = "odom"
BASE_FRAME = "base"
CAMERA_LINK_FRAME = "camera_link"
OPTICAL_FRAME = "camera_depth_optical_frame"


@dataclass(frozen=True)
class SimulationConfig:
    """What to simulate and how densely: sensor resolution and rates, walk length, seed."""

    width: int = 80
    height: int = 60
    rate: float = 4.0  # Hz, depth frames
    duration: float = 10.0  # s
    pose_rate: float = 20.0  # Hz, state estimator output (pose topic and /tf)
    seed: int = 0
    start_time_ns: int = 1_700_000_000_000_000_000
    camera_latency_ns: int = 15_000_000
    pose_latency_ns: int = 2_000_000
    camera_position: tuple[float, float, float] = (0.35, 0.0, 0.05)  # in base
    camera_pitch_deg: float = 50.0  # down from horizontal
    horizontal_fov_deg: float = 58.0
    march_step: float = 0.01
    noise: StructuredLightNoise | None = field(default_factory=StructuredLightNoise)
    walk: WalkConfig = field(default_factory=WalkConfig)
    ground_truth_resolution: float = 0.02
    ground_truth_length: tuple[float, float] = (7.0, 3.0)
    ground_truth_position: tuple[float, float] = (2.5, 0.0)
    color: bool = False  # an RGB-D camera: clouds carry the terrain's colour (PCL rgb field)

    def camera(self) -> DepthCamera:
        """The depth camera this configuration describes."""
        return DepthCamera(
            width=self.width,
            height=self.height,
            horizontal_fov=float(np.radians(self.horizontal_fov_deg)),
            noise=self.noise,
            march_step=self.march_step,
        )

    def base_to_camera_link(self) -> np.ndarray:
        """The camera mount: camera_link pose in the base frame (4×4)."""
        rot = rotation_from_rpy(0.0, np.radians(self.camera_pitch_deg), 0.0)
        return make_transform(rot, np.asarray(self.camera_position, dtype=float))

    def base_to_optical(self) -> np.ndarray:
        """Optical frame pose in the base frame (4×4)."""
        return self.base_to_camera_link() @ make_transform(LINK_TO_OPTICAL, np.zeros(3))


@dataclass
class SimulationResult:
    """What was written: the output path, message counts per topic, and the walk itself."""

    path: Path
    counts: dict[str, int]
    trajectory: Trajectory
    terrain: Terrain
    config: SimulationConfig


def output_format(path: Path | str, fmt: str | None) -> str:
    """The log format for ``path``: ``fmt`` if given, else from the suffix (.bag, .db3, mcap)."""
    if fmt is not None:
        if fmt not in FORMATS:
            raise ValueError(f"unknown log format {fmt!r}; choose one of {', '.join(FORMATS)}")
        return fmt
    suffix = Path(path).suffix
    return {".bag": "bag", ".db3": "sqlite3"}.get(suffix, "mcap")


def _transform_msg(store: Any, parent: str, child: str, stamp_ns: int, tf: np.ndarray) -> Any:
    from gridmap.io.typestore import make_header

    types = store.types
    q = quaternion_from_rotation(tf[:3, :3])
    return types["geometry_msgs/msg/TransformStamped"](
        header=make_header(store, stamp_ns, parent),
        child_frame_id=child,
        transform=types["geometry_msgs/msg/Transform"](
            translation=types["geometry_msgs/msg/Vector3"](*(float(v) for v in tf[:3, 3])),
            rotation=types["geometry_msgs/msg/Quaternion"](*(float(v) for v in q)),
        ),
    )


def _tf_message(store: Any, transforms: list[Any]) -> Any:
    return store.types["tf2_msgs/msg/TFMessage"](transforms=transforms)


def _pose_msg(store: Any, stamp_ns: int, tf: np.ndarray, covariance: np.ndarray) -> Any:
    from gridmap.io.typestore import make_header

    types = store.types
    q = quaternion_from_rotation(tf[:3, :3])
    pose = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](*(float(v) for v in tf[:3, 3])),
        orientation=types["geometry_msgs/msg/Quaternion"](*(float(v) for v in q)),
    )
    return types["geometry_msgs/msg/PoseWithCovarianceStamped"](
        header=make_header(store, stamp_ns, ODOM_FRAME),
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=pose, covariance=np.asarray(covariance, dtype=np.float64).reshape(36)
        ),
    )


def write_simulated_log(
    path: Path | str,
    config: SimulationConfig | None = None,
    *,
    fmt: str | None = None,
    overwrite: bool = False,
    terrain: Terrain | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """Simulate a walk and write it as a log at ``path`` (``fmt``: bag, mcap or sqlite3).

    ``bag`` writes a ROS 1 bag (``path`` must end in ``.bag``); ``mcap`` and ``sqlite3`` write
    a ROS 2 bag folder (or a single ``.mcap`` / ``.db3`` file when ``path`` ends so). The file
    appears only when complete. ``progress(done, total)`` is called after each depth frame.
    """
    from gridmap.io.grid_map_msg import grid_map_to_message
    from gridmap.io.pointcloud2 import array_to_pointcloud2
    from gridmap.io.typestore import get_typestore
    from gridmap.io.writer import BagWriter

    cfg = config or SimulationConfig()
    terrain = terrain or Terrain()
    fmt = output_format(path, fmt)
    ros_version = 1 if fmt == "bag" else 2
    path = Path(path)
    if ros_version == 1 and path.suffix != ".bag":
        raise ValueError(f"{path}: a ROS 1 bag needs a name ending in .bag")
    if ros_version == 2 and path.suffix == ".bag":
        raise ValueError(f"{path}: a ROS 2 bag ({fmt}) must not be named .bag")

    trajectory = simulate_walk(terrain, cfg.duration, cfg.walk, seed=cfg.seed)
    rng = np.random.default_rng(cfg.seed + 1)
    camera = cfg.camera()
    gt_length = cfg.ground_truth_length
    gt_position = cfg.ground_truth_position
    bounds = (
        gt_position[0] - gt_length[0] / 2 - 2.0,
        gt_position[0] + gt_length[0] / 2 + 2.0,
        gt_position[1] - gt_length[1] / 2 - 2.0,
        gt_position[1] + gt_length[1] / 2 + 2.0,
    )
    field_resolution = min(0.005, cfg.march_step / 2)
    height_field = terrain.rasterize(bounds, field_resolution)
    max_height = height_field.max_height + 1e-3
    base_to_optical = cfg.base_to_optical()

    store = get_typestore(ros_version)  # ships tf2_msgs/TFMessage for ROS 1 too
    t0 = int(cfg.start_time_ns)
    n_frames = int(np.floor(cfg.duration * cfg.rate)) + 1
    frame_times = np.arange(n_frames) / cfg.rate
    frame_times = frame_times[frame_times <= cfg.duration]
    n_frames = len(frame_times)
    n_poses = int(np.floor(cfg.duration * cfg.pose_rate)) + 1
    pose_times = np.arange(n_poses) / cfg.pose_rate
    est = trajectory.estimated_transform(pose_times)
    cov = trajectory.estimated_covariance(pose_times)

    def ns(t: float) -> int:
        return t0 + round(t * 1e9)

    storage = "sqlite3" if fmt == "sqlite3" else "mcap"
    with BagWriter(
        path, ros_version=ros_version, storage=storage, overwrite=overwrite, typestore=store
    ) as bag:
        bag.add_topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
        bag.add_topic(GROUND_TRUTH_TOPIC, "grid_map_msgs/msg/GridMap", latched=True)
        bag.add_topic("/tf", "tf2_msgs/msg/TFMessage")
        bag.add_topic(POSE_TOPIC, "geometry_msgs/msg/PoseWithCovarianceStamped")
        bag.add_topic(CLOUD_TOPIC, "sensor_msgs/msg/PointCloud2")

        static = [
            _transform_msg(store, BASE_FRAME, CAMERA_LINK_FRAME, t0, cfg.base_to_camera_link()),
            _transform_msg(
                store,
                CAMERA_LINK_FRAME,
                OPTICAL_FRAME,
                t0,
                make_transform(LINK_TO_OPTICAL, np.zeros(3)),
            ),
        ]
        bag.write("/tf_static", t0, _tf_message(store, static))
        truth = terrain.to_grid_map(
            gt_length, cfg.ground_truth_resolution, gt_position, frame_id=ODOM_FRAME, timestamp=t0
        )
        bag.write(GROUND_TRUTH_TOPIC, t0, grid_map_to_message(truth, store))

        pose_k = 0

        def flush_poses(until_ns: int) -> None:
            nonlocal pose_k
            while pose_k < n_poses and ns(pose_times[pose_k]) + cfg.pose_latency_ns <= until_ns:
                stamp = ns(pose_times[pose_k])
                log_time = stamp + cfg.pose_latency_ns
                tf = _transform_msg(store, ODOM_FRAME, BASE_FRAME, stamp, est[pose_k])
                bag.write("/tf", log_time, _tf_message(store, [tf]))
                bag.write(POSE_TOPIC, log_time, _pose_msg(store, stamp, est[pose_k], cov[pose_k]))
                pose_k += 1

        for k, t in enumerate(frame_times):
            stamp = ns(t)
            log_time = stamp + cfg.camera_latency_ns
            flush_poses(log_time)
            optical_to_world = trajectory.true_transform(t) @ base_to_optical
            depth = camera.render_depth(height_field, optical_to_world, rng, max_height)
            points = camera.depth_to_points(depth, rng).astype(np.float32)
            colors = None
            if cfg.color:
                # Colour where the ray truly hit (before noise): world point of each pixel.
                rays = camera.pixel_rays() @ optical_to_world[:3, :3].T
                hit = optical_to_world[:3, 3] + np.nan_to_num(depth.reshape(-1))[:, None] * rays
                colors = terrain.color(hit[:, 0], hit[:, 1]).reshape(-1, 3)
            cloud = array_to_pointcloud2(
                store, points, frame_id=OPTICAL_FRAME, stamp=stamp, colors=colors
            )
            bag.write(CLOUD_TOPIC, log_time, cloud)
            if progress is not None:
                progress(k + 1, n_frames)
        flush_poses(ns(cfg.duration) + cfg.pose_latency_ns)
        counts = bag.counts
    logger.info("simulated %d frames into %s", n_frames, path)
    return SimulationResult(
        path=path, counts=counts, trajectory=trajectory, terrain=terrain, config=cfg
    )
