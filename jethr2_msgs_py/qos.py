"""QoS of every topic of the contract (jethr2_msgs_py.contract names the topics)."""
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

# Publishers are reliable: that serves reliable and best-effort subscribers alike. A
# reliable KEEP_LAST writer drops the oldest sample a reader has not acknowledged once its
# history is full: 1000 samples (4 s at 250 Hz) let the recorder lag through a loaded
# machine's stall without a gap in the bag (100 lost half a trial's samples on 2 busy cores).
PUBLISH = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
# Consumers of high-rate sensor streams prefer the newest sample over a blocked queue.
SENSOR_SUBSCRIBE = qos_profile_sensor_data
# Arming needs fresh joint_states, and a paused plant publishes them only until its first
# sample is answered: a best-effort reader that drops that one never sees the joints.
STATES_SUBSCRIBE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
# The height estimate fuses every range reading by its stamp, and the hover mission fails
# safe after range_timeout_s without one: a reader that may drop them (best effort, 5 deep,
# a loaded executor) could end a flight that had its readings.
RANGE_SUBSCRIBE = STATES_SUBSCRIBE
# Commands must not be lost: lockstep simulation waits for them.
COMMANDS = PUBLISH
# A late joiner must still learn that the robot is e-stopped.
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The recorder must see every message the publishers send.
RECORD = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=2000, reliability=ReliabilityPolicy.RELIABLE)
