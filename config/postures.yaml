# Takeoff postures of the paper (Fig. 6, Table 3). Joint angles in degrees, both legs alike;
# hip roll and hip yaw are 0 in all three. With the feet flat (foot pitch 0 in base_link) the
# URDF puts the CoM and the foot-fan centres where Table 3 says; test/test_robot_model.py checks it.
# table3: the paper's values in mm (CoM x_c, z_c; foot fan p_fx, p_fz) and the foot-pitch range in deg.
default_posture: P1
postures:
  P1:
    joints_deg:
      hip_roll: 0.0
      hip_yaw: 0.0
      hip_pitch: -36.125
      knee: 75.266
      ankle_pitch: -39.140
    table3:
      com_mm: [25, -243]
      foot_fan_mm: [20, -610]
      foot_pitch_range_deg: [-74, 90]
  P2:
    joints_deg:
      hip_roll: 0.0
      hip_yaw: 0.0
      hip_pitch: -26.111
      knee: 57.675
      ankle_pitch: -31.564
    table3:
      com_mm: [20, -265]
      foot_fan_mm: [10, -650]
      foot_pitch_range_deg: [-90, 90]
  P3:
    joints_deg:
      hip_roll: 0.0
      hip_yaw: 0.0
      hip_pitch: -49.304
      knee: 85.569
      ankle_pitch: -36.265
    table3:
      com_mm: [50, -225]
      foot_fan_mm: [70, -580]
      foot_pitch_range_deg: [-82, 90]
