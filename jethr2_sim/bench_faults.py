"""What a bench test does to the robot in hardware in the loop, beyond the physics: the IMU
mounted askew on its plate, the robot tipped by hand for the mounting-sign test. No ROS.

Both turn the INS550's frame against base_link. Tipping by hand is taken as a rotation of
the robot about its own axes that the IMU alone feels: the bodies of the simulation stay
standing (a tipped robot resting on a hand is not what the plant models), which is all the
sign test reads. The tilt moves at a hand's pace, so that the gyro sees the motion.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from jethr2_msgs_py.rotations import quaternion_from_euler, quaternion_multiply, rotate_back
from jethr2_msgs_py.samples import ImuSample

HAND_RATE_RAD_S = math.radians(30.0)  # how fast a person tips a 17 kg robot


def rotation_of_degrees(rpy_deg: Sequence[float]) -> np.ndarray:
    return quaternion_from_euler(*(math.radians(a) for a in rpy_deg))


class ImuFrame:
    """The sensor's frame: base_link, turned by the hand's tilt, then by the mount."""

    def __init__(self, mount_rpy_deg: Sequence[float] = (0.0, 0.0, 0.0)):
        self.mount = rotation_of_degrees(mount_rpy_deg)
        self.tilt = [0.0, 0.0, 0.0]  # rad, roll-pitch-yaw about the body's axes now
        self.target = [0.0, 0.0, 0.0]
        self.rate: tuple[float, ...] = (0.0, 0.0, 0.0)  # rad/s of the tilt in its last step

    @property
    def identity(self) -> bool:
        return self.tilt == self.target == [0.0, 0.0, 0.0] and tuple(self.mount) == (0, 0, 0, 1)

    def tip_to(self, rpy_deg: Sequence[float]) -> None:
        self.target = [math.radians(a) for a in rpy_deg]

    def advance(self, dt_s: float) -> None:
        """The hand's tilt one step nearer its target, at the hand's pace."""
        step = HAND_RATE_RAD_S * dt_s
        moved = [max(-step, min(step, t - a)) for a, t in zip(self.tilt, self.target)]
        self.tilt = [a + m for a, m in zip(self.tilt, moved)]
        self.rate = tuple(m / dt_s for m in moved) if dt_s > 0 else (0.0, 0.0, 0.0)

    def sense(self, sample: ImuSample) -> ImuSample:
        """A sample of base_link's IMU as the turned sensor gives it: the orientation
        composed with the turn, the vectors seen from the turned axes, the tilt's own rate
        added (the Euler rates taken as body rates: a hand's tilt is a few tens of degrees)."""
        if self.identity:
            return sample
        tilt = quaternion_from_euler(*self.tilt)
        turn = quaternion_multiply(tilt, self.mount)
        seen = rotate_back(tilt, sample.angular_velocity)
        rate = tuple(w + r for w, r in zip(seen, self.rate))
        return dataclasses.replace(
            sample,
            orientation=tuple(quaternion_multiply(sample.orientation, turn)),
            angular_velocity=rotate_back(self.mount, rate),
            linear_acceleration=rotate_back(turn, sample.linear_acceleration))
