"""``gridmap view LOG``: GridMap messages in a log → a Rerun recording, as grid_map_visualization.

The visualizations come from a grid_map_visualization YAML (``--config``; ROS 1 or ROS 2 form);
without one the map is shown as a height-field mesh with its border. Each layer is also logged
as a 2-D image unless ``--no-images``. Time is the log's own: the
messages' header stamps on the ``log_time`` timeline.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TypeVar

import click

from gridmap.errors import ConfigError, LogReadError, MessageConversionError, OutputError

logger = logging.getLogger(__name__)

GRID_MAP_MSGTYPE = "grid_map_msgs/msg/GridMap"
T = TypeVar("T")


def entity_for_topic(topic: str) -> str:
    """``/elevation_mapping/elevation_map`` → ``world/elevation_mapping/elevation_map``."""
    parts = [part for part in topic.split("/") if part]
    return "/".join(["world", *parts]) if parts else "world/grid_map"


def _pick_topic(reader: object, topic: str | None, config_topic: str | None, log: Path) -> str:
    topics = reader.topics_of_type(GRID_MAP_MSGTYPE)  # type: ignore[attr-defined]
    if topic is not None:
        if topic not in topics:
            raise LogReadError(
                f"{log}: topic {topic} holds no GridMap messages "
                f"(GridMap topics: {', '.join(topics) or 'none'})"
            )
        return topic
    if not topics:
        raise LogReadError(f"{log}: no grid_map_msgs/GridMap messages in the log")
    if config_topic in topics:
        return config_topic  # type: ignore[return-value]
    if len(topics) > 1:
        raise LogReadError(
            f"{log}: several GridMap topics ({', '.join(topics)}); choose one with --topic"
        )
    return topics[0]


def _numbered(items: Iterable[T]) -> Iterator[tuple[int, T, bool]]:
    """(index, item, is_last) for a stream, looking one item ahead."""
    iterator = iter(items)
    try:
        current = next(iterator)
    except StopIteration:
        return
    index = 0
    for following in iterator:
        yield index, current, False
        current, index = following, index + 1
    yield index, current, True


def _sampled_maps(
    reader: object, topic: str, every: int, source: str
) -> Iterator[tuple[int, object | None]]:
    """(stamp, GridMap) of every ``every``-th message on ``topic`` and of the last one; the map
    is None (and a warning logged) where the message cannot be converted."""
    from gridmap.io.grid_map_msg import message_to_grid_map

    messages = reader.messages(topic)  # type: ignore[attr-defined]
    for number, message, is_last in _numbered(messages):
        if number % every and not is_last:
            continue
        try:
            grid_map = message_to_grid_map(message.msg, source=source)
        except MessageConversionError as error:
            logger.warning("skipped a message: %s", error)
            grid_map = None
        yield message.stamp, grid_map


@click.command(short_help="GridMap messages of LOG into a Rerun recording.")
@click.argument("log", type=click.Path(path_type=Path))
@click.option(
    "--config",
    "config_path",
    type=click.Path(path_type=Path),
    default=None,
    help="grid_map_visualization YAML (grid_map_visualizations: [{name, type, params}]).",
)
@click.option(
    "--rrd",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Recording to write.",
)
@click.option("--topic", default=None, help="GridMap topic (default: the only one in the log).")
@click.option(
    "--height-layer",
    default="elevation",
    show_default=True,
    help="Layer for the default height-field mesh (without --config).",
)
@click.option("--images/--no-images", default=True, show_default=True, help="Layers as 2-D images.")
@click.option(
    "--every",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Record every N-th message (the last one always).",
)
@click.option("--overwrite", is_flag=True, help="Replace an existing recording.")
def view(
    *,
    log: Path,
    config_path: Path | None,
    rrd: Path,
    topic: str | None,
    height_layer: str,
    images: bool,
    every: int,
    overwrite: bool,
) -> None:
    """Turn the GridMap messages in LOG into a Rerun recording (grid_map_visualization types)."""
    from gridmap.io.reader import open_log
    from gridmap.viz import (
        close_recording,
        layer_entity,
        log_layer_image,
        new_recording,
        replay_blueprint,
        set_time,
    )
    from gridmap.viz.visualizations import (
        default_visualization_config,
        load_visualization_config,
    )

    config = (
        load_visualization_config(config_path)
        if config_path is not None
        else default_visualization_config(height_layer)
    )
    if rrd.exists() and not overwrite:
        raise OutputError(f"{rrd}: exists; pass --overwrite to replace it")
    if not rrd.parent.is_dir():
        raise OutputError(f"{rrd}: folder {rrd.parent} does not exist")
    part = rrd.with_suffix(".rrd.part")  # renamed to rrd once complete
    with open_log(log) as reader:
        chosen = _pick_topic(reader, topic, config.grid_map_topic, log)
        entity = entity_for_topic(chosen)
        count = skipped = 0
        rec = None
        try:
            for stamp, grid_map in _sampled_maps(reader, chosen, every, f"{log} {chosen}"):
                if grid_map is None:
                    skipped += 1
                    continue
                config.check(grid_map)  # a layer the map lacks: the first map fails before writing
                if rec is None:
                    blueprint = replay_blueprint(
                        map_paths=[entity],
                        layers=grid_map.layers if images else [],
                        stats_path=None,
                    )
                    rec = new_recording("gridmap_view", part, blueprint)
                set_time(rec, stamp)  # the header stamp (log time without a header)
                config.visualize(rec, entity, grid_map)
                if images:
                    for layer in grid_map.layers:
                        log_layer_image(rec, layer_entity(entity, layer), grid_map, layer)
                count += 1
        except LogReadError as error:
            if rec is None:
                raise
            # a corrupt message mid-log: keep what was read before it
            logger.warning("stopped reading %s: %s", log, error)
            click.echo(f"warning: stopped at a broken message: {error}", err=True)
        except BaseException as error:
            if rec is not None:
                close_recording(rec)
                part.unlink(missing_ok=True)
            if isinstance(error, ConfigError):
                if config_path is None:  # the default view: only --height-layer can be wrong
                    raise ConfigError(
                        f"{log} {chosen}: {error}; choose one with --height-layer"
                    ) from None
                raise ConfigError(f"{config_path}: {error}") from None
            raise
        if rec is None:
            raise LogReadError(
                f"{log}: none of the {skipped} GridMap messages on {chosen} could be read"
            )
        close_recording(rec)
        part.replace(rrd)
    names = ", ".join(f"{v.name} ({v.type_name})" for v in config.visualizations)
    click.echo(f"{count} GridMap message(s) from {chosen} → {rrd}")
    click.echo(f"  entity {entity}: {names}" + (", layer images" if images else ""))
    if skipped:
        click.echo(f"  skipped {skipped} unreadable message(s)")
