"""Pure geometry and colours of the visualization: meshes, occupancy, cell centres, colour maps."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from gridmap.colors import pack_rgb, unpack_rgb
from gridmap.errors import ConfigError
from gridmap.grid_map import GridMap
from gridmap.viz.colormaps import (
    apply_colormap,
    color_value_to_rgba,
    get_colormap,
)
from gridmap.viz.geometry import (
    check_layer,
    height_field_mesh,
    map_border,
    to_occupancy,
    to_row_major_from_lower_left,
    unwrapped_cell_centres,
    unwrapped_layer,
)


def moved_map() -> GridMap:
    m = GridMap(["elevation"])
    m.set_geometry((0.5, 0.4), 0.1, (0.05, -0.02))
    m.move((0.23, 0.31))  # wraps the buffer in both directions
    assert not m.is_default_start_index()
    x, y = m.cell_positions()
    m["elevation"][...] = x + 10 * y
    return m


def test_cell_centres_agree_with_get_position_on_a_moved_map():
    m = moved_map()
    x, y = unwrapped_cell_centres(m)
    nx, ny = m.size
    for ui, uj in itertools.product(range(nx), range(ny)):
        buffer_index = ((ui + m.start_index[0]) % nx, (uj + m.start_index[1]) % ny)
        np.testing.assert_allclose((x[ui, uj], y[ui, uj]), m.get_position(buffer_index))


def test_unwrapped_layer_puts_max_x_max_y_cell_first():
    m = moved_map()
    values = unwrapped_layer(m, "elevation")
    top = m.position + 0.5 * m.length - 0.5 * m.resolution
    assert values[0, 0] == pytest.approx(top[0] + 10 * top[1], abs=1e-5)
    assert values[-1, 0] == pytest.approx(top[0] - 0.4 + 10 * top[1], abs=1e-5)


def reference_triangles(valid: np.ndarray) -> set[tuple[int, ...]]:
    """Triangles by a plain loop: the two halves of each 2×2 block whose 3 cells are valid."""
    out = set()
    nx, ny = valid.shape
    for i in range(nx - 1):
        for j in range(ny - 1):
            for tri in (((i, j), (i + 1, j), (i, j + 1)), ((i + 1, j), (i + 1, j + 1), (i, j + 1))):
                if all(valid[c] for c in tri):
                    out.add(tri)
    return out


def test_mesh_triangles_equal_a_loop_reference_and_skip_nan_cells():
    rng = np.random.default_rng(3)
    heights = rng.normal(size=(7, 9))
    heights[rng.random((7, 9)) < 0.25] = np.nan
    heights[2, 3] = np.inf
    x, y = np.meshgrid(-np.arange(7.0), -np.arange(9.0), indexing="ij")
    mesh = height_field_mesh(heights, x, y, 1.0)
    valid = np.isfinite(heights)
    assert len(mesh.vertices) == valid.sum()
    cells = [tuple(c) for c in mesh.cells]
    got = {tuple(cells[k] for k in tri) for tri in mesh.triangles}
    assert got == reference_triangles(valid)
    np.testing.assert_allclose(mesh.vertices[:, 2], heights[valid], rtol=1e-6)
    np.testing.assert_allclose(mesh.vertices[:, 0], x[valid])


def test_mesh_faces_point_up_and_normals_of_a_plane_are_its_normal():
    # z = 0.5 x + 0.25 y on cells 0.1 m apart: normal ∝ (−0.5, −0.25, 1).
    m = GridMap(["elevation"])
    m.set_geometry((0.6, 0.5), 0.1)
    x, y = m.cell_positions()
    m["elevation"][...] = 0.5 * x + 0.25 * y
    cx, cy = unwrapped_cell_centres(m)
    mesh = height_field_mesh(unwrapped_layer(m, "elevation"), cx, cy, m.resolution)
    v = mesh.vertices.astype(np.float64)
    a, b, c = (v[mesh.triangles[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)
    assert (face[:, 2] > 0).all()
    expected = np.array([-0.5, -0.25, 1.0]) / np.linalg.norm([-0.5, -0.25, 1.0])
    np.testing.assert_allclose(mesh.normals, np.tile(expected, (len(v), 1)), atol=1e-5)


def test_occupancy_scaling_as_grid_map_to_occupancy_grid():
    values = np.array([[0.0, 0.5, 1.0], [1.5, -1.0, np.nan]])
    np.testing.assert_array_equal(to_occupancy(values, 0.0, 1.0), [[0, 50, 100], [100, 0, -1]])
    # grid_map's simple_demo config inverts the range: data_min 0.08, data_max −0.16.
    np.testing.assert_array_equal(
        to_occupancy(np.array([0.08, -0.16, -0.04]), 0.08, -0.16), [0, 100, 50]
    )


def test_row_major_layout_starts_at_the_min_x_min_y_cell():
    m = moved_map()
    grid = to_row_major_from_lower_left(unwrapped_layer(m, "elevation"))
    nx, ny = m.size
    assert grid.shape == (ny, nx)  # rows along y, columns along x (OccupancyGrid)
    low = m.position - 0.5 * m.length + 0.5 * m.resolution
    assert grid[0, 0] == pytest.approx(low[0] + 10 * low[1], abs=1e-5)
    assert grid[0, 1] == pytest.approx(low[0] + 0.1 + 10 * low[1], abs=1e-5)  # next along +x
    assert grid[1, 0] == pytest.approx(low[0] + 10 * (low[1] + 0.1), abs=1e-5)  # next along +y


def test_map_border_is_the_closed_rectangle_of_the_map():
    m = moved_map()
    border = map_border(m)
    assert border.shape == (5, 3)
    np.testing.assert_allclose(border[0], border[-1])
    np.testing.assert_allclose(border[:, :2].min(axis=0), m.position - 0.5 * m.length)
    np.testing.assert_allclose(border[:, :2].max(axis=0), m.position + 0.5 * m.length)


def test_missing_layer_names_the_map_layers():
    with pytest.raises(ConfigError, match=r"'height'.*elevation"):
        check_layer(moved_map(), "height")


def test_colormap_alpha_follows_finiteness_and_gray_is_linear():
    values = np.array([0.0, 0.5, 1.0, np.nan, np.inf])
    rgba = apply_colormap(values, "gray", (0.0, 1.0))
    np.testing.assert_array_equal(rgba[:3, 0], [0, 128, 255])
    np.testing.assert_array_equal(rgba[:, 3], [255, 255, 255, 0, 0])


@pytest.mark.parametrize("name", ["turbo", "viridis", "jet", "rainbow", "gray"])
def test_colormaps_stay_in_range(name):
    rgb = get_colormap(name)(np.linspace(-0.5, 1.5, 101))
    assert rgb.shape == (101, 3)
    assert rgb.min() >= 0.0
    assert rgb.max() <= 1.0


def test_viridis_and_turbo_ends_match_the_published_maps():
    # viridis #440154 … #21918c (middle) … #fde725; turbo #30123b … #7a0403.
    viridis = get_colormap("viridis")(np.array([0.0, 0.5, 1.0])) * 255
    np.testing.assert_allclose(viridis, [[68, 1, 84], [33, 145, 140], [253, 231, 37]], atol=2)
    turbo = get_colormap("turbo")(np.array([0.0, 1.0])) * 255
    np.testing.assert_allclose(turbo, [[48, 18, 59], [122, 4, 3]], atol=1)


def test_unknown_colormap_lists_the_choices():
    with pytest.raises(ValueError, match="turbo"):
        get_colormap("sunset")


def test_packed_rgb_round_trip_and_color_parameter():
    rgb = np.array([[255, 0, 0], [20, 50, 230], [0, 0, 0]], dtype=np.uint8)
    np.testing.assert_array_equal(unpack_rgb(pack_rgb(rgb)), rgb)
    # grid_map_visualization's colour value 0xRRGGBB (e.g. its default green 65280).
    assert color_value_to_rgba(65280) == (0, 255, 0, 255)
    assert color_value_to_rgba(16777215) == (255, 255, 255, 255)
