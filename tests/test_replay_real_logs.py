"""`gridmap replay` on logs recorded by others (../shared/data/real), read back with rosbags."""

from __future__ import annotations

import numpy as np
from click.testing import CliRunner
from rosbags.highlevel import AnyReader

from gridmap_cli.main import cli


def run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(cli, ["replay", *args, "--quiet"])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, result.output


def fused_maps(path):
    with AnyReader([path]) as reader:
        connection = next(c for c in reader.connections if c.topic == "/elevation_map")
        return [
            reader.deserialize(raw, connection.msgtype)
            for _, _, raw in reader.messages([connection])
        ]


def elevation(msg) -> np.ndarray:
    array = msg.data[list(msg.layers).index("elevation")]
    return np.asarray(array.data, dtype=np.float32)


def test_luminar_without_options_explains_the_clock_mismatch(shared_data):
    log = shared_data / "real" / "luminar_lidar_odom.bag"
    code, out = run(str(log))
    # The Odometry poses (sim time, 7 s after the clouds in log time) cannot be paired.
    assert code == 1
    assert "--static" in out and "--pose-tolerance" in out
    assert "skipped 5: cloud before the first pose" in out
    # The error says how far apart the streams are in log time (what --pose-tolerance needs).
    with AnyReader([log]) as reader:
        first = {}
        for connection, log_time, _ in reader.messages():
            first.setdefault(connection.topic, log_time)
    lag = (first["/base_pose_ground_truth"] - first["/luminar_pointcloud"]) / 1e9
    assert f"comes {lag:.1f} s after the first cloud" in out
    assert "different clock?" not in out  # the replay already paired by log time


def test_luminar_with_odometry_poses_and_laser_model(shared_data, tmp_path):
    log = shared_data / "real" / "luminar_lidar_odom.bag"
    code, out = run(
        str(log),
        "--pose-tolerance",
        "8",
        "--bag",
        str(tmp_path / "out.bag"),
        "--rrd",
        str(tmp_path / "out.rrd"),
    )
    assert code == 0, out
    assert "frames: 5 used" in out
    maps = fused_maps(tmp_path / "out.bag")
    final = maps[-1]
    assert final.info.header.frame_id == "odom"  # the Odometry's frame
    # The pose (x = 1 m) moved the robot-centric map there.
    assert final.info.pose.position.x == np.float64(1.0)
    assert np.isfinite(elevation(final)).sum() > 1000


def test_luminar_static(shared_data, tmp_path):
    log = shared_data / "real" / "luminar_lidar_odom.bag"
    code, out = run(
        str(log),
        "--static",
        "--sensor",
        "velodyne_hdl-32e",
        "--bag",
        str(tmp_path / "out.bag"),
        "--png",
        str(tmp_path / "png"),
    )
    assert code == 0, out
    final = fused_maps(tmp_path / "out.bag")[-1]
    assert final.info.header.frame_id == "luminar_lidar"
    values = elevation(final)
    finite = values[np.isfinite(values)]
    # A road scene seen from a car-mounted lidar: the ground lies ~1.5-2.5 m below the sensor.
    assert finite.size > 1000
    assert -4.0 < np.median(finite) < 0.0
    assert (tmp_path / "png" / "elevation.png").is_file()


def test_ouster_mcap_with_ros1_encoding_needs_static(shared_data, tmp_path):
    log = shared_data / "real" / "ouster_os1_ros1.mcap"
    code, out = run(str(log))
    assert code == 1 and "--static" in out
    code, out = run(
        str(log), "--static", "--bag", str(tmp_path / "out"), "--rrd", str(tmp_path / "out.rrd")
    )
    assert code == 0, out
    assert "frames: 2 used" in out
    final = fused_maps(tmp_path / "out")[-1]
    # The map sits in the root of /tf_static above the cloud's frame (os1_sensor).
    assert final.header.frame_id == "os1_sensor"
    assert np.isfinite(elevation(final)).sum() > 1000


def test_bare_laser_type_takes_a_presets_noise_not_zeros(shared_data, tmp_path):
    from gridmap.mapping.sensor_models import sensor_preset

    log = shared_data / "real" / "luminar_lidar_odom.bag"
    maps, outs = {}, {}
    for sensor in ("laser", "velodyne_hdl-32e"):
        args = ["replay", str(log), "--static", "--sensor", sensor, "--bag", str(tmp_path / sensor)]
        result = CliRunner().invoke(cli, args)  # not --quiet: the picked lines are printed
        assert result.exit_code == 0, result.output
        outs[sensor] = result.output
        maps[sensor] = elevation(fused_maps(tmp_path / sensor)[-1])
    assert "laser with the noise parameters of velodyne_hdl-32e" in outs["laser"]
    # The preset really has noise (a noiseless laser is what the zero defaults would give)...
    assert sensor_preset("velodyne_hdl-32e")["sensor_processor/beam_constant"] > 0
    # ...and the bare type maps exactly like it.
    np.testing.assert_array_equal(maps["laser"], maps["velodyne_hdl-32e"])


def test_bare_stereo_type_without_config_is_refused(shared_data):
    code, out = run(
        str(shared_data / "real" / "luminar_lidar_odom.bag"), "--static", "--sensor", "stereo"
    )
    assert code == 1
    assert "--sensor stereo" in out and "--config" in out and "Traceback" not in out
