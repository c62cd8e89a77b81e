"""Benchmark of the reading side of gridmap.io against simple references measured in the same run.

Run: ``python benchmarks/io_read.py [--repeats N]``. Uses ../shared/data when present, else
synthetic clouds only.

* PointCloud2 decoding (structured-dtype view) against a per-point ``struct.unpack_from`` loop
  (timed on every 20th point, scaled up), for a synthetic 100k-point cloud with an odd
  15-byte point step, the Luminar cloud (35k points) and the Ouster organized cloud (131k).
* LZF decompression of the Kinect PCD (pure-Python decoder) against a byte-at-a-time decoder.
* Log reading (open + decode every message) against rosbags' AnyReader on the same file.
"""

from __future__ import annotations

import argparse
import struct
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from timing import median_time

from gridmap.io.pcd import _lzf_decompress_python
from gridmap.io.pointcloud2 import array_to_pointcloud2, pointcloud2_to_array
from gridmap.io.reader import open_log
from gridmap.io.typestore import get_typestore

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
CODES = {1: "b", 2: "B", 3: "h", 4: "H", 5: "i", 6: "I", 7: "f", 8: "d"}


def struct_loop(msg, step: int = 20) -> int:
    """Reference: unpack x, y, z (and every field) per point with struct, every step-th point."""
    order = ">" if msg.is_bigendian else "<"
    data = bytes(msg.data)
    layout = [(f.offset, order + CODES[f.datatype]) for f in msg.fields]
    kept = 0
    for index in range(0, msg.height * msg.width, step):
        row, col = divmod(index, msg.width)
        base = row * msg.row_step + col * msg.point_step
        values = [struct.unpack_from(code, data, base + offset)[0] for offset, code in layout]
        if all(np.isfinite(values[:3])):
            kept += 1
    return kept


def lzf_bytewise(data: bytes) -> bytearray:
    """Reference: the textbook LZF decoder, one byte at a time."""
    out = bytearray()
    i = 0
    while i < len(data):
        ctrl = data[i]
        i += 1
        if ctrl < 32:
            for _ in range(ctrl + 1):
                out.append(data[i])
                i += 1
        else:
            length = ctrl >> 5
            if length == 7:
                length += data[i]
                i += 1
            ref = len(out) - ((ctrl & 0x1F) << 8) - data[i] - 1
            i += 1
            for k in range(length + 2):
                out.append(out[ref + k])
    return out


def row(name: str, size: str, seconds: float, throughput: str, ratio: str) -> None:
    print(f"{name:<38} {size:>12} {seconds * 1e3:>10.2f} ms {throughput:>14} {ratio:>12}")


def bench_clouds(repeats: int) -> None:
    store = get_typestore(2)
    rng = np.random.default_rng(0)
    clouds = [
        (
            "PointCloud2 xyz+rgb+u8, step 17 (synth)",
            array_to_pointcloud2(
                store,
                rng.normal(size=(100_000, 3)),
                colors=rng.integers(0, 2**24, 100_000),
                fields={"r": np.zeros(100_000, np.uint8)},
            ),
        )
    ]
    if DATA.is_dir():
        with open_log(DATA / "real" / "luminar_lidar_odom.bag") as log:
            clouds.append(
                ("PointCloud2 Luminar (real)", log.first_message("/luminar_pointcloud").msg)
            )
        with open_log(DATA / "real" / "ouster_os1_ros1.mcap") as log:
            clouds.append(
                (
                    "PointCloud2 Ouster 64x2048 (real)",
                    log.first_message("/os1_cloud_node/points").msg,
                )
            )
    for name, msg in clouds:
        points = msg.height * msg.width
        ours = median_time(lambda m=msg: pointcloud2_to_array(m), repeats)
        reference = median_time(lambda m=msg: struct_loop(m), max(1, repeats // 3)) * 20
        row(
            name,
            f"{points} pts",
            ours,
            f"{points / ours / 1e6:.1f} Mpt/s",
            f"x{reference / ours:.0f}",
        )
        row(
            "  reference: struct loop (scaled)",
            "",
            reference,
            f"{points / reference / 1e6:.2f} Mpt/s",
            "1",
        )


def bench_lzf(repeats: int) -> None:
    path = DATA / "real" / "kinect2_stairs.pcd"
    if not path.is_file():
        return
    raw = path.read_bytes()
    body = raw[raw.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n") :]
    size = struct.unpack("<I", body[:4])[0]
    payload = body[8 : 8 + size]
    ours = median_time(lambda: _lzf_decompress_python(payload), repeats)
    out_size = len(_lzf_decompress_python(payload))
    reference = median_time(lambda: lzf_bytewise(payload), 1)
    assert lzf_bytewise(payload) == _lzf_decompress_python(payload)
    row(
        "LZF decode Kinect PCD (pure Python)",
        f"{out_size >> 20} MiB",
        ours,
        f"{out_size / ours / 1e6:.1f} MB/s",
        f"x{reference / ours:.1f}",
    )
    row(
        "  reference: byte-at-a-time decoder",
        "",
        reference,
        f"{out_size / reference / 1e6:.1f} MB/s",
        "1",
    )


def bench_reader(repeats: int) -> None:
    from rosbags.highlevel import AnyReader

    for name in ("luminar_lidar_odom.bag", "ouster_os1_ros1.mcap"):
        path = DATA / "real" / name
        if not path.is_file():
            continue

        def ours(p=path) -> int:
            with open_log(p) as log:
                return sum(1 for _ in log.messages())

        count = ours()
        ours_time = median_time(ours, repeats)
        label = f"open_log + decode all: {name}"
        if path.suffix == ".bag":

            def reference(p=path) -> int:
                with AnyReader([p]) as reader:
                    return sum(
                        1 for c, _, d in reader.messages() if reader.deserialize(d, c.msgtype)
                    )

            ref_time = median_time(reference, repeats)
            row(
                label,
                f"{count} msgs",
                ours_time,
                f"{count / ours_time:.0f} msg/s",
                f"x{ref_time / ours_time:.2f}",
            )
            row(
                "  reference: rosbags AnyReader", "", ref_time, f"{count / ref_time:.0f} msg/s", "1"
            )
        else:
            row(
                label,
                f"{count} msgs",
                ours_time,
                f"{count / ours_time:.0f} msg/s",
                "(rosbags: refuses)",
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print(f"{'operation':<38} {'size':>12} {'median':>13} {'throughput':>14} {'vs reference':>12}")
    bench_clouds(args.repeats)
    bench_lzf(max(1, args.repeats // 3))
    bench_reader(max(1, args.repeats // 2))


if __name__ == "__main__":
    main()
