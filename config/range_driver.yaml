# range_driver: every parameter at its default, as shipped (test/test_config_files.py checks).
# Copy it, edit the copy for your robot, and start the node with it:
#   ros2 run jethr2_control range_driver --ros-args --params-file my_range_driver.yaml
# `ros2 param describe /range_driver <name>` gives each description and range; values outside
# a range stop the node with one error line.
range_driver:
  ros__parameters:
    port: '/dev/ttyUSB1'
    baud: 115200
    frame_id: range_link
    min_range_m: 0.1
    max_range_m: 12.0
    field_of_view_rad: 0.035
    time_offset: 0.0
    reconnect_period: 1.0
    stale_timeout: 0.1
    realtime_priority: 0
    cpu_affinity_mask: 0
