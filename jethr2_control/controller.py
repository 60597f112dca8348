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

from jethr2_control.attitude import FootPitch, TvcAttitudeLaw, clamp, euler_rates
from jethr2_control.takeoff import GroundClearance, LiftoffDetector, Phase, ThrustProfile, ramp_down
from jethr2_msgs_py import contract
from jethr2_msgs_py.params import ParamSpec, defaults
from jethr2_msgs_py.robot_model import Posture, RobotModel, foot_pitch
from jethr2_msgs_py.rotations import euler_from_quaternion, rotation_matrix
from jethr2_msgs_py.samples import ImuSample

CONDITIONS = {
    # the paper's three experimental conditions: (pitch control, yaw control)
    'pitch_yaw': (True, True),
    'pitch_only': (True, False),
    'off': (False, False),
}

PARAMETERS = (
    ParamSpec('posture', 'P1', 'takeoff posture held by the posture joints (config/postures.yaml)',
              choices=('P1', 'P2', 'P3')),
    ParamSpec('postures_file', 'postures.yaml', 'posture table: a path or a name in config/'),
    ParamSpec('enable_pitch_control', True, 'pitch loop on: common-mode foot pitch'),
    ParamSpec('enable_yaw_control', True, 'yaw loop on: differential foot pitch'),
    ParamSpec('pitch_kp', 5.0, 'common foot pitch per body pitch error [rad/rad]', 0.0, 20.0),
    ParamSpec('pitch_kd', 0.35, 'common foot pitch per body pitch rate [rad/(rad/s)]', 0.0, 5.0),
    ParamSpec('pitch_ki', 0.0, 'common foot pitch per integrated pitch error [rad/(rad s)]; '
              'off in the paper', 0.0, 20.0),
    ParamSpec('yaw_kp', 1.5, 'differential foot pitch per yaw error [rad/rad]', 0.0, 20.0),
    ParamSpec('yaw_kd', 0.3, 'differential foot pitch per yaw rate [rad/(rad/s)]', 0.0, 5.0),
    ParamSpec('yaw_ki', 0.0, 'differential foot pitch per integrated yaw error [rad/(rad s)]',
              0.0, 20.0),
    ParamSpec('rate_filter_hz', 15.0, 'cut-off of the low-pass on the body rates of the D '
              'terms [Hz]; 0 = unfiltered', 0.0, 125.0),
    ParamSpec('integral_limit_deg', 10.0, 'largest foot pitch the I terms may contribute [deg]',
              0.0, 45.0),
    ParamSpec('pitch_setpoint_deg', 0.0, 'body pitch held in the air [deg], + nose down',
              -20.0, 20.0),
    ParamSpec('max_common_foot_pitch_deg', 40.0, 'limit of the common foot pitch [deg]',
              0.0, 90.0),
    ParamSpec('max_differential_foot_pitch_deg', 15.0,
              'limit of the left-right foot pitch difference / 2 [deg]', 0.0, 45.0),
    ParamSpec('takeoff_thrust_n', 48.0, 'thrust of every fan at the end of the ramp [N]',
              0.0, 50.0),
    ParamSpec('thrust_ramp_time_s', 0.5, 'time from zero to takeoff thrust [s]', 0.0, 10.0),
    ParamSpec('landing_ramp_n_per_s', 30.0, 'per-fan thrust ramp-down rate of land [N/s]',
              1.0, 500.0),
    ParamSpec('failsafe_ramp_n_per_s', 40.0, 'per-fan thrust ramp-down rate of a failsafe [N/s]',
              1.0, 500.0),
    ParamSpec('imu_period_s', 0.004, 'nominal IMU sample period [s]', 0.0005, 0.1),
    ParamSpec('imu_timeout_periods', 3.0, 'IMU silence, in periods, that triggers the failsafe',
              1.0, 100.0),
    ParamSpec('attitude_limit_deg', 45.0, '|roll| or |pitch| beyond this triggers the failsafe '
              '[deg]', 5.0, 90.0),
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
    liftoff_stamp_ns: Optional[int] = None
    foot: Optional[FootPitch] = None
    counters: dict[str, int] = field(default_factory=lambda: {
        'imu_samples': 0, **{kind.value: 0 for kind in Refusal}, 'failsafes': 0})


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
            rad(cfg['max_differential_foot_pitch_deg']), foot_range, cfg['rate_filter_hz'])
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
        self._takeoff_stamp_ns = 0  # set by takeoff()
        self._yaw_setpoint = 0.0
        self._beyond_limit_since: Optional[int] = None
        self._commands: Optional[Commands] = None
        self._failsafe_by_timer = False  # True once the watchdog drives the ramp-down
        self._watchdog_last_ns = 0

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
        self._set_phase(Phase.ARMED, 'armed')
        return True, 'armed'

    def takeoff(self) -> tuple[bool, str]:
        if self.status.phase != Phase.ARMED:
            return False, f'takeoff needs the armed phase, not {self.status.phase.value}'
        sample = self.last_sample
        assert sample is not None  # arming needs one
        # The profile starts at the newest sample's stamp: deterministic in lockstep.
        self._takeoff_stamp_ns = sample.stamp_ns
        _, _, self._yaw_setpoint = euler_from_quaternion(sample.orientation)
        self.liftoff.reset()
        self.law.reset()
        self._set_phase(Phase.TAKEOFF, 'takeoff')
        return True, 'takeoff started'

    def land(self) -> tuple[bool, str]:
        if self.status.phase != Phase.TAKEOFF:
            return False, f'land needs the takeoff phase, not {self.status.phase.value}'
        self._set_phase(Phase.LANDING, 'landing')
        return True, 'landing: thrust ramps down'

    def set_emergency_stop(self, active: bool) -> None:
        self.emergency_stop = bool(active)
        if active and self.status.phase != Phase.EMERGENCY_STOP:
            self.thrust_n = 0.0
            self._set_phase(Phase.EMERGENCY_STOP, 'emergency stop')

    def joint_states_received(self, now_ns: int) -> None:
        self.last_joint_states_ns = now_ns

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
        self._check_attitude_limit(roll, pitch, sample.stamp_ns)
        self._update_thrust(sample, dt)
        feet = (0.0, 0.0)
        if self.status.airborne and self.status.phase in (
                Phase.TAKEOFF, Phase.LANDING, Phase.FAILSAFE):
            pitch_rate, yaw_rate = euler_rates(roll, pitch, sample.angular_velocity)
            foot = self.law.update(
                pitch - math.radians(self.config['pitch_setpoint_deg']), pitch_rate,
                yaw - self._yaw_setpoint, yaw_rate, dt,
                self.config['enable_pitch_control'], self.config['enable_yaw_control'])
            self.status.foot = foot
            reach = self.clearance.max_foot_pitch()
            feet = (clamp(foot.left, -reach, reach), clamp(foot.right, -reach, reach))
        self._commands = self._make_commands(sample.stamp_ns, feet)
        return self._commands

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
        timeout_ns = self.config['imu_timeout_periods'] * self.config['imu_period_s'] * 1e9
        return silence_ns if silence_ns > timeout_ns else None

    def _ramp_down_failsafe(self, dt: float) -> None:
        """The failsafe's thrust ramp; at zero thrust it disarms."""
        self.thrust_n = ramp_down(self.thrust_n, self.config['failsafe_ramp_n_per_s'], dt)
        if self.thrust_n == 0.0:
            self._set_phase(Phase.DISARMED, f'{self.status.reason}; thrust at zero, disarmed')

    def _arming_problem(self, now_ns: int) -> Optional[str]:
        if self.last_sample is None:
            return 'no IMU sample received yet'
        if self._imu_silence_ns(now_ns) is not None:
            return 'IMU stream is stale'
        limit_ns = self.config['joint_states_timeout_s'] * 1e9
        if limit_ns > 0 and (self.last_joint_states_ns is None
                             or now_ns - self.last_joint_states_ns > limit_ns):
            return 'no fresh joint_states: are the joints (or the plant) running?'
        roll, pitch, _ = euler_from_quaternion(self.last_sample.orientation)
        limit = math.radians(self.config['attitude_limit_deg'])
        if abs(roll) > limit or abs(pitch) > limit:
            return f'attitude beyond {self.config["attitude_limit_deg"]} deg'
        return None

    def _set_phase(self, phase: Phase, reason: str) -> None:
        self.status.phase = phase
        self.status.reason = reason
        if phase in (Phase.DISARMED, Phase.ARMED, Phase.EMERGENCY_STOP):
            self.status.airborne = False
            self._failsafe_by_timer = False

    def _enter_failsafe(self, reason: str) -> None:
        self.status.counters['failsafes'] += 1
        self._set_phase(Phase.FAILSAFE, f'failsafe: {reason}')

    def _check_attitude_limit(self, roll: float, pitch: float, stamp_ns: int) -> None:
        limit = math.radians(self.config['attitude_limit_deg'])
        if abs(roll) <= limit and abs(pitch) <= limit:
            self._beyond_limit_since = None
            return
        if self._beyond_limit_since is None:
            self._beyond_limit_since = stamp_ns
        held_s = (stamp_ns - self._beyond_limit_since) * 1e-9
        if held_s >= self.config['attitude_limit_time_s'] and self.status.phase in (
                Phase.TAKEOFF, Phase.LANDING):
            self._enter_failsafe(
                f'attitude roll {math.degrees(roll):.1f} pitch {math.degrees(pitch):.1f} deg '
                f'beyond {self.config["attitude_limit_deg"]} deg')

    def _update_thrust(self, sample: ImuSample, dt: float) -> None:
        phase = self.status.phase
        cfg = self.config
        if phase == Phase.TAKEOFF:
            t = (sample.stamp_ns - self._takeoff_stamp_ns) * 1e-9
            self.thrust_n = self.profile.thrust(t)
            vertical = (rotation_matrix(sample.orientation)
                        @ np.asarray(sample.linear_acceleration))[2]
            if self.status.airborne:
                self.clearance.update(vertical, dt)
            elif self.liftoff.update(vertical):
                self.status.airborne = True
                self.status.liftoff_stamp_ns = sample.stamp_ns
                self.clearance.reset()
                self.law.reset()
        elif phase == Phase.LANDING:
            self.thrust_n = ramp_down(self.thrust_n, cfg['landing_ramp_n_per_s'], dt)
            if self.thrust_n == 0.0:
                self._set_phase(Phase.ARMED, 'landed: thrust at zero')
        elif phase == Phase.FAILSAFE:
            self._ramp_down_failsafe(dt)
        else:
            self.thrust_n = 0.0

    def _fan_thrusts(self) -> dict[str, float]:
        return {name: self.thrust_n for name in contract.FAN_NAMES}

    def _make_commands(self, stamp_ns: int, feet: tuple[float, float]) -> Commands:
        joints = dict(self.posture.joint_positions)
        for leg, pitch in zip(contract.LEGS, feet):
            name = f'{leg}_ankle_pitch'
            # foot pitch = hip_pitch + knee + ankle_pitch (shared +y axis)
            ankle = pitch - (foot_pitch(joints, leg) - joints[name])
            joints[name] = clamp(ankle, *self.model.limits(name))
        return Commands(stamp_ns, joints, self._fan_thrusts())
