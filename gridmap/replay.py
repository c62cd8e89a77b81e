"""Replay a ROS log through the elevation mapper into Rerun recordings, bags and images.

:func:`replay` streams a log in log-time order and, for every point cloud, looks up the robot
pose at the cloud's stamp (a pose topic with covariance, or TF), the sensor → base transform at
the same stamp, and runs the mapper's measurement update. The map is fused at ``fuse_rate``
(and always at the end), optionally run through a filter chain, and written to the outputs that
were asked for. Anything the log does not say explicitly (topics, frames, the sensor model) is
chosen automatically when the log leaves one obvious choice; every choice is recorded in
:attr:`ReplaySummary.picked`.

Memory stays bounded: messages are decoded one at a time, clouds wait in a short queue only
until the pose after their stamp has arrived, and pose histories are pruned as time advances.

Bad input never loses the good part: frames that cannot be used are counted by reason, a log
that turns out corrupt midway ends the stream but not the run, and a failing filter chain leaves
the unfiltered map in the outputs. :class:`~gridmap.errors.GridMapError` is raised only when
nothing useful can be made (no clouds at all, no pose source, no frame could be used).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import time
from collections import Counter, deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gridmap.colors import is_color_layer
from gridmap.errors import ConfigError, GridMapError, LogReadError, OutputError
from gridmap.io.poses import PoseTrack
from gridmap.io.transforms import TransformBuffer, TransformLookupError
from gridmap.io.typestore import time_to_ns

logger = logging.getLogger(__name__)

DATA_DIR = Path(__file__).resolve().parent / "data"
#: The small log ``gridmap replay`` uses when no LOG is given, and its mapping parameters.
SAMPLE_LOG = DATA_DIR / "sample_walk.bag"
SAMPLE_CONFIG = DATA_DIR / "sample_walk.yaml"

CLOUD_TYPE = "sensor_msgs/msg/PointCloud2"
TF_TYPE = "tf2_msgs/msg/TFMessage"
#: Pose message types in order of preference (covariance first).
POSE_TYPES = (
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/TransformStamped",
)
SKIP_REASONS = {
    "no_pose_yet": "cloud before the first pose",
    "no_pose": "no pose at the cloud's stamp (after the last pose or in a gap)",
    "out_of_tolerance": "nearest pose further than the tolerance",
    "no_sensor_tf": "no transform sensor → base at the cloud's stamp",
    "empty": "empty cloud (no finite points)",
    "bad_cloud": "cloud could not be decoded",
    "mapper": "rejected by the mapper",
}
_NS = 1_000_000_000
#: The preset whose noise parameters a bare ``--sensor TYPE`` takes when there is no config.
_TYPE_PRESETS = {
    "laser": "velodyne_hdl-32e",
    "structured_light": "kinect_nguyen_et_al",
    "perfect": "perfect",
}
_LIDAR_WORDS = (
    "lidar",
    "velodyne",
    "ouster",
    "os1",
    "os0",
    "os2",
    "os_",
    "luminar",
    "laser",
    "hokuyo",
    "livox",
    "hesai",
    "rslidar",
    "scan",
)
_CAMERA_WORDS = ("optical", "depth", "camera", "realsense", "kinect", "rgbd", "zed", "stereo")


@dataclass
class ReplayOptions:
    """Everything ``gridmap replay`` can be told; the defaults choose automatically.

    Times are seconds; ``start``/``end`` count from the log's first message.
    """

    log: Sequence[Path | str] | Path | str | None = None
    config: Path | str | None = None
    filters: Path | str | None = None
    cloud_topics: Sequence[str] = ()
    pose_topic: str | None = None
    static: bool = False
    start: float | None = None
    end: float | None = None
    rrd: Path | str | None = None
    bag: Path | str | None = None
    storage: str = "mcap"
    png: Path | str | None = None
    png_every: int = 0
    overwrite: bool = False
    fuse_rate: float | None = None
    sensor: str | None = None
    map_frame: str | None = None
    base_frame: str | None = None
    pose_tolerance: float = 0.1
    stamps: str = "auto"
    pose_wait: float = 0.5
    pose_history: float = 30.0
    rrd_max_points: int = 20_000
    color_layer: str | None = None
    decimate: int = 1
    msg_paths: Sequence[Path | str] = ()


@dataclass
class ReplaySummary:
    """What a replay did: choices, frames used and skipped, points, time per stage, outputs."""

    log: str = ""
    picked: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    frames_total: int = 0
    #: the --start/--end window as given ("--start 3 s"), empty without one
    window: str = ""
    frames_used: int = 0
    skipped: Counter = field(default_factory=Counter)
    points_in: int = 0
    points_kept: int = 0
    maps_fused: int = 0
    filter_failures: int = 0
    undecodable_messages: int = 0
    skipped_poses: int = 0
    stream_error: str = ""
    motion_updates: int = 0
    stage_seconds: dict[str, float] = field(default_factory=dict)
    mapper_seconds: dict[str, float] = field(default_factory=dict)
    outputs: dict[str, Path] = field(default_factory=dict)
    wall_seconds: float = 0.0
    #: of ``wall_seconds``: opening the log, choosing topics and frames, before the first message
    setup_seconds: float = 0.0
    log_seconds: float = 0.0
    final_map: Any = None
    fused_map: Any = None

    @property
    def frames_skipped(self) -> int:
        """Number of clouds not used, all reasons."""
        return sum(self.skipped.values())

    @property
    def useful(self) -> bool:
        """Whether at least one cloud made it into the map."""
        return self.frames_used > 0

    def add_time(self, stage: str, seconds: float) -> None:
        """Account ``seconds`` to ``stage``."""
        self.stage_seconds[stage] = self.stage_seconds.get(stage, 0.0) + seconds

    def lines(self) -> list[str]:
        """The summary as printable lines."""
        out = [
            f"frames: {self.frames_used} used, {self.frames_skipped} skipped "
            f"of {self.frames_total} clouds"
        ]
        for reason, count in sorted(self.skipped.items()):
            out.append(f"  skipped {count}: {SKIP_REASONS.get(reason, reason)}")
        unread = self.frames_total - self.frames_used - self.frames_skipped
        if self.stream_error and unread > 0:
            out.append(f"  not read {unread}: {self.stream_error}")
        elif self.window and unread > 0:
            out.append(f"  outside the window {self.window}: {unread}")
        if self.undecodable_messages:
            out.append(f"  {self.undecodable_messages} messages could not be decoded")
        share = 100.0 * self.points_kept / self.points_in if self.points_in else 0.0
        out.append(f"points: {self.points_in} in, {self.points_kept} kept ({share:.1f} %)")
        if self.motion_updates:
            out.append(
                f"motion-only updates (no cloud for 1/min_update_rate): {self.motion_updates}"
            )
        out.append(
            f"maps fused: {self.maps_fused}"
            + (f", filter failures: {self.filter_failures}" if self.filter_failures else "")
        )
        total = sum(self.stage_seconds.values()) or 1.0
        stages = ", ".join(
            f"{name} {secs:.2f} s ({100 * secs / total:.0f} %)"
            for name, secs in sorted(self.stage_seconds.items(), key=lambda kv: -kv[1])
        )
        out.append(f"time per stage: {stages}")
        if self.mapper_seconds:
            inner = ", ".join(
                f"{name} {secs:.2f} s"
                for name, secs in sorted(self.mapper_seconds.items(), key=lambda kv: -kv[1])
            )
            out.append(f"  inside the mapper's update: {inner}")
        if self.wall_seconds > 0 and self.log_seconds > 0:
            out.append(
                f"replayed {self.log_seconds:.1f} s of log in {self.wall_seconds:.1f} s "
                f"({self.log_seconds / self.wall_seconds:.1f}× real time, "
                f"{self.frames_used / self.wall_seconds:.1f} frames/s; "
                f"{self.setup_seconds:.1f} s of it setup)"
            )
        for kind, path in self.outputs.items():
            out.append(f"{kind}: {path}")
        return out


class Progress:
    """Receives progress events; the CLI subclasses it for a bar. The default does nothing."""

    def start(self, total_frames: int) -> None:
        """The replay is about to process ``total_frames`` clouds (an estimate)."""

    def update(self, frames_done: int) -> None:
        """``frames_done`` clouds have been handled (used or skipped)."""

    def note(self, kind: str, text: str) -> None:
        """A ``picked`` choice or a ``warning``, as soon as it is made."""

    def finish(self) -> None:
        """The stream has ended."""


# -- poses and transforms --------------------------------------------------------------------


#: ``TransformLookupError.reason`` → the replay's skip reason (see :data:`SKIP_REASONS`).
_LOOKUP_REASONS = {
    "no_data": "no_pose_yet",
    "before": "no_pose_yet",
    "dropped": "out_of_tolerance",
    "after": "no_pose",
    "gap": "out_of_tolerance",
}


def pose_at(track: PoseTrack, stamp: int) -> tuple[np.ndarray, np.ndarray | None] | str:
    """The pose (4×4) and covariance (6×6 or None) at ``stamp``, or a skip reason.

    Inside the samples: interpolated. Outside, the nearest sample is used when it lies within
    the track's tolerance. Inside a dropout longer than the track's ``max_gap`` only stamps
    within the tolerance of either end are served.
    """
    try:
        matrix = track.at(stamp)
    except TransformLookupError as error:
        return _LOOKUP_REASONS.get(error.reason, "no_pose")
    return matrix, track.covariance_at(stamp)


def transform_at(frames: TransformBuffer, target: str, source: str, stamp: int) -> np.ndarray | str:
    """``T_target_source`` at ``stamp``, or a skip reason (``no_sensor_tf`` when the frames
    are unknown or not connected)."""
    try:
        return frames.lookup(_strip(target), _strip(source), stamp)
    except TransformLookupError as error:
        return _LOOKUP_REASONS.get(error.reason, "no_sensor_tf")


def static_root(frames: TransformBuffer, frame: str) -> str:
    """The top of the static-only chain above ``frame``."""
    chain = [_strip(frame)]
    while frames.is_static(chain[-1]) and (parent := frames.parent(chain[-1])) not in chain:
        chain.append(str(parent))
    return chain[-1]


def _entity_name(frame: str) -> str:
    """A TF frame name as one Rerun entity path part."""
    return "".join(c if c.isalnum() or c in "_-." else "_" for c in frame) or "_"


def _strip(frame: str) -> str:
    """TF frame ids without the leading slash ROS 1 tolerated."""
    return str(frame).lstrip("/")


# -- the pipeline ------------------------------------------------------------------------------


@dataclass
class _Pending:
    stamp: int
    log_time: int
    topic: str
    msg: Any


class Replay:
    """One replay run; see :func:`replay`."""

    def __init__(self, options: ReplayOptions, progress: Progress | None = None) -> None:
        self.options = options
        self.progress = progress or Progress()
        self.summary = ReplaySummary()
        self.input_paths: list[Path] = []
        self.tolerance_ns = int(options.pose_tolerance * _NS)
        keep = int(options.pose_history * _NS)
        # Interpolate across pose dropouts of up to a second (or twice the tolerance).
        max_gap = max(_NS, 2 * self.tolerance_ns)
        self.frames = TransformBuffer(self.tolerance_ns, max_history=keep, max_gap=max_gap)
        self.poses = PoseTrack(self.tolerance_ns, max_history=keep, max_gap=max_gap)
        self.pending: deque[_Pending] = deque()
        self.frames_done = 0
        self.mapper: Any = None
        self.filters: Any = None
        self.trajectory: list[np.ndarray] = []
        self.last_fuse_stamp: int | None = None
        self.last_stamp: int | None = None
        self.sensor_frame = ""
        self.base_frame = ""
        self.map_frame = ""
        self.use_log_time = False
        self.config_topics: list[str] = []
        self.source_topics: set[str] = set()
        self._png_count = 0
        self._sensor_entities: dict[str, str | None] = {}
        self.stamp_to_log = 0
        self._missing_color_layers: set[str] = set()
        # Pairing stamps of the first cloud and the first pose, for the error when none pair.
        self._first_cloud_stamp: int | None = None
        self._first_pose_stamp: int | None = None

    # -- set-up ----------------------------------------------------------------------------

    def _pick(self, text: str) -> None:
        self.summary.picked.append(text)
        logger.info("picked %s", text)
        self.progress.note("picked", text)

    def _warn(self, text: str) -> None:
        self.summary.warnings.append(text)
        # Reported through the progress notes and the summary; the log record is for libraries.
        logger.info("warning: %s", text)
        self.progress.note("warning", text)

    def _log_paths(self) -> list[Path]:
        log = self.options.log
        if log is None or (isinstance(log, Sequence) and not isinstance(log, str) and not log):
            if not SAMPLE_LOG.is_file():
                raise LogReadError(f"the bundled sample log {SAMPLE_LOG} is missing")
            self._pick(f"log: the bundled sample {SAMPLE_LOG.name}")
            return [SAMPLE_LOG]
        if isinstance(log, (str, Path)):
            return [Path(log)]
        return [Path(p) for p in log]

    def _config_path(self) -> Path | str | None:
        if self.options.config is None and self.options.log is None and SAMPLE_CONFIG.is_file():
            return SAMPLE_CONFIG
        return self.options.config

    def _config_topics(self) -> list[str]:
        """Cloud topics the mapping config names (input_sources, point_cloud_topic)."""
        path = self._config_path()
        if path is None:
            return []
        from gridmap.mapping import MappingConfig

        cfg = MappingConfig.from_yaml(path)
        return [s.topic for s in cfg.input_sources if s.topic] or [cfg.point_cloud_topic]

    def _select_topics(self, reader: Any) -> tuple[list[str], str | None, str]:
        opts = self.options
        name = reader.name
        clouds = list(opts.cloud_topics)
        available = reader.topics_of_type(CLOUD_TYPE)
        if clouds:
            for topic in clouds:
                if topic not in reader.topics:
                    raise LogReadError(
                        f"{name}: no topic {topic} (PointCloud2 topics: "
                        f"{', '.join(available) or 'none'})"
                    )
                if topic not in available:
                    raise LogReadError(
                        f"{name}: {topic} holds {reader.topics[topic].msgtype}, not PointCloud2"
                    )
        elif not any(reader.topics[t].count for t in available):
            empty = f" (empty topics: {', '.join(available)})" if available else ""
            raise LogReadError(f"{name}: no sensor_msgs/PointCloud2 messages in the log{empty}")
        elif len(available := [t for t in available if reader.topics[t].count]) > 1:
            named = [t for t in available if t in self.config_topics]
            if not named:
                raise ConfigError(
                    f"{name}: several PointCloud2 topics ({', '.join(available)}); "
                    "choose with --cloud-topic (repeatable)"
                )
            clouds = named
            self._pick(f"cloud topic(s): {', '.join(named)} (named in the mapping config)")
        else:
            clouds = available
            self._pick(f"cloud topic: {clouds[0]}")
        pose_topic = opts.pose_topic
        pose_type = ""
        if opts.static:
            return clouds, None, ""
        if pose_topic is not None:
            if pose_topic not in reader.topics:
                raise LogReadError(f"{name}: no topic {pose_topic} for --pose-topic")
            pose_type = reader.topics[pose_topic].msgtype
            if pose_type not in POSE_TYPES:
                raise ConfigError(
                    f"{name}: {pose_topic} holds {pose_type}; --pose-topic needs one of "
                    f"{', '.join(t.split('/')[-1] for t in POSE_TYPES)}"
                )
            return clouds, pose_topic, pose_type
        for msgtype in POSE_TYPES:
            found = [t for t in reader.topics_of_type(msgtype) if reader.topics[t].count]
            if len(found) == 1:
                self._pick(f"pose topic: {found[0]} ({msgtype.split('/')[-1]})")
                return clouds, found[0], msgtype
            if len(found) > 1:
                raise ConfigError(
                    f"{name}: several {msgtype.split('/')[-1]} topics ({', '.join(found)}); "
                    "choose with --pose-topic, or use --static"
                )
        return clouds, None, ""

    def _read_static_tf(self, reader: Any) -> None:
        for topic in reader.topics_of_type(TF_TYPE):
            if topic == "/tf_static" or reader.topics[topic].latched:
                try:
                    for message in reader.messages(topic):
                        self.frames.add_tf_message(message.msg, static=True, strict=False)
                except LogReadError as error:
                    self._warn(f"{error}; using the {topic} transforms read before it")

    def _discover_dynamic_tf(self, reader: Any, limit: int = 50) -> None:
        """Learn the frame structure of /tf from its first messages."""
        if "/tf" not in reader.topics_of_type(TF_TYPE):
            return
        try:
            with contextlib.closing(reader.messages("/tf")) as stream:
                for count, message in enumerate(stream):
                    self.frames.add_tf_message(message.msg, strict=False)
                    if count >= limit:
                        break
        except LogReadError as error:
            self._warn(f"{error}; the /tf frames seen before it are used")
        # Only the frame structure was wanted: the stream re-reads these samples in order.
        self.frames.forget_samples()

    def _first_cloud(self, reader: Any, topics: list[str]) -> Any:
        with contextlib.closing(reader.messages(topics)) as stream:
            for message in stream:
                if message.msg.height * message.msg.width:
                    return message
        raise LogReadError(
            f"{reader.name}: the cloud topic(s) {', '.join(topics)} hold no non-empty cloud"
        )

    def _resolve_frames(self, reader: Any, pose_topic: str | None, pose_type: str) -> None:
        opts = self.options
        frames = self.frames
        sensor = self.sensor_frame
        if opts.static:
            self.base_frame = _strip(opts.base_frame or static_root(frames, sensor))
            self.map_frame = _strip(opts.map_frame or self.base_frame)
            self._pick(
                f"--static: the sensor stood still; map in frame {self.map_frame or '(none)'}"
            )
        elif pose_topic is not None:
            from gridmap.io.poses import pose_from_message

            first = reader.first_message(pose_topic)
            if first is None:
                raise LogReadError(
                    f"{reader.name}: pose topic {pose_topic} holds no message; replay with "
                    "--static if the sensor stood still"
                )
            first_pose = pose_from_message(first.msg)
            frame, child = _strip(first_pose.frame_id), _strip(first_pose.child_frame_id)
            self.map_frame = _strip(opts.map_frame or frame or "map")
            if opts.map_frame and _strip(opts.map_frame) != frame:
                self._warn(
                    f"--map-frame {opts.map_frame} differs from the pose frame {frame}; "
                    f"the poses on {pose_topic} are used as poses in {opts.map_frame}"
                )
            base = opts.base_frame or child
            if not base:
                below = [c for c, p in frames.dynamic_links().items() if p == frame]
                in_sensor_chain = [c for c in below if c in frames.chain(sensor)]
                base = (in_sensor_chain or below or [""])[0]
            if not base:
                base = static_root(frames, sensor)
                self._warn(
                    f"{pose_topic} names no child frame and no /tf transform hangs below "
                    f"{frame}; taking {base} as the robot base (use --base-frame to say otherwise)"
                )
            self.base_frame = _strip(base)
        else:
            dynamic = frames.dynamic_links()
            if not dynamic:
                raise ConfigError(
                    f"{reader.name}: no pose source (no pose topic, no /tf); replay with "
                    "--static if the sensor stood still, or name one with --pose-topic"
                )
            chain = frames.chain(sensor)
            base = opts.base_frame
            if base is None:
                base = next((f for f in chain if f in dynamic), None)
            if base is None:
                raise ConfigError(
                    f"{reader.name}: no transform on /tf connects the sensor frame {sensor} to a "
                    "moving frame; replay with --static, or give --base-frame/--map-frame"
                )
            self.base_frame = _strip(base)
            self.map_frame = _strip(opts.map_frame or frames.chain(self.base_frame)[-1])
            self._pick(f"poses from TF: {self.base_frame} in {self.map_frame} (no covariance)")
        self._pick(
            f"frames: sensor {sensor or '(none)'}, base {self.base_frame or '(none)'}, "
            f"map {self.map_frame or '(none)'}"
        )
        if sensor != self.base_frame and self.base_frame not in frames.chain(sensor):
            # Guessing the mount (identity) would turn a camera's view upside down: skip instead.
            self._warn(
                f"no transform from the sensor frame {sensor} to the base frame "
                f"{self.base_frame} in the log's TF (is /tf_static missing?); clouds without one "
                "are skipped"
            )

    def _mapping_config(self, first_cloud: Any) -> Any:
        from gridmap.mapping import MappingConfig
        from gridmap.mapping.sensor_models import SENSOR_PRESETS, sensor_preset

        opts = self.options
        config_path = self._config_path()
        if config_path is not None and opts.config is None:
            self._pick(f"mapping config: the sample's {SAMPLE_CONFIG.name}")
        cfg = MappingConfig() if config_path is None else MappingConfig.from_yaml(config_path)
        sensor = opts.sensor
        organized = int(first_cloud.height) > 1
        frame = self.sensor_frame.lower()
        # A config without any sensor_processor/ parameter would mean a noiseless
        # structured-light sensor (every noise factor 0): pick the model as without a config.
        silent = config_path is not None and "sensor_processor" not in _read_text(config_path)
        if sensor is None and (config_path is None or silent):
            if any(word in frame for word in _LIDAR_WORDS):
                sensor = "velodyne_hdl-32e"
            elif organized or any(word in frame for word in _CAMERA_WORDS):
                sensor = "kinect_nguyen_et_al"
            else:
                sensor = "velodyne_hdl-32e"
            because = f"; {Path(config_path).name} names no sensor_processor" if silent else ""
            self._pick(
                f"sensor model: {sensor} (from the cloud in frame {self.sensor_frame or '(none)'}"
                f"{because})"
            )
        if sensor is not None:
            if sensor.lower().removesuffix(".yaml") in SENSOR_PRESETS:
                params = sensor_preset(sensor)
            elif sensor in ("structured_light", "laser", "stereo", "perfect"):
                params = {"sensor_processor/type": sensor}
                reference = _TYPE_PRESETS.get(sensor)
                if config_path is None and reference is not None and opts.sensor is not None:
                    # Without a config every noise parameter would be 0 (a noiseless sensor).
                    params = sensor_preset(reference)
                    self._pick(f"sensor model: {sensor} with the noise parameters of {reference}")
                elif config_path is None and reference is None:
                    raise ConfigError(
                        f"--sensor {sensor}: no preset holds its noise parameters; give them in "
                        "a --config (sensor_processor/p_1 ... p_5, depth_to_disparity_factor)"
                    )
            else:
                sensor_preset(sensor)  # raises ConfigError listing the presets
                params = {}
            values = {key.split("/", 1)[1]: value for key, value in params.items()}
            cfg.sensor_processor = dataclasses.replace(cfg.sensor_processor, **values)
        if config_path is None:
            length, resolution, reach = _map_size_for(first_cloud)
            cfg.length_in_x = cfg.length_in_y = length
            cfg.resolution = resolution
            if cfg.sensor_processor.type == "laser":
                # elevation_mapping's 3 cm limit is meant for short-range cameras.
                cfg.max_variance = max(cfg.max_variance, 0.05)
            self._pick(
                f"map: {length:g} × {length:g} m at {resolution:g} m, from the first cloud's "
                f"reach ({reach:.1f} m for 95 % of its points; no --config)"
            )
        else:
            model = "" if silent else f", sensor model {cfg.sensor_processor.type}"
            self._pick(
                f"map: {cfg.length_in_x:g} × {cfg.length_in_y:g} m at {cfg.resolution:g} m"
                f"{model} (from {Path(config_path).name})"
            )
        cfg.map_frame_id = self.map_frame
        cfg.robot_base_frame_id = self.base_frame
        cfg.sensor_frame_id = self.sensor_frame
        return cfg

    # -- outputs ---------------------------------------------------------------------------

    def _open_outputs(self, stack: contextlib.ExitStack) -> None:
        from gridmap.io.writer import atomic_output, check_output

        opts = self.options
        self.rec = None
        self.bag = None
        self.png_dir: Path | None = None
        for option, target in (("--rrd", opts.rrd), ("--bag", opts.bag), ("--png", opts.png)):
            if target is None:
                continue
            folder = option == "--png" and Path(target).is_dir()
            if folder and not opts.overwrite and any(Path(target).iterdir()):
                raise OutputError(
                    f"{target} is a folder with files in it; pass --overwrite to replace the "
                    "images of the same names there (its other files are kept)"
                )
            check_output(
                target,
                # An existing PNG folder keeps its other files (see _png_output).
                opts.overwrite or folder,
                inputs=self.input_paths,
                option=option,
                replaces_folder=not folder,
            )
        if opts.rrd is not None:
            from gridmap.viz import new_recording, replay_blueprint

            tmp = stack.enter_context(atomic_output(opts.rrd, opts.overwrite))
            self.rec = new_recording("gridmap_replay", path=tmp, blueprint=replay_blueprint())
            self.summary.outputs["rrd"] = Path(opts.rrd)

            def close_rec() -> None:
                from gridmap.viz import close_recording

                close_recording(self.rec)

            stack.callback(close_rec)
        if opts.bag is not None:
            from gridmap.io.typestore import get_typestore
            from gridmap.io.writer import BagWriter, ros_version_for_path

            version = ros_version_for_path(opts.bag)
            self.bag_store = get_typestore(version)
            self.bag = stack.enter_context(
                BagWriter(
                    opts.bag,
                    storage=opts.storage,
                    overwrite=opts.overwrite,
                    typestore=self.bag_store,
                )
            )
            self.bag.add_topic("/elevation_map_raw", "grid_map_msgs/msg/GridMap")
            self.bag.add_topic("/elevation_map", "grid_map_msgs/msg/GridMap")
            self.summary.outputs["bag"] = Path(opts.bag)
        if opts.png is not None:
            self.png_dir = stack.enter_context(_png_output(Path(opts.png), opts.overwrite))
            self.png_dir.mkdir(parents=True, exist_ok=True)
            self.summary.outputs["png"] = Path(opts.png)

    def _choose_clock(self, reader: Any, first_cloud: Any) -> bool:
        """Whether to pair clouds and poses by log time instead of header stamps."""
        choice = self.options.stamps
        if choice in ("header", "log"):
            if choice == "log":
                self._pick("stamps: log (receive) time, as asked")
            return choice == "log"
        if self.options.static:
            return False
        topic = self.pose_topic or "/tf"
        first_pose = reader.first_message(topic)
        if first_pose is None:
            return False
        stamp = first_pose.stamp
        if topic == "/tf" and first_pose.msg.transforms:
            stamp = time_to_ns(first_pose.msg.transforms[0].header.stamp)
        header_gap = abs(first_cloud.stamp - stamp)
        log_gap = abs(first_cloud.log_time - first_pose.log_time)
        if header_gap > 3600 * _NS and log_gap < header_gap:
            self._pick(
                f"stamps: log time — the clouds' header stamps ({first_cloud.stamp / 1e9:.1f} s) "
                f"and {topic}'s ({stamp / 1e9:.1f} s) come from different clocks"
            )
            return True
        return False

    def _timed(self, stage: str) -> _Timer:
        return _Timer(self.summary, stage)

    # -- processing ------------------------------------------------------------------------

    def _on_pose(self, msg: Any, stamp: int | None = None) -> None:
        from gridmap.io.poses import pose_from_message

        try:
            pose = pose_from_message(msg)
        except (GridMapError, ValueError) as error:
            self.summary.skipped_poses += 1
            if self.summary.skipped_poses <= 3:
                self._warn(f"{self.pose_topic}: unusable pose message ({error})")
            return
        cov = pose.covariance
        if cov is not None and not np.all(np.isfinite(cov)):
            cov = None
        stamp = pose.stamp if stamp is None else stamp
        if self._first_pose_stamp is None:
            self._first_pose_stamp = stamp
        self.poses.add(dataclasses.replace(pose, stamp=stamp, covariance=cov))

    def _latest_pose_stamp(self) -> int | None:
        if self.options.static:
            return None
        if self.pose_topic is not None:
            return self.poses.last_stamp
        span = self.frames.time_range(self.base_frame)
        return span[1] if span else None

    def _drain(self, log_time: int | None) -> None:
        """Process waiting clouds whose pose has arrived or can no longer arrive."""
        wait_ns = int(self.options.pose_wait * _NS)
        while self.pending:
            head = self.pending[0]
            latest = self._latest_pose_stamp()
            ready = (
                self.options.static
                or log_time is None
                or (latest is not None and latest >= head.stamp)
                or log_time - head.log_time > wait_ns
                or len(self.pending) > 64
            )
            if not ready:
                return
            self.pending.popleft()
            self._process_cloud(head)
        if log_time is not None:
            self._motion_between_clouds(log_time, wait_ns)

    def _motion_between_clouds(self, log_time: int, wait_ns: int) -> None:
        """elevation_mapping's map update timer: without a cloud for 1/min_update_rate, run
        the motion update alone (variances grow with the pose uncertainty) at that time.

        Only once every cloud captured before that time has surely arrived (``wait_ns`` of log
        time later), so no cloud is stamped before the map's last update.
        """
        if self.options.static or self.mapper is None or self.pending:
            return
        rate = float(getattr(self.mapper.config, "min_update_rate", 0.0) or 0.0)
        last = getattr(self.mapper, "last_update_stamp", None)
        latest = self._latest_pose_stamp()
        if rate <= 0 or last is None or latest is None:
            return
        target = int(last) + round(_NS / rate)
        # Stamps and log times may run on different clocks: compare through the last cloud's
        # offset between the two.
        if latest < target or log_time - (target + self.stamp_to_log) < wait_ns:
            return
        robot = self._robot_pose(target)
        if isinstance(robot, str):
            return
        with self._timed("motion"):
            stats = self.mapper.update_motion(robot[0], robot[1], target)
        if getattr(stats, "skipped", ""):
            return
        self.summary.motion_updates += 1
        if self.bag is not None:
            with self._timed("bag"):
                self._write_map("/elevation_map_raw", self.mapper.raw_map, target)

    def _robot_pose(self, stamp: int) -> tuple[np.ndarray, np.ndarray | None] | str:
        if self.options.static:
            return np.eye(4), None
        if self.pose_topic is not None:
            return pose_at(self.poses, stamp)
        found = transform_at(self.frames, self.map_frame, self.base_frame, stamp)
        if isinstance(found, str):
            return "no_pose" if found == "no_sensor_tf" else found
        return found, None

    def _process_cloud(self, item: _Pending) -> None:
        from gridmap.io.pointcloud2 import pointcloud2_to_array

        summary = self.summary
        self.frames_done += 1
        self.progress.update(self.frames_done)
        with self._timed("lookup"):
            robot = self._robot_pose(item.stamp)
            if isinstance(robot, str):
                summary.skipped[robot] += 1
                return
            base_to_map, covariance = robot
            frame = _strip(item.msg.header.frame_id) or self.sensor_frame
            sensor_to_base = transform_at(self.frames, self.base_frame, frame, item.stamp)
            if isinstance(sensor_to_base, str):
                summary.skipped["no_sensor_tf"] += 1
                return
        t_decode = time.perf_counter()
        with self._timed("decode cloud"):
            try:
                if self.options.decimate > 1:
                    cloud = decimated_cloud(item.msg, self.options.decimate)
                else:
                    # The mapper needs x, y, z and the colour: no other field is gathered. It
                    # drops NaN and (0, 0, 0) points itself in its compiled pass, so x, y, z
                    # stay a view into the message (no copy, no filtering pass here).
                    cloud = pointcloud2_to_array(
                        item.msg, fields=[], remove_nans=False, remove_zeros=False, copy=False
                    )
            except GridMapError as error:
                summary.skipped["bad_cloud"] += 1
                self._warn(f"{item.topic} at {item.stamp} ns: {error}")
                return
        decode_ms = 1000.0 * (time.perf_counter() - t_decode)
        if len(cloud.xyz) == 0:
            summary.skipped["empty"] += 1
            return
        with self._timed("update"):
            try:
                result = self.mapper.add_point_cloud(
                    cloud.xyz,
                    item.stamp,
                    sensor_to_base,
                    base_to_map,
                    pose_covariance=covariance,
                    colors=cloud.colors,
                    source=item.topic if item.topic in self.source_topics else None,
                )
            except (GridMapError, ValueError) as error:
                summary.skipped["mapper"] += 1
                self._warn(f"{item.topic} at {item.stamp} ns: {error}")
                return
        n_points = int(getattr(result, "points_finite", len(cloud.xyz)))  # valid returns
        summary.points_in += n_points
        if n_points == 0:
            summary.skipped["empty"] += 1
            return
        if getattr(result, "skipped", ""):
            summary.skipped[f"mapper: {result.skipped}"] += 1
            return
        for stage, seconds in getattr(result, "timings", {}).items():
            summary.mapper_seconds[stage] = summary.mapper_seconds.get(stage, 0.0) + seconds
        kept = _points_kept(result, n_points)
        summary.points_kept += kept
        summary.frames_used += 1
        self.last_stamp = item.stamp
        self.stamp_to_log = item.log_time - item.stamp
        self.trajectory.append(base_to_map[:3, 3].copy())
        raw = self.mapper.raw_map
        if self.bag is not None:
            with self._timed("bag"):
                self._write_map("/elevation_map_raw", raw, item.stamp)
        if self.rec is not None:
            with self._timed("rrd"):
                scalars = {"points_in": n_points, "points_kept": kept, "decode_ms": decode_ms}
                for stage, seconds in getattr(result, "timings", {}).items():
                    scalars[f"{stage}_ms"] = 1000.0 * seconds
                self._log_frame(item, cloud.xyz, sensor_to_base, base_to_map, scalars)
        fuse_rate = self.fuse_rate
        if fuse_rate > 0 and (
            self.last_fuse_stamp is None or item.stamp - self.last_fuse_stamp >= _NS / fuse_rate
        ):
            self._fuse(item.stamp)

    def _write_map(self, topic: str, grid_map: Any, stamp: int) -> None:
        from gridmap.io.grid_map_msg import grid_map_to_message

        grid_map.timestamp = int(stamp)
        self.bag.write(topic, stamp, grid_map_to_message(grid_map, self.bag_store))

    def _log_frame(
        self,
        item: _Pending,
        xyz: np.ndarray,
        sensor_to_base: np.ndarray,
        base_to_map: np.ndarray,
        scalars: dict[str, float],
    ) -> None:
        from gridmap.viz import log_point_cloud, log_pose, log_scalars, log_transform, set_time

        rec = self.rec
        set_time(rec, item.stamp)
        log_pose(rec, "world/robot", base_to_map, decorate=self.summary.frames_used == 1)
        frame = _strip(item.msg.header.frame_id) or self.sensor_frame
        sensor_path = self._static_sensor_entity(frame)
        if sensor_path is None:
            # A moving link between sensor and base: log the whole mount per frame.
            sensor_path = "world/robot/sensor"
            log_transform(
                rec, sensor_path, sensor_to_base, parent_frame=self.base_frame, child_frame=frame
            )
        max_points = self.options.rrd_max_points
        if 0 < max_points < len(xyz):
            # Every n-th point, picked without passes over all of them (~11 ms a 640×480
            # frame); the cloud still holds the invalid returns: NaN (log_point_cloud drops
            # them) and (0, 0, 0), dropped here.
            xyz = xyz[:: -(-len(xyz) // max_points)]
        xyz = xyz[(xyz[:, 0] != 0) | (xyz[:, 1] != 0) | (xyz[:, 2] != 0)]
        log_point_cloud(rec, f"{sensor_path}/cloud", xyz, max_points=max_points)
        # Per frame: point counts and the time of each stage of this frame (ms).
        log_scalars(rec, scalars, prefix="stats")

    def _static_sensor_entity(self, frame: str) -> str | None:
        """Entity of ``frame`` below ``world/robot``: one entity per TF frame from the base down.

        Each static link is logged once (static) with its TF frame names; None when a link
        between sensor and base moves (or none exists).
        """
        if frame in self._sensor_entities:
            return self._sensor_entities[frame]
        from gridmap.viz import log_transform

        chain = self.frames.chain(frame)
        path = None
        if self.base_frame in chain:
            links = chain[: chain.index(self.base_frame)]
            if all(self.frames.is_static(f) for f in links):
                path = "world/robot"
                for child in reversed(links):
                    parent = str(self.frames.parent(child))
                    matrix = self.frames.lookup(parent, child)
                    path = f"{path}/{_entity_name(child)}"
                    log_transform(
                        self.rec, path, matrix, parent_frame=parent, child_frame=child, static=True
                    )
        self._sensor_entities[frame] = path
        return path

    def _fuse(self, stamp: int) -> Any:
        with self._timed("fuse"):
            fused = self.mapper.fuse()
        fused.timestamp = int(stamp)
        self.summary.maps_fused += 1
        self.last_fuse_stamp = stamp
        if self.filters is not None:
            with self._timed("filters"):
                try:
                    fused = self.filters.update(fused)
                except (GridMapError, ValueError, KeyError, ArithmeticError) as error:
                    self.summary.filter_failures += 1
                    if self.summary.filter_failures <= 3:
                        self._warn(
                            f"filter chain failed at {stamp} ns ({error}); "
                            "the unfiltered map is recorded"
                        )
        self.summary.fused_map = fused
        if self.bag is not None:
            with self._timed("bag"):
                self._write_map("/elevation_map", fused, stamp)
        if self.rec is not None:
            with self._timed("rrd"):
                self._log_maps(fused, stamp)
        if self.png_dir is not None and self.options.png_every > 0:
            self._png_count += 1
            if self._png_count % self.options.png_every == 0:
                with self._timed("png"):
                    self._write_pngs(fused, self.png_dir / f"{self._png_count:05d}")
        return fused

    def _log_maps(self, fused: Any, stamp: int) -> None:
        from gridmap.viz import log_grid_map, log_trajectory, set_time

        rec = self.rec
        set_time(rec, stamp)
        color = self.options.color_layer or "elevation"
        if color not in fused.layers:
            if color not in self._missing_color_layers:
                self._missing_color_layers.add(color)
                self._warn(
                    f"--color-layer {color} is not in the fused map "
                    f"(layers: {', '.join(fused.layers)}); colouring by elevation"
                )
            color = "elevation"
        log_grid_map(rec, "world/elevation_map", fused, "elevation", color)
        raw = self.mapper.raw_map
        log_grid_map(
            rec,
            "world/elevation_map_raw",
            raw,
            "elevation",
            "variance",
            layers=[name for name in ("elevation", "variance") if name in raw.layers],
        )
        if len(self.trajectory) >= 2:
            path = np.asarray(self.trajectory)
            if len(path) > 5000:
                path = path[np.linspace(0, len(path) - 1, 5000).astype(int)]
            log_trajectory(rec, "world/trajectory", path)

    def _write_pngs(self, grid_map: Any, folder: Path) -> None:
        from gridmap.io.images import save_layer_png

        folder.mkdir(parents=True, exist_ok=True)
        for layer in grid_map.layers:
            values = grid_map.get(layer)
            if not np.isfinite(values).any():
                continue
            if is_color_layer(layer):
                save_layer_png(grid_map, layer, folder / f"{layer}.png", mode="rgb", overwrite=True)
                continue
            save_layer_png(
                grid_map,
                layer,
                folder / f"{layer}.png",
                mode="color",
                colormap="turbo",
                overwrite=True,
            )
            save_layer_png(
                grid_map, layer, folder / f"{layer}_grey16.png", mode="grey16", overwrite=True
            )

    # -- the run ---------------------------------------------------------------------------

    def run(self) -> ReplaySummary:
        """Do the replay; returns the summary (raises GridMapError when nothing was made)."""
        from gridmap.io.reader import open_log
        from gridmap.mapping import ElevationMapper

        opts = self.options
        summary = self.summary
        wall_start = time.perf_counter()
        paths = self.input_paths = self._log_paths()
        with open_log(paths, opts.msg_paths) as reader:
            summary.log = reader.name
            self.config_topics = self._config_topics()
            clouds, self.pose_topic, pose_type = self._select_topics(reader)
            self._read_static_tf(reader)
            self._discover_dynamic_tf(reader)
            first_record = self._first_cloud(reader, clouds)
            first = first_record.msg
            self.sensor_frame = _strip(first.header.frame_id)
            if not opts.static and self.pose_topic is None and not self.frames.dynamic_links():
                raise ConfigError(
                    f"{reader.name}: no pose source: no pose topic "
                    f"({', '.join(t.split('/')[-1] for t in POSE_TYPES)}) and no /tf; replay "
                    "with --static if the sensor stood still"
                )
            self._resolve_frames(reader, self.pose_topic, pose_type)
            self.use_log_time = self._choose_clock(reader, first_record)
            cfg = self._mapping_config(first)
            self.fuse_rate = (
                float(cfg.fused_map_publishing_rate) if opts.fuse_rate is None else opts.fuse_rate
            )
            self.mapper = ElevationMapper(cfg)
            self.source_topics = {s.topic for s in cfg.input_sources if s.topic}
            if opts.filters is not None:
                self.filters = _load_filter_chain(opts.filters, cfg)
            start_ns = None if opts.start is None else reader.start_time + int(opts.start * _NS)
            end_ns = None if opts.end is None else reader.start_time + int(opts.end * _NS)
            summary.frames_total = sum(reader.topics[t].count for t in clouds)
            summary.window = " ".join(
                f"{flag} {value:g} s"
                for flag, value in (("--start", opts.start), ("--end", opts.end))
                if value is not None
            )
            topics = [*clouds]
            if self.pose_topic is not None:
                topics.append(self.pose_topic)
            if not opts.static and "/tf" in reader.topics_of_type(TF_TYPE):
                topics.append("/tf")
            with contextlib.ExitStack() as stack:
                self._open_outputs(stack)
                self.progress.start(self._frames_in_window(reader, summary.frames_total))
                first_time = last_time = None
                interrupted = False
                summary.setup_seconds = time.perf_counter() - wall_start
                try:
                    with self._timed("read"):
                        stream = reader.messages(topics, start_ns, end_ns)
                    for message in _timed_iter(stream, self.summary, "read"):
                        first_time = message.log_time if first_time is None else first_time
                        last_time = message.log_time
                        stamp = message.log_time if self.use_log_time else None
                        if message.topic in clouds:
                            if self._first_cloud_stamp is None:
                                self._first_cloud_stamp = message.stamp if stamp is None else stamp
                            self.pending.append(
                                _Pending(
                                    message.stamp if stamp is None else stamp,
                                    message.log_time,
                                    message.topic,
                                    message.msg,
                                )
                            )
                        elif message.topic == self.pose_topic:
                            with self._timed("poses"):
                                self._on_pose(message.msg, stamp)
                        elif message.topic == "/tf":
                            with self._timed("poses"):
                                self.frames.add_tf_message(message.msg, stamp=stamp, strict=False)
                        self._drain(message.log_time)
                except LogReadError as error:
                    summary.stream_error = str(error)
                    self._warn(f"{error}; the part before was processed")
                except KeyboardInterrupt:
                    # Finish the outputs with what was mapped, then report the interruption.
                    interrupted = True
                    summary.stream_error = "interrupted"
                    self.pending.clear()
                    self._warn("interrupted: finishing the outputs with the frames mapped so far")
                if not interrupted:
                    self._drain(None)
                self.progress.finish()
                summary.undecodable_messages = reader.skipped
                if first_time is not None and last_time is not None:
                    summary.log_seconds = (last_time - first_time) / _NS
                if not summary.useful:
                    # Raising inside the stack discards the partial outputs.
                    if interrupted:
                        if self.bag is not None:  # it would keep an empty bag on Ctrl-C
                            self.bag.finalize_on_interrupt = False
                        raise KeyboardInterrupt
                    self._explain_nothing_used(reader, clouds)
                if self.last_fuse_stamp == self.last_stamp and summary.fused_map is not None:
                    final = summary.fused_map  # the last cloud was just fused
                else:
                    final = self._fuse(self.last_stamp or 0)
                summary.final_map = final
                if self.png_dir is not None:
                    with self._timed("png"):
                        self._write_pngs(final, self.png_dir)
        summary.wall_seconds = time.perf_counter() - wall_start
        if interrupted:
            raise ReplayInterrupted(summary)
        return summary

    def _frames_in_window(self, reader: Any, total: int) -> int:
        """The clouds expected in the --start/--end window (for the progress bar's total and
        ETA): the log's count scaled by the share of the log's span the window covers."""
        opts = self.options
        span = (reader.end_time - reader.start_time) / _NS
        if (opts.start is None and opts.end is None) or span <= 0:
            return total
        start = max(opts.start or 0.0, 0.0)
        end = span if opts.end is None else min(opts.end, span)
        return max(round(total * max(end - start, 0.0) / span), 1)

    def _empty_window(self, reader: Any) -> str:
        """Why no cloud was read: the --start/--end window against the log's span."""
        opts = self.options
        if opts.start is None and opts.end is None:
            return "no cloud in the log"
        span = (reader.end_time - reader.start_time) / _NS
        return f"no cloud in the window {self.summary.window}; the log spans 0 to {span:.1f} s"

    def _explain_nothing_used(self, reader: Any, clouds: list[str]) -> None:
        """Raise the error that says why no frame could be used (outputs are discarded)."""
        summary = self.summary
        reasons = "; ".join(
            f"skipped {count}: {SKIP_REASONS.get(reason, reason)}"
            for reason, count in summary.skipped.items()
        ) or self._empty_window(reader)
        hint = ""
        pose_reasons = {"no_pose_yet", "no_pose", "out_of_tolerance"}
        if "no_sensor_tf" in summary.skipped:
            hint = (
                f"; the log has no transform from {self.sensor_frame} to {self.base_frame} "
                "(/tf_static missing or naming other frames) — give --base-frame, or --static "
                "if the sensor stood still"
            )
        elif set(summary.skipped) & pose_reasons:
            source = self.pose_topic or f"/tf ({self.base_frame} in {self.map_frame})"
            first_cloud, first_pose = self._first_cloud_stamp, self._first_pose_stamp
            if self.use_log_time and first_cloud is not None and first_pose is not None:
                # The clocks were told apart already; say how far apart the streams are.
                lag = (first_pose - first_cloud) / _NS
                where = f"{lag:.1f} s after" if lag >= 0 else f"{-lag:.1f} s before"
                why = (
                    f"paired by log time, the first pose on {source} comes {where} the first cloud"
                )
            else:
                why = (
                    f"the pose source {source} does not cover the clouds' stamps "
                    "(a different clock?)"
                )
            hint = (
                f"; {why} — replay with --static to map in the sensor's frame, or raise "
                "--pose-tolerance"
            )
        raise MappingNothingUsedError(
            f"{reader.name}: no cloud on {', '.join(clouds)} could be used ({reasons}){hint}"
        )


