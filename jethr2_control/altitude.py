"""Height and climb rate from the downward rangefinder and the IMU, and the collective-thrust
loop that holds a height on them. No ROS here.

HeightEstimator is a three-state Kalman filter: height and climb rate of base_link above
the takeoff spot, and the vertical accelerometer bias. The IMU's world-vertical specific
force drives the prediction at the IMU rate; each range reading, turned into base_link
height through the sensor's pose on the pelvis and the body's tilt, corrects it. Between
readings, and through a dropout of up to range_timeout_s, the IMU alone carries it.
"""
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from jethr2_control.allocation import collective_saturation
from jethr2_control.config import ControllerConfig
from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY
from jethr2_msgs_py.rotations import rotation_matrix
from jethr2_msgs_py.samples import ImuSample


@dataclass(frozen=True)
class RangefinderMount:
    """Where the rangefinder sits on base_link: its origin [m] and beam direction (unit)."""

    position: tuple[float, float, float]
    beam: tuple[float, float, float]


def base_height(distance_m: float, orientation: Sequence[float],
                mount: RangefinderMount) -> float | None:
    """Height of base_link above flat ground from one range reading and the body's
    orientation, or None when the beam points too near the horizon (cos < 0.5, 60 deg)
    for the reading to stand for the height below the robot."""
    rotation = rotation_matrix(orientation)
    down = -(rotation @ np.asarray(mount.beam))[2]
    if down < 0.5:
        return None
    return float(distance_m * down - (rotation @ np.asarray(mount.position))[2])


class RangeScreen:
    """Whether the rangefinder can still be believed, beyond one reading's outlier test:
    stuck (the same distance, to the centimetre it reports, for stuck_s above
    STUCK_MIN_HEIGHT_M, while the IMU alone has moved the height stuck_m away from it: a
    still hover may read one distance for a while) or wild (more than wild_share
    of the last WILD_WINDOW readings outliers). Either way its readings are not fused until
    it is believed again: a new distance, a share back under the limit."""

    STUCK_MIN_HEIGHT_M = 0.15  # standing, a still robot reads one distance for ever
    WILD_WINDOW = 50  # readings: half a second at the TFmini-S's 100 Hz

    def __init__(self, stuck_s: float, stuck_m: float, wild_share: float):
        self.stuck_ns = round(stuck_s * 1e9)
        self.stuck_m = stuck_m
        self.wild_share = wild_share
        self.problem = ''  # 'stuck', 'wild' or '' while the sensor is believed
        self.run_started = False
        self._same: tuple[float, int] | None = None  # (distance, since when)
        self._outliers: deque[bool] = deque(maxlen=self.WILD_WINDOW)

    def stuck(self, distance_m: float, stamp_ns: int, height_m: float, moved_m: float) -> bool:
        """Whether this reading belongs to a stuck run; run_started tells whether it began
        one (a new distance). A stuck run stays stuck down to the ground."""
        distance_cm, same = round(distance_m, 2), self._same
        self.run_started = same is None or distance_cm != same[0]
        if self.run_started:
            self._same = (distance_cm, stamp_ns)
            return False
        assert same is not None
        if self.problem == 'stuck':
            return True
        if height_m < self.STUCK_MIN_HEIGHT_M:
            self._same = (distance_cm, stamp_ns)  # standing still: the run starts anew
            return False
        return (bool(self.stuck_ns) and stamp_ns - same[1] >= self.stuck_ns
                and moved_m > self.stuck_m)

    def wild(self, outlier: bool) -> bool:
        self._outliers.append(outlier)
        return (len(self._outliers) == self.WILD_WINDOW
                and sum(self._outliers) > self.wild_share * self.WILD_WINDOW)


