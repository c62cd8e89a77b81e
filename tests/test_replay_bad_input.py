"""Replay on broken logs: a clear message, the good part processed, non-zero exit only when
nothing useful could be made, and no half-written outputs."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from click.testing import CliRunner
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Reader, Writer

from gridmap_cli.main import cli

SAMPLE_LOGS = Path(__file__).resolve().parent.parent / "sample_logs"
SAMPLE = SAMPLE_LOGS / "sample_walk.bag"
CONFIG = SAMPLE_LOGS / "mapping.yaml"
T0 = 1_700_000_000 * 10**9


def rewrite(dst: Path, keep: Callable[[str, int, bytes], bytes | None]) -> Path:
    """Copy the sample bag message by message; ``keep`` returns the bytes to write or None."""
    with Reader(SAMPLE) as reader, Writer(dst) as writer:
        out = {
            c.id: writer.add_connection(
                c.topic,
                c.msgtype,
                msgdef=c.msgdef.data,
                md5sum=c.digest,
                callerid=c.ext.callerid,
                latching=c.ext.latching,
            )
            for c in reader.connections
        }
        for connection, stamp, raw in reader.messages():
            data = keep(connection.topic, stamp, bytes(raw))
            if data is not None:
                writer.write(out[connection.id], stamp, data)
    return dst


def run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(cli, ["replay", *args, "--quiet"])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, result.output


def test_log_without_clouds_fails_with_a_clear_message(tmp_path):
    log = rewrite(tmp_path / "no_clouds.bag", lambda t, s, raw: None if "points" in t else raw)
    code, out = run(str(log), "--bag", str(tmp_path / "out.bag"))
    assert code == 1
    assert "no sensor_msgs/PointCloud2 messages" in out and "no_clouds.bag" in out
    assert "Traceback" not in out
    assert not (tmp_path / "out.bag").exists()


def test_log_without_poses_names_static_and_static_works(tmp_path):
    log = rewrite(
        tmp_path / "no_poses.bag",
        lambda t, s, raw: None if t in ("/tf", "/state_estimator/pose_in_odom") else raw,
    )
    code, out = run(str(log), "--config", str(CONFIG))
    assert code == 1
    assert "--static" in out and "no pose source" in out
    code, out = run(
        str(log), "--static", "--bag", str(tmp_path / "static.bag"), "--config", str(CONFIG)
    )
    assert code == 0, out
    assert "frames: 41 used" in out
    # Without poses the map lives in the root of the camera's static TF tree.
    with AnyReader([tmp_path / "static.bag"]) as reader:
        connection = next(c for c in reader.connections if c.topic == "/elevation_map")
        _, _, raw = next(iter(reader.messages([connection])))
        assert reader.deserialize(raw, connection.msgtype).info.header.frame_id == "base"


def test_missing_sensor_transform_is_named(tmp_path):
    log = rewrite(
        tmp_path / "no_tf_static.bag", lambda t, s, raw: None if t == "/tf_static" else raw
    )
    code, out = run(str(log), "--config", str(CONFIG), "--bag", str(tmp_path / "out.bag"))
    assert code == 1
    assert "camera_depth_optical_frame" in out and "/tf_static" in out
    assert not (tmp_path / "out.bag").exists()


def test_clouds_before_the_first_pose_are_skipped_and_counted(tmp_path):
    late = T0 + 3 * 10**9  # poses (and /tf) start 3 s into the walk
    log = rewrite(
        tmp_path / "late_poses.bag",
        lambda t, s, raw: (
            None if t in ("/tf", "/state_estimator/pose_in_odom") and s < late else raw
        ),
    )
    code, out = run(str(log), "--config", str(CONFIG), "--bag", str(tmp_path / "out.bag"))
    assert code == 0, out
    # Clouds at 0, 0.25, ... 2.75 s: 12 frames lack a pose (within 0.1 s of 3 s: none more).
    assert "frames: 29 used, 12 skipped of 41 clouds" in out
    assert "skipped 12: cloud before the first pose" in out
    with AnyReader([tmp_path / "out.bag"]) as reader:
        raw = [c for c in reader.connections if c.topic == "/elevation_map_raw"]
        assert sum(c.msgcount for c in raw) == 29


def test_corrupt_message_mid_log_is_skipped(tmp_path):
    state = {"n": 0}

    def corrupt(topic: str, stamp: int, raw: bytes) -> bytes:
        if "points" in topic:
            state["n"] += 1
            if state["n"] == 20:
                return raw[:50]  # the 20th cloud is cut short
        return raw

    log = rewrite(tmp_path / "corrupt.bag", corrupt)
    code, out = run(str(log), "--config", str(CONFIG), "--bag", str(tmp_path / "out.bag"))
    assert code == 0, out
    assert "1 messages could not be decoded" in out
    assert "frames: 40 used" in out


def test_corrupt_chunk_mid_log_keeps_the_good_part(tmp_path):
    data = bytearray(SAMPLE.read_bytes())
    start = int(len(data) * 0.6)
    data[start : start + 200_000] = b"\xff" * 200_000  # a destroyed stretch of chunk records
    log = tmp_path / "corrupt_chunk.bag"
    log.write_bytes(bytes(data))
    code, out = run(str(log), "--config", str(CONFIG), "--bag", str(tmp_path / "out.bag"))
    assert code == 0, out
    used = int(out.split("frames: ")[1].split(" used")[0])
    assert 10 <= used < 41
    assert f"not read {41 - used}: " in out and "corrupt" in out
    with AnyReader([tmp_path / "out.bag"]) as reader:
        raw = [c for c in reader.connections if c.topic == "/elevation_map_raw"]
        assert sum(c.msgcount for c in raw) == used


def test_truncated_mcap_keeps_the_good_part(tmp_path):
    folder = tmp_path / "truncated"
    folder.mkdir()
    source = SAMPLE_LOGS / "sample_walk_mcap" / "sample_walk_mcap.mcap"
    data = source.read_bytes()
    (folder / "truncated.mcap").write_bytes(data[: int(len(data) * 0.6)])
    code, out = run(
        str(folder / "truncated.mcap"), "--config", str(CONFIG), "--bag", str(tmp_path / "out.bag")
    )
    assert "Traceback" not in out
    # The complete chunks before the cut are mapped and written; the summary says how many.
    assert code == 0, out
    used = int(out.split("frames: ")[1].split(" used")[0])
    assert 10 <= used < 41
    assert (tmp_path / "out.bag").exists()


def test_existing_output_is_not_overwritten(tmp_path):
    target = tmp_path / "maps.bag"
    target.write_bytes(b"keep me")
    code, out = run("--bag", str(target))
    assert code == 1 and "--overwrite" in out
    assert target.read_bytes() == b"keep me"


def test_unknown_cloud_topic_lists_the_known_ones(tmp_path):
    code, out = run(str(SAMPLE), "--cloud-topic", "/nope")
    assert code == 1
    assert "/nope" in out and "/camera/depth/points" in out


def test_failing_filter_chain_records_the_unfiltered_map(tmp_path, monkeypatch):
    from gridmap.errors import FilterError
    from gridmap.filters import FilterChain

    def fail(self, grid_map):
        raise FilterError("broken: failed at run time")

    monkeypatch.setattr(FilterChain, "update", fail)
    chain = tmp_path / "chain.yaml"
    chain.write_text(
        "grid_map_filters:\n"
        "  - name: smooth\n"
        "    type: gridMapFilters/MeanInRadiusFilter\n"
        "    params: {input_layer: elevation, output_layer: out, radius: 0.06}\n"
    )
    code, out = run("--filters", str(chain), "--bag", str(tmp_path / "out.bag"))
    assert code == 0, out
    assert "filter failures:" in out
    with AnyReader([tmp_path / "out.bag"]) as reader:
        connection = next(c for c in reader.connections if c.topic == "/elevation_map")
        *_, (_, _, raw) = reader.messages([connection])
        layers = list(reader.deserialize(raw, connection.msgtype).layers)
    assert "elevation" in layers and "out" not in layers


@pytest.mark.parametrize(
    "params",
    [
        "{output_layer: out, expression: no_such_layer + 1}",
        "{input_layer: no_such_layer, output_layer: out}",
    ],
)
def test_filter_reading_a_layer_the_fused_map_lacks_is_refused_before_replay(tmp_path, params):
    kind = "MathExpressionFilter" if "expression" in params else "DuplicationFilter"
    chain = tmp_path / "chain.yaml"
    chain.write_text(
        f"grid_map_filters:\n  - name: broken\n    type: gridMapFilters/{kind}\n"
        f"    params: {params}\n"
    )
    target = tmp_path / "out.bag"
    code, out = run("--filters", str(chain), "--bag", str(target))
    assert code == 1
    lines = [line for line in out.splitlines() if line.startswith("Error:")]
    assert len(lines) == 1 and "chain.yaml" in lines[0] and "no_such_layer" in lines[0]
    assert "frames:" not in out  # refused before any cloud was mapped
    assert not target.exists()


def test_filter_chain_with_bad_yaml_is_one_line_naming_the_file(tmp_path):
    chain = tmp_path / "chain.yaml"
    chain.write_text("grid_map_filters: [1, 2\n")
    code, out = run("--filters", str(chain))
    assert code == 1
    assert out.strip().count("\n") == 0, out
    assert out.startswith("Error: ") and "chain.yaml" in out and "YAML" in out


def test_working_filter_chain_adds_its_layer(tmp_path):
    chain = tmp_path / "chain.yaml"
    chain.write_text(
        "grid_map_filters:\n"
        "  - name: smooth\n"
        "    type: gridMapFilters/MeanInRadiusFilter\n"
        "    params: {input_layer: elevation, output_layer: elevation_smooth, radius: 0.06}\n"
    )
    code, out = run("--filters", str(chain), "--bag", str(tmp_path / "out.bag"))
    assert code == 0, out
    assert "filter failures" not in out
    with AnyReader([tmp_path / "out.bag"]) as reader:
        connection = next(c for c in reader.connections if c.topic == "/elevation_map")
        *_, (_, _, raw) = reader.messages([connection])
        layers = list(reader.deserialize(raw, connection.msgtype).layers)
    assert "elevation_smooth" in layers


@pytest.mark.parametrize("value", ["-1"])
def test_negative_fuse_rate_is_refused(value):
    code, out = run("--fuse-rate", value)
    assert code == 2 and "--fuse-rate" in out


def two_camera_log(tmp_path: Path) -> Path:
    """The sample with every cloud also published on /camera2/points (same frame)."""
    with Reader(SAMPLE) as reader, Writer(tmp_path / "two.bag") as writer:
        out = {}
        for c in reader.connections:
            out[c.id] = writer.add_connection(
                c.topic,
                c.msgtype,
                msgdef=c.msgdef.data,
                md5sum=c.digest,
                callerid=c.ext.callerid,
                latching=c.ext.latching,
            )
            if "points" in c.topic:
                out["second"] = writer.add_connection(
                    "/camera2/points", c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest
                )
        for connection, stamp, raw in reader.messages():
            writer.write(out[connection.id], stamp, raw)
            if "points" in connection.topic:
                writer.write(out["second"], stamp + 1, raw)
    return tmp_path / "two.bag"


def test_several_cloud_topics(tmp_path):
    log = two_camera_log(tmp_path)
    code, out = run(str(log))
    assert code == 1
    assert "several PointCloud2 topics" in out and "--cloud-topic" in out
    code, out = run(
        str(log),
        "--config",
        str(CONFIG),
        "--cloud-topic",
        "/camera/depth/points",
        "--cloud-topic",
        "/camera2/points",
    )
    assert code == 0, out
    assert "frames: 82 used, 0 skipped of 82 clouds" in out
    # A config with input_sources picks its topic, with that source's sensor processor.
    config = tmp_path / "sources.yaml"
    config.write_text(
        CONFIG.read_text() + "input_sources:\n"
        "  front:\n"
        "    type: pointcloud\n"
        "    topic: /camera2/points\n"
        "    sensor_processor:\n"
        "      type: structured_light\n"
        "      normal_factor_a: 0.0012\n"
        "      normal_factor_b: 0.0019\n"
        "      normal_factor_c: 0.4\n"
        "      lateral_factor: 0.001376915\n"
    )
    result = CliRunner().invoke(cli, ["replay", str(log), "--config", str(config)])
    assert result.exit_code == 0, result.output
    assert "cloud topic(s): /camera2/points (named in the mapping config)" in result.output
    assert "frames: 41 used" in result.output


def test_gap_in_the_clouds_gets_motion_only_updates(tmp_path):
    """No cloud from 3 s to 6 s: the map update timer (min_update_rate 2 Hz) runs the motion
    update alone every 0.5 s, and the variance of the cells seen before the gap grows.

    An update is run only once every cloud captured before it must have arrived (0.5 s of log
    time later), so the one due at 5.75 s is overtaken by the cloud at 6.0 s: five updates."""
    import numpy as np

    gap = (T0 + 3 * 10**9, T0 + 6 * 10**9)
    log = rewrite(
        tmp_path / "gap.bag",
        lambda t, s, raw: None if "points" in t and gap[0] <= s < gap[1] else raw,
    )
    code, out = run(str(log), "--config", str(CONFIG), "--bag", str(tmp_path / "out.bag"))
    assert code == 0, out
    assert "motion-only updates (no cloud for 1/min_update_rate): 5" in out
    with AnyReader([tmp_path / "out.bag"]) as reader:
        connection = next(c for c in reader.connections if c.topic == "/elevation_map_raw")
        raw = {
            t: reader.deserialize(d, connection.msgtype)
            for _, t, d in reader.messages([connection])
        }
    step = 250_000_000
    motion_stamps = [T0 + 2_750_000_000 + k * 500_000_000 for k in range(1, 6)]
    assert sorted(raw) == sorted(
        [T0 + k * step for k in range(41) if not gap[0] <= T0 + k * step < gap[1]] + motion_stamps
    )

    # The robot walked 1.2 m during the gap and the robot-centric map moved with it, so cells
    # are compared by position.
    def by_position(msg):
        r = msg.info.resolution
        nx, ny = round(msg.info.length_x / r), round(msg.info.length_y / r)
        names = list(msg.layers)
        buf = np.asarray(msg.data[names.index("variance")].data, np.float32).reshape(ny, nx).T
        un = np.roll(buf, (-msg.outer_start_index, -msg.inner_start_index), axis=(0, 1))
        i, j = np.nonzero(np.isfinite(un))
        x = msg.info.pose.position.x + msg.info.length_x / 2 - r / 2 - r * i
        y = msg.info.pose.position.y + msg.info.length_y / 2 - r / 2 - r * j
        keys = np.round(np.stack([x, y], axis=1) / r).astype(int)
        return {tuple(k): v for k, v in zip(keys, un[i, j], strict=True)}

    old, new = by_position(raw[T0 + 2_750_000_000]), by_position(raw[motion_stamps[-1]])
    common = sorted(set(old) & set(new))
    assert len(common) > 500
    growth = np.array([new[k] - old[k] for k in common])
    assert np.median(growth) > 0


def test_unknown_color_layer_falls_back_to_elevation(tmp_path):
    result = CliRunner().invoke(
        cli,
        ["replay", "--rrd", str(tmp_path / "x.rrd"), "--color-layer", "nope", "--fuse-rate", "0"],
    )
    assert result.exit_code == 0, result.output
    assert "--color-layer nope is not in the fused map" in result.output
    assert "colouring by elevation" in result.output
    assert (tmp_path / "x.rrd").is_file()


def test_interrupt_finishes_the_outputs_with_what_was_mapped(tmp_path):
    from gridmap.replay import Progress, ReplayInterrupted, replay

    class StopAt(Progress):
        def update(self, frames_done: int) -> None:
            if frames_done == 10:
                raise KeyboardInterrupt

    with pytest.raises(ReplayInterrupted) as stop:
        replay(config=CONFIG, bag=tmp_path / "out.bag", rrd=tmp_path / "out.rrd", progress=StopAt())
    assert stop.value.summary.frames_used == 9  # the 10th was interrupted before mapping
    assert "interrupted" in stop.value.summary.stream_error
    with AnyReader([tmp_path / "out.bag"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/elevation_map_raw"] == 9
    assert counts["/elevation_map"] >= 1
    assert (tmp_path / "out.rrd").stat().st_size > 0


@pytest.mark.parametrize("option", ["--bag", "--rrd"])  # --png: click refuses a file
def test_output_named_like_the_input_is_refused_even_with_overwrite(tmp_path: Path, option: str):
    log = tmp_path / "walk.bag"
    log.write_bytes(SAMPLE.read_bytes())
    result = CliRunner().invoke(
        cli, ["replay", str(log), "--config", str(CONFIG), option, str(log), "--overwrite"]
    )
    assert result.exit_code == 1
    assert "would replace the input" in result.output
    assert "Traceback" not in result.output
    assert log.read_bytes() == SAMPLE.read_bytes()


def test_interrupt_before_the_first_frame_says_nothing_was_written(tmp_path, monkeypatch):
    import gridmap_cli.replay as replay_cli

    def interrupt(self, frames_done: int) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(replay_cli.ConsoleProgress, "update", interrupt)
    out_bag, out_png = tmp_path / "out.bag", tmp_path / "png"
    result = CliRunner().invoke(cli, ["replay", "--bag", str(out_bag), "--png", str(out_png)])
    assert result.exit_code == 1
    assert "no output was written" in result.output
    assert "complete" not in result.output
    assert not out_bag.exists() and not out_png.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no temporary leftovers


def test_png_into_an_existing_folder_keeps_the_users_other_files(tmp_path):
    folder = tmp_path / "report"
    folder.mkdir()
    code, out = run("--png", str(folder))  # an empty folder takes the images
    assert code == 0, out
    first = sorted(p.name for p in folder.iterdir())
    assert "elevation.png" in first and "elevation_grey16.png" in first
    notes = folder / "notes.txt"
    notes.write_text("mine")
    (folder / "elevation.png").write_bytes(b"old")
    code, out = run("--png", str(folder))  # files there: refused, nothing touched
    assert code == 1 and "--overwrite" in out and str(folder) in out
    assert (folder / "elevation.png").read_bytes() == b"old"
    code, out = run("--png", str(folder), "--overwrite")
    assert code == 0, out
    assert notes.read_text() == "mine"
    assert (folder / "elevation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in folder.iterdir()) == sorted([*first, "notes.txt"])
    assert [p.name for p in tmp_path.iterdir()] == ["report"]  # no temporary leftovers


def test_png_folder_around_the_log_keeps_the_log(tmp_path):
    log = tmp_path / "walk.bag"
    log.write_bytes(SAMPLE.read_bytes())
    code, out = run(str(log), "--config", str(CONFIG), "--png", str(tmp_path), "--overwrite")
    assert code == 0, out
    assert log.read_bytes() == SAMPLE.read_bytes()
    assert (tmp_path / "elevation.png").is_file()


@pytest.mark.parametrize(
    ("name", "storage"), [("x.bag", "sqlite3"), ("x.mcap", "sqlite3"), ("x.db3", "mcap")]
)
def test_storage_contradicting_the_bag_name_is_refused(tmp_path, name, storage):
    target = tmp_path / name
    result = CliRunner().invoke(cli, ["replay", "--bag", str(target), "--storage", storage])
    assert result.exit_code == 2  # a usage error, before the log is read
    assert f"--storage {storage}" in result.output and name in result.output
    assert not target.exists()


def test_storage_of_a_bag_folder_is_used(tmp_path):
    target = tmp_path / "maps"
    code, out = run("--bag", str(target), "--storage", "sqlite3")
    assert code == 0, out
    assert [p.suffix for p in target.iterdir() if p.name != "metadata.yaml"] == [".db3"]


def test_window_beyond_the_log_names_the_logs_span(tmp_path):
    with Reader(SAMPLE) as reader:
        span = (reader.end_time - reader.start_time) / 1e9
    code, out = run(str(SAMPLE), "--start", "100", "--bag", str(tmp_path / "out.bag"))
    assert code == 1
    assert "--start 100 s" in out and f"the log spans 0 to {span:.1f} s" in out
    assert not (tmp_path / "out.bag").exists()


@pytest.mark.parametrize(
    ("args", "needed"), [(["--png-every", "2"], "--png"), (["--color-layer", "variance"], "--rrd")]
)
def test_output_option_without_its_output_is_a_usage_error(args, needed):
    result = CliRunner().invoke(cli, ["replay", *args])
    assert result.exit_code == 2
    assert args[0] in result.output and needed in result.output
    assert "frames:" not in result.output  # refused before replaying