class ReplayInterrupted(KeyboardInterrupt):
    """Ctrl-C during a replay: the outputs were finished with the frames mapped so far."""

    def __init__(self, summary: ReplaySummary) -> None:
        super().__init__("replay interrupted")
        self.summary = summary


class MappingNothingUsedError(GridMapError):
    """No frame of the log could be used; the message says why."""


class _Timer:
    def __init__(self, summary: ReplaySummary, stage: str) -> None:
        self.summary = summary
        self.stage = stage

    def __enter__(self) -> _Timer:
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.summary.add_time(self.stage, time.perf_counter() - self.t0)


def _timed_iter(stream: Iterator[Any], summary: ReplaySummary, stage: str) -> Iterator[Any]:
    """Iterate ``stream`` accounting the time spent inside ``next`` to ``stage``."""
    while True:
        t0 = time.perf_counter()
        try:
            item = next(stream)
        except StopIteration:
            summary.add_time(stage, time.perf_counter() - t0)
            return
        summary.add_time(stage, time.perf_counter() - t0)
        yield item


def decimated_cloud(msg: Any, step: int) -> Any:
    """Decode every ``step``-th row and column of an organized PointCloud2 (every step²-th
    point of an unorganized one), without decoding the rest."""
    from gridmap.io.pointcloud2 import pointcloud2_view, structured_to_pointcloud

    view = pointcloud2_view(msg)
    sub = view[::step, ::step] if view.shape[0] > 1 else view[:, :: step * step]
    return structured_to_pointcloud(
        sub,
        frame_id=str(msg.header.frame_id),
        stamp=time_to_ns(msg.header.stamp),
        height=sub.shape[0],
        width=sub.shape[1],
        fields=[],
        source="PointCloud2",
        remove_nans=False,  # the mapper drops invalid points itself
        remove_zeros=False,
        copy=False,
    )


