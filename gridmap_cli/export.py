"""``gridmap export LOG``: GridMap messages of a log (or an image) → PNG / bag / .npz."""

from __future__ import annotations

import contextlib
import logging
import math
import re
from collections.abc import Iterator, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import click

from gridmap.colors import is_color_layer
from gridmap.errors import ConfigError, LogReadError, OutputError

logger = logging.getLogger(__name__)

GRID_MAP_MSGTYPE = "grid_map_msgs/msg/GridMap"


@dataclass
class _Selection:
    """Which messages of the topic to export (indices into the topic's messages)."""

    indices: list[int]
    label: str

    @property
    def last(self) -> int:
        """The highest selected index (reading can stop after it)."""
        return max(self.indices)


@dataclass
class _Outputs:
    """The requested outputs and their settings, with the count of what was written."""

    png: Path | None
    png_mode: str
    colormap: str
    bag: Path | None
    storage: str
    occupancy_grid: bool
    pointcloud: bool
    foxglove_grid: bool
    npz: Path | None
    value_min: float | None
    value_max: float | None
    overwrite: bool
    written: dict[str, int] = field(default_factory=dict)  # output kind → files/messages

    @classmethod
    def from_options(cls, options: dict[str, Any]) -> _Outputs:
        """The output options of the command (each field is the option of the same name)."""
        names = [f.name for f in fields(cls) if f.name != "written"]
        return cls(**{name: options[name] for name in names})


def _parse_selection(
    index: int | None, every: bool, span: str | None, count: int, source: str = ""
) -> _Selection:
    """The selected message indices; ``source`` (log and topic) names where they are missing."""
    if (index is not None) + bool(every) + (span is not None) > 1:
        raise click.UsageError("give only one of --index, --all and --range")
    if every:
        return _Selection(list(range(count)), "all")
    if span is not None:
        match = re.fullmatch(r"\s*(-?\d*)\s*:\s*(-?\d*)\s*", span)
        if not match:
            raise click.UsageError(f"--range {span!r} is not A:B (e.g. 0:10, -5:, :3)")
        start = int(match[1]) if match[1] else None
        stop = int(match[2]) if match[2] else None
        indices = list(range(count))[slice(start, stop)]
        if not indices:
            raise ConfigError(
                f"{source}: --range {span} selects nothing: the topic has {_messages(count)} "
                f"(0..{count - 1})"
            )
        return _Selection(indices, f"range {span}")
    position = -1 if index is None else index
    if not -count <= position < count:
        raise ConfigError(
            f"{source}: --index {position} is out of range: the topic has {_messages(count)} "
            f"(use 0..{count - 1}, or -{count}..-1 from the end)"
        )
    label = "the last" if index is None else f"index {position}"
    return _Selection([position % count], label)


def _messages(count: int) -> str:
    """``"1 message"`` / ``"N messages"``."""
    return "1 message" if count == 1 else f"{count} messages"


