# foxglove_msgs/Vector2: a 2-D vector.
float64 x
float64 y
