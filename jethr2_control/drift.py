"""Horizontal drift: the climb since liftoff has no position sensor, but the feet's pitch
tilts their thrust, and a robot that hovers with its feet pitched accelerates forward
(0.2 m/s^2 at 2.5 deg: 3 m/s after 12 s) and lands tipping over its toes. DriftDamper
integrates the IMU's world-horizontal specific force into a velocity (since liftoff,
leaking so that an accelerometer bias cannot run it away) and leans the body against it.
The lean goes through a 1 Hz low-pass: the IMU's horizontal specific force carries the
kicks of the feet's own motion (tens of m/s^2 for a sample), and fed back at once they
would make the feet chatter through the pitch law. Standing, the robot does not move, so
what the IMU reads as horizontal specific force there is its own bias (and the tilt error
of its attitude): calibrate() learns it on the ground and update() takes it out; unlearnt,
0.02 m/s^2 of bias leaves a drift of 0.3 m/s unseen after 12 s, which tips the robot over
on touchdown. No ROS here."""
import math
from collections.abc import Sequence

import numpy as np

from jethr2_control.attitude import LowPass
from jethr2_msgs_py.rotations import rotation_matrix

LEAN_FILTER_HZ = 1.0
BIAS_TIME_S = 0.5  # time constant of the bias learnt standing


class DriftDamper:
    def __init__(self, gain_rad_per_m_s: float, max_lean_rad: float, leak_time_s: float = 60.0):
        self.gain = gain_rad_per_m_s
        self.max_lean = max_lean_rad
        self.leak_time_s = leak_time_s
        self.velocity = np.zeros(2)  # world x, y [m/s], since reset
        self.lean_roll, self.lean_pitch = LowPass(LEAN_FILTER_HZ), LowPass(LEAN_FILTER_HZ)
        self.bias = np.zeros(2)  # world-horizontal specific force read standing [m/s^2]
        self._bias_samples = 0

    def reset(self) -> None:
        self.velocity = np.zeros(2)
        self.lean_roll.reset()
        self.lean_pitch.reset()

    def calibrate(self, orientation: Sequence[float], specific_force: Sequence[float],
                  dt: float) -> None:
        """A sample taken standing still: the horizontal specific force is the bias."""
        horizontal = (rotation_matrix(orientation) @ np.asarray(specific_force))[:2]
        self._bias_samples += 1
        # the plain mean at first, then a running one of BIAS_TIME_S
        weight = max(1.0 / self._bias_samples, 1.0 - math.exp(-dt / BIAS_TIME_S))
        self.bias += weight * (horizontal - self.bias)

    def update(self, orientation: Sequence[float], specific_force: Sequence[float],
               dt: float) -> tuple[float, float]:
        """(roll, pitch) setpoints [rad] that lean against the drift; world yaw is taken out
        so that a pitch leans along the body's heading."""
        rotation = rotation_matrix(orientation)
        horizontal = (rotation @ np.asarray(specific_force))[:2] - self.bias
        self.velocity = self.velocity * math.exp(-dt / self.leak_time_s) + horizontal * dt
        heading = math.atan2(rotation[1, 0], rotation[0, 0])
        c, s = math.cos(heading), math.sin(heading)
        forward = c * self.velocity[0] + s * self.velocity[1]
        left = -s * self.velocity[0] + c * self.velocity[1]
        # nose up (negative pitch) pushes back; left side up (positive roll) pushes right
        pitch = max(-self.max_lean, min(self.max_lean, -self.gain * forward))
        roll = max(-self.max_lean, min(self.max_lean, self.gain * left))
        return self.lean_roll.update(roll, dt), self.lean_pitch.update(pitch, dt)
