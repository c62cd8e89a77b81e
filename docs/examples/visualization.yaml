# grid_map_visualization config for `gridmap view LOG --config docs/examples/visualization.yaml`.
# Same format as grid_map_visualization's YAML (ROS 1 list shown; the ROS 2 form
# `grid_map_visualization: ros__parameters: ...` with a name list works too).
# Entities: world/<topic>/<name>, e.g. world/grid_map/elevation_points.
grid_map_topic: /grid_map

grid_map_visualizations:
  - name: elevation_mesh          # ours: the height-field mesh replay uses
    type: height_field
    params:
      height_layer: elevation
      colormap: turbo
  - name: elevation_points
    type: point_cloud
    params:
      layer: elevation
  - name: elevation_grid
    type: occupancy_grid
    params:
      layer: elevation
      data_min: -0.2
      data_max: 0.2
  - name: flat_grid
    type: flat_point_cloud
    params:
      height: -0.25
      color_layer: elevation
  - name: high_cells
    type: grid_cells
    params:
      layer: elevation
      lower_threshold: 0.0
      upper_threshold: .inf
  - name: map_region
    type: map_region
    params:
      color: 16777215             # 0xRRGGBB, white
      line_width: 0.003
  # needs layers normal_x/normal_y/normal_z (e.g. from the normals filter):
  # - name: surface_normals
  #   type: vectors
  #   params:
  #     layer_prefix: normal_
  #     position_layer: elevation
  #     scale: 0.06
  #     line_width: 0.005
  #     color: 15600153           # red
