"""The paper's simplified force model (eqs. 1-3) and the pitch-torque bounds of Fig. 5.

Frames and signs, REP-103 (body x forward, y left, z up; world ENU):
- body pitch theta > 0 turns the nose down; Rot(y, theta) takes body vectors to the world;
- a foot pitched by theta_f tilts its thrust f to f (sin theta_f, 0, cos theta_f) in the body;
- the left foot fan sits at (p_fx, +L_f/2, p_fz), the right one at (p_fx, -L_f/2, p_fz); the
  waist fans at (+-L/2, 0, 0); the CoM at (x_c, 0, z_c) in base_link.
Torques about the CoM are r x F with these positions. Worked out, they are the paper's
eqs. (2)-(3) as printed once the left foot is taken at +y (the paper's Table 2 puts it at
-y, which would flip the signs of its roll and yaw rows): pitch torque
  T_y1 = f_B (L/2 + x_c) - f_F (L/2 - x_c)            (waist fans)
  T_y2 = (f_L cos theta_L + f_R cos theta_R)(x_c - p_fx)  (foot fans, vertical part)
  T_y3 = -(f_L sin theta_L + f_R sin theta_R)(z_c - p_fz) (foot fans, horizontal part)
and T_y > 0 is nose-down. Rotating about y leaves the y component alone, so body pitch
changes the pitch torque not at all, only the world-vertical force (eq. 1).
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY
from jethr2_msgs_py.robot_model import foot_pitch

if TYPE_CHECKING:
    from jethr2_msgs_py.robot_model import Posture, RobotModel

Range = tuple[float, float]  # (min, max)

MAX_FAN_THRUST_N = 50.0
METHODS = ('dt', 'tvc')


@dataclass(frozen=True)
class ForceModelParameters:
    mass: float  # kg
    waist_fan_spacing: float  # L, m
    foot_fan_spacing: float  # L_f, m
    com: tuple[float, float]  # (x_c, z_c) in base_link, m
    foot_fan: tuple[float, float]  # (p_fx, p_fz) in base_link, m
    foot_pitch_range: tuple[float, float]  # rad

    @classmethod
    def from_robot(cls, model: RobotModel, posture: Posture,
                   waist_fan_spacing: float | None = None) -> ForceModelParameters:
        """Parameters of a posture, read from the URDF (robot_model.RobotModel)."""
        joints = posture.joint_positions
        com = model.center_of_mass(joints)
        left = model.position(contract.LEFT_FOOT_FAN, joints)
        right = model.position(contract.RIGHT_FOOT_FAN, joints)
        front = model.position(contract.WAIST_FRONT_FAN, joints)
        rear = model.position(contract.WAIST_REAR_FAN, joints)
        return cls(
            mass=model.total_mass,
            waist_fan_spacing=(waist_fan_spacing if waist_fan_spacing is not None
                               else float(np.linalg.norm(front - rear))),
            foot_fan_spacing=float(left[1] - right[1]),
            com=(float(com[0]), float(com[2])), foot_fan=(float(left[0]), float(left[2])),
            foot_pitch_range=posture.foot_pitch_range)


def _rot_y(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def net_wrench(params: ForceModelParameters, f_front: float, f_rear: float, f_left: float,
               f_right: float, theta_left: float, theta_right: float,
               body_pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (1)-(2): net force (gravity included) and torque about the CoM, world frame."""
    _x_c, _z_c = params.com
    _p_fx, _p_fz = params.foot_fan
    L_f = params.foot_fan_spacing
    vertical_feet = f_left * math.cos(theta_left) + f_right * math.cos(theta_right)
    horizontal_feet = f_left * math.sin(theta_left) + f_right * math.sin(theta_right)
    force_body = np.array([horizontal_feet, 0.0, f_front + f_rear + vertical_feet])
    torque_body = np.array([
        0.5 * L_f * (f_left * math.cos(theta_left) - f_right * math.cos(theta_right)),
        pitch_torque(params, f_front, f_rear, f_left, f_right, theta_left, theta_right),
        0.5 * L_f * (f_right * math.sin(theta_right) - f_left * math.sin(theta_left)),
    ])
    rotation = _rot_y(body_pitch)
    return rotation @ force_body - np.array([0.0, 0.0, params.mass * GRAVITY]), rotation @ torque_body


