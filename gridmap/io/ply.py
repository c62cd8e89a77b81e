"""PLY point-cloud files (``ascii``, ``binary_little_endian``, ``binary_big_endian``).

Only the ``vertex`` element is read (faces are ignored). Its scalar properties become the
point's fields: x, y, z; red/green/blue (or r/g/b, diffuse_*) as packed colours; the others
(intensity, normals, …) in ``fields``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import DTypeLike

from gridmap.errors import LogReadError
from gridmap.io.pointcloud2 import PointCloud, read_point_file

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
_FORMATS = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}


class _Element:
    def __init__(self, name: str, count: int) -> None:
        self.name = name
        self.count = count
        self.properties: list[tuple[str, str]] = []  # (name, numpy base type)
        self.has_list = False


def read_ply(
    path: str | Path,
    *,
    dtype: DTypeLike | None = np.float32,
    remove_nans: bool = True,
    remove_zeros: bool = False,
) -> PointCloud:
    """Read the vertices of a PLY file into a :class:`~gridmap.io.pointcloud2.PointCloud`.

    Raises:
        LogReadError: missing file, not a PLY file, unsupported layout, or truncated data.
    """
    return read_point_file(
        path,
        "PLY",
        _decode,
        dtype=dtype,
        remove_nans=remove_nans,
        remove_zeros=remove_zeros,
    )


def _decode(raw: bytes) -> tuple[np.ndarray, int, None]:
    fmt, elements, body = _parse_header(raw)
    return _read_vertices(fmt, elements, body), 1, None


def _parse_header(raw: bytes) -> tuple[str, list[_Element], bytes]:
    if not raw.startswith(b"ply"):
        raise ValueError("does not start with 'ply'")
    end = raw.find(b"end_header")
    if end < 0:
        raise ValueError("no end_header")
    body_start = raw.find(b"\n", end) + 1
    lines = raw[:end].decode("ascii", "replace").splitlines()[1:]
    fmt = ""
    elements: list[_Element] = []
    for line in lines:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1]
            if fmt not in _FORMATS:
                raise ValueError(f"unknown format {fmt!r}")
        elif words[0] == "element":
            elements.append(_Element(words[1], int(words[2])))
        elif words[0] == "property":
            if not elements:
                raise ValueError("property before any element")
            if words[1] == "list":
                elements[-1].has_list = True
                elements[-1].properties.append((words[4], "list"))
            else:
                if words[1] not in _TYPES:
                    raise ValueError(f"unknown property type {words[1]!r}")
                elements[-1].properties.append((words[2], _TYPES[words[1]]))
    if not fmt:
        raise ValueError("no format line")
    return fmt, elements, raw[body_start:]


def _read_vertices(fmt: str, elements: list[_Element], body: bytes) -> np.ndarray:
    names = [e.name for e in elements]
    if "vertex" not in names:
        raise ValueError("no vertex element")
    vertex = elements[names.index("vertex")]
    if vertex.has_list:
        raise ValueError("vertex element with list properties is not supported")
    before = elements[: names.index("vertex")]
    if fmt == "ascii":
        lines = body.decode("ascii", "replace").splitlines()
        skip = sum(e.count for e in before)
        rows = lines[skip : skip + vertex.count]
        if len(rows) < vertex.count:
            raise LogReadError(f"truncated: {len(rows)} of {vertex.count} vertices")
        columns = len(vertex.properties)
        values = np.array(" ".join(rows).split(), dtype=np.float64)
        if values.size != vertex.count * columns:
            raise ValueError(f"vertex lines do not hold {columns} values each")
        values = values.reshape(vertex.count, columns)
        record = np.dtype([(n, "=" + t) for n, t in vertex.properties])
        array = np.empty(vertex.count, dtype=record)
        for column, (name, _) in enumerate(vertex.properties):
            array[name] = values[:, column]
        return array
    order = _FORMATS[fmt]
    offset = 0
    for element in before:
        if element.has_list:
            raise ValueError(f"element {element.name!r} with lists before the vertices")
        offset += element.count * np.dtype([(n, order + t) for n, t in element.properties]).itemsize
    record = np.dtype([(n, order + t) for n, t in vertex.properties])
    need = offset + vertex.count * record.itemsize
    if len(body) < need:
        raise LogReadError(f"truncated: binary data has {len(body)} bytes, needs {need}")
    return np.frombuffer(body, dtype=record, count=vertex.count, offset=offset)
