"""Replay streams: memory does not grow with the length of the log."""

from __future__ import annotations

import tracemalloc

import pytest

from gridmap.replay import Replay, ReplayOptions
from gridmap.simulation.log import SimulationConfig, write_simulated_log


def peak_replay_memory(path, config_path) -> tuple[int, Replay]:
    # Keep 4 s of poses so both logs outlast the history window.
    runner = Replay(ReplayOptions(log=path, config=config_path, fuse_rate=0.5, pose_history=4.0))
    tracemalloc.start()
    try:
        summary = runner.run()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert summary.frames_skipped == 0
    return peak, runner


@pytest.mark.slow
def test_peak_memory_is_independent_of_log_length(tmp_path):
    config_path = tmp_path / "map.yaml"
    config_path.write_text(
        "length_in_x: 4.0\nlength_in_y: 4.0\nresolution: 0.05\n"
        "sensor_processor/type: structured_light\n"
        "sensor_processor/normal_factor_a: 0.0012\nsensor_processor/normal_factor_b: 0.0019\n"
        "sensor_processor/normal_factor_c: 0.4\nsensor_processor/lateral_factor: 0.0014\n"
    )
    logs = {}
    for duration in (10.0, 40.0):
        logs[duration] = tmp_path / f"walk_{duration:g}.bag"
        config = SimulationConfig(width=8, height=6, rate=1.0, duration=duration, pose_rate=5.0)
        write_simulated_log(logs[duration], config)
    peak_replay_memory(logs[10.0], config_path)  # warm-up: imports and caches are not counted
    peaks = {}
    for duration, log in logs.items():
        peaks[duration], runner = peak_replay_memory(log, config_path)
        assert runner.summary.frames_used == int(duration) + 1
    # Four times the log, (almost) the same peak: nothing accumulates per message.
    assert peaks[40.0] < 1.25 * peaks[10.0], peaks
