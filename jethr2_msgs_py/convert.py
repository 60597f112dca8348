"""Conversions between domain values and the standard messages of the contract.

Domain values are plain Python/numpy data (nanosecond stamps, dicts of name -> value),
so that the control and physics code never handles messages.
"""
import math
from array import array

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion, Vector3
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState, Range

from jethr2_msgs_py import contract
from jethr2_msgs_py.rotations import rotation_matrix
from jethr2_msgs_py.samples import CommandError, ImuSample


def time_from_ns(stamp_ns):
    return Time(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))


def ns_from_time(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def refill_stamp(header, stamp_ns):
    """time_from_ns into a reused message's header, without a new Time."""
    header.stamp.sec = int(stamp_ns // 1_000_000_000)
    header.stamp.nanosec = int(stamp_ns % 1_000_000_000)


def _vector(v):
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quaternion(q):
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def imu_to_msg(sample, frame_id=contract.IMU_FRAME):
    msg = Imu()
    msg.header.stamp = time_from_ns(sample.stamp_ns)
    msg.header.frame_id = frame_id
    msg.orientation = _quaternion(sample.orientation)
    msg.angular_velocity = _vector(sample.angular_velocity)
    msg.linear_acceleration = _vector(sample.linear_acceleration)
    msg.orientation_covariance = [float(c) for c in sample.orientation_covariance]
    msg.angular_velocity_covariance = [float(c) for c in sample.angular_velocity_covariance]
    msg.linear_acceleration_covariance = [
        float(c) for c in sample.linear_acceleration_covariance]
    return msg


def imu_from_msg(msg):
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return ImuSample(
        stamp_ns=ns_from_time(msg.header.stamp),
        orientation=(o.x, o.y, o.z, o.w),
        angular_velocity=(w.x, w.y, w.z),
        linear_acceleration=(a.x, a.y, a.z),
        orientation_covariance=tuple(msg.orientation_covariance),
        angular_velocity_covariance=tuple(msg.angular_velocity_covariance),
        linear_acceleration_covariance=tuple(msg.linear_acceleration_covariance),
    )


def joint_state_msg(stamp_ns, names, position=(), velocity=(), effort=()):
    msg = JointState()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


class JointStateWriter:
    """The JointState of one publisher whose names never change, refilled for each
    publication (rclpy serialises at publish, so the same message can go out again). rclpy
    checks every name on assignment: most of a fresh message's cost, 30 us against 5 us
    refilled, twice a control period in tvc_controller (bench/README.md)."""

    def __init__(self, names):
        self.names = tuple(names)
        self._msg = JointState()
        self._msg.name = list(self.names)

    def msg(self, stamp_ns, position=(), velocity=(), effort=()):
        """The message stamped stamp_ns; each value sequence is empty or in names' order."""
        for values in (position, velocity, effort):
            if len(values) not in (0, len(self.names)):
                raise ValueError(f'{len(values)} values for {len(self.names)} names')
        msg = self._msg
        refill_stamp(msg.header, stamp_ns)
        msg.position = array('d', position)
        msg.velocity = array('d', velocity)
        msg.effort = array('d', effort)
        return msg

    def named(self, stamp_ns, field_name, values_by_name):
        """The message with one field from {name: value} (every name), the others empty."""
        return self.msg(stamp_ns, **{field_name: [values_by_name[n] for n in self.names]})


def status_value(value):
    """One KeyValue value: numbers to 6 significant digits (nan where there is none),
    booleans as True/False, text as it is."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    return f'{value:.6g}'


class StatusWriter:
    """A DiagnosticArray of one status with fixed keys, refilled for each publication
    (as JointStateWriter: at the loop rate, fresh KeyValues would cost more than the step)."""

    def __init__(self, name, hardware_id):
        self._msg = DiagnosticArray()
        self._status = DiagnosticStatus(name=name, hardware_id=hardware_id)
        self._msg.status = [self._status]
        self._keys = ()

    def msg(self, stamp_ns, level, message, values):
        """level: a DiagnosticStatus level byte; values: {key: value} (status_value)."""
        status = self._status
        if tuple(values) != self._keys:
            self._keys = tuple(values)
            status.values = [KeyValue(key=key) for key in self._keys]
        for pair, value in zip(status.values, values.values()):
            pair.value = status_value(value)
        status.level, status.message = level, message
        refill_stamp(self._msg.header, stamp_ns)
        return self._msg


def fan_thrusts_msg(stamp_ns, thrusts_n):
    """fan_commands / fan_states: name = fan names, effort = thrust in N."""
    names = list(thrusts_n)
    return joint_state_msg(stamp_ns, names, effort=[thrusts_n[n] for n in names])


def named_values(msg, field_name, allowed_names):
    """{name: value} of one JointState field, validated.

    Raises CommandError for an unknown or repeated name, a length mismatch or a value
    that is not finite: such a command must be dropped whole, never applied in part.
    """
    values = getattr(msg, field_name)
    if len(values) != len(msg.name):
        raise CommandError(
            f'{len(msg.name)} names but {len(values)} {field_name} values')
    result = {}
    for name, value in zip(msg.name, values):
        if name not in allowed_names:
            raise CommandError(f'unknown name {name!r} (known: {", ".join(allowed_names)})')
        if name in result:
            raise CommandError(f'name {name!r} given twice')
        if not math.isfinite(value):
            raise CommandError(f'{field_name} of {name!r} is {value}')
        result[name] = float(value)
    return result


def range_msg(stamp_ns, range_m, min_range_m, max_range_m, field_of_view_rad,
              frame_id=contract.RANGE_FRAME):
    """An INFRARED sensor_msgs/Range; range_m as REP-117 has it (+-inf, NaN: no reading)."""
    msg = Range()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    msg.radiation_type = Range.INFRARED
    msg.field_of_view = float(field_of_view_rad)
    msg.min_range = float(min_range_m)
    msg.max_range = float(max_range_m)
    msg.range = float(range_m)
    return msg


def odometry_msg(state, frame_id=contract.WORLD_FRAME, child_frame_id=contract.BASE_FRAME):
    """nav_msgs/Odometry of a BodyState. REP-105 puts the twist in the child frame."""
    msg = Odometry()
    msg.header.stamp = time_from_ns(state.stamp_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p = state.position
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (
        float(p[0]), float(p[1]), float(p[2]))
    msg.pose.pose.orientation = _quaternion(state.orientation)
    to_body = rotation_matrix(state.orientation).T
    msg.twist.twist.linear = _vector(to_body @ np.asarray(state.linear_velocity))
    msg.twist.twist.angular = _vector(to_body @ np.asarray(state.angular_velocity))
    return msg
