"""The paper's thrust-vector attitude law: PD (with an optional I term) on body pitch and
yaw, allocated to the pitch angles of the two feet.

Signs (REP-103, derived in jethr2_control.model): a foot pitched by theta tilts its thrust
f towards +x, giving a pitch torque (p_fz - z_c) f sin(theta) about the CoM. The feet are
below the CoM (p_fz < z_c), so a positive (nose-down) body pitch is corrected by a
positive common foot pitch. The yaw torque is (L_f / 2) f (sin(theta_R) - sin(theta_L)),
so a positive (counter-clockwise) yaw error is corrected by theta_L > theta_R:

    theta_common = PD_pitch(pitch - pitch_setpoint)      theta_L = theta_common + delta
    delta        = PD_yaw(yaw - yaw_setpoint)            theta_R = theta_common - delta
"""
import math
from collections.abc import Sequence
from dataclasses import dataclass

from jethr2_control.config import ControllerConfig
from jethr2_msgs_py.rotations import wrap_angle


class LowPass:
    """First-order low-pass filter with cut-off cutoff_hz (0 = pass-through)."""

    def __init__(self, cutoff_hz: float):
        self.cutoff_hz = cutoff_hz
        self.value: float | None = None

    def reset(self) -> None:
        self.value = None

    def update(self, x: float, dt: float) -> float:
        if self.value is None or self.cutoff_hz <= 0.0:
            self.value = x
        else:
            self.value += (1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * dt)) * (x - self.value)
        return self.value


class Pid:
    """PID with the derivative taken from a measured rate (no derivative kick) and a
    clamped integral (anti-windup)."""

    def __init__(self, kp: float, ki: float, kd: float, integral_limit: float):
        self.kp, self.ki, self.kd = kp, ki, kd
        self.integral_limit = integral_limit
        self.integral = 0.0
        self.terms = (0.0, 0.0, 0.0)  # the last update's P, I and D contributions

    def reset(self) -> None:
        self.integral = 0.0
        self.terms = (0.0, 0.0, 0.0)

    def update(self, error: float, rate: float, dt: float) -> float:
        if self.ki > 0.0 and dt > 0.0:
            limit = self.integral_limit / self.ki
            self.integral = max(-limit, min(limit, self.integral + error * dt))
        self.terms = (self.kp * error, self.ki * self.integral, self.kd * rate)
        return sum(self.terms)


@dataclass
class FootPitch:
    left: float  # rad, foot pitch in base_link
    right: float
    common: float
    differential: float


def clamp(value: float, low: float, high: float) -> float:
    return max(low, min(high, value))


class TvcAttitudeLaw:
    """Body attitude -> foot pitch angles."""

    def __init__(self, pitch_gains: tuple[float, float, float],
                 yaw_gains: tuple[float, float, float], integral_limit: float,
                 max_common: float, max_differential: float, foot_range: tuple[float, float],
                 rate_filter_hz: float = 0.0):
        self.pitch = Pid(*pitch_gains, integral_limit)
        self.yaw = Pid(*yaw_gains, integral_limit)
        # The D terms see the body rate through a low-pass: unfiltered, the ankles' own
        # reaction torque on the body closes a fast loop that chatters the feet.
        self.pitch_rate = LowPass(rate_filter_hz)
        self.yaw_rate = LowPass(rate_filter_hz)
        self.max_common = max_common
        self.max_differential = max_differential
        self.foot_range = foot_range
        # the last update's common and differential pitch beyond their limits
        self.saturated = (False, False)

    def reset(self) -> None:
        for part in (self.pitch, self.yaw, self.pitch_rate, self.yaw_rate):
            part.reset()
        self.saturated = (False, False)

    def update(self, pitch_error: float, pitch_rate: float, yaw_error: float, yaw_rate: float,
               dt: float, pitch_enabled: bool = True, yaw_enabled: bool = True,
               common_feedforward: float = 0.0) -> FootPitch:
        """common_feedforward [rad]: common foot pitch known to be needed (a trim), added
        to the pitch law's before its limit."""
        pitch_rate = self.pitch_rate.update(pitch_rate, dt)
        yaw_rate = self.yaw_rate.update(yaw_rate, dt)
        common = wanted_common = 0.0
        if pitch_enabled:
            wanted_common = self.pitch.update(pitch_error, pitch_rate, dt) + common_feedforward
            common = clamp(wanted_common, -self.max_common, self.max_common)
        differential = wanted_differential = 0.0
        if yaw_enabled:
            wanted_differential = self.yaw.update(wrap_angle(yaw_error), yaw_rate, dt)
            differential = clamp(wanted_differential, -self.max_differential,
                                 self.max_differential)
        self.saturated = (common != wanted_common, differential != wanted_differential)
        low, high = self.foot_range
        return FootPitch(
            left=clamp(common + differential, low, high),
            right=clamp(common - differential, low, high),
            common=common, differential=differential)