def _safe_name(layer: str) -> str:
    """A layer name usable as a file name (runs of other characters → ``_``)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", layer).strip("_") or "layer"


def _png_paths(folder: Path, layers: Sequence[str], index: int | None) -> dict[str, Path]:
    """One file name per layer; layers whose safe names collide (``a/b``, ``a_b``) get ``-2``…"""
    suffix = "" if index is None else f"_{index:05d}"
    paths: dict[str, Path] = {}
    taken: set[str] = set()
    for layer in layers:
        stem, k = _safe_name(layer), 1
        name = stem
        while name.lower() in taken:  # also distinct on case-insensitive file systems
            k += 1
            name = f"{stem}-{k}"
        taken.add(name.lower())
        paths[layer] = folder / f"{name}{suffix}.png"
    return paths


def _choose_topic(reader: Any, topic: str | None) -> str:
    grid_topics = reader.topics_of_type(GRID_MAP_MSGTYPE)
    if topic is not None:
        if topic not in reader.topics and f"/{topic}" in reader.topics:
            topic = f"/{topic}"  # "elevation_map" for "/elevation_map", as ROS resolves it
        if topic not in reader.topics:
            known = ", ".join(grid_topics) or "none"
            raise LogReadError(f"{reader.name}: no topic {topic} (GridMap topics: {known})")
        if topic not in grid_topics:
            raise LogReadError(
                f"{reader.name}: topic {topic} is {reader.topics[topic].msgtype}, not a GridMap"
            )
        return topic
    if not grid_topics:
        unreadable = [n for n, i in reader.topics.items() if i.msgtype == GRID_MAP_MSGTYPE]
        if unreadable:
            name = unreadable[0]
            raise LogReadError(
                f"{reader.name}: GridMap topic {name} cannot be read: {reader.unreadable[name]}"
            )
        types = sorted({i.msgtype.rpartition("/")[2] for i in reader.topics.values()})
        hint = ""
        if reader.topics_of_type("sensor_msgs/msg/PointCloud2"):
            hint = "; `gridmap replay` builds elevation maps from its point clouds"
        raise LogReadError(
            f"{reader.name}: no grid_map_msgs/GridMap topic in the log "
            f"(it holds {', '.join(types) or 'no topics'}){hint}"
        )
    if len(grid_topics) > 1:
        raise LogReadError(
            f"{reader.name}: several GridMap topics ({', '.join(grid_topics)}); choose one "
            "with --topic"
        )
    return grid_topics[0]


def _select_layers(grid_map: Any, layers: Sequence[str], source: str) -> Any:
    if not layers:
        return grid_map
    missing = [name for name in layers if name not in grid_map.layers]
    if missing:
        raise ConfigError(
            f"{source}: no layer {', '.join(missing)} (layers: {', '.join(grid_map.layers)})"
        )
    subset = grid_map.copy()
    for name in grid_map.layers:
        if name not in layers:
            subset.erase(name)
    return subset


def _load_filters(path: Path | None) -> Any:
    if path is None:
        return None
    from gridmap.filters import FilterChain

    return FilterChain.from_yaml(path)


def _main_layer(grid_map: Any) -> str:
    if "elevation" in grid_map.layers:
        return "elevation"
    if not grid_map.layers:
        raise ConfigError("the grid map has no layers to convert")
    return grid_map.layers[0]


class _Exporter:
    """Writes each selected map to the requested outputs."""

    def __init__(self, outputs: _Outputs, topic: str, stack: ExitStack, latched: bool = False):
        self.out = outputs
        self.topic = topic
        self.latched = latched  # as the input topic: latched / transient-local stays so
        self.bag = None
        self.maps: list[Any] = []
        self.png_files: dict[int | None, dict[str, Path]] = {}
        self.created: list[Path] = []  # PNG files and folders this run made, newest last
        stack.push(self._exit)  # runs after the bag is closed, and sees its errors too
        if outputs.bag is not None:
            from gridmap.io.typestore import get_typestore
            from gridmap.io.writer import BagWriter, ros_version_for_path

            version = ros_version_for_path(outputs.bag)
            self.bag = stack.enter_context(
                BagWriter(
                    outputs.bag,
                    storage=outputs.storage,
                    overwrite=outputs.overwrite,
                    typestore=get_typestore(version),
                )
            )

    def plan_png(self, layers: Sequence[str], indices: Sequence[int | None]) -> None:
        """Fix (and check) every PNG path before anything is written."""
        if self.out.png is None:
            return
        from gridmap.io.writer import check_output

        if self.out.png.exists() and not self.out.png.is_dir():
            raise OutputError(f"{self.out.png} exists and is not a folder")
        for index in indices:
            self.png_files[index] = _png_paths(self.out.png, layers, index)
            for path in self.png_files[index].values():
                check_output(path, self.out.overwrite)
        self._make_folder(self.out.png)

    def _make_folder(self, folder: Path) -> None:
        """Create the PNG folder and its parents, remembering the new ones for rollback."""
        from gridmap.io.writer import folder_problem

        missing = [p for p in (folder, *folder.parents) if not p.exists()]
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            reason = folder_problem(folder, error)
            raise OutputError(f"{folder}: cannot create the PNG folder ({reason})") from None
        self.created.extend(reversed(missing))

    def _exit(self, exc_type: type[BaseException] | None, *_: object) -> bool:
        # a failed export leaves no PNGs behind; an interrupted one keeps its complete files
        if exc_type is not None and not issubclass(exc_type, KeyboardInterrupt):
            self.rollback()
        return False

    def rollback(self) -> None:
        """Remove the PNG files and folders this run created (after a failure)."""
        for path in reversed(self.created):
            with contextlib.suppress(OSError):
                path.rmdir() if path.is_dir() else path.unlink()
        self.created = []

    def export(self, grid_map: Any, log_time: int, index: int | None) -> None:
        from gridmap.io.conversions import to_foxglove_grid, to_occupancy_grid, to_point_cloud
        from gridmap.io.grid_map_msg import grid_map_to_message
        from gridmap.io.images import save_layer_png

        if self.out.png is not None:
            for layer, path in self.png_files[index].items():
                existed = path.exists()
                save_layer_png(
                    grid_map,
                    layer,
                    path,
                    mode="rgb" if is_color_layer(layer) else self.out.png_mode,
                    lower=self.out.value_min,
                    upper=self.out.value_max,
                    colormap=self.out.colormap,
                    overwrite=self.out.overwrite,
                )
                if not existed:
                    self.created.append(path)
                self._count("png")
        if self.bag is not None:
            store = self.bag.typestore
            stamp = max(int(log_time), 0)
            self._write(self.topic, GRID_MAP_MSGTYPE, stamp, grid_map_to_message(grid_map, store))
            main = _main_layer(grid_map) if grid_map.layers else None
            if self.out.occupancy_grid and main:
                msg = to_occupancy_grid(
                    grid_map, main, store, self.out.value_min, self.out.value_max
                )
                self._write(f"{self.topic}/occupancy_grid", msg.__msgtype__, stamp, msg)
            if self.out.pointcloud and main:
                msg = to_point_cloud(grid_map, main, store)
                self._write(f"{self.topic}/point_cloud", msg.__msgtype__, stamp, msg)
            if self.out.foxglove_grid:
                msg = to_foxglove_grid(grid_map, store)
                self._write(f"{self.topic}/foxglove_grid", msg.__msgtype__, stamp, msg)
        if self.out.npz is not None:
            self.maps.append(grid_map)

    def _write(self, topic: str, msgtype: str, stamp: int, msg: Any) -> None:
        assert self.bag is not None
        self.bag.add_topic(topic, msgtype, latched=self.latched)
        self.bag.write(topic, stamp, msg)
        self._count("bag")

    def _count(self, key: str) -> None:
        self.out.written[key] = self.out.written.get(key, 0) + 1

    def finish(self) -> None:
        if self.out.npz is not None and self.maps:
            from gridmap.io.npz import save_npz

            save_npz(self.maps, self.out.npz, overwrite=self.out.overwrite)
            self._count("npz")


def _check_not_inputs(outputs: _Outputs, inputs: Sequence[Path]) -> None:
    """Refuse an output that would replace a file being read (a --bag folder around one too)."""
    from gridmap.io.writer import check_output

    for flag, path in (("--bag", outputs.bag), ("--npz", outputs.npz), ("--png", outputs.png)):
        if path is not None:
            # PNGs are added to an existing folder, so a --png folder around the input is fine
            check_output(
                path, overwrite=True, inputs=inputs, option=flag, replaces_folder=flag != "--png"
            )


def _check_outputs_free(outputs: _Outputs) -> None:
    from gridmap.io.writer import check_output

    for path in (outputs.bag, outputs.npz):
        if path is not None:
            check_output(path, outputs.overwrite)


def _log_maps(reader: Any, topic: str, selection: _Selection) -> Iterator[tuple[int, int, Any]]:
    """(index, log time, GridMap) of the selected messages, streamed."""
    from gridmap.io.grid_map_msg import message_to_grid_map

    wanted = set(selection.indices)
    found = 0
    for k, message in enumerate(reader.messages(topic)):
        if k in wanted:
            source = f"{reader.name} {topic} message {k}"
            yield k, message.log_time, message_to_grid_map(message.msg, source=source)
            found += 1
        if k >= selection.last:
            break
    if found < len(wanted):
        raise LogReadError(
            f"{reader.name}: {topic} has fewer readable messages than its index says "
            f"({found} of {len(wanted)} selected could be read)"
        )


def _export_log(
    paths: Sequence[Path],
    options: dict[str, Any],
    outputs: _Outputs,
    chain: Any,
) -> str:
    from gridmap.io.reader import open_log

    with open_log(paths, options["msg_path"]) as reader:
        topic = _choose_topic(reader, options["topic"])
        count = reader.topics[topic].count
        if count == 0:
            raise LogReadError(f"{reader.name}: topic {topic} has no messages")
        selection = _parse_selection(
            options["index"], options["every"], options["span"], count, f"{reader.name} {topic}"
        )
        _check_outputs_free(outputs)
        with ExitStack() as stack:
            latched = reader.topics[topic].latched
            exporter = _Exporter(outputs, options["out_topic"] or topic, stack, latched)
            single = len(selection.indices) == 1
            planned = False
            for k, log_time, decoded in _log_maps(reader, topic, selection):
                grid_map = _process(decoded, chain, options["layer"], f"{reader.name} {topic}")
                if not planned:  # all PNG names are known (and checked) before the first write
                    exporter.plan_png(grid_map.layers, [None] if single else selection.indices)
                    planned = True
                exporter.export(grid_map, log_time, None if single else k)
            exporter.finish()
        chosen = len(selection.indices)
        return f"{reader.name} {topic} ({chosen} of {_messages(count)}: {selection.label})"


def _process(grid_map: Any, chain: Any, layers: Sequence[str], source: str) -> Any:
    if chain is not None:
        grid_map = chain.update(grid_map)
    return _select_layers(grid_map, layers, source)


def _export_image(path: Path, options: dict[str, Any], outputs: _Outputs, chain: Any) -> str:
    from gridmap.io.images import grid_map_from_image

    if options["index"] is not None or options["every"] or options["span"] is not None:
        raise click.UsageError("--index, --all and --range apply to logs, not images")
    layer_names = list(options["layer"])
    try:
        grid_map = grid_map_from_image(
            path,
            options["resolution"],
            options["value_min"],
            options["value_max"],
            options["position"],
            layer=layer_names[0] if layer_names else None,
            color_layer="color" if options["color"] else None,
            frame_id=options["frame_id"],
        )
    except ValueError as error:
        raise ConfigError(str(error)) from None
    outputs.value_min = outputs.value_max = None  # the range was the image's height range
    _check_outputs_free(outputs)
    grid_map = _process(grid_map, chain, (), str(path))
    with ExitStack() as stack:
        # one static map: latched, as grid_map's image_to_gridmap demo publishes it
        exporter = _Exporter(outputs, options["out_topic"] or "/grid_map", stack, latched=True)
        exporter.plan_png(grid_map.layers, [None])
        exporter.export(grid_map, grid_map.timestamp, None)
        exporter.finish()
    size = grid_map.size
    return f"{path} ({size[0]}x{size[1]} cells at {grid_map.resolution:g} m)"


@click.command(short_help="GridMap messages of a log (or an image) to PNG, a bag or .npz.")
@click.argument("log", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--topic", help="GridMap topic to export (needed when the log has several).")
@click.option(
    "--layer",
    "layer",
    multiple=True,
    help="Layer to export (repeatable; default all). For an image: the layer's name.",
)
@click.option("--index", type=int, default=None, help="Message to export (0-based, -1 = last).")
@click.option("--all", "every", is_flag=True, help="Export every message of the topic.")
@click.option(
    "--range", "span", metavar="A:B", help="Messages A (incl.) to B (excl.), as in Python."
)
@click.option("--png", type=click.Path(path_type=Path), help="Folder for one PNG per layer.")
@click.option(
    "--png-mode",
    type=click.Choice(["grey16", "grey8", "color"]),
    default="grey16",
    show_default=True,
    help="PNG kind: 16/8-bit grey with the value range recorded, or colour-mapped RGBA.",
)
@click.option(
    "--colormap",
    type=click.Choice(["viridis", "turbo"]),
    default="viridis",
    show_default=True,
    help="Colour map for --png-mode color.",
)
@click.option(
    "--bag",
    type=click.Path(path_type=Path),
    help="Output bag: .bag → ROS 1; a folder, .mcap or .db3 → ROS 2.",
)
@click.option(
    "--storage",
    type=click.Choice(["mcap", "sqlite3"]),
    default="mcap",
    show_default=True,
    help="ROS 2 storage of --bag (a .mcap/.db3 name decides it).",
)
@click.option("--out-topic", help="GridMap topic in --bag (default: the input topic / /grid_map).")
@click.option("--occupancy-grid", is_flag=True, help="Add nav_msgs/OccupancyGrid to --bag.")
@click.option("--pointcloud", is_flag=True, help="Add sensor_msgs/PointCloud2 to --bag.")
@click.option("--foxglove-grid", is_flag=True, help="Add foxglove_msgs/Grid to --bag.")
@click.option("--npz", type=click.Path(path_type=Path), help="NumPy archive of layers + geometry.")
@click.option(
    "--min",
    "value_min",
    type=float,
    help="Log input: value of black / occupancy 0 (below --max; default the layer's minimum). "
    "Image input: height of black.",
)
@click.option(
    "--max",
    "value_max",
    type=float,
    help="Log input: value of white / occupancy 100 (default the layer's maximum). "
    "Image input: height of white.",
)
@click.option(
    "--resolution", type=click.FloatRange(min=0, min_open=True), help="Image input: m/px."
)
@click.option(
    "--position",
    nargs=2,
    type=float,
    default=None,
    metavar="X Y",
    help="Image input: map centre X Y [m] (default 0 0).",
)
@click.option("--frame-id", default=None, help="Image input: frame of the map (default map).")
@click.option("--color", is_flag=True, help="Image input: add a 'color' layer from the image.")
@click.option(
    "--filters",
    "filters_file",
    type=click.Path(path_type=Path),
    help="grid_map_filters chain (YAML) applied to each map before export.",
)
@click.option(
    "--msg-path",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Extra .msg/.idl definitions (repeatable).",
)
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
def export(log: tuple[Path, ...], **options: Any) -> None:
    """Export GridMap messages of LOG (default: the last) as PNG, a bag or .npz.

    LOG is a ROS 1 .bag, a ROS 2 bag folder or a .mcap/.db3 file; or an image (PNG…), which
    becomes a GridMap (needs --resolution, --min and --max unless the PNG was written by
    gridmap). --bag writes the other ROS version (or the same) by its name.

    \b
    Examples:
      gridmap export run.bag --png maps/                the last map, one PNG per layer
      gridmap export run.bag --all --bag run_ros2       every map into a ROS 2 bag (MCAP)
      gridmap export run_ros2 --range -10: --npz m.npz  the last 10 maps as NumPy arrays
      gridmap export terrain.png --resolution 0.03 --min 0 --max 1 --bag terrain.bag
    """
    outputs = _Outputs.from_options(options)
    if outputs.png is None and outputs.bag is None and outputs.npz is None:
        raise click.UsageError("nothing to export: give --png DIR, --bag PATH and/or --npz PATH")
    extras = outputs.occupancy_grid or outputs.pointcloud or outputs.foxglove_grid
    if extras and outputs.bag is None:
        raise click.UsageError("--occupancy-grid, --pointcloud and --foxglove-grid need --bag")
    from gridmap.io.images import IMAGE_SUFFIXES

    is_image = len(log) == 1 and log[0].suffix.lower() in IMAGE_SUFFIXES
    _check_numbers(options, is_image)
    _check_not_inputs(outputs, log)
    if options["out_topic"] is not None:
        options["out_topic"] = _topic_name(options["out_topic"])
    chain = _load_filters(options["filters_file"])
    try:
        if is_image:
            what = _export_image(log[0], options, outputs, chain)
        else:
            what = _export_log(list(log), options, outputs, chain)
    except KeyError as error:
        raise ConfigError(f"no layer {error}") from None
    _report(what, outputs)


def _check_numbers(options: dict[str, Any], is_image: bool) -> None:
    """Reject NaN / infinite numbers and a --min/--max range that would give a blank picture."""
    for name in ("value_min", "value_max", "resolution"):
        value = options.get(name)
        if value is not None and not math.isfinite(value):
            flag = "--" + name.removeprefix("value_")
            raise click.UsageError(f"{flag} {value} is not a finite number")
    low, high = options.get("value_min"), options.get("value_max")
    if not is_image and low is not None and high is not None and not low < high:
        # for an image --min > --max inverts the heights (as grid_map allows); for a map's
        # grey levels it would map every value to black
        raise click.UsageError(f"--min {low:g} must be below --max {high:g}")
    if is_image and len(options.get("layer") or ()) > 1:
        raise click.UsageError("an image gives one layer: give --layer once (its name)")


_TOPIC = re.compile(r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*")


def _topic_name(name: str) -> str:
    """A valid ROS topic name (absolute), or a usage error saying what is wrong with it."""
    if not _TOPIC.fullmatch(name):
        raise click.UsageError(
            f"--out-topic {name!r} is not a ROS topic name (letters, digits and _ in "
            "/-separated parts, each not starting with a digit)"
        )
    return name if name.startswith("/") else "/" + name


def _report(what: str, outputs: _Outputs) -> None:
    click.echo(f"exported {what}")
    if outputs.png is not None:
        click.echo(f"  {outputs.written.get('png', 0)} PNG files in {outputs.png}")
    if outputs.bag is not None:
        click.echo(f"  {outputs.written.get('bag', 0)} messages in {outputs.bag}")
    if outputs.npz is not None:
        click.echo(f"  {outputs.npz}")
