"""Where the CoM really is, measured standing: the ankle pitch joints hold the weight of
everything above the feet, so the sum of their efforts is g times that mass times its
lever arm ahead of the ankle axes. The URDF predicts that sum; what the joints report
beyond it is the CoM's error along x. A CoM 10 mm ahead of the model adds about 1.7 N m
to the sum, and at liftoff it tips the robot nose down by several degrees before the feet
can pitch (issue 12's campaigns); known before takeoff, the waist fans carry it from the
first newton. The left-right fight of two feet standing flat with unequal ankle errors
cancels in the sum. No ROS here."""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY

if TYPE_CHECKING:
    from jethr2_msgs_py.robot_model import RobotModel

TIME_CONSTANT_S = 0.5  # of the running mean, as the drift damper's standing bias
MAX_OFFSET_M = 0.1  # a larger error is a wrong effort reading, not a CoM


class StandingCom:
    def __init__(self, model: RobotModel, joint_positions: Mapping[str, float]):
        ankles = [model.joints[f'{leg}_ankle_pitch'] for leg in contract.LEGS]
        below: set[str] = set()
        stack = [joint.child for joint in ankles]
        while stack:  # the feet and what hangs on them
            link = stack.pop()
            below.add(link)
            stack += [j.child for j in model.joints.values() if j.parent == link]
        axis = np.mean([model.position(j.child, joint_positions) for j in ankles], axis=0)
        self.mass_above = 0.0
        moment = np.zeros(3)  # sum of m (r - r_ankle), base_link [kg m]
        for link, inertial in model.inertials.items():
            if link in below:
                continue
            pose = model.link_transform(link, joint_positions)
            moment += inertial.mass * (pose[:3, :3] @ inertial.com + pose[:3, 3] - axis)
            self.mass_above += inertial.mass
        self._moment = moment
        self.total_mass = model.total_mass
        self.samples = 0
        self._mean_effort = 0.0  # running mean of the ankle effort sum [N m]
        self._last_stamp_ns: int | None = None

    def take(self, ankle_efforts: tuple[float, float], stamp_ns: int,
             end_ns: int | None = None) -> None:
        """The (left, right) ankle pitch efforts [N m] of a joint_states message stamped
        stamp_ns, as a standing sample. Timed by the stamps: a message not newer than the
        last (a lockstep resend) is no new sample, and none stamped after end_ns (the
        takeoff countdown's last instants) is one, so that the estimate is the same at any
        speed."""
        last = self._last_stamp_ns
        if (last is not None and stamp_ns <= last) or (end_ns is not None and stamp_ns > end_ns):
            return
        self._last_stamp_ns = stamp_ns
        self.update(sum(ankle_efforts), (stamp_ns - last) * 1e-9 if last is not None else 0.0)

    def expected_effort(self, body_pitch: float) -> float:
        """Sum of the ankle pitch efforts [N m] the URDF predicts, standing at body_pitch."""
        x, _, z = self._moment
        return GRAVITY * (x * math.cos(body_pitch) + z * math.sin(body_pitch))

    def update(self, ankle_effort_sum: float, dt: float) -> None:
        """A standing sample: the sum of the two ankle pitch efforts [N m], dt after the
        last one. Only the efforts are averaged (by their stamps), so that the estimate
        does not depend on which IMU sample came in beside each."""
        if not math.isfinite(ankle_effort_sum):
            return
        self.samples += 1
        weight = max(1.0 / self.samples, 1.0 - math.exp(-dt / TIME_CONSTANT_S))
        self._mean_effort += weight * (ankle_effort_sum - self._mean_effort)

    def offset_m(self, body_pitch: float) -> float | None:
        """The whole robot's CoM error along base_link x [m], standing at body_pitch; None
        before a sample or when the efforts imply an error beyond MAX_OFFSET_M."""
        if not self.samples or not math.isfinite(body_pitch):
            return None
        above = (self._mean_effort - self.expected_effort(body_pitch)) / (
            GRAVITY * self.mass_above * math.cos(body_pitch))
        offset = above * self.mass_above / self.total_mass
        return offset if abs(offset) <= MAX_OFFSET_M else None
