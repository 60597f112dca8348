"""TvcController: the paper's takeoff strategy, driven by IMU samples and their stamps.

No ROS here: the node passes in ImuSample values and service requests, and publishes
the Commands that come back. Time comes only from the IMU stamps (and, for the IMU
watchdog, the caller's clock), so the controller does not know whether a simulation
or the robot is on the other side.
"""
import enum
import math
from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from jethr2_control.altitude import (
    HeightEstimator,
    HeightLoop,
    LiftLearner,
    RangefinderMount,
    base_height,
    collective_thrust,
)
from jethr2_control.attitude import (
    FootPitch,
    LowPass,
    Pid,
    RollLaw,
    TvcAttitudeLaw,
    clamp,
    euler_rates,
)
from jethr2_control.drift import DriftDamper
from jethr2_control.model import ForceModelParameters, pitch_torque
from jethr2_control.standing_com import StandingCom
from jethr2_control.takeoff import (
    GRAVITY,
    GroundClearance,
    LiftoffDetector,
    Phase,
    ThrustProfile,
    foot_reach,
    ramp_down,
)
from jethr2_msgs_py import contract
from jethr2_msgs_py.params import ParamSpec, defaults
from jethr2_msgs_py.robot_model import (
    DEFAULT_POSTURE,
    POSTURES,
    Posture,
    RobotModel,
    foot_pitch,
)
from jethr2_msgs_py.rotations import euler_from_quaternion, rotation_matrix, wrap_angle
from jethr2_msgs_py.samples import ImuSample

CONDITIONS = {
    # the paper's three experimental conditions: (pitch control, yaw control)
    'pitch_yaw': (True, True),
    'pitch_only': (True, False),
    'off': (False, False),
}
# hover: climb to a height, hold it, descend, touch down, disarm (height and roll held);
# paper: the paper's open-loop thrust profile until land
MISSIONS = ('hover', 'paper')
# The arm refusals that waiting cures, each the start of its message: a sensor stream not
# there yet (a device still opening, a plant not yet stepping). Any other refusal stands
# until somebody acts (stands the robot up, releases the e-stop).
NO_IMU_YET = 'no IMU sample received yet'
IMU_STALE = 'IMU stream is stale'
NO_JOINT_STATES = 'no fresh joint_states'
NO_RANGE_YET = 'no altimeter/range reading yet'
ARM_REFUSALS_WAITING_CURES = (NO_IMU_YET, IMU_STALE, NO_JOINT_STATES, NO_RANGE_YET)
TRIM_LIFT_MARGIN = 1.05  # hover: the pitch trim may cost lift only down to 105 % of the weight
COM_SAMPLES_END_NS = 50_000_000  # the standing CoM samples end this long before takeoff
TOUCHDOWN_LEAD_M = 0.02  # the setpoint this far below the estimate: the ground holds us up
APPROACH_RATE_PER_S = 2.0  # climb rate per metre still to climb near the hover height
FLYING_PHASES = (Phase.TAKEOFF, Phase.HOVER, Phase.LANDING)  # the mission's own phases
AIRBORNE_PHASES = (*FLYING_PHASES, Phase.FAILSAFE)
LIFT_LEARNING_MIN_HEIGHT_M = 0.1  # below it a foot may still touch the ground

