"""Which fan has stopped: a lift that falls short of what the fans were commanded, and the
turn that its missing torque starts. No ROS here.

A fan that stops takes a quarter of the lift at once (its spool-down is faster than the
others' spool-up) and the torque it gave about the CoM: the waist fans pitch the robot, the
foot fans roll it. The vertical specific force times the mass, over the lift commanded
(passed through the fans' lag and scaled by what the robot's lift has shown per modelled
newton, LiftLearner: the value it had before the lift fell short, since it learns the loss
too), falls from 1 to about 3/4; a fan 15 % weak takes it only to 0.96. When
it stays below fan_loss_ratio for fan_loss_time_s, and the body rates have changed over the
last FAN_LOSS_WINDOW_S by fan_loss_turn_rad_s along the turn one fan's missing torque
starts, that fan is lost (a robot whose IMU shakes with its ankles' backlash can read its
lift short for a moment, but without the turn).
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping

import numpy as np

FAN_LOSS_WINDOW_S = 0.1  # the body rates' change is read over this much of the past


class FanLossDetector:
    def __init__(self, fan_torques: Mapping[str, tuple[float, float]], ratio_limit: float,
                 hold_s: float, time_constant_s: float, fan_time_constant_s: float,
                 min_turn_rad_s: float):
        """fan_torques: per fan, the (roll, pitch) torque about the CoM of one newton of its
        thrust [N m]; the body turns the other way when that thrust is gone."""
        self.directions = {fan: -np.asarray(tau) / np.linalg.norm(tau)
                           for fan, tau in fan_torques.items()}
        self.ratio_limit, self.hold_ns = ratio_limit, round(hold_s * 1e9)
        self.min_turn = min_turn_rad_s
        self.time_constant_s, self.fan_time_constant_s = time_constant_s, fan_time_constant_s
        self.reset()

    def reset(self) -> None:
        self.ratio = 1.0  # the low-passed lift measured over lift commanded, per learnt gain
        self.lost: str | None = None
        self._lift_n: float | None = None  # the command through the fans' lag
        self._measured = self._commanded = 0.0
        self._gain: float | None = None  # the learnt gain while the lift was not short
        self._short_since_ns: int | None = None
        self._rates: deque[tuple[int, np.ndarray]] = deque()

    def update(self, stamp_ns: int, commanded_lift_n: float, measured_lift_n: float,
               gain: float, rates: tuple[float, float], dt: float) -> str | None:
        """One airborne sample: the world-vertical lift the commands in force ask for [N],
        the specific force times the mass [N], the learnt lift per modelled newton and the
        (roll, pitch) body rates [rad/s]. The fan lost once found (then it stays found)."""
        if self.lost is not None or dt <= 0.0:
            return self.lost
        self._rates.append((stamp_ns, np.asarray(rates, dtype=float)))
        while stamp_ns - self._rates[0][0] > FAN_LOSS_WINDOW_S * 1e9:
            self._rates.popleft()
        if self._gain is None or self.ratio >= (1.0 + self.ratio_limit) / 2:
            self._gain = gain
        if self._lift_n is None:
            self._lift_n, self._measured, self._commanded = (
                commanded_lift_n, measured_lift_n, commanded_lift_n * gain)
        lag = 1.0 - math.exp(-dt / self.fan_time_constant_s) if self.fan_time_constant_s else 1.0
        self._lift_n += (commanded_lift_n - self._lift_n) * lag
        smooth = 1.0 - math.exp(-dt / self.time_constant_s)
        self._measured += (measured_lift_n - self._measured) * smooth
        self._commanded += (self._lift_n * self._gain - self._commanded) * smooth
        self.ratio = self._measured / self._commanded if self._commanded > 0.0 else 1.0
        if self.ratio >= self.ratio_limit:
            self._short_since_ns = None
            return None
        if self._short_since_ns is None:
            self._short_since_ns = stamp_ns
        if stamp_ns - self._short_since_ns < self.hold_ns:
            return None
        turn = self._rates[-1][1] - self._rates[0][1]
        fan = max(self.directions, key=lambda fan: float(self.directions[fan] @ turn))
        if float(self.directions[fan] @ turn) >= self.min_turn:
            self.lost = fan
        return self.lost

