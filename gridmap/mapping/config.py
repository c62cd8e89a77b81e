"""Mapping parameters with elevation_mapping's names and the defaults of its code.

One :class:`MappingConfig` holds everything the mapper needs. It is read from an
elevation_mapping YAML file (ROS 1 flat keys such as ``sensor_processor/type``, nested
dictionaries, or ROS 2 ``<node>: ros__parameters:``) by :meth:`MappingConfig.from_yaml`, or
built in Python: ``MappingConfig(resolution=0.01, sensor_processor={"type": "laser"})``.
An unknown key raises :class:`~gridmap.errors.ConfigError` listing the close valid names.

The defaults are those of ``ElevationMapping::readParameters``, the sensor processors'
``readParameters`` and ``RobotMotionMapUpdater::readParameters`` (not the README, which differs
for several of them, e.g. ``min_variance`` and ``multi_height_noise``).
"""

from __future__ import annotations

import dataclasses
import difflib
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gridmap.errors import ConfigError

logger = logging.getLogger(__name__)

SENSOR_TYPES = ("structured_light", "laser", "stereo", "perfect")


@dataclass
class SensorProcessorConfig:
    """``sensor_processor/*``: the noise model and the point filters of one sensor."""

    type: str = "structured_light"
    ignore_points_above: float = math.inf
    ignore_points_below: float = -math.inf
    apply_voxelgrid_filter: bool = False
    voxelgrid_filter_size: float = 0.0
    # structured light (σ = a + b·(z − c)² + d·z^e, lateral σ = lateral_factor·z)
    normal_factor_a: float = 0.0
    normal_factor_b: float = 0.0
    normal_factor_c: float = 0.0
    normal_factor_d: float = 0.0
    normal_factor_e: float = 0.0
    lateral_factor: float = 0.0
    cutoff_min_depth: float = 2.2250738585072014e-308  # std::numeric_limits<double>::min()
    cutoff_max_depth: float = 1.7976931348623157e308  # std::numeric_limits<double>::max()
    # laser (σ_beam = min_radius, σ_lateral = beam_constant + beam_angle·distance)
    min_radius: float = 0.0
    beam_angle: float = 0.0
    beam_constant: float = 0.0
    # stereo (disparity model)
    p_1: float = 0.0
    p_2: float = 0.0
    p_3: float = 0.0
    p_4: float = 0.0
    p_5: float = 0.0
    depth_to_disparity_factor: float = 0.0

    def __post_init__(self) -> None:
        if self.type not in SENSOR_TYPES:
            close = difflib.get_close_matches(str(self.type), SENSOR_TYPES, n=3, cutoff=0.4)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise ConfigError(
                f"sensor_processor/type {self.type!r} is not one of {', '.join(SENSOR_TYPES)}"
                + hint
            )
        if self.apply_voxelgrid_filter and not self.voxelgrid_filter_size > 0.0:
            raise ConfigError(
                "sensor_processor/voxelgrid_filter_size must be > 0 when "
                f"apply_voxelgrid_filter is true, got {self.voxelgrid_filter_size}"
            )


@dataclass
class MotionUpdateConfig:
    """``robot_motion_map_update/*``: scales of the robot pose covariance diagonal."""

    covariance_scale_translation_x: float = 1.0
    covariance_scale_translation_y: float = 1.0
    covariance_scale_translation_z: float = 1.0
    covariance_scale_rotation_x: float = 1.0
    covariance_scale_rotation_y: float = 1.0
    covariance_scale_rotation_z: float = 1.0


# The parameter groups stored as their own dataclass (``sensor_processor/type`` etc.).
_SUB_CONFIGS: dict[str, type] = {
    "sensor_processor": SensorProcessorConfig,
    "robot_motion_map_update": MotionUpdateConfig,
}


@dataclass
class InputSource:
    """One entry of ``input_sources``: a topic with its own sensor processor."""

    name: str
    type: str = "pointcloud"
    topic: str = ""
    queue_size: int = 1
    publish_on_update: bool = True
    sensor_processor: SensorProcessorConfig = field(default_factory=SensorProcessorConfig)