PARAMETERS = (
    ParamSpec('mission', 'hover', 'what takeoff flies: hover (climb to hover_height_m, hold, '
              'land softly, disarm) or paper (the paper\'s open-loop thrust until land)',
              choices=MISSIONS),
    ParamSpec('hover_height_m', 1.0, 'height above the takeoff spot held by the hover mission '
              '[m]', 0.2, 5.0),
    ParamSpec('hover_time_s', 3.0, 'how long the hover mission holds its height before it '
              'lands [s]; 0 = until land', 0.0, 3600.0),
    ParamSpec('climb_rate_m_s', 0.6, 'climb rate of the height setpoint after liftoff [m/s]',
              0.05, 2.0),
    ParamSpec('descent_rate_m_s', 0.3, 'descent rate of the height setpoint when landing [m/s]',
              0.05, 1.0),
    ParamSpec('flare_height_m', 0.3, 'below this estimated height the descent slows to '
              'touchdown_rate_m_s [m]', 0.0, 2.0),
    ParamSpec('touchdown_rate_m_s', 0.15, 'descent rate of the last flare_height_m [m/s]: a foot '
              'pitched for balance strikes the ground toe or heel first', 0.02, 1.0),
    ParamSpec('posture', DEFAULT_POSTURE, 'takeoff posture held by the posture joints '
              '(config/postures.yaml): P0 balanced (README), P1-P3 the paper\'s',
              choices=POSTURES),
    ParamSpec('postures_file', 'postures.yaml', 'posture table: a path or a name in config/'),
    ParamSpec('enable_pitch_control', True, 'pitch loop on: common-mode foot pitch'),
    ParamSpec('enable_yaw_control', True, 'yaw loop on: differential foot pitch'),
    ParamSpec('pitch_kp', 5.0, 'common foot pitch per body pitch error [rad/rad]', 0.0, 20.0),
    ParamSpec('pitch_kd', 0.35, 'common foot pitch per body pitch rate [rad/(rad/s)]', 0.0, 5.0),
    ParamSpec('pitch_ki', 1.0, 'common foot pitch per integrated pitch error [rad/(rad s)]: '
              'removes the steady pitch error the paper reports (README); 0 in the paper',
              0.0, 20.0),
    ParamSpec('yaw_kp', 1.5, 'differential foot pitch per yaw error [rad/rad]', 0.0, 20.0),
    ParamSpec('yaw_kd', 0.3, 'differential foot pitch per yaw rate [rad/(rad/s)]', 0.0, 5.0),
    ParamSpec('yaw_ki', 0.5, 'differential foot pitch per integrated yaw error [rad/(rad s)]',
              0.0, 20.0),
    ParamSpec('enable_roll_control', True, 'roll loop on: thrust difference of the foot fans '
              '(chosen by torque_bounds --axis roll; README)'),
    ParamSpec('roll_kp', 160.0, 'foot-fan thrust difference (left - right) / 2 per roll error '
              '[N/rad]; at 120 (kd 25) 5 of seed 3\'s 100 campaign hovers rolled past 2 deg, at '
              '200 (kd 35) 3 more pitched past 2 deg (README)', 0.0, 500.0),
    ParamSpec('roll_kd', 30.0, 'thrust difference per roll rate [N/(rad/s)]', 0.0, 100.0),
    ParamSpec('roll_ki', 40.0, 'thrust difference per integrated roll error [N/(rad s)]',
              0.0, 500.0),
    ParamSpec('roll_lead_s', 0.05, 'hover mission: lead on the roll difference against the '
              'fans\' spool-up lag, the law\'s output plus this times its rate of change [s]; 0 '
              '= off. Off in the paper mission: at its 48 N a fan what the lead asks of the foot '
              'fans\' difference comes out of their lift (README, "Campaigns")', 0.0, 0.5),
    ParamSpec('max_roll_differential_n', 14.0, 'limit of the foot-fan thrust difference / 2 '
              '[N]: 14 N hold a CoM 12 mm to the side (3 sigma of the campaigns\' spread) at '
              'hover thrust; 8 N let such robots roll away', 0.0, 25.0),
    ParamSpec('pitch_trim_rate', 40.0, 'hover mission: how fast the waist fans take the pitch '
              'trim over from the feet, waist thrust difference per second per radian of '
              'common foot pitch [N/(s rad)]; the feet then touch down nearly flat; 0 = off',
              0.0, 1000.0),
    ParamSpec('pitch_feedforward', True, 'the waist fans\' thrust difference carries the pitch '
              'torque of four equal fans about the model\'s CoM, moved by what the ankle efforts '
              'showed standing (com_from_ankle_efforts), from the takeoff command on; off in the '
              'paper'),
    ParamSpec('com_from_ankle_efforts', True, 'standing, estimate how far the CoM sits ahead '
              'of the model from the ankle pitch efforts in joint_states (README)'),
    ParamSpec('pitch_dt_kp', 200.0, 'waist-fan thrust difference (front - rear) / 2 per '
              'pitch error [N/rad], from the takeoff command on: it acts while the feet still '
              'stand flat, when a CoM off the model tips the robot onto its toes at liftoff; '
              '0 = off (the paper: the feet alone). At 300 the robots with slow fans (0.14 s) '
              'swung +-2.5 deg at about 2 Hz in the hover, the fans\' lag against the feet\'s '
              'loop (README, "Campaigns")', 0.0, 5000.0),
    ParamSpec('pitch_dt_kd', 30.0, 'waist-fan thrust difference per pitch rate [N/(rad/s)]',
              0.0, 500.0),
    ParamSpec('pitch_dt_fade_s', 0.5, 'paper mission: after liftoff the feed-forward and PD '
              'of the waist fans fade out over this time, and the feet take the trim over: at '
              'the paper\'s 48 N a fan the front fan has 2 N of room, and the waist trim stays '
              'within it: beyond, every newton would cost two of lift, while the feet pitch it '
              'for a few tenths [s]',
              0.0, 10.0),
    ParamSpec('max_pitch_trim_n', 20.0, 'limit of the waist-fan thrust difference (front - '
              'rear) / 2 [N]; the fans\' headroom and the lift margin limit it further', 0.0, 25.0),
    ParamSpec('balance_margin_n', 6.0, 'hover mission, standing: the diagnostics warn when the '
              'waist-fan trim the CoM needs at hover thrust leaves less than this of what the '
              'fans and the drift lean give (Balance) [N]. In issue 12\'s hover campaign robots '
              'with less succeeded 1 in 4, with more 4 in 5', 0.0, 50.0),
    ParamSpec('drift_gain', 0.15, 'hover mission: body lean against the horizontal velocity '
              'integrated from the IMU [rad/(m/s)]; 0 = off', 0.0, 1.0),
    ParamSpec('max_lean_deg', 1.0, 'largest lean the drift damping asks for [deg]: it adds to '
              'the attitude error the hover is judged on (2 deg), so 1.6 deg left too little '
              'for the rest', 0.0, 15.0),
    ParamSpec('height_kp', 6.0, 'vertical acceleration per height error [1/s^2]', 0.0, 100.0),
    ParamSpec('height_kd', 4.0, 'vertical acceleration per climb-rate error [1/s]', 0.0, 50.0),
    ParamSpec('height_ki', 4.0, 'vertical acceleration per integrated height error [1/s^3]',
              0.0, 50.0),
    ParamSpec('lift_learning_time_s', 0.5, 'hover mission: time constant of learning, in the '
              'air, how much lift a commanded newton really makes against the model\'s mass '
              '(a robot lighter, heavier, stronger or weaker than its model) [s]; the weight '
              'feed-forward uses it; 0 = off', 0.0, 60.0),
    ParamSpec('fan_time_constant_s', 0.08, 'spool-up time constant the lift learning expects '
              'of the fans [s] (reference: 40-150 ms for 90 mm EDFs)', 0.0, 1.0),
    ParamSpec('max_vertical_accel_m_s2', 3.0, 'largest vertical acceleration the height loop '
              'asks for [m/s^2]', 0.1, 9.0),
    ParamSpec('height_integral_limit_m_s2', 2.0, 'largest acceleration the height I term may '
              'contribute [m/s^2]', 0.0, 9.0),
    ParamSpec('max_fan_thrust_n', 50.0, 'largest thrust of one fan [N] (the 90 mm fans: 50)',
              1.0, 100.0),
    ParamSpec('range_timeout_s', 0.3, 'rangefinder silence that ends a hover flight in the '
              'failsafe [s]; shorter gaps are bridged by the IMU', 0.02, 10.0),
    ParamSpec('range_noise_m', 0.03, 'rangefinder noise assumed by the height estimate, '
              '1 sigma [m]', 0.001, 1.0),
    ParamSpec('range_outlier_m', 0.3, 'a reading this far from the height estimate is dropped '
              'as an outlier [m]', 0.01, 10.0),
    ParamSpec('height_accel_noise_m_s2', 0.5, 'vertical acceleration noise assumed by the '
              'height estimate, 1 sigma [m/s^2]', 0.001, 20.0),
    ParamSpec('touchdown_height_m', 0.1, 'a landing counts as touched down when, below this '
              'estimated height, the descent stops while the setpoint goes on down [m]',
              0.0, 1.0),
    ParamSpec('touchdown_accel_m_s2', 1.5, 'below touchdown_height_m, a vertical specific force '
              'this far above g is the feet striking the ground [m/s^2]', 0.1, 50.0),
    ParamSpec('touchdown_time_s', 0.0, 'how long height and climb rate must stay at touchdown '
              'before the fans idle and the controller disarms [s]', 0.0, 5.0),
    ParamSpec('rate_filter_hz', 11.0, 'cut-off of the low-pass on the body rates of the D '
              'terms [Hz]; 0 = unfiltered. At 15 Hz, with 10-15 ms of IMU and joint latency, '
              'the pitch loop swung the feet +-10 deg at about 23 Hz in 11 of 100 campaign '
              'hovers (README)', 0.0, 125.0),
    ParamSpec('integral_limit_deg', 10.0, 'largest foot pitch the I terms may contribute [deg]',
              0.0, 45.0),
    ParamSpec('pitch_setpoint_deg', 0.0, 'body pitch held in the air [deg], + nose down',
              -20.0, 20.0),
    ParamSpec('max_common_foot_pitch_deg', 40.0, 'limit of the common foot pitch [deg]',
              0.0, 90.0),
    ParamSpec('max_differential_foot_pitch_deg', 15.0,
              'hover mission: limit of the left-right foot pitch difference / 2 [deg]', 0.0,
              45.0),
    ParamSpec('paper_max_differential_foot_pitch_deg', 20.0,
              'paper mission: limit of the left-right foot pitch difference / 2 [deg]. Its '
              'feet carry the whole pitch trim from pitch_dt_fade_s on, and the yaw difference '
              'rides on 20 deg and more of common pitch. 20 instead of 15 flew one more robot '
              'in 100 in each of the paper campaigns of seeds 3, 5 and 7; in the hover '
              'mission it cost two in 100 of seed 5 (README, "Campaigns")', 0.0, 45.0),
    ParamSpec('takeoff_delay_s', 0.5, 'after the takeoff command the robot stands still this '
              'long before the fans start, and what it calibrates standing (the height '
              'reference, the IMU\'s horizontal bias, the CoM from the ankles) averages over '
              'it; one reading of a rangefinder with 2 cm of noise is no height reference; 0 = '
              'at once (the paper) [s]', 0.0, 10.0),
    ParamSpec('takeoff_thrust_n', 48.0, 'thrust of every fan at the end of the ramp [N]',
              0.0, 50.0),
    ParamSpec('thrust_ramp_time_s', 0.5, 'time from zero to takeoff thrust [s]', 0.0, 10.0),
    ParamSpec('landing_ramp_n_per_s', 30.0, 'per-fan thrust ramp-down rate of land [N/s]',
              1.0, 500.0),
    ParamSpec('touchdown_ramp_n_per_s', 300.0, 'per-fan thrust ramp-down rate after touchdown '
              '[N/s]: fast, the feet hold their last angles meanwhile', 1.0, 1000.0),
    ParamSpec('failsafe_ramp_n_per_s', 40.0, 'per-fan thrust ramp-down rate of a failsafe [N/s]',
              1.0, 500.0),
    ParamSpec('attitude_failsafe_ramp_n_per_s', 400.0, 'per-fan thrust ramp-down rate of the '
              'attitude failsafe [N/s]: tilted beyond the limit the fans no longer carry the '
              'robot (at full thrust, beyond 33 deg) and thrust only drives it sideways and '
              'over, so it goes fast', 1.0, 10000.0),
    ParamSpec('imu_period_s', 0.004, 'nominal IMU sample period [s]', 0.0005, 0.1),
    ParamSpec('imu_timeout_periods', 3.0, 'IMU silence, in periods, that triggers the failsafe',
              1.0, 100.0),
    ParamSpec('attitude_limit_deg', 45.0, '|roll| or |pitch| beyond this triggers the failsafe '
              '[deg]', 5.0, 90.0),
    ParamSpec('max_standing_tilt_deg', 10.0, 'arming and takeoff need |roll| and |pitch| '
              'within this [deg], and the standing CoM estimate is made only within it: what '
              'the controller calibrates standing (CoM, IMU bias, height reference) assumes '
              'flat soles on level ground, and a robot that leans on a slope or a stand tips '
              'or slides as its weight comes off its feet; 0 = off', 0.0, 90.0),
    ParamSpec('attitude_limit_time_s', 0.1, 'how long the attitude must stay beyond the limit [s]',
              0.0, 2.0),
    ParamSpec('liftoff_accel_margin_m_s2', 0.3, 'vertical specific force above g that means '
              'airborne [m/s^2]', 0.05, 5.0),
    ParamSpec('liftoff_confirm_samples', 3, 'consecutive samples above the margin', 1, 100),
    ParamSpec('foot_half_length_m', 0.11, 'sole half-length: after liftoff a foot pitches only '
              'as far as its toe and heel clear the ground [m]; 0 = no such limit', 0.0, 0.5),
    ParamSpec('joint_states_timeout_s', 0.5, 'arming needs joint_states this fresh [s]; 0 = '
              'not needed', 0.0, 10.0),
    ParamSpec('imu_frame_id', contract.IMU_FRAME, 'frame_id an IMU sample must carry (REP-145: '
              'the sensor frame); any other is dropped and counted; empty = any'),
    ParamSpec('imu_stamp_tolerance_s', 1.0, 'an IMU stamp further than this from the clock '
              'is refused, so that one bogus stamp cannot hide the samples after it [s]; 0 = '
              'no check (the IMU and this node on unsynchronised clocks)', 0.0, 3600.0),
)


