# The grid_map_demos filter chain in the ROS 2 layout (filter1 … filterN under
# <node>: ros__parameters: <chain>:); same filters as filters_demo.yaml.
filters_demo:
  ros__parameters:
    filters:
      filter1:
        name: inpaint
        type: gridMapCv/InpaintFilter
        params:
          input_layer: elevation
          output_layer: elevation_inpainted
          radius: 0.05
      filter2:
        name: mean_in_radius
        type: gridMapFilters/MeanInRadiusFilter
        params:
          input_layer: elevation_inpainted
          output_layer: elevation_smooth
          radius: 0.06
      filter3:
        name: surface_normals
        type: gridMapFilters/NormalVectorsFilter
        params:
          input_layer: elevation_inpainted
          output_layers_prefix: normal_vectors_
          radius: 0.05
          normal_vector_positive_axis: z
      filter4:
        name: normal_color_map
        type: gridMapFilters/NormalColorMapFilter
        params:
          input_layers_prefix: normal_vectors_
          output_layer: normal_color
      filter5:
        name: slope
        type: gridMapFilters/MathExpressionFilter
        params:
          output_layer: slope
          expression: acos(normal_vectors_z)
      filter6:
        name: roughness
        type: gridMapFilters/MathExpressionFilter
        params:
          output_layer: roughness
          expression: abs(elevation_inpainted - elevation_smooth)
      filter7:
        name: edge_detection
        type: gridMapFilters/SlidingWindowMathExpressionFilter
        params:
          input_layer: slope
          output_layer: edges
          expression: sqrt(sumOfFinites(square(slope - meanOfFinites(slope))) ./ numberOfFinites(slope))
          compute_empty_cells: false
          edge_handling: crop
          window_length: 0.05
      filter8:
        name: edge_detection_kernel
        type: gridMapFilters/SlidingWindowMathExpressionFilter
        params:
          input_layer: elevation_inpainted
          output_layer: edges_kernel
          expression: 'sumOfFinites([0,1,0;1,-4,1;0,1,0].*elevation_inpainted)'
          compute_empty_cells: false
          edge_handling: mean
          window_size: 3
      filter9:
        name: traversability
        type: gridMapFilters/MathExpressionFilter
        params:
          output_layer: traversability
          expression: '0.5 * (1.0 - (slope / 0.6)) + 0.5 * (1.0 - (roughness / 0.1))'
      filter10:
        name: traversability_lower_threshold
        type: gridMapFilters/ThresholdFilter
        params:
          condition_layer: traversability
          output_layer: traversability
          lower_threshold: 0.0
          set_to: 0.0
      filter11:
        name: traversability_upper_threshold
        type: gridMapFilters/ThresholdFilter
        params:
          condition_layer: traversability
          output_layer: traversability
          upper_threshold: 1.0
          set_to: 1.0
