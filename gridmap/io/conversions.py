"""GridMap → nav_msgs/OccupancyGrid, nav_msgs/GridCells, sensor_msgs/PointCloud2 and
foxglove_msgs/Grid, and OccupancyGrid → GridMap.

The ROS conversions follow grid_map_ros' GridMapRosConverter (toOccupancyGrid,
fromOccupancyGrid, toGridCells, toPointCloud); the message objects belong to the typestore given,
so they serialize for either ROS version. All work on whole arrays.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from gridmap.errors import MessageConversionError
from gridmap.io.grid_map_msg import make_pose
from gridmap.io.typestore import make_header, ns_to_time, time_to_ns

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

    from gridmap.grid_map import GridMap

logger = logging.getLogger(__name__)

OCCUPANCY_GRID_MSGTYPE = "nav_msgs/msg/OccupancyGrid"
GRID_CELLS_MSGTYPE = "nav_msgs/msg/GridCells"
POINTCLOUD2_MSGTYPE = "sensor_msgs/msg/PointCloud2"
FOXGLOVE_GRID_MSGTYPE = "foxglove_msgs/msg/Grid"

_FLOAT32 = 7  # sensor_msgs/PointField.FLOAT32 and foxglove PackedElementField.FLOAT32
_UINT8 = 1  # foxglove PackedElementField.UINT8


def _finite_range(values: np.ndarray) -> tuple[float, float]:
    """(min, max) of the finite values; (0, 1) when there are none."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 1.0
    return float(finite.min()), float(finite.max())


def _corner(grid_map: GridMap) -> np.ndarray:
    """The map's min-x / min-y corner (the origin of OccupancyGrid and foxglove Grid)."""
    return np.asarray(grid_map.position, dtype=np.float64) - 0.5 * np.asarray(
        grid_map.length, dtype=np.float64
    )


# -- OccupancyGrid ----------------------------------------------------------------------------


def to_occupancy_grid(
    grid_map: GridMap,
    layer: str,
    typestore: Typestore,
    data_min: float | None = None,
    data_max: float | None = None,
) -> Any:
    """``layer`` as a ``nav_msgs/msg/OccupancyGrid`` (grid_map's toOccupancyGrid).

    Values map linearly from [data_min, data_max] (default: the layer's finite range) to
    0 … 100, clamped; NaN → -1 (unknown). The origin is the map's min corner with identity
    orientation; width = size[0] (cells along x), height = size[1]; cell (x, y) of the grid is
    the cell ``x`` from the min-x edge and ``y`` from the min-y edge. Values are rounded to
    the nearest integer (grid_map truncates, which turns e.g. 29 into 28).

    Raises:
        KeyError: no such layer.
    """
    values = np.asarray(grid_map.get_unwrapped(layer), dtype=np.float32)
    low, high = _finite_range(values)
    data_min = low if data_min is None else float(data_min)
    data_max = high if data_max is None else float(data_max)
    span = np.float32(data_max - data_min)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (values - np.float32(data_min)) / span if span > 0 else np.zeros_like(values)
    t = np.where(np.isnan(values), np.nan, t)
    cells = np.rint(np.clip(t, 0.0, 1.0) * np.float32(100.0))
    cells = np.where(np.isnan(t), -1.0, cells).astype(np.int8)
    # grid_map: data[N - 1 - k] = cell with column-major unwrapped linear index k.
    data = np.ascontiguousarray(cells.ravel(order="F")[::-1])

    types = typestore.types
    header = make_header(typestore, grid_map.timestamp, grid_map.frame_id)
    corner = _corner(grid_map)
    info = types["nav_msgs/msg/MapMetaData"](
        map_load_time=ns_to_time(typestore, grid_map.timestamp),
        resolution=float(grid_map.resolution),
        width=int(grid_map.size[0]),
        height=int(grid_map.size[1]),
        origin=make_pose(typestore, corner[0], corner[1]),
    )
    return types[OCCUPANCY_GRID_MSGTYPE](header=header, info=info, data=data)