@dataclass
class MappingConfig:
    """All elevation mapping parameters (elevation_mapping names, defaults from its code).

    Extensions of gridmap (not in elevation_mapping): ``compute_fused_variance`` (add a
    ``variance`` layer to the fused map) and ``max_map_memory_bytes`` (refuse maps whose layers
    would need more memory).
    """

    # topics and frames (kept for tools; the mapper itself gets transforms as arguments)
    point_cloud_topic: str = "/points"
    robot_pose_with_covariance_topic: str = "/pose"
    robot_pose_cache_size: int = 200
    map_frame_id: str = "/map"
    robot_base_frame_id: str = "/robot"
    sensor_frame_id: str = "/sensor"
    track_point_frame_id: str = "/robot"
    track_point_x: float = 0.0
    track_point_y: float = 0.0
    track_point_z: float = 0.0
    # rates and timing
    min_update_rate: float = 2.0
    time_tolerance: float = 0.0
    fused_map_publishing_rate: float = 1.0
    visibility_cleanup_rate: float = 1.0
    # geometry
    length_in_x: float = 1.5
    length_in_y: float = 1.5
    position_x: float = 0.0
    position_y: float = 0.0
    resolution: float = 0.01
    # measurement update
    min_variance: float = 0.003**2
    max_variance: float = 0.03**2
    mahalanobis_distance_threshold: float = 2.5
    multi_height_noise: float = 0.003**2
    min_horizontal_variance: float | None = None  # None → (resolution / 2)²
    max_horizontal_variance: float = 0.5
    underlying_map_topic: str = ""
    enable_visibility_cleanup: bool = True
    enable_continuous_cleanup: bool = False
    scanning_duration: float = 1.0
    increase_height_alpha: float = 0.0
    masked_replace_service_mask_layer_name: str = "mask"
    # map initialisation (accepted for compatibility; not used by the offline mapper)
    initialize_elevation_map: bool = False
    initialization_method: int = 0
    length_in_x_init_submap: float = 1.2
    length_in_y_init_submap: float = 1.8
    init_submap_height_offset: float = 0.0
    init_submap_variance: float = 0.01
    target_frame_init_submap: str = "/footprint"
    # post-processing (the filter chain is run by gridmap.filters, not here)
    postprocessor_num_threads: int = 1
    postprocessor_pipeline_name: str = "postprocessor_pipeline"
    output_topic: str = "elevation_map_raw"
    postprocessor_pipeline: Any = None
    # components
    sensor_processor: SensorProcessorConfig = field(default_factory=SensorProcessorConfig)
    robot_motion_map_update: MotionUpdateConfig = field(default_factory=MotionUpdateConfig)
    input_sources: list[InputSource] = field(default_factory=list)
    # gridmap extensions
    compute_fused_variance: bool = False
    max_map_memory_bytes: int = 2 * 1024**3
    # parameters of older elevation_mapping versions that are accepted and not used
    ignored_parameters: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for head, sub_cls in _SUB_CONFIGS.items():
            if isinstance(getattr(self, head), Mapping):
                setattr(self, head, _build(sub_cls, getattr(self, head), ""))
        if isinstance(self.input_sources, Mapping):
            self.input_sources = _input_sources(self.input_sources, "")
        self.validate()

    # -- derived values ----------------------------------------------------------------------

    @property
    def min_horizontal_variance_value(self) -> float:
        """``min_horizontal_variance``, defaulting to (resolution / 2)² as in the code."""
        if self.min_horizontal_variance is None:
            return (self.resolution / 2.0) ** 2
        return float(self.min_horizontal_variance)

    @property
    def length(self) -> tuple[float, float]:
        """(length_in_x, length_in_y)."""
        return (float(self.length_in_x), float(self.length_in_y))

    @property
    def position(self) -> tuple[float, float]:
        """(position_x, position_y): the initial map centre."""
        return (float(self.position_x), float(self.position_y))

    def sensor_processor_for(self, source: str | None) -> SensorProcessorConfig:
        """The sensor processor of input source ``source`` (None → the top-level one)."""
        if source is None:
            return self.sensor_processor
        for entry in self.input_sources:
            if source in (entry.name, entry.topic):
                return entry.sensor_processor
        names = [s.name for s in self.input_sources] + [s.topic for s in self.input_sources]
        raise ConfigError(f"no input source {source!r}; configured: {', '.join(names) or 'none'}")

    def validate(self) -> None:
        """Check value ranges; raise ConfigError naming the parameter."""
        positive = ("length_in_x", "length_in_y", "resolution")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a positive number, got {value!r}")
        non_negative = (
            "min_variance",
            "max_variance",
            "multi_height_noise",
            "max_horizontal_variance",
            "scanning_duration",
            "time_tolerance",
            "visibility_cleanup_rate",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value >= 0 and not math.isnan(value)):
                raise ConfigError(f"{name} must be >= 0, got {value!r}")
        if self.max_variance < self.min_variance:
            raise ConfigError(
                f"max_variance ({self.max_variance}) is smaller than min_variance "
                f"({self.min_variance})"
            )
        if not self.mahalanobis_distance_threshold > 0:
            raise ConfigError(
                "mahalanobis_distance_threshold must be > 0, got "
                f"{self.mahalanobis_distance_threshold!r}"
            )
        if not 0.0 <= self.increase_height_alpha <= 1.0:
            raise ConfigError(
                f"increase_height_alpha must be in [0, 1], got {self.increase_height_alpha!r}"
            )
        if self.min_horizontal_variance is not None and not self.min_horizontal_variance > 0:
            raise ConfigError(
                f"min_horizontal_variance must be > 0, got {self.min_horizontal_variance!r}"
            )

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, params: Mapping[str, Any], source: str = "") -> MappingConfig:
        """Build from a parameter mapping (flat ``a/b`` keys or nested dictionaries)."""
        return _build(cls, params, source)

    @classmethod
    def from_yaml(cls, *paths: str | Path) -> MappingConfig:
        """Read one or more elevation_mapping YAML files; later files override earlier ones.

        Accepts ROS 1 parameter files (flat ``sensor_processor/type`` keys or nested
        dictionaries, optionally under one namespace key) and ROS 2 files
        (``<node>: ros__parameters: ...``).
        """
        from gridmap.yaml_files import read_yaml

        if not paths:
            raise ConfigError("from_yaml needs at least one file")
        merged: dict[str, Any] = {}
        names = []
        for path in paths:
            p = Path(path)
            names.append(str(p))
            data = read_yaml(p, ConfigError, "mapping config")
            if data is None:
                continue
            if not isinstance(data, Mapping):
                raise ConfigError(
                    f"{p}: expected a mapping of parameters, got {type(data).__name__}"
                )
            merged.update(_flatten(_unwrap_ros_parameters(data), str(p)))
        return _build(cls, merged, " and ".join(names))

    def to_dict(self) -> dict[str, Any]:
        """Flat ``a/b`` parameter dictionary (elevation_mapping names)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "ignored_parameters":
                continue
            if f.name in _SUB_CONFIGS:
                for key, sub in dataclasses.asdict(value).items():
                    out[f"{f.name}/{key}"] = sub
            elif f.name == "input_sources":
                if value:
                    out[f.name] = {
                        s.name: {
                            "type": s.type,
                            "topic": s.topic,
                            "queue_size": s.queue_size,
                            "publish_on_update": s.publish_on_update,
                            "sensor_processor": dataclasses.asdict(s.sensor_processor),
                        }
                        for s in value
                    }
            else:
                out[f.name] = value
        return out


# ------------------------------------------------------------------------------------------
# helpers

_DICT_VALUED = ("input_sources", "postprocessor_pipeline")

# Names found in elevation_mapping's own (older) configuration files that the current code no
# longer reads; accepted so that those files work unchanged, reported in ignored_parameters.
LEGACY_IGNORED = frozenset(
    {
        "surface_normal_estimation_radius",
        "surface_normal_positive_axis",
        "use_sim_time",
        "sensor_processor/factor_a",
        "sensor_processor/factor_b",
        "sensor_processor/factor_c",
    }
)
# Sensor processor types of older versions and the model they are now.
SENSOR_TYPE_ALIASES = {"kinect": "structured_light", "primesense": "structured_light"}


def _unwrap_ros_parameters(data: Mapping[str, Any]) -> Mapping[str, Any]:
    """Strip ``<node>: ros__parameters:`` (ROS 2) or a single namespace key (ROS 1)."""
    if "ros__parameters" in data and isinstance(data["ros__parameters"], Mapping):
        return data["ros__parameters"]
    if len(data) == 1:
        ((key, inner),) = data.items()
        if isinstance(inner, Mapping):
            if "ros__parameters" in inner and isinstance(inner["ros__parameters"], Mapping):
                return inner["ros__parameters"]
            known = _known_names(MappingConfig)
            heads = {name.split("/")[0] for name in known}
            if key not in heads:
                # a namespace around the parameters (e.g. ``elevation_mapping: {...}``)
                return inner
    return data


def _flatten(data: Mapping[str, Any], source: str, prefix: str = "") -> dict[str, Any]:
    """Nested dictionaries as flat ``a/b`` keys (dotted ROS 2 names too), except the values of
    ``_DICT_VALUED`` parameters, which stay dictionaries."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if not isinstance(key, str):
            raise ConfigError(f"{source}: parameter names must be strings, got {key!r}")
        name = prefix + key.replace(".", "/").lstrip("/")
        if isinstance(value, Mapping) and name not in _DICT_VALUED:
            out.update(_flatten(value, source, name + "/"))
        else:
            out[name] = value
    return out


