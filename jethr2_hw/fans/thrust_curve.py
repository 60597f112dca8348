"""Thrust [N] <-> ESC pulse width [us] from a load-cell calibration table (config/fans.yaml).

The table holds measured thrust against pulse width at a reference battery voltage; it must
rise strictly in both. Interpolation is piecewise linear, so it is monotone and its inverse
is exact. Voltage compensation: a duty-cycle ESC gives thrust ~ (V u)^2, so at battery
voltage V the pulse for thrust T is the table's pulse for T (V_ref / V)^2.
"""
import bisect
import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml


@dataclass(frozen=True)
class ThrustCurve:
    pulse_us: tuple[float, ...]
    thrust_n: tuple[float, ...]
    reference_voltage_v: float

    def __post_init__(self) -> None:
        if len(self.pulse_us) != len(self.thrust_n) or len(self.pulse_us) < 2:
            raise ValueError('a calibration needs as many pulses as thrusts, at least two')
        for name, values in (('pulse_us', self.pulse_us), ('thrust_n', self.thrust_n)):
            if any(b <= a for a, b in itertools.pairwise(values)):
                raise ValueError(f'calibration {name} must rise strictly')
        if self.thrust_n[0] != 0.0:
            raise ValueError('the first calibration point must be zero thrust (the idle pulse)')

    @property
    def max_thrust_n(self) -> float:
        return self.thrust_n[-1]

    @property
    def idle_pulse_us(self) -> float:
        return self.pulse_us[0]

    def pulse_for(self, thrust_n: float, battery_voltage_v: float | None = None) -> float:
        """Pulse width for a thrust, clamped to the table (never beyond its last pulse)."""
        if battery_voltage_v:
            thrust_n *= (self.reference_voltage_v / battery_voltage_v) ** 2
        return _interpolate(self.thrust_n, self.pulse_us, thrust_n)

    def thrust_at(self, pulse_us: float, battery_voltage_v: float | None = None) -> float:
        thrust = _interpolate(self.pulse_us, self.thrust_n, pulse_us)
        if battery_voltage_v:
            thrust *= (battery_voltage_v / self.reference_voltage_v) ** 2
        return thrust


def _interpolate(xs: Sequence[float], ys: Sequence[float], x: float) -> float:
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x) - 1
    return ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])


def load_curves(path: str | Path, fan_names: Iterable[str]) -> dict[str, ThrustCurve]:
    """{fan: ThrustCurve} of config/fans.yaml; every fan must be there."""
    data = yaml.safe_load(Path(path).read_text())
    voltage = float(data['reference_voltage_v'])
    curves = {}
    for fan in fan_names:
        spec = (data.get('fans') or {}).get(fan)
        if spec is None:
            raise ValueError(f'{path}: no calibration for {fan}')
        try:
            curves[fan] = ThrustCurve(tuple(map(float, spec['pulse_us'])),
                                      tuple(map(float, spec['thrust_n'])), voltage)
        except (KeyError, ValueError) as error:
            raise ValueError(f'{path}: {fan}: {error}') from error
    return curves