def from_occupancy_grid(
    msg: Any, layer: str = "occupancy", *, source: str | None = None
) -> GridMap:
    """A ``nav_msgs/OccupancyGrid`` as a one-layer GridMap (grid_map's fromOccupancyGrid).

    The map centre is origin + length / 2, values are the cell values (0 … 100), unknown (-1)
    → NaN.

    Raises:
        MessageConversionError: the origin is rotated, or data does not hold width·height cells.
    """
    from gridmap.grid_map import GridMap

    prefix = f"{source}: " if source else ""
    info = msg.info
    size = (int(info.width), int(info.height))
    resolution = float(info.resolution)
    q = info.origin.orientation
    identity = q.w == 1.0 or (q.x == 0 and q.y == 0 and q.z == 0 and q.w == 0)
    if not identity or (q.x, q.y, q.z) != (0.0, 0.0, 0.0):
        raise MessageConversionError(
            f"{prefix}OccupancyGrid origin is rotated; grid maps do not support orientation"
        )
    data = np.asarray(msg.data, dtype=np.int8)
    if data.size != size[0] * size[1]:
        raise MessageConversionError(
            f"{prefix}OccupancyGrid has {data.size} cells, width x height is "
            f"{size[0]}x{size[1]} = {size[0] * size[1]}"
        )
    if not resolution > 0:
        raise MessageConversionError(
            f"{prefix}OccupancyGrid resolution {resolution} is not positive"
        )
    length = (resolution * size[0], resolution * size[1])
    position = (
        float(info.origin.position.x) + 0.5 * length[0],
        float(info.origin.position.y) + 0.5 * length[1],
    )
    grid_map = GridMap()
    grid_map.set_geometry(length, resolution, position)
    grid_map.frame_id = str(msg.header.frame_id)
    grid_map.timestamp = time_to_ns(msg.header.stamp)
    if tuple(int(v) for v in grid_map.size) != size:
        raise MessageConversionError(
            f"{prefix}OccupancyGrid geometry gives {tuple(grid_map.size)} cells, not {size}"
        )
    values = data[::-1].astype(np.float32)
    values[data[::-1] == -1] = np.nan
    grid_map.add(layer, values.reshape(size, order="F"))
    return grid_map


# -- GridCells --------------------------------------------------------------------------------


def to_grid_cells(
    grid_map: GridMap,
    layer: str,
    typestore: Typestore,
    lower_threshold: float = -np.inf,
    upper_threshold: float = np.inf,
) -> Any:
    """Cells whose ``layer`` value lies in [lower, upper] as ``nav_msgs/msg/GridCells``.

    As grid_map's toGridCells: cells in storage order (column-major over the buffer), centres
    with z = 0, cell width and height = resolution; NaN cells are never included.
    """
    values = grid_map.get(layer)
    with np.errstate(invalid="ignore"):
        mask = np.isfinite(values) & (values >= lower_threshold) & (values <= upper_threshold)
    x, y = grid_map.cell_positions()
    keep = mask.ravel(order="F")
    xs = x.ravel(order="F")[keep]
    ys = y.ravel(order="F")[keep]
    point = typestore.types["geometry_msgs/msg/Point"]
    cells = [point(x=float(a), y=float(b), z=0.0) for a, b in zip(xs, ys, strict=True)]
    return typestore.types[GRID_CELLS_MSGTYPE](
        header=make_header(typestore, grid_map.timestamp, grid_map.frame_id),
        cell_width=float(grid_map.resolution),
        cell_height=float(grid_map.resolution),
        cells=cells,
    )


# -- PointCloud2 ------------------------------------------------------------------------------