def pitch_torque(params: ForceModelParameters, f_front: float, f_rear: float, f_left: float,
                 f_right: float, theta_left: float, theta_right: float) -> float:
    """T_y1 + T_y2 + T_y3 of eq. (3), N m, + nose down."""
    x_c, z_c = params.com
    p_fx, p_fz = params.foot_fan
    half = params.waist_fan_spacing / 2
    t1 = f_rear * (half + x_c) - f_front * (half - x_c)
    t2 = (f_left * math.cos(theta_left) + f_right * math.cos(theta_right)) * (x_c - p_fx)
    t3 = -(f_left * math.sin(theta_left) + f_right * math.sin(theta_right)) * (z_c - p_fz)
    return t1 + t2 + t3


def _linear_program_range(cost: Sequence[float], lift: Sequence[float], need: float,
                          upper: float) -> Range | None:
    """(min, max) of cost . x over {0 <= x <= upper, lift . x >= need}, exactly, or None
    when nothing is feasible. The optimum of a linear program lies at a vertex: a box
    corner, or a point of lift . x = need with all but one variable at a bound."""
    n = len(cost)
    values = []
    for corner in range(2 ** n):
        x = [upper if corner >> i & 1 else 0.0 for i in range(n)]
        if np.dot(lift, x) >= need - 1e-9:
            values.append(np.dot(cost, x))
    for free in range(n):
        if abs(lift[free]) < 1e-12:
            continue
        others = [i for i in range(n) if i != free]
        for corner in range(2 ** (n - 1)):
            x = [0.0] * n
            for bit, i in enumerate(others):
                x[i] = upper if corner >> bit & 1 else 0.0
            x[free] = (need - np.dot(lift, x)) / lift[free]
            if -1e-9 <= x[free] <= upper + 1e-9:
                values.append(np.dot(cost, x))
    return (min(values), max(values)) if values else None


def _dt_range(params: ForceModelParameters, body_pitch: float) -> Range | None:
    """Thrust difference: foot angles 0; front, rear and (equal) foot thrusts free."""
    x_c, _ = params.com
    p_fx, _ = params.foot_fan
    half = params.waist_fan_spacing / 2
    cost = [-(half - x_c), half + x_c, 2 * (x_c - p_fx)]  # f_front, f_rear, f_foot
    c = math.cos(body_pitch)
    return _linear_program_range(cost, [c, c, 2 * c], params.mass * GRAVITY, MAX_FAN_THRUST_N)


def _tvc_range_at(params: ForceModelParameters, body_pitch: float,
                  foot_pitch: float) -> Range | None:
    """Thrust vectoring at one common foot pitch: front = rear and the feet's thrusts free."""
    x_c, z_c = params.com
    p_fx, p_fz = params.foot_fan
    cost = [2 * x_c, 2 * math.cos(foot_pitch) * (x_c - p_fx)
            - 2 * math.sin(foot_pitch) * (z_c - p_fz)]  # f_waist, f_foot
    # world-vertical part of the body force: -sin(pitch) F_x + cos(pitch) F_z
    lift = [2 * math.cos(body_pitch), 2 * math.cos(body_pitch + foot_pitch)]
    return _linear_program_range(cost, lift, params.mass * GRAVITY, MAX_FAN_THRUST_N)


GRID_STEP_RAD = math.radians(0.05)


def _refine(objective: Callable[[float], float], lower: float, upper: float,
            best: float) -> float:
    """Golden-section search for a maximum of objective near best, within one grid step."""
    a, b = max(lower, best - GRID_STEP_RAD), min(upper, best + GRID_STEP_RAD)
    ratio = (math.sqrt(5) - 1) / 2
    for _ in range(40):
        c, d = b - ratio * (b - a), a + ratio * (b - a)
        if objective(c) >= objective(d):
            b = d
        else:
            a = c
    return max(objective(best), objective((a + b) / 2))


def pitch_torque_bounds(params: ForceModelParameters, method: str,
                        body_pitch: float) -> Range | None:
    """(tau_min, tau_max) in N m about the CoM, or None when the constraints admit no
    thrust (e.g. too steep for the fans to hold the weight)."""
    if method == 'dt':
        return _dt_range(params, body_pitch)
    if method != 'tvc':
        raise ValueError(f'method must be one of {METHODS}, not {method!r}')
    low, high = params.foot_pitch_range
    grid = np.arange(low, high + GRID_STEP_RAD / 2, GRID_STEP_RAD)
    ranges = [_tvc_range_at(params, body_pitch, phi) for phi in grid]
    feasible = [(phi, r) for phi, r in zip(grid, ranges) if r is not None]
    if not feasible:
        return None

    def upper_at(phi: float) -> float:
        r = _tvc_range_at(params, body_pitch, phi)
        return r[1] if r else -math.inf

    def lower_at(phi: float) -> float:
        r = _tvc_range_at(params, body_pitch, phi)
        return -r[0] if r else -math.inf
    best_max = max(feasible, key=lambda item: item[1][1])[0]
    best_min = min(feasible, key=lambda item: item[1][0])[0]
    return -_refine(lower_at, low, high, best_min), _refine(upper_at, low, high, best_max)


