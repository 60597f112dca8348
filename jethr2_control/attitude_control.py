"""Attitude control of one step (PX4's attitude controller): from the measured attitude and
the mission's setpoints to the feet's pitch, the foot fans' roll difference and the waist
fans' pitch trim. The laws themselves are in attitude.py and trim.py; allocation turns
their outputs into fan thrusts and joint targets. No ROS here.
"""
import math
from dataclasses import dataclass, field

from jethr2_control.allocation import feet_within_reach
from jethr2_control.altitude import AltitudeControl, HeightEstimator
from jethr2_control.attitude import attitude_laws, euler_rates
from jethr2_control.config import ControllerConfig
from jethr2_control.drift import DriftDamper
from jethr2_control.missions import Mission
from jethr2_control.model import ForceModelParameters
from jethr2_control.supervisor import AIRBORNE_PHASES, FLYING_PHASES, Phase, Status
from jethr2_control.takeoff import GroundClearance
from jethr2_control.trim import PitchTrim
from jethr2_msgs_py.rotations import euler_from_quaternion
from jethr2_msgs_py.samples import ImuSample


@dataclass
class StepRecord:
    """What the last step did, for telemetry: the laws that ran, the attitude setpoint
    (roll, pitch) [rad], the foot pitches the law asked for and which of them a limit cut."""
    laws_run: set[str] = field(default_factory=set)
    attitude_setpoint: tuple[float, float] = (0.0, 0.0)
    feet_wanted: tuple[float, float] | None = None
    feet_limited: tuple[bool, ...] = (False, False)


class AttitudeControl:
    def __init__(self, config: ControllerConfig, mission: Mission, foot_range: tuple[float, float],
                 force_model: ForceModelParameters, total_mass_kg: float,
                 height: HeightEstimator, clearance: GroundClearance, altitude: AltitudeControl):
        """height, clearance, altitude: the estimators it reads where it needs them (the
        feet's reach in the air, the weight shown there for the trim's lift margin)."""
        self.config, self.mission = config, mission
        self.height, self.clearance, self.altitude = height, clearance, altitude
        self.law, self.roll_law = attitude_laws(config, mission.max_differential_foot_pitch_deg,
                                                foot_range, mission.roll_lead_s)
        self.trim = PitchTrim(config, force_model, total_mass_kg)
        self.drift = DriftDamper(config.drift_gain, math.radians(config.max_lean_deg))
        self.yaw_setpoint = 0.0  # the heading at the takeoff command [rad]

    def start(self, sample: ImuSample, com_ahead_of_model_m: float | None) -> None:
        """At the takeoff command: hold this heading; the trim about the CoM measured."""
        _, _, self.yaw_setpoint = euler_from_quaternion(sample.orientation)
        self.law.reset()
        self.roll_law.reset()
        self.trim.start(com_ahead_of_model_m)

    def lift_off(self) -> None:
        for part in (self.law, self.roll_law, self.drift):
            part.reset()

    def update(self, status: Status, step: StepRecord, sample: ImuSample,
               attitude: tuple[float, float, float], dt: float,
               thrust_n: float) -> tuple[float, float]:
        """The feet's pitch (left, right) [rad], returned; the roll difference and the trim
        [N] go into status, what ran into step."""
        cfg, mission = self.config, self.mission
        roll, pitch, yaw = attitude
        feet = (0.0, 0.0)
        status.roll_differential_n = 0.0
        roll_rate, pitch_rate, yaw_rate = euler_rates(roll, pitch, sample.angular_velocity)
        roll_setpoint, pitch_setpoint = 0.0, math.radians(cfg.pitch_setpoint_deg)
        waist_share = mission.waist_share(status.liftoff_stamp_ns, sample.stamp_ns)
        if status.touchdown_stamp_ns is not None and status.phase == Phase.LANDING:
            feet = mission.touchdown_feet(thrust_n) or feet
        elif status.airborne and status.phase in AIRBORNE_PHASES:
            lean_roll, lean_pitch = mission.lean(self.drift, sample, dt)
            roll_setpoint += lean_roll
            pitch_setpoint += lean_pitch + status.push_lean_rad
            foot = status.foot = self.law.update(
                pitch - pitch_setpoint, pitch_rate, yaw - self.yaw_setpoint, yaw_rate, dt,
                cfg.enable_pitch_control, cfg.enable_yaw_control,
                mission.foot_feedforward(self.trim, waist_share))
            mission.learn_trim(self.trim, foot, dt)
            step.laws_run.add('attitude')
            step.feet_wanted = (foot.common + foot.differential, foot.common - foot.differential)
            feet = feet_within_reach(foot, mission.foot_reach(self.height, self.clearance))
        step.attitude_setpoint = (roll_setpoint, pitch_setpoint)
        if cfg.enable_roll_control and status.phase in FLYING_PHASES:
            # from the takeoff command on, as the pitch trim: a robot light on its feet
            # but not yet airborne can tip over sideways
            status.roll_differential_n = self.roll_law.update(roll - roll_setpoint, roll_rate, dt)
            step.laws_run.add('roll')
        if status.phase in FLYING_PHASES:
            status.pitch_trim_n = self.trim.update(
                mission, pitch - pitch_setpoint, pitch_rate, dt, thrust_n,
                status.roll_differential_n, waist_share, status.airborne,
                self.altitude.flying_mass_kg)
            step.laws_run.add('trim')
        return feet