def _unflatten(flat: Mapping[str, Any], root: str) -> Any:
    """Rebuild the nested value stored under ``root`` from flat ``root/a/b`` keys."""
    if root in flat and len(flat) == 1:
        return flat[root]
    out: dict[str, Any] = {}
    for key, value in flat.items():
        parts = key[len(root) + 1 :].split("/")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


def _known_names(cls: type) -> list[str]:
    """The parameter names ``cls`` accepts (sub-configuration fields as ``head/field``)."""
    names = []
    for f in dataclasses.fields(cls):
        if f.name in _SUB_CONFIGS:
            names += [f"{f.name}/{g.name}" for g in dataclasses.fields(_SUB_CONFIGS[f.name])]
        elif f.name != "ignored_parameters" and (f.name != "name" or cls is not InputSource):
            names.append(f.name)
    return names


def _where(source: str) -> str:
    """The ``"<file>: "`` prefix of an error message (empty without a source)."""
    return f"{source}: " if source else ""


def _default(fld: dataclasses.Field) -> Any:
    """The default of a dataclass field (None when it has none)."""
    return fld.default if fld.default is not dataclasses.MISSING else None


def _unknown(name: str, valid: list[str], source: str) -> ConfigError:
    close = difflib.get_close_matches(name, valid, n=3, cutoff=0.6)
    if not close:
        tail = name.rsplit("/", 1)[-1]
        close = [v for v in valid if v.split("/")[-1] == tail][:3] or difflib.get_close_matches(
            tail, [v.split("/")[-1] for v in valid], n=3, cutoff=0.6
        )
    where = _where(source)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return ConfigError(f"{where}unknown mapping parameter {name!r}{hint}")


