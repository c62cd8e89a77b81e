"""Logging grid maps, point clouds, poses, transforms and scalars to a Rerun recording.

Every function takes an explicit :class:`rerun.RecordingStream` (no global recording), so one
program can write several recordings. Time is set by the caller with :func:`set_time` before
logging; everything logged afterwards lands at that time.

Entity layout used by the demos and replay (see docs/visualization.md)::

    world                       static: right-handed, z up
    world/<map>/mesh            Mesh3D height field, vertex colours from a colour map
    world/<map>/region          LineStrips3D map border
    world/<map>/layers/<layer>  Image (RGBA, colour-mapped layer, NaN transparent)
    world/<map>                 AnyValues: frame_id, resolution, size, length, position, layers
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from gridmap.colors import is_color_layer, unpack_rgb
from gridmap.viz.colormaps import apply_colormap, robust_range
from gridmap.viz.geometry import (
    check_layer,
    height_field_mesh,
    map_border,
    unwrapped_cell_centres,
    unwrapped_layer,
)

logger = logging.getLogger(__name__)

#: Layers whose floats hold packed 0xRRGGBB colours rather than values.

DEFAULT_TIMELINE = "log_time"


def new_recording(
    application_id: str = "gridmap",
    path: str | Path | None = None,
    blueprint: Any = None,
    recording_id: str | None = None,
) -> rr.RecordingStream:
    """A new recording stream, saved to ``path`` when given (with ``blueprint`` as its default).

    The ``world`` entity is declared right-handed with z up, as in ROS. Rerun's automatic
    ``log_time``/``log_tick`` timelines are off, so call :func:`set_time` before logging
    anything that changes: a row logged before any time is *static* and hides later rows.
    """
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    # Rerun stamps every row with its own wall-clock "log_time" and "log_tick", which would
    # overwrite the log's "log_time" timeline set by set_time(); the log's time is what matters.
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    if path is not None:
        rec.save(str(path), default_blueprint=blueprint)
    elif blueprint is not None:
        rec.send_blueprint(blueprint)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    return rec


def close_recording(rec: rr.RecordingStream) -> None:
    """Flush and close the recording's sink so the file is complete on disk."""
    rec.flush()
    disconnect = getattr(rec, "disconnect", None)
    if disconnect is not None:
        disconnect()


def set_time(
    rec: rr.RecordingStream,
    stamp_ns: int,
    timeline: str = DEFAULT_TIMELINE,
    kind: str = "timestamp",
) -> None:
    """Set the time of what follows: ``stamp_ns`` as a timestamp (ns since epoch) or duration.

    Rerun's automatic wall-clock ``log_time`` is switched off on ``rec`` when ``timeline`` is
    ``log_time``, since it would otherwise replace the value set here.
    """
    if timeline == "log_time":
        rec.set_log_time_enabled(False)
    if kind == "timestamp":
        rec.set_time(timeline, timestamp=np.datetime64(int(stamp_ns), "ns"))
    elif kind == "duration":
        rec.set_time(timeline, duration=np.timedelta64(int(stamp_ns), "ns"))
    elif kind == "sequence":
        rec.set_time(timeline, sequence=int(stamp_ns))
    else:
        raise ValueError(f"unknown time kind {kind!r}; choose timestamp, duration or sequence")


def layer_colors(
    values: np.ndarray,
    layer: str,
    colormap: str = "turbo",
    value_range: tuple[float, float] | None = None,
) -> np.ndarray:
    """RGBA uint8 for a layer's values: unpacked for colour layers, colour-mapped otherwise."""
    if is_color_layer(layer):
        rgba = np.empty((*values.shape, 4), dtype=np.uint8)
        rgba[..., :3] = unpack_rgb(values)
        rgba[..., 3] = np.where(np.isfinite(values), 255, 0)
        return rgba
    return apply_colormap(values, colormap, value_range)


def layer_entity(entity_path: str, layer: str) -> str:
    """Entity of a layer's image: ``{entity_path}/layers/{layer}`` (layer name escaped)."""
    return f"{entity_path}/layers/{rr.escape_entity_path_part(layer)}"


