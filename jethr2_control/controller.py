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
from dataclasses import dataclass, field
from typing import Any, Optional, Union

import numpy as np

from jethr2_control.allocation import ankle_targets, fan_thrusts, feet_within_reach
from jethr2_control.altitude import AltitudeControl, HeightEstimator, RangefinderMount, RangeQueue
from jethr2_control.attitude import RollLaw, TvcAttitudeLaw, euler_rates
from jethr2_control.config import ControllerConfig
from jethr2_control.drift import DriftDamper
from jethr2_control.missions import make_mission
from jethr2_control.model import ForceModelParameters
from jethr2_control.standing_com import StandingCom
from jethr2_control.supervisor import (
    AIRBORNE_PHASES,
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
from jethr2_control.trim import Balance, PitchTrim
from jethr2_msgs_py import contract
from jethr2_msgs_py.robot_model import Posture, RobotModel, foot_pitch
from jethr2_msgs_py.rotations import euler_from_quaternion, rotation_matrix
from jethr2_msgs_py.samples import ImuSample

COM_SAMPLES_END_NS = 50_000_000  # the standing CoM samples end this long before takeoff


@dataclass
class Commands:
    stamp_ns: int
    joint_positions: dict[str, float]
    fan_thrusts_n: dict[str, float]


@dataclass
class StepRecord:
    """What the last step did, for telemetry: the laws that ran, the attitude setpoint
    (roll, pitch) [rad], the foot pitches the law asked for and which of them a limit cut."""
    laws_run: set[str] = field(default_factory=set)
    attitude_setpoint: tuple[float, float] = (0.0, 0.0)
    feet_wanted: Optional[tuple[float, float]] = None
    feet_limited: tuple[bool, ...] = (False, False)


class TvcController:
    def __init__(self, config: ControllerConfig, postures: Mapping[str, Posture], model: RobotModel):
        self.config, self.model, cfg = config, model, config
        self.posture = postures[cfg.posture]
        self.mission = make_mission(cfg)
        self.supervisor = Supervisor(cfg)
        self.status = self.supervisor.status
        rad = math.radians
        self.law = TvcAttitudeLaw(
            (cfg.pitch_kp, cfg.pitch_ki, cfg.pitch_kd), (cfg.yaw_kp, cfg.yaw_ki, cfg.yaw_kd),
            rad(cfg.integral_limit_deg), rad(cfg.max_common_foot_pitch_deg),
            rad(self.mission.max_differential_foot_pitch_deg), self.posture.foot_pitch_range,
            cfg.rate_filter_hz)
        self.roll_law = RollLaw((cfg.roll_kp, cfg.roll_ki, cfg.roll_kd), cfg.max_roll_differential_n,
                                cfg.max_roll_differential_n, cfg.rate_filter_hz,
                                self.mission.roll_lead_s)
        self.height = HeightEstimator(cfg.height_accel_noise_m_s2, cfg.range_noise_m,
                                      cfg.range_outlier_m, cfg.range_timeout_s)
        sensor = model.link_transform(contract.RANGE_FRAME, {})
        self.ranges = RangeQueue(self.height, RangefinderMount(tuple(sensor[:3, 3]),
                                                               tuple(sensor[:3, 0])))
        self.altitude = AltitudeControl(cfg, model.total_mass)
        self.trim = PitchTrim(cfg, ForceModelParameters.from_robot(model, self.posture),
                              model.total_mass)
        self.standing_com = StandingCom(model, self.posture.joint_positions)
        self.drift = DriftDamper(cfg.drift_gain, rad(cfg.max_lean_deg))
        self.profile = ThrustProfile(cfg.takeoff_thrust_n, cfg.thrust_ramp_time_s)
        self.liftoff = LiftoffDetector(cfg.liftoff_accel_margin_m_s2, cfg.liftoff_confirm_samples)
        self.clearance = GroundClearance(cfg.foot_half_length_m)
        self._ankle_limits = {f'{leg}_ankle_pitch': model.limits(f'{leg}_ankle_pitch')
                              for leg in contract.LEGS}
        self.thrust_n = 0.0
        self.last_sample: Optional[ImuSample] = None
        self.commands: Optional[Commands] = None  # the last step's
        self.step = StepRecord()
        self.step.attitude_setpoint = (0.0, rad(cfg.pitch_setpoint_deg))
        self.yaw_setpoint = 0.0
        self._takeoff_stamp_ns = 0  # set when the takeoff starts
        self._com_sample_ns: Optional[int] = None  # stamp of the newest standing CoM sample
        self._feet = (0.0, 0.0)  # the foot pitches in force, base_link [rad]

    @classmethod
    def with_overrides(cls, overrides: Mapping[str, Any], postures: Mapping[str, Posture],
                       model: RobotModel) -> 'TvcController':
        """A controller on the defaults with these parameters over them (a ValueError names
        an unknown one or one out of its range)."""
        return cls(ControllerConfig.from_mapping(overrides), postures, model)

    # -- what the robot shows standing ---------------------------------------------
    def com_ahead_of_model_m(self) -> Optional[float]:
        """Where the CoM sits ahead of the model: standing, what the ankles show now; from
        the takeoff command on, what they showed then, which the flight's trim uses (in the
        air the efforts carry the feet's own loads). None before it is known or measured."""
        if self.status.phase not in STANDING_PHASES:
            return self.status.com_offset_m
        return None if self.last_sample is None else self._standing_com_offset(self.last_sample)

    def balance_now(self) -> Optional[Balance]:
        """The mission's Balance at com_ahead_of_model_m(), None where it has none."""
        return self.mission.balance(self.trim, self.com_ahead_of_model_m())

    def _standing_com_offset(self, sample: ImuSample) -> Optional[float]:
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
                              ankle_efforts: Optional[tuple[float, float]] = None,
                              stamp_ns: Optional[int] = None) -> None:
        """Fresh joint states; the (left, right) ankle pitch efforts [N m] of the message
        stamped stamp_ns, when it carries them, are a standing sample of the CoM while
        disarmed or armed. Timed by the stamps, and a message not newer than the last
        sample (a lockstep resend) is no new sample: the estimate is the same at any speed."""
        self.supervisor.last_joint_states_ns = now_ns
        last, due = self._com_sample_ns, self.supervisor.takeoff_due_ns
        if (ankle_efforts is None or stamp_ns is None or not self.config.com_from_ankle_efforts
                or self.status.phase not in STANDING_PHASES
                or (last is not None and stamp_ns <= last)
                # the countdown's last samples may come in after the IMU sample that ends it
                or (due is not None and stamp_ns > due - COM_SAMPLES_END_NS)):
            return
        self._com_sample_ns = stamp_ns
        self.standing_com.update(sum(ankle_efforts),
                                 (stamp_ns - last) * 1e-9 if last is not None else 0.0)

    def range_received(self, stamp_ns: int, distance_m: float) -> None:
        """A rangefinder reading (REP-117: +-inf or NaN = no reading): RangeQueue."""
        self.ranges.received(stamp_ns, distance_m, self.last_sample)

    # -- the loop ------------------------------------------------------------------
    def update(self, sample: ImuSample, now_ns: int) -> Union[Commands, Refused]:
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
        roll, pitch, yaw = euler_from_quaternion(sample.orientation)
        vertical = (rotation_matrix(sample.orientation)
                    @ np.asarray(sample.linear_acceleration))[2]
        self.height.predict(vertical, dt)
        self.ranges.fuse(sample)
        if self.status.phase in STANDING_PHASES:  # standing, no thrust yet
            self.drift.calibrate(sample.orientation, sample.linear_acceleration, dt)
        if self.supervisor.takeoff_due(sample.stamp_ns):
            self._start_takeoff(sample)
        self.supervisor.check_attitude(roll, pitch, sample.stamp_ns)
        if self.mission.needs_range:
            self.supervisor.check_range(self.height.range_age_ns(sample.stamp_ns),
                                        self.height.range_lost(sample.stamp_ns))
        self.step = StepRecord()
        self._update_thrust(sample, vertical, dt)
        feet = self._attitude(sample, (roll, pitch, yaw), dt)
        self.commands = self._make_commands(sample.stamp_ns, feet)
        return self.commands

    def check_watchdog(self, now_ns: int) -> Optional[Commands]:
        """Called by a timer. On IMU silence, the failsafe ramps thrust down on its own
        clock and the last foot angles are held. Returns Commands while it does."""
        dt = self.supervisor.watchdog(now_ns)
        if dt is None:
            return None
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
        _, _, self.yaw_setpoint = euler_from_quaternion(sample.orientation)
        for part in (self.liftoff, self.law, self.roll_law, self.altitude, self.mission):
            part.reset()
        self.status.com_offset_m = (self._standing_com_offset(sample)
                                    if self.config.com_from_ankle_efforts else None)
        self.trim.start(self.status.com_offset_m)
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
                for part in (self.clearance, self.law, self.roll_law, self.drift):
                    part.reset()
                status.height_setpoint_m = self.mission.lift_off(self.height)
        elif phase == Phase.LANDING:
            self.thrust_n = ramp_down(self.thrust_n, self.config.landing_ramp_n_per_s, dt)
            if self.thrust_n == 0.0:
                self.supervisor.mission_event(MissionEvent.LANDED, 'landed: thrust at zero')
        elif phase == Phase.FAILSAFE:
            self.thrust_n = self.supervisor.ramp_failsafe(self.thrust_n, dt)
        else:
            self.thrust_n = 0.0

    def _attitude(self, sample: ImuSample, attitude: tuple[float, float, float],
                  dt: float) -> tuple[float, float]:
        """The attitude laws of one step: the feet's pitch (returned, (left, right) [rad]),
        the foot fans' roll difference and the waist fans' trim (into status)."""
        cfg, status, step, mission = self.config, self.status, self.step, self.mission
        roll, pitch, yaw = attitude
        feet = (0.0, 0.0)
        status.roll_differential_n = 0.0
        roll_rate, pitch_rate, yaw_rate = euler_rates(roll, pitch, sample.angular_velocity)
        roll_setpoint, pitch_setpoint = 0.0, math.radians(cfg.pitch_setpoint_deg)
        waist_share = mission.waist_share(status.liftoff_stamp_ns, sample.stamp_ns)
        if status.touchdown_stamp_ns is not None and status.phase == Phase.LANDING:
            feet = mission.touchdown_feet(self.thrust_n) or feet
        elif status.airborne and status.phase in AIRBORNE_PHASES:
            lean_roll, lean_pitch = mission.lean(self.drift, sample, dt)
            roll_setpoint += lean_roll
            pitch_setpoint += lean_pitch
            foot = status.foot = self.law.update(
                pitch - pitch_setpoint, pitch_rate, yaw - self.yaw_setpoint, yaw_rate, dt,
                cfg.enable_pitch_control, cfg.enable_yaw_control,
                mission.foot_feedforward(self.trim, waist_share))
            mission.learn_trim(self.trim, foot, dt)
            step.laws_run.add('attitude')
            step.feet_wanted = (foot.common + foot.differential, foot.common - foot.differential)
            feet = feet_within_reach(foot, mission.foot_reach(self.height, self.clearance))
        self._feet = feet
        step.attitude_setpoint = (roll_setpoint, pitch_setpoint)
        if cfg.enable_roll_control and status.phase in FLYING_PHASES:
            # from the takeoff command on, as the pitch trim: a robot light on its feet
            # but not yet airborne can tip over sideways
            status.roll_differential_n = self.roll_law.update(roll - roll_setpoint, roll_rate, dt)
            step.laws_run.add('roll')
        if status.phase in FLYING_PHASES:
            status.pitch_trim_n = self.trim.update(
                mission, pitch - pitch_setpoint, pitch_rate, dt, self.thrust_n,
                status.roll_differential_n, waist_share, status.airborne,
                self.altitude.flying_mass_kg())
            step.laws_run.add('trim')
        return feet

    def _fan_thrusts(self) -> dict[str, float]:
        return fan_thrusts(self.thrust_n, self.status.roll_differential_n,
                           self.status.pitch_trim_n, self.config.max_fan_thrust_n)

    def _make_commands(self, stamp_ns: int, feet: tuple[float, float]) -> Commands:
        joints = ankle_targets(self.posture.joint_positions, feet, self._ankle_limits)
        wanted = self.step.feet_wanted
        self.step.feet_limited = tuple(
            wanted is not None and abs(foot_pitch(joints, leg) - want) > 1e-9
            for leg, want in zip(contract.LEGS, wanted or (0.0, 0.0)))
        return Commands(stamp_ns, joints, self._fan_thrusts())