def _coerce(name: str, value: Any, default: Any, source: str) -> Any:
    """``value`` checked against the type of ``default`` (YAML number strings → float).

    ``max_map_memory_bytes`` is an integer that also accepts ``2.0e9``-style numbers.
    """
    where = _where(source)
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{where}{name} must be true or false, got {value!r}")
    if isinstance(default, int) and name != "max_map_memory_bytes":
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"{where}{name} must be an integer, got {value!r}")
    if isinstance(default, float) or default is None or name == "max_map_memory_bytes":
        if value is None and default is None:
            return None
        if isinstance(value, str):
            try:
                value = float(value)  # YAML 1.1 reads "9e-6" without a dot as a string
            except ValueError:
                raise ConfigError(f"{where}{name} must be a number, got {value!r}") from None
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return int(value) if name == "max_map_memory_bytes" else float(value)
        raise ConfigError(f"{where}{name} must be a number, got {value!r}")
    if isinstance(default, str):
        if isinstance(value, str):
            return value
        raise ConfigError(f"{where}{name} must be a string, got {value!r}")
    return value


def _gather_pipeline(flat: dict[str, Any]) -> None:
    """Move the filter chain stored under ``postprocessor_pipeline_name`` to
    ``postprocessor_pipeline`` (in place), so that any chain name is accepted."""
    pipeline_name = flat.get("postprocessor_pipeline_name")
    if not (isinstance(pipeline_name, str) and pipeline_name):
        return
    chain = {
        k: v for k, v in flat.items() if k == pipeline_name or k.startswith(pipeline_name + "/")
    }
    if chain and pipeline_name != "postprocessor_pipeline":
        for key in chain:
            del flat[key]
        flat["postprocessor_pipeline"] = _unflatten(chain, pipeline_name)


