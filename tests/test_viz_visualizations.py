"""grid_map_visualization types and YAML, logged to Rerun and read back."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest
import yaml

from gridmap.errors import ConfigError
from gridmap.grid_map import GridMap
from gridmap.viz import RecordingContents, close_recording, new_recording, set_time
from gridmap.viz.visualizations import (
    VISUALIZATION_TYPES,
    load_visualization_config,
    make_visualization,
    parse_visualization_config,
)

# grid_map_demos' own configs (ROS 2 name list; ROS 1 namespaced under the node).
SIMPLE_DEMO_ROS2 = """
grid_map_visualization:
  ros__parameters:
    grid_map_topic: /grid_map
    grid_map_visualizations: [elevation_points, elevation_grid]
    elevation_points:
      type: point_cloud
      params:
        layer: elevation
    elevation_grid:
      type: occupancy_grid
      params:
        layer: elevation
        data_min: 0.08
        data_max: -0.16
"""
IMAGE_DEMO_ROS1 = """
image_to_gridmap_demo:
  resolution: 0.03
grid_map_visualization:
  grid_map_topic: /image_to_gridmap_demo/grid_map
  grid_map_visualizations:
    - name: elevation_points
      type: point_cloud
      params:
        layer: elevation
    - name: flat_grid
      type: flat_point_cloud
      params:
        height: 0.0
