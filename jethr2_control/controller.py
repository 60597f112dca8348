"""TvcController: the composition of the flight's modules, stepped by IMU samples.

No ROS here: the node passes in ImuSample values and service requests, and publishes the
Commands that come back. Time comes only from the IMU stamps (and, for the IMU watchdog,
the caller's clock), so the controller does not know whether a simulation or the robot is
on the other side. One step, in order (docs/design/controller.md):

    supervisor.screen  -> estimators (attitude, height with the range readings, drift bias)
    -> supervisor triggers -> thrust (mission, takeoff profile or failsafe ramp)
    -> attitude laws (feet, roll difference, pitch trim) -> allocation -> Commands
"""
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from jethr2_control.allocation import (
    FOOT_FANS,
    ankle_targets,
    fan_thrusts,
    feet_limited,
    without_fan,
)
from jethr2_control.altitude import (
    AltitudeControl,
    HeightEstimator,
    RangefinderMount,
    RangeQueue,
    RangeScreen,
    lift_per_fan_newton,
)
from jethr2_control.attitude_control import AttitudeControl, StepRecord
from jethr2_control.config import ControllerConfig
from jethr2_control.fan_loss import FanLossDetector
from jethr2_control.missions import make_mission
from jethr2_control.model import ForceModelParameters, fan_torques
from jethr2_control.standing_com import StandingCom
from jethr2_control.supervisor import (
    FLYING_PHASES,
    STANDING_PHASES,
    MissionEvent,
    Phase,
    Refused,
    Supervisor,
    tilt_problem,
)
from jethr2_control.takeoff import GroundClearance, LiftoffDetector, ThrustProfile, ramp_down
from jethr2_control.telemetry import Telemetry, telemetry
from jethr2_control.trim import Balance
from jethr2_msgs_py import contract
from jethr2_msgs_py.robot_model import Posture, RobotModel
from jethr2_msgs_py.rotations import euler_from_quaternion, rotation_matrix
from jethr2_msgs_py.samples import ImuSample

COM_SAMPLES_END_NS = 50_000_000  # the standing CoM samples end this long before takeoff
# the fan-loss test starts this long after liftoff: the feet leaving the ground and the
# fans' spool-up make the lift read short of the command for a moment
FAN_LOSS_AFTER_LIFTOFF_S = 0.5
PUSH_LEAN_TIME_S = 0.1  # the lean against the feet's push follows them this slowly


@dataclass
class Commands:
    stamp_ns: int
    joint_positions: dict[str, float]
    fan_thrusts_n: dict[str, float]


