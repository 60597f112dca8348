"""PyBullet physics of Jet-HR2, free of ROS. The backend owns the simulation clock.

The plant node hands it joint targets and fan thrust commands, calls step(), and
publishes what it returns: IMU samples (with noise, bias and latency), joint states
and the ground truth of base_link.

Modelled error sources of the paper, with as-built defaults in PlantConfig:
- com_offset_m: the CoM is not where the URDF says (moves the base_link's inertial origin);
- ankle_position_error_deg: at equal command the left ankle angle exceeds the right one by this
  (position control errors under thrust load, the cause of the spin the paper reports); the
  drives' encoders do not see it (joint_states reads the drive side);
- fan_thrust_error: per-fan relative thrust error (fan-to-fan mismatch).
Fans have first-order spool-up lag and a rotor reaction torque about their axis.
"""
from __future__ import annotations

import functools
import math
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pybullet

from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY
from jethr2_msgs_py.params import ParamSpec, defaults
from jethr2_msgs_py.robot_model import RobotModel
from jethr2_msgs_py.rotations import (
    quaternion_from_euler,
    quaternion_multiply,
    rotate,
    rotate_back,
    rotation_matrix,
)
from jethr2_msgs_py.samples import BodyState, ImuSample, rep117_range

SOLE_DEPTH_M = 0.13  # foot frame to sole, from the URDF's foot collision box


@dataclass
class PlantConfig:
    """Plant settings; the defaults (as built) and their meaning are in PLANT_PARAMETERS."""

    physics_rate_hz: float
    imu_rate_hz: float
    imu_latency_s: float
    gyro_noise_rad_s: float
    accel_noise_m_s2: float
    orientation_noise_rad: float
    gyro_bias_rad_s: float
    accel_bias_m_s2: float
    com_offset_m: tuple[float, float, float]
    mass_error: float
    ankle_position_error_deg: float
    ankle_backlash_deg: float
    foot_fan_tilt_deg: float
    joint_latency_s: float
    fan_thrust_error: dict[str, float]
    fan_spin_direction: dict[str, float]  # +1: rotor counter-clockwise about the fan's +z (thrust) axis
    fan_time_constant_s: float
    fan_reaction_torque_m: float
    max_fan_thrust_n: float
    foot_friction: float
    settle_time_s: float
    range_rate_hz: float
    range_noise_m: float
    range_min_m: float
    range_max_m: float

    @classmethod
    def as_built(cls, **overrides: Any) -> PlantConfig:
        return plant_config({**defaults(PLANT_PARAMETERS), **overrides})


# As-built error sets. nominal: the parameters' defaults, the robot close to its model.
# paper: calibrated to the paper's flights with both loops on (pitch settling near 5 deg,
# mean foot pitch near 25 deg, about 1 m at 2 s after liftoff; README, "The paper build"):
# the CoM 36 mm ahead of the model (the paper's own suspicion: "the anterior-posterior
# asymmetry of the center of mass"), fans 3 % stronger than their curves (the nominal
# +-1 % spread kept), the left ankle 3 deg ahead of the right (the paper's fast spin
# without yaw control) and 1.5 deg of play in each ankle's belt drive. A build sets these
# parameters where they are left at their nominal defaults; one given explicitly still wins.
BUILDS: dict[str, dict[str, Any]] = {
    'nominal': {},
    'paper': {'com_offset_m': [0.036, 0.0, 0.0],
              'fan_thrust_error': [0.04, 0.02, 0.033, 0.027],
              'ankle_position_error_deg': 3.0,
              'ankle_backlash_deg': 1.5},
}

