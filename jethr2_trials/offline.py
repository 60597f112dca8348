"""The closed loop without ROS: JetHR2Physics and TvcController in one process, stepped
in lockstep. For parameter studies in a notebook, fast tests and benchmarks; the ROS
trial (takeoff_trial) runs the same two classes behind their nodes."""
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from jethr2_control.config import CONDITIONS
from jethr2_control.controller import Commands, TvcController
from jethr2_msgs_py import contract, resources
from jethr2_msgs_py.robot_model import DEFAULT_POSTURE, RobotModel, foot_pitch, load_postures
from jethr2_msgs_py.rotations import euler_from_quaternion, wrap_angle
from jethr2_msgs_py.samples import ImuSample
from jethr2_sim.faults import FaultSchedule
from jethr2_sim.physics import JetHR2Physics, PlantConfig
from jethr2_trials.analysis import Series, TakeoffRefused, Trial


@dataclass
class OfflineTrial:
    t: np.ndarray  # s since the takeoff command
    height: np.ndarray  # m above the start
    roll: np.ndarray  # deg
    pitch: np.ndarray  # deg
    yaw: np.ndarray  # deg, relative to the start
    foot_left: np.ndarray  # deg, commanded foot pitch in base_link
    foot_right: np.ndarray
    climb_rate: np.ndarray  # m/s, ground truth
    height_estimate: np.ndarray  # m, the controller's
    thrusts: np.ndarray  # N, commanded, one column per fan in contract.FAN_NAMES order
    command_t: np.ndarray  # s since the takeoff command: the stamp of the commands in force
    liftoff_t: float | None  # s since takeoff, ground truth (None: never)
    controller: TvcController

    def after_liftoff(self) -> np.ndarray:
        return self.t >= self.liftoff_t

    def recording(self) -> Trial:
        """The flight as analysis.Trial, as a bag of it would hold it (ground truth;
        commands at their stamps), so that analysis.compute_metrics judges both alike."""
        sent = np.unique(self.command_t, return_index=True)[1]
        feet = np.radians(np.column_stack((self.foot_left, self.foot_right)))
        return Trial(
            attitude=Series(self.t, np.radians(np.column_stack((self.roll, self.pitch, self.yaw)))),
            attitude_source='ground_truth', height=Series(self.t, self.height),
            fan_thrust=Series(self.command_t[sent], self.thrusts[sent]),
            foot_pitch=Series(self.command_t[sent], feet[sent]),
            imu_vertical_force=Series(np.zeros(0), np.zeros(0)))


def _advance(physics: JetHR2Physics, controller: TvcController, schedule: FaultSchedule,
             imu_path: Callable[[ImuSample], ImuSample] | None) -> ImuSample | None:
    """One IMU period; the rangefinder's reading and the joint states go in as sim_plant
    publishes them, through what the faults do to them."""
    imu = physics.step()
    now = physics.time_ns
    measured = imu is not None
    for joint in schedule.limp_joints(now):
        physics.release_joint(joint)
    if imu is not None:
        imu = schedule.imu(imu, now)
    if imu is not None and imu_path is not None:
        imu = imu_path(imu)
    distance = physics.range_due()
    if distance is not None:
        distance = schedule.range(distance, now)
    if distance is not None:
        controller.range_received(now, distance)
    if measured and schedule.joint_states_flow(now):
        states = physics.joint_states()
        left, right = (states[f'{leg}_ankle_pitch'][2] for leg in contract.LEGS)
        controller.joint_states_received(now, (left, right), now)
    return imu


