# Takeoff postures of the paper (Fig. 6, Table 3). Joint angles in degrees, both legs alike;
# hip roll and hip yaw are 0 in all three. With the feet flat (foot pitch 0 in base_link) the
# URDF puts the CoM and the foot-fan centres where Table 3 says; test/test_robot_model.py checks it.
# table3: the paper's values in mm (CoM x_c, z_c; foot fan p_fx, p_fz) and the foot-pitch range in deg.
# P0 is ours, not the paper's (README, "The balanced posture"): legs nearly straight, so that
# with the feet flat the thrust of four equal fans passes through the model's CoM and the CoM
# stands over the feet. In P1-P3 the crouch puts the CoM 15-17 mm ahead of that thrust centre,
# which the waist fans' difference can just hold at hover thrust on the model, and not on a
# robot whose CoM sits further forward. Its foot-pitch range is what the ankle's limits give,
# within +-90 deg.
default_posture: P0
postures:
  P0:
    joints_deg:
      hip_roll: 0.0
      hip_yaw: 0.0
      hip_pitch: 1.0
      knee: 5.0
      ankle_pitch: -6.0
    foot_pitch_range_deg: [-90, 66]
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
