# trial_recorder: every parameter at its default, as shipped (test/test_config_files.py checks).
# Copy it, edit the copy for your robot, and start the node with it:
#   ros2 run jethr2_control trial_recorder --ros-args --params-file my_trial_recorder.yaml
# `ros2 param describe /trial_recorder <name>` gives each description and range; values outside
# a range stop the node with one error line.
trial_recorder:
  ros__parameters:
    output: ''
    topics: ['imu/data', joint_states, joint_commands, fan_commands, fan_states, 'ground_truth/odom', 'altimeter/range', emergency_stop, diagnostics, 'controller/status', 'controller/parameters']
    storage: mcap
    segment_duration_s: 0.5
    realtime_priority: 0
    cpu_affinity_mask: 0