ROLL_METHODS = ('dt', 'hip_roll')
HIP_ROLL_STEP_RAD = math.radians(1.0)


def _rot_x(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _fan_roll_terms(model: RobotModel, joints: dict[str, float],
                    body_roll: float) -> tuple[np.ndarray, np.ndarray]:
    """Per fan (contract.FAN_NAMES order): roll torque about the CoM and world-vertical
    force per newton of thrust, from the URDF's kinematics (the CoM moves with the legs)."""
    com = model.center_of_mass(joints)
    torque, lift = [], []
    for fan in contract.FAN_NAMES:
        t = model.link_transform(fan, joints)
        axis = t[:3, 2]
        torque.append(float(np.cross(t[:3, 3] - com, axis)[0]))
        lift.append(float((_rot_x(body_roll) @ axis)[2]))
    return np.array(torque), np.array(lift)


def roll_torque_bounds(model: RobotModel, posture: Posture, method: str,
                       body_roll: float) -> Range | None:
    """(tau_min, tau_max) of the roll torque about the CoM [N m, + left side up], under the
    constraints of Fig. 5 (world-vertical thrust >= Mg, fans 0-50 N, joint limits), or
    None when nothing holds the weight.

    dt: the posture as it stands, all four thrusts free (the foot fans sit at +-L_f/2).
    hip_roll: one hip rolled outward within its limits (both hips roll only outward), the
    waist fans equal and the foot fans equal, as the paper's TVC keeps its thrusts; the
    torque includes the shift of the CoM as the 5 kg leg swings out."""
    need = model.total_mass * GRAVITY
    if method == 'dt':
        torque, lift = _fan_roll_terms(model, posture.joint_positions, body_roll)
        r = _linear_program_range(list(torque), list(lift), need, MAX_FAN_THRUST_N)
        return None if r is None else (float(r[0]), float(r[1]))
    if method != 'hip_roll':
        raise ValueError(f'method must be one of {ROLL_METHODS}, not {method!r}')
    ranges = []
    for leg in contract.LEGS:
        joint = f'{leg}_hip_roll'
        low, high = model.limits(joint)
        for phi in np.arange(low, high + HIP_ROLL_STEP_RAD / 2, HIP_ROLL_STEP_RAD):
            joints = {**posture.joint_positions, joint: float(phi)}
            torque, lift = _fan_roll_terms(model, joints, body_roll)
            pairs = ([0, 1], [2, 3])  # waist fans, foot fans: each pair at one thrust
            r = _linear_program_range([torque[p].sum() for p in pairs],
                                      [lift[p].sum() for p in pairs], need, MAX_FAN_THRUST_N)
            if r is not None:
                ranges.append(r)
    if not ranges:
        return None
    return float(min(r[0] for r in ranges)), float(max(r[1] for r in ranges))


def fan_torques(model: RobotModel, joints: dict[str, float]) -> dict[str, tuple[float, float]]:
    """Per fan, the (roll, pitch) torque about the CoM of one newton of its thrust [N m],
    in a posture."""
    com = model.center_of_mass(joints)
    torques = {}
    for fan in contract.FAN_NAMES:
        t = model.link_transform(fan, joints)
        moment = np.cross(t[:3, 3] - com, t[:3, 2])
        torques[fan] = (float(moment[0]), float(moment[1]))
    return torques


@dataclass(frozen=True)
class FanOutLimit:
    """What the three fans left can do with one lost, level, with no net pitch or roll
    torque about the CoM: the largest world-vertical force, and how."""

    lost: str
    lift_n: float  # 0 where no thrust holds the torques at zero but all fans off
    thrusts_n: dict[str, float]
    foot_pitch_deg: dict[str, float]  # of each foot whose fan is left
    horizontal_n: float  # what the vectoring costs: a push along x, which the robot drifts by

    def touchdown_speed(self, mass_kg: float, height_m: float) -> float:
        """From rest at height_m, on that lift throughout [m/s] (0 where it holds the
        weight: it can come down as slowly as it likes)."""
        sink = GRAVITY - self.lift_n / mass_kg
        return math.sqrt(2.0 * sink * height_m) if sink > 0 else 0.0


FAN_OUT_STEP_RAD = math.radians(4.0)  # the foot pitches' first grid, then refined
FAN_OUT_FINE_RAD = math.radians(0.5)  # around the best of it


def _max_lift_zero_torque(torque: np.ndarray, lift: np.ndarray,
                          upper: float) -> tuple[float, np.ndarray] | None:
    """max lift . x over {torque @ x = 0 (2 rows), 0 <= x <= upper}, x the thrusts, by the
    vertices: every choice of thrusts at a bound, the rest solved for (a handful of fans)."""
    n = len(lift)
    best: tuple[float, np.ndarray] | None = None
    for choice in np.ndindex(*(3,) * n):  # per fan: 0 free, 1 at zero, 2 at the top
        free = [i for i in range(n) if choice[i] == 0]
        x = np.array([0.0 if c == 1 else upper for c in choice])
        x[free] = 0.0
        if free:
            rest = -(torque @ x)
            solved, *_ = np.linalg.lstsq(torque[:, free], rest, rcond=None)
            x[free] = solved
        if (np.abs(torque @ x).max() > 1e-6 or x.min() < -1e-9
                or x.max() > upper + 1e-9):
            continue
        value = float(lift @ x)
        if best is None or value > best[0]:
            best = (value, np.clip(x, 0.0, upper))
    return best


def fan_out_limit(model: RobotModel, posture: Posture, lost: str,
                  upper: float = MAX_FAN_THRUST_N) -> FanOutLimit:
    """The largest vertical thrust the fans left give, level, with zero pitch and roll
    torque about the CoM: each fan 0-upper N, each foot left vectored by its ankle pitch
    within the posture's foot reach and the ankle's limits (the hips are not moved: the
    controller does not roll them). The CoM moves with the feet, as the URDF says."""
    if lost not in contract.FAN_NAMES:
        raise ValueError(f'unknown fan {lost!r}; one of: {", ".join(contract.FAN_NAMES)}')
    left = [fan for fan in contract.FAN_NAMES if fan != lost]
    legs = [leg for fan, leg in zip((contract.LEFT_FOOT_FAN, contract.RIGHT_FOOT_FAN),
                                    contract.LEGS) if fan in left]
    base = dict(posture.joint_positions)
    # each foot's pitch in base_link, within the posture's reach and its ankle's limits
    offsets = {leg: base[f'{leg}_ankle_pitch'] - foot_pitch(base, leg) for leg in legs}
    spans = {}
    for leg in legs:
        low, high = model.limits(f'{leg}_ankle_pitch')
        spans[leg] = (max(posture.foot_pitch_range[0], low - offsets[leg]),
                      min(posture.foot_pitch_range[1], high - offsets[leg]))

    def best_over(grids: list[np.ndarray]) -> tuple[float, np.ndarray, tuple[float, ...]]:
        best: tuple[float, np.ndarray, tuple[float, ...]] | None = None
        for pitches in itertools.product(*grids):
            joints = dict(base)
            for leg, pitch in zip(legs, pitches):
                joints[f'{leg}_ankle_pitch'] = float(pitch + offsets[leg])
            com = model.center_of_mass(joints)
            frames = [model.link_transform(fan, joints) for fan in left]
            torque = np.array([np.cross(t[:3, 3] - com, t[:3, 2])[:2] for t in frames]).T
            found = _max_lift_zero_torque(torque, np.array([t[2, 2] for t in frames]), upper)
            if found is not None and (best is None or found[0] > best[0] + 1e-9):
                best = (found[0], found[1], tuple(pitches))
        assert best is not None  # every fan off is always a solution
        return best

    coarse = best_over([np.arange(spans[leg][0], spans[leg][1] + 1e-9, FAN_OUT_STEP_RAD)
                        for leg in legs])
    fine = best_over([np.clip(np.arange(p - FAN_OUT_STEP_RAD, p + FAN_OUT_STEP_RAD + 1e-9,
                                        FAN_OUT_FINE_RAD), *spans[leg])
                      for leg, p in zip(legs, coarse[2])])
    lift_n, thrusts, pitches = fine
    joints = dict(base)
    for leg, pitch in zip(legs, pitches):
        joints[f'{leg}_ankle_pitch'] = float(pitch + offsets[leg])
    push = sum(float(model.link_transform(fan, joints)[0, 2]) * x for fan, x in zip(left, thrusts))
    return FanOutLimit(lost, lift_n, {fan: float(x) for fan, x in zip(left, thrusts)},
                       {leg: math.degrees(p) for leg, p in zip(legs, pitches)}, push)
