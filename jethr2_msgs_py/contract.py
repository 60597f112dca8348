"""The one place that defines Jet-HR2's joint and fan names, topics, frames and QoS.

Frames follow REP-103: bodies are x forward, y left, z up (FLU); the world is ENU.
The paper puts the left foot at -y; here the left foot is at +y. Its force equations
(1)-(3) hold as printed once the left foot is taken at +y (see jethr2_control.model).

Topics are relative names so that a namespace can be pushed onto every node. Plain
Python (no rclpy), so that pure logic may import it; QoS profiles are in qos.py.
"""
# Gravity of the simulated world and of the controller's model [m/s^2]. The INS550 counts
# its specific force in units of standard gravity, a unit and not the local g.
GRAVITY = 9.81
STANDARD_GRAVITY = 9.80665

LEGS = ('left', 'right')
LEG_JOINTS = ('hip_roll', 'hip_yaw', 'hip_pitch', 'knee', 'ankle_pitch')
JOINT_NAMES = tuple(f'{leg}_{joint}' for leg in LEGS for joint in LEG_JOINTS)

WAIST_FRONT_FAN = 'waist_front_fan'
WAIST_REAR_FAN = 'waist_rear_fan'
LEFT_FOOT_FAN = 'left_foot_fan'
RIGHT_FOOT_FAN = 'right_foot_fan'
FAN_NAMES = (WAIST_FRONT_FAN, WAIST_REAR_FAN, LEFT_FOOT_FAN, RIGHT_FOOT_FAN)

BASE_FRAME = 'base_link'
IMU_FRAME = 'imu_link'
RANGE_FRAME = 'range_link'  # the downward rangefinder under the pelvis
# The rangefinder (TFmini-S) as its manual gives it: what range_driver and sim_plant start from.
RANGE_MIN_M = 0.1
RANGE_MAX_M = 12.0  # manual A00; A01 says 20, so range_driver takes it as a parameter
RANGE_FIELD_OF_VIEW_RAD = 0.035  # about 2 deg (2-3.5 deg by revision)
WORLD_FRAME = 'world'

TOPIC_IMU = 'imu/data'
TOPIC_JOINT_STATES = 'joint_states'
TOPIC_JOINT_COMMANDS = 'joint_commands'
TOPIC_FAN_COMMANDS = 'fan_commands'
TOPIC_FAN_STATES = 'fan_states'
TOPIC_FAN_BATTERY = 'fan_battery'  # sensor_msgs/BatteryState, for fan_bridge's compensation
TOPIC_GROUND_TRUTH = 'ground_truth/odom'
TOPIC_INS_VELOCITY = 'ins/velocity'
TOPIC_INS_FIX = 'ins/fix'
TOPIC_RANGE = 'altimeter/range'  # sensor_msgs/Range, REP-117
TOPIC_EMERGENCY_STOP = 'emergency_stop'
TOPIC_DIAGNOSTICS = 'diagnostics'
# tvc_controller's state at its loop rate and its parameters (latched), as
# diagnostic_msgs/DiagnosticArray: one status whose key/value pairs carry the fields, so
# that any bag reader can review a flight without this package (TvcController.telemetry
# names the keys and their units)
TOPIC_CONTROLLER_STATUS = 'controller/status'
TOPIC_CONTROLLER_PARAMETERS = 'controller/parameters'
TOPIC_CLOCK = '/clock'

SERVICE_ARM = 'arm'
SERVICE_FAN_BRIDGE_ARM = '~/arm'  # private: tvc_controller's arm lives beside it
SERVICE_ODRIVE_ENABLE = 'enable'
SERVICE_TAKEOFF = 'takeoff'
SERVICE_LAND = 'land'
SERVICE_PAUSE = 'pause'

# Every topic of the contract with its message type, as recorded in trial bags.
RECORDED_TOPICS = {
    TOPIC_IMU: 'sensor_msgs/msg/Imu',
    TOPIC_JOINT_STATES: 'sensor_msgs/msg/JointState',
    TOPIC_JOINT_COMMANDS: 'sensor_msgs/msg/JointState',
    TOPIC_FAN_COMMANDS: 'sensor_msgs/msg/JointState',
    TOPIC_FAN_STATES: 'sensor_msgs/msg/JointState',
    TOPIC_GROUND_TRUTH: 'nav_msgs/msg/Odometry',
    TOPIC_RANGE: 'sensor_msgs/msg/Range',
    TOPIC_EMERGENCY_STOP: 'std_msgs/msg/Bool',
    # which node produced the data, and how it fared (a HIL or robot bag's drivers)
    TOPIC_DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    TOPIC_CONTROLLER_STATUS: 'diagnostic_msgs/msg/DiagnosticArray',
    TOPIC_CONTROLLER_PARAMETERS: 'diagnostic_msgs/msg/DiagnosticArray',
}
LATCHED_TOPICS = frozenset({TOPIC_EMERGENCY_STOP, TOPIC_CONTROLLER_PARAMETERS})
REPORT_TOPICS = frozenset({TOPIC_DIAGNOSTICS})  # about 1 Hz a node, on the wall clock
