"""The supervisor: the one place that decides the controller's phase (PX4's commander).

It takes the requests (arm, takeoff, land, emergency stop) and their refusals, screens the
IMU samples, runs the IMU watchdog and every failsafe trigger. Which action each trigger
takes is data (FAILSAFES), so that a new trigger or a graded action is a row, not a branch.
The missions ask for their own transitions (height reached, hover over, landed) through
mission_event(). No ROS here.
"""
from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from jethr2_control.attitude import FootPitch
from jethr2_control.config import ControllerConfig
from jethr2_control.takeoff import ramp_down
from jethr2_msgs_py.rotations import euler_from_quaternion
from jethr2_msgs_py.samples import ImuSample


class RangeHealth(Protocol):
    """What the range trigger asks of the height estimator (altitude.HeightEstimator)."""

    def range_lost(self, now_ns: int) -> bool: ...

    def range_age_ns(self, now_ns: int) -> int | None: ...

    @property
    def range_problem(self) -> str: ...


class Phase(enum.Enum):
    DISARMED = 'disarmed'  # zero thrust; arming needed before anything else
    ARMED = 'armed'  # zero thrust, ready for takeoff
    TAKEOFF = 'takeoff'  # paper: thrust follows the profile; hover: up to the hover height
    HOVER = 'hover'  # hover mission: the height held
    LANDING = 'landing'  # paper: thrust ramps down, then ARMED; hover: descent, then DISARMED
    FAILSAFE = 'failsafe'  # thrust ramps down, then DISARMED
    EMERGENCY_STOP = 'emergency_stop'  # zero thrust at once, latched


STANDING_PHASES = (Phase.DISARMED, Phase.ARMED)
IDLE_PHASES = (*STANDING_PHASES, Phase.EMERGENCY_STOP)  # no thrust, no flight
FLYING_PHASES = (Phase.TAKEOFF, Phase.HOVER, Phase.LANDING)  # the mission's own phases
AIRBORNE_PHASES = (*FLYING_PHASES, Phase.FAILSAFE)

# The arm refusals that waiting cures, each the start of its message: a sensor stream not
# there yet (a device still opening, a plant not yet stepping). Any other refusal stands
# until somebody acts (stands the robot up, releases the e-stop).
NO_IMU_YET = 'no IMU sample received yet'
IMU_STALE = 'IMU stream is stale'
NO_JOINT_STATES = 'no fresh joint_states'
NO_RANGE_YET = 'no altimeter/range reading yet'
ARM_REFUSALS_WAITING_CURES = (NO_IMU_YET, IMU_STALE, NO_JOINT_STATES, NO_RANGE_YET)


class Refusal(enum.Enum):
    """Why an IMU sample was refused; the value names its counter in Status.counters."""
    INVALID = 'imu_rejected'  # non-finite values or a zero quaternion
    STAMP = 'imu_stamp_rejected'  # stamp too far from the caller's clock
    OUT_OF_ORDER = 'imu_out_of_order'  # older than the last accepted sample


@dataclass
class Refused:
    kind: Refusal
    reason: str


class Trigger(enum.Enum):
    IMU_GAP = 'imu_gap'
    IMU_SILENT = 'imu_silent'
    IMU_GARBAGE = 'imu_garbage'
    IMU_FROZEN = 'imu_frozen'
    RANGE_LOST = 'range_lost'
    FAN_LOST = 'fan_lost'
    ATTITUDE_LIMIT = 'attitude_limit'


class Action(enum.Enum):
    RIDE_THROUGH = 'ride_through'  # the last commands held; the laws take over on the next sample
    LAND = 'land'  # the mission's landing, on what is left of the sensors
    # the landing on the fans left, at the thrust they have: the lost one off (and with a
    # foot fan, the other foot's too, whose roll nothing else could hold)
    EMERGENCY_DESCENT = 'emergency_descent'
    RAMP_DOWN = 'ramp_down'  # every fan down at failsafe_ramp_n_per_s, the feet held
    CUT = 'cut'  # every fan down at attitude_failsafe_ramp_n_per_s


@dataclass(frozen=True)
class Failsafe:
    action: Action
    when: str  # what sets it off
    recovery: str  # what the operator does then