"""


def small_map() -> GridMap:
    m = GridMap(["elevation", "normal_x", "normal_y", "normal_z"])
    m.set_geometry((0.4, 0.3), 0.1, (1.0, 2.0))
    x, y = m.cell_positions()
    m["elevation"][...] = 0.5 * (x - 1.0) + (y - 2.0)
    m["elevation"][0, 0] = np.nan
    m["normal_x"][...] = 0.0
    m["normal_y"][...] = 0.6
    m["normal_z"][...] = 0.8
    m["normal_z"][1, 1] = np.nan
    return m


def visualize(tmp_path, visualization, grid_map):
    path = tmp_path / "vis.rrd"
    rec = new_recording("test", path)
    set_time(rec, 1)
    visualization.visualize(rec, f"world/map/{visualization.name}", grid_map)
    close_recording(rec)
    return RecordingContents(path)


def test_grid_map_demo_configs_parse_in_both_ros_forms():
    config = parse_visualization_config(yaml.safe_load(SIMPLE_DEMO_ROS2))
    assert config.grid_map_topic == "/grid_map"
    assert [(v.name, v.type_name) for v in config.visualizations] == [
        ("elevation_points", "point_cloud"),
        ("elevation_grid", "occupancy_grid"),
    ]
    assert config.visualizations[1].params["data_max"] == -0.16
    config = parse_visualization_config(yaml.safe_load(IMAGE_DEMO_ROS1))
    assert [v.type_name for v in config.visualizations] == ["point_cloud", "flat_point_cloud"]
    assert config.visualizations[1].params["height"] == 0.0


def test_defaults_are_grid_map_visualization_defaults():
    vectors = make_visualization("n", "vectors", {"layer_prefix": "normal_", "position_layer": "e"})
    assert vectors.params["scale"] == 1.0
    assert vectors.params["line_width"] == 0.003
    assert vectors.params["color"] == 65280
    region = make_visualization("r", "map_region")
    assert region.params == {"line_width": 0.003, "color": 16777215}
    cells = make_visualization("c", "grid_cells", {"layer": "e"})
    assert cells.params["lower_threshold"] == -math.inf
    assert cells.params["upper_threshold"] == math.inf


def test_unknown_type_names_it_and_the_valid_types(tmp_path):
    path = tmp_path / "vis.yaml"
    path.write_text("grid_map_visualizations:\n  - {name: x, type: heightmap, params: {}}\n")
    with pytest.raises(ConfigError) as info:
        load_visualization_config(path)
    message = str(info.value)
    assert str(path) in message
    assert "'heightmap'" in message
    for name in (
        "point_cloud",
        "flat_point_cloud",
        "vectors",
        "occupancy_grid",
        "grid_cells",
        "map_region",
    ):
        assert name in message


@pytest.mark.parametrize(
    ("params", "pattern"),
    [
        ({}, "missing required parameter 'layer'"),
        ({"layer": "elevation", "colour": 3}, r"unknown parameter\(s\) colour; valid parameters"),
        ({"layer": 3}, "'layer' must be str"),
        ({"layer": "elevation", "flat": "yes"}, "'flat' must be bool"),
    ],
)
def test_bad_parameters_are_named(params, pattern):
    with pytest.raises(ConfigError, match=pattern):
        make_visualization("points", "point_cloud", params)


def test_bad_files_are_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_visualization_config(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("grid_map_visualizations: [\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_visualization_config(bad)
    bad.write_text("something: else\n")
    with pytest.raises(ConfigError, match="no 'grid_map_visualizations'"):
        load_visualization_config(bad)


def test_layer_the_map_lacks_names_layer_and_map_layers(tmp_path):
    config = parse_visualization_config(
        {
            "grid_map_visualizations": [
                {"name": "p", "type": "point_cloud", "params": {"layer": "traversability"}}
            ]
        }
    )
    with pytest.raises(ConfigError, match=r"'traversability'.*elevation, normal_x"):
        config.check(small_map())


def test_point_cloud_is_every_finite_cell_at_its_value(tmp_path):
    m = small_map()
    contents = visualize(
        tmp_path, make_visualization("p", "point_cloud", {"layer": "elevation"}), m
    )
    points = contents.array("world/map/p", "Points3D:positions")
    x, y = m.cell_positions()
    finite = np.isfinite(m["elevation"])
    expected = np.stack([x[finite], y[finite], m["elevation"][finite]], 1)
    assert len(points) == finite.sum() == m.size.prod() - 1
    np.testing.assert_allclose(np.sort(points, axis=0), np.sort(expected, axis=0), atol=1e-6)
    flat = visualize(
        tmp_path, make_visualization("p", "point_cloud", {"layer": "elevation", "flat": True}), m
    )
    assert np.all(flat.array("world/map/p", "Points3D:positions")[:, 2] == 0.0)


def test_flat_point_cloud_is_every_cell_at_the_height(tmp_path):
    m = small_map()
    contents = visualize(tmp_path, make_visualization("f", "flat_point_cloud", {"height": -0.5}), m)
    points = contents.array("world/map/f", "Points3D:positions")
    assert len(points) == m.size.prod()  # grid_map adds a constant layer: every cell is valid
    np.testing.assert_allclose(points[:, 2], -0.5)


def test_vectors_start_at_position_layer_and_scale(tmp_path):
    m = small_map()
    vis = make_visualization(
        "n", "vectors", {"layer_prefix": "normal_", "position_layer": "elevation", "scale": 0.5}
    )
    contents = visualize(tmp_path, vis, m)
    origins = contents.array("world/map/n", "Arrows3D:origins")
    vectors = contents.array("world/map/n", "Arrows3D:vectors")
    # cells with a valid position and a valid vector: all but (0, 0) and (1, 1)
    assert len(origins) == m.size.prod() - 2
    np.testing.assert_allclose(vectors, np.tile([0.0, 0.3, 0.4], (len(vectors), 1)), atol=1e-6)
    indices, inside = m.get_indices(origins[:, :2])
    assert inside.all()
    np.testing.assert_allclose(
        origins[:, 2], m["elevation"][indices[:, 0], indices[:, 1]], atol=1e-6
    )
    assert contents.values("world/map/n", "Arrows3D:colors")[-1] == [0x00FF00FF]


def test_occupancy_grid_cells_follow_the_ros_layout(tmp_path):
    m = small_map()
    vis = make_visualization(
        "o", "occupancy_grid", {"layer": "elevation", "data_min": -0.2, "data_max": 0.2}
    )
    contents = visualize(tmp_path, vis, m)
    data = np.asarray(contents.scalar("world/map/o", "GridMap:data"), dtype=np.uint8).view(np.int8)
    fmt = contents.scalar("world/map/o", "GridMap:format")
    nx, ny = m.size
    assert (fmt["width"], fmt["height"]) == (nx, ny)
    grid = data.reshape(ny, nx)
    # ROS OccupancyGrid: data[row * width + col], (0, 0) at the min-x/min-y corner.
    x0, y0 = m.position - 0.5 * m.length + 0.5 * m.resolution
    for row, col in [(0, 0), (0, 3), (2, 1), (ny - 1, nx - 1)]:
        x, y = x0 + col * m.resolution, y0 + row * m.resolution
        value = m.at_position("elevation", (x, y))
        expected = -1 if np.isnan(value) else int(np.clip((value + 0.2) / 0.4, 0, 1) * 100)
        assert grid[row, col] == expected, (row, col)
    translation = contents.scalar("world/map/o", "GridMap:translation")
    np.testing.assert_allclose(translation, [*(m.position - 0.5 * m.length), 0.0])
    assert contents.scalar("world/map/o", "GridMap:cell_size") == pytest.approx(0.1)


def test_grid_cells_are_the_cells_within_the_thresholds(tmp_path):
    m = small_map()
    vis = make_visualization(
        "g", "grid_cells", {"layer": "elevation", "lower_threshold": 0.0, "upper_threshold": 0.1}
    )
    contents = visualize(tmp_path, vis, m)
    centres = contents.array("world/map/g", "Boxes3D:centers")
    values = m["elevation"]
    expected = int(((values >= 0.0) & (values <= 0.1)).sum())
    assert 0 < len(centres) == expected < m.size.prod()
    indices, _ = m.get_indices(centres[:, :2])
    picked = values[indices[:, 0], indices[:, 1]]
    assert ((picked >= 0.0) & (picked <= 0.1)).all()


def test_map_region_is_the_border_in_the_given_colour(tmp_path):
    m = small_map()
    contents = visualize(tmp_path, make_visualization("r", "map_region", {"color": 0x3232FF}), m)
    strip = np.asarray(contents.array("world/map/r", "LineStrips3D:strips")[0])
    np.testing.assert_allclose(strip[0], [1.2, 2.15, 0.0])
    np.testing.assert_allclose(strip[2], [0.8, 1.85, 0.0])
    assert contents.values("world/map/r", "LineStrips3D:colors")[-1] == [0x3232FFFF]


def test_height_field_type_logs_the_mesh(tmp_path):
    m = small_map()
    contents = visualize(tmp_path, make_visualization("h", "height_field", {}), m)
    vertices = contents.array("world/map/h", "Mesh3D:vertex_positions")
    assert len(vertices) == np.isfinite(m["elevation"]).sum()


def test_every_type_is_registered():
    assert set(VISUALIZATION_TYPES) == {
        "point_cloud",
        "flat_point_cloud",
        "vectors",
        "occupancy_grid",
        "grid_cells",
        "map_region",
        "height_field",
    }


def test_example_config_in_docs_parses():
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "docs" / "examples" / "visualization.yaml"
    config = load_visualization_config(path)
    assert config.grid_map_topic == "/grid_map"
    assert "map_region" in [v.type_name for v in config.visualizations]


def test_duplicate_names_are_rejected():
    text = textwrap.dedent("""
        grid_map_visualizations:
          - {name: a, type: map_region}
          - {name: a, type: map_region}
    """)
    with pytest.raises(ConfigError, match="duplicate"):
        parse_visualization_config(yaml.safe_load(text))
