"""Hostile messages for every kind of input the nodes take: what a buggy or malicious
publisher on the same domain can send. Each node's test feeds them and checks that the node
still runs, still answers, counted the rejections and kept its safe state."""
import math
import random

from builtin_interfaces.msg import Time
from sensor_msgs.msg import BatteryState, Imu

from jethr2_msgs_py import contract
from jethr2_msgs_py.convert import joint_state_msg

HUGE = 100_000
PAST = Time(sec=0, nanosec=1)
FAR_FUTURE = Time(sec=2**31 - 1, nanosec=999_999_999)


def _stamped(msg, stamp):
    msg.header.stamp = stamp
    return msg


def joint_states(names, field):
    """JointState messages that name `names` (joint or fan names) with `field` (position
    or effort) filled badly. Every one must be refused whole."""
    first, second = names[0], names[1]

    def one(values, which=(first,)):
        return joint_state_msg(0, which, **{field: values})
    return [
        one([math.nan]), one([math.inf]), one([-math.inf]),
        joint_state_msg(0, [first]),  # the field empty, a name given
        one([0.0, 0.0]),  # more values than names
        one([0.0], (first, second)),  # fewer
        one([0.0], ('no_such_joint',)),
        one([0.0, 0.0], (first, first)),  # a name twice
        one([0.0] * HUGE, [f'joint_{k}' for k in range(HUGE)]),
        one([0.0], ('',)),
    ]


def timed_joint_states(names, field, value):
    """Well-formed messages with stamps far in the past and future and a wrong frame id:
    the values are valid, so a node may apply them; nothing may break."""
    messages = []
    for stamp in (PAST, FAR_FUTURE):
        messages.append(_stamped(joint_state_msg(0, names, **{field: [value] * len(names)}),
                                 stamp))
    wrong_frame = joint_state_msg(0, names, **{field: [value] * len(names)})
    wrong_frame.header.frame_id = 'not_a_frame'
    return [*messages, wrong_frame]


def imu_samples(stamp):
    """Imu messages that a controller must refuse (stamp: a good stamp for them)."""
    def level(**change):
        msg = Imu()
        msg.header.stamp = stamp
        msg.header.frame_id = contract.IMU_FRAME
        msg.orientation.w = 1.0
        msg.linear_acceleration.z = 9.81
        for path, value in change.items():
            part, _, axis = path.partition('__')
            setattr(getattr(msg, part), axis, value)
        return msg
    wrong_frame = level()
    wrong_frame.header.frame_id = 'base_link'
    no_frame = level()
    no_frame.header.frame_id = ''
    return [
        level(orientation__w=math.nan), level(orientation__w=0.0),  # zero quaternion
        level(angular_velocity__x=math.inf), level(linear_acceleration__z=-math.inf),
        level(linear_acceleration__y=math.nan), wrong_frame, no_frame,
        _stamped(level(), PAST), _stamped(level(), FAR_FUTURE),
    ]


def battery_states():
    messages = []
    for voltage in (math.nan, math.inf, -math.inf, -12.0, 0.0, 1e30):
        msg = BatteryState()
        msg.voltage = voltage
        messages.append(msg)
    return messages


def random_bytes(seed, count=20_000):
    rng = random.Random(seed)
    return bytes(rng.randrange(256) for _ in range(count))
