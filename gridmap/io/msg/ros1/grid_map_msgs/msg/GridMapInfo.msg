# grid_map_msgs/GridMapInfo, ROS 1 layout (grid_map 1.x): the header lives here.
Header header

# Cell size [m/cell].
float64 resolution

# Map extent along x and y [m].
float64 length_x
float64 length_y

# Pose of the map centre in header.frame_id.
geometry_msgs/Pose pose