IMU_CHECK = 'find why (imu_driver diagnostics, the INS550 and its cable); arm again'
FAILSAFES = {
    Trigger.IMU_GAP: Failsafe(
        Action.RIDE_THROUGH, 'no IMU sample for imu_timeout_periods periods, from the takeoff '
        'command on, for up to imu_ride_through_s', 'none in flight; gaps that recur: ' + IMU_CHECK),
    Trigger.IMU_SILENT: Failsafe(
        Action.RAMP_DOWN, 'no IMU sample for longer than imu_ride_through_s, from the takeoff '
        'command on', IMU_CHECK),
    Trigger.IMU_GARBAGE: Failsafe(
        Action.RAMP_DOWN, 'imu_garbage_samples IMU samples in a row refused as invalid '
        '(non-finite, beyond IMU_LIMITS) in a flying phase', IMU_CHECK),
    Trigger.IMU_FROZEN: Failsafe(
        Action.RAMP_DOWN, 'newly stamped IMU samples with the same values for imu_frozen_s in the '
        'air', IMU_CHECK),
    Trigger.RANGE_LOST: Failsafe(
        Action.LAND, 'hover mission, airborne: no range reading fused for range_timeout_s (none '
        'came, or the sensor is stuck or wild: range_stuck_s, range_wild_share); it lands at the '
        'descent rate on the height the IMU alone carries, and takes a reading that returns',
        'check the rangefinder (range_driver diagnostics, its window); arm again'),
    Trigger.FAN_LOST: Failsafe(
        Action.EMERGENCY_DESCENT, 'hover mission, airborne: the lift below fan_loss_ratio of the '
        'lift commanded for fan_loss_time_s; the fan lost is the one whose missing torque the '
        'body rates show', 'inspect the fan, its ESC and its power lead; arm again'),
    Trigger.ATTITUDE_LIMIT: Failsafe(
        Action.CUT, '|roll| or |pitch| beyond attitude_limit_deg for attitude_limit_time_s '
        'in a flying phase', 'inspect the robot; review the flight before the next'),
}
# the ramp of each action that ends the flight at once (LAND keeps the laws flying)
ACTION_RAMPS: dict[Action, Callable[[ControllerConfig], float]] = {
    Action.RAMP_DOWN: lambda config: config.failsafe_ramp_n_per_s,
    Action.CUT: lambda config: config.attitude_failsafe_ramp_n_per_s,
}


# beyond any value a working IMU on this robot reports: 2000 deg/s, 16 g (the INS550's
# ranges are within both); a sample past them is garbage, as a non-finite one is
IMU_LIMITS = (math.radians(2000.0), 16 * 9.80665)


class MissionEvent(enum.Enum):
    """What a mission reports; the supervisor's TRANSITIONS say where each leads."""
    HEIGHT_REACHED = 'height_reached'
    HOVER_DONE = 'hover_done'
    LANDED = 'landed'  # thrust at zero after land, still on the feet: armed again
    TOUCHED_DOWN = 'touched_down'  # the hover mission's fans idle after touchdown


TRANSITIONS = {
    MissionEvent.HEIGHT_REACHED: Phase.HOVER,
    MissionEvent.HOVER_DONE: Phase.LANDING,
    MissionEvent.LANDED: Phase.ARMED,
    MissionEvent.TOUCHED_DOWN: Phase.DISARMED,
}


@dataclass
class Status:
    phase: Phase = Phase.DISARMED
    airborne: bool = False
    reason: str = 'not armed yet'
    failsafe_reason: str = ''  # the last failsafe's, until the next arming
    failsafe_action: str = ''  # and the action it took (Action's value)
    failsafe_stamp_ns: int | None = None  # and when (the IMU stamp of the step)
    fault_trigger: str = ''  # the first trigger of the flight (a ride-through included)
    lost_fan: str = ''  # the fan the emergency descent flies without
    push_lean_rad: float = 0.0  # the pitch that turns the feet's push, with a waist fan lost, up
    fault_stamp_ns: int | None = None  # and when
    liftoff_stamp_ns: int | None = None
    touchdown_stamp_ns: int | None = None
    foot: FootPitch | None = None
    roll_differential_n: float = 0.0  # foot-fan thrust (left - right) / 2
    pitch_trim_n: float = 0.0  # waist-fan thrust (front - rear) / 2
    com_offset_m: float | None = None  # CoM ahead of the model, from the ankle efforts
    height_setpoint_m: float | None = None  # hover mission, once airborne
    thrust_saturated: bool = False
    counters: dict[str, int] = field(default_factory=lambda: {
        'imu_samples': 0, **{kind.value: 0 for kind in Refusal}, 'failsafes': 0,
        'imu_gaps': 0})