def fly(condition: str = 'pitch_yaw', duration_s: float = 3.0, seed: int = 0,
        posture: str = DEFAULT_POSTURE, plant: Mapping[str, Any] | None = None,
        control: Mapping[str, Any] | None = None, standing_s: float = 0.5,
        imu_path: Callable[[ImuSample], ImuSample] | None = None,
        fan_path: Callable[[dict[str, float], int], dict[str, float]] | None = None,
        faults: FaultSchedule | None = None) -> OfflineTrial:
    """Stand standing_s (the controller sees the sensors, as before a real takeoff), arm,
    take off, fly duration_s; plant and control are parameter overrides. imu_path(sample)
    and fan_path(thrusts {fan: N}, sim time ns) stand for what lies between the plant and
    the controller on the hardware stack (a driver's codec, a bridge's limits): each
    returns what comes out of it. faults: what fails in flight (jethr2_sim.faults), on the
    plant's side of those paths."""
    postures, _ = load_postures(resources.config_path('postures.yaml'))
    model = RobotModel.from_file(resources.urdf_path())
    pitch_on, yaw_on = CONDITIONS[condition]
    controller = TvcController.with_overrides(
        {'posture': posture, 'enable_pitch_control': pitch_on, 'enable_yaw_control': yaw_on,
         'joint_states_timeout_s': 0.0, **(control or {})}, postures, model)
    physics = JetHR2Physics(resources.urdf_path(), postures[posture].joint_positions,
                            PlantConfig.as_built(**(plant or {})), seed=seed)
    schedule = faults or FaultSchedule([])

    try:
        sample = None
        while sample is None or sample.stamp_ns < standing_s * 1e9:
            sample = _advance(physics, controller, schedule, imu_path)
            if sample is not None:
                controller.update(sample, sample.stamp_ns)
        for what, request in (('arm', lambda: controller.arm(True, sample.stamp_ns)),
                              ('takeoff', controller.takeoff)):
            ok, message = request()
            if not ok:
                raise TakeoffRefused(f'{what} refused: {message}')
        start = physics.body_state()
        t0, z0 = start.stamp_ns, start.position[2]
        yaw0 = euler_from_quaternion(start.orientation)[2]
        rows: list[tuple[Any, ...]] = []
        liftoff_t = None
        feet: tuple[float, ...] = (0.0, 0.0)
        thrusts: tuple[float, ...] = (0.0,) * len(contract.FAN_NAMES)
        command_t = 0.0
        commanded: dict[str, float] = {}
        schedule.mark('takeoff', t0)
        while physics.time_ns - t0 < duration_s * 1e9:
            # a silent IMU steps nothing: the controller's watchdog runs instead, as in its node
            commands = (controller.update(sample, sample.stamp_ns) if sample is not None
                        else controller.check_watchdog(physics.time_ns))
            if isinstance(commands, Commands):
                held = schedule.held_joints(physics.time_ns, list(commands.joint_positions))
                physics.set_joint_targets({name: target for name, target in
                                           commands.joint_positions.items() if name not in held})
                commanded = (commands.fan_thrusts_n if fan_path is None
                             else fan_path(commands.fan_thrusts_n, physics.time_ns))
                physics.set_fan_commands(commanded)
                feet = tuple(math.degrees(foot_pitch(commands.joint_positions, leg))
                             for leg in contract.LEGS)
                thrusts = tuple(commands.fan_thrusts_n[name] for name in contract.FAN_NAMES)
                command_t = (commands.stamp_ns - t0) * 1e-9
            if commanded:  # a fan that fails acts on every step
                physics.set_fan_commands(schedule.fan_thrusts(commanded, physics.time_ns))
            sample = _advance(physics, controller, schedule, imu_path)
            body = physics.body_state()
            t = (body.stamp_ns - t0) * 1e-9
            roll, pitch, yaw = euler_from_quaternion(body.orientation)
            height = body.position[2] - z0
            if liftoff_t is None and height > 0.01:
                liftoff_t = t
                schedule.mark('liftoff', body.stamp_ns)
            rows.append((t, height, math.degrees(roll), math.degrees(pitch),
                         math.degrees(wrap_angle(yaw - yaw0)), *feet, body.linear_velocity[2],
                         controller.height.height, thrusts, command_t))
    finally:
        physics.close()
    *columns, thrust_rows, command_stamps = zip(*rows)
    a = [np.array(c) for c in columns]  # t, height, roll, pitch, yaw, feet, climb, estimate
    return OfflineTrial(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8],
                        thrusts=np.array(thrust_rows), command_t=np.array(command_stamps),
                        liftoff_t=liftoff_t, controller=controller)
