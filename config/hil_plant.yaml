# hil_plant: every parameter at its default, as shipped (test/test_config_files.py checks).
# Copy it, edit the copy (the pty paths, the channels), and start the node with it:
#   ros2 run jethr2_control hil_plant --ros-args --params-file my_hil_plant.yaml
# `ros2 param describe /hil_plant <name>` gives each description and range; values outside
# a range stop the node with one error line.
hil_plant:
  ros__parameters:
    ins550_link: /tmp/jethr2_hil/ins550
    maestro_link: /tmp/jethr2_hil/maestro
    tfmini_link: /tmp/jethr2_hil/tfmini
    slcan_link: /tmp/jethr2_hil/can0
    maestro_channels: [0, 1, 2, 3]
    joints_file: joints.yaml
    calibration_file: fans.yaml
    posture: P0
    postures_file: postures.yaml
    seed: 0
    fan_pack_voltage_v: 49.0
    fan_pack_channel: 4
    fan_pack_divider_ratio: 11.0
    motor_pack_voltage_v: 24.5
    imu_mount_rpy_deg: [0.0, 0.0, 0.0]
    motor_error_joint: ''
    encoder_offset_joint: ''
    encoder_offset_deg: 0.0
    hand_tilt_rpy_deg: [0.0, 0.0, 0.0]
    build: nominal
    physics_rate_hz: 500.0
    imu_rate_hz: 250.0
    imu_latency_s: 0.004
    gyro_noise_rad_s: 0.002
    accel_noise_m_s2: 0.03
    orientation_noise_rad: 0.0005
    gyro_bias_rad_s: 0.001
    accel_bias_m_s2: 0.02
    com_offset_m: [0.005, 0.0, 0.0]
    mass_error: 0.0
    ankle_position_error_deg: 2.0
    ankle_backlash_deg: 0.0
    foot_fan_tilt_deg: 0.0
    joint_latency_s: 0.0
    fan_thrust_error: [0.01, -0.01, 0.003, -0.003]
    fan_spin_direction: [1, -1, -1, 1]
    fan_time_constant_s: 0.08
    fan_reaction_torque_m: 0.02
    max_fan_thrust_n: 50.0
    foot_friction: 0.9
    settle_time_s: 0.5
    range_rate_hz: 100.0
    range_noise_m: 0.02
    range_min_m: 0.1
    range_max_m: 12.0
    realtime_priority: 0
    cpu_affinity_mask: 0
