"""Horizontal drift: the climb since liftoff has no position sensor, but the feet's pitch
tilts their thrust, and a robot that hovers with its feet pitched accelerates forward
(0.2 m/s^2 at 2.5 deg: 3 m/s after 12 s) and lands tipping over its toes. DriftDamper
integrates the IMU's world-horizontal specific force into a velocity (since liftoff,
leaking so that an accelerometer bias cannot run it away) and leans the body against it.
No ROS here."""
import math
from collections.abc import Sequence

import numpy as np

from jethr2_msgs_py.rotations import rotation_matrix


class DriftDamper:
    def __init__(self, gain_rad_per_m_s: float, max_lean_rad: float, leak_time_s: float = 60.0):
        self.gain = gain_rad_per_m_s
        self.max_lean = max_lean_rad
        self.leak_time_s = leak_time_s
        self.velocity = np.zeros(2)  # world x, y [m/s], since reset

    def reset(self) -> None:
        self.velocity = np.zeros(2)

    def update(self, orientation: Sequence[float], specific_force: Sequence[float],
               dt: float) -> tuple[float, float]:
        """(roll, pitch) setpoints [rad] that lean against the drift; world yaw is taken out
        so that a pitch leans along the body's heading."""
        rotation = rotation_matrix(orientation)
        horizontal = (rotation @ np.asarray(specific_force))[:2]
        self.velocity = self.velocity * math.exp(-dt / self.leak_time_s) + horizontal * dt
        heading = math.atan2(rotation[1, 0], rotation[0, 0])
        c, s = math.cos(heading), math.sin(heading)
        forward = c * self.velocity[0] + s * self.velocity[1]
        left = -s * self.velocity[0] + c * self.velocity[1]
        # nose up (negative pitch) pushes back; left side up (positive roll) pushes right
        pitch = max(-self.max_lean, min(self.max_lean, -self.gain * forward))
        roll = max(-self.max_lean, min(self.max_lean, self.gain * left))
        return roll, pitch
