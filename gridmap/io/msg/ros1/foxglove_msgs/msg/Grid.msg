# foxglove_msgs/Grid: a 2-D grid of packed cells.

# Time of the data.
time timestamp

# Frame of reference.
string frame_id

# Origin of the grid's corner relative to frame_id; the grid lies in the pose's x-y plane.
geometry_msgs/Pose pose

# Number of cells along a row.
uint32 column_count

# Cell size along x (columns) and y (rows) [m].
foxglove_msgs/Vector2 cell_size

# Bytes between the starts of consecutive rows.
uint32 row_stride

# Bytes between the starts of consecutive cells in a row.
uint32 cell_stride

# Fields inside each cell.
foxglove_msgs/PackedElementField[] fields

# Cell data, row-major from the pose's origin.
uint8[] data
