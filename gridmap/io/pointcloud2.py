"""sensor_msgs/PointCloud2 ↔ numpy, for any field layout, without a per-point Python loop.

Decoding builds one numpy structured dtype from the message's PointField list (offsets, types,
counts, byte order, ``point_step`` as item size) and views the data buffer through it with the
row stride ``row_step``; padding, odd and unaligned point steps, big-endian data and organized
clouds all come out of the same view. Colours follow PCL: ``rgb``/``rgba`` hold 0x(AA)RRGGBB in
the bit pattern of a float32 (or a uint32); separate ``r``/``g``/``b`` fields are packed the
same way.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

from gridmap.colors import pack_rgb, unpack_rgb
from gridmap.errors import GridMapError, LogReadError, MessageConversionError
from gridmap.io.typestore import make_header, time_to_ns

logger = logging.getLogger(__name__)

#: sensor_msgs/PointField datatype constant -> numpy type (without byte order).
POINTFIELD_DTYPES: dict[int, str] = {
    1: "i1",
    2: "u1",
    3: "i2",
    4: "u2",
    5: "i4",
    6: "u4",
    7: "f4",
    8: "f8",
}
_DTYPE_TO_POINTFIELD = {np.dtype(v).str[1:]: k for k, v in POINTFIELD_DTYPES.items()}
_COLOR_FIELDS = ("rgb", "rgba")
_CHANNEL_FIELDS = (
    ("r", "g", "b"),
    ("red", "green", "blue"),
    ("diffuse_red", "diffuse_green", "diffuse_blue"),
)
_XYZ = ("x", "y", "z")


@dataclass
class PointCloud:
    """Points decoded from a PointCloud2 (or a PCD / PLY file).

    Attributes:
        xyz: (N, 3) float32 or float64 coordinates in ``frame_id``.
        colors: (N,) uint32 packed 0xRRGGBB, or None when the cloud has no colour.
        fields: the other fields by name, each an (N,) array (or (N, count) for count > 1).
        frame_id: frame of the coordinates.
        stamp: time of the cloud [ns].
        index: (N,) flat index of each kept point in the original cloud (row-major over
            height × width), so organized clouds can be mapped back to their pixels; None when
            decoded with ``copy=False`` and no point was removed (point k is pixel k).
        height, width: the original cloud's shape (height 1 for unorganized clouds).
    """

    xyz: np.ndarray
    colors: np.ndarray | None = None
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    frame_id: str = ""
    stamp: int = 0
    index: np.ndarray | None = None
    height: int = 1
    width: int = 0

    def __len__(self) -> int:
        return int(self.xyz.shape[0])

    @property
    def rgb(self) -> np.ndarray | None:
        """Colours as an (N, 3) uint8 array, or None."""
        if self.colors is None:
            return None
        return unpack_rgb(self.colors)


def pointcloud2_dtype(msg: Any) -> np.dtype:
    """The numpy structured dtype of one point of ``msg`` (item size = ``point_step``).

    Colour fields (``rgb``, ``rgba``) are typed as unsigned integers of their size so their bit
    pattern survives. Fields with an unknown datatype, an empty or repeated name, or that do not
    fit inside ``point_step`` are left out with a warning.
    """
    order = ">" if msg.is_bigendian else "<"
    names: list[str] = []
    formats: list[Any] = []
    offsets: list[int] = []
    for pf in msg.fields:
        base = POINTFIELD_DTYPES.get(int(pf.datatype))
        if base is None:
            logger.warning(
                "PointCloud2 field %r has unknown datatype %s; ignored", pf.name, pf.datatype
            )
            continue
        if not pf.name or pf.name in names:
            continue
        if pf.name in _COLOR_FIELDS and base in ("f4", "i4"):
            base = "u4"
        count = max(int(pf.count), 1)
        fmt = np.dtype(order + base) if count == 1 else np.dtype((order + base, (count,)))
        if int(pf.offset) + fmt.itemsize > int(msg.point_step):
            logger.warning(
                "PointCloud2 field %r (offset %d) exceeds point_step %d; ignored",
                pf.name,
                pf.offset,
                msg.point_step,
            )
            continue
        names.append(pf.name)
        formats.append(fmt)
        offsets.append(int(pf.offset))
    return np.dtype(
        {"names": names, "formats": formats, "offsets": offsets, "itemsize": int(msg.point_step)}
    )


def pointcloud2_view(msg: Any) -> np.ndarray:
    """A (height, width) structured array viewing ``msg.data`` (no copy where possible)."""
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    dtype = pointcloud2_dtype(msg)
    data = np.asarray(msg.data, dtype=np.uint8)
    if height == 0 or width == 0:
        return np.zeros((height, width), dtype=dtype)
    if point_step <= 0:
        raise MessageConversionError(f"PointCloud2 has point_step {point_step}")
    if row_step < width * point_step:
        if height == 1:
            row_step = width * point_step
        else:
            raise MessageConversionError(
                f"PointCloud2 row_step {row_step} is smaller than width × point_step "
                f"({width} × {point_step})"
            )
    needed = (height - 1) * row_step + width * point_step
    if data.size < needed:
        raise MessageConversionError(
            f"PointCloud2 data has {data.size} bytes, its {height}×{width} points need {needed}"
        )
    return np.ndarray(
        shape=(height, width), dtype=dtype, buffer=data, offset=0, strides=(row_step, point_step)
    )


def pointcloud2_to_array(
    msg: Any,
    *,
    dtype: DTypeLike | None = np.float32,
    remove_nans: bool = True,
    remove_zeros: bool = True,
    fields: list[str] | None = None,
    copy: bool = True,
) -> PointCloud:
    """Decode a sensor_msgs/PointCloud2 message object into a :class:`PointCloud`.

    Args:
        msg: the message (any rosbags typestore, ROS 1 or ROS 2).
        dtype: dtype of ``xyz``; None keeps the field type of x.
        remove_nans: drop points whose x, y or z is not finite.
        remove_zeros: drop points at exactly (0, 0, 0): lidars such as Ouster write those for
            "no return" instead of NaN; a real return at the sensor origin cannot occur.
        fields: the extra fields to return (default: every field but x, y, z and colour).
        copy: False lets ``xyz`` be a read-only view into the message's data when no point is
            removed and x, y, z lie side by side in ``dtype`` (saves a copy of the cloud), and
            leaves ``index`` None then.

    Raises:
        MessageConversionError: x, y or z is missing, or the data is shorter than the layout.
    """
    present = [pf.name for pf in msg.fields]
    missing = [name for name in _XYZ if name not in present]
    if missing:
        raise MessageConversionError(
            f"PointCloud2 has no field {', '.join(missing)} "
            f"(fields: {', '.join(present) or 'none'})"
        )
    return structured_to_pointcloud(
        pointcloud2_view(msg).reshape(-1),
        frame_id=str(msg.header.frame_id),
        stamp=time_to_ns(msg.header.stamp),
        height=int(msg.height),
        width=int(msg.width),
        dtype=dtype,
        remove_nans=remove_nans,
        remove_zeros=remove_zeros,
        fields=fields,
        source="PointCloud2",
        copy=copy,
    )


def structured_to_pointcloud(
    points: np.ndarray,
    *,
    frame_id: str = "",
    stamp: int = 0,
    height: int = 1,
    width: int | None = None,
    dtype: DTypeLike | None = np.float32,
    remove_nans: bool = True,
    remove_zeros: bool = True,
    fields: list[str] | None = None,
    source: str = "point cloud",
    copy: bool = True,
) -> PointCloud:
    """A :class:`PointCloud` from a (N,) structured array with fields x, y, z (+ colour, others).

    Shared by the PointCloud2, PCD and PLY readers; see :func:`pointcloud2_to_array` for the
    arguments. ``source`` names the input in error messages.
    """
    if points.flags.c_contiguous:
        view = points.reshape(-1)
    else:  # e.g. every n-th row and column: copy whole records (memcpy), not field by field
        raw = np.ascontiguousarray(points.view(np.dtype((np.void, points.dtype.itemsize))))
        view = raw.reshape(-1).view(points.dtype)
    names = view.dtype.names or ()
    missing = [name for name in _XYZ if name not in names]
    if missing:
        raise MessageConversionError(
            f"{source} has no field {', '.join(missing)} (fields: {', '.join(names) or 'none'})"
        )
    out_dtype = np.dtype(dtype) if dtype is not None else view.dtype["x"].newbyteorder("=")
    count = view.shape[0]
    source_xyz = _packed_xyz(view, out_dtype)
    if source_xyz is None:  # general layout: convert first, then check the converted values
        source_xyz = np.empty((count, 3), dtype=out_dtype)
        for column, name in enumerate(_XYZ):
            source_xyz[:, column] = view[name]
    keep = _valid_points(source_xyz, remove_nans, remove_zeros)
    if keep is None:
        index = np.arange(count) if copy else None
        xyz = source_xyz if source_xyz.flags.owndata or not copy else source_xyz.copy()
    else:
        index = np.flatnonzero(keep)
        xyz = _gather_rows(source_xyz, keep, index)

    def column(name: str) -> np.ndarray:
        # only the fields asked for are gathered, never the whole point records
        values = view[name]
        return values if keep is None else values.take(index, axis=0)

    colors, color_sources = _colors(column, view.dtype, names)
    wanted = (
        fields
        if fields is not None
        else [n for n in names if n not in _XYZ and n not in color_sources]
    )
    extra: dict[str, np.ndarray] = {}
    for name in wanted:
        if name not in names:
            raise MessageConversionError(
                f"{source} has no field {name} (fields: {', '.join(names)})"
            )
        values = column(name)
        extra[name] = np.ascontiguousarray(values, dtype=values.dtype.newbyteorder("="))
    return PointCloud(
        xyz=xyz,
        colors=colors,
        fields=extra,
        frame_id=frame_id,
        stamp=int(stamp),
        index=index,
        height=int(height),
        width=int(width if width is not None else points.size // max(height, 1)),
    )


def read_point_file(
    path: str | Path,
    kind: str,
    decode: Callable[[bytes], tuple[np.ndarray, int, int | None]],
    *,
    dtype: DTypeLike | None = np.float32,
    remove_nans: bool = True,
    remove_zeros: bool = False,
) -> PointCloud:
    """Read a point-cloud file: ``decode`` turns its bytes into (structured points, height,
    width), :func:`structured_to_pointcloud` does the rest (shared by the PCD and PLY readers).

    Raises:
        LogReadError: the file cannot be read, ``decode`` rejects it, or it has no x/y/z; one
            line naming the file (``kind`` names the format).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise LogReadError(f"{path}: cannot read ({error.strerror})") from None
    try:
        points, height, width = decode(raw)
        return structured_to_pointcloud(
            points,
            height=height,
            width=width,
            dtype=dtype,
            remove_nans=remove_nans,
            remove_zeros=remove_zeros,
            source=str(path),
        )
    except (ValueError, KeyError, IndexError) as error:
        raise LogReadError(f"{path}: invalid {kind} file ({error})") from None
    except GridMapError as error:
        if str(path) in str(error):
            raise LogReadError(str(error)) from None
        raise LogReadError(f"{path}: {error}") from None


