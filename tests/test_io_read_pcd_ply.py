"""PCD (ascii, binary, binary_compressed/LZF) and PLY (ascii, binary LE/BE) readers."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from gridmap.errors import LogReadError
from gridmap.io.pcd import _lzf_decompress_python, lzf_decompress, read_pcd
from gridmap.io.ply import read_ply


def lzf_literals(data: bytes) -> bytes:
    """A valid LZF stream made of literal runs only (the format's simplest encoder)."""
    out = bytearray()
    for start in range(0, len(data), 32):
        chunk = data[start : start + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


def test_lzf_back_references_hand_made() -> None:
    # "abc", then copy 7 bytes from 3 back (overlapping): abcabcabca
    stream = bytes([2]) + b"abc" + bytes([(7 - 2) << 5, 2])
    assert _lzf_decompress_python(stream) == b"abcabcabca"
    # long match: length field 7 + extension byte 10 → 7 + 10 + 2 = 19 bytes of "x"
    stream = bytes([0]) + b"x" + bytes([7 << 5, 10, 0])
    assert _lzf_decompress_python(stream) == b"x" * 20
    # a non-overlapping copy from 4 back
    stream = bytes([3]) + b"wxyz" + bytes([(4 - 2) << 5, 3])
    assert _lzf_decompress_python(stream) == b"wxyzwxyz"
    with pytest.raises(LogReadError, match="corrupt"):
        _lzf_decompress_python(bytes([(3 - 2) << 5, 9]))
    with pytest.raises(LogReadError, match="decodes to"):
        lzf_decompress(lzf_literals(b"hello"), 6)


def _pcd_header(layout: tuple, width: int, height: int, data: str) -> bytes:
    fields, sizes, types, counts = layout
    return (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {' '.join(fields)}\nSIZE {' '.join(map(str, sizes))}\n"
        f"TYPE {' '.join(types)}\nCOUNT {' '.join(map(str, counts))}\n"
        f"WIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\n"
        f"POINTS {width * height}\nDATA {data}\n"
    ).encode()


def test_pcd_ascii_with_nan_and_rgb(tmp_path: Path) -> None:
    rgb_float = struct.unpack("<f", struct.pack("<I", 0x102030))[0]
    body = f"1 2 3 {rgb_float!r} 7\nnan nan nan 0 1\n4 5 6 {rgb_float!r} 9\n"
    path = tmp_path / "a.pcd"
    path.write_bytes(
        _pcd_header((["x", "y", "z", "rgb", "intensity"], [4] * 5, "FFFFF", [1] * 5), 3, 1, "ascii")
        + body.encode()
    )
    cloud = read_pcd(path)
    np.testing.assert_array_equal(cloud.xyz, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(cloud.colors, [0x102030, 0x102030])
    np.testing.assert_array_equal(cloud.fields["intensity"], [7, 9])
    np.testing.assert_array_equal(cloud.index, [0, 2])


def test_pcd_binary_and_compressed_with_padding_and_counts(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    n = 6
    xyz = rng.normal(size=(n, 3)).astype("<f4")
    normal = rng.normal(size=(n, 3)).astype("<f4")
    label = np.arange(n, dtype="<u2")
    header = (
        ["x", "y", "z", "_", "normal", "label"],
        [4, 4, 4, 1, 4, 2],
        "FFFUFU",
        [1, 1, 1, 3, 3, 1],
    )
    # binary: packed records
    record = np.dtype(
        [
            ("x", "<f4"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("_", "u1", (3,)),
            ("normal", "<f4", (3,)),
            ("label", "<u2"),
        ]
    )
    rows = np.zeros(n, dtype=record)
    rows["x"], rows["y"], rows["z"] = xyz.T
    rows["normal"], rows["label"] = normal, label
    (tmp_path / "b.pcd").write_bytes(_pcd_header(header, 3, 2, "binary") + rows.tobytes())
    # binary_compressed: each field contiguous, then LZF
    soa = b"".join(np.ascontiguousarray(rows[name]).tobytes() for name in record.names)
    packed = lzf_literals(soa)
    (tmp_path / "c.pcd").write_bytes(
        _pcd_header(header, 3, 2, "binary_compressed")
        + struct.pack("<II", len(packed), len(soa))
        + packed
    )
    for name in ("b.pcd", "c.pcd"):
        cloud = read_pcd(tmp_path / name)
        np.testing.assert_array_equal(cloud.xyz, xyz)
        np.testing.assert_array_equal(cloud.fields["normal"], normal)
        np.testing.assert_array_equal(cloud.fields["label"], label)
        assert set(cloud.fields) == {"normal", "label"}
        assert (cloud.height, cloud.width) == (2, 3)
    truncated = tmp_path / "t.pcd"
    truncated.write_bytes((tmp_path / "b.pcd").read_bytes()[:-5])
    with pytest.raises(LogReadError, match=r"t\.pcd: truncated"):
        read_pcd(truncated)
    with pytest.raises(LogReadError, match="not a PCD file"):
        (tmp_path / "junk.pcd").write_text("hello\n")
        read_pcd(tmp_path / "junk.pcd")


def test_outdoor_lidar_scan_binary(shared_data: Path) -> None:
    path = shared_data / "real" / "outdoor_lidar_scan.pcd"
    cloud = read_pcd(path, remove_nans=False)
    assert len(cloud) == 69_088
    raw = path.read_bytes()
    body = raw[raw.index(b"DATA binary\n") + len(b"DATA binary\n") :]
    reference = np.frombuffer(body, dtype="<f4").reshape(-1, 4)
    np.testing.assert_array_equal(cloud.xyz, reference[:, :3])
    np.testing.assert_array_equal(cloud.fields["intensity"], reference[:, 3])


def test_kinect_stairs_binary_compressed_is_a_pinhole_image(shared_data: Path) -> None:
    """The decompressed, de-interleaved cloud must look like a depth camera: x/z is linear in
    the pixel column and y/z in the row (a wrong LZF or field layout destroys that)."""
    cloud = read_pcd(shared_data / "real" / "kinect2_stairs.pcd")
    assert (cloud.height, cloud.width) == (540, 960)
    assert 200_000 < len(cloud) < 518_400
    rows, cols = np.divmod(cloud.index, 960)
    x, y, z = cloud.xyz.T.astype(np.float64)
    for pixel, ratio in ((cols, x / z), (rows, y / z)):
        slope, offset = np.polyfit(pixel, ratio, 1)
        residual = ratio - (slope * pixel + offset)
        assert np.abs(residual).max() < 1e-3
        assert slope > 0
    assert cloud.colors is not None
    assert (cloud.colors > 0).mean() > 0.9


def _ply(
    fmt: str, vertices: np.ndarray, props: list[str], faces: bytes = b"", n_faces: int = 0
) -> bytes:
    header = ["ply", f"format {fmt} 1.0", "comment test", f"element vertex {len(vertices)}"]
    header += [f"property {p}" for p in props]
    header += [f"element face {n_faces}", "property list uchar int vertex_indices", "end_header"]
    return ("\n".join(header) + "\n").encode()


def test_ply_ascii_and_binary(tmp_path: Path) -> None:
    props = [
        "float x",
        "float y",
        "float z",
        "uchar red",
        "uchar green",
        "uchar blue",
        "float intensity",
    ]
    xyz = np.array([[1.5, 2, 3], [4, 5, 6.25], [np.nan, 0, 0]], dtype=np.float32)
    rgb = np.array([[255, 0, 1], [2, 3, 4], [5, 6, 7]], dtype=np.uint8)
    intensity = np.array([0.5, 1.5, 2.5], dtype=np.float32)
    lines = "".join(
        f"{a} {b} {c} {r} {g} {bl} {i}\n"
        for (a, b, c), (r, g, bl), i in zip(xyz, rgb, intensity, strict=True)
    )
    (tmp_path / "a.ply").write_bytes(
        _ply("ascii", xyz, props, n_faces=1) + lines.encode() + b"3 0 1 2\n"
    )
    for order, fmt in (("<", "binary_little_endian"), (">", "binary_big_endian")):
        record = np.dtype(
            [
                ("x", order + "f4"),
                ("y", order + "f4"),
                ("z", order + "f4"),
                ("red", "u1"),
                ("green", "u1"),
                ("blue", "u1"),
                ("intensity", order + "f4"),
            ]
        )
        rows = np.zeros(3, dtype=record)
        rows["x"], rows["y"], rows["z"] = xyz.T
        rows["red"], rows["green"], rows["blue"] = rgb.T
        rows["intensity"] = intensity
        face = struct.pack(order + "Biii", 3, 0, 1, 2)
        (tmp_path / f"{fmt}.ply").write_bytes(
            _ply(fmt, xyz, props, n_faces=1) + rows.tobytes() + face
        )
    for name in ("a.ply", "binary_little_endian.ply", "binary_big_endian.ply"):
        cloud = read_ply(tmp_path / name)
        np.testing.assert_array_equal(cloud.xyz, xyz[:2])
        np.testing.assert_array_equal(cloud.rgb, rgb[:2])
        np.testing.assert_array_equal(cloud.fields["intensity"], intensity[:2])
    cut = tmp_path / "cut.ply"
    cut.write_bytes((tmp_path / "binary_big_endian.ply").read_bytes()[:-30])
    with pytest.raises(LogReadError, match=r"cut\.ply: truncated"):
        read_ply(cut)
    (tmp_path / "no.ply").write_text("solid cube\n")
    with pytest.raises(LogReadError, match="does not start with 'ply'"):
        read_ply(tmp_path / "no.ply")
    with pytest.raises(LogReadError, match="cannot read"):
        read_ply(tmp_path / "missing.ply")


@pytest.mark.parametrize("kind", ["pcd", "ply"])
def test_files_without_z_or_invalid_fail_in_one_line_naming_the_file(
    tmp_path: Path, kind: str
) -> None:
    read = read_pcd if kind == "pcd" else read_ply
    xy = np.array([[1.0, 2.0], [3.0, 4.0]], dtype="<f4")
    if kind == "pcd":
        header = "VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 2\nHEIGHT 1\n"
        no_z = header + "POINTS 2\nDATA binary\n"
        bad = header.replace("TYPE F F", "TYPE Q F") + "POINTS 2\nDATA binary\n"
    else:
        header = "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
        no_z = header + "property float y\nend_header\n"
        bad = header + "property quad y\nend_header\n"
    path = tmp_path / f"flat.{kind}"
    path.write_bytes(no_z.encode() + xy.tobytes())
    with pytest.raises(LogReadError) as info:
        read(path)
    assert str(info.value) == f"{path} has no field z (fields: x, y)"
    path.write_bytes(bad.encode() + xy.tobytes())
    with pytest.raises(LogReadError) as info:
        read(path)
    text = str(info.value)
    assert text.startswith(f"{path}: invalid {kind.upper()} file (") and "\n" not in text
