# The ten joints on the CAN bus: one ODrive axis each (5 boards x 2 axes).
# node_id: CAN Simple node (the two axes of a board are consecutive ids: Clear_Errors clears both).
# gear_ratio: motor turns per joint turn (hip/knee: 50:1 harmonic drive; ankle: A80-9 9:1 then a
#   28:50 belt = 9 x 50/28). direction: +1 or -1, the sign of motor turns per joint angle.
# zero_offset_turns: motor position [turns] at joint angle 0 (set at homing). limits_deg: software
# position limits at the joint, within the URDF limits (test/test_odrive_bridge.py checks).
# encoder_cpr: counts per motor turn (AS5047P, 14 bit), for Get_Encoder_Count.
# torque_constant_nm_per_a: motor torque per ampere of Iq, for the effort in joint_states
#   (joint torque = Iq x this x gear_ratio, transmission losses ignored). From the rule
#   8.27 / KV: U8-Lite KV150 -> 0.0551; the A80-9's inner motor is taken as KV100 -> 0.0827.
#   Neither is measured on Jet-HR2: calibrate against a torque wrench before trusting effort.
joints:
  left_hip_roll:
    node_id: 0
    gear_ratio: 50.0
    direction: 1
    zero_offset_turns: 0.0
    limits_deg: [0.0, 90.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0551
  left_hip_yaw:
    node_id: 1
    gear_ratio: 50.0
    direction: 1
    zero_offset_turns: 0.0
    limits_deg: [0.0, 135.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0551
  left_hip_pitch:
    node_id: 2
    gear_ratio: 50.0
    direction: 1
    zero_offset_turns: 0.0
    limits_deg: [-90.0, 90.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0551
  left_knee:
    node_id: 3
    gear_ratio: 50.0
    direction: 1
    zero_offset_turns: 0.0
    limits_deg: [-110.0, 110.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0551
  left_ankle_pitch:
    node_id: 4
    gear_ratio: 16.0714
    direction: 1
    zero_offset_turns: 0.0
    limits_deg: [-129.99, 60.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0827
  right_hip_roll:
    node_id: 5
    gear_ratio: 50.0
    direction: -1
    zero_offset_turns: 0.0
    limits_deg: [0.0, 90.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0551
  right_hip_yaw:
    node_id: 6
    gear_ratio: 50.0
    direction: -1
    zero_offset_turns: 0.0
    limits_deg: [0.0, 135.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0551
  right_hip_pitch:
    node_id: 7
    gear_ratio: 50.0
    direction: -1
    zero_offset_turns: 0.0
    limits_deg: [-90.0, 90.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0551
  right_knee:
    node_id: 8
    gear_ratio: 50.0
    direction: -1
    zero_offset_turns: 0.0
    limits_deg: [-110.0, 110.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0551
  right_ankle_pitch:
    node_id: 9
    gear_ratio: 16.0714
    direction: -1
    zero_offset_turns: 0.0
    limits_deg: [-129.99, 60.0]
    encoder_cpr: 16384
    torque_constant_nm_per_a: 0.0827
