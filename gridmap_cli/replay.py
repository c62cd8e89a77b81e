"""``gridmap replay [LOG]``: point clouds + poses of a log → elevation map → Rerun, bag, PNG."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TextIO

import click

from gridmap.replay import Progress, ReplayInterrupted, ReplayOptions, replay


class ConsoleProgress(Progress):
    """A progress bar (frames, frames/s, ETA) on a terminal; a line per ~10 % otherwise."""

    def __init__(self, stream: TextIO, interactive: bool) -> None:
        self.stream = stream
        self.interactive = interactive
        self.total = 0
        self.t0 = time.perf_counter()
        self.last_draw = 0.0
        self.last_step = -1

    def start(self, total_frames: int) -> None:
        """Remember the total and the start time."""
        self.total = max(total_frames, 0)
        self.t0 = time.perf_counter()

    def update(self, frames_done: int) -> None:
        """Redraw the bar (at most 10 times a second) or print a line per tenth of the log."""
        now = time.perf_counter()
        elapsed = max(now - self.t0, 1e-9)
        rate = frames_done / elapsed
        total = max(self.total, frames_done)
        remaining = (total - frames_done) / rate if rate > 0 else 0.0
        if self.interactive:
            if now - self.last_draw < 0.1 and frames_done < total:
                return
            self.last_draw = now
            width = 30
            filled = int(width * frames_done / total) if total else width
            bar = "#" * filled + "-" * (width - filled)
            self.stream.write(
                f"\r[{bar}] {frames_done}/{total} frames  {rate:5.1f} frames/s  "
                f"ETA {remaining:4.0f} s "
            )
            self.stream.flush()
            return
        step = int(10 * frames_done / total) if total else 10
        if step != self.last_step:
            self.last_step = step
            self.stream.write(
                f"replay: {frames_done}/{total} frames, {rate:.1f} frames/s, "
                f"ETA {remaining:.0f} s\n"
            )
            self.stream.flush()

    def note(self, kind: str, text: str) -> None:
        """Print a choice (``picked``) or a ``warning`` on its own line."""
        if self.interactive and self.last_draw:
            self.stream.write("\n")
            self.last_draw = 0.0
        self.stream.write(f"{kind}: {text}\n" if kind == "warning" else f"{kind} {text}\n")
        self.stream.flush()

    def finish(self) -> None:
        """End the bar's line."""
        if self.interactive:
            self.stream.write("\n")
            self.stream.flush()