PLANT_PARAMETERS = (
    ParamSpec('build', 'nominal', 'as-built error set the other error parameters start from '
              '(BUILDS): nominal, or paper (calibrated to the paper\'s flights)',
              choices=tuple(BUILDS)),
    ParamSpec('physics_rate_hz', 500.0, 'physics steps per second', 100.0, 5000.0),
    ParamSpec('imu_rate_hz', 250.0, 'IMU sample rate (the INS550 gives 250 Hz)', 10.0, 1000.0),
    ParamSpec('imu_latency_s', 0.004, 'delay from measurement to publication [s]', 0.0, 0.1),
    ParamSpec('gyro_noise_rad_s', 0.002, 'gyro white noise, 1 sigma [rad/s]', 0.0, 1.0),
    ParamSpec('accel_noise_m_s2', 0.03, 'accelerometer white noise, 1 sigma [m/s^2]', 0.0, 5.0),
    ParamSpec('orientation_noise_rad', 0.0005, 'orientation noise per axis, 1 sigma [rad]',
              0.0, 0.1),
    ParamSpec('gyro_bias_rad_s', 0.001, 'sigma of the constant gyro bias drawn per seed [rad/s]',
              0.0, 0.1),
    ParamSpec('accel_bias_m_s2', 0.02, 'sigma of the constant accelerometer bias [m/s^2]',
              0.0, 1.0),
    ParamSpec('com_offset_m', [0.005, 0.0, 0.0], 'CoM error [x, y, z] against the URDF [m]'),
    ParamSpec('mass_error', 0.0, 'relative error of the total mass against the URDF, every '
              'link in proportion (the CoM stays put)', -0.5, 0.5),
    ParamSpec('ankle_position_error_deg', 2.0, 'left minus right ankle angle at equal command '
              '[deg]', -20.0, 20.0),
    ParamSpec('ankle_backlash_deg', 0.0, 'play of each ankle drive (the 28:50 belt): the foot '
              'follows its command only once the command has moved through it [deg]',
              0.0, 10.0),
    ParamSpec('foot_fan_tilt_deg', 0.0, 'the foot fans\' thrust axis against the foot\'s '
              'normal, about the foot\'s y axis, + as a foot pitch [deg] (a duct or mount as '
              'built): the feet must pitch this much further for the same thrust direction',
              -30.0, 30.0),
    ParamSpec('joint_latency_s', 0.0, 'delay from a joint command to the joint acting on it '
              '(the CAN bus and the ODrive\'s loop) [s]', 0.0, 0.2),
    ParamSpec('fan_thrust_error', [0.01, -0.01, 0.003, -0.003],
              f'relative thrust error per fan, in the order {", ".join(contract.FAN_NAMES)}'),
    ParamSpec('fan_spin_direction', [1, -1, -1, 1],
              '+1 = rotor counter-clockwise about the thrust axis, per fan in the same order'),
    ParamSpec('fan_time_constant_s', 0.08, 'first-order spool-up time constant [s]', 0.0, 1.0),
    ParamSpec('fan_reaction_torque_m', 0.02, 'rotor reaction torque per newton of thrust [m]',
              0.0, 0.2),
    ParamSpec('max_fan_thrust_n', 50.0, 'largest thrust a fan command may ask for [N]',
              0.0, 100.0),
    ParamSpec('foot_friction', 0.9, 'sole-ground friction coefficient', 0.0, 3.0),
    ParamSpec('settle_time_s', 0.5, 'physics time to settle on the ground before t = 0 [s]',
              0.0, 5.0),
    ParamSpec('range_rate_hz', 100.0, 'rate of the downward rangefinder (TFmini-S) [Hz]; 0 = none',
              0.0, 1000.0),
    ParamSpec('range_noise_m', 0.02, 'rangefinder noise, 1 sigma [m] (the sensor: +-6 cm)',
              0.0, 1.0),
    ParamSpec('range_min_m', contract.RANGE_MIN_M, 'closest distance the rangefinder measures [m]',
              0.0, 1.0),
    ParamSpec('range_max_m', contract.RANGE_MAX_M, 'farthest distance the rangefinder measures [m]',
              1.0, 20.0),
)


def plant_config(values: Mapping[str, Any]) -> PlantConfig:
    """PlantConfig from {parameter: value} (lists per fan in contract.FAN_NAMES order)."""
    values = dict(values)
    nominal = defaults(PLANT_PARAMETERS)
    for name, value in BUILDS[values.get('build', 'nominal')].items():
        given = values.get(name, nominal[name])
        if (list(given) if isinstance(given, (list, tuple)) else given) == nominal[name]:
            values[name] = value
    for name in ('fan_thrust_error', 'fan_spin_direction'):
        per_fan = list(values[name])
        if len(per_fan) != len(contract.FAN_NAMES):
            raise ValueError(f'{name} needs {len(contract.FAN_NAMES)} values, got {len(per_fan)}')
        values[name] = dict(zip(contract.FAN_NAMES, per_fan))
    if len(values['com_offset_m']) != 3:
        raise ValueError('com_offset_m needs 3 values [x, y, z]')
    values['com_offset_m'] = tuple(values['com_offset_m'])
    fields = PlantConfig.__dataclass_fields__
    return PlantConfig(**{k: v for k, v in values.items() if k in fields})


