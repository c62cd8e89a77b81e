"""MappingConfig: elevation_mapping names, code defaults, ROS 1 / ROS 2 YAML, unknown keys."""

from __future__ import annotations

import math

import pytest

from gridmap.errors import ConfigError
from gridmap.mapping import MappingConfig, sensor_preset
from gridmap.mapping.sensor_models import SENSOR_PRESETS


def test_defaults_are_those_of_the_code_not_the_readme():
    cfg = MappingConfig()
    # ElevationMapping::readParameters
    assert cfg.length_in_x == 1.5 and cfg.length_in_y == 1.5
    assert cfg.resolution == 0.01
    assert cfg.min_variance == pytest.approx(0.003**2)
    assert cfg.max_variance == pytest.approx(0.03**2)
    assert cfg.mahalanobis_distance_threshold == 2.5
    assert cfg.multi_height_noise == pytest.approx(0.003**2)  # README says 9e-7
    assert cfg.max_horizontal_variance == 0.5
    assert cfg.scanning_duration == 1.0
    assert cfg.increase_height_alpha == 0.0
    assert cfg.time_tolerance == 0.0
    assert cfg.enable_visibility_cleanup is True
    # min_horizontal_variance defaults to (resolution / 2)²
    assert cfg.min_horizontal_variance_value == pytest.approx(0.005**2)
    assert MappingConfig(resolution=0.04).min_horizontal_variance_value == pytest.approx(0.0004)
    sp = cfg.sensor_processor
    assert sp.type == "structured_light"
    assert math.isinf(sp.ignore_points_above) and sp.ignore_points_above > 0
    assert math.isinf(sp.ignore_points_below) and sp.ignore_points_below < 0
    assert sp.normal_factor_a == 0.0 and sp.lateral_factor == 0.0
    assert cfg.robot_motion_map_update.covariance_scale_rotation_z == 1.0


