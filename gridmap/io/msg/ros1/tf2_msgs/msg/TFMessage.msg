# tf2_msgs/TFMessage (ROS 1): missing from rosbags' ROS 1 Noetic store, shipped here.
geometry_msgs/TransformStamped[] transforms
