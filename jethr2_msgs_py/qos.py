"""QoS of every topic of the contract (jethr2_msgs_py.contract names the topics)."""
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

# Publishers are reliable: that serves reliable and best-effort subscribers alike. The
# deep history lets a reliable reader (the recorder) lag briefly without losing samples.
PUBLISH = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
# Consumers of high-rate sensor streams prefer the newest sample over a blocked queue.
SENSOR_SUBSCRIBE = qos_profile_sensor_data
# Commands must not be lost: lockstep simulation waits for them.
COMMANDS = PUBLISH
# A late joiner must still learn that the robot is e-stopped.
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The recorder must see every message the publishers send.
RECORD = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE)