class HeightEstimator:
    def __init__(self, accel_noise_m_s2: float, range_noise_m: float, outlier_m: float,
                 range_timeout_s: float, bias_walk_m_s3: float = 0.01,
                 screen: RangeScreen | None = None):
        self.accel_variance = accel_noise_m_s2 ** 2
        self.range_variance = range_noise_m ** 2
        self.bias_variance = bias_walk_m_s3 ** 2
        self.outlier_m = outlier_m
        self.range_timeout_ns = round(range_timeout_s * 1e9)
        self.screen = screen or RangeScreen(0.0, 0.0, 1.0)
        self.counters = {'range_fused': 0, 'range_outliers': 0, 'range_no_reading': 0,
                         'range_stuck': 0, 'range_wild': 0}
        self.reference: float | None = None  # base height at the takeoff spot
        self.x = np.zeros(3)  # height above the reference, climb rate, accelerometer bias
        self.p = np.diag([1.0, 1.0, 0.1])
        self.last_fused_ns: int | None = None
        self._outlier_run = 0
        # from the last reading that began a run of one distance on, the state on the IMU
        # alone (and that reading's stamp): a run found stuck is taken back, as if never fused
        self._shadow: tuple[np.ndarray, np.ndarray, int] | None = None

    @property
    def height(self) -> float:
        return float(self.x[0])

    @property
    def climb_rate(self) -> float:
        return float(self.x[1])

    @property
    def height_sigma(self) -> float:
        """The height estimate's standard deviation [m], as the filter reckons it."""
        return math.sqrt(max(0.0, float(self.p[0, 0])))

    @property
    def accel_bias(self) -> float:
        """The vertical accelerometer bias [m/s^2]: specific force read minus true."""
        return float(self.x[2])

    @property
    def initialised(self) -> bool:
        return self.reference is not None

    def set_reference_here(self) -> None:
        """The current height becomes zero (at takeoff, standing on the ground)."""
        if self.reference is not None:
            self.reference += self.x[0]
            self.x[0] = 0.0
            self.x[1] = 0.0

    @property
    def range_problem(self) -> str:
        """Why the readings are not believed ('stuck', 'wild'), '' while they are."""
        return self.screen.problem

    def range_age_ns(self, now_ns: int) -> int | None:
        return None if self.last_fused_ns is None else now_ns - self.last_fused_ns

    def range_lost(self, now_ns: int) -> bool:
        """No reading fused for longer than range_timeout_s (False before the first one)."""
        age = self.range_age_ns(now_ns)
        return age is not None and age > self.range_timeout_ns

    def predict(self, vertical_specific_force: float, dt: float) -> None:
        if dt <= 0.0 or self.reference is None:
            return
        self.x, self.p = self._predicted(self.x, self.p, vertical_specific_force, dt)
        if self._shadow is not None:
            x, p, stamp_ns = self._shadow
            self._shadow = (*self._predicted(x, p, vertical_specific_force, dt), stamp_ns)

    def _predicted(self, x: np.ndarray, p: np.ndarray, vertical_specific_force: float,
                   dt: float) -> tuple[np.ndarray, np.ndarray]:
        f = np.array([[1.0, dt, -0.5 * dt * dt], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]])
        acceleration = vertical_specific_force - GRAVITY
        g = np.array([0.5 * dt * dt, dt, 0.0])
        q = self.accel_variance * np.outer(g, g)
        q[2, 2] += self.bias_variance * dt
        return f @ x + g * acceleration, f @ p @ f.T + q

    def correct(self, height_m: float | None, stamp_ns: int,
                distance_m: float | None = None) -> bool:
        """Fuses one measured base_link height (None or non-finite: no reading), from the
        sensor's distance_m where given (the screen's stuck test). Returns whether it was
        fused. A reading further than outlier_m from the estimate is an outlier and dropped,
        unless outliers run on for 10 readings: then the ground itself has moved (a step, a
        table) and the estimate jumps to it. A sensor the screen does not believe is not
        fused at all."""
        if height_m is None or not math.isfinite(height_m):
            self.counters['range_no_reading'] += 1
            return False
        moved = 0.0 if self._shadow is None else abs(
            self._shadow[0][0] - (height_m - (self.reference or 0.0)))
        if distance_m is not None and self.screen.stuck(distance_m, stamp_ns, self.height, moved):
            if self._shadow is not None:  # back to the IMU alone since the run began
                self.x, self.p, self.last_fused_ns = self._shadow
                self._shadow = None
            return self._distrust('stuck')
        if self.reference is None:
            self.reference = height_m
            self.last_fused_ns = stamp_ns
            self.counters['range_fused'] += 1
            return True
        measured = height_m - self.reference
        innovation = measured - self.x[0]
        if self.screen.wild(abs(innovation) > self.outlier_m):
            return self._distrust('wild')
        self.screen.problem = ''
        if abs(innovation) > self.outlier_m:
            self.counters['range_outliers'] += 1
            self._outlier_run += 1
            if self._outlier_run < 10:
                return False
            self.x[0] = measured
            innovation = 0.0
        self._outlier_run = 0
        gain = self.p[:, 0] / (self.p[0, 0] + self.range_variance)
        self.x = self.x + gain * innovation
        self.p = self.p - np.outer(gain, self.p[0, :])
        self.last_fused_ns = stamp_ns
        self.counters['range_fused'] += 1
        if self.screen.run_started:  # a shadow only where the screen can find it stuck
            self._shadow = ((self.x.copy(), self.p.copy(), stamp_ns) if self.screen.stuck_ns
                            and self.height >= RangeScreen.STUCK_MIN_HEIGHT_M else None)
        return True

    def _distrust(self, problem: str) -> bool:
        self.screen.problem = problem
        self.counters[f'range_{problem}'] += 1
        return False


