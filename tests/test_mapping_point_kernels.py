"""The compiled per-point front end against the numpy reference functions, bit for bit.

The reference chains the public functions of ``point_filter`` and ``sensor_models`` with the
core's ``GridMap.get_indices`` and the float32 transform ``((x·r0 + t) + y·r1) + z·r2``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gridmap.colors import pack_rgb, unpack_rgb
from gridmap.grid_map import GridMap
from gridmap.mapping import (
    ElevationMapper,
    MappingConfig,
    SensorProcessorConfig,
    point_filter,
    sensor_models,
)
from gridmap.mapping import point_kernels as pk
from gridmap.mapping.mapper import RAW_LAYERS
from gridmap.mapping.measurement_update import measurement_update

KINECT = sensor_models.sensor_preset("kinect_nguyen_et_al")
SENSORS = {
    "structured_light": SensorProcessorConfig(
        type="structured_light",
        cutoff_min_depth=0.35,
        cutoff_max_depth=3.0,
        normal_factor_a=0.0012,
        normal_factor_b=0.0019,
        normal_factor_c=0.4,
        lateral_factor=0.001376915,
        ignore_points_below=-0.4,
        ignore_points_above=0.7,
    ),
    "structured_light_power": SensorProcessorConfig(
        type="structured_light",
        cutoff_min_depth=0.2,
        normal_factor_a=0.003,
        normal_factor_b=0.015,
        normal_factor_c=0.25,
        normal_factor_d=0.002,
        normal_factor_e=1.37,
        lateral_factor=0.04,
    ),
    "laser": SensorProcessorConfig(
        type="laser", min_radius=0.018, beam_angle=0.0006, beam_constant=0.0015
    ),
    "perfect": SensorProcessorConfig(type="perfect", ignore_points_above=0.25),
    "stereo": SensorProcessorConfig(
        type="stereo",
        cutoff_min_depth=0.3,
        cutoff_max_depth=3.5,
        depth_to_disparity_factor=60.0,
        p_1=1e-3,
        p_2=2e-4,
        p_3=0.4,
        p_4=280.0,
        p_5=3e-5,
        lateral_factor=0.002,
    ),
}
H, W = 40, 50  # the organized clouds


def reference_transform(points: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """(N, 3) float32 map-frame points: ((x·r0 + t) + y·r1) + z·r2 with float32 constants."""
    p = np.asarray(points, dtype=np.float32)
    r = np.asarray(transform, dtype=np.float64)[:3].astype(np.float32)
    rows = [
        ((p[:, 0] * r[k, 0] + r[k, 3]) + p[:, 1] * r[k, 1]) + p[:, 2] * r[k, 2] for k in (0, 1, 2)
    ]
    return np.stack(rows, axis=1)


def reference_front_end(  # noqa: PLR0917
    points, colors, cfg, grid, sensor_to_map, base_to_map, rot_cov=None, width=W, pixels=None
):
    """The front end from the numpy reference functions: (cells, z, variances, colours, counts)."""
    pts = np.asarray(points).reshape(-1, 3).astype(np.float32)
    idx = np.arange(len(pts))
    counts = []
    if pixels is None:  # voxel-grid output: known valid, its own pixel coordinates
        idx = idx[point_filter.valid_point_mask(pts)]
    counts.append(len(idx))
    if cfg.type in ("structured_light", "stereo"):
        idx = idx[
            point_filter.depth_cutoff_mask(pts[idx], cfg.cutoff_min_depth, cfg.cutoff_max_depth)
        ]
    counts.append(len(idx))
    world = reference_transform(pts[idx], sensor_to_map)
    keep = point_filter.height_limit_mask(
        world[:, 2], float(base_to_map[2, 3]), cfg.ignore_points_below, cfg.ignore_points_above
    )
    idx, world = idx[keep], world[keep]
    counts.append(len(idx))
    rows = cols = None
    if cfg.type == "stereo":
        rows, cols = np.divmod(idx, width) if pixels is None else (pixels[0][idx], pixels[1][idx])
    levers = world.astype(np.float64) - base_to_map[:3, 3]
    var = sensor_models.point_variances(
        cfg,
        pts[idx],
        sensor_to_map[:3, :3],
        levers,
        rot_cov,
        pixel_rows=rows,
        pixel_cols=cols,
        image_height=H,
    )
    good = np.isfinite(var) & (var >= 0)
    idx, world, var = idx[good], world[good], var[good]
    counts.append(len(idx))
    ij, inside = grid.get_indices(world[:, :2].astype(np.float64))
    idx, world, var, ij = idx[inside], world[inside], var[inside], ij[inside]
    counts.append(len(idx))
    cells = ij[:, 0] * int(grid.size[1]) + ij[:, 1]
    col = None if colors is None else np.asarray(colors).reshape(-1)[idx]
    return cells, world[:, 2], var.astype(np.float32), col, counts


def _rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _pose(rotation: np.ndarray, translation) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = translation
    return t


def _grid(position=(0.0, 0.0), moved_to=None) -> GridMap:
    m = GridMap(["elevation"])
    m.set_geometry((2.3, 1.7), 0.05, position)
    if moved_to is not None:
        m.move(moved_to)
    return m


def _cloud(rng: np.random.Generator, n: int = H * W, spread: float = 2.5) -> np.ndarray:
    """Sensor-frame points: a spread over and beyond the map, with invalid and extreme rows."""
    pts = np.column_stack(
        [rng.uniform(-spread, spread, n), rng.uniform(-spread, spread, n), rng.uniform(-0.5, 4, n)]
    )
    k = rng.permutation(n)
    pts[k[:40], rng.integers(0, 3, 40)] = np.nan
    pts[k[40:60]] = 0.0
    pts[k[60:70], 1] = np.inf
    pts[k[70:80]] = 1e-23  # |p|² underflows in float32: no valid point
    pts[k[80:90], 0] = 1e20  # |p|² overflows
    pts[k[90:100]] = [-0.0, 0.0, 1e-20]  # tiny but valid
    pts[k[100:110], 2] = 0.0  # zero depth (stereo: infinite disparity)
    return pts.astype(np.float32)


def _transforms(rng: np.random.Generator):
    sensor_to_base = _pose(_rotation(-1.9, 0.05, -1.5), (0.2, 0.0, 0.9))
    base_to_map = _pose(_rotation(*rng.normal(0, 0.1, 2), rng.uniform(-3, 3)), (0.4, -0.3, 0.15))
    return base_to_map @ sensor_to_base, base_to_map


ROT_COV = np.array([[2e-4, 5e-5, 1e-5], [5e-5, 3e-4, 0.0], [1e-5, 0.0, 1e-3]])


def _bits(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float32).view(np.uint32)


def _check(result: pk.FrontEndResult, ref, *, max_ulp: int = 0) -> None:
    cells, z, var, col, counts = ref
    got = [
        result.points_finite,
        result.points_after_depth,
        result.points_after_height,
        result.points_valid_variance,
        result.points_in_map,
    ]
    assert got == counts
    assert result.cells.dtype == np.int32
    assert np.array_equal(result.cells, cells)
    assert np.array_equal(_bits(result.z), _bits(z))
    if max_ulp:
        np.testing.assert_array_max_ulp(result.variances, var, maxulp=max_ulp)
    else:
        assert np.array_equal(_bits(result.variances), _bits(var))
    if col is None:
        assert result.colors is None
    else:
        assert np.array_equal(_bits(result.colors), _bits(col))


@pytest.mark.parametrize("sensor", list(SENSORS))
@pytest.mark.parametrize("rot_cov", [None, ROT_COV], ids=["no_cov", "cov"])
def test_kernel_equals_the_numpy_reference(sensor, rot_cov):
    cfg = SENSORS[sensor]
    rng = np.random.default_rng(len(sensor) + (rot_cov is None))
    pts = _cloud(rng)
    colors = pack_rgb(rng.integers(0, 256, (len(pts), 3), dtype=np.uint8))
    sensor_to_map, base_to_map = _transforms(rng)
    grid = _grid(moved_to=(0.37, -0.52))
    assert tuple(grid.start_index) != (0, 0)
    result = pk.process_points(
        pts,
        colors,
        cfg,
        grid,
        sensor_to_map=sensor_to_map,
        base_to_map=base_to_map,
        rotation_covariance=rot_cov,
        image_shape=(H, W),
    )
    ref = reference_front_end(pts, colors, cfg, grid, sensor_to_map, base_to_map, rot_cov)
    assert 0 < ref[4][-1] < ref[4][0] < len(pts)  # some of each kind of point
    # the laser's reference projects the beam with BLAS (FMA, its own order): 1 ulp of float32
    _check(result, ref, max_ulp=1 if sensor == "laser" else 0)


def test_strided_read_only_unaligned_and_float64_inputs():
    """A view into a PointCloud2-like buffer (16-byte points), float64 points, no colours."""
    cfg = SENSORS["structured_light"]
    rng = np.random.default_rng(3)
    pts = _cloud(rng)
    sensor_to_map, base_to_map = _transforms(rng)
    grid = _grid(position=(0.1, 0.2))
    ref = reference_front_end(pts, None, cfg, grid, sensor_to_map, base_to_map, ROT_COV)
    record = np.zeros((len(pts), 4), dtype=np.float32)
    record[:, :3] = pts
    raw = b"\0" + record.tobytes()  # offset 1: float32 fields not 4-byte aligned
    view = np.ndarray((len(pts), 3), np.float32, buffer=raw, offset=1, strides=(16, 4))
    assert not view.flags.writeable and not view.flags.aligned
    for points in (view, pts.astype(np.float64).astype(np.float32), pts[::-1][::-1]):
        result = pk.process_points(
            points,
            None,
            cfg,
            grid,
            sensor_to_map=sensor_to_map,
            base_to_map=base_to_map,
            rotation_covariance=ROT_COV,
        )
        _check(result, ref)
    assert len(pk._front_end.signatures) == 1  # one compiled specialization serves them all


def test_empty_and_single_point_clouds():
    cfg = SensorProcessorConfig(type="structured_light", normal_factor_a=0.01)
    grid = _grid()
    eye = np.eye(4)
    eye[2, 3] = 1.0
    for pts, kept in (
        (np.zeros((0, 3), np.float32), 0),
        (np.array([[0.1, 0.2, 1.0]], np.float32), 1),
    ):
        result = pk.process_points(pts, None, cfg, grid, sensor_to_map=eye, base_to_map=np.eye(4))
        assert result.points_in_map == kept == len(result.cells)
    assert len(pk._front_end.signatures) == 1


def test_cell_edges_of_a_moved_map_match_the_core():
    """Map-frame positions on every cell edge and their float32 neighbours (axis-aligned mount)."""
    cfg = SensorProcessorConfig(type="perfect")
    for moved_to in ((0.37, -0.52), (812.3, -97.1)):
        grid = _grid(moved_to=moved_to)
        rng = np.random.default_rng(6)
        xy = (rng.uniform(-1.5, 1.5, (3000, 2)) + grid.position).astype(np.float32)
        k = np.arange(int(grid.size.max()) + 2)[:, None]
        edges = (grid.position + 0.5 * grid.length - grid.resolution * k).astype(np.float32)
        near = np.concatenate(
            [
                edges,
                np.nextafter(edges, np.float32(np.inf)),
                np.nextafter(edges, np.float32(-np.inf)),
            ]
        )
        xy = np.concatenate([xy, near, near[:, ::-1]])
        pts = np.column_stack([xy, np.ones(len(xy), np.float32)])
        mount = np.eye(4)  # map = sensor coordinates exactly (x·1 + 0 + y·0 + z·0)
        result = pk.process_points(pts, None, cfg, grid, sensor_to_map=mount, base_to_map=np.eye(4))
        idx, inside = grid.get_indices(xy.astype(np.float64))
        assert result.points_in_map == int(inside.sum()) > 0
        assert np.array_equal(result.cells, idx[inside, 0] * int(grid.size[1]) + idx[inside, 1])
        assert np.array_equal(result.z, np.ones(int(inside.sum()), np.float32))


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_far_points_are_outside_without_warnings():
    """Points millions of map lengths away (up to float32's |p|² limit) are simply outside."""
    grid = _grid(moved_to=(0.37, -0.52))
    rng = np.random.default_rng(7)
    far = rng.normal(0, 1, (2000, 2)) * 10.0 ** rng.integers(3, 19, (2000, 1))
    xy = np.concatenate([far, [[0.37, -0.52]]]).astype(np.float32)
    pts = np.column_stack([xy, np.ones(len(xy), np.float32)])
    cfg = SensorProcessorConfig(type="structured_light", normal_factor_a=0.01)
    result = pk.process_points(pts, None, cfg, grid, sensor_to_map=np.eye(4), base_to_map=np.eye(4))
    idx, _ = grid.get_indices(np.array([[0.37, -0.52]]))
    assert result.points_valid_variance == len(pts)
    assert list(result.cells) == [idx[0, 0] * int(grid.size[1]) + idx[0, 1]]


def test_given_pixels_and_no_validity_check():
    """The voxel grid's output: valid points with averaged (fractional) pixel coordinates."""
    cfg = SENSORS["stereo"]
    rng = np.random.default_rng(8)
    pts = _cloud(rng)
    pts = pts[point_filter.valid_point_mask(pts)]
    rows, cols = rng.uniform(0, H, len(pts)), rng.uniform(0, W, len(pts))
    sensor_to_map, base_to_map = _transforms(rng)
    grid = _grid()
    result = pk.process_points(
        pts,
        None,
        cfg,
        grid,
        sensor_to_map=sensor_to_map,
        base_to_map=base_to_map,
        image_shape=(H, W),
        pixel_rows=rows,
        pixel_cols=cols,
        check_valid=False,
    )
    ref = reference_front_end(pts, None, cfg, grid, sensor_to_map, base_to_map, pixels=(rows, cols))
    _check(result, ref)


@pytest.mark.parametrize("sensor", ["structured_light", "stereo"])
@pytest.mark.parametrize("voxel", [False, True])
def test_mapper_uses_the_reference_points(sensor, voxel):
    """add_point_cloud gives the raw map of the reference points fed to measurement_update."""
    cfg = SENSORS[sensor]
    sp = {f"sensor_processor/{k}": v for k, v in vars(cfg).items()}
    sp["sensor_processor/apply_voxelgrid_filter"] = voxel
    sp["sensor_processor/voxelgrid_filter_size"] = 0.08
    config = MappingConfig.from_dict(
        {
            "length_in_x": 2.3,
            "length_in_y": 1.7,
            "resolution": 0.05,
            **sp,
            "enable_visibility_cleanup": False,
        }
    )
    rng = np.random.default_rng(9)
    pts = _cloud(rng, spread=1.0).reshape(H, W, 3)
    colors = pack_rgb(rng.integers(0, 256, (H * W, 3), dtype=np.uint8))
    _, base_to_map = _transforms(rng)
    sensor_to_base = _pose(_rotation(-1.9, 0.05, -1.5), (0.2, 0.0, 0.9))
    mapper = ElevationMapper(config)
    stats = mapper.add_point_cloud(pts, 10**9, sensor_to_base, base_to_map, colors=colors)

    flat = pts.reshape(-1, 3)
    pixels, kept_colors, valid = None, colors, point_filter.valid_point_mask(flat)
    if voxel:  # the numpy voxel step the mapper runs first
        keep = np.flatnonzero(valid)
        rgb = unpack_rgb(colors[keep].view(np.uint32)).astype(np.float64)
        pix = np.stack(np.divmod(keep, W), axis=1)
        flat, (rgb, pix) = point_filter.voxel_grid(flat[keep], 0.08, rgb, pix)
        kept_colors = pack_rgb(np.rint(rgb).astype(np.uint8))
        pixels = (pix[:, 0], pix[:, 1])
    sensor_to_map = base_to_map @ sensor_to_base
    grid = mapper.raw_map  # its geometry (moved to the robot before the points were added)
    cells, z, var, col, counts = reference_front_end(
        flat, kept_colors, cfg, grid, sensor_to_map, base_to_map, pixels=pixels
    )
    assert stats.points_finite == int(valid.sum())
    assert stats.points_after_voxel == (len(flat) if voxel else int(valid.sum()))
    assert [
        stats.points_after_depth,
        stats.points_after_height,
        stats.points_valid_variance,
        stats.points_in_map,
    ] == counts[1:]
    assert stats.points_in_map > 100
    layers = {n: np.full(int(np.prod(grid.size)), np.nan, dtype=np.float32) for n in RAW_LAYERS}
    measurement_update(
        layers,
        cells,
        z,
        var,
        col,
        sensor_position=sensor_to_map[:3, 3],
        time_now=0.0,
        params=mapper._params,
    )
    mapper._clean(layers)
    for name in RAW_LAYERS:
        got = mapper.raw_map.get(name).reshape(-1)
        assert np.array_equal(got.view(np.uint32), layers[name].view(np.uint32)), name


def test_arrays_that_do_not_match_the_points_are_refused():
    cfg = SENSORS["stereo"]
    pts = np.ones((10, 3), np.float32)
    grid = _grid()
    common = {"sensor_to_map": np.eye(4), "base_to_map": np.eye(4)}
    with pytest.raises(ValueError, match="lengths"):
        pk.process_points(pts, np.zeros(9, np.float32), cfg, grid, image_shape=(2, 5), **common)
    with pytest.raises(ValueError, match="lengths"):
        pk.process_points(
            pts, None, cfg, grid, pixel_rows=np.zeros(10), pixel_cols=np.zeros(11), **common
        )
    short = (np.empty(9, np.int32), np.empty(10, np.float32), np.empty(10, np.float32), None)
    with pytest.raises(ValueError, match="lengths"):
        pk.process_points(pts, None, cfg, grid, image_shape=(2, 5), buffers=short, **common)
    with pytest.raises(ValueError, match="image shape"):
        pk.process_points(pts, None, cfg, grid, **common)
    with pytest.raises(ValueError, match="float32"):
        pk.process_points(pts.astype(np.float64), None, cfg, grid, image_shape=(2, 5), **common)
