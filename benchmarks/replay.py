"""Replay throughput on a simulated 640×480 @ 30 Hz depth-camera log (one core).

Usage: python benchmarks/replay.py [--duration 10] [--repeats 3] [--cache DIR] [--outputs]
       [--only TEXT]...

``decimate N`` rows use every N-th row and column of each depth image (``--decimate``).

The log is simulated once and cached (it is large: ~3.7 MB per frame). Each configuration is
replayed ``repeats`` times; the table shows the median wall and CPU time (``time.process_time``:
the machine's cores are shared, so CPU time is the steadier figure), frames/s and the multiple
of real time (log seconds per second) by each, and each stage's share. The reference rows
measured in the same run are "read only" (decoding every message of the log, no mapping: the
floor any replay pays) and real time itself (1×). The target is ≥ 3× real time for the mapping
run. "steady ×" leaves out the setup before the first message (opening the log, choosing topics
and frames: ~0.4 s, a fixed cost that a 10 s log feels and a long one does not).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

# One core: keep BLAS / OpenMP pools from using the other one (numpy is imported later).
for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "sample_logs" / "mapping.yaml"


def make_log(folder: Path, duration: float) -> Path:
    """The cached 640×480 @ 30 Hz walk (ROS 2 MCAP), simulated when missing."""
    from gridmap.simulation.log import SimulationConfig, write_simulated_log

    path = folder / f"walk_640x480_30hz_{duration:g}s"
    if (path / "metadata.yaml").is_file():
        return path
    config = SimulationConfig(
        width=640, height=480, rate=30.0, duration=duration, pose_rate=100.0, march_step=0.04
    )
    t0 = time.perf_counter()
    write_simulated_log(path, config, fmt="mcap", overwrite=True)
    print(f"simulated {path.name} in {time.perf_counter() - t0:.1f} s")
    return path


def read_only(log: Path) -> tuple[float, float, int]:
    """Decode every message of the log (clouds to numpy too): the reading floor.

    Returns (wall seconds, CPU seconds, frames)."""
    from gridmap.io.pointcloud2 import pointcloud2_to_array
    from gridmap.io.reader import open_log

    t0, c0 = time.perf_counter(), time.process_time()
    frames = 0
    with open_log(log) as reader:
        for message in reader.messages():
            if message.topic == "/camera/depth/points":
                # decoded as replay decodes them for the mapper: x, y, z as a view, no filtering
                pointcloud2_to_array(
                    message.msg, fields=[], remove_nans=False, remove_zeros=False, copy=False
                )
                frames += 1
    return time.perf_counter() - t0, time.process_time() - c0, frames


def run(log: Path, out: Path, name: str) -> tuple[object, float]:
    """One replay; returns (summary, CPU seconds)."""
    from gridmap.replay import replay

    kwargs: dict = {"log": log, "config": CONFIG, "overwrite": True, "fuse_rate": 1.0}
    if "bag" in name:
        kwargs["bag"] = out / "maps.bag"
    if "rrd" in name:
        kwargs["rrd"] = out / "replay.rrd"
    if "decimate" in name:
        kwargs["decimate"] = int(name.rsplit(" ", 1)[1])
    c0 = time.process_time()
    summary = replay(**kwargs)
    return summary, time.process_time() - c0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="log length [s]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "gridmap_bench")
    parser.add_argument("--outputs", action="store_true", help="also time --bag and --rrd runs")
    parser.add_argument(
        "--only", action="append", default=[], help="run only configurations containing TEXT"
    )
    args = parser.parse_args()
    args.cache.mkdir(parents=True, exist_ok=True)
    log = make_log(args.cache, args.duration)
    out = args.cache / "out"
    out.mkdir(exist_ok=True)

    rows = []
    mapper_rows = []
    reads = [read_only(log) for _ in range(args.repeats)]
    read_time = statistics.median(r[0] for r in reads)
    read_cpu = statistics.median(r[1] for r in reads)
    frames = reads[0][2]
    rows.append(("read only (reference)", read_time, read_cpu, frames, args.duration, {}, None))
    configs = ["map only", "map, decimate 2", "map, decimate 4"]
    if args.outputs:
        configs += ["map + bag", "map + rrd", "map + rrd, decimate 4"]
    if args.only:
        configs = [name for name in configs if any(text in name for text in args.only)]
    for name in configs:
        results = [run(log, out, name) for _ in range(args.repeats)]
        summaries = [r[0] for r in results]
        walls = [s.wall_seconds for s in summaries]
        median = statistics.median(walls)
        cpu = statistics.median(r[1] for r in results)
        best = summaries[walls.index(median)]
        steady = statistics.median(s.wall_seconds - s.setup_seconds for s in summaries)
        rows.append(
            (name, median, cpu, best.frames_used, best.log_seconds, best.stage_seconds, steady)
        )
        mapper_rows.append((name, best.frames_used, best.mapper_seconds))

    print(
        f"\nlog: {log.name}, {frames} frames of 307,200 points, {args.duration:g} s; "
        f"median of {args.repeats}"
    )
    print(
        f"{'run':24} {'wall [s]':>9} {'frames/s':>9} {'× real time':>12} "
        f"{'CPU [s]':>8} {'frames/s':>9} {'× real time':>12} {'steady ×':>9}  stage shares"
    )
    for name, wall, cpu, n, log_seconds, stages, steady in rows:
        total = sum(stages.values()) or 1.0
        shares = ", ".join(
            f"{stage} {100 * secs / total:.0f}%"
            for stage, secs in sorted(stages.items(), key=lambda kv: -kv[1])
            if secs / total >= 0.005
        )
        steady_text = "" if steady is None else f"{log_seconds / steady:.2f}"
        print(
            f"{name:24} {wall:9.2f} {n / wall:9.1f} {log_seconds / wall:12.2f} "
            f"{cpu:8.2f} {n / cpu:9.1f} {log_seconds / cpu:12.2f} {steady_text:>9}  {shares}"
        )
    print(
        f"{'real time (reference)':24} {args.duration:9.2f} {frames / args.duration:9.1f} "
        f"{1.0:12.2f}"
    )
    print("\ninside ElevationMapper.add_point_cloud, ms per frame:")
    for name, n, stages in mapper_rows:
        parts = ", ".join(
            f"{stage} {1000 * secs / max(n, 1):.1f}"
            for stage, secs in sorted(stages.items(), key=lambda kv: -kv[1])
        )
        print(f"{name:24} {parts}")


if __name__ == "__main__":
    main()