def test_ros1_flat_keys(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(
        "length_in_x: 2.5\nlength_in_y: 3\nresolution: 0.02\nmin_variance: 1.0e-6\n"
        "sensor_processor/type: laser\nsensor_processor/min_radius: 0.018\n"
        "robot_motion_map_update/covariance_scale_translation_x: 2.0\n"
    )
    cfg = MappingConfig.from_yaml(path)
    assert cfg.length == (2.5, 3.0)
    assert cfg.resolution == 0.02
    assert cfg.min_variance == 1e-6
    assert cfg.sensor_processor.type == "laser"
    assert cfg.sensor_processor.min_radius == 0.018
    assert cfg.robot_motion_map_update.covariance_scale_translation_x == 2.0


def test_ros1_nested_and_several_files(tmp_path):
    robot = tmp_path / "robot.yaml"
    robot.write_text("resolution: 0.05\nsensor_processor:\n  type: laser\n")
    sensor = tmp_path / "sensor.yaml"
    sensor.write_text(
        "sensor_processor:\n  type: structured_light\n  normal_factor_a: 0.0012\n"
        "  cutoff_max_depth: 3.0\n"
    )
    cfg = MappingConfig.from_yaml(robot, sensor)
    assert cfg.resolution == 0.05
    assert cfg.sensor_processor.type == "structured_light"
    assert cfg.sensor_processor.normal_factor_a == 0.0012
    assert cfg.sensor_processor.cutoff_max_depth == 3.0


def test_ros2_ros__parameters(tmp_path):
    path = tmp_path / "ros2.yaml"
    path.write_text(
        "elevation_mapping:\n  ros__parameters:\n    length_in_x: 4.0\n"
        "    sensor_processor:\n      type: perfect\n"
        "    input_sources:\n      front:\n        type: pointcloud\n"
        "        topic: /cam/points\n        sensor_processor:\n          type: laser\n"
        "          beam_angle: 0.0006\n"
    )
    cfg = MappingConfig.from_yaml(path)
    assert cfg.length_in_x == 4.0
    assert cfg.sensor_processor.type == "perfect"
    assert len(cfg.input_sources) == 1
    src = cfg.input_sources[0]
    assert (src.name, src.topic, src.sensor_processor.type) == ("front", "/cam/points", "laser")
    assert cfg.sensor_processor_for("/cam/points").beam_angle == 0.0006
    assert cfg.sensor_processor_for("front") is src.sensor_processor


def test_unknown_key_lists_close_names(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("mahalanobis_distance_treshold: 3.0\n")
    with pytest.raises(ConfigError) as info:
        MappingConfig.from_yaml(path)
    message = str(info.value)
    assert str(path) in message
    assert "mahalanobis_distance_treshold" in message
    assert "mahalanobis_distance_threshold" in message


def test_unknown_sensor_key_and_type():
    with pytest.raises(ConfigError, match="sensor_processor/normal_factor_a"):
        MappingConfig.from_dict({"sensor_processor/normal_facor_a": 0.1})
    with pytest.raises(ConfigError, match="structured_light"):
        MappingConfig.from_dict({"sensor_processor/type": "structured_lite"})


def test_wrong_types_and_ranges_are_named():
    with pytest.raises(ConfigError, match="resolution"):
        MappingConfig.from_dict({"resolution": "fine"})
    with pytest.raises(ConfigError, match="resolution"):
        MappingConfig(resolution=0.0)
    with pytest.raises(ConfigError, match="enable_visibility_cleanup"):
        MappingConfig.from_dict({"enable_visibility_cleanup": 1})
    with pytest.raises(ConfigError, match="max_variance"):
        MappingConfig(min_variance=1.0, max_variance=0.5)
    with pytest.raises(ConfigError, match="increase_height_alpha"):
        MappingConfig(increase_height_alpha=1.5)


def test_not_a_mapping_and_missing_file(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        MappingConfig.from_yaml(path)
    with pytest.raises(ConfigError, match="cannot read"):
        MappingConfig.from_yaml(tmp_path / "absent.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="YAML"):
        MappingConfig.from_yaml(broken)


def test_presets_carry_the_original_numbers():
    assert set(SENSOR_PRESETS) >= {
        "kinect_nguyen_et_al",
        "primesense_carmine_109_short_range_datasheet",
        "realsense_d435",
        "realsense_zr300",
        "fotonic_g45",
        "hokuyo_utm-30lx",
        "velodyne_hdl-32e",
        "perfect",
    }
    d435 = MappingConfig.from_dict(sensor_preset("realsense_d435")).sensor_processor
    assert (d435.normal_factor_a, d435.normal_factor_b, d435.normal_factor_c) == (
        0.00241809,
        0.00662547,
        0.77199589,
    )
    assert d435.lateral_factor == 0.00220941
    hokuyo = MappingConfig.from_dict(sensor_preset("Hokuyo_UTM-30LX")).sensor_processor
    assert (hokuyo.type, hokuyo.min_radius, hokuyo.beam_angle, hokuyo.beam_constant) == (
        "laser",
        0.018,
        0.0006,
        0.0015,
    )
    with pytest.raises(ConfigError, match="kinect_nguyen_et_al"):
        sensor_preset("kinect_nguyen")


def test_round_trip_through_flat_dict():
    cfg = MappingConfig(resolution=0.02, sensor_processor={"type": "laser", "min_radius": 0.02})
    again = MappingConfig.from_dict(cfg.to_dict())
    assert again == cfg


def test_elevation_mapping_demo_files_load_unchanged(tmp_path):
    """Files as shipped with elevation_mapping_demos (incl. legacy names) are accepted."""
    robot = tmp_path / "simple_demo_robot.yaml"
    robot.write_text(
        "input_sources:\n  ground_truth_cloud:\n    type: pointcloud\n    topic: /points\n"
        "    queue_size: 1\n    publish_on_update: true\n    sensor_processor:\n"
        '      type: perfect\nmap_frame_id: "map"\nrobot_base_frame_id: "base"\n'
        'robot_pose_with_covariance_topic: ""\nrobot_pose_cache_size: 200\n'
        'track_point_frame_id: "base"\ntrack_point_x: 0.0\ntrack_point_y: 0.0\n'
        "track_point_z: 0.0\n"
    )
    demo_map = tmp_path / "simple_demo_map.yaml"
    demo_map.write_text(
        "length_in_x: 4.5\nlength_in_y: 4.5\nposition_x: 0.0\nposition_y: 0.0\n"
        "resolution: 0.01\nmin_variance: 0.000009\nmax_variance: 0.01\n"
        "mahalanobis_distance_threshold: 8.5\nmulti_height_noise: 0.0000009\n"
        "surface_normal_estimation_radius: 0.015\nsurface_normal_positive_axis: z\n"
    )
    pipeline = tmp_path / "postprocessor_pipeline.yaml"
    pipeline.write_text(
        "postprocessor_pipeline:\n  - name: inpaint\n    type: gridMapCv/InpaintFilter\n"
        "    params:\n      input_layer: elevation\n      output_layer: elevation_inpainted\n"
        "      radius: 0.05\n"
    )
    kinect = tmp_path / "kinect.yaml"
    kinect.write_text("sensor_processor/type: Kinect\nsensor_processor/normal_factor_a: 0.0012\n")
    cfg = MappingConfig.from_yaml(robot, demo_map, pipeline, kinect)
    assert cfg.mahalanobis_distance_threshold == 8.5
    assert cfg.input_sources[0].sensor_processor.type == "perfect"
    assert cfg.postprocessor_pipeline[0]["type"] == "gridMapCv/InpaintFilter"
    assert cfg.sensor_processor.type == "structured_light"  # the old Kinect processor
    assert set(cfg.ignored_parameters) == {
        "surface_normal_estimation_radius",
        "surface_normal_positive_axis",
    }


def test_pipeline_under_a_custom_name():
    cfg = MappingConfig.from_dict(
        {
            "postprocessor_pipeline_name": "my_chain",
            "my_chain": {"filter1": {"name": "a", "type": "gridMapFilters/MeanInRadiusFilter"}},
        }
    )
    assert cfg.postprocessor_pipeline == {
        "filter1": {"name": "a", "type": "gridMapFilters/MeanInRadiusFilter"}
    }