class RollLaw:
    """Body roll -> thrust difference of the foot fans (they sit at +-L_f/2 in y).

    More thrust on the left foot fan rolls the body positively (left side up), so a
    positive roll error asks for a negative difference. The difference is in newtons,
    (left - right) / 2, so that the roll torque is L_f times it."""

    def __init__(self, gains: tuple[float, float, float], integral_limit_n: float,
                 max_differential_n: float, rate_filter_hz: float = 0.0, lead_s: float = 0.0):
        self.pid = Pid(*gains, integral_limit_n)
        self.rate = LowPass(rate_filter_hz)
        self.max_differential_n = max_differential_n
        self.lead_s = lead_s
        self.saturated = False  # the last update asked for more than max_differential_n
        self._last_pid: float | None = None

    def reset(self) -> None:
        self.pid.reset()
        self.rate.reset()
        self.saturated = False
        self._last_pid = None

    def update(self, roll_error: float, roll_rate: float, dt: float) -> float:
        """The difference [N]. With lead_s, the PID's output plus lead_s times its rate of
        change: the fans spool up with a lag, and the thrust they give trails what is asked
        by about their time constant; the lead asks ahead by that much."""
        rate = self.rate.update(roll_rate, dt)
        wanted = pid = self.pid.update(roll_error, rate, dt)
        if self.lead_s and self._last_pid is not None and dt > 0.0:
            wanted += self.lead_s * (pid - self._last_pid) / dt
        self._last_pid = pid
        self.saturated = abs(wanted) > self.max_differential_n
        return -clamp(wanted, -self.max_differential_n, self.max_differential_n)

    @property
    def terms(self) -> tuple[float, float, float]:
        """The last update's P, I and D contributions to the difference [N]."""
        p, i, d = self.pid.terms
        return -p, -i, -d


def attitude_laws(config: ControllerConfig, max_differential_foot_pitch_deg: float,
                  foot_range: tuple[float, float],
                  roll_lead_s: float) -> tuple[TvcAttitudeLaw, RollLaw]:
    """The feet's pitch-and-yaw law and the foot fans' roll law of these parameters (the
    mission gives the differential limit and the roll lead)."""
    cfg, rad = config, math.radians
    feet = TvcAttitudeLaw(
        (cfg.pitch_kp, cfg.pitch_ki, cfg.pitch_kd), (cfg.yaw_kp, cfg.yaw_ki, cfg.yaw_kd),
        rad(cfg.integral_limit_deg), rad(cfg.max_common_foot_pitch_deg),
        rad(max_differential_foot_pitch_deg), foot_range, cfg.rate_filter_hz)
    roll = RollLaw((cfg.roll_kp, cfg.roll_ki, cfg.roll_kd), cfg.max_roll_differential_n,
                   cfg.max_roll_differential_n, cfg.rate_filter_hz, roll_lead_s)
    return feet, roll


def euler_rates(roll: float, pitch: float,
                body_rate: Sequence[float]) -> tuple[float, float, float]:
    """(roll rate, pitch rate, yaw rate) in rad/s from body angular velocity (ZYX Euler
    kinematics)."""
    wx, wy, wz = body_rate
    cr, sr = math.cos(roll), math.sin(roll)
    cp = max(math.cos(pitch), 1e-3)
    sp = math.sin(pitch)
    return wx + sp * (sr * wy + cr * wz) / cp, cr * wy - sr * wz, (sr * wy + cr * wz) / cp