def _packed_xyz(view: np.ndarray, out_dtype: np.dtype) -> np.ndarray | None:
    """An (N, 3) view of x, y, z when they lie side by side in ``out_dtype`` in a contiguous
    run of records (the common layout), else None. No copy."""
    dtype = view.dtype
    x_type, x_offset = dtype.fields["x"][:2]
    if x_type != out_dtype or view.ndim != 1 or view.strides[0] != dtype.itemsize:
        return None
    size = x_type.itemsize
    for k, name in enumerate(_XYZ[1:], start=1):
        field_type, offset = dtype.fields[name][:2]
        if field_type != x_type or offset != x_offset + k * size:
            return None
    return np.lib.stride_tricks.as_strided(
        view["x"], shape=(view.shape[0], 3), strides=(dtype.itemsize, size), writeable=False
    )


def _gather_rows(source: np.ndarray, keep: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``source[keep]`` for an (N, 3) array, as a new C-contiguous array.

    Invalid points usually come in a few runs (image borders, shadows): the kept stretches
    between them are then copied as slices, about twice as fast as gathering every row;
    otherwise take() with the index (itself several times faster than boolean indexing).
    """
    dropped = np.flatnonzero(~keep)
    starts = np.concatenate(([0], dropped + 1))
    ends = np.concatenate((dropped, [keep.shape[0]]))
    runs = ends > starts
    if np.count_nonzero(runs) > max(16, keep.shape[0] // 1000):
        return source.take(index, axis=0)
    out = np.empty((index.shape[0], source.shape[1]), dtype=source.dtype)
    position = 0
    for start, end in zip(starts[runs].tolist(), ends[runs].tolist(), strict=True):
        out[position : position + end - start] = source[start:end]
        position += end - start
    return out


def _valid_points(xyz: np.ndarray, remove_nans: bool, remove_zeros: bool) -> np.ndarray | None:
    """Mask of the points to keep (finite / not at the origin), None when all are kept.

    One sum per point decides almost all of them: a finite sum means x, y and z are finite, a
    non-zero sum that the point is not (0, 0, 0). The rare rest (a non-finite or zero sum: NaN
    points, overflow, x + y + z = 0) is checked coordinate by coordinate.
    """
    if not (remove_nans or remove_zeros) or xyz.shape[0] == 0:
        return None
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    with np.errstate(over="ignore", invalid="ignore"):  # inf + -inf, overflow: rechecked below
        total = x + y
        total += z
    if remove_nans:
        keep = np.isfinite(total)
        if remove_zeros:
            keep &= total != 0
    else:
        keep = total != 0
    unsure = np.flatnonzero(~keep)
    if unsure.size:
        ux, uy, uz = x[unsure], y[unsure], z[unsure]
        exact = np.ones(unsure.size, dtype=bool)
        if remove_nans:
            exact &= np.isfinite(ux) & np.isfinite(uy) & np.isfinite(uz)
        if remove_zeros:
            exact &= (ux != 0) | (uy != 0) | (uz != 0)
        keep[unsure] = exact
        return keep
    return None


def _colors(
    column: Callable[[str], np.ndarray], dtype: np.dtype, names: tuple[str, ...]
) -> tuple[np.ndarray | None, tuple[str, ...]]:
    for name in _COLOR_FIELDS:
        if name in names and dtype[name].shape == ():
            packed = column(name).astype(np.uint32)
            return packed & np.uint32(0xFFFFFF), (name,)
    for triple in _CHANNEL_FIELDS:
        if all(c in names for c in triple):
            channels = [_channel_to_uint8(column(c)) for c in triple]
            return pack_rgb(np.stack(channels, axis=-1)).view(np.uint32), triple
    return None, ()


def _channel_to_uint8(values: np.ndarray) -> np.ndarray:
    if values.dtype.kind == "f":
        finite = values[np.isfinite(values)]
        scale = 255.0 if finite.size and float(finite.max()) <= 1.0 else 1.0
        values = np.nan_to_num(values * scale)
    return np.clip(values, 0, 255).astype(np.uint8)


def array_to_pointcloud2(
    store: Any,
    points: ArrayLike,
    *,
    frame_id: str = "",
    stamp: int = 0,
    colors: ArrayLike | None = None,
    fields: Mapping[str, ArrayLike] | None = None,
    dtype: DTypeLike = np.float32,
    big_endian: bool = False,
    point_step: int | None = None,
    color_field: str = "rgb",
) -> Any:
    """Encode points into a sensor_msgs/msg/PointCloud2 object of the typestore ``store``.

    Args:
        store: a rosbags Typestore (ROS 1 or ROS 2; see :func:`gridmap.io.typestore.get_typestore`).
        points: (N, 3) unorganized or (H, W, 3) organized coordinates.
        frame_id, stamp: header frame and time [ns].
        colors: (N,) packed 0xRRGGBB integers or (N, 3) uint8; written as a float32 ``rgb``
            field (PCL convention) named ``color_field``.
        fields: more per-point fields, name → (N,) array; the array's dtype is kept when
            PointField has it (int8…uint32, float32, float64; bool becomes uint8, other types
            float32).
        dtype: float32 or float64 for x, y, z.
        big_endian: write big-endian data (``is_bigendian`` true).
        point_step: bytes per point; larger than the packed size adds trailing padding.

    Fields are packed in the order x, y, z, colour, then ``fields``, without alignment padding.
    """
    xyz = np.asarray(points)
    if xyz.ndim == 3 and xyz.shape[-1] == 3:
        height, width = xyz.shape[:2]
    elif xyz.ndim == 2 and xyz.shape[1] == 3:
        height, width = 1, xyz.shape[0]
    else:
        raise ValueError(f"points must have shape (N, 3) or (H, W, 3), not {xyz.shape}")
    count = height * width
    xyz = xyz.reshape(count, 3)
    coord = np.dtype(dtype)
    if coord not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise ValueError(f"dtype must be float32 or float64, not {coord}")
    order = ">" if big_endian else "<"

    columns: list[tuple[str, np.ndarray, np.dtype]] = [
        (name, xyz[:, i], np.dtype(order + coord.str[1:])) for i, name in enumerate(_XYZ)
    ]
    if colors is not None:
        packed = np.asarray(colors)
        if packed.ndim >= 2 and packed.shape[-1] == 3:
            packed = pack_rgb(packed.reshape(-1, 3)).view(np.uint32)
        packed = packed.reshape(-1).astype(np.uint32)
        _check_length(color_field, packed, count)
        columns.append((color_field, packed, np.dtype(order + "u4")))
    for name, values in (fields or {}).items():
        array = np.asarray(values)
        if array.dtype == np.bool_:
            array = array.astype(np.uint8)
        array = array.reshape(-1)
        _check_length(name, array, count)
        base = array.dtype.str[1:]
        if base not in _DTYPE_TO_POINTFIELD:
            base = "f4"
        columns.append((name, array, np.dtype(order + base)))

    offsets = np.cumsum([0] + [c[2].itemsize for c in columns])
    packed_size = int(offsets[-1])
    step = packed_size if point_step is None else int(point_step)
    if step < packed_size:
        raise ValueError(
            f"point_step {step} is smaller than the packed fields ({packed_size} bytes)"
        )
    record = np.dtype(
        {
            "names": [c[0] for c in columns],
            "formats": [c[2] for c in columns],
            "offsets": [int(o) for o in offsets[:-1]],
            "itemsize": step,
        }
    )
    buffer = np.zeros(count, dtype=record)
    for name, values, _ in columns:
        buffer[name] = values

    types = store.types
    point_field = types["sensor_msgs/msg/PointField"]
    pointfields = []
    for (name, _, fdtype), offset in zip(columns, offsets[:-1], strict=False):
        datatype = (
            7
            if name == color_field and colors is not None
            else _DTYPE_TO_POINTFIELD[fdtype.str[1:]]
        )
        pointfields.append(point_field(name=name, offset=int(offset), datatype=datatype, count=1))
    return types["sensor_msgs/msg/PointCloud2"](
        header=make_header(store, stamp, frame_id),
        height=height,
        width=width,
        fields=pointfields,
        is_bigendian=big_endian,
        point_step=step,
        row_step=step * width,
        data=np.frombuffer(buffer.tobytes(), dtype=np.uint8),
        is_dense=bool(np.isfinite(xyz).all()),
    )


def _check_length(name: str, values: np.ndarray, count: int) -> None:
    if values.shape[0] != count:
        raise ValueError(f"field {name!r} has {values.shape[0]} values for {count} points")
