"""The missions: what a flight does between the takeoff command and the landing.

HoverMission climbs to hover_height_m on the height loop, holds it for hover_time_s, descends
and touches down, then the fans idle and the controller disarms. PaperMission flies the
paper's preplanned thrust (the takeoff profile) until land, with the waist fans' trim
fading to the feet after liftoff. make_mission() picks one from the configuration, once
for the controller's life (its parameters change only while disarmed); the rest of the
controller asks the mission, never which mission it is. No ROS here.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping

from jethr2_control.altitude import AltitudeControl, HeightEstimator, lift_per_fan_newton
from jethr2_control.attitude import FootPitch, clamp
from jethr2_control.config import ControllerConfig
from jethr2_control.drift import DriftDamper
from jethr2_control.landing import TouchdownDetector
from jethr2_control.supervisor import MissionEvent, Phase, Supervisor
from jethr2_control.takeoff import GroundClearance, foot_reach, ramp_down
from jethr2_control.trim import Balance, PitchTrim
from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY
from jethr2_msgs_py.samples import ImuSample

TRIM_LIFT_MARGIN = 1.05  # hover: the pitch trim may cost lift only down to 105 % of the weight
APPROACH_RATE_PER_S = 2.0  # climb rate per metre still to climb near the hover height
HEIGHT_REACHED_M = 0.005  # the climb ends this close to the hover height


class PaperMission:
    """The paper's experiment: the thrust profile until land, the feet alone in the air."""

    name = 'paper'
    needs_range = False

    def __init__(self, config: ControllerConfig):
        self.config = config
        self.max_differential_foot_pitch_deg = config.paper_max_differential_foot_pitch_deg
        self.roll_lead_s = 0.0  # at 48 N a fan, what a lead asks of the feet costs lift

    def reset(self) -> None:
        """At the takeoff command."""

    def fly(self, supervisor: Supervisor, height: HeightEstimator, altitude: AltitudeControl,
            sample: ImuSample, vertical: float, dt: float, thrust_n: float,
            feet: tuple[float, float],
            commanded: Mapping[str, float] | None) -> tuple[float, bool] | None:
        """None: the takeoff profile flies the thrust, the mission holds no height."""
        return None

    def lift_off(self, height: HeightEstimator) -> float | None:
        """The height setpoint at liftoff; None: the mission holds no height."""
        return None

    def land_message(self, airborne: bool) -> str:
        return 'landing: thrust ramps down'

    def waist_share(self, liftoff_stamp_ns: int | None, stamp_ns: int) -> float:
        """The share of the pitch trim the waist fans carry, 1 until liftoff, then falling
        to 0 over pitch_dt_fade_s as the feet take it over."""
        if liftoff_stamp_ns is None:
            return 1.0
        fade_ns = self.config.pitch_dt_fade_s * 1e9
        return clamp(1.0 - (stamp_ns - liftoff_stamp_ns) / fade_ns, 0.0, 1.0) if fade_ns else 0.0

    def waist_trim(self, trim_n: float, learned_n: float, waist_share: float) -> float:
        return trim_n * waist_share

    def spare_lift_n(self, airborne: bool, thrust_n: float,
                     flying_mass_kg: Callable[[], float]) -> float:
        """Lift the trim may spend: none; the feet take the trim over, as the paper argues."""
        return 0.0

    def foot_feedforward(self, trim: PitchTrim, waist_share: float) -> float:
        return trim.foot_feedforward(waist_share)

    def lean(self, drift: DriftDamper, sample: ImuSample, dt: float) -> tuple[float, float]:
        """(roll, pitch) lean against the drift [rad]: none."""
        return 0.0, 0.0

    def learn_trim(self, trim: PitchTrim, foot: FootPitch, dt: float) -> None:
        """The waist fans learn nothing from the feet in the paper's flight."""

    def foot_reach(self, height: HeightEstimator, clearance: GroundClearance) -> float:
        """From the climb since liftoff (GroundClearance)."""
        return clearance.max_foot_pitch()

    def touchdown_feet(self, thrust_n: float) -> tuple[float, float] | None:
        return None

    def balance(self, trim: PitchTrim, com_ahead_of_model_m: float | None) -> Balance | None:
        """None: its feet take the trim over by design."""
        return None


