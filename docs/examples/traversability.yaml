# Traversability and distance to steps for a fused elevation map (gridmap's own filters):
#   gridmap replay LOG --filters docs/examples/traversability.yaml --png out/
grid_map_filters:

  # Fill small holes with the median of their neighbours (inside the mapped area only).
  - name: fill_holes
    type: gridMapFilters/MedianFillFilter
    params:
      input_layer: elevation
      output_layer: elevation_filled
      fill_hole_radius: 0.06
      num_erode_dilation_iterations: 2
      fill_mask_layer: fill_mask

  # Slope, step height and roughness against critical values -> traversability in [0, 1].
  - name: traversability
    type: TraversabilityFilter
    params:
      input_layer: elevation_filled
      output_layer: traversability
      radius: 0.1
      step_radius: 0.06
      critical_slope: 0.5          # rad
      critical_step_height: 0.12   # m
      critical_roughness: 0.03     # m

  # Signed distance to cells with a step of 0.12 m or more (negative inside them).
  - name: distance_to_steps
    type: SignedDistanceFieldFilter
    params:
      input_layer: step_height
      output_layer: step_distance
      height: 0.12

  # Shade the terrain for viewing.
  - name: normals
    type: gridMapFilters/NormalVectorsFilter
    params:
      input_layer: elevation_filled
      output_layers_prefix: normal_
      radius: 0.08
      normal_vector_positive_axis: z
  - name: shading
    type: gridMapFilters/LightIntensityFilter
    params:
      input_layers_prefix: normal_
      output_layer: shading
      light_direction: [-0.2, -0.2, -1.0]