class HeightLoop:
    """Collective thrust: feed-forward of the weight plus PID on height and climb rate,
    as a vertical acceleration; the integral stops growing while the thrust is saturated
    in the direction it pushes (anti-windup)."""

    def __init__(self, kp: float, ki: float, kd: float, max_accel_m_s2: float,
                 integral_limit_m_s2: float):
        self.kp, self.ki, self.kd = kp, ki, kd
        self.max_accel = max_accel_m_s2
        self.integral_limit = integral_limit_m_s2
        self.integral = 0.0  # in m/s^2, the I term's contribution
        self.saturated = 0  # +1: thrust at its maximum, -1: at zero, 0: neither
        self.terms = (0.0, 0.0, 0.0)  # the last call's P, I and D contributions [m/s^2]

    def reset(self) -> None:
        self.integral = 0.0
        self.saturated = 0
        self.terms = (0.0, 0.0, 0.0)

    def acceleration(self, height_error: float, climb_rate_error: float, dt: float,
                     integrate: bool = True) -> float:
        """Vertical acceleration asked for [m/s^2]; errors are setpoint minus estimate.
        integrate=False holds the I term (the climb, whose lag is no steady error)."""
        step = self.ki * height_error * dt if integrate else 0.0
        if not ((self.saturated > 0 and step > 0) or (self.saturated < 0 and step < 0)):
            self.integral = max(-self.integral_limit,
                                min(self.integral_limit, self.integral + step))
        p, d = self.kp * height_error, self.kd * climb_rate_error
        self.terms = (p, self.integral, d)
        accel = p + d + self.integral
        return max(-self.max_accel, min(self.max_accel, accel))


class LiftLearner:
    """How far the robot's real lift per commanded newton, per kilogram, sits from the
    model's: the IMU's vertical specific force times the model's mass, over the lift the
    fans were commanded, both low-passed over time_constant_s. Below 1 the robot is heavier
    or its fans weaker than the model, above 1 lighter or stronger. The weight feed-forward
    divides by it, so that the height loop's PID is left with the transients: on the model's
    weight alone a robot 6 % light climbs 10 cm past its setpoint, and the I term, held during
    the climb, takes seconds to win them back. The command is first passed through the fans'
    spool-up lag, so that a thrust change is not read as a change of the robot."""

    def __init__(self, time_constant_s: float, fan_time_constant_s: float,
                 bounds: tuple[float, float] = (0.8, 1.25)):
        self.time_constant_s = time_constant_s
        self.fan_time_constant_s = fan_time_constant_s
        self.bounds = bounds
        self.reset()

    def reset(self) -> None:
        self._lift_n: float | None = None  # the command after the fans' lag
        self._measured = self._commanded = 0.0  # the low-passed products [N]

    @property
    def gain(self) -> float:
        """Real lift per modelled lift; 1 until it has learnt (and with learning off)."""
        if self._commanded <= 0.0:
            return 1.0
        return max(self.bounds[0], min(self.bounds[1], self._measured / self._commanded))

    def update(self, commanded_lift_n: float, specific_force_m_s2: float, mass_kg: float,
               dt: float) -> None:
        """One airborne sample: the world-vertical force the last command asked for, the
        vertical specific force measured (bias removed) and the model's mass."""
        if self.time_constant_s <= 0.0 or dt <= 0.0:
            return
        if self._lift_n is None:
            # start from the model: what is learnt grows in from 1 over time_constant_s
            self._lift_n = commanded_lift_n
            self._measured = self._commanded = commanded_lift_n
            return
        lag = self.fan_time_constant_s
        self._lift_n += (commanded_lift_n - self._lift_n) * (min(1.0, dt / lag) if lag > 0 else 1.0)
        alpha = min(1.0, dt / self.time_constant_s)
        self._measured += (specific_force_m_s2 * mass_kg - self._measured) * alpha
        self._commanded += (self._lift_n - self._commanded) * alpha


def collective_thrust(mass_kg: float, acceleration_m_s2: float, lift_per_newton: float) -> float:
    """Sum of fan thrusts [N] that gives the vertical acceleration, where lift_per_newton is
    the world-vertical force one newton of collective thrust makes (tilt, foot pitch)."""
    return mass_kg * (GRAVITY + acceleration_m_s2) / max(lift_per_newton, 0.5)


