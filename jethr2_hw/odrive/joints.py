"""Joint angles at the joint (rad) <-> motor turns on the bus, per config/joints.yaml."""
import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml


@dataclass(frozen=True)
class JointAxis:
    name: str
    node_id: int
    gear_ratio: float  # motor turns per joint turn
    direction: int
    zero_offset_turns: float
    limits: tuple[float, float]  # rad
    encoder_cpr: int
    torque_constant_nm_per_a: float | None = None  # motor torque per A of Iq; None: effort unknown

    def to_motor_turns(self, angle_rad: float) -> float:
        return self.zero_offset_turns + self.direction * self.gear_ratio * angle_rad / (2 * math.pi)

    def to_joint_angle(self, motor_turns: float) -> float:
        return self.direction * (motor_turns - self.zero_offset_turns) * 2 * math.pi / self.gear_ratio

    def to_joint_velocity(self, motor_turns_s: float) -> float:
        return self.direction * motor_turns_s * 2 * math.pi / self.gear_ratio

    def to_motor_velocity(self, joint_rad_s: float) -> float:
        """Motor turns/s of a joint velocity: the inverse of to_joint_velocity."""
        return self.direction * self.gear_ratio * joint_rad_s / (2 * math.pi)

    def to_joint_torque(self, motor_torque_nm: float) -> float:
        return self.direction * motor_torque_nm * self.gear_ratio

    def joint_torque_from_iq(self, iq_a: float) -> float:
        """Joint torque [N m] from the measured Iq [A]; NaN without a torque constant."""
        if self.torque_constant_nm_per_a is None:
            return math.nan
        return self.to_joint_torque(self.torque_constant_nm_per_a * iq_a)

    def iq_for_joint_torque(self, torque_nm: float) -> float:
        """The Iq [A] that makes torque_nm at the joint (the inverse of joint_torque_from_iq);
        0 without a torque constant."""
        if not self.torque_constant_nm_per_a:
            return 0.0
        return torque_nm / (self.direction * self.torque_constant_nm_per_a * self.gear_ratio)

    def within_limits(self, angle_rad: float) -> bool:
        return self.limits[0] <= angle_rad <= self.limits[1]


def _limits_rad(limits_deg: Sequence[float]) -> tuple[float, float]:
    low, high = limits_deg  # a ValueError unless two
    return math.radians(low), math.radians(high)


def load_joint_axes(path: str | Path, known_joints: Collection[str]) -> dict[str, JointAxis]:
    """{joint name: JointAxis}; raises ValueError with the reason for a bad file."""
    data = yaml.safe_load(Path(path).read_text())
    axes = {}
    for name, spec in (data.get('joints') or {}).items():
        if name not in known_joints:
            raise ValueError(f'{path}: unknown joint {name!r}')
        try:
            axis = JointAxis(
                name=name, node_id=int(spec['node_id']), gear_ratio=float(spec['gear_ratio']),
                direction=int(spec['direction']),
                zero_offset_turns=float(spec.get('zero_offset_turns', 0.0)),
                limits=_limits_rad(spec['limits_deg']),
                encoder_cpr=int(spec.get('encoder_cpr', 16384)),
                torque_constant_nm_per_a=(None if spec.get('torque_constant_nm_per_a') is None
                                          else float(spec['torque_constant_nm_per_a'])))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f'{path}: joint {name}: {error!r}') from error
        if not 0 <= axis.node_id <= 63:
            raise ValueError(f'{path}: {name}: node_id {axis.node_id} is outside 0..63')
        if axis.gear_ratio <= 0 or axis.direction not in (-1, 1):
            raise ValueError(f'{path}: {name}: gear_ratio must be > 0 and direction +-1')
        if axis.torque_constant_nm_per_a is not None and axis.torque_constant_nm_per_a <= 0:
            raise ValueError(f'{path}: {name}: torque_constant_nm_per_a must be > 0')
        if not axis.limits[0] < axis.limits[1]:
            raise ValueError(f'{path}: {name}: limits_deg must be [lower, upper]')
        axes[name] = axis
    ids = [a.node_id for a in axes.values()]
    if len(set(ids)) != len(ids):
        raise ValueError(f'{path}: two joints share a node_id')
    return axes
