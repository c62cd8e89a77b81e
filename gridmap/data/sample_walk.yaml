# elevation_mapping parameters for the simulated walk in this folder (ROS 1 flat parameter style;
# the same file works for elevation_mapping itself). See README.md for how the logs were made.
point_cloud_topic: /camera/depth/points
robot_pose_with_covariance_topic: /state_estimator/pose_in_odom
map_frame_id: odom
robot_base_frame_id: base
track_point_frame_id: base
track_point_x: 0.0
track_point_y: 0.0
track_point_z: 0.0
time_tolerance: 0.0
fused_map_publishing_rate: 1.0

# Map: long enough that the whole 4 m walk stays in the robot-centric map.
length_in_x: 8.0
length_in_y: 4.0
position_x: 0.0
position_y: 0.0
resolution: 0.03
min_variance: 0.000009
max_variance: 0.0009
mahalanobis_distance_threshold: 2.5
multi_height_noise: 0.000009
scanning_duration: 1.0
enable_visibility_cleanup: true
visibility_cleanup_rate: 1.0

# The simulated camera's noise: elevation_mapping's kinect_nguyen_et_al sensor preset.
sensor_processor/type: structured_light
sensor_processor/cutoff_min_depth: 0.2
sensor_processor/cutoff_max_depth: 3.25
sensor_processor/normal_factor_a: 0.0012
sensor_processor/normal_factor_b: 0.0019
sensor_processor/normal_factor_c: 0.4
sensor_processor/normal_factor_d: 0.0
sensor_processor/normal_factor_e: 1.0
sensor_processor/lateral_factor: 0.001376915