def log_grid_map(  # noqa: PLR0917 - the signature replay relies on
    rec: rr.RecordingStream,
    entity_path: str,
    grid_map: Any,
    height_layer: str = "elevation",
    color_layer: str | None = None,
    colormap: str = "turbo",
    *,
    value_range: tuple[float, float] | None = None,
    layers: Iterable[str] | None = None,
    layer_ranges: Mapping[str, tuple[float, float]] | None = None,
    mesh: bool = True,
    images: bool = True,
    region: bool = True,
) -> int:
    """Log a grid map as a height-field mesh, its border and each layer as a 2-D image.

    ``height_layer`` gives z; ``color_layer`` (default: the height layer) colours the vertices
    through ``colormap`` over ``value_range`` (default: the 1st–99th percentile of the layer's
    finite values, so outliers do not flatten the colours) — or directly when it is a packed
    colour layer such as ``color``. ``layers`` selects the layers logged as images at
    ``{entity_path}/layers/{layer}`` (default: all), ``layer_ranges`` fixes their colour-map
    ranges. Cells whose height is NaN are left out of the mesh. Returns the mesh's vertex count.
    A layer the map lacks raises :class:`~gridmap.errors.ConfigError` naming the map's layers.
    """
    check_layer(grid_map, height_layer, "height layer")
    color_layer = height_layer if color_layer is None else color_layer
    check_layer(grid_map, color_layer, "colour layer")
    image_layers = list(grid_map.layers if layers is None else layers)
    for layer in image_layers:
        check_layer(grid_map, layer)

    rec.log(entity_path, _geometry_values(grid_map))
    # One colour range per layer, shared by the mesh and the layer's image.
    ranges = dict(layer_ranges or {})
    if value_range is not None:
        ranges.setdefault(color_layer, value_range)
    for layer in {*image_layers, color_layer} if images else {color_layer}:
        if layer not in ranges and not is_color_layer(layer):
            ranges[layer] = robust_range(unwrapped_layer(grid_map, layer))
    n_vertices = 0
    if mesh:
        n_vertices = log_height_field(
            rec,
            f"{entity_path}/mesh",
            grid_map,
            height_layer,
            color_layer,
            colormap,
            value_range=ranges.get(color_layer),
        )
    if region:
        rec.log(
            f"{entity_path}/region",
            rr.LineStrips3D(
                [map_border(grid_map)],
                radii=0.1 * float(grid_map.resolution),
                colors=[(200, 200, 200, 255)],
            ),
        )
    if images:
        for layer in image_layers:
            log_layer_image(
                rec,
                layer_entity(entity_path, layer),
                grid_map,
                layer,
                colormap,
                value_range=ranges.get(layer),
            )
    return n_vertices


def _geometry_values(grid_map: Any) -> rr.AnyValues:
    # numpy arrays and lists: rerun converts Python scalars about 20× slower
    return rr.AnyValues(
        frame_id=[str(getattr(grid_map, "frame_id", ""))],
        resolution=np.array([float(grid_map.resolution)]),
        size=np.asarray(grid_map.size, dtype=np.int64),
        length=np.asarray(grid_map.length, dtype=np.float64),
        position=np.asarray(grid_map.position, dtype=np.float64),
        layers=list(grid_map.layers),
    )


def log_height_field(  # noqa: PLR0917 - same order as log_grid_map
    rec: rr.RecordingStream,
    entity_path: str,
    grid_map: Any,
    height_layer: str = "elevation",
    color_layer: str | None = None,
    colormap: str = "turbo",
    *,
    value_range: tuple[float, float] | None = None,
) -> int:
    """Log the height layer as an rr.Mesh3D (NaN cells left out); returns the vertex count.

    With no valid cell the entity is cleared instead.
    """
    heights = unwrapped_layer(grid_map, height_layer)
    x, y = unwrapped_cell_centres(grid_map)
    mesh = height_field_mesh(heights, x, y, float(grid_map.resolution))
    if len(mesh.triangles) == 0:
        rec.log(entity_path, rr.Clear(recursive=False))
        return 0
    color_layer = height_layer if color_layer is None else color_layer
    color_layer_values = unwrapped_layer(grid_map, color_layer)
    if value_range is None and not is_color_layer(color_layer):
        value_range = robust_range(color_layer_values)
    color_values = color_layer_values[mesh.cells[:, 0], mesh.cells[:, 1]]
    colors = layer_colors(color_values, color_layer, colormap, value_range)
    colors[colors[:, 3] == 0] = (128, 128, 128, 255)  # height known, colour unknown: grey
    rec.log(
        entity_path,
        rr.Mesh3D(
            vertex_positions=mesh.vertices,
            triangle_indices=mesh.triangles,
            vertex_normals=mesh.normals,
            vertex_colors=colors,
        ),
    )
    return len(mesh.vertices)


