"""PCL's PCD point-cloud files (v0.5–0.7): ``ascii``, ``binary`` and ``binary_compressed``.

``binary`` stores packed point records; ``binary_compressed`` stores each field's values
contiguously (structure of arrays), LZF-compressed. LZF is decoded by the ``lzf`` module
(python-lzf) when it is installed, else by the small pure-Python decoder below.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from numpy.typing import DTypeLike

from gridmap.errors import LogReadError
from gridmap.io.pointcloud2 import PointCloud, read_point_file

logger = logging.getLogger(__name__)

_TYPE_CODES = {"F": "f", "I": "i", "U": "u"}
_COLOR_FIELDS = ("rgb", "rgba")
_PADDING = "_"


def read_pcd(
    path: str | Path,
    *,
    dtype: DTypeLike | None = np.float32,
    remove_nans: bool = True,
    remove_zeros: bool = False,
) -> PointCloud:
    """Read a PCD file into a :class:`~gridmap.io.pointcloud2.PointCloud`.

    ``height``/``width`` are the file's (organized clouds keep their shape in ``index``);
    ``rgb``/``rgba`` become packed colours; other fields go to ``fields``. Arguments as in
    :func:`~gridmap.io.pointcloud2.pointcloud2_to_array` (zeros are kept by default here).

    Raises:
        LogReadError: the file is missing, not a PCD file, or truncated (one line, naming it).
    """
    return read_point_file(
        path,
        "PCD",
        _decode,
        dtype=dtype,
        remove_nans=remove_nans,
        remove_zeros=remove_zeros,
    )


def _decode(raw: bytes) -> tuple[np.ndarray, int, int]:
    header, body = _split_header(raw)
    return _decode_body(header, body), header["height"], header["width"]


def _split_header(raw: bytes) -> tuple[dict, bytes]:
    header: dict = {}
    position = 0
    while position < len(raw):
        end = raw.find(b"\n", position)
        if end < 0:
            end = len(raw)
        line = raw[position:end].decode("ascii", "replace").strip()
        position = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        key = key.upper()
        header[key] = values
        if key == "DATA":
            break
    else:
        raise ValueError("no DATA line: not a PCD file")
    if "FIELDS" not in header:
        raise ValueError("no FIELDS line: not a PCD file")
    fields = header["FIELDS"]
    count = len(fields)
    sizes = [int(v) for v in header.get("SIZE", ["4"] * count)]
    types = header.get("TYPE", ["F"] * count)
    counts = [int(v) for v in header.get("COUNT", ["1"] * count)]
    if not (len(sizes) == len(types) == len(counts) == count):
        raise ValueError("FIELDS, SIZE, TYPE and COUNT have different lengths")
    width = int(header.get("WIDTH", ["0"])[0])
    height = int(header.get("HEIGHT", ["1"])[0])
    points = int(header.get("POINTS", [str(width * height)])[0])
    if width * height != points:
        width, height = points, 1
    parsed = {
        "fields": fields,
        "sizes": sizes,
        "types": types,
        "counts": counts,
        "width": width,
        "height": height,
        "points": points,
        "data": header["DATA"][0].lower() if header["DATA"] else "",
    }
    return parsed, raw[position:]


def _field_dtypes(header: dict) -> list[tuple[str, np.dtype]]:
    """(name, dtype) per field in file order; padding fields get unique ``_N`` names."""
    out = []
    for i, (name, size, kind, count) in enumerate(
        zip(header["fields"], header["sizes"], header["types"], header["counts"], strict=True)
    ):
        code = _TYPE_CODES.get(kind.upper())
        if code is None:
            raise ValueError(f"unknown TYPE {kind!r} of field {name}")
        if name in _COLOR_FIELDS and size == 4:
            code = "u"  # keep the packed colour's bit pattern
        base = np.dtype(f"<{code}{size}")
        unique = f"{_PADDING}{i}" if name == _PADDING else name
        out.append((unique, base if count == 1 else np.dtype((base, (count,)))))
    return out


def _decode_body(header: dict, body: bytes) -> np.ndarray:
    fields = _field_dtypes(header)
    record = np.dtype(fields)
    points = header["points"]
    kind = header["data"]
    if kind == "binary":
        need = points * record.itemsize
        if len(body) < need:
            raise LogReadError(f"truncated: binary data has {len(body)} bytes, needs {need}")
        array = np.frombuffer(body, dtype=record, count=points)
    elif kind == "binary_compressed":
        array = _decode_compressed(body, fields, points)
    elif kind == "ascii":
        array = _decode_ascii(body, fields, points)
    else:
        raise ValueError(f"unknown DATA kind {kind!r}")
    names = [n for n, _ in fields if not n.startswith(_PADDING)]
    return array[names] if len(names) != len(fields) else array


def _decode_compressed(body: bytes, fields: list[tuple[str, np.dtype]], points: int) -> np.ndarray:
    if len(body) < 8:
        raise LogReadError("truncated: no compressed sizes")
    compressed, uncompressed = np.frombuffer(body[:8], dtype="<u4")
    payload = body[8 : 8 + int(compressed)]
    if len(payload) < compressed:
        raise LogReadError(f"truncated: compressed data has {len(payload)} of {compressed} bytes")
    data = lzf_decompress(payload, int(uncompressed))
    array = np.empty(points, dtype=np.dtype(fields))
    offset = 0
    for name, dtype in fields:
        size = dtype.itemsize * points
        if offset + size > len(data):
            raise LogReadError("truncated: decompressed data is shorter than the fields")
        array[name] = np.frombuffer(data, dtype=dtype, count=points, offset=offset)
        offset += size
    return array


def _decode_ascii(body: bytes, fields: list[tuple[str, np.dtype]], points: int) -> np.ndarray:
    columns = sum(int(np.prod(dtype.shape)) if dtype.shape else 1 for _, dtype in fields)
    tokens = body.decode("ascii", "replace").split()
    if len(tokens) < points * columns:
        raise LogReadError(f"truncated: ascii data has {len(tokens)} of {points * columns} values")
    values = np.array(tokens[: points * columns], dtype=np.float64).reshape(points, columns)
    array = np.empty(points, dtype=np.dtype(fields))
    column = 0
    for name, dtype in fields:
        width = int(np.prod(dtype.shape)) if dtype.shape else 1
        chunk = values[:, column : column + width]
        base = dtype.base
        if name in _COLOR_FIELDS and base.kind == "u":
            # ascii rgb is written as the float whose bits are the colour
            chunk = chunk.astype(np.float32).view(np.uint32).astype(np.float64)
        array[name] = chunk.reshape((points, *dtype.shape)) if dtype.shape else chunk[:, 0]
        column += width
    return array


def lzf_decompress(data: bytes, expected_size: int) -> bytes:
    """Decompress an LZF block (liblzf format) of known uncompressed size.

    Raises:
        LogReadError: the stream is corrupt or does not decode to ``expected_size`` bytes.
    """
    try:
        import lzf  # type: ignore[import-not-found]
    except ImportError:
        out = _lzf_decompress_python(data)
    else:
        out = lzf.decompress(data, expected_size + 1)
        if out is None:
            raise LogReadError("corrupt LZF data")
    if len(out) != expected_size:
        raise LogReadError(f"LZF data decodes to {len(out)} bytes, header says {expected_size}")
    return bytes(out)


def _lzf_decompress_python(data: bytes) -> bytearray:
    """liblzf's format: a control byte < 32 starts a literal run of ctrl + 1 bytes; otherwise
    its top 3 bits are a length (7 → add the next byte), and the low 5 bits with the next byte
    an offset back into the output, copying length + 2 bytes (possibly overlapping)."""
    out = bytearray()
    position, size = 0, len(data)
    while position < size:
        control = data[position]
        position += 1
        if control < 32:
            end = position + control + 1
            if end > size:
                raise LogReadError("corrupt LZF data (literal run past the end)")
            out += data[position:end]
            position = end
            continue
        length = control >> 5
        if length == 7:
            if position >= size:
                raise LogReadError("corrupt LZF data (cut back-reference)")
            length += data[position]
            position += 1
        if position >= size:
            raise LogReadError("corrupt LZF data (cut back-reference)")
        start = len(out) - ((control & 0x1F) << 8) - data[position] - 1
        position += 1
        length += 2
        if start < 0:
            raise LogReadError("corrupt LZF data (reference before the start)")
        stop = start + length
        if stop <= len(out):
            out += out[start:stop]
        else:  # overlapping copy repeats the pattern between start and the end
            pattern = out[start:]
            repeats = length // len(pattern) + 1
            out += (pattern * repeats)[:length]
    return out
