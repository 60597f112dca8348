# imu_driver: every parameter at its default, as shipped (test/test_config_files.py checks).
# Copy it, edit the copy for your robot, and start the node with it:
#   ros2 run jethr2_control imu_driver --ros-args --params-file my_imu_driver.yaml
# `ros2 param describe /imu_driver <name>` gives each description and range; values outside
# a range stop the node with one error line.
imu_driver:
  ros__parameters:
    port: '/dev/ttyUSB0'
    baud: 230400
    frame_length: 0
    byte_order: little
    frame_id: imu_link
    time_source: device
    time_offset: 0.0
    orientation_stddev: 0.0
    angular_velocity_stddev: 0.0
    linear_acceleration_stddev: 0.0
    reconnect_period: 1.0
    stale_timeout: 0.1
    publish_velocity: false
    publish_fix: false
    realtime_priority: 0
    cpu_affinity_mask: 0