@dataclass
class Commands:
    stamp_ns: int
    joint_positions: dict[str, float]
    fan_thrusts_n: dict[str, float]


class Refusal(enum.Enum):
    """Why an IMU sample was refused; the value names its counter in Status.counters."""
    INVALID = 'imu_rejected'  # non-finite values or a zero quaternion
    STAMP = 'imu_stamp_rejected'  # stamp too far from the caller's clock
    OUT_OF_ORDER = 'imu_out_of_order'  # older than the last accepted sample


@dataclass
class Refused:
    kind: Refusal
    reason: str


@dataclass
class Status:
    phase: Phase = Phase.DISARMED
    airborne: bool = False
    reason: str = 'not armed yet'
    failsafe_reason: str = ''  # the last failsafe's, until the next arming
    liftoff_stamp_ns: Optional[int] = None
    touchdown_stamp_ns: Optional[int] = None
    foot: Optional[FootPitch] = None
    roll_differential_n: float = 0.0  # foot-fan thrust (left - right) / 2
    pitch_trim_n: float = 0.0  # waist-fan thrust (front - rear) / 2
    com_offset_m: Optional[float] = None  # CoM ahead of the model, from the ankle efforts
    height_setpoint_m: Optional[float] = None  # hover mission, once airborne
    thrust_saturated: bool = False
    counters: dict[str, int] = field(default_factory=lambda: {
        'imu_samples': 0, **{kind.value: 0 for kind in Refusal}, 'failsafes': 0})


@dataclass(frozen=True)
class Balance:
    """Whether a robot, with its CoM where the ankles show it standing, can hover with its
    feet flat: the waist fans' pitch trim it needs at hover thrust against what they have
    there under max_fan_thrust_n, plus what the drift lean lets the feet carry without
    pushing it forward (feet pitched 2 max_lean_deg). The roll difference, unknown before
    the flight, takes its share of the same room: margin_n keeps it. Beyond, the feet carry
    the rest, their thrust pushes the robot forward, and it tips over on touchdown (README,
    "Campaigns"). Trims are (front - rear) / 2 [N]."""
    com_ahead_of_model_m: float
    needed_n: float
    available_n: float
    margin_n: float
    move_m: float  # how far forward (negative: back) the CoM must move to keep the margin

    @property
    def left_n(self) -> float:
        """What the trim leaves of what the fans and the lean give (negative: short)."""
        return self.available_n - self.needed_n

    def warning(self) -> Optional[str]:
        left = self.left_n
        if left >= self.margin_n:
            return None
        way = 'back' if self.move_m < 0 else 'forward'
        rest = (f'{-left:.1f} N short' if left < 0 else
                f'{left:.1f} N left for the roll difference (balance_margin_n {self.margin_n:g} N)')
        return (f'balance for a hover: the CoM {self.com_ahead_of_model_m * 1e3:.1f} mm ahead '
                f'of the model needs {self.needed_n:.1f} N of waist-fan trim at hover thrust; '
                f'the fans and the drift lean give {self.available_n:.1f} N, {rest}. The feet '
                f'may carry the rest, push the robot forward and tip it over on touchdown: '
                f'move mass until the CoM is {abs(self.move_m) * 1e3:.0f} mm further {way}')


def imu_timeout_s(config: dict) -> float:
    """The IMU silence beyond which the watchdog fails safe [s]."""
    return config['imu_timeout_periods'] * config['imu_period_s']


