# odrive_bridge: every parameter at its default, as shipped (test/test_config_files.py checks).
# Copy it, edit the copy for your robot, and start the node with it:
#   ros2 run jethr2_control odrive_bridge --ros-args --params-file my_odrive_bridge.yaml
# `ros2 param describe /odrive_bridge <name>` gives each description and range; values outside
# a range stop the node with one error line.
odrive_bridge:
  ros__parameters:
    can_interface: socketcan
    can_channel: can0
    can_bitrate: 1000000
    joints_file: joints.yaml
    heartbeat_timeout: 0.3
    firmware: 0.5.6
    publish_rate_hz: 250.0
    keepalive_period: 0.05
    enable_timeout: 1.0
    input_mode: passthrough
    effort_rate_hz: 10.0
    reconnect_period: 1.0
    realtime_priority: 0
    cpu_affinity_mask: 0