@contextlib.contextmanager
def _png_output(target: Path, overwrite: bool) -> Iterator[Path]:
    """A temporary folder for the PNGs of ``target``. A new ``target`` is moved into place
    whole; into an existing folder the images are moved one by one at the end, replacing only
    files of the same names (--overwrite must not delete a user's other files there)."""
    import shutil
    import tempfile

    from gridmap.io.writer import atomic_output

    if not target.is_dir():
        with atomic_output(target, overwrite) as tmp:
            yield tmp
        return
    holder = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial", dir=target.parent))
    tmp = holder / target.name
    try:
        yield tmp
        for item in sorted(tmp.iterdir()) if tmp.is_dir() else ():
            dest = target / item.name
            if dest.is_dir() and not dest.is_symlink():
                shutil.rmtree(dest)
            item.replace(dest)
    finally:
        shutil.rmtree(holder, ignore_errors=True)


def _read_text(path: Path | str) -> str:
    """The text of a (config) file, empty when it cannot be read (the loader reports that)."""
    try:
        return Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""


def _load_filter_chain(path: Path | str, cfg: Any) -> Any:
    """The chain of ``path``, checked against the fused map's layers before any cloud is read
    (a filter reading a layer the fused map never has would fail on every map)."""
    from gridmap.filters import FilterChain
    from gridmap.mapping.mapper import FUSED_LAYERS

    layers = [*FUSED_LAYERS, *(["variance"] if cfg.compute_fused_variance else [])]
    return FilterChain.from_yaml(path, layers=layers)


