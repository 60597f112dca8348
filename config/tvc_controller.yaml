# tvc_controller: every parameter at its default, as shipped (test/test_config_files.py checks).
# Copy it, edit the copy for your robot, and start the node with it:
#   ros2 run jethr2_control tvc_controller --ros-args --params-file my_tvc_controller.yaml
# `ros2 param describe /tvc_controller <name>` gives each description and range; values outside
# a range stop the node with one error line.
tvc_controller:
  ros__parameters:
    mission: hover
    hover_height_m: 1.0
    hover_time_s: 3.0
    climb_rate_m_s: 0.6
    descent_rate_m_s: 0.3
    flare_height_m: 0.3
    touchdown_rate_m_s: 0.15
    posture: P1
    postures_file: postures.yaml
    enable_pitch_control: true
    enable_yaw_control: true
    pitch_kp: 5.0
    pitch_kd: 0.35
    pitch_ki: 1.0
    yaw_kp: 1.5
    yaw_kd: 0.3
    yaw_ki: 0.5
    enable_roll_control: true
    roll_kp: 120.0
    roll_kd: 25.0
    roll_ki: 40.0
    max_roll_differential_n: 14.0
    pitch_feedforward: true
    com_from_ankle_efforts: true
    pitch_dt_kp: 300.0
    pitch_dt_kd: 30.0
    pitch_trim_rate: 40.0
    pitch_dt_fade_s: 0.5
    max_pitch_trim_n: 20.0
    balance_margin_n: 6.0
    drift_gain: 0.15
    max_lean_deg: 1.0
    height_kp: 6.0
    height_kd: 4.0
    height_ki: 4.0
    max_vertical_accel_m_s2: 3.0
    height_integral_limit_m_s2: 2.0
    lift_learning_time_s: 0.5
    fan_time_constant_s: 0.08
    max_fan_thrust_n: 50.0
    range_timeout_s: 0.3
    range_noise_m: 0.03
    range_outlier_m: 0.3
    height_accel_noise_m_s2: 0.5
    touchdown_height_m: 0.1
    touchdown_accel_m_s2: 1.5
    touchdown_time_s: 0.0
    rate_filter_hz: 11.0
    integral_limit_deg: 10.0
    pitch_setpoint_deg: 0.0
    max_common_foot_pitch_deg: 40.0
    max_differential_foot_pitch_deg: 15.0
    takeoff_delay_s: 0.5
    takeoff_thrust_n: 48.0
    thrust_ramp_time_s: 0.5
    landing_ramp_n_per_s: 30.0
    touchdown_ramp_n_per_s: 300.0
    failsafe_ramp_n_per_s: 40.0
    attitude_failsafe_ramp_n_per_s: 400.0
    imu_period_s: 0.004
    imu_timeout_periods: 3.0
    attitude_limit_deg: 45.0
    attitude_limit_time_s: 0.1
    liftoff_accel_margin_m_s2: 0.3
    liftoff_confirm_samples: 3
    foot_half_length_m: 0.11
    joint_states_timeout_s: 0.5
    imu_frame_id: imu_link
    imu_stamp_tolerance_s: 1.0
    realtime_priority: 0
    cpu_affinity_mask: 0