class FanModel:
    """First-order spool-up lag and a fixed relative thrust error, per fan."""

    def __init__(self, time_constant_s: float, thrust_error: Mapping[str, float]):
        self.time_constant_s = time_constant_s
        self.thrust_error = dict(thrust_error)
        self.thrust_n = {name: 0.0 for name in contract.FAN_NAMES}

    def step(self, commanded_n: Mapping[str, float], dt: float) -> dict[str, float]:
        alpha = 1.0 - math.exp(-dt / self.time_constant_s) if self.time_constant_s > 0 else 1.0
        for name in contract.FAN_NAMES:
            target = commanded_n.get(name, 0.0) * (1.0 + self.thrust_error.get(name, 0.0))
            self.thrust_n[name] += alpha * (target - self.thrust_n[name])
        return self.thrust_n


def _child(element: ET.Element, tag: str) -> ET.Element:
    child = element.find(tag)
    if child is None:
        raise ValueError(f'URDF: <{element.tag} name={element.get("name")!r}> has no <{tag}>')
    return child


def _with_com_offset(urdf_text: str, offset: Sequence[float], robot_mass: float) -> str:
    """URDF text whose base_link inertial origin is moved so the whole-robot CoM moves by offset."""
    root = ET.fromstring(urdf_text)
    base = next(link for link in root.findall('link') if link.get('name') == contract.BASE_FRAME)
    inertial = _child(base, 'inertial')
    base_mass = float(_child(inertial, 'mass').get('value', 'nan'))
    origin = _child(inertial, 'origin')
    xyz = np.array([float(v) for v in origin.get('xyz', '').split()])
    xyz += np.asarray(offset) * robot_mass / base_mass
    origin.set('xyz', ' '.join(f'{v:.6f}' for v in xyz))
    return ET.tostring(root, encoding='unicode')