class RangeQueue:
    """Range readings waiting for the IMU sample they belong to: each is fused at the first
    sample stamped at or after it, so that the order in which the two streams arrive does
    not matter. One that comes in after that sample is fused at once, as it would have been
    then (a paused plant sends no next sample, and the hover mission could never arm). A
    reading not newer than the last one (a lockstep resend) is a repeat and ignored."""

    LENGTH = 100  # a stalled IMU must not grow the queue without end

    def __init__(self, estimator: HeightEstimator, mount: RangefinderMount):
        self.estimator, self.mount = estimator, mount
        self.pending: list[tuple[int, float]] = []  # (stamp, distance) not yet fused
        self._newest_ns = -1

    def received(self, stamp_ns: int, distance_m: float, last_sample: ImuSample | None) -> None:
        """A reading (REP-117: +-inf or NaN = no reading)."""
        if stamp_ns <= self._newest_ns:
            return
        self._newest_ns = stamp_ns
        self.pending.append((stamp_ns, distance_m))
        del self.pending[:-self.LENGTH]
        if last_sample is not None and stamp_ns <= last_sample.stamp_ns:
            self.fuse(last_sample)

    def fuse(self, sample: ImuSample) -> None:
        """Fuses the readings this sample has reached, in their order, at its tilt."""
        due = [r for r in self.pending if r[0] <= sample.stamp_ns]
        self.pending = [r for r in self.pending if r[0] > sample.stamp_ns]
        for stamp_ns, distance in sorted(due):
            measured = (base_height(distance, sample.orientation, self.mount)
                        if math.isfinite(distance) else None)
            self.estimator.correct(measured, stamp_ns, distance)


def lift_per_fan_newton(orientation: Sequence[float],
                        feet: tuple[float, float]) -> dict[str, float]:
    """World-vertical force per newton of each fan: the waist fans along the body z axis,
    the foot fans pitched by the foot angles (left, right) [rad]."""
    rotation = rotation_matrix(orientation)
    waist = float(rotation[2, 2])
    lift = {contract.WAIST_FRONT_FAN: waist, contract.WAIST_REAR_FAN: waist}
    for fan, theta in zip((contract.LEFT_FOOT_FAN, contract.RIGHT_FOOT_FAN), feet):
        lift[fan] = float(rotation[2, 0]) * math.sin(theta) + waist * math.cos(theta)
    return lift


class AltitudeControl:
    """The height loop, the lift learnt in the air and the collective thrust they ask for."""

    LIFT_LEARNING_MIN_HEIGHT_M = 0.1  # below it a foot may still touch the ground

    def __init__(self, config: ControllerConfig, total_mass_kg: float):
        self.config = config
        self.total_mass_kg = total_mass_kg
        self.loop = HeightLoop(config.height_kp, config.height_ki, config.height_kd,
                               config.max_vertical_accel_m_s2, config.height_integral_limit_m_s2)
        self.lift = LiftLearner(config.lift_learning_time_s, config.fan_time_constant_s)
        self.accel_asked = 0.0  # what the loop asked for last [m/s^2]

    def reset(self) -> None:
        self.loop.reset()
        self.lift.reset()

    def flying_mass_kg(self) -> float:
        """The mass the fans carry as the robot shows it in the air: the model's over the
        lift learnt there (a robot heavier, or with weaker fans, than its model)."""
        return self.total_mass_kg / self.lift.gain

    def learn(self, lift: Mapping[str, float], commanded: Mapping[str, float],
              height: HeightEstimator, vertical_specific_force: float, dt: float) -> None:
        """Learns from one airborne sample while no foot can touch the ground; commanded:
        each fan's thrust [N] in force over the sample."""
        if height.height > self.LIFT_LEARNING_MIN_HEIGHT_M:
            lift_n = sum(lift[fan] * thrust for fan, thrust in commanded.items())
            self.lift.update(lift_n, vertical_specific_force - height.accel_bias,
                             self.total_mass_kg, dt)

    def thrust(self, height: HeightEstimator, setpoint_m: float, climb_m_s: float, dt: float,
               integrate: bool, lift: Mapping[str, float], roll_differential_n: float,
               pitch_trim_n: float) -> tuple[float, bool]:
        """(thrust per fan [N], saturated) that holds the setpoint; attitude first: the
        differences keep their room (allocation.collective_saturation)."""
        accel = self.accel_asked = self.loop.acceleration(
            setpoint_m - height.height, climb_m_s - height.climb_rate, dt, integrate=integrate)
        per_fan = collective_thrust(self.flying_mass_kg(), accel,
                                    sum(lift.values()) / len(lift)) / len(contract.FAN_NAMES)
        top = self.config.max_fan_thrust_n
        self.loop.saturated = collective_saturation(per_fan, roll_differential_n, pitch_trim_n,
                                                    top)
        return max(0.0, min(top, per_fan)), self.loop.saturated != 0
