"""ControllerConfig: every parameter of tvc_controller, typed, each field carrying its ParamSpec.

The node declares ControllerConfig.specs() as ROS parameters and builds one ControllerConfig
from their values; the flight code reads attributes, never string keys. Why a default is
what it is (the campaigns behind a gain) is in docs/notes/, not here. No ROS here.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from jethr2_msgs_py import contract
from jethr2_msgs_py.params import ParamSpec
from jethr2_msgs_py.robot_model import DEFAULT_POSTURE, POSTURES

CONDITIONS = {
    # the paper's three experimental conditions: (pitch control, yaw control)
    'pitch_yaw': (True, True),
    'pitch_only': (True, False),
    'off': (False, False),
}
MISSIONS = ('hover', 'paper')


def param(default: Any, description: str, unit: str = '', low: float | None = None,
          high: float | None = None, choices: tuple = ()) -> Any:
    """A dataclass field whose metadata holds what its ParamSpec needs but the name."""
    return dataclasses.field(default=default, metadata={
        'description': description, 'unit': unit, 'min': low, 'max': high, 'choices': choices})


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    # -- mission ---------------------------------------------------------------------------
    mission: str = param('hover', 'What takeoff flies: hover climbs to hover_height_m, holds, '
                         'lands and disarms; paper flies the paper\'s open-loop thrust until land.',
                         choices=MISSIONS)
    hover_height_m: float = param(1.0, 'Height above the takeoff spot that the hover mission '
                                  'holds.', 'm', 0.2, 5.0)
    hover_time_s: float = param(3.0, 'How long the hover mission holds its height before it '
                                'lands; 0 = until land is called.', 's', 0.0, 3600.0)
    climb_rate_m_s: float = param(0.6, 'Climb rate of the height setpoint after liftoff.',
                                  'm/s', 0.05, 2.0)
    descent_rate_m_s: float = param(0.3, 'Descent rate of the height setpoint when landing.',
                                    'm/s', 0.05, 1.0)
    flare_height_m: float = param(0.3, 'Below this estimated height the descent slows to '
                                  'touchdown_rate_m_s.', 'm', 0.0, 2.0)
    touchdown_rate_m_s: float = param(0.15, 'Descent rate over the last flare_height_m, so '
                                      'that a pitched foot meets the ground gently.', 'm/s',
                                      0.02, 1.0)
    posture: str = param(DEFAULT_POSTURE, 'Takeoff posture the posture joints hold (the '
                         'postures file): P0 balanced, P1-P3 the paper\'s.', choices=POSTURES)
    postures_file: str = param('postures.yaml', 'Posture table: a path, or a file name in the '
                               'package\'s config/.')
    # -- attitude: pitch and yaw by the feet -------------------------------------------------
    enable_pitch_control: bool = param(True, 'Pitch loop on: the common foot pitch (and the '
                                       'waist fans\' PD) act on the pitch error.')
    enable_yaw_control: bool = param(True, 'Yaw loop on: the differential foot pitch acts on '
                                     'the yaw error.')
    pitch_kp: float = param(5.0, 'Common foot pitch per body pitch error.', 'rad/rad', 0.0, 20.0)
    pitch_kd: float = param(0.35, 'Common foot pitch per body pitch rate.', 'rad/(rad/s)',
                            0.0, 5.0)
    pitch_ki: float = param(1.0, 'Common foot pitch per integrated pitch error; 0 as in the '
                            'paper.', 'rad/(rad s)', 0.0, 20.0)
    yaw_kp: float = param(1.5, 'Differential foot pitch per yaw error.', 'rad/rad', 0.0, 20.0)
    yaw_kd: float = param(0.3, 'Differential foot pitch per yaw rate.', 'rad/(rad/s)', 0.0, 5.0)
    yaw_ki: float = param(0.5, 'Differential foot pitch per integrated yaw error.',
                          'rad/(rad s)', 0.0, 20.0)
    # -- attitude: roll by the foot fans' thrust difference ----------------------------------
    enable_roll_control: bool = param(True, 'Roll loop on: the thrust difference of the two '
                                      'foot fans acts on the roll error.')
    roll_kp: float = param(160.0, 'Foot-fan thrust difference (left - right) / 2 per roll '
                           'error.', 'N/rad', 0.0, 500.0)
    roll_kd: float = param(30.0, 'Foot-fan thrust difference per roll rate.', 'N/(rad/s)',
                           0.0, 100.0)
    roll_ki: float = param(40.0, 'Foot-fan thrust difference per integrated roll error.',
                           'N/(rad s)', 0.0, 500.0)
    roll_lead_s: float = param(0.05, 'Hover mission: the roll difference leads by this times '
                               'its rate of change, against the fans\' spool-up lag; 0 = off '
                               '(always off in the paper mission).', 's', 0.0, 0.5)
    max_roll_differential_n: float = param(14.0, 'Limit of the foot-fan thrust difference '
                                           '(left - right) / 2.', 'N', 0.0, 25.0)
    # -- attitude: pitch trim by the waist fans ----------------------------------------------
    pitch_trim_rate: float = param(40.0, 'Hover mission: how fast the waist fans take the '
                                   'pitch trim over from the feet, per radian of common foot '
                                   'pitch; 0 = off.', 'N/(s rad)', 0.0, 1000.0)
    pitch_feedforward: bool = param(True, 'The waist fans\' thrust difference carries the '
                                    'pitch torque of four equal fans about the CoM (the '
                                    'model\'s, moved by what the ankles showed standing), from '
                                    'the takeoff command on.')
    com_from_ankle_efforts: bool = param(True, 'Standing, estimate how far the CoM sits ahead '
                                         'of the model from the ankle pitch efforts in '
                                         'joint_states.')
    pitch_dt_kp: float = param(200.0, 'Waist-fan thrust difference (front - rear) / 2 per '
                               'pitch error, from the takeoff command on; it acts while the '
                               'feet still stand flat; 0 = off (the paper: the feet alone).',
                               'N/rad', 0.0, 5000.0)
    pitch_dt_kd: float = param(30.0, 'Waist-fan thrust difference per pitch rate.',
                               'N/(rad/s)', 0.0, 500.0)
    pitch_dt_fade_s: float = param(0.5, 'Paper mission: after liftoff the waist fans\' '
                                   'feed-forward and PD fade out over this time and the feet '
                                   'take the trim over.', 's', 0.0, 10.0)
    max_pitch_trim_n: float = param(20.0, 'Limit of the waist-fan thrust difference (front - '
                                    'rear) / 2; the fans\' headroom and the lift margin limit '
                                    'it further.', 'N', 0.0, 25.0)
    balance_margin_n: float = param(6.0, 'Hover mission, standing: the diagnostics warn when '
                                    'the waist-fan trim the CoM needs at hover thrust leaves '
                                    'less than this of what the fans and the drift lean give.',
                                    'N', 0.0, 50.0)
    drift_gain: float = param(0.15, 'Hover mission: body lean against the horizontal velocity '
                              'integrated from the IMU; 0 = off.', 'rad/(m/s)', 0.0, 1.0)
    max_lean_deg: float = param(1.0, 'Largest lean the drift damping asks for.', 'deg',
                                0.0, 15.0)
    # -- height ------------------------------------------------------------------------------
    height_kp: float = param(6.0, 'Vertical acceleration per height error.', '1/s^2', 0.0, 100.0)
    height_kd: float = param(4.0, 'Vertical acceleration per climb-rate error.', '1/s', 0.0, 50.0)
    height_ki: float = param(4.0, 'Vertical acceleration per integrated height error.',
                             '1/s^3', 0.0, 50.0)
    lift_learning_time_s: float = param(0.5, 'Hover mission: time constant of learning, in the '
                                        'air, how much lift a commanded newton really makes '
                                        'against the model; the weight feed-forward uses it; '
                                        '0 = off.', 's', 0.0, 60.0)
    fan_time_constant_s: float = param(0.08, 'Spool-up time constant the lift learning '
                                       'expects of the fans (90 mm EDFs: 40-150 ms).', 's',
                                       0.0, 1.0)
    max_vertical_accel_m_s2: float = param(3.0, 'Largest vertical acceleration the height loop '
                                           'asks for.', 'm/s^2', 0.1, 9.0)
    height_integral_limit_m_s2: float = param(2.0, 'Largest acceleration the height loop\'s I '
                                              'term may contribute.', 'm/s^2', 0.0, 9.0)
    max_fan_thrust_n: float = param(50.0, 'Largest thrust of one fan (the 90 mm fans: 50).',
                                    'N', 1.0, 100.0)
    range_timeout_s: float = param(0.3, 'Rangefinder silence that ends a hover flight in the '
                                   'failsafe; shorter gaps are bridged by the IMU.', 's',
                                   0.02, 10.0)
    range_stuck_s: float = param(0.3, 'A range reading repeated to the centimetre this long, '
                                 'above 0.15 m, while the IMU alone moved the height '
                                 'range_stuck_m from it, is a stuck sensor: taken back and not '
                                 'fused until it changes (then the landing); 0 = off.', 's',
                                 0.0, 10.0)
    range_stuck_m: float = param(0.05, 'How far the IMU alone must have moved the height from '
                                 'a repeated range reading for range_stuck_s to call it stuck.',
                                 'm', 0.0, 2.0)
    range_wild_share: float = param(0.2, 'More outliers than this share of the last 50 range '
                                    'readings is a wild sensor: not fused until the share '
                                    'falls back (and range_timeout_s later, the landing).', '',
                                    0.0, 1.0)
    range_noise_m: float = param(0.03, 'Rangefinder noise the height estimate assumes, 1 '
                                 'sigma.', 'm', 0.001, 1.0)
    range_outlier_m: float = param(0.3, 'A reading this far from the height estimate is '
                                   'dropped as an outlier.', 'm', 0.01, 10.0)
    height_accel_noise_m_s2: float = param(0.5, 'Vertical acceleration noise the height '
                                           'estimate assumes, 1 sigma.', 'm/s^2', 0.001, 20.0)
    touchdown_height_m: float = param(0.1, 'Below this estimated height, a descent that stops '
                                      'while the setpoint goes on down is a touchdown.', 'm',
                                      0.0, 1.0)
    touchdown_accel_m_s2: float = param(1.5, 'Below touchdown_height_m, a vertical specific '
                                        'force this far above g is the feet striking the '
                                        'ground.', 'm/s^2', 0.1, 50.0)
    blind_touchdown_sigmas: float = param(2.0, 'With the rangefinder lost, the touchdown gate '
                                          'is touchdown_height_m plus this many standard '
                                          'deviations of the IMU-only height estimate.', '',
                                          0.0, 10.0)
    touchdown_time_s: float = param(0.0, 'How long height and climb rate must stay at '
                                    'touchdown before the fans idle and the controller '
                                    'disarms.', 's', 0.0, 5.0)
    # -- filters and limits ------------------------------------------------------------------
    rate_filter_hz: float = param(11.0, 'Cut-off of the low-pass on the body rates of the D '
                                  'terms; 0 = unfiltered.', 'Hz', 0.0, 125.0)
    integral_limit_deg: float = param(10.0, 'Largest foot pitch the I terms may contribute.',
                                      'deg', 0.0, 45.0)
    pitch_setpoint_deg: float = param(0.0, 'Body pitch held in the air, + nose down.', 'deg',
                                      -20.0, 20.0)
    max_common_foot_pitch_deg: float = param(40.0, 'Limit of the common foot pitch.', 'deg',
                                             0.0, 90.0)
    max_differential_foot_pitch_deg: float = param(15.0, 'Hover mission: limit of the '
                                                   'left-right foot pitch difference / 2.',
                                                   'deg', 0.0, 45.0)
    paper_max_differential_foot_pitch_deg: float = param(20.0, 'Paper mission: limit of the '
                                                         'left-right foot pitch difference / '
                                                         '2; its feet carry the whole pitch '
                                                         'trim after pitch_dt_fade_s.', 'deg',
                                                         0.0, 45.0)
    # -- takeoff and landing -----------------------------------------------------------------
    takeoff_delay_s: float = param(0.5, 'After the takeoff command the robot stands still this '
                                   'long before the fans start, and the standing calibration '
                                   '(height reference, IMU bias, CoM) averages over it; 0 = at '
                                   'once (the paper).', 's', 0.0, 10.0)
    takeoff_thrust_n: float = param(48.0, 'Thrust of every fan at the end of the takeoff ramp.',
                                    'N', 0.0, 50.0)
    thrust_ramp_time_s: float = param(0.5, 'Time from zero to takeoff thrust.', 's', 0.0, 10.0)
    landing_ramp_n_per_s: float = param(30.0, 'Per-fan thrust ramp-down rate of land before '
                                        'the hover mission is airborne, and of the paper '
                                        'mission.', 'N/s', 1.0, 500.0)
    touchdown_ramp_n_per_s: float = param(300.0, 'Per-fan thrust ramp-down rate after '
                                          'touchdown; the feet flatten meanwhile.', 'N/s',
                                          1.0, 1000.0)
    # -- failsafes ---------------------------------------------------------------------------
    failsafe_ramp_n_per_s: float = param(40.0, 'Per-fan thrust ramp-down rate of the ramp-down '
                                         'failsafe (IMU or rangefinder silent).', 'N/s',
                                         1.0, 500.0)
    attitude_failsafe_ramp_n_per_s: float = param(400.0, 'Per-fan thrust ramp-down rate of the '
                                                  'attitude failsafe: tilted beyond the limit, '
                                                  'thrust only drives the robot sideways and '
                                                  'over.', 'N/s', 1.0, 10000.0)
    imu_period_s: float = param(0.004, 'Nominal IMU sample period; also the watchdog\'s tick.',
                                's', 0.0005, 0.1)
    fan_loss_ratio: float = param(0.0, 'In the air, a lift measured below this share of the '
                                  'lift commanded (per the lift learnt) for fan_loss_time_s is a '
                                  'fan lost, and the emergency descent: a quarter of the lift '
                                  'gone reads 0.75, a fan 15 % weak 0.96; 0 = off (the default '
                                  'until it stops finding losses in shaky flights: 0.84 tried).',
                                  '', 0.0, 1.0)
    fan_loss_time_s: float = param(0.02, 'How long the lift must stay below fan_loss_ratio.',
                                   's', 0.0, 1.0)
    fan_loss_filter_s: float = param(0.02, 'Time constant of the low-pass on the lift measured '
                                     'and commanded that the fan-loss test compares.', 's',
                                     0.001, 1.0)
    fan_loss_turn_rad_s: float = param(0.1, 'And the body rates must have changed this much '
                                       'over the last 0.1 s along the turn that fan\'s missing '
                                       'torque starts.', 'rad/s', 0.0, 10.0)
    emergency_trim_room_n: float = param(8.0, 'With a foot fan lost (both foot fans off), the '
                                         'waist fans\' collective stays this far under '
                                         'max_fan_thrust_n, so that their difference can hold '
                                         'the pitch.', 'N', 0.0, 50.0)
    imu_timeout_periods: float = param(3.0, 'IMU silence, in sample periods, that is a gap: the '
                                       'last commands held for up to imu_ride_through_s.',
                                       'periods', 1.0, 100.0)
    imu_ride_through_s: float = param(0.05, 'Longest IMU gap ridden through on the last '
                                      'commands; a longer silence triggers the failsafe.', 's',
                                      0.0, 1.0)
    imu_garbage_samples: int = param(3, 'IMU samples in a row refused as invalid (non-finite, '
                                     'out of range) that trigger the failsafe in flight.', '',
                                     1, 100)
    imu_frozen_s: float = param(0.03, 'How long newly stamped IMU samples may repeat the same '
                                'values in the air before the failsafe (a live IMU\'s noise '
                                'moves every value); 0 = off.', 's', 0.0, 1.0)
    attitude_limit_deg: float = param(45.0, '|roll| or |pitch| beyond this for '
                                      'attitude_limit_time_s triggers the attitude failsafe; '
                                      'arming needs it within.', 'deg', 5.0, 90.0)
    max_standing_tilt_deg: float = param(10.0, 'Arming and takeoff need |roll| and |pitch| '
                                         'within this, since the standing calibration assumes '
                                         'flat soles on level ground; 0 = no check.', 'deg',
                                         0.0, 90.0)
    attitude_limit_time_s: float = param(0.1, 'How long the attitude must stay beyond '
                                         'attitude_limit_deg.', 's', 0.0, 2.0)
    liftoff_accel_margin_m_s2: float = param(0.3, 'Vertical specific force above g that '
                                             'means airborne.', 'm/s^2', 0.05, 5.0)
    liftoff_confirm_samples: int = param(3, 'Consecutive IMU samples above the liftoff margin '
                                         'that confirm liftoff.', 'samples', 1, 100)
    foot_half_length_m: float = param(0.11, 'Sole half-length: in the air a foot pitches only '
                                      'as far as its toe and heel clear the ground; 0 = no '
                                      'such limit.', 'm', 0.0, 0.5)
    joint_states_timeout_s: float = param(0.5, 'Arming needs joint_states this fresh; 0 = not '
                                          'needed.', 's', 0.0, 10.0)
    imu_frame_id: str = param(contract.IMU_FRAME, 'frame_id an IMU sample must carry (REP-145: '
                              'the sensor frame); any other is dropped and counted; empty = '
                              'any.')
    imu_stamp_tolerance_s: float = param(1.0, 'An IMU stamp further than this from the clock '
                                         'is refused, so that one bogus stamp cannot hide the '
                                         'samples after it; 0 = no check (unsynchronised '
                                         'clocks).', 's', 0.0, 3600.0)

    def __post_init__(self) -> None:
        for spec in self.specs():
            problem = spec.check(getattr(self, spec.name))
            if problem:
                raise ValueError(problem)

    @classmethod
    def specs(cls) -> tuple[ParamSpec, ...]:
        """Every parameter's ParamSpec, in declaration order."""
        return tuple(ParamSpec(f.name, f.default, f.metadata['description'], f.metadata['min'],
                               f.metadata['max'], f.metadata['choices'], unit=f.metadata['unit'])
                     for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ControllerConfig:
        """The defaults with these values over them; an unknown name or a value out of its
        range is a ValueError that names it."""
        unknown = sorted(set(values) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f'unknown controller parameter(s): {", ".join(unknown)}')
        return cls(**values)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def hovering(self) -> bool:
        return self.mission == 'hover'

    @property
    def imu_timeout_s(self) -> float:
        """The IMU silence beyond which the watchdog fails safe [s]."""
        return self.imu_timeout_periods * self.imu_period_s

    @property
    def attitude_limit_rad(self) -> float:
        return math.radians(self.attitude_limit_deg)


PARAMETERS = ControllerConfig.specs()
