# grid_map_msgs/GridMap, ROS 1 layout (grid_map 1.x).
GridMapInfo info

# Layer names, in the order of `data`.
string[] layers

# Layers that must all be finite for a cell to be valid (may be empty).
string[] basic_layers

# One column-major matrix per layer.
std_msgs/Float32MultiArray[] data

# Circular-buffer start index (row, column); 0 when the map was never moved.
uint16 outer_start_index
uint16 inner_start_index