class TvcController:
    def __init__(self, config: dict, postures: dict[str, Posture], model: RobotModel):
        self.config = {**defaults(PARAMETERS), **config}
        for spec in PARAMETERS:
            problem = spec.check(self.config[spec.name])
            if problem:
                raise ValueError(problem)
        cfg = self.config
        self.model = model
        self.posture = postures[cfg['posture']]
        rad = math.radians
        foot_range = self.posture.foot_pitch_range
        self.law = TvcAttitudeLaw(
            (cfg['pitch_kp'], cfg['pitch_ki'], cfg['pitch_kd']),
            (cfg['yaw_kp'], cfg['yaw_ki'], cfg['yaw_kd']),
            rad(cfg['integral_limit_deg']), rad(cfg['max_common_foot_pitch_deg']),
            rad(cfg['max_differential_foot_pitch_deg' if self._hovering_mission()
                    else 'paper_max_differential_foot_pitch_deg']),
            foot_range, cfg['rate_filter_hz'])
        self.roll_law = RollLaw((cfg['roll_kp'], cfg['roll_ki'], cfg['roll_kd']),
                                cfg['max_roll_differential_n'], cfg['max_roll_differential_n'],
                                cfg['rate_filter_hz'],
                                cfg['roll_lead_s'] if self._hovering_mission() else 0.0)
        self.height = HeightEstimator(cfg['height_accel_noise_m_s2'], cfg['range_noise_m'],
                                      cfg['range_outlier_m'], cfg['range_timeout_s'])
        self.height_loop = HeightLoop(cfg['height_kp'], cfg['height_ki'], cfg['height_kd'],
                                      cfg['max_vertical_accel_m_s2'],
                                      cfg['height_integral_limit_m_s2'])
        self.lift = LiftLearner(cfg['lift_learning_time_s'], cfg['fan_time_constant_s'])
        sensor = model.link_transform(contract.RANGE_FRAME, {})
        self.rangefinder = RangefinderMount(tuple(sensor[:3, 3]), tuple(sensor[:3, 0]))
        force_model = ForceModelParameters.from_robot(model, self.posture)
        self._trim_per_newton = pitch_torque(force_model, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0) / (
            force_model.waist_fan_spacing)
        # four newtons of thrust per newton of each fan act at the CoM's error (eq. 3)
        self._trim_per_newton_per_m = 4.0 / force_model.waist_fan_spacing
        # common foot pitch per newton of waist trim per fan: the same torque from the feet,
        # T L / (2 T (z_c - p_fz)) at any thrust T (eq. 3, small angles)
        self._foot_pitch_per_trim = force_model.waist_fan_spacing / (
            2.0 * (force_model.com[1] - force_model.foot_fan[1]))
        self.standing_com = StandingCom(model, self.posture.joint_positions)
        self._flight_trim_per_newton = self._trim_per_newton
        self._trim_learned_n = 0.0
        self._trim_feedforward_n = 0.0  # the last step's, for _learn_trim
        self._trim_limit_n = math.inf
        self.pitch_dt = Pid(cfg['pitch_dt_kp'], 0.0, cfg['pitch_dt_kd'], 0.0)
        self.pitch_dt_rate = LowPass(cfg['rate_filter_hz'])
        self.drift = DriftDamper(cfg['drift_gain'], math.radians(cfg['max_lean_deg']))
        self.profile = ThrustProfile(cfg['takeoff_thrust_n'], cfg['thrust_ramp_time_s'])
        self.liftoff = LiftoffDetector(cfg['liftoff_accel_margin_m_s2'],
                                       cfg['liftoff_confirm_samples'])
        self.clearance = GroundClearance(cfg['foot_half_length_m'])
        self.status = Status()
        self.thrust_n = 0.0
        self.emergency_stop = False
        self.last_sample: Optional[ImuSample] = None
        self.last_imu_receive_ns: Optional[int] = None
        self.last_joint_states_ns: Optional[int] = None
        self._takeoff_stamp_ns = 0  # set when the takeoff starts
        self._takeoff_due_ns: Optional[int] = None  # the countdown of takeoff_delay_s
        self._hover_since_ns: Optional[int] = None
        self._touchdown_since_ns: Optional[int] = None
        self._ranges: list[tuple[int, float]] = []  # (stamp, distance) not yet fused
        self._newest_range_ns = -1
        self._com_sample_ns: Optional[int] = None  # stamp of the newest standing CoM sample
        self._yaw_setpoint = 0.0
        self._beyond_limit_since: Optional[int] = None
        self._feet = (0.0, 0.0)  # last foot pitch commands, base_link [rad]
        self._touchdown_feet = (0.0, 0.0)
        self._touchdown_thrust_n = 0.0
        self._accel_asked = 0.0  # vertical acceleration the height loop asked for last [m/s^2]
        self._commands: Optional[Commands] = None
        # what the last step did, for telemetry(): the laws that ran, the attitude setpoint,
        # the foot pitches the law asked for and whether limits cut them or the trim
        self._laws_run: set[str] = set()
        self._attitude_setpoint = (0.0, math.radians(cfg['pitch_setpoint_deg']))
        self._feet_wanted: Optional[tuple[float, float]] = None
        self._feet_limited: tuple[bool, ...] = (False, False)
        self._trim_saturated = False
        self._failsafe_by_timer = False  # True once the watchdog drives the ramp-down
        self._failsafe_ramp_n_per_s = self.config['failsafe_ramp_n_per_s']  # the current one's
        self._watchdog_last_ns = 0

    def com_ahead_of_model_m(self) -> Optional[float]:
        """Where the CoM sits ahead of the model: standing, what the ankles show now; from
        the takeoff command on, what they showed then, which the flight's trim uses (in the
        air the efforts carry the feet's own loads). None before it is known or measured."""
        if self.status.phase not in (Phase.DISARMED, Phase.ARMED):
            return self.status.com_offset_m
        return None if self.last_sample is None else self._standing_com_offset(self.last_sample)

    def balance_now(self) -> Optional[Balance]:
        """The hover mission's Balance at com_ahead_of_model_m(); None in the paper mission
        (its feet take the trim over by design) or while the CoM is unknown."""
        com = self.com_ahead_of_model_m()
        return self.balance(com) if self._hovering_mission() and com is not None else None

    def _trim_per_newton_at(self, com_ahead_of_model_m: float) -> float:
        """Waist-fan trim per newton of each fan that holds four equal fans' pitch torque
        about a CoM this far ahead of the model's (eq. 3)."""
        return self._trim_per_newton + self._trim_per_newton_per_m * com_ahead_of_model_m

    def _standing_com_offset(self, sample: ImuSample) -> Optional[float]:
        """What the ankle efforts show standing, at this sample's pitch; None for a robot
        not standing upright (lying after a fall, say), whose efforts the standing model
        does not describe."""
        roll, pitch, _ = euler_from_quaternion(sample.orientation)
        if self._not_standing_upright(roll, pitch):
            return None
        return self.standing_com.offset_m(pitch)

    def balance(self, com_ahead_of_model_m: float) -> Balance:
        """The hover-thrust pitch budget of a robot whose CoM sits this far ahead of the
        model (Balance), at the model's weight shared by the four fans."""
        cfg = self.config
        hover_n = self.model.total_mass * GRAVITY / len(contract.FAN_NAMES)
        trim_per_newton = self._trim_per_newton_at(com_ahead_of_model_m)
        room = max(0.0, min(cfg['max_pitch_trim_n'], 2 * (cfg['max_fan_thrust_n'] - hover_n)))
        lean_share = 2 * math.radians(cfg['max_lean_deg']) / self._foot_pitch_per_trim * hover_n
        needed, available = abs(trim_per_newton) * hover_n, room + lean_share
        short = max(0.0, needed + cfg['balance_margin_n'] - available)
        move = short / (self._trim_per_newton_per_m * hover_n)
        return Balance(com_ahead_of_model_m, needed, available, cfg['balance_margin_n'],
                       -math.copysign(move, trim_per_newton))

    # -- requests ------------------------------------------------------------------
    def arm(self, enable: bool, now_ns: int) -> tuple[bool, str]:
        """(success, message) of the arm service."""
        if not enable:
            self._set_phase(Phase.DISARMED, 'disarmed on request')
            self.thrust_n = 0.0
            return True, 'disarmed'
        if self.emergency_stop:
            return False, 'emergency stop is active: release it first'
        if self.status.phase not in (Phase.DISARMED, Phase.EMERGENCY_STOP):
            return self.status.phase == Phase.ARMED, f'cannot arm while {self.status.phase.value}'
        problem = self._arming_problem(now_ns)
        if problem:
            return False, problem
        self.thrust_n = 0.0
        self.status.failsafe_reason = ''
        self._set_phase(Phase.ARMED, 'armed')
        return True, 'armed'

    def takeoff(self) -> tuple[bool, str]:
        """Starts the takeoff after takeoff_delay_s of standing, counted in IMU stamps
        from the newest sample's (deterministic in lockstep)."""
        if self.status.phase != Phase.ARMED:
            return False, f'takeoff needs the armed phase, not {self.status.phase.value}'
        if self._takeoff_due_ns is not None:
            return True, 'takeoff already counting down'
        sample = self.last_sample
        assert sample is not None  # arming needs one
        problem = self._not_standing_upright(*euler_from_quaternion(sample.orientation)[:2])
        if problem:
            return False, problem
        delay = self.config['takeoff_delay_s']
        if delay <= 0.0:
            self._start_takeoff(sample)
            return True, 'takeoff started'
        self._takeoff_due_ns = sample.stamp_ns + round(delay * 1e9)
        self.status.reason = f'armed: takeoff in {delay:g} s'
        return True, f'takeoff in {delay:g} s: standing still meanwhile'

    def _start_takeoff(self, sample: ImuSample) -> None:
        self._takeoff_due_ns = None
        self._takeoff_stamp_ns = sample.stamp_ns
        _, _, self._yaw_setpoint = euler_from_quaternion(sample.orientation)
        self.liftoff.reset()
        self.law.reset()
        self.roll_law.reset()
        self.pitch_dt_rate.reset()
        self.height_loop.reset()
        self.lift.reset()
        self._trim_learned_n = 0.0
        self.status.com_offset_m = (self._standing_com_offset(sample)
                                    if self.config['com_from_ankle_efforts'] else None)
        self._flight_trim_per_newton = self._trim_per_newton_at(self.status.com_offset_m or 0.0)
        self.height.set_reference_here()
        self.status.height_setpoint_m = None
        self.status.touchdown_stamp_ns = None
        self._touchdown_since_ns = None
        self._set_phase(Phase.TAKEOFF, 'takeoff')

    def land(self) -> tuple[bool, str]:
        if self.status.phase not in (Phase.TAKEOFF, Phase.HOVER):
            return False, f'land needs the takeoff or hover phase, not {self.status.phase.value}'
        self._set_phase(Phase.LANDING, 'landing')
        if self._hovering_mission() and self.status.airborne:
            return True, f'landing: descending at {self.config["descent_rate_m_s"]} m/s'
        return True, 'landing: thrust ramps down'

    def set_emergency_stop(self, active: bool) -> None:
        self.emergency_stop = bool(active)
        if active and self.status.phase != Phase.EMERGENCY_STOP:
            self.thrust_n = 0.0
            self._set_phase(Phase.EMERGENCY_STOP, 'emergency stop')

    def joint_states_received(self, now_ns: int,
                              ankle_efforts: Optional[tuple[float, float]] = None,
                              stamp_ns: Optional[int] = None) -> None:
        """Fresh joint states; the (left, right) ankle pitch efforts [N m] of the message
        stamped stamp_ns, when it carries them, are a standing sample of the CoM while
        disarmed or armed. Timed by the stamps, and a message not newer than the last
        sample (a lockstep resend) is no new sample: the estimate is the same at any speed."""
        self.last_joint_states_ns = now_ns
        last = self._com_sample_ns
        if (ankle_efforts is None or stamp_ns is None or not self.config['com_from_ankle_efforts']
                or self.status.phase not in (Phase.DISARMED, Phase.ARMED)
                or (last is not None and stamp_ns <= last)
                # the countdown's last samples may come in after the IMU sample that ends it
                or (self._takeoff_due_ns is not None
                    and stamp_ns > self._takeoff_due_ns - COM_SAMPLES_END_NS)):
            return
        self._com_sample_ns = stamp_ns
        self.standing_com.update(sum(ankle_efforts),
                                 (stamp_ns - last) * 1e-9 if last is not None else 0.0)

    def range_received(self, stamp_ns: int, distance_m: float) -> None:
        """A rangefinder reading (REP-117: +-inf or NaN = no reading). It is fused at the
        first IMU sample stamped at or after it, so that the order in which the two
        streams arrive does not matter; one that comes in after that sample is fused at
        once, as it would have been then (a paused plant sends no next sample, and the hover
        mission could never arm). A reading not newer than the last one (a lockstep resend)
        is a repeat and ignored."""
        if stamp_ns <= self._newest_range_ns:
            return
        self._newest_range_ns = stamp_ns
        self._ranges.append((stamp_ns, distance_m))
        del self._ranges[:-100]  # a stalled IMU must not grow the queue without end
        if self.last_sample is not None and stamp_ns <= self.last_sample.stamp_ns:
            self._fuse_ranges(self.last_sample)

    # -- the loop ------------------------------------------------------------------
    def update(self, sample: ImuSample, now_ns: int) -> Union[Commands, Refused]:
        """One control step for a new IMU sample; Commands stamped with its stamp.

        A sample with non-finite values or a zero quaternion, one whose stamp is beyond
        imu_stamp_tolerance_s from now_ns, and one older than the last are Refused, each
        kind counted apart; the watchdog then acts. A repeat of the last sample (a lockstep
        resend) gets the same Commands again."""
        values = (*sample.orientation, *sample.angular_velocity, *sample.linear_acceleration)
        if not all(math.isfinite(v) for v in values) or not any(sample.orientation):
            return self._refuse(Refusal.INVALID, 'IMU sample with non-finite values or a zero '
                                'quaternion')
        tolerance_ns = self.config['imu_stamp_tolerance_s'] * 1e9
        if tolerance_ns and abs(sample.stamp_ns - now_ns) > tolerance_ns:
            return self._refuse(Refusal.STAMP, f'IMU stamp {sample.stamp_ns * 1e-9:.3f} s '
                                f'is {(sample.stamp_ns - now_ns) * 1e-9:+.3f} s from the clock')
        dt = 0.0
        if self.last_sample is not None:
            if sample.stamp_ns == self.last_sample.stamp_ns:
                assert self._commands is not None  # set together with last_sample
                return self._commands
            if sample.stamp_ns < self.last_sample.stamp_ns:
                return self._refuse(Refusal.OUT_OF_ORDER, 'IMU sample older than the last one')
            dt = (sample.stamp_ns - self.last_sample.stamp_ns) * 1e-9
        self.last_sample = sample
        self.last_imu_receive_ns = now_ns
        self.status.counters['imu_samples'] += 1
        roll, pitch, yaw = euler_from_quaternion(sample.orientation)
        vertical = (rotation_matrix(sample.orientation)
                    @ np.asarray(sample.linear_acceleration))[2]
        self._update_height(sample, vertical, dt)
        if self.status.phase in (Phase.DISARMED, Phase.ARMED):  # standing, no thrust yet
            self.drift.calibrate(sample.orientation, sample.linear_acceleration, dt)
        if self._takeoff_due_ns is not None and sample.stamp_ns >= self._takeoff_due_ns:
            self._start_takeoff(sample)
        self._check_attitude_limit(roll, pitch, sample.stamp_ns)
        self._check_range(sample.stamp_ns)
        self._laws_run = set()
        self._feet_wanted = None
        self._trim_saturated = False
        self._update_thrust(sample, vertical, dt)
        feet = (0.0, 0.0)
        self.status.roll_differential_n = 0.0
        roll_rate, pitch_rate, yaw_rate = euler_rates(roll, pitch, sample.angular_velocity)
        roll_setpoint, pitch_setpoint = 0.0, math.radians(self.config['pitch_setpoint_deg'])
        waist_share = self._waist_share(sample.stamp_ns)
        if self.status.touchdown_stamp_ns is not None and self.status.phase == Phase.LANDING:
            # On the ground the law would push the toes into it: the feet flatten as the
            # weight comes onto them, in step with the thrust's ramp-down.
            share = self.thrust_n / self._touchdown_thrust_n if self._touchdown_thrust_n else 0.0
            feet = (self._touchdown_feet[0] * share, self._touchdown_feet[1] * share)
        elif self.status.airborne and self.status.phase in AIRBORNE_PHASES:
            if self._hovering_mission():
                lean_roll, lean_pitch = self.drift.update(
                    sample.orientation, sample.linear_acceleration, dt)
                roll_setpoint += lean_roll
                pitch_setpoint += lean_pitch
            foot = self.law.update(
                pitch - pitch_setpoint, pitch_rate,
                yaw - self._yaw_setpoint, yaw_rate, dt,
                self.config['enable_pitch_control'], self.config['enable_yaw_control'],
                self._foot_feedforward(waist_share))
            if self._hovering_mission():
                # what the feet's common pitch still holds, the waist fans slowly learn
                self._learn_trim(self.config['pitch_trim_rate'] * foot.common * dt)
            self.status.foot = foot
            self._laws_run.add('attitude')
            self._feet_wanted = (foot.common + foot.differential, foot.common - foot.differential)
            reach = self._foot_reach()
            feet = (clamp(foot.left, -reach, reach), clamp(foot.right, -reach, reach))
        self._feet = feet
        self._attitude_setpoint = (roll_setpoint, pitch_setpoint)
        if self.config['enable_roll_control'] and self.status.phase in FLYING_PHASES:
            # from the takeoff command on, as the pitch trim: a robot light on its feet
            # but not yet airborne can tip over sideways
            self.status.roll_differential_n = self.roll_law.update(
                roll - roll_setpoint, roll_rate, dt)
            self._laws_run.add('roll')
        if self.status.phase in FLYING_PHASES:
            self.status.pitch_trim_n = self._pitch_trim(pitch - pitch_setpoint, pitch_rate, dt,
                                                        waist_share)
        self._commands = self._make_commands(sample.stamp_ns, feet)
        return self._commands

    def _learn_trim(self, step_n: float) -> None:
        """Adds step_n to the learnt trim unless the fans could not give it: while the
        trim the learnt part asks for, with the feed-forward, stood beyond the last step's
        limit, learning further out would only wind up, and the surplus would kick the
        robot in pitch as soon as the limit widens (the thrust dropping into the descent)."""
        learned = self._trim_learned_n + step_n
        asked = abs(self._trim_feedforward_n + learned)
        if asked > self._trim_limit_n and asked > abs(self._trim_feedforward_n
                                                       + self._trim_learned_n):
            return
        limit = self.config['max_pitch_trim_n']
        self._trim_learned_n = clamp(learned, -limit, limit)

    def _pitch_trim(self, pitch_error: float, pitch_rate: float, dt: float,
                    waist_share: float) -> float:
        """Waist-fan thrust difference (front - rear) / 2 [N]. It carries the pitch torque
        of four equal fans on flat feet (the model's CoM, moved by what the ankles measured
        standing, ahead of the thrust centre; pitch_feedforward), in the hover mission plus
        what was learned in the air, so that the feet hang nearly flat: pitched feet push the
        robot forward, and strike the ground toe first. With pitch control on, a PD on the
        pitch error (pitch_dt_kp, _kd) adds to it: the feet cannot act before they clear the
        ground. waist_share: the share of it the waist fans carry now (_waist_share)."""
        trim = 0.0
        if self.config['pitch_feedforward']:
            trim = self._flight_trim_per_newton * self.thrust_n
        self._trim_feedforward_n = trim
        rate = self.pitch_dt_rate.update(pitch_rate, dt)
        if self.config['enable_pitch_control']:
            trim += self.pitch_dt.update(pitch_error, rate, dt)
        if self._hovering_mission():
            trim += self._trim_learned_n
        else:
            trim *= waist_share
        # Free up to what the front fan and the foot fans have left (what the waist pair
        # cannot carry goes to the feet, _fan_thrusts); beyond, each newton of trim costs two
        # of lift. The hover mission allows that in the air while the fans still make 5 %
        # more than the weight (weak fans at the takeoff thrust would otherwise never leave
        # the ground). The weight is the model's over the lift learnt in the air: on the
        # model's, a robot 5 % heavier spent its whole margin on the trim and could not climb.
        # The paper mission never does, as the paper argues for thrust vectoring: its feet
        # take the trim over (pitch_dt_fade_s), and lift spent on the waist pair kept robots
        # in the first centimetres, where the feet may hardly pitch, while the pair's
        # unequal reaction torques spun them (README, "Campaigns").
        room = self.config['max_fan_thrust_n'] - self.thrust_n
        free = 2 * room - abs(self.status.roll_differential_n)
        spare = 0.0
        if self.status.airborne and self._hovering_mission():
            spare = (len(contract.FAN_NAMES) * self.thrust_n
                     - TRIM_LIFT_MARGIN * (self._flying_mass_kg() * GRAVITY))
        limit = min(self.config['max_pitch_trim_n'], max(0.0, free + max(0.0, spare) / 2))
        self._trim_limit_n = limit
        self._trim_saturated = abs(trim) > limit
        return clamp(trim, -limit, limit)

    def _flying_mass_kg(self) -> float:
        """The mass the fans carry as the robot shows it in the air: the model's over the
        lift learnt there (a robot heavier, or with weaker fans, than its model)."""
        return self.model.total_mass / self.lift.gain

    def _waist_share(self, stamp_ns: int) -> float:
        """Paper mission: the share of the pitch trim the waist fans carry, 1 until liftoff,
        then falling to 0 over pitch_dt_fade_s as the feet take it over."""
        liftoff = self.status.liftoff_stamp_ns
        if self._hovering_mission() or liftoff is None:
            return 1.0
        fade_ns = self.config['pitch_dt_fade_s'] * 1e9
        return clamp(1.0 - (stamp_ns - liftoff) / fade_ns, 0.0, 1.0) if fade_ns else 0.0

    def _foot_feedforward(self, waist_share: float) -> float:
        """Common foot pitch [rad] for the feed-forward trim the waist fans no longer carry
        (1 - waist_share of it)."""
        if not self.config['pitch_feedforward'] or self._hovering_mission():
            return 0.0
        return ((1.0 - waist_share) * self._foot_pitch_per_trim
                * self._flight_trim_per_newton)

    def check_watchdog(self, now_ns: int) -> Optional[Commands]:
        """Called by a timer. On IMU silence, the failsafe ramps thrust down on its own
        clock and the last foot angles are held. Returns Commands while it does."""
        if self.status.phase in (Phase.DISARMED, Phase.ARMED, Phase.EMERGENCY_STOP):
            return None
        silence_ns = self._imu_silence_ns(now_ns)
        if silence_ns is None:
            return None
        if self.status.phase != Phase.FAILSAFE:
            self._enter_failsafe(f'no IMU sample for {silence_ns * 1e-6:.1f} ms')
        dt = (now_ns - self._watchdog_last_ns) * 1e-9 if self._failsafe_by_timer else 0.0
        self._failsafe_by_timer = True
        self._watchdog_last_ns = now_ns
        self._ramp_down_failsafe(dt)
        self._laws_run = set()
        self.status.roll_differential_n = 0.0  # no attitude to act on
        held = self._commands.joint_positions if self._commands else self.posture.joint_positions
        return Commands(now_ns, dict(held), self._fan_thrusts())

    # -- internals -----------------------------------------------------------------
    def _refuse(self, kind: Refusal, reason: str) -> Refused:
        self.status.counters[kind.value] += 1
        return Refused(kind, reason)

    def _imu_silence_ns(self, now_ns: int) -> Optional[int]:
        """How long the IMU has been silent when that is beyond imu_timeout_periods, else
        None (also before the first sample: there is no stream to lose yet)."""
        if self.last_imu_receive_ns is None:
            return None
        silence_ns = now_ns - self.last_imu_receive_ns
        timeout_ns = imu_timeout_s(self.config) * 1e9
        return silence_ns if silence_ns > timeout_ns else None

    def _ramp_down_failsafe(self, dt: float) -> None:
        """The failsafe's thrust ramp; at zero thrust it disarms."""
        self.thrust_n = ramp_down(self.thrust_n, self._failsafe_ramp_n_per_s, dt)
        if self.thrust_n == 0.0:
            self._set_phase(Phase.DISARMED, f'{self.status.reason}; thrust at zero, disarmed')

    def _arming_problem(self, now_ns: int) -> Optional[str]:
        if self.last_sample is None:
            return NO_IMU_YET
        if self._imu_silence_ns(now_ns) is not None:
            return IMU_STALE
        limit_ns = self.config['joint_states_timeout_s'] * 1e9
        if limit_ns > 0 and (self.last_joint_states_ns is None
                             or now_ns - self.last_joint_states_ns > limit_ns):
            return f'{NO_JOINT_STATES}: are the joints (or the plant) running?'
        if self._hovering_mission() and not self.height.initialised:
            return f'{NO_RANGE_YET}: the hover mission needs the rangefinder'
        roll, pitch, _ = euler_from_quaternion(self.last_sample.orientation)
        limit = math.radians(self.config['attitude_limit_deg'])
        if abs(roll) > limit or abs(pitch) > limit:
            return f'attitude beyond {self.config["attitude_limit_deg"]} deg'
        return self._not_standing_upright(roll, pitch)

    def _not_standing_upright(self, roll: float, pitch: float) -> Optional[str]:
        """Why a robot at this roll and pitch [rad] does not stand within
        max_standing_tilt_deg of upright; None if it does (or the check is off)."""
        limit_deg = self.config['max_standing_tilt_deg']
        if not limit_deg or max(abs(roll), abs(pitch)) <= math.radians(limit_deg):
            return None
        return (f'not standing upright: roll {math.degrees(roll):.1f} deg, pitch '
                f'{math.degrees(pitch):.1f} deg, beyond max_standing_tilt_deg {limit_deg:g}')

    def _set_phase(self, phase: Phase, reason: str) -> None:
        self.status.phase = phase
        self.status.reason = reason
        self._takeoff_due_ns = None  # a countdown ends with the armed phase
        if phase in (Phase.DISARMED, Phase.ARMED, Phase.EMERGENCY_STOP):
            self.status.airborne = False
            self.status.roll_differential_n = 0.0
            self.status.pitch_trim_n = 0.0
            self._failsafe_by_timer = False

    def _enter_failsafe(self, reason: str, ramp_n_per_s: Optional[float] = None) -> None:
        self._failsafe_ramp_n_per_s = ramp_n_per_s or self.config['failsafe_ramp_n_per_s']
        self.status.counters['failsafes'] += 1
        self.status.failsafe_reason = reason
        self._set_phase(Phase.FAILSAFE, f'failsafe: {reason}')

    def _check_attitude_limit(self, roll: float, pitch: float, stamp_ns: int) -> None:
        limit = math.radians(self.config['attitude_limit_deg'])
        if abs(roll) <= limit and abs(pitch) <= limit:
            self._beyond_limit_since = None
            return
        if self._beyond_limit_since is None:
            self._beyond_limit_since = stamp_ns
        held_s = (stamp_ns - self._beyond_limit_since) * 1e-9
        if held_s >= self.config['attitude_limit_time_s'] and self.status.phase in FLYING_PHASES:
            self._enter_failsafe(
                f'attitude roll {math.degrees(roll):.1f} pitch {math.degrees(pitch):.1f} deg '
                f'beyond {self.config["attitude_limit_deg"]} deg',
                self.config['attitude_failsafe_ramp_n_per_s'])

    def _hovering_mission(self) -> bool:
        return self.config['mission'] == 'hover'

    def _update_height(self, sample: ImuSample, vertical: float, dt: float) -> None:
        """Predicts with this sample, then fuses the range readings it has reached."""
        self.height.predict(vertical, dt)
        self._fuse_ranges(sample)

    def _fuse_ranges(self, sample: ImuSample) -> None:
        due = [r for r in self._ranges if r[0] <= sample.stamp_ns]
        self._ranges = [r for r in self._ranges if r[0] > sample.stamp_ns]
        for stamp_ns, distance in sorted(due):
            measured = (base_height(distance, sample.orientation, self.rangefinder)
                        if math.isfinite(distance) else None)
            self.height.correct(measured, stamp_ns)

    def _check_range(self, stamp_ns: int) -> None:
        if (self._hovering_mission() and self.status.airborne
                and self.status.phase in FLYING_PHASES
                and self.height.range_lost(stamp_ns)):
            age = self.height.range_age_ns(stamp_ns)
            assert age is not None  # range_lost needs a fused reading
            self._enter_failsafe(f'no altimeter/range reading for {age * 1e-6:.0f} ms')

    def _foot_reach(self) -> float:
        """How far the feet may pitch without striking the ground: from the height estimate
        in the hover mission (it lands too), from the climb since liftoff otherwise."""
        if self._hovering_mission():
            return foot_reach(self.height.height, self.config['foot_half_length_m'])
        return self.clearance.max_foot_pitch()

    def _update_thrust(self, sample: ImuSample, vertical: float, dt: float) -> None:
        phase = self.status.phase
        cfg = self.config
        self.status.thrust_saturated = False
        if phase in FLYING_PHASES and self.status.height_setpoint_m is not None:
            self._fly_mission(sample, vertical, dt)  # hover mission, airborne
        elif phase == Phase.TAKEOFF:
            self.thrust_n = self.profile.thrust((sample.stamp_ns - self._takeoff_stamp_ns) * 1e-9)
            if self.status.airborne:
                self.clearance.update(vertical, dt)
            elif self.liftoff.update(vertical):
                self.status.airborne = True
                self.status.liftoff_stamp_ns = sample.stamp_ns
                self.clearance.reset()
                self.law.reset()
                self.roll_law.reset()
                self.drift.reset()
                if self._hovering_mission():
                    self.status.height_setpoint_m = max(0.0, self.height.height)
        elif phase == Phase.LANDING:
            self.thrust_n = ramp_down(self.thrust_n, cfg['landing_ramp_n_per_s'], dt)
            if self.thrust_n == 0.0:
                self._set_phase(Phase.ARMED, 'landed: thrust at zero')
        elif phase == Phase.FAILSAFE:
            self._ramp_down_failsafe(dt)
        else:
            self.thrust_n = 0.0

    def _fly_mission(self, sample: ImuSample, vertical: float, dt: float) -> None:
        """Hover mission, airborne: climb, hold, descend on the height loop; after touchdown
        the fans ramp down and the controller disarms."""
        cfg, status, now = self.config, self.status, sample.stamp_ns
        if status.touchdown_stamp_ns is not None:
            self.thrust_n = ramp_down(self.thrust_n, cfg['touchdown_ramp_n_per_s'], dt)
            if self.thrust_n == 0.0:
                self._set_phase(Phase.DISARMED, 'landed: touched down, fans idle, disarmed')
            return
        assert status.height_setpoint_m is not None  # set at liftoff
        target, climb = cfg['hover_height_m'], 0.0
        if status.phase == Phase.TAKEOFF:
            # the climb slows as the setpoint nears the height, so the robot does not overshoot
            climb = min(cfg['climb_rate_m_s'], APPROACH_RATE_PER_S * (target - status.height_setpoint_m))
            status.height_setpoint_m += climb * dt
            if target - status.height_setpoint_m < 0.005:
                climb = 0.0
                self._hover_since_ns = now
                self._set_phase(Phase.HOVER, f'hovering at {target} m')
        elif status.phase == Phase.HOVER:
            assert self._hover_since_ns is not None  # set on entering the phase
            hover_time_ns = cfg['hover_time_s'] * 1e9
            if hover_time_ns and now - self._hover_since_ns >= hover_time_ns:
                self._set_phase(Phase.LANDING, f'landing after {cfg["hover_time_s"]} s of hover')
        if status.phase == Phase.LANDING:
            climb = -cfg['descent_rate_m_s']
            if self.height.height < cfg['flare_height_m']:
                climb = -min(cfg['descent_rate_m_s'], cfg['touchdown_rate_m_s'])
            # below the ground on purpose: the loop keeps pushing down until touchdown
            status.height_setpoint_m = max(-0.5, status.height_setpoint_m + climb * dt)
            if self._touched_down(vertical, now):
                status.touchdown_stamp_ns = now
                status.reason = 'touched down: fans ramp down'
                self._touchdown_thrust_n = self.thrust_n
                self._touchdown_feet = self._feet
        lift = self._lift_per_fan_newton(sample)
        if (status.touchdown_stamp_ns is None and self._commands is not None
                and self.height.height > LIFT_LEARNING_MIN_HEIGHT_M):
            commanded = sum(lift[fan] * thrust
                            for fan, thrust in self._commands.fan_thrusts_n.items())
            self.lift.update(commanded, vertical - self.height.accel_bias,
                             self.model.total_mass, dt)
        loop = self.height_loop
        self._laws_run.add('height')
        accel = self._accel_asked = loop.acceleration(
            status.height_setpoint_m - self.height.height, climb - self.height.climb_rate, dt,
            integrate=status.phase != Phase.TAKEOFF)
        per_fan = collective_thrust(self._flying_mass_kg(), accel,
                                    sum(lift.values()) / len(lift)) / len(contract.FAN_NAMES)
        # attitude first: the foot fans keep the roll difference's headroom (_fan_thrusts)
        top = cfg['max_fan_thrust_n']
        headroom = (abs(status.roll_differential_n) + abs(status.pitch_trim_n)) / 2
        self.thrust_n = clamp(per_fan, 0.0, top)
        loop.saturated = int(per_fan >= top - headroom) - int(per_fan <= headroom)
        status.thrust_saturated = loop.saturated != 0

    def _touched_down(self, vertical: float, now_ns: int) -> bool:
        """Near the ground, the feet's strike shows in the IMU at once (an upward kick the
        fans did not make); a landing too soft for that shows as a descent that stopped
        while the setpoint went on down."""
        cfg, height = self.config, self.height
        assert self.status.height_setpoint_m is not None  # airborne in the hover mission
        if height.height > cfg['touchdown_height_m']:
            self._touchdown_since_ns = None
            return False
        if vertical - GRAVITY - self._accel_asked > cfg['touchdown_accel_m_s2']:
            return True
        stopped = (height.climb_rate > -0.5 * min(cfg['descent_rate_m_s'], cfg['touchdown_rate_m_s'])
                   and self.status.height_setpoint_m < height.height - TOUCHDOWN_LEAD_M)
        if not stopped:
            self._touchdown_since_ns = None
            return False
        if self._touchdown_since_ns is None:
            self._touchdown_since_ns = now_ns
        return now_ns - self._touchdown_since_ns >= cfg['touchdown_time_s'] * 1e9

    def _lift_per_fan_newton(self, sample: ImuSample) -> dict[str, float]:
        """World-vertical force per newton of each fan: the waist fans along the body z
        axis, the foot fans pitched by the last foot angles."""
        rotation = rotation_matrix(sample.orientation)
        waist = float(rotation[2, 2])
        lift = {contract.WAIST_FRONT_FAN: waist, contract.WAIST_REAR_FAN: waist}
        for fan, theta in zip((contract.LEFT_FOOT_FAN, contract.RIGHT_FOOT_FAN), self._feet):
            lift[fan] = float(rotation[2, 0]) * math.sin(theta) + waist * math.cos(theta)
        return lift

    def _fan_thrusts(self) -> dict[str, float]:
        thrusts = {name: self.thrust_n for name in contract.FAN_NAMES}
        if self.thrust_n > 0.0:  # the roll difference rides on thrust, never starts a fan
            top = self.config['max_fan_thrust_n']
            difference, trim = self.status.roll_differential_n, self.status.pitch_trim_n
            # Attitude before thrust: each pair's common part leaves room for its difference;
            # what one pair cannot carry, the other takes while it has room.
            waist = min(self.thrust_n, top - abs(trim))
            common = min(2 * self.thrust_n - waist, top - abs(difference))
            waist = min(2 * self.thrust_n - common, top - abs(trim))
            thrusts[contract.LEFT_FOOT_FAN] = clamp(common + difference, 0.0, top)
            thrusts[contract.RIGHT_FOOT_FAN] = clamp(common - difference, 0.0, top)
            thrusts[contract.WAIST_FRONT_FAN] = clamp(waist + trim, 0.0, top)
            thrusts[contract.WAIST_REAR_FAN] = clamp(waist - trim, 0.0, top)
        return thrusts

    def _make_commands(self, stamp_ns: int, feet: tuple[float, float]) -> Commands:
        joints = dict(self.posture.joint_positions)
        for leg, pitch in zip(contract.LEGS, feet):
            name = f'{leg}_ankle_pitch'
            # foot pitch = hip_pitch + knee + ankle_pitch (shared +y axis)
            ankle = pitch - (foot_pitch(joints, leg) - joints[name])
            joints[name] = clamp(ankle, *self.model.limits(name))
        wanted = self._feet_wanted
        self._feet_limited = tuple(
            wanted is not None and abs(foot_pitch(joints, leg) - want) > 1e-9
            for leg, want in zip(contract.LEGS, wanted or (0.0, 0.0)))
        return Commands(stamp_ns, joints, self._fan_thrusts())

    def telemetry(self) -> dict[str, Union[float, bool, str]]:
        """The controller's state after its last step, flat and in fixed key order, for
        its status topic (tvc_node) and reviews: phase and failsafe reason; measured
        attitude, setpoints and errors [deg]; height [m]; the thrust and the lift learnt per
        modelled newton (LiftLearner); each law's P, I and D contributions (0 where the law
        did not run that step): foot pitch [deg] for pitch and yaw, foot-fan thrust
        difference [N] for roll, vertical acceleration [m/s^2] for the height; and the
        saturation flags of each law and each actuator."""
        status, sample, deg = self.status, self.last_sample, math.degrees
        measured = (euler_from_quaternion(sample.orientation) if sample is not None
                    else (math.nan,) * 3)
        setpoints = (*self._attitude_setpoint, self._yaw_setpoint)
        values: dict[str, Union[float, bool, str]] = {
            'phase': status.phase.value, 'airborne': status.airborne,
            'touched_down': status.touchdown_stamp_ns is not None,
            'failsafe_reason': status.failsafe_reason}
        for axis, angle, setpoint in zip(('roll', 'pitch', 'yaw'), measured, setpoints):
            values[f'{axis}_deg'] = deg(angle)
            values[f'{axis}_setpoint_deg'] = deg(setpoint)
            values[f'{axis}_error_deg'] = deg(wrap_angle(angle - setpoint))
        height_setpoint = status.height_setpoint_m
        values.update({
            'height_estimate_m': self.height.height,
            'climb_rate_estimate_m_s': self.height.climb_rate,
            'height_setpoint_m': math.nan if height_setpoint is None else height_setpoint,
            'thrust_per_fan_n': self.thrust_n,
            'lift_gain': self.lift.gain,
            'roll_differential_n': status.roll_differential_n,
            'pitch_trim_n': status.pitch_trim_n,
            'foot_common_deg': deg(status.foot.common) if status.foot else 0.0,
            'foot_differential_deg': deg(status.foot.differential) if status.foot else 0.0})
        ran = self._laws_run
        for name, terms, scale in (('pitch', self.law.pitch.terms, deg),
                                   ('yaw', self.law.yaw.terms, deg),
                                   ('roll', self.roll_law.terms, float),
                                   ('height', self.height_loop.terms, float)):
            law = 'attitude' if name in ('pitch', 'yaw') else name
            unit = {'pitch': 'deg', 'yaw': 'deg', 'roll': 'n', 'height': 'm_s2'}[name]
            for term, value in zip('pid', terms):
                values[f'{name}_{term}_{unit}'] = scale(value) if law in ran else 0.0
        common, differential = self.law.saturated if 'attitude' in ran else (False, False)
        values.update({
            'pitch_law_saturated': common, 'yaw_law_saturated': differential,
            'roll_law_saturated': 'roll' in ran and self.roll_law.saturated,
            'pitch_trim_saturated': self._trim_saturated,
            'collective_thrust_saturated': status.thrust_saturated})
        for leg, limited in zip(contract.LEGS, self._feet_limited):
            values[f'{leg}_ankle_pitch_saturated'] = limited
        top = self.config['max_fan_thrust_n']
        thrusts = self._commands.fan_thrusts_n if self._commands else {}
        for name in contract.FAN_NAMES:
            thrust = thrusts.get(name, 0.0)
            values[f'{name}_saturated'] = self.thrust_n > 0.0 and not 0.0 < thrust < top
        return values
