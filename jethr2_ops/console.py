"""What the operator console shows, from what the stack last said. No ROS, no terminal:
jethr2_ops.operator fills a Readings from the topics, and shows the lines made here.
"""
from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

from jethr2_msgs_py import contract

LINKS = ('IMU', 'range', 'joint states', 'fan states')
STALE_S = 0.5  # a link older than this is shown as stale
WARNINGS_KEPT = 6
ANSWERS_KEPT = 3


@dataclass
class Readings:
    """The newest of everything the console shows; times on the monotonic clock [s]."""

    status: dict[str, str] = field(default_factory=dict)  # controller/status's values
    fan_thrusts_n: dict[str, float] = field(default_factory=dict)
    fan_pack_v: float = math.nan
    motor_pack_v: float = math.nan
    can_load_pct: float = math.nan
    heard_s: dict[str, float] = field(default_factory=dict)  # link -> when it last spoke
    estop: bool = False  # as this console last sent it
    # the stack's answers to this console's commands, newest last
    answers: deque[str] = field(default_factory=lambda: deque(maxlen=ANSWERS_KEPT))
    # {source: its warning}, the newest last: ten axes in one fault take one line each
    warnings: dict[str, str] = field(default_factory=dict)

    def answer(self, text: str) -> None:
        if not self.answers or self.answers[-1] != text:
            self.answers.append(text)

    def warn(self, source: str, text: str) -> None:
        self.warnings.pop(source, None)
        self.warnings[source] = text

    def clear(self, source: str) -> None:
        self.warnings.pop(source, None)


def _number(values: Mapping[str, str], key: str) -> float:
    try:
        return float(values[key])
    except (KeyError, ValueError):
        return math.nan


def _fmt(value: float, spec: str, unit: str) -> str:
    return '--' if math.isnan(value) else f'{value:{spec}} {unit}'


def lines(readings: Readings, now_s: float) -> list[str]:
    """The console's text, a line each."""
    status = readings.status
    phase = status.get('phase', 'no controller/status')
    banner = 'E-STOP LATCHED (r: release)' if readings.estop else ''
    out = [f'phase     {phase.upper():16} {banner}',
           f'failsafe  {status.get("failsafe_reason") or "none"}']
    for axis in ('roll', 'pitch', 'yaw'):
        out.append(f'{axis:9} {_fmt(_number(status, f"{axis}_deg"), "+7.2f", "deg")}   '
                   f'setpoint {_fmt(_number(status, f"{axis}_setpoint_deg"), "+7.2f", "deg")}')
    out.append(f'height    {_fmt(_number(status, "height_estimate_m"), "+6.3f", "m")}   '
               f'climb {_fmt(_number(status, "climb_rate_estimate_m_s"), "+6.2f", "m/s")}   '
               f'setpoint {_fmt(_number(status, "height_setpoint_m"), "6.2f", "m")}')
    out.append('fans      ' + '  '.join(
        f'{fan.replace("_fan", "")} {_fmt(readings.fan_thrusts_n.get(fan, math.nan), "5.1f", "N")}'
        for fan in contract.FAN_NAMES))
    out.append(f'batteries fan pack {_fmt(readings.fan_pack_v, ".1f", "V")}   '
               f'motor pack {_fmt(readings.motor_pack_v, ".1f", "V")}   '
               f'CAN load {_fmt(readings.can_load_pct, ".0f", "%")}')
    ages = []
    for link in LINKS:
        heard = readings.heard_s.get(link)
        age = math.nan if heard is None else now_s - heard
        ages.append(f'{link} ' + ('never' if heard is None else
                                  f'{age:.2f} s' + (' STALE' if age > STALE_S else '')))
    out.append('links     ' + '   '.join(ages))
    out.append('keys      space e-stop  a arm  t takeoff  l land  d disarm  r release  q quit')
    out.append('answers:')
    out += [f'  {a}' for a in readings.answers] or ['  none yet']
    out.append('last warnings:')
    shown = list(readings.warnings.items())[-WARNINGS_KEPT:]
    out += [f'  {source}: {text}' for source, text in shown] or ['  none']
    return out
