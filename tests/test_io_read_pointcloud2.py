"""PointCloud2 decoding/encoding for many layouts, checked against a struct-based reference."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gridmap.errors import MessageConversionError
from gridmap.io.pointcloud2 import (
    array_to_pointcloud2,
    pointcloud2_to_array,
)
from gridmap.io.reader import open_log
from gridmap.io.typestore import get_typestore

STRUCT_CODES = {1: "b", 2: "B", 3: "h", 4: "H", 5: "i", 6: "I", 7: "f", 8: "d"}


def reference_points(msg) -> dict[str, list]:
    """Per-point struct.unpack of every field: slow, obviously correct."""
    order = ">" if msg.is_bigendian else "<"
    data = bytes(msg.data)
    out: dict[str, list] = {f.name: [] for f in msg.fields}
    for row in range(msg.height):
        for col in range(msg.width):
            base = row * msg.row_step + col * msg.point_step
            for f in msg.fields:
                code = STRUCT_CODES[f.datatype]
                if f.name in ("rgb", "rgba"):
                    code = "I"
                out[f.name].append(struct.unpack_from(order + code, data, base + f.offset)[0])
    return out


@pytest.fixture(params=[1, 2])
def store(request):
    return get_typestore(request.param)


def test_round_trip_layouts(store) -> None:
    rng = np.random.default_rng(0)
    xyz = rng.normal(size=(50, 3))
    colors = rng.integers(0, 2**24, size=50)
    intensity = rng.random(50).astype(np.float32)
    ring = rng.integers(0, 64, size=50).astype(np.uint16)
    for big_endian in (False, True):
        for dtype in (np.float32, np.float64):
            for step in (None, 64):
                msg = array_to_pointcloud2(
                    store,
                    xyz,
                    frame_id="lidar",
                    stamp=12_000_000_001,
                    colors=colors,
                    fields={"intensity": intensity, "ring": ring},
                    dtype=dtype,
                    big_endian=big_endian,
                    point_step=step,
                )
                assert msg.is_bigendian == big_endian
                cloud = pointcloud2_to_array(msg, dtype=np.float64)
                tol = 1e-6 if dtype == np.float32 else 0
                np.testing.assert_allclose(cloud.xyz, xyz, rtol=tol, atol=tol)
                np.testing.assert_array_equal(cloud.colors, colors)
                np.testing.assert_array_equal(cloud.fields["intensity"], intensity)
                np.testing.assert_array_equal(cloud.fields["ring"], ring)
                assert cloud.fields["ring"].dtype == np.uint16
                assert cloud.frame_id == "lidar"
                assert cloud.stamp == 12_000_000_001
                ref = reference_points(msg)
                np.testing.assert_allclose(cloud.xyz[:, 0], ref["x"], rtol=1e-6)
                np.testing.assert_array_equal(cloud.colors, ref["rgb"])


def test_serialized_round_trip(store) -> None:
    xyz = np.arange(30, dtype=np.float32).reshape(10, 3) + 1
    msg = array_to_pointcloud2(store, xyz, frame_id="f", big_endian=True)
    if "seq" in [n for n, _ in store.fielddefs["std_msgs/msg/Header"][1]]:
        raw = store.serialize_ros1(msg, "sensor_msgs/msg/PointCloud2")
        back = store.deserialize_ros1(raw, "sensor_msgs/msg/PointCloud2")
    else:
        raw = store.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2")
        back = store.deserialize_cdr(raw, "sensor_msgs/msg/PointCloud2")
    np.testing.assert_array_equal(pointcloud2_to_array(back).xyz, xyz)


def test_organized_cloud_with_nans_zeros_and_row_padding(store) -> None:
    xyz = np.ones((4, 5, 3), dtype=np.float32) * np.arange(20, dtype=np.float32).reshape(4, 5, 1)
    xyz[0, 0] = 0.0  # all-zero "no return" (also point 0 is naturally zero)
    xyz[1, 2, 1] = np.nan
    xyz[3, 4] = [0.0, 0.0, 5.0]  # one zero coordinate is a real point
    msg = array_to_pointcloud2(store, xyz)
    assert (msg.height, msg.width) == (4, 5)
    # add 7 bytes of padding at the end of each row
    rows = np.asarray(msg.data).reshape(4, msg.row_step)
    padded = np.concatenate([rows, np.full((4, 7), 0xAB, np.uint8)], axis=1)
    msg.data = padded.reshape(-1)
    msg.row_step += 7
    cloud = pointcloud2_to_array(msg)
    expected = np.delete(np.arange(20), [0, 7])
    np.testing.assert_array_equal(cloud.index, expected)
    np.testing.assert_array_equal(cloud.xyz, xyz.reshape(-1, 3)[expected])
    assert (cloud.height, cloud.width) == (4, 5)
    kept = pointcloud2_to_array(msg, remove_nans=False, remove_zeros=False)
    assert len(kept) == 20


def test_rgba_float_field_and_separate_channels() -> None:
    store = get_typestore(2)
    point_field = store.types["sensor_msgs/msg/PointField"]
    xyz = np.array([[1, 2, 3], [4, 5, 6]], dtype="<f4")
    rgba = np.array([0x80FF1020, 0xFF000102], dtype="<u4")
    record = np.zeros(
        2,
        dtype={
            "names": ["x", "y", "z", "rgba"],
            "formats": ["<f4"] * 3 + ["<u4"],
            "offsets": [0, 4, 8, 16],
            "itemsize": 32,
        },
    )
    for i, name in enumerate("xyz"):
        record[name] = xyz[:, i]
    record["rgba"] = rgba
    msg = array_to_pointcloud2(store, xyz)
    msg.fields = [
        point_field(name=n, offset=o, datatype=7, count=1)
        for n, o in (("x", 0), ("y", 4), ("z", 8), ("rgba", 16))
    ]
    msg.point_step, msg.row_step = 32, 64
    msg.data = np.frombuffer(record.tobytes(), np.uint8)
    cloud = pointcloud2_to_array(msg)
    np.testing.assert_array_equal(cloud.colors, [0xFF1020, 0x000102])  # alpha dropped
    assert cloud.fields == {}

    # separate float r, g, b channels in [0, 1]
    msg = array_to_pointcloud2(
        store,
        xyz,
        fields={
            "r": np.array([1.0, 0.0], np.float32),
            "g": np.array([0.0, 0.5], np.float32),
            "b": np.array([0.0, 1.0], np.float32),
        },
    )
    cloud = pointcloud2_to_array(msg)
    np.testing.assert_array_equal(cloud.rgb, [[255, 0, 0], [0, 127, 255]])


def test_missing_xyz_names_the_fields() -> None:
    store = get_typestore(2)
    msg = array_to_pointcloud2(store, np.zeros((3, 3)))
    msg.fields = [f for f in msg.fields if f.name == "x"]
    with pytest.raises(MessageConversionError, match="no field y, z"):
        pointcloud2_to_array(msg)


def test_short_data_is_an_error() -> None:
    store = get_typestore(2)
    msg = array_to_pointcloud2(store, np.ones((3, 3)))
    msg.data = msg.data[:-1]
    with pytest.raises(MessageConversionError, match="bytes"):
        pointcloud2_to_array(msg)


def test_odd_point_step_15_with_rgb(shared_data: Path) -> None:
    with open_log(shared_data / "formats" / "odd_pointcloud_layouts.bag") as log:
        msg = log.first_message("/pointcloud").msg
    assert msg.point_step == 15
    cloud = pointcloud2_to_array(msg, remove_zeros=False, remove_nans=False)
    ref = reference_points(msg)
    np.testing.assert_array_equal(
        cloud.xyz, np.array([ref["x"], ref["y"], ref["z"]]).T.astype(np.float32)
    )
    expected = (np.array(ref["r"]) << 16) | (np.array(ref["g"]) << 8) | np.array(ref["b"])
    np.testing.assert_array_equal(cloud.colors, expected)
    assert len(cloud) == 100


def test_luminar_clouds_have_about_36k_finite_points(shared_data: Path) -> None:
    counts = []
    with open_log(shared_data / "real" / "luminar_lidar_odom.bag") as log:
        for record in log.messages("/luminar_pointcloud"):
            cloud = pointcloud2_to_array(record.msg)
            raw = np.frombuffer(bytes(record.msg.data), "<f4").reshape(-1, 8)[:, :3]
            assert len(cloud) == int(np.isfinite(raw).all(axis=1).sum())
            assert set(cloud.fields) == {"intensity", "time_sec", "time_nsec", "laser_id"}
            assert cloud.frame_id == "luminar_lidar"
            counts.append(len(cloud))
    assert len(counts) == 5
    assert all(35_000 < c < 37_000 for c in counts)


def test_ouster_organized_clouds_drop_zero_points(shared_data: Path) -> None:
    with open_log(shared_data / "real" / "ouster_os1_ros1.mcap") as log:
        records = list(log.messages("/os1_cloud_node/points"))
    assert len(records) == 2
    for record in records:
        msg = record.msg
        assert (msg.height, msg.width, msg.point_step) == (64, 2048, 48)
        raw = np.frombuffer(bytes(msg.data), "<f4").reshape(-1, 12)[:, :3]
        nonzero = (raw != 0).any(axis=1) & np.isfinite(raw).all(axis=1)
        cloud = pointcloud2_to_array(msg)
        assert 0 < len(cloud) == int(nonzero.sum()) < 64 * 2048
        np.testing.assert_array_equal(cloud.index, np.flatnonzero(nonzero))
        assert not (cloud.xyz == 0).all(axis=1).any()
        assert cloud.fields["ring"].dtype == np.uint8


FIELD_TYPES = ["i1", "u1", "i2", "u2", "i4", "u4", "f4", "f8"]


@settings(max_examples=60, deadline=None)
@given(
    count=st.integers(0, 40),
    rows=st.sampled_from([1, 2, 4]),
    coord=st.sampled_from([np.float32, np.float64]),
    big_endian=st.booleans(),
    extra=st.lists(st.sampled_from(FIELD_TYPES), max_size=4),
    padding=st.integers(0, 9),
    seed=st.integers(0, 2**16),
)
def test_round_trip_property(*, count, rows, coord, big_endian, extra, padding, seed) -> None:
    """Any mix of field types, byte order and padding decodes to what was encoded, and agrees
    with the per-point struct reference."""
    store = get_typestore(2)
    rng = np.random.default_rng(seed)
    count -= count % rows
    xyz = rng.normal(size=(count, 3)) * 100
    fields = {}
    for i, kind in enumerate(extra):
        info = np.iinfo(kind) if kind[0] in "iu" else None
        values = (
            rng.integers(info.min, info.max, count, endpoint=True)
            if info
            else rng.normal(size=count)
        )
        fields[f"f{i}"] = values.astype(kind)
    packed = 3 * np.dtype(coord).itemsize + sum(np.dtype(k).itemsize for k in extra)
    msg = array_to_pointcloud2(
        store,
        xyz.reshape(rows, -1, 3) if count else xyz,
        fields=fields,
        dtype=coord,
        big_endian=big_endian,
        point_step=packed + padding,
    )
    cloud = pointcloud2_to_array(msg, dtype=None, remove_zeros=False)
    np.testing.assert_array_equal(cloud.xyz, xyz.astype(coord))
    assert cloud.xyz.dtype == np.dtype(coord)
    for name, values in fields.items():
        np.testing.assert_array_equal(cloud.fields[name], values)
        assert cloud.fields[name].dtype == values.dtype
    if count:
        ref = reference_points(msg)
        np.testing.assert_array_equal(cloud.xyz[:, 2], np.asarray(ref["z"], dtype=coord))


@settings(max_examples=60, deadline=None)
@given(
    count=st.integers(1, 3000),
    coord=st.sampled_from([np.float32, np.float64]),
    big_endian=st.booleans(),
    padding=st.sampled_from([0, 4]),
    colors=st.booleans(),
    bad_fraction=st.sampled_from([0.0, 0.001, 0.05, 0.5]),
    clustered=st.booleans(),
    remove_nans=st.booleans(),
    remove_zeros=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_invalid_points_are_dropped_exactly_as_a_per_coordinate_mask(
    *,
    count,
    coord,
    big_endian,
    padding,
    colors,
    bad_fraction,
    clustered,
    remove_nans,
    remove_zeros,
    seed,
) -> None:
    """NaN/inf coordinates, points at (0, 0, 0) or -0.0, sums that overflow or cancel: the kept
    points, their order, index and colours equal a plain boolean mask over x, y and z."""
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(count, 3)) * 10
    n_bad = int(bad_fraction * count)
    if clustered and n_bad:
        start = int(rng.integers(0, count - n_bad + 1))
        bad = np.arange(start, start + n_bad)
    else:
        bad = rng.choice(count, n_bad, replace=False)
    specials = np.array(
        [[np.nan, 0, 0], [0, np.inf, 1], [0, 0, 0], [-0.0, 0, -0.0], [1, -1, 0], [0, 0, -np.inf]]
    )
    xyz[bad] = specials[rng.integers(0, len(specials), bad.size)]
    big = np.finfo(coord).max / 2
    xyz[rng.integers(0, count)] = [big, big, big]  # finite, but the sum overflows
    rgb = rng.integers(0, 2**24, count).astype(np.uint32)
    msg = array_to_pointcloud2(
        get_typestore(2),
        xyz.astype(coord),
        dtype=coord,
        big_endian=big_endian,
        colors=rgb if colors else None,
        point_step=3 * np.dtype(coord).itemsize + 4 * colors + padding,
    )
    cloud = pointcloud2_to_array(
        msg, dtype=None, remove_nans=remove_nans, remove_zeros=remove_zeros
    )
    values = xyz.astype(coord)
    keep = np.ones(count, dtype=bool)
    if remove_nans:
        keep &= np.isfinite(values).all(axis=1)
    if remove_zeros:
        keep &= (values != 0).any(axis=1)
    np.testing.assert_array_equal(cloud.index, np.flatnonzero(keep))
    np.testing.assert_array_equal(cloud.xyz, values[keep])
    assert cloud.xyz.flags.c_contiguous and cloud.xyz.dtype == np.dtype(coord)
    if colors:
        np.testing.assert_array_equal(cloud.colors, rgb[keep])
    else:
        assert cloud.colors is None


def test_copy_false_gives_a_read_only_view_only_when_nothing_is_removed(store) -> None:
    xyz = np.arange(60, dtype=np.float32).reshape(20, 3)
    xyz[4, 1] = np.nan
    msg = array_to_pointcloud2(store, xyz)
    data = np.asarray(msg.data)
    cloud = pointcloud2_to_array(msg, remove_nans=False, remove_zeros=False, copy=False)
    view = cloud.xyz
    assert cloud.index is None  # point k is pixel k
    np.testing.assert_array_equal(view, xyz)
    assert np.shares_memory(view, data) and not view.flags.writeable
    copied = pointcloud2_to_array(msg, remove_nans=False, remove_zeros=False).xyz
    assert not np.shares_memory(copied, data) and copied.flags.writeable
    filtered = pointcloud2_to_array(msg, copy=False).xyz  # a point removed: always a new array
    assert len(filtered) == 19 and not np.shares_memory(filtered, data)