def _nice_up(value: float) -> float:
    """The smallest of 1, 2, 5 × 10^k that is >= value."""
    exponent = math.floor(math.log10(value))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        candidate = mantissa * 10.0**exponent
        if candidate >= value * (1 - 1e-9):
            return float(f"{candidate:.6g}")
    return 10.0 ** (exponent + 1)


def _map_size_for(cloud_msg: Any) -> tuple[float, float, float]:
    """(length, resolution, reach): a square map covering 95 % of a cloud, about 300 cells wide."""
    from gridmap.io.pointcloud2 import pointcloud2_to_array

    try:
        xyz = pointcloud2_to_array(cloud_msg).xyz
    except GridMapError:
        xyz = np.zeros((0, 3))
    reach = float(np.percentile(np.linalg.norm(xyz, axis=1), 95)) if len(xyz) else 2.0
    length = min(max(_nice_up(2.0 * reach), 2.0), 200.0)
    resolution = _nice_up(length / 300.0)
    return length, resolution, reach


def _points_kept(result: Any, default: int) -> int:
    """Points the mapper used, from whatever its add_point_cloud returns."""
    if isinstance(result, (int, np.integer)):
        return int(result)
    for name in ("points_used", "points_kept"):
        value = getattr(result, name, None)
        if isinstance(value, (int, np.integer)):
            return int(value)
    return default


def replay(
    options: ReplayOptions | None = None, progress: Progress | None = None, **kwargs: Any
) -> ReplaySummary:
    """Replay a log (``ReplayOptions`` or the same fields as keywords); see the module doc.

    Raises:
        GridMapError: the log cannot be read, no pose source exists where one is needed
            (the message names ``--static``), or no cloud could be used at all.
    """
    if options is None:
        options = ReplayOptions(**kwargs)
    elif kwargs:
        options = dataclasses.replace(options, **kwargs)
    if options.decimate < 1:
        raise ConfigError(f"--decimate must be >= 1, got {options.decimate}")
    if options.stamps not in ("auto", "header", "log"):
        raise ConfigError(f"unknown stamps choice {options.stamps!r}; choose auto, header or log")
    if options.storage not in ("mcap", "sqlite3"):
        raise ConfigError(f"unknown storage {options.storage!r}; choose mcap or sqlite3")
    if options.fuse_rate is not None and (options.fuse_rate < 0 or math.isnan(options.fuse_rate)):
        raise ConfigError(f"--fuse-rate must be >= 0, got {options.fuse_rate}")
    return Replay(options, progress).run()