def log_layer_image(
    rec: rr.RecordingStream,
    entity_path: str,
    grid_map: Any,
    layer: str,
    colormap: str = "turbo",
    *,
    value_range: tuple[float, float] | None = None,
) -> None:
    """Log one layer as an RGBA rr.Image, top-down with +x up and +y left (ROS convention).

    Pixel (row, col) is the cell at unwrapped index (row, col); NaN cells are transparent.
    The colour-map range (default: 1st–99th percentile of the finite values) is logged next to
    it as AnyValues (``value_min``/``value_max``).
    """
    values = unwrapped_layer(grid_map, layer)
    low, high = robust_range(values) if value_range is None else value_range
    rgba = layer_colors(values, layer, colormap, (low, high))
    rec.log(
        entity_path,
        rr.Image(rgba),
        rr.AnyValues(value_min=np.array([low]), value_max=np.array([high])),
    )


def log_point_cloud(
    rec: rr.RecordingStream,
    entity_path: str,
    xyz: np.ndarray,
    colors: np.ndarray | None = None,
    max_points: int = 100_000,
    *,
    radius: float = 0.01,
    colormap: str = "turbo",
    value_range: tuple[float, float] | None = None,
) -> int:
    """Log points as rr.Points3D, dropping non-finite points and decimating to ``max_points``.

    ``colors``: RGB(A) uint8 (N, 3|4), floats in [0, 1] (N, 3|4), packed RGB floats (N,), or
    None to colour by height (z) through ``colormap``. Decimation keeps evenly spaced points
    (deterministic). Returns the number of points logged.
    """
    xyz = np.asarray(xyz, dtype=np.float32).reshape(-1, 3)
    # column by column: an axis-1 reduction over 3 values is ten times slower
    keep = np.isfinite(xyz[:, 0]) & np.isfinite(xyz[:, 1]) & np.isfinite(xyz[:, 2])
    if max_points > 0 and int(keep.sum()) > max_points:
        kept = np.flatnonzero(keep)
        keep = np.zeros_like(keep)
        keep[kept[np.linspace(0, len(kept) - 1, max_points).astype(np.int64)]] = True
    points = xyz[keep]
    if colors is None:
        z_range = robust_range(points[:, 2]) if value_range is None else value_range
        rgba = apply_colormap(points[:, 2], colormap, z_range)
    else:
        rgba = _as_rgba(np.asarray(colors), len(xyz))[keep]
    rec.log(entity_path, rr.Points3D(points, colors=rgba, radii=radius))
    return len(points)


def _as_rgba(colors: np.ndarray, n: int) -> np.ndarray:
    """RGBA uint8 (n, 4) from packed floats (n,), or RGB(A) as uint8 or 0..1 floats (n, 3|4)."""
    if colors.ndim == 1:
        if len(colors) != n:
            raise ValueError(f"got {len(colors)} packed colours for {n} points")
        colors = unpack_rgb(colors)
    else:
        if colors.shape[0] != n or colors.shape[1] not in (3, 4):
            raise ValueError(f"colours must be (N, 3) or (N, 4) for N={n}, got {colors.shape}")
        if np.issubdtype(colors.dtype, np.floating):
            colors = np.round(np.clip(colors, 0.0, 1.0) * 255.0)
        colors = colors.astype(np.uint8)
    if colors.shape[1] == 3:  # opaque
        colors = np.concatenate([colors, np.full((n, 1), 255, np.uint8)], axis=1)
    return colors