def tilt_problem(config: ControllerConfig, roll: float, pitch: float) -> str | None:
    """Why a robot at this roll and pitch [rad] does not stand within
    max_standing_tilt_deg of upright; None if it does (or the check is off)."""
    limit_deg = config.max_standing_tilt_deg
    if not limit_deg or max(abs(roll), abs(pitch)) <= math.radians(limit_deg):
        return None
    return (f'not standing upright: roll {math.degrees(roll):.1f} deg, pitch '
            f'{math.degrees(pitch):.1f} deg, beyond max_standing_tilt_deg {limit_deg:g}')


class Supervisor:
    def __init__(self, config: ControllerConfig):
        self.config = config
        self.status = Status()
        self.emergency_stop = False
        self.last_imu_receive_ns: int | None = None
        self.last_joint_states_ns: int | None = None
        self.takeoff_due_ns: int | None = None  # the countdown of takeoff_delay_s
        self.failsafe_ramp_n_per_s = config.failsafe_ramp_n_per_s  # the current failsafe's
        self._beyond_limit_since: int | None = None
        self._failsafe_by_timer = False  # True once the watchdog drives the ramp-down
        self._watchdog_last_ns = 0
        self.riding_through = False  # in an IMU gap, on the last commands
        self._invalid_run = 0  # IMU samples refused as invalid in a row
        self._frozen_since_ns: int | None = None  # the stamp of the first repeated values

    @property
    def phase(self) -> Phase:
        return self.status.phase

    def set_phase(self, phase: Phase, reason: str) -> None:
        status = self.status
        status.phase, status.reason = phase, reason
        self.takeoff_due_ns = None  # a countdown ends with the armed phase
        if phase in IDLE_PHASES:
            status.airborne = False
            status.roll_differential_n = 0.0
            status.pitch_trim_n = 0.0
            status.push_lean_rad = 0.0
            self._failsafe_by_timer = False

    def mission_event(self, event: MissionEvent, reason: str) -> None:
        self.set_phase(TRANSITIONS[event], reason)

    def _note(self, trigger: Trigger, stamp_ns: int) -> None:
        if self.status.fault_stamp_ns is None:
            self.status.fault_trigger, self.status.fault_stamp_ns = trigger.value, stamp_ns

    def fail(self, trigger: Trigger, reason: str, stamp_ns: int) -> None:
        """Takes the action FAILSAFES gives the trigger: the landing, or a failsafe ramp."""
        action = FAILSAFES[trigger].action
        self._note(trigger, stamp_ns)
        self.status.failsafe_stamp_ns = stamp_ns
        self.status.counters['failsafes'] += 1
        self.status.failsafe_reason = reason
        self.status.failsafe_action = action.value
        if action in (Action.LAND, Action.EMERGENCY_DESCENT):
            way = 'landing' if action == Action.LAND else 'emergency descent'
            self.set_phase(Phase.LANDING, f'failsafe: {reason}: {way}')
            return
        self.failsafe_ramp_n_per_s = ACTION_RAMPS[action](self.config)
        self.set_phase(Phase.FAILSAFE, f'failsafe: {reason}')

    def ramp_failsafe(self, thrust_n: float, dt: float) -> float:
        """The failsafe's thrust ramp; at zero thrust it disarms."""
        thrust_n = ramp_down(thrust_n, self.failsafe_ramp_n_per_s, dt)
        if thrust_n == 0.0:
            self.set_phase(Phase.DISARMED, f'{self.status.reason}; thrust at zero, disarmed')
        return thrust_n

    # -- requests ------------------------------------------------------------------
    def arm(self, enable: bool, problem: Callable[[], str | None]) -> tuple[bool, str]:
        """(success, message) of the arm service; problem() tells what stands in the way
        of arming (asked only when the phase allows it)."""
        if not enable:
            self.set_phase(Phase.DISARMED, 'disarmed on request')
            return True, 'disarmed'
        if self.emergency_stop:
            return False, 'emergency stop is active: release it first'
        if self.phase not in (Phase.DISARMED, Phase.EMERGENCY_STOP):
            return self.phase == Phase.ARMED, f'cannot arm while {self.phase.value}'
        reason = problem()
        if reason:
            return False, reason
        self.status.failsafe_reason = self.status.failsafe_action = ''
        self.status.fault_trigger = self.status.lost_fan = ''
        self.status.failsafe_stamp_ns = self.status.fault_stamp_ns = None
        self.set_phase(Phase.ARMED, 'armed')
        return True, 'armed'

    def arming_problem(self, sample: ImuSample | None, now_ns: int,
                       range_missing: bool) -> str | None:
        """What keeps a standing robot from arming: a sensor stream missing or stale (the
        rangefinder where the mission needs it and has none), the attitude beyond the limit
        or not upright; None when nothing."""
        if sample is None:
            return NO_IMU_YET
        if self.imu_silence_ns(now_ns) is not None:
            return IMU_STALE
        limit_ns = self.config.joint_states_timeout_s * 1e9
        if limit_ns > 0 and (self.last_joint_states_ns is None
                             or now_ns - self.last_joint_states_ns > limit_ns):
            return f'{NO_JOINT_STATES}: are the joints (or the plant) running?'
        if range_missing:
            return f'{NO_RANGE_YET}: the hover mission needs the rangefinder'
        roll, pitch, _ = euler_from_quaternion(sample.orientation)
        limit = self.config.attitude_limit_rad
        if abs(roll) > limit or abs(pitch) > limit:
            return f'attitude beyond {self.config.attitude_limit_deg} deg'
        return tilt_problem(self.config, roll, pitch)

    def takeoff(self, sample: ImuSample | None) -> tuple[bool, str, bool]:
        """(success, message, start now) of the takeoff service: it starts after
        takeoff_delay_s of standing, counted in IMU stamps from the newest sample's."""
        if self.phase != Phase.ARMED:
            return False, f'takeoff needs the armed phase, not {self.phase.value}', False
        if self.takeoff_due_ns is not None:
            return True, 'takeoff already counting down', False
        assert sample is not None  # arming needs one
        problem = tilt_problem(self.config, *euler_from_quaternion(sample.orientation)[:2])
        if problem:
            return False, problem, False
        delay = self.config.takeoff_delay_s
        if delay <= 0.0:
            return True, 'takeoff started', True
        self.takeoff_due_ns = sample.stamp_ns + round(delay * 1e9)
        self.status.reason = f'armed: takeoff in {delay:g} s'
        return True, f'takeoff in {delay:g} s: standing still meanwhile', False

    def takeoff_due(self, stamp_ns: int) -> bool:
        return self.takeoff_due_ns is not None and stamp_ns >= self.takeoff_due_ns

    def land(self) -> tuple[bool, str]:
        if self.phase not in (Phase.TAKEOFF, Phase.HOVER):
            return False, f'land needs the takeoff or hover phase, not {self.phase.value}'
        self.set_phase(Phase.LANDING, 'landing')
        return True, 'landing'

    def set_emergency_stop(self, active: bool) -> None:
        self.emergency_stop = bool(active)
        if active and self.phase != Phase.EMERGENCY_STOP:
            self.set_phase(Phase.EMERGENCY_STOP, 'emergency stop')

    # -- the IMU -------------------------------------------------------------------
    def screen(self, sample: ImuSample, now_ns: int, last: ImuSample | None) -> Refused | None:
        """A sample with non-finite values or a zero quaternion, a stamp beyond
        imu_stamp_tolerance_s from now_ns, or older than the last is Refused, each kind
        counted apart; None for a sample to step on (or a repeat of the last)."""
        values = (*sample.orientation, *sample.angular_velocity, *sample.linear_acceleration)
        if (not all(math.isfinite(v) for v in values) or not any(sample.orientation)
                or max(map(abs, sample.angular_velocity)) > IMU_LIMITS[0]
                or max(map(abs, sample.linear_acceleration)) > IMU_LIMITS[1]):
            self._invalid_run += 1
            if (self._invalid_run >= self.config.imu_garbage_samples
                    and self.phase in FLYING_PHASES):
                self.fail(Trigger.IMU_GARBAGE, f'{self._invalid_run} IMU samples in a row '
                          'invalid', now_ns)
            return self._refuse(Refusal.INVALID, 'IMU sample with non-finite or out-of-range '
                                'values or a zero quaternion')
        tolerance_ns = self.config.imu_stamp_tolerance_s * 1e9
        if tolerance_ns and abs(sample.stamp_ns - now_ns) > tolerance_ns:
            return self._refuse(Refusal.STAMP, f'IMU stamp {sample.stamp_ns * 1e-9:.3f} s '
                                f'is {(sample.stamp_ns - now_ns) * 1e-9:+.3f} s from the clock')
        if last is not None and sample.stamp_ns < last.stamp_ns:
            return self._refuse(Refusal.OUT_OF_ORDER, 'IMU sample older than the last one')
        return None

    def _refuse(self, kind: Refusal, reason: str) -> Refused:
        self.status.counters[kind.value] += 1
        return Refused(kind, reason)

    def accepted(self, now_ns: int) -> None:
        self.last_imu_receive_ns = now_ns
        self.status.counters['imu_samples'] += 1
        self._invalid_run = 0
        self.riding_through = False

    def check_frozen(self, sample: ImuSample, last: ImuSample | None) -> None:
        """A sample newly stamped but with the last one's values, for imu_frozen_s in the
        air: the failsafe (a live sensor's noise moves every value)."""
        if last is None or (sample.orientation, sample.angular_velocity,
                            sample.linear_acceleration) != (
                last.orientation, last.angular_velocity, last.linear_acceleration):
            self._frozen_since_ns = None
            return
        if self._frozen_since_ns is None:
            self._frozen_since_ns = last.stamp_ns
        frozen_ns = sample.stamp_ns - self._frozen_since_ns
        limit_ns = self.config.imu_frozen_s * 1e9
        if (limit_ns and frozen_ns >= limit_ns and self.status.airborne
                and self.phase in FLYING_PHASES):
            self.fail(Trigger.IMU_FROZEN, f'IMU values frozen for {frozen_ns * 1e-6:.0f} ms',
                      sample.stamp_ns)

    def imu_silence_ns(self, now_ns: int) -> int | None:
        """How long the IMU has been silent when that is beyond imu_timeout_periods, else
        None (also before the first sample: there is no stream to lose yet)."""
        if self.last_imu_receive_ns is None:
            return None
        silence_ns = now_ns - self.last_imu_receive_ns
        return silence_ns if silence_ns > self.config.imu_timeout_s * 1e9 else None

    def watchdog(self, now_ns: int) -> float | None:
        """On IMU silence from the takeoff command on: up to imu_ride_through_s a gap, ridden
        through (riding_through, and 0.0), then the failsafe, whose ramp runs on the caller's
        clock. Returns the ramp's time step [s] while it does, else None."""
        if self.phase in IDLE_PHASES:
            return None
        silence_ns = self.imu_silence_ns(now_ns)
        if silence_ns is None:
            return None
        if self.phase != Phase.FAILSAFE and silence_ns <= self.config.imu_ride_through_s * 1e9:
            if not self.riding_through:
                self.riding_through = True
                self.status.counters['imu_gaps'] += 1
                self._note(Trigger.IMU_GAP, now_ns)
            return 0.0
        self.riding_through = False
        if self.phase != Phase.FAILSAFE:
            self.fail(Trigger.IMU_SILENT, f'no IMU sample for {silence_ns * 1e-6:.1f} ms',
                      now_ns)
        dt = (now_ns - self._watchdog_last_ns) * 1e-9 if self._failsafe_by_timer else 0.0
        self._failsafe_by_timer = True
        self._watchdog_last_ns = now_ns
        return dt

    # -- triggers on each sample ---------------------------------------------------
    def check_attitude(self, roll: float, pitch: float, stamp_ns: int) -> None:
        limit = self.config.attitude_limit_rad
        if abs(roll) <= limit and abs(pitch) <= limit:
            self._beyond_limit_since = None
            return
        if self._beyond_limit_since is None:
            self._beyond_limit_since = stamp_ns
        held_s = (stamp_ns - self._beyond_limit_since) * 1e-9
        if held_s >= self.config.attitude_limit_time_s and self.phase in FLYING_PHASES:
            self.fail(Trigger.ATTITUDE_LIMIT,
                      f'attitude roll {math.degrees(roll):.1f} pitch {math.degrees(pitch):.1f} '
                      f'deg beyond {self.config.attitude_limit_deg} deg', stamp_ns)

    def check_fan(self, lost: str | None, stamp_ns: int) -> None:
        """A fan lost in flight (fan_loss.FanLossDetector): the emergency descent."""
        if (lost and not self.status.lost_fan and self.status.airborne
                and self.phase in FLYING_PHASES):
            self.status.lost_fan = lost
            self.fail(Trigger.FAN_LOST, f'{lost} lost', stamp_ns)

    def check_range(self, height: RangeHealth, stamp_ns: int) -> None:
        """The rangefinder lost in flight, as the height estimator tells (asked only then)."""
        if (self.status.airborne and self.phase in FLYING_PHASES
                and self.status.failsafe_action != Action.LAND.value
                and height.range_lost(stamp_ns)):
            age_ns = height.range_age_ns(stamp_ns)
            assert age_ns is not None  # lost needs a fused reading
            why = f' (the rangefinder is {height.range_problem})' if height.range_problem else ''
            self.fail(Trigger.RANGE_LOST,
                      f'no altimeter/range reading fused for {age_ns * 1e-6:.0f} ms{why}', stamp_ns)
