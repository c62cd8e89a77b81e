"""GridMap ↔ ``grid_map_msgs/GridMap`` messages, ROS 1 and ROS 2 layouts.

The message layout is grid_map_ros' GridMapRosConverter (toMessage / fromMessage):

* ROS 1 keeps the header in ``info`` (GridMapInfo), ROS 2 in the GridMap message itself;
* ``info.pose.position`` is the map centre, the orientation identity;
* each layer is a ``std_msgs/Float32MultiArray`` holding the storage matrix (size[0] rows,
  size[1] columns) in Eigen's column-major order: ``dim[0]`` = ``column_index`` (size size[1],
  stride size[0]·size[1]), ``dim[1]`` = ``row_index`` (size size[0], stride size[0]);
* the circular buffer goes as it is: ``outer_start_index`` = start_index[0] (row),
  ``inner_start_index`` = start_index[1] (column).

Row-major data (``dim[0]`` labelled ``row_index``), which other writers produce, is read too.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from gridmap.errors import MessageConversionError
from gridmap.io.typestore import make_header, time_to_ns

if TYPE_CHECKING:
    from collections.abc import Sequence

    from rosbags.typesys.store import Typestore

    from gridmap.grid_map import GridMap

logger = logging.getLogger(__name__)

GRID_MAP_MSGTYPE = "grid_map_msgs/msg/GridMap"
COLUMN_INDEX = "column_index"
ROW_INDEX = "row_index"


def make_pose(typestore: Typestore, x: float, y: float, z: float = 0.0) -> Any:
    """A ``geometry_msgs/msg/Pose`` at (x, y, z) with identity orientation."""
    types = typestore.types
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z)),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )


def grid_map_layout(typestore: Typestore) -> int:
    """The ROS version whose GridMap layout ``typestore`` holds (2: header in GridMap)."""
    try:
        fields = typestore.types[GRID_MAP_MSGTYPE].__dataclass_fields__
    except KeyError:
        raise MessageConversionError(
            f"the typestore has no {GRID_MAP_MSGTYPE}; use gridmap.io.typestore.get_typestore"
        ) from None
    return 2 if "header" in fields else 1


def array_to_multiarray(typestore: Typestore, values: np.ndarray) -> Any:
    """A (rows, cols) float32 matrix → ``std_msgs/msg/Float32MultiArray``, column-major."""
    types = typestore.types
    dimension = types["std_msgs/msg/MultiArrayDimension"]
    rows, cols = (int(v) for v in values.shape)
    layout = types["std_msgs/msg/MultiArrayLayout"](
        dim=[
            dimension(label=COLUMN_INDEX, size=cols, stride=rows * cols),
            dimension(label=ROW_INDEX, size=rows, stride=rows),
        ],
        data_offset=0,
    )
    data = np.ascontiguousarray(np.asarray(values, dtype=np.float32).ravel(order="F"))
    return types["std_msgs/msg/Float32MultiArray"](layout=layout, data=data)


def multiarray_to_array(array: Any, what: str = "data") -> np.ndarray:
    """``std_msgs/Float32MultiArray`` (column- or row-major 2-D) → (rows, cols) float32 matrix.

    Raises:
        MessageConversionError: not 2-D, unknown labels, or a data length that does not match.
    """
    dims = list(array.layout.dim)
    if len(dims) != 2:
        raise MessageConversionError(f"{what}: expected 2 layout dimensions, found {len(dims)}")
    label = dims[0].label
    if label == COLUMN_INDEX:
        cols, rows, order = int(dims[0].size), int(dims[1].size), "F"
    elif label == ROW_INDEX:
        rows, cols, order = int(dims[0].size), int(dims[1].size), "C"
    else:
        raise MessageConversionError(
            f"{what}: layout label {label!r} is neither {COLUMN_INDEX!r} nor {ROW_INDEX!r}"
        )
    values = np.asarray(array.data, dtype=np.float32)
    offset = int(array.layout.data_offset)
    if values.size - offset != rows * cols:
        raise MessageConversionError(
            f"{what}: {values.size - offset} values do not fill the {rows}x{cols} layout"
        )
    return values[offset:].reshape((rows, cols), order=order).astype(np.float32, copy=True)


def grid_map_to_message(
    grid_map: GridMap,
    typestore: Typestore,
    ros_version: int | None = None,
    *,
    layers: Sequence[str] | None = None,
) -> Any:
    """Convert ``grid_map`` to a ``grid_map_msgs/msg/GridMap`` object of ``typestore``.

    ``ros_version`` (1 or 2) picks the layout; by default the one the typestore defines.
    ``layers`` selects and orders the layers (default all). Basic layers are copied as they are.

    Raises:
        MessageConversionError: the typestore lacks grid_map_msgs or has the other layout.
        KeyError: a requested layer does not exist.
    """
    layout = grid_map_layout(typestore)
    if ros_version is None:
        ros_version = layout
    if ros_version not in (1, 2):
        raise ValueError(f"ros_version must be 1 or 2, not {ros_version!r}")
    if ros_version != layout:
        raise MessageConversionError(
            f"the typestore holds the ROS {layout} GridMap layout, not ROS {ros_version}"
        )
    names = list(grid_map.layers if layers is None else layers)
    for name in names:
        if name not in grid_map.layers:
            raise KeyError(name)
    types = typestore.types
    header = make_header(typestore, grid_map.timestamp, grid_map.frame_id)
    length = grid_map.length
    position = grid_map.position
    info_fields: dict[str, Any] = {
        "resolution": float(grid_map.resolution),
        "length_x": float(length[0]),
        "length_y": float(length[1]),
        "pose": make_pose(typestore, position[0], position[1]),
    }
    if ros_version == 1:
        info_fields["header"] = header
    info = types["grid_map_msgs/msg/GridMapInfo"](**info_fields)
    start = grid_map.start_index
    message_fields: dict[str, Any] = {
        "info": info,
        "layers": names,
        "basic_layers": list(grid_map.basic_layers),
        "data": [array_to_multiarray(typestore, grid_map.get(name)) for name in names],
        "outer_start_index": int(start[0]),
        "inner_start_index": int(start[1]),
    }
    if ros_version == 2:
        message_fields["header"] = header
    return types[GRID_MAP_MSGTYPE](**message_fields)


def message_ros_version(msg: Any) -> int:
    """1 when ``msg`` is a ROS 1 GridMap (header inside info), 2 when the header is outside."""
    if hasattr(msg, "header"):
        return 2
    if hasattr(getattr(msg, "info", None), "header"):
        return 1
    raise MessageConversionError("message is not a grid_map_msgs/GridMap (no header found)")


def message_to_grid_map(msg: Any, *, source: str | None = None) -> GridMap:
    """Convert a ``grid_map_msgs/GridMap`` message (ROS 1 or ROS 2 layout) to a GridMap.

    The layout is detected from the message's fields. ``source`` (e.g. ``"log.bag /topic"``)
    prefixes error messages.

    Raises:
        MessageConversionError: inconsistent message (layers vs data, data length vs geometry,
            start index outside the map, non-positive resolution).
    """
    from gridmap.grid_map import GridMap

    prefix = f"{source}: " if source else ""
    try:
        version = message_ros_version(msg)
    except MessageConversionError as error:
        raise MessageConversionError(f"{prefix}{error}") from None
    header = msg.header if version == 2 else msg.info.header
    info = msg.info
    resolution = float(info.resolution)
    length = (float(info.length_x), float(info.length_y))
    if not (math.isfinite(resolution) and resolution > 0):
        raise MessageConversionError(f"{prefix}GridMap resolution {resolution} is not positive")
    if not all(math.isfinite(v) and v >= 0 for v in length):
        raise MessageConversionError(f"{prefix}GridMap length {length} is invalid")
    layers = list(msg.layers)
    if len(layers) != len(msg.data):
        raise MessageConversionError(
            f"{prefix}GridMap has {len(layers)} layer names but {len(msg.data)} data arrays"
        )
    orientation = info.pose.orientation
    if (orientation.x, orientation.y, orientation.z) != (0.0, 0.0, 0.0) or orientation.w not in (
        1.0,
        -1.0,
        0.0,
    ):
        logger.warning("%sgrid maps have no orientation; the GridMap pose's is ignored", prefix)

    grid_map = GridMap()
    grid_map.set_geometry(
        length, resolution, (float(info.pose.position.x), float(info.pose.position.y))
    )
    grid_map.frame_id = str(header.frame_id)
    grid_map.timestamp = time_to_ns(header.stamp)
    size = tuple(int(v) for v in grid_map.size)
    for name, array in zip(layers, msg.data, strict=True):
        values = multiarray_to_array(array, f"{prefix}GridMap layer {name!r}")
        if values.shape != size:
            raise MessageConversionError(
                f"{prefix}GridMap layer {name!r}: data of {values.shape[0]}x{values.shape[1]} "
                f"cells does not match the geometry ({length[0]:g} m x {length[1]:g} m at "
                f"{resolution:g} m = {size[0]}x{size[1]} cells)"
            )
        grid_map.add(name, values)
    basic = [name for name in msg.basic_layers if name in layers]
    if len(basic) != len(msg.basic_layers):
        logger.warning(
            "%sbasic layers %s are not among the layers; ignored",
            prefix,
            sorted(set(msg.basic_layers) - set(basic)),
        )
    grid_map.set_basic_layers(basic)
    start = (int(msg.outer_start_index), int(msg.inner_start_index))
    if not (0 <= start[0] < max(size[0], 1) and 0 <= start[1] < max(size[1], 1)):
        raise MessageConversionError(
            f"{prefix}GridMap start index {start} lies outside the {size[0]}x{size[1]} buffer"
        )
    grid_map.set_start_index(start)
    return grid_map