def _split_transform(transform_4x4: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    transform = np.asarray(transform_4x4, dtype=np.float64)
    if transform.shape != (4, 4):
        raise ValueError(f"a transform must be 4x4, got shape {transform.shape}")
    return transform[:3, 3], transform[:3, :3]


def log_transform(
    rec: rr.RecordingStream,
    entity_path: str,
    transform_4x4: np.ndarray,
    *,
    parent_frame: str | None = None,
    child_frame: str | None = None,
    static: bool = False,
) -> None:
    """Log a rigid transform (child → parent, i.e. the child's pose in the parent) as
    rr.Transform3D at ``entity_path``; entities below it are drawn in the child frame.

    ``parent_frame``/``child_frame`` (TF names) are attached as AnyValues ``tf_parent_frame`` /
    ``tf_child_frame``. They are deliberately not Transform3D's own frame fields: in Rerun 0.41
    those switch the entity to named-frame resolution, and the entity-path hierarchy the rest
    of the recording relies on would no longer place the entities below.
    """
    translation, rotation = _split_transform(transform_4x4)
    extra: list[Any] = []
    names = {"tf_parent_frame": parent_frame, "tf_child_frame": child_frame}
    names = {key: [value] for key, value in names.items() if value is not None}
    if names:
        extra.append(rr.AnyValues(**names))
    rec.log(
        entity_path,
        rr.Transform3D(translation=translation, mat3x3=rotation),
        *extra,
        static=static,
    )


def log_pose(
    rec: rr.RecordingStream,
    entity_path: str,
    transform_4x4: np.ndarray,
    *,
    axis_length: float = 0.3,
    body_size: tuple[float, float, float] | None = (0.6, 0.4, 0.2),
    decorate: bool = True,
) -> None:
    """Log a robot pose: a transform at ``entity_path`` with axes, and a box for the body.

    The axes and the box do not change with the pose: they are logged as static data, and a
    caller logging a pose per frame passes ``decorate=False`` after the first one.
    """
    translation, rotation = _split_transform(transform_4x4)
    rec.log(entity_path, rr.Transform3D(translation=translation, mat3x3=rotation))
    if not decorate:
        return
    rec.log(entity_path, rr.TransformAxes3D(axis_length), static=True)
    if body_size is not None:
        rec.log(
            f"{entity_path}/body",
            rr.Boxes3D(half_sizes=[0.5 * np.asarray(body_size)], colors=[(230, 160, 40, 255)]),
            static=True,
        )


def log_trajectory(
    rec: rr.RecordingStream,
    entity_path: str,
    positions: np.ndarray,
    *,
    color: tuple[int, int, int, int] = (255, 200, 0, 255),
    radius: float = 0.01,
) -> None:
    """Log a path through ``positions`` (N, 3) as one rr.LineStrips3D strip."""
    positions = np.asarray(positions, dtype=np.float32).reshape(-1, 3)
    if len(positions) < 2:
        return
    rec.log(entity_path, rr.LineStrips3D([positions], colors=[color], radii=radius))


def log_scalars(
    rec: rr.RecordingStream, scalars: Mapping[str, float], prefix: str = "stats"
) -> None:
    """Log each named value as rr.Scalars at ``{prefix}/{name}`` (a time-series plot)."""
    for name, value in scalars.items():
        rec.log(f"{prefix}/{name}" if prefix else name, rr.Scalars([float(value)]))


def log_series_style(
    rec: rr.RecordingStream,
    entity_path: str,
    color: tuple[int, int, int] | tuple[int, int, int, int],
    name: str | None = None,
    width: float = 2.0,
) -> None:
    """Fix a time series' colour, width and legend name (static, log once)."""
    rec.log(
        entity_path,
        rr.SeriesLines(colors=[color], widths=[width], names=[name] if name else None),
        static=True,
    )


def log_text(rec: rr.RecordingStream, entity_path: str, text: str, static: bool = True) -> None:
    """Log a Markdown document (demo descriptions, summaries)."""
    rec.log(entity_path, rr.TextDocument(text, media_type="text/markdown"), static=static)
