"""``gridmap info LOG...``: what a log holds, like ``ros2 bag info``, plus grid map geometry.

For grid_map_msgs/GridMap topics the first message's geometry and layers are shown, for
sensor_msgs/PointCloud2 topics the first message's fields and point counts. PCD and PLY files
are summarized too.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

import click
import numpy as np

from gridmap.errors import GridMapError

GRID_MAP = "grid_map_msgs/msg/GridMap"
POINT_CLOUD = "sensor_msgs/msg/PointCloud2"
_POINTFIELD_NAMES = {1: "i8", 2: "u8", 3: "i16", 4: "u16", 5: "i32", 6: "u32", 7: "f32", 8: "f64"}


@click.command("info", short_help="Topics, counts and time span of a log; GridMap details.")
@click.argument("log", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--msg-path",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Extra .msg/.idl definitions (file or folder, repeatable).",
)
@click.option(
    "--no-details", is_flag=True, help="Skip decoding first GridMap / PointCloud2 messages."
)
def info(log: tuple[Path, ...], msg_path: tuple[Path, ...], no_details: bool) -> None:
    """Show topics, types, counts and time span of LOG; GridMap geometry and layers.

    LOG is a ROS 1 .bag, a ROS 2 bag folder, a .mcap / .db3 file (MCAP with ROS 1 encoding
    too), or several of them read as one log; or .pcd / .ply point clouds, or images (what
    `gridmap export IMAGE` would make of them).

    \b
    Examples:
      gridmap info run.bag                    a ROS 1 bag
      gridmap info rosbag2_2024_05_01/        a ROS 2 bag folder (or its .mcap / .db3)
      gridmap info part1.mcap part2.mcap      several files as one log
      gridmap info maps/elevation.png         what export recorded in a PNG
    """
    summaries = _summaries()
    files = [summaries.get(path.suffix.lower()) for path in log]
    if all(files):
        click.echo("\n\n".join(summary(path) for summary, path in zip(files, log, strict=True)))
        return
    if any(files):
        raise click.UsageError("give logs, or point-cloud / image files, not both")
    from gridmap.io.reader import open_log

    with open_log(list(log), msg_path) as reader:
        click.echo(format_log_info(reader, details=not no_details))


def _summaries() -> dict[str, Any]:
    """File suffix → summary function for the inputs that are files, not logs."""
    from gridmap.io.images import IMAGE_SUFFIXES

    clouds = dict.fromkeys((".pcd", ".ply"), _cloud_file_summary)
    return {**clouds, **dict.fromkeys(IMAGE_SUFFIXES, _image_summary)}


def format_log_info(reader: Any, details: bool = True) -> str:
    """The text ``gridmap info`` prints for an opened :class:`~gridmap.io.reader.LogReader`."""
    lines = []
    files = reader.files
    for i, file in enumerate(files):
        label = "Files:" if i == 0 else ""
        extra = f", {file.compression}" if file.compression else ""
        note = f"; {file.note}" if getattr(file, "note", None) else ""
        lines.append(
            f"{label:<14}{file.path} ({file.storage}{extra}, {file.message_count} msgs{note})"
        )
    storages = sorted({f.storage for f in files})
    lines.append(f"{'Size:':<14}{_format_size(sum(_disk_size(f.path) for f in files))}")
    lines.append(f"{'ROS version:':<14}{reader.ros_version}")
    lines.append(f"{'Storage:':<14}{', '.join(storages)}")
    lines.append(f"{'Duration:':<14}{reader.duration / 1e9:.9f} s")
    empty = reader.message_count == 0
    lines.append(
        f"{'Start:':<14}{'none (no messages)' if empty else _format_time(reader.start_time)}"
    )
    lines.append(f"{'End:':<14}{'none (no messages)' if empty else _format_time(reader.end_time)}")
    lines.append(f"{'Messages:':<14}{reader.message_count}")
    lines.append(f"Topics ({len(reader.topics)}):")
    name_width = max((len(n) for n in reader.topics), default=0)
    type_width = max((len(t.msgtype) for t in reader.topics.values()), default=0)
    for name, topic in reader.topics.items():
        flags = []
        if topic.latched:
            flags.append("latched")
        if topic.connections > 1:
            flags.append(f"{topic.connections} connections")
        if not topic.readable:
            flags.append("UNREADABLE")
        suffix = f"  [{', '.join(flags)}]" if flags else ""
        lines.append(
            f"  {name:<{name_width}}  {topic.msgtype:<{type_width}}  {topic.count:>7} msgs  "
            f"{topic.serialization_format}{suffix}"
        )
    if details:
        lines.extend(_details(reader))
    if reader.unreadable:
        lines.append("Unreadable topics:")
        lines.extend(f"  {name}: {reason}" for name, reason in reader.unreadable.items())
    if reader.skipped:
        lines.append(f"Skipped messages (failed to decode): {reader.skipped}")
    return "\n".join(lines)


def _details(reader: Any) -> list[str]:
    lines: list[str] = []
    for kind, msgtype, summary in (
        ("GridMap", GRID_MAP, grid_map_summary),
        ("PointCloud2", POINT_CLOUD, point_cloud_summary),
    ):
        for name in reader.topics_of_type(msgtype):
            try:
                record = reader.first_message(name)
            except GridMapError as error:
                # a corrupt stretch of the log: the summary above still holds
                reason = str(error).removeprefix(f"{reader.name}: ")
                lines.append(f"{kind} {name}: first message cannot be read ({reason})")
                continue
            if record is not None:
                lines.append(f"{kind} {name} (first message):")
                lines.extend(f"  {line}" for line in summary(record.msg))
    return lines


def grid_map_summary(msg: Any) -> list[str]:
    """Geometry and layers of a grid_map_msgs/GridMap message (ROS 1 or ROS 2 layout)."""
    grid = msg.info
    header = getattr(msg, "header", None) or getattr(grid, "header", None)
    resolution = float(grid.resolution)
    size = (
        (round(grid.length_x / resolution), round(grid.length_y / resolution))
        if resolution > 0
        else (0, 0)
    )
    position = grid.pose.position
    frame = header.frame_id if header is not None else ""
    stamp = (header.stamp.sec * 1_000_000_000 + header.stamp.nanosec) if header else 0
    lines = [
        f"size {size[0]} x {size[1]} cells, resolution {resolution:g} m, "
        f"length {grid.length_x:.6g} x {grid.length_y:.6g} m",
        f"position ({position.x:.6g}, {position.y:.6g}, {position.z:.6g}) in frame "
        f"'{frame}', stamp {stamp / 1e9:.9f} s",
        f"start index ({msg.outer_start_index}, {msg.inner_start_index})",
    ]
    cells = size[0] * size[1]
    finite: dict[str, int] = {}
    problems = []
    for index, layer in enumerate(msg.layers):
        if index >= len(msg.data):
            problems.append(f"{layer}: no data")
            continue
        values = np.asarray(msg.data[index].data)
        finite[layer] = int(np.isfinite(values).sum())
        if values.size != cells:
            problems.append(f"{layer}: {values.size} values for {cells} cells!")
    lines.extend(_wrapped(f"layers ({len(msg.layers)}): ", list(msg.layers)))
    counts = set(finite.values())
    if len(counts) == 1:
        every = " in every layer" if len(finite) > 1 else ""
        lines.append(f"finite cells: {counts.pop()} of {cells}{every}")
    elif finite:
        items = [f"{name} {count}" for name, count in finite.items()]
        lines.extend(_wrapped(f"finite cells (of {cells}): ", items))
    lines.extend(problems)
    lines.append(f"basic layers: {', '.join(msg.basic_layers) or 'none'}")
    return lines


def _wrapped(label: str, items: list[str], width: int = 96) -> list[str]:
    """``label`` + comma-separated ``items``, continued on indented lines past ``width``."""
    if not items:
        return [f"{label}none"]
    lines, line = [], label
    for k, item in enumerate(items):
        text = item + ("," if k < len(items) - 1 else "")
        if len(line) + len(text) > width and line.strip() != label.strip():
            lines.append(line.rstrip())
            line = " " * len(label)
        line += text + " "
    lines.append(line.rstrip())
    return lines


def point_cloud_summary(msg: Any) -> list[str]:
    """Fields and point counts of a sensor_msgs/PointCloud2 message."""
    from gridmap.io.pointcloud2 import pointcloud2_to_array

    fields = [
        f"{f.name}:{_POINTFIELD_NAMES.get(int(f.datatype), '?')}"
        + (f"[{f.count}]" if f.count > 1 else "")
        + f"@{f.offset}"
        for f in msg.fields
    ]
    total = int(msg.height) * int(msg.width)
    shape = f"{msg.height} x {msg.width} = {total} (organized)" if msg.height > 1 else f"{total}"
    lines = [
        f"points: {shape}, point_step {msg.point_step}, "
        f"{'big' if msg.is_bigendian else 'little'}-endian, frame '{msg.header.frame_id}'",
        *_wrapped("fields: ", fields),
    ]
    try:
        cloud = pointcloud2_to_array(msg)
    except GridMapError as error:
        lines.append(f"cannot decode: {error}")
    else:
        lines.append(f"valid points (finite, not all-zero): {len(cloud)}")
    return lines


def _cloud_file_summary(path: Path) -> str:
    from gridmap.io.pcd import read_pcd
    from gridmap.io.ply import read_ply

    reader = read_pcd if path.suffix.lower() == ".pcd" else read_ply
    cloud = reader(path, remove_nans=False)
    finite = np.isfinite(cloud.xyz).all(axis=1)
    lines = [
        f"{'File:':<14}{path}",
        f"{'Points:':<14}{len(cloud)}"
        + (f" ({cloud.height} x {cloud.width} organized)" if cloud.height > 1 else ""),
        f"{'Finite:':<14}{int(finite.sum())}",
        f"{'Colour:':<14}{'yes' if cloud.colors is not None else 'no'}",
        f"{'Fields:':<14}{', '.join(['x', 'y', 'z', *cloud.fields]) or 'x, y, z'}",
    ]
    if finite.any():
        low, high = cloud.xyz[finite].min(axis=0), cloud.xyz[finite].max(axis=0)
        lines.append(
            f"{'Bounds:':<14}x {low[0]:.3f}..{high[0]:.3f}, y {low[1]:.3f}..{high[1]:.3f}, "
            f"z {low[2]:.3f}..{high[2]:.3f} m"
        )
    return "\n".join(lines)


def _disk_size(path: Path) -> int:
    """Bytes of a file, or of the files in a bag folder."""
    try:
        if path.is_dir():
            return sum(p.stat().st_size for p in path.iterdir() if p.is_file())
        return path.stat().st_size
    except OSError:
        return 0


def _format_size(size: int) -> str:
    """``ros2 bag info`` style: 1.5 MiB, 16.2 KiB, 512 B."""
    value = float(size)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{size} B" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{size} B"  # pragma: no cover


def _image_summary(path: Path) -> str:
    from gridmap.io.images import read_image

    image = read_image(path)
    rows, cols = image.shape
    kind = "colour" if image.rgb is not None else "grey"
    bits = 16 if image.maxval == 65535 else 8
    lines = [
        f"{'File:':<14}{path}",
        f"{'Pixels:':<14}{cols} x {rows} (a map of {rows} x {cols} cells: rows along x)",
        f"{'Kind:':<14}{bits}-bit {kind}" + (" with alpha" if image.alpha is not None else ""),
    ]
    if image.alpha is not None:
        clear = int((image.alpha < int(0.5 * image.maxval)).sum())  # as export: alpha < half
        lines.append(f"{'Transparent:':<14}{clear} pixels (empty cells)")
    text = image.text
    if text:
        encoding = text.get("encoding", "?")
        values = ""
        if "min" in text and "max" in text:
            values = f", values {_number(text['min'])} .. {_number(text['max'])}"
            if not encoding.startswith("grey"):
                values += " (colour-mapped: not read back as values)"
        lines.append(
            f"{'Written by:':<14}gridmap: layer '{text.get('layer', '?')}', {encoding}{values}"
        )
        position = ", ".join(_number(v) for v in text.get("position", "? ?").split())
        lines.append(
            f"{'Geometry:':<14}{_number(text.get('resolution', '?'))} m/px, centre "
            f"({position}), frame '{text.get('frame_id', '')}'"
        )
    else:
        lines.append(f"{'Geometry:':<14}none recorded: export needs --resolution, --min, --max")
    return "\n".join(lines)


def _number(text: str) -> str:
    try:
        return f"{float(text):.6g}"
    except ValueError:
        return text


def _format_time(stamp: int) -> str:
    seconds, nanoseconds = divmod(int(stamp), 1_000_000_000)
    try:
        when = dt.datetime.fromtimestamp(seconds, tz=dt.timezone.utc)
    except (OverflowError, OSError, ValueError):
        return f"{seconds}.{nanoseconds:09d} s"
    return f"{when:%Y-%m-%d %H:%M:%S}.{nanoseconds:09d} UTC ({seconds}.{nanoseconds:09d})"