def to_point_cloud(
    grid_map: GridMap,
    point_layer: str,
    typestore: Typestore,
    layers: Sequence[str] | None = None,
) -> Any:
    """The map as a ``sensor_msgs/msg/PointCloud2`` (grid_map's toPointCloud).

    One float32 field per layer in ``layers`` (default all): ``point_layer`` becomes x, y, z
    (cell centre and value), ``color`` becomes ``rgb`` (the packed colour bits as they are),
    any other layer keeps its name. Cells whose ``point_layer`` is NaN, or that are not valid
    when the map has basic layers, are dropped; points follow storage order (column-major).

    Raises:
        KeyError: ``point_layer`` or a requested layer does not exist.
    """
    names = list(grid_map.layers if layers is None else layers)
    if point_layer not in names:
        names.insert(0, point_layer)
    for name in names:
        grid_map.get(name)  # KeyError for missing layers
    z = grid_map.get(point_layer)
    keep = np.isfinite(z)
    if grid_map.basic_layers:
        keep &= grid_map.valid_mask()
    keep = keep.ravel(order="F")
    x, y = grid_map.cell_positions()

    field_names: list[str] = []
    columns: list[np.ndarray] = []
    for name in names:
        if name == point_layer:
            field_names += ["x", "y", "z"]
            columns += [x, y, z]
        else:
            field_names.append("rgb" if name == "color" else name)
            columns.append(grid_map.get(name))
    if len(set(field_names)) != len(field_names):
        raise MessageConversionError(f"layer names collide with point fields: {field_names}")
    dtype = np.dtype({"names": field_names, "formats": [np.float32] * len(field_names)})
    count = int(keep.sum())
    points = np.empty(count, dtype=dtype)
    for name, column in zip(field_names, columns, strict=True):
        points[name] = np.asarray(column).ravel(order="F")[keep].astype(np.float32)

    types = typestore.types
    point_field = types["sensor_msgs/msg/PointField"]
    fields = [
        point_field(name=name, offset=4 * k, datatype=_FLOAT32, count=1)
        for k, name in enumerate(field_names)
    ]
    return types[POINTCLOUD2_MSGTYPE](
        header=make_header(typestore, grid_map.timestamp, grid_map.frame_id),
        height=1,
        width=count,
        fields=fields,
        is_bigendian=False,
        point_step=dtype.itemsize,
        row_step=dtype.itemsize * count,
        data=np.frombuffer(points.tobytes(), dtype=np.uint8),
        is_dense=False,
    )


# -- foxglove Grid ----------------------------------------------------------------------------


def to_foxglove_grid(
    grid_map: GridMap, typestore: Typestore, layers: Sequence[str] | None = None
) -> Any:
    """The map as a ``foxglove_msgs/msg/Grid`` for Foxglove's 3D panel.

    The pose is the map's min-x / min-y corner, columns run along +x (column_count = size[0]),
    rows along +y, data is row-major; each layer is a float32 field (NaN for empty cells); a
    ``color`` layer becomes uint8 ``red``, ``green``, ``blue``, ``alpha`` fields (alpha 0
    where the colour is NaN), which Foxglove uses to colour the grid.

    Raises:
        KeyError: a requested layer does not exist.
    """
    from gridmap.colors import unpack_rgb

    names = list(grid_map.layers if layers is None else layers)
    size0, size1 = (int(v) for v in grid_map.size)
    field_specs: list[tuple[str, Any, int]] = []  # name, numpy type, foxglove type
    columns: dict[str, np.ndarray] = {}
    for name in names:
        # Grid[row, col] = unwrapped[size0 - 1 - col, size1 - 1 - row].
        grid = grid_map.get_unwrapped(name)[::-1, ::-1].T
        if name == "color":
            rgb = unpack_rgb(grid)
            for k, channel in enumerate(("red", "green", "blue")):
                field_specs.append((channel, np.uint8, _UINT8))
                columns[channel] = rgb[..., k]
            field_specs.append(("alpha", np.uint8, _UINT8))
            columns["alpha"] = np.where(np.isnan(grid), 0, 255).astype(np.uint8)
        else:
            field_specs.append((name, np.float32, _FLOAT32))
            columns[name] = grid.astype(np.float32)
    dtype = np.dtype({"names": [s[0] for s in field_specs], "formats": [s[1] for s in field_specs]})
    cells = np.empty((size1, size0), dtype=dtype)
    for name, _, _ in field_specs:
        cells[name] = columns[name]

    types = typestore.types
    element = types["foxglove_msgs/msg/PackedElementField"]
    fields = [
        element(name=name, offset=int(dtype.fields[name][1]), type=kind)
        for name, _, kind in field_specs
    ]
    corner = _corner(grid_map)
    resolution = float(grid_map.resolution)
    return types[FOXGLOVE_GRID_MSGTYPE](
        timestamp=ns_to_time(typestore, grid_map.timestamp),
        frame_id=grid_map.frame_id,
        pose=make_pose(typestore, corner[0], corner[1]),
        column_count=size0,
        cell_size=types["foxglove_msgs/msg/Vector2"](x=resolution, y=resolution),
        row_stride=dtype.itemsize * size0,
        cell_stride=dtype.itemsize,
        fields=fields,
        data=np.frombuffer(cells.tobytes(), dtype=np.uint8),
    )
