# grid_map_msgs/GridMapInfo, ROS 2 layout (grid_map 2.x): no header (it is in GridMap).

# Cell size [m/cell].
float64 resolution

# Map extent along x and y [m].
float64 length_x
float64 length_y

# Pose of the map centre in the frame of GridMap.header.
geometry_msgs/Pose pose