class HoverMission:
    """Climb, hold, descend and touch down on the height loop, rangefinder and IMU fused."""

    name = 'hover'
    needs_range = True

    def __init__(self, config: ControllerConfig):
        self.config = config
        self.max_differential_foot_pitch_deg = config.max_differential_foot_pitch_deg
        self.roll_lead_s = config.roll_lead_s
        self.touchdown = TouchdownDetector(config)
        self._hover_since_ns: int | None = None
        self._touchdown_thrust_n = 0.0
        self._touchdown_feet = (0.0, 0.0)

    def reset(self) -> None:
        self.touchdown.reset()

    def lift_off(self, height: HeightEstimator) -> float | None:
        return max(0.0, height.height)

    def land_message(self, airborne: bool) -> str:
        if airborne:
            return f'landing: descending at {self.config.descent_rate_m_s} m/s'
        return 'landing: thrust ramps down'  # not yet airborne: the takeoff ramp's way

    def waist_share(self, liftoff_stamp_ns: int | None, stamp_ns: int) -> float:
        return 1.0

    def waist_trim(self, trim_n: float, learned_n: float, waist_share: float) -> float:
        return trim_n + learned_n

    def spare_lift_n(self, airborne: bool, thrust_n: float,
                     flying_mass_kg: Callable[[], float]) -> float:
        """In the air, lift beyond 105 % of the weight the robot shows there (weak fans at
        the takeoff thrust would otherwise never leave the ground with the trim paid)."""
        if not airborne:
            return 0.0
        return (len(contract.FAN_NAMES) * thrust_n
                - TRIM_LIFT_MARGIN * (flying_mass_kg() * GRAVITY))

    def foot_feedforward(self, trim: PitchTrim, waist_share: float) -> float:
        return 0.0

    def lean(self, drift: DriftDamper, sample: ImuSample, dt: float) -> tuple[float, float]:
        return drift.update(sample.orientation, sample.linear_acceleration, dt)

    def learn_trim(self, trim: PitchTrim, foot: FootPitch, dt: float) -> None:
        """What the feet's common pitch still holds, the waist fans slowly learn."""
        trim.learn(self.config.pitch_trim_rate * foot.common * dt)

    def foot_reach(self, height: HeightEstimator, clearance: GroundClearance) -> float:
        """From the height estimate, which the landing needs too."""
        return foot_reach(height.height, self.config.foot_half_length_m)

    def touchdown_feet(self, thrust_n: float) -> tuple[float, float] | None:
        """On the ground the law would push the toes into it: the feet flatten as the
        weight comes onto them, in step with the thrust's ramp-down."""
        share = thrust_n / self._touchdown_thrust_n if self._touchdown_thrust_n else 0.0
        return self._touchdown_feet[0] * share, self._touchdown_feet[1] * share

    def balance(self, trim: PitchTrim, com_ahead_of_model_m: float | None) -> Balance | None:
        return None if com_ahead_of_model_m is None else trim.balance(com_ahead_of_model_m)

    def fly(self, supervisor: Supervisor, height: HeightEstimator, altitude: AltitudeControl,
            sample: ImuSample, vertical: float, dt: float, thrust_n: float,
            feet: tuple[float, float],
            commanded: Mapping[str, float] | None) -> tuple[float, bool] | None:
        """(thrust per fan [N], whether the height loop ran) of one airborne step, None
        before liftoff: climb, hold, descend on the height loop; after touchdown the fans
        ramp down and the supervisor disarms. feet: the foot pitches in force; commanded:
        each fan's thrust in force (None before the first)."""
        cfg, status, now = self.config, supervisor.status, sample.stamp_ns
        if status.height_setpoint_m is None:  # set at liftoff
            return None
        if status.touchdown_stamp_ns is not None:
            thrust_n = ramp_down(thrust_n, cfg.touchdown_ramp_n_per_s, dt)
            if thrust_n == 0.0:
                supervisor.mission_event(MissionEvent.TOUCHED_DOWN,
                                         'landed: touched down, fans idle, disarmed')
            return thrust_n, False
        climb = self._advance(supervisor, now, dt)
        assert status.height_setpoint_m is not None  # set at liftoff
        if status.phase == Phase.LANDING:
            climb = -cfg.descent_rate_m_s
            if height.height < cfg.flare_height_m:
                climb = -min(cfg.descent_rate_m_s, cfg.touchdown_rate_m_s)
            # below the ground on purpose: the loop keeps pushing down until touchdown
            status.height_setpoint_m = max(-0.5, status.height_setpoint_m + climb * dt)
            if self.touchdown.update(height, vertical, altitude.accel_asked,
                                     status.height_setpoint_m, now):
                status.touchdown_stamp_ns = now
                status.reason = 'touched down: fans ramp down'
                self._touchdown_thrust_n, self._touchdown_feet = thrust_n, feet
        lift = lift_per_fan_newton(sample.orientation, feet)
        if status.touchdown_stamp_ns is None and commanded is not None:
            altitude.learn(lift, commanded, height, vertical, dt)
        thrust_n, status.thrust_saturated = altitude.thrust(
            height, status.height_setpoint_m, climb, dt, status.phase != Phase.TAKEOFF, lift,
            status.roll_differential_n, status.pitch_trim_n)
        return thrust_n, True

    def _advance(self, supervisor: Supervisor, now_ns: int, dt: float) -> float:
        """The climb to the hover height and the hold; the setpoint's climb rate [m/s]."""
        cfg, status = self.config, supervisor.status
        assert status.height_setpoint_m is not None  # set at liftoff
        target, climb = cfg.hover_height_m, 0.0
        if status.phase == Phase.TAKEOFF:
            # the climb slows as the setpoint nears the height, so the robot does not overshoot
            climb = min(cfg.climb_rate_m_s, APPROACH_RATE_PER_S * (target - status.height_setpoint_m))
            status.height_setpoint_m += climb * dt
            if target - status.height_setpoint_m < HEIGHT_REACHED_M:
                climb = 0.0
                self._hover_since_ns = now_ns
                supervisor.mission_event(MissionEvent.HEIGHT_REACHED, f'hovering at {target} m')
        elif status.phase == Phase.HOVER:
            assert self._hover_since_ns is not None  # set on entering the phase
            hover_time_ns = cfg.hover_time_s * 1e9
            if hover_time_ns and now_ns - self._hover_since_ns >= hover_time_ns:
                supervisor.mission_event(MissionEvent.HOVER_DONE,
                                         f'landing after {cfg.hover_time_s} s of hover')
        return climb


Mission = HoverMission | PaperMission  # the same methods, each in its own way


def make_mission(config: ControllerConfig) -> Mission:
    return HoverMission(config) if config.hovering else PaperMission(config)
