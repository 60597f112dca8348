"""The fan bridge's safety logic, free of ROS and of time sources: every call takes `now`.

- disarmed: every fan at the minimum pulse (ESC idle), nothing else;
- arming needs the latest fan command to be zero thrust and fresh;
- emergency stop: the minimum pulse at once, latched until released AND disarmed;
- no command for command_timeout: thrust ramps down at failsafe_ramp_n_per_s, then
  disarmed (commands that come back meanwhile are not followed: re-arm to fly again);
- armed: thrust follows the commands within slew_limit_n_per_s;
- no pulse ever leaves outside [pwm_min_us, pwm_max_us].
"""
import enum
import math
from collections.abc import Mapping

from jethr2_hw.fans.thrust_curve import ThrustCurve
from jethr2_msgs_py.samples import CommandError

Output = tuple[float, float]  # (thrust actually commanded [N], pulse [us])


class FanPhase(enum.Enum):
    DISARMED = 'disarmed'
    ARMED = 'armed'
    TIMEOUT_RAMP = 'timeout_ramp'
    EMERGENCY_STOP = 'emergency_stop'


class FanSafety:
    def __init__(self, curves: Mapping[str, ThrustCurve], pwm_min_us: float, pwm_max_us: float,
                 command_timeout_s: float, failsafe_ramp_n_per_s: float,
                 slew_limit_n_per_s: float):
        if not pwm_min_us < pwm_max_us:
            raise ValueError(f'pwm_min_us {pwm_min_us} must be below pwm_max_us {pwm_max_us}')
        self.curves = dict(curves)
        self.pwm_min_us, self.pwm_max_us = pwm_min_us, pwm_max_us
        self.command_timeout_s = command_timeout_s
        self.failsafe_ramp_n_per_s = failsafe_ramp_n_per_s
        self.slew_limit_n_per_s = slew_limit_n_per_s
        self.phase = FanPhase.DISARMED
        self.reason = 'not armed yet'
        self.target_n = {fan: 0.0 for fan in self.curves}
        self.output_n = {fan: 0.0 for fan in self.curves}
        self.last_command_s: float | None = None
        self.emergency_stop_active = False
        self.battery_voltage_v: float | None = None
        self._last_step_s: float | None = None

    # -- inputs ----------------------------------------------------------------------------
    def command(self, thrusts_n: Mapping[str, float], now: float) -> None:
        """Take a command {fan: N}; raises CommandError (and changes nothing) if bad."""
        for fan, thrust in thrusts_n.items():
            if fan not in self.curves:
                raise CommandError(f'unknown fan {fan!r}')
            if not math.isfinite(thrust) or thrust < 0.0:
                raise CommandError(f'{fan} thrust {thrust} N is not a thrust')
        self.target_n.update(thrusts_n)
        self.last_command_s = now

    def arm(self, enable: bool, now: float) -> tuple[bool, str]:
        if not enable:
            self._disarm('disarmed on request')
            return True, 'disarmed'
        if self.emergency_stop_active:
            return False, 'emergency stop is active'
        if self.phase == FanPhase.EMERGENCY_STOP:
            return False, 'emergency stop latched: disarm first, then arm'
        if self.phase == FanPhase.ARMED:
            return True, 'already armed'
        if self.last_command_s is None or now - self.last_command_s > self.command_timeout_s:
            return False, 'send a zero-thrust fan_commands first (none fresh)'
        if any(self.target_n.values()):
            return False, 'the latest fan_commands is not zero thrust'
        self.phase, self.reason = FanPhase.ARMED, 'armed'
        self.output_n = {fan: 0.0 for fan in self.curves}
        return True, 'armed'

    def set_emergency_stop(self, active: bool) -> None:
        self.emergency_stop_active = bool(active)
        if active:
            self.phase, self.reason = FanPhase.EMERGENCY_STOP, 'emergency stop'
            self.output_n = {fan: 0.0 for fan in self.curves}

    def device_lost(self, why: str) -> None:
        if self.phase != FanPhase.EMERGENCY_STOP:
            self._disarm(f'output device lost: {why}')

    def _disarm(self, reason: str) -> None:
        if self.phase == FanPhase.EMERGENCY_STOP and self.emergency_stop_active:
            return  # the latch holds while the stop is still pressed
        self.phase, self.reason = FanPhase.DISARMED, reason
        self.output_n = {fan: 0.0 for fan in self.curves}

    # -- output ----------------------------------------------------------------------------
    def step(self, now: float) -> dict[str, Output]:
        """{fan: (thrust actually commanded [N], pulse [us])} for this output period."""
        dt = 0.0 if self._last_step_s is None else max(0.0, now - self._last_step_s)
        self._last_step_s = now
        if self.phase == FanPhase.ARMED and (
                self.last_command_s is None or now - self.last_command_s > self.command_timeout_s):
            self.phase = FanPhase.TIMEOUT_RAMP
            self.reason = f'no fan_commands for {self.command_timeout_s} s: ramping down'
            if self.last_command_s is not None:  # the ramp runs from when the timeout expired
                dt = min(dt, now - self.last_command_s - self.command_timeout_s)
        for fan in self.curves:
            current = self.output_n[fan]
            if self.phase == FanPhase.ARMED:
                wanted = min(self.target_n[fan], self.curves[fan].max_thrust_n)
                step = self.slew_limit_n_per_s * dt
                self.output_n[fan] = current + max(-step, min(step, wanted - current))
            elif self.phase == FanPhase.TIMEOUT_RAMP:
                self.output_n[fan] = max(0.0, current - self.failsafe_ramp_n_per_s * dt)
            else:
                self.output_n[fan] = 0.0
        if self.phase == FanPhase.TIMEOUT_RAMP and not any(self.output_n.values()):
            self.phase, self.reason = FanPhase.DISARMED, 'command timeout: ramped down, disarmed'
        return {fan: self._limited(fan) for fan in self.curves}

    def idle(self) -> dict[str, Output]:
        """The minimum pulse for every fan: what disarmed, e-stopped or exiting sends."""
        return {fan: (0.0, self.pwm_min_us) for fan in self.curves}

    def _limited(self, fan: str) -> Output:
        if self.phase in (FanPhase.DISARMED, FanPhase.EMERGENCY_STOP):
            return 0.0, self.pwm_min_us
        curve = self.curves[fan]
        pulse = curve.pulse_for(self.output_n[fan], self.battery_voltage_v)
        pulse = max(self.pwm_min_us, min(self.pwm_max_us, pulse))
        return curve.thrust_at(pulse, self.battery_voltage_v), pulse
