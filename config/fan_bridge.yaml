# fan_bridge: every parameter at its default, as shipped (test/test_config_files.py checks).
# Copy it, edit the copy for your robot, and start the node with it:
#   ros2 run jethr2_control fan_bridge --ros-args --params-file my_fan_bridge.yaml
# `ros2 param describe /fan_bridge <name>` gives each description and range; values outside
# a range stop the node with one error line.
fan_bridge:
  ros__parameters:
    port: '/dev/ttyACM0'
    baud: 115200
    channels: [0, 1, 2, 3]
    maestro_protocol: compact
    maestro_device: 12
    calibration_file: fans.yaml
    pwm_min_us: 1000.0
    pwm_max_us: 2000.0
    command_timeout: 0.2
    failsafe_ramp_n_per_s: 40.0
    slew_limit_n_per_s: 200.0
    output_rate_hz: 100.0
    output_on_command: true
    voltage_compensation: false
    reconnect_period: 0.5
    battery_channel: 4
    battery_divider_ratio: 11.0
    battery_reference_v: 5.0
    battery_rate_hz: 10.0
    realtime_priority: 0
    cpu_affinity_mask: 0