class TvcController:
    def __init__(self, config: ControllerConfig, postures: Mapping[str, Posture], model: RobotModel):
        self.config, self.model, cfg = config, model, config
        self.posture = postures[cfg.posture]
        self.mission = make_mission(cfg)
        self.supervisor = Supervisor(cfg)
        self.status = self.supervisor.status
        self.height = HeightEstimator(cfg.height_accel_noise_m_s2, cfg.range_noise_m,
                                      cfg.range_outlier_m, cfg.range_timeout_s,
                                      screen=RangeScreen(cfg.range_stuck_s, cfg.range_stuck_m,
                                                         cfg.range_wild_share))
        sensor = model.link_transform(contract.RANGE_FRAME, {})
        self.ranges = RangeQueue(self.height, RangefinderMount(tuple(sensor[:3, 3]),
                                                               tuple(sensor[:3, 0])))
        self.altitude = AltitudeControl(cfg, model.total_mass)
        self.standing_com = StandingCom(model, self.posture.joint_positions)
        self.profile = ThrustProfile(cfg.takeoff_thrust_n, cfg.thrust_ramp_time_s)
        self.liftoff = LiftoffDetector(cfg.liftoff_accel_margin_m_s2, cfg.liftoff_confirm_samples)
        self.clearance = GroundClearance(cfg.foot_half_length_m)
        self.fan_loss = FanLossDetector(fan_torques(model, self.posture.joint_positions),
                                        cfg.fan_loss_ratio, cfg.fan_loss_time_s,
                                        cfg.fan_loss_filter_s, cfg.fan_time_constant_s,
                                        cfg.fan_loss_turn_rad_s)
        self.attitude = AttitudeControl(cfg, self.mission, self.posture.foot_pitch_range,
                                        ForceModelParameters.from_robot(model, self.posture),
                                        model.total_mass, self.height, self.clearance,
                                        self.altitude)
        self._ankle_limits = {f'{leg}_ankle_pitch': model.limits(f'{leg}_ankle_pitch')
                              for leg in contract.LEGS}
        self.thrust_n = 0.0
        self.last_sample: ImuSample | None = None
        self.commands: Commands | None = None  # the last step's
        self.step = StepRecord()
        self.step.attitude_setpoint = (0.0, math.radians(cfg.pitch_setpoint_deg))
        self._takeoff_stamp_ns = 0  # set when the takeoff starts
        self._feet = (0.0, 0.0)  # the foot pitches in force, base_link [rad]

    @classmethod
    def with_overrides(cls, overrides: Mapping[str, Any], postures: Mapping[str, Posture],
                       model: RobotModel) -> 'TvcController':
        """A controller on the defaults with these parameters over them (a ValueError names
        an unknown one or one out of its range)."""
        return cls(ControllerConfig.from_mapping(overrides), postures, model)

    # -- what the robot shows standing ---------------------------------------------
    def com_ahead_of_model_m(self) -> float | None:
        """Where the CoM sits ahead of the model: standing, what the ankles show now; from
        the takeoff command on, what they showed then, which the flight's trim uses (in the
        air the efforts carry the feet's own loads). None before it is known or measured."""
        if self.status.phase not in STANDING_PHASES:
            return self.status.com_offset_m
        return None if self.last_sample is None else self._standing_com_offset(self.last_sample)

    def balance_now(self) -> Balance | None:
        """The mission's Balance at com_ahead_of_model_m(), None where it has none."""
        return self.mission.balance(self.attitude.trim, self.com_ahead_of_model_m())

    def _standing_com_offset(self, sample: ImuSample) -> float | None:
        """What the ankle efforts show standing, at this sample's pitch; None for a robot
        not standing upright, whose efforts the standing model does not describe."""
        roll, pitch, _ = euler_from_quaternion(sample.orientation)
        return None if tilt_problem(self.config, roll, pitch) else self.standing_com.offset_m(pitch)

    # -- requests ------------------------------------------------------------------
    def arm(self, enable: bool, now_ns: int) -> tuple[bool, str]:
        """(success, message) of the arm service."""
        missing_range = self.mission.needs_range and not self.height.initialised
        ok, message = self.supervisor.arm(enable, lambda: self.supervisor.arming_problem(
            self.last_sample, now_ns, missing_range))
        if ok:
            self.thrust_n = 0.0
        return ok, message

    def takeoff(self) -> tuple[bool, str]:
        ok, message, start_now = self.supervisor.takeoff(self.last_sample)
        if start_now:
            assert self.last_sample is not None  # arming needs one
            self._start_takeoff(self.last_sample)
        return ok, message

    def land(self) -> tuple[bool, str]:
        ok, message = self.supervisor.land()
        return ok, self.mission.land_message(self.status.airborne) if ok else message

    def set_emergency_stop(self, active: bool) -> None:
        self.supervisor.set_emergency_stop(active)
        if active:
            self.thrust_n = 0.0

    @property
    def emergency_stop(self) -> bool:
        return self.supervisor.emergency_stop

    def joint_states_received(self, now_ns: int,
                              ankle_efforts: tuple[float, float] | None = None,
                              stamp_ns: int | None = None) -> None:
        """Fresh joint states; the (left, right) ankle pitch efforts [N m] of the message
        stamped stamp_ns, when it carries them, are a standing sample of the CoM while
        disarmed or armed (StandingCom.take)."""
        self.supervisor.last_joint_states_ns = now_ns
        if (ankle_efforts is not None and stamp_ns is not None
                and self.config.com_from_ankle_efforts and self.status.phase in STANDING_PHASES):
            due = self.supervisor.takeoff_due_ns
            # the countdown's last samples may come in after the IMU sample that ends it
            self.standing_com.take(ankle_efforts, stamp_ns,
                                   None if due is None else due - COM_SAMPLES_END_NS)

    def range_received(self, stamp_ns: int, distance_m: float) -> None:
        """A rangefinder reading (REP-117: +-inf or NaN = no reading): RangeQueue."""
        self.ranges.received(stamp_ns, distance_m, self.last_sample)

    # -- the loop ------------------------------------------------------------------
    def update(self, sample: ImuSample, now_ns: int) -> Commands | Refused:
        """One control step for a new IMU sample; Commands stamped with its stamp. A sample
        the supervisor refuses is Refused (the watchdog then acts); a repeat of the last
        (a lockstep resend) gets the same Commands again."""
        last = self.last_sample
        refused = self.supervisor.screen(sample, now_ns, last)
        if refused is not None:
            return refused
        if last is not None and sample.stamp_ns == last.stamp_ns:
            assert self.commands is not None  # set together with last_sample
            return self.commands
        dt = (sample.stamp_ns - last.stamp_ns) * 1e-9 if last is not None else 0.0
        self.last_sample = sample
        self.supervisor.accepted(now_ns)
        self.supervisor.check_frozen(sample, last)
        roll, pitch, yaw = euler_from_quaternion(sample.orientation)
        vertical = (rotation_matrix(sample.orientation)
                    @ np.asarray(sample.linear_acceleration))[2]
        self.height.predict(vertical, dt)
        self.ranges.fuse(sample)
        if self.status.phase in STANDING_PHASES:  # standing, no thrust yet
            self.attitude.drift.calibrate(sample.orientation, sample.linear_acceleration, dt)
        if self.supervisor.takeoff_due(sample.stamp_ns):
            self._start_takeoff(sample)
        self.supervisor.check_attitude(roll, pitch, sample.stamp_ns)
        if self.mission.needs_range:
            self.supervisor.check_range(self.height, sample.stamp_ns)
            self._check_fans(sample, vertical, dt)
        self.step = StepRecord()
        self._update_thrust(sample, vertical, dt)
        feet_off = self.status.lost_fan in FOOT_FANS
        if feet_off:  # the waist fans alone: their difference holds the pitch first
            self.thrust_n = min(self.thrust_n, self.config.max_fan_thrust_n
                                - self.config.emergency_trim_room_n)
        feet = self._feet = self.attitude.update(
            self.status, self.step, sample, (roll, pitch, yaw), dt, self.thrust_n)
        if feet_off:  # no thrust to vector: the feet held flat, their swing no disturbance
            feet = self._feet = (0.0, 0.0)
            self.status.roll_differential_n = 0.0
        elif self.status.lost_fan:
            self._lean_against_push(dt)
        self.commands = self._make_commands(sample.stamp_ns, feet)
        return self.commands

    def check_watchdog(self, now_ns: int) -> Commands | None:
        """Called by a timer. In an IMU gap the last commands are held, restamped; on a
        longer silence the failsafe ramps thrust down on its own clock and the last foot
        angles are held. Returns Commands while either lasts."""
        dt = self.supervisor.watchdog(now_ns)
        if dt is None:
            return None
        if self.supervisor.riding_through and self.commands is not None:
            return Commands(now_ns, dict(self.commands.joint_positions),
                            dict(self.commands.fan_thrusts_n))
        self.thrust_n = self.supervisor.ramp_failsafe(self.thrust_n, dt)
        self.step.laws_run.clear()
        self.status.roll_differential_n = 0.0  # no attitude to act on
        held = self.commands.joint_positions if self.commands else self.posture.joint_positions
        return Commands(now_ns, dict(held), self._fan_thrusts())

    def telemetry(self) -> Telemetry:
        return telemetry(self)

    # -- internals -----------------------------------------------------------------
    def _start_takeoff(self, sample: ImuSample) -> None:
        self._takeoff_stamp_ns = sample.stamp_ns
        for part in (self.liftoff, self.altitude, self.mission):
            part.reset()
        self.fan_loss.reset()
        self.status.com_offset_m = (self._standing_com_offset(sample)
                                    if self.config.com_from_ankle_efforts else None)
        self.attitude.start(sample, self.status.com_offset_m)
        self.height.set_reference_here()
        self.status.height_setpoint_m = None
        self.status.touchdown_stamp_ns = None
        self.supervisor.set_phase(Phase.TAKEOFF, 'takeoff')

    def _update_thrust(self, sample: ImuSample, vertical: float, dt: float) -> None:
        """The collective per fan: the mission's once it flies, else the takeoff profile,
        the landing's ramp or the failsafe's."""
        status, phase = self.status, self.status.phase
        status.thrust_saturated = False
        flown = None
        if phase in FLYING_PHASES:
            flown = self.mission.fly(self.supervisor, self.height, self.altitude, sample,
                                     vertical, dt, self.thrust_n, self._feet,
                                     self.commands.fan_thrusts_n if self.commands else None)
        if flown is not None:
            self.thrust_n, height_law_ran = flown
            if height_law_ran:
                self.step.laws_run.add('height')
        elif phase == Phase.TAKEOFF:
            self.thrust_n = self.profile.thrust((sample.stamp_ns - self._takeoff_stamp_ns) * 1e-9)
            if status.airborne:
                self.clearance.update(vertical, dt)
            elif self.liftoff.update(vertical):
                status.airborne, status.liftoff_stamp_ns = True, sample.stamp_ns
                self.clearance.reset()
                self.attitude.lift_off()
                status.height_setpoint_m = self.mission.lift_off(self.height)
        elif phase == Phase.LANDING:
            self.thrust_n = ramp_down(self.thrust_n, self.config.landing_ramp_n_per_s, dt)
            if self.thrust_n == 0.0:
                self.supervisor.mission_event(MissionEvent.LANDED, 'landed: thrust at zero')
        elif phase == Phase.FAILSAFE:
            self.thrust_n = self.supervisor.ramp_failsafe(self.thrust_n, dt)
        else:
            self.thrust_n = 0.0

    def _lean_against_push(self, dt: float) -> None:
        """With a waist fan lost the feet vector against the other's torque, and their push
        along x drives the robot into the ground sideways on: the body leans so that the
        thrust's sum points up (low-passed over PUSH_LEAN_TIME_S, the laws in between)."""
        if self.commands is None or dt <= 0.0:
            return
        thrusts = self.commands.fan_thrusts_n
        push = sum(thrusts[fan] * math.sin(pitch) for fan, pitch in zip(FOOT_FANS, self._feet))
        lift = sum(thrusts.values()) or 1.0
        lean = -math.atan2(push, lift)
        self.status.push_lean_rad += (lean - self.status.push_lean_rad) * min(
            1.0, dt / PUSH_LEAN_TIME_S)

    def _check_fans(self, sample: ImuSample, vertical: float, dt: float) -> None:
        """The fan-loss test, in the air (FAN_LOSS_AFTER_LIFTOFF_S on) before touchdown, on
        the commands in force."""
        status = self.status
        if (not self.config.fan_loss_ratio or status.liftoff_stamp_ns is None
                or sample.stamp_ns - status.liftoff_stamp_ns < FAN_LOSS_AFTER_LIFTOFF_S * 1e9
                or self.commands is None or status.touchdown_stamp_ns is not None
                or status.phase not in FLYING_PHASES):
            return
        lift = lift_per_fan_newton(sample.orientation, self._feet)
        commanded = sum(lift[fan] * thrust for fan, thrust in self.commands.fan_thrusts_n.items())
        measured = (vertical - self.height.accel_bias) * self.model.total_mass
        rates = (sample.angular_velocity[0], sample.angular_velocity[1])
        lost = self.fan_loss.update(sample.stamp_ns, commanded, measured,
                                    self.altitude.lift.gain, rates, dt)
        self.supervisor.check_fan(lost, sample.stamp_ns)

    def _fan_thrusts(self) -> dict[str, float]:
        thrusts = fan_thrusts(self.thrust_n, self.status.roll_differential_n,
                              self.status.pitch_trim_n, self.config.max_fan_thrust_n)
        return without_fan(thrusts, self.status.lost_fan)

    def _make_commands(self, stamp_ns: int, feet: tuple[float, float]) -> Commands:
        joints = ankle_targets(self.posture.joint_positions, feet, self._ankle_limits)
        self.step.feet_limited = feet_limited(joints, self.step.feet_wanted)
        return Commands(stamp_ns, joints, self._fan_thrusts())