class JetHR2Physics:
    """One PyBullet world with Jet-HR2 standing on the ground in a posture."""

    def __init__(self, urdf_path: str | Path, posture_joint_positions: Mapping[str, float],
                 config: PlantConfig | None = None, seed: int = 0):
        self.config = config or PlantConfig.as_built()
        cfg = self.config
        self.dt = 1.0 / cfg.physics_rate_hz
        self.substeps = max(1, round(cfg.physics_rate_hz / cfg.imu_rate_hz))
        self.imu_period_ns = round(1e9 * self.substeps * self.dt)
        self.time_ns = 0
        self.rng = np.random.default_rng(seed)
        self.range_rng = np.random.default_rng(seed + 1)  # its own draws: the IMU's stay as they were
        urdf_text = Path(urdf_path).read_text()
        self.model = RobotModel(urdf_text)

        self.client = pybullet.connect(pybullet.DIRECT)
        p = self._p = _ClientBound(self.client)
        p.setGravity(0, 0, -GRAVITY)
        p.setTimeStep(self.dt)
        plane = p.createCollisionShape(pybullet.GEOM_PLANE)
        self.ground = p.createMultiBody(0, plane)
        p.changeDynamics(self.ground, -1, lateralFriction=cfg.foot_friction)

        with tempfile.NamedTemporaryFile('w', suffix='.urdf', delete=False) as f:
            f.write(_with_com_offset(urdf_text, cfg.com_offset_m, self.model.total_mass))
            modified = f.name
        try:
            self.robot = p.loadURDF(modified, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        finally:
            Path(modified).unlink()
        self.link_index = {contract.BASE_FRAME: -1}
        self.joint_index = {}
        for i in range(p.getNumJoints(self.robot)):
            info = p.getJointInfo(self.robot, i)
            self.link_index[info[12].decode()] = i
            if info[2] == pybullet.JOINT_REVOLUTE:
                self.joint_index[info[1].decode()] = i
            p.changeDynamics(self.robot, i, linearDamping=0.0, angularDamping=0.0)
        p.changeDynamics(self.robot, -1, linearDamping=0.0, angularDamping=0.0)
        if cfg.mass_error:
            scale = 1.0 + cfg.mass_error
            for link in (-1, *range(p.getNumJoints(self.robot))):
                mass, _, inertia = p.getDynamicsInfo(self.robot, link)[:3]
                p.changeDynamics(self.robot, link, mass=mass * scale,
                                 localInertiaDiagonal=[i * scale for i in inertia])
        for leg in contract.LEGS:
            p.changeDynamics(self.robot, self.link_index[f'{leg}_foot'],
                             lateralFriction=cfg.foot_friction)
        self._fan_link_indices = [self.link_index[name] for name in contract.FAN_NAMES]
        tilt = math.radians(cfg.foot_fan_tilt_deg)
        self._thrust_axis = {name: (0.0, 0.0, 1.0) for name in contract.FAN_NAMES}
        for name in (contract.LEFT_FOOT_FAN, contract.RIGHT_FOOT_FAN):
            self._thrust_axis[name] = (math.sin(tilt), 0.0, math.cos(tilt))
        dyn = p.getDynamicsInfo(self.robot, -1)
        self._base_inertial_pos, self._base_inertial_orn = dyn[3], dyn[4]

        self.joint_targets: dict[str, float] = {}
        self._pending_targets: list[tuple[int, dict[str, float]]] = []
        self._ankle_output: dict[str, float] = {}  # ankle angle the backlash holds [rad]
        # foot target minus drive target [rad]: the ankle error and play, which lie between
        # the drive's encoder and the foot
        self._foot_offset: dict[str, float] = {}
        self._motor_target: dict[str, float] = {}  # what each joint's motor was last set to [rad]
        self._released: set[str] = set()  # joints whose drive let go (release_joint)
        self.joint_targets.update(posture_joint_positions)
        self._drive_joints(posture_joint_positions)
        self.fan_commands = {name: 0.0 for name in contract.FAN_NAMES}
        self.fans = FanModel(cfg.fan_time_constant_s, cfg.fan_thrust_error)
        self._place_standing(posture_joint_positions)
        self.gyro_bias = self.rng.normal(0, cfg.gyro_bias_rad_s, 3)
        self.accel_bias = self.rng.normal(0, cfg.accel_bias_m_s2, 3)
        self._imu_queue: list[ImuSample] = []
        self._latency_samples = round(cfg.imu_latency_s * cfg.imu_rate_hz)
        self._prev_imu_velocity: Sequence[float] = (0.0, 0.0, 0.0)
        for _ in range(round(cfg.settle_time_s / self.dt)):
            self._physics_step()
        self.time_ns = 0  # simulation time starts once the robot stands settled
        self._prev_imu_velocity = self._imu_link_velocity()[0]
        self._next_range_ns = 0  # sim time of the rangefinder's next reading

    def close(self) -> None:
        if self.client is not None:
            pybullet.disconnect(self.client)
            self.client = None

    # -- set-up --------------------------------------------------------------------
    def _place_standing(self, joint_positions: Mapping[str, float]) -> None:
        p = self._p
        for name, index in self.joint_index.items():
            p.resetJointState(self.robot, index, joint_positions.get(name, 0.0))
        foot_z = min(self.model.position(f'{leg}_foot', joint_positions)[2]
                     for leg in contract.LEGS)
        base_z = -(foot_z - SOLE_DEPTH_M) + 0.002
        self.set_base_pose((0.0, 0.0, base_z), (0.0, 0.0, 0.0, 1.0))
        self.initial_base_height = base_z

    def set_base_pose(self, position: Sequence[float], orientation: Sequence[float]) -> None:
        """Place base_link (the URDF frame, not PyBullet's inertial frame)."""
        p = self._p
        pos, orn = pybullet.multiplyTransforms(
            position, orientation, self._base_inertial_pos, self._base_inertial_orn)
        p.resetBasePositionAndOrientation(self.robot, pos, orn)

    # -- inputs --------------------------------------------------------------------
    def set_joint_targets(self, targets: Mapping[str, float]) -> None:
        """Position targets {joint: rad}, acting after joint_latency_s."""
        self.joint_targets.update(targets)
        self._pending_targets.append((self.time_ns + round(self.config.joint_latency_s * 1e9),
                                      dict(targets)))
        self._apply_due_targets()

    def _apply_due_targets(self) -> None:
        while self._pending_targets and self._pending_targets[0][0] <= self.time_ns:
            self._drive_joints(self._pending_targets.pop(0)[1])

    def release_joint(self, name: str) -> None:
        """The joint's drive lets go (an ODrive axis dropped to IDLE): no torque, and no
        target acts on it any more."""
        if name in self._released:
            return
        self._released.add(name)
        self._p.setJointMotorControl2(self.robot, self.joint_index[name],
                                      pybullet.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0)

    def _drive_joints(self, targets: Mapping[str, float]) -> None:
        """PyBullet keeps motor settings until changed."""
        half_error = math.radians(self.config.ankle_position_error_deg) / 2
        half_play = math.radians(self.config.ankle_backlash_deg) / 2
        for name, commanded in targets.items():
            if name in self._released:
                continue
            joint = self.model.joints[name]
            target = commanded
            if name == 'left_ankle_pitch':
                target += half_error
            elif name == 'right_ankle_pitch':
                target -= half_error
            if name.endswith('_ankle_pitch') and half_play > 0.0:
                # the foot stays where the play left it until the drive takes it up again
                held = self._ankle_output.get(name, target)
                target = max(target - half_play, min(target + half_play, held))
                self._ankle_output[name] = target
            self._foot_offset[name] = target - commanded
            if self._motor_target.get(name) == target:
                continue  # the posture's joints: most of them hold one target for a flight
            self._motor_target[name] = target
            self._p.setJointMotorControl2(
                self.robot, self.joint_index[name], pybullet.POSITION_CONTROL,
                targetPosition=target, force=joint.effort, maxVelocity=joint.velocity,
                positionGain=0.3, velocityGain=1.0)

    def set_fan_commands(self, thrusts_n: Mapping[str, float]) -> None:
        self.fan_commands.update(thrusts_n)

    # -- stepping ------------------------------------------------------------------
    def step(self) -> ImuSample | None:
        """Advance one IMU period. Returns the IMU sample due now (None while the
        latency queue fills)."""
        for _ in range(self.substeps):
            self._physics_step()
        self._imu_queue.append(self._measure_imu())
        if len(self._imu_queue) > self._latency_samples:
            return self._imu_queue.pop(0)
        return None

    def _physics_step(self) -> None:
        p, cfg = self._p, self.config
        self._apply_due_targets()
        thrusts = self.fans.step(self.fan_commands, self.dt)
        links = p.getLinkStates(self.robot, self._fan_link_indices, computeForwardKinematics=True)
        # Torques are free vectors: the rotors' reactions, summed in the order PyBullet would
        # add them up, act on the whole body from the base.
        tx = ty = tz = 0.0
        for (name, thrust), link, index in zip(thrusts.items(), links, self._fan_link_indices):
            pos, orn = link[4:6]
            ax, ay, az = rotate(orn, self._thrust_axis[name])
            p.applyExternalForce(self.robot, index, (ax * thrust, ay * thrust, az * thrust), pos,
                                 pybullet.WORLD_FRAME)
            reaction = -cfg.fan_spin_direction[name] * cfg.fan_reaction_torque_m * thrust
            tx, ty, tz = tx + ax * reaction, ty + ay * reaction, tz + az * reaction
        p.applyExternalTorque(self.robot, -1, (tx, ty, tz), pybullet.WORLD_FRAME)
        p.stepSimulation()
        self.time_ns += round(self.dt * 1e9)

    # -- outputs -------------------------------------------------------------------
    def _imu_link_velocity(self) -> tuple[Sequence[float], Sequence[float], Any]:
        state = self._p.getLinkState(self.robot, self.link_index[contract.IMU_FRAME],
                                     computeLinkVelocity=True, computeForwardKinematics=True)
        return state[6], state[7], state[5]

    def _measure_imu(self) -> ImuSample:
        cfg = self.config
        velocity, angular, orientation = self._imu_link_velocity()
        period = self.substeps * self.dt
        # Mean acceleration over the IMU period, as an IMU's internal averaging gives.
        ax, ay, az = ((v - before) / period for v, before in zip(velocity, self._prev_imu_velocity))
        self._prev_imu_velocity = velocity
        specific_force = np.array(rotate_back(orientation, (ax, ay, az + GRAVITY)))
        gyro = np.array(rotate_back(orientation, angular))
        noise = self.rng.normal(0.0, 1.0, 9)
        tilt = quaternion_from_euler(*(noise[6:9] * cfg.orientation_noise_rad))
        gyro_var = cfg.gyro_noise_rad_s ** 2
        accel_var = cfg.accel_noise_m_s2 ** 2
        orient_var = cfg.orientation_noise_rad ** 2
        return ImuSample(
            stamp_ns=self.time_ns,
            orientation=tuple(quaternion_multiply(orientation, tilt)),
            angular_velocity=tuple(gyro + self.gyro_bias + noise[0:3] * cfg.gyro_noise_rad_s),
            linear_acceleration=tuple(
                specific_force + self.accel_bias + noise[3:6] * cfg.accel_noise_m_s2),
            orientation_covariance=_diagonal(orient_var),
            angular_velocity_covariance=_diagonal(gyro_var),
            linear_acceleration_covariance=_diagonal(accel_var),
        )

    def link_pose(self, link: str) -> tuple[np.ndarray, tuple[float, ...]]:
        """(position, orientation quaternion) of a URDF link's frame in the world."""
        state = self._p.getLinkState(self.robot, self.link_index[link],
                                     computeForwardKinematics=True)
        return np.array(state[4]), tuple(state[5])

    def range_due(self) -> float | None:
        """The rangefinder's reading when one is due at the current time, else None: it
        keeps its own schedule at range_rate_hz (on the 4 ms IMU grid, stepping from now
        would give 83 Hz of 100)."""
        rate = self.config.range_rate_hz
        if rate <= 0 or self.time_ns < self._next_range_ns:
            return None
        self._next_range_ns += round(1e9 / rate)
        return self.range_measurement()

    def range_measurement(self) -> float:
        """What the rangefinder reads now [m], REP-117: the distance along range_link's x axis
        to the ground plane, with noise, in whole cm as the sensor sends it; -inf below its
        minimum, +inf when the beam meets no ground within its maximum (tilted past the
        horizon, or too high)."""
        cfg = self.config
        position, orientation = self.link_pose(contract.RANGE_FRAME)
        beam = rotation_matrix(orientation)[:, 0]
        if beam[2] >= 0.0:
            return math.inf
        distance = position[2] / -beam[2] + self.range_rng.normal(0.0, cfg.range_noise_m)
        return rep117_range(round(distance * 100) / 100, cfg.range_min_m, cfg.range_max_m)

    def joint_states(self) -> dict[str, tuple[float, float, float]]:
        """{name: (position rad, velocity rad/s, effort N m)} of the ten joints, as their
        drives measure them: an ankle's error and play lie between its encoder and the
        foot, so its position is the foot's less those (a drive that holds where it reads,
        as an ODrive does on entering closed loop, leaves the foot where it is)."""
        states = self._p.getJointStates(self.robot, list(self.joint_index.values()))
        return {name: (s[0] - self._foot_offset.get(name, 0.0), s[1], s[3])
                for name, s in zip(self.joint_index, states)}

    def body_state(self) -> BodyState:
        p = self._p
        pos, orn = p.getBasePositionAndOrientation(self.robot)
        inv_pos, inv_orn = pybullet.invertTransform(
            self._base_inertial_pos, self._base_inertial_orn)
        link_pos, link_orn = pybullet.multiplyTransforms(pos, orn, inv_pos, inv_orn)
        linear, angular = p.getBaseVelocity(self.robot)
        # getBaseVelocity is the inertial frame's; move it to the link origin: v + w x r, in
        # plain floats (numpy's arrays cost more than the arithmetic)
        rx, ry, rz = (a - b for a, b in zip(link_pos, pos))
        wx, wy, wz = angular
        vx, vy, vz = linear
        linear = (vx + (wy * rz - wz * ry), vy + (wz * rx - wx * rz), vz + (wx * ry - wy * rx))
        return BodyState(self.time_ns, tuple(link_pos), tuple(link_orn), linear, tuple(angular))

    def fan_thrusts(self) -> dict[str, float]:
        return dict(self.fans.thrust_n)


def _diagonal(variance: float) -> tuple[float, ...]:
    return (variance, 0.0, 0.0, 0.0, variance, 0.0, 0.0, 0.0, variance)


class _ClientBound:
    """pybullet functions with physicsClientId filled in."""

    def __init__(self, client: int):
        self._client = client

    def __getattr__(self, name: str) -> Callable[..., Any]:
        # bound once: __getattr__ runs only for a name the instance does not hold yet
        bound = functools.partial(getattr(pybullet, name), physicsClientId=self._client)
        setattr(self, name, bound)
        return bound
