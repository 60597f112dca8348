"""Takeoff building blocks: the preplanned thrust profile, liftoff detection and the feet's
reach just after liftoff."""
import math

from jethr2_msgs_py.contract import GRAVITY


class ThrustProfile:
    """Each fan's thrust ramps linearly from 0 to the takeoff thrust, then holds
    (the paper: all fans equal, preplanned)."""

    def __init__(self, takeoff_thrust_n: float, ramp_time_s: float):
        self.takeoff_thrust_n = takeoff_thrust_n
        self.ramp_time_s = ramp_time_s

    def thrust(self, time_since_takeoff_s: float) -> float:
        if time_since_takeoff_s <= 0.0:
            return 0.0
        if self.ramp_time_s <= 0.0:
            return self.takeoff_thrust_n
        return self.takeoff_thrust_n * min(1.0, time_since_takeoff_s / self.ramp_time_s)


def ramp_down(thrust_n: float, rate_n_per_s: float, dt: float) -> float:
    return max(0.0, thrust_n - rate_n_per_s * dt)


class LiftoffDetector:
    """Airborne once the world-vertical specific force exceeds g by a margin for a few
    consecutive samples: on the ground the feet carry what the fans do not, so the IMU
    reads g; in the air it reads thrust / mass. Needs no ground truth, works on hardware."""

    def __init__(self, margin_m_s2: float, confirm_samples: int):
        self.margin = margin_m_s2
        self.confirm_samples = confirm_samples
        self.count = 0

    def reset(self) -> None:
        self.count = 0

    def update(self, vertical_specific_force: float) -> bool:
        if vertical_specific_force > GRAVITY + self.margin:
            self.count += 1
        else:
            self.count = 0
        return self.count >= self.confirm_samples


class GroundClearance:
    """How far the feet may pitch just after liftoff without striking the ground.

    The climb since liftoff is integrated from the IMU's vertical specific force (a short
    window, so drift does not matter), and a foot of half-length l clears the ground at
    pitch theta once the climb h exceeds l sin(theta)."""

    def __init__(self, foot_half_length_m: float):
        self.foot_half_length_m = foot_half_length_m
        self.reset()

    def reset(self) -> None:
        self.velocity = 0.0
        self.height = 0.0

    def update(self, vertical_specific_force: float, dt: float) -> float:
        self.velocity += (vertical_specific_force - GRAVITY) * dt
        self.height = max(0.0, self.height + self.velocity * dt)
        return self.max_foot_pitch()

    def max_foot_pitch(self) -> float:
        return foot_reach(self.height, self.foot_half_length_m)


def foot_reach(height_m: float, foot_half_length_m: float) -> float:
    """Largest foot pitch [rad] whose toe and heel clear the ground at height_m above the
    spot where the soles stood flat; half-length 0 = no limit."""
    if foot_half_length_m <= 0.0:
        return math.pi / 2
    return math.asin(min(1.0, max(0.0, height_m) / foot_half_length_m))