def _build(cls: type, params: Mapping[str, Any], source: str) -> Any:
    """An instance of ``cls`` (MappingConfig or a sub-configuration) from parameters.

    Unknown names raise ConfigError with close valid names; for MappingConfig, legacy names go
    to ``ignored_parameters`` and old sensor types are renamed (both with a warning).
    """
    flat = _flatten(params, source)
    valid = _known_names(cls)
    defaults = {f.name: f for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {head: {} for head in _SUB_CONFIGS}
    ignored: dict[str, Any] = {}
    if cls is MappingConfig:
        _gather_pipeline(flat)
    for name, raw_value in flat.items():
        value = raw_value
        head, _, tail = name.partition("/")
        if cls is MappingConfig and name in LEGACY_IGNORED:
            ignored[name] = value
            logger.warning("%s: parameter %s is not used by the mapper (ignored)", source, name)
            continue
        if cls is MappingConfig and name == "sensor_processor/type" and isinstance(value, str):
            alias = SENSOR_TYPE_ALIASES.get(value.lower())
            if alias is not None:
                logger.warning("%s: sensor_processor/type %s is now %s", source, value, alias)
                value = alias
        if cls is MappingConfig and head in nested and tail:
            sub_fields = {f.name: f for f in dataclasses.fields(_SUB_CONFIGS[head])}
            if tail not in sub_fields:
                raise _unknown(name, valid, source)
            nested[head][tail] = _sub_value(sub_fields[tail], name, value, source)
            if tail == "type" and not isinstance(value, str):
                raise ConfigError(f"{_where(source)}{name} must be a string")
            continue
        if name not in defaults or name in _SUB_CONFIGS or name == "ignored_parameters":
            raise _unknown(name, valid, source)
        fld = defaults[name]
        if name == "input_sources":
            kwargs[name] = _input_sources(value, source)
            continue
        if name == "postprocessor_pipeline":
            kwargs[name] = value
            continue
        kwargs[name] = _coerce(name, value, _default(fld), source)
    try:
        if cls is MappingConfig:
            for head, values in nested.items():
                if values:
                    kwargs[head] = _SUB_CONFIGS[head](**values)
            cfg = cls(**kwargs)
            cfg.ignored_parameters.update(ignored)
            return cfg
        return cls(**kwargs)
    except ConfigError as error:
        if source and not str(error).startswith(source):
            raise ConfigError(f"{source}: {error}") from None
        raise


def _sub_value(fld: dataclasses.Field, name: str, value: Any, source: str) -> Any:
    """The value of sub-configuration field ``fld`` (the sensor ``type`` is kept as given:
    its aliases and valid names are checked by the caller and the dataclass)."""
    return value if fld.name == "type" else _coerce(name, value, _default(fld), source)


def _input_sources(value: Any, source: str) -> list[InputSource]:
    """``input_sources`` (a mapping of source names to settings) as InputSource entries."""
    where = _where(source)
    if value is None:
        return []
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}input_sources must be a mapping of source names to settings")
    out = []
    sensor_fields = {f.name: f for f in dataclasses.fields(SensorProcessorConfig)}
    valid = ["type", "topic", "queue_size", "publish_on_update"] + [
        f"sensor_processor/{name}" for name in sensor_fields
    ]
    for name, settings in value.items():
        if not isinstance(settings, Mapping):
            raise ConfigError(f"{where}input_sources/{name} must be a mapping")
        flat = _flatten(settings, source)
        kwargs: dict[str, Any] = {"name": str(name)}
        sensor: dict[str, Any] = {}
        for key, item in flat.items():
            if key.startswith("sensor_processor/"):
                tail = key.split("/", 1)[1]
                if tail not in sensor_fields:
                    raise _unknown(
                        f"input_sources/{name}/{key}",
                        [f"input_sources/{name}/{v}" for v in valid],
                        source,
                    )
                sensor[tail] = _sub_value(sensor_fields[tail], key, item, source)
            elif key in ("type", "topic"):
                kwargs[key] = _coerce(key, item, "", source)
            elif key == "queue_size":
                kwargs[key] = _coerce(key, item, 1, source)
            elif key == "publish_on_update":
                kwargs[key] = _coerce(key, item, True, source)
            else:
                raise _unknown(
                    f"input_sources/{name}/{key}",
                    [f"input_sources/{name}/{v}" for v in valid],
                    source,
                )
        kwargs["sensor_processor"] = SensorProcessorConfig(**sensor)
        out.append(InputSource(**kwargs))
    return out
