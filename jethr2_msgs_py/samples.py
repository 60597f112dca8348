"""Domain values exchanged with the pure logic: plain dataclasses, no messages, no rclpy."""
import math
from dataclasses import dataclass

Vector = tuple[float, ...]

NOT_REPORTED = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
"""REP-145 covariance of a field that the sensor does not report."""


def rep117_range(distance_m: float, min_range_m: float, max_range_m: float) -> float:
    """A measured distance as sensor_msgs/Range carries it (REP-117): -inf below
    min_range, +inf beyond max_range, never clamped."""
    if distance_m < min_range_m:
        return -math.inf
    return distance_m if distance_m <= max_range_m else math.inf


class CommandError(ValueError):
    """A command message that must not reach the actuators; the text says why."""


@dataclass
class ImuSample:
    """One IMU sample in the sensor frame (FLU), REP-145 units."""

    stamp_ns: int
    orientation: Vector  # quaternion (x, y, z, w) of the sensor in the world (ENU)
    angular_velocity: Vector  # rad/s
    linear_acceleration: Vector  # specific force, m/s^2, gravity included
    orientation_covariance: Vector = NOT_REPORTED
    angular_velocity_covariance: Vector = NOT_REPORTED
    linear_acceleration_covariance: Vector = NOT_REPORTED


@dataclass
class BodyState:
    """Ground-truth pose and twist of base_link in the world frame."""

    stamp_ns: int
    position: Vector
    orientation: Vector
    linear_velocity: Vector  # world frame
    angular_velocity: Vector  # world frame