@click.command()
@click.argument("log", nargs=-1, type=click.Path(path_type=Path))
@click.option(
    "--config",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Mapping parameters (elevation_mapping YAML, ROS 1 or ROS 2 style).",
)
@click.option(
    "--filters",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Filter chain (grid_map_filters YAML) run on every fused map.",
)
@click.option(
    "--cloud-topic",
    multiple=True,
    help="PointCloud2 topic (repeatable; default: the one in the log).",
)
@click.option(
    "--pose-topic",
    help="Pose topic (PoseWithCovarianceStamped, Odometry, PoseStamped, TransformStamped); "
    "default: the one in the log, else TF.",
)
@click.option(
    "--static", is_flag=True, help="No poses: the sensor stood still; map in the cloud's own frame."
)
@click.option("--start", type=float, help="Start [s from the log's first message].")
@click.option("--end", type=float, help="End [s from the log's first message].")
@click.option(
    "--rrd", type=click.Path(dir_okay=False, path_type=Path), help="Write a Rerun recording."
)
@click.option(
    "--bag",
    type=click.Path(path_type=Path),
    help="Write /elevation_map_raw and /elevation_map (.bag → ROS 1, else ROS 2).",
)
@click.option(
    "--storage",
    type=click.Choice(["mcap", "sqlite3"]),
    default=None,
    help="Storage of a ROS 2 --bag folder (default mcap; a .mcap/.db3 name decides itself).",
)
@click.option(
    "--png",
    type=click.Path(file_okay=False, path_type=Path),
    help="Write the final fused layers as PNG (colour-mapped and 16-bit grey).",
)
@click.option(
    "--png-every",
    type=click.IntRange(0),
    default=0,
    show_default=True,
    help="Also write every N-th fused map into DIR/NNNNN/ (0: only the final map).",
)
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option(
    "--fuse-rate",
    type=click.FloatRange(0.0),
    help="Fused maps per second of log time (default: the config's "
    "fused_map_publishing_rate; 0: only at the end).",
)
@click.option(
    "--sensor",
    help="Sensor model: a preset (kinect_nguyen_et_al, realsense_d435, hokuyo_utm-30lx, ...) "
    "or a type (structured_light, laser, stereo, perfect); default: from the cloud.",
)
@click.option("--map-frame", help="Frame of the map (default: the pose source's frame).")
@click.option("--base-frame", help="Robot base frame (default: from the pose source and TF).")
@click.option(
    "--pose-tolerance",
    type=click.FloatRange(0.0),
    default=0.1,
    show_default=True,
    help="How far [s] a cloud may lie outside the poses and still use the nearest one.",
)
@click.option(
    "--color-layer",
    help="Layer that colours the fused map's mesh in --rrd (default: elevation; e.g. "
    "upper_bound, color, or a layer the filter chain adds).",
)
@click.option(
    "--decimate",
    type=click.IntRange(1),
    default=1,
    show_default=True,
    help="Use every N-th row and column of organized clouds (every N²-th point otherwise).",
)
@click.option(
    "--stamps",
    type=click.Choice(["auto", "header", "log"]),
    default="auto",
    show_default=True,
    help="Pair clouds and poses by header stamp or log (receive) time; auto: header stamps "
    "unless clouds and poses come from different clocks.",
)
@click.option(
    "--msg-path",
    multiple=True,
    type=click.Path(exists=True, path_type=Path),
    help="Extra .msg/.idl definitions (file or folder; repeatable).",
)
@click.option("--quiet", is_flag=True, help="No progress output; only the summary.")
def replay_command(  # noqa: PLR0917 - one parameter per CLI option
    log: tuple[Path, ...],
    config: Path | None,
    filters: Path | None,
    cloud_topic: tuple[str, ...],
    pose_topic: str | None,
    static: bool,
    start: float | None,
    end: float | None,
    rrd: Path | None,
    bag: Path | None,
    storage: str | None,
    png: Path | None,
    png_every: int,
    overwrite: bool,
    fuse_rate: float | None,
    sensor: str | None,
    map_frame: str | None,
    base_frame: str | None,
    pose_tolerance: float,
    color_layer: str | None,
    decimate: int,
    stamps: str,
    msg_path: tuple[Path, ...],
    quiet: bool,
) -> None:
    """Replay LOG's point clouds and poses through the elevation mapper.

    LOG is a ROS 1 .bag, a ROS 2 bag folder (MCAP or sqlite3), a single .mcap/.db3 file, or
    several files as one log; without LOG the bundled sample walk is replayed. Topics, frames
    and the sensor model are found automatically when the log leaves one obvious choice.
    """
    if start is not None and end is not None and end < start:
        raise click.BadParameter(f"--end {end} is before --start {start}", param_hint="--end")
    _check_storage(bag, storage)
    # Options for one output without that output would be ignored silently.
    if png_every and png is None:
        raise click.UsageError("--png-every applies to --png DIR, which was not given")
    if color_layer is not None and rrd is None:
        raise click.UsageError("--color-layer applies to --rrd PATH, which was not given")
    options = ReplayOptions(
        log=list(log) or None,
        config=config,
        filters=filters,
        cloud_topics=cloud_topic,
        pose_topic=pose_topic,
        static=static,
        start=start,
        end=end,
        rrd=rrd,
        bag=bag,
        storage=storage or "mcap",
        png=png,
        png_every=png_every,
        overwrite=overwrite,
        fuse_rate=fuse_rate,
        sensor=sensor,
        map_frame=map_frame,
        base_frame=base_frame,
        pose_tolerance=pose_tolerance,
        stamps=stamps,
        decimate=decimate,
        color_layer=color_layer,
        msg_paths=msg_path,
    )
    err = sys.stderr
    progress = None if quiet else ConsoleProgress(err, sys.stderr.isatty())
    try:
        summary = replay(options, progress)
    except ReplayInterrupted as stop:
        for line in stop.summary.lines():
            click.echo(line)
        raise click.ClickException(
            "interrupted; the outputs hold the frames mapped before the interruption"
        ) from None
    except KeyboardInterrupt:
        # Before the first frame was mapped: the replay removed its partial outputs.
        raise click.ClickException(
            "interrupted before any frame was mapped; no output was written"
        ) from None
    if progress is None:
        for line in summary.warnings:
            click.echo(f"warning: {line}", err=True)
    for line in summary.lines():
        click.echo(line)
    if rrd is None and bag is None and png is None:
        click.echo("no output asked for (use --rrd, --bag or --png)", err=True)


def _check_storage(bag: Path | None, storage: str | None) -> None:
    """Refuse a --storage that the --bag name contradicts (it used to be ignored silently)."""
    if storage is None:
        return
    if bag is None:
        raise click.UsageError("--storage applies to --bag, which was not given")
    implied = {".bag": "rosbag1", ".mcap": "mcap", ".db3": "sqlite3"}.get(bag.suffix.lower())
    if implied is not None and implied != storage:
        what = "a ROS 1 bag" if implied == "rosbag1" else f"{implied} storage"
        raise click.UsageError(
            f"--storage {storage} contradicts --bag {bag} (the name means {what}); "
            "drop --storage or name the output without that suffix"
        )
