"""Faults injected into the plant: what fails, when, for how long, how badly. No ROS.

A fault is written KIND[:TARGET][,at=S][,after=REF][,for=S][,size=X]:

    fan_out:left_foot_fan,at=2.0,after=liftoff   # the left foot fan gives nothing, for good
    fan_weak:waist_rear_fan,size=0.15            # 15 % less thrust than commanded
    imu_silent,for=0.05                          # no IMU sample for 50 ms
    range_outliers,size=0.3                      # 30 % of the readings wild

`at` counts from `after` (takeoff: the takeoff command; liftoff: the feet leaving the
ground); without `at` a campaign draws it. `for=0` (the default) is for good. FaultSchedule
holds a flight's faults and applies them where the real ones would act: on the thrust a fan
gives, the IMU's and the rangefinder's samples, the joints' drives and the CAN link's
frames. The offline loop, sim_plant and hil_plant all ask it (hil_plant in its emulators'
bytes). An unknown kind, target or field is a ValueError at once, never a silent no-op.
"""
from __future__ import annotations

import math
import random
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace

from jethr2_msgs_py import contract
from jethr2_msgs_py.samples import ImuSample

ANKLES = tuple(f'{leg}_ankle_pitch' for leg in contract.LEGS)
# kind -> (the targets it may have, or () for none; the default size; what it does)
KINDS: dict[str, tuple[tuple[str, ...], float, str]] = {
    'fan_out': (contract.FAN_NAMES, 1.0, 'the fan gives no thrust'),
    'fan_weak': (contract.FAN_NAMES, 0.15, 'the fan gives (1 - size) of its thrust'),
    'fan_stuck': (contract.FAN_NAMES, 0.0, 'the fan holds the thrust it had'),
    'imu_silent': ((), 0.0, 'no IMU sample'),
    'imu_frozen': ((), 0.0, 'the IMU repeats its last sample, newly stamped'),
    'imu_garbage': ((), 0.0, 'the IMU sends NaN and out-of-range values'),
    'imu_bias_step': ((), 0.05, 'every gyro axis reads size rad/s more'),
    'range_silent': ((), 0.0, 'no range reading'),
    'range_stuck': ((), 0.0, 'the rangefinder repeats its last reading'),
    'range_outliers': ((), 0.3, 'that share of the readings is wild (0.1-12 m)'),
    'ankle_idle': (ANKLES, 0.0, 'that ODrive axis drops to IDLE with an error: the foot goes limp'),
    'joint_stuck': (contract.JOINT_NAMES, 0.0, 'the joint holds where it is'),
    'can_silent': ((), 0.0, 'no CAN frame either way: no joint states, the joints hold'),
}
REFERENCES = ('takeoff', 'liftoff')
FIELDS = ('at', 'after', 'for', 'size')


@dataclass(frozen=True)
class Fault:
    kind: str
    target: str = ''
    at_s: float | None = None  # from the reference; None: drawn by the campaign
    after: str = 'liftoff'
    duration_s: float = 0.0  # 0: for good
    size: float = math.nan  # NaN: the kind's default

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f'unknown fault kind {self.kind!r}; one of: {", ".join(KINDS)}')
        targets = KINDS[self.kind][0]
        if targets and self.target not in targets:
            raise ValueError(f'{self.kind} needs a target, one of: {", ".join(targets)}'
                             + (f' (not {self.target!r})' if self.target else ''))
        if not targets and self.target:
            raise ValueError(f'{self.kind} takes no target (not {self.target!r})')
        if self.after not in REFERENCES:
            raise ValueError(f'after= is one of {", ".join(REFERENCES)}, not {self.after!r}')
        if self.at_s is not None and not (math.isfinite(self.at_s) and self.at_s >= 0):
            raise ValueError(f'at= must be a time >= 0 s, not {self.at_s}')
        if not (math.isfinite(self.duration_s) and self.duration_s >= 0):
            raise ValueError(f'for= must be a duration >= 0 s, not {self.duration_s}')
        if math.isnan(self.size):
            object.__setattr__(self, 'size', KINDS[self.kind][1])
        if not math.isfinite(self.size) or not 0 <= self.size <= (1 if 'fan' in self.kind or
                                                                  'outliers' in self.kind else 10):
            raise ValueError(f'size= {self.size} is out of range for {self.kind}')

    @property
    def text(self) -> str:
        parts = [self.kind + (f':{self.target}' if self.target else '')]
        if self.at_s is not None:
            parts.append(f'at={_number(self.at_s)}')
        parts.append(f'after={self.after}')
        if self.duration_s:
            parts.append(f'for={_number(self.duration_s)}')
        if self.size != KINDS[self.kind][1]:
            parts.append(f'size={_number(self.size)}')
        return ','.join(parts)


def _number(value: float) -> str:
    """Short where that reads back the same, else every digit it needs."""
    short = f'{value:g}'
    return short if float(short) == value else repr(value)


def parse_fault(text: str) -> Fault:
    """A Fault from KIND[:TARGET][,at=S][,after=REF][,for=S][,size=X]; a ValueError names
    what is wrong."""
    head, *options = [part.strip() for part in text.split(',')]
    kind, _, target = head.partition(':')
    values: dict[str, str] = {}
    for option in options:
        name, sep, value = option.partition('=')
        if not sep or name not in FIELDS:
            raise ValueError(f'{text!r}: {option!r} is not one of {", ".join(f + "=" for f in FIELDS)}')
        values[name] = value
    try:
        numbers = {name: float(values[name]) for name in ('at', 'for', 'size') if name in values}
    except ValueError:
        raise ValueError(f'{text!r}: at=, for= and size= take numbers') from None
    return Fault(kind, target, numbers.get('at'), values.get('after', 'liftoff'),
                 numbers.get('for', 0.0), numbers.get('size', math.nan))


class FaultSchedule:
    """A flight's faults on its sim clock: mark() the references as they happen, then ask
    each step what acts. Every fault needs its time (at=) by the time it is flown."""

    def __init__(self, faults: Iterable[Fault], seed: int = 0):
        self.faults = list(faults)
        for fault in self.faults:
            if fault.at_s is None:
                raise ValueError(f'{fault.text}: no at= time (a campaign draws one)')
        self.references_ns: dict[str, int] = {}
        self.started_ns: dict[int, int] = {}  # fault index -> when it began acting
        self._held: dict[tuple[int, str], object] = {}  # what a stuck or frozen fault holds
        self._random = random.Random(seed)

    def mark(self, reference: str, now_ns: int) -> None:
        self.references_ns.setdefault(reference, now_ns)

    def _active(self, kind: str, now_ns: int, target: str = '') -> list[int]:
        found = []
        for index, fault in enumerate(self.faults):
            if fault.kind != kind or (target and fault.target != target):
                continue
            reference = self.references_ns.get(fault.after)
            if reference is None:
                continue
            start = reference + round(fault.at_s * 1e9)  # type: ignore[operator]
            end = start + round(fault.duration_s * 1e9) if fault.duration_s else None
            if now_ns >= start and (end is None or now_ns < end):
                self.started_ns.setdefault(index, start)
                found.append(index)
            elif end is not None and now_ns >= end:
                self._held = {k: v for k, v in self._held.items() if k[0] != index}
        return found

    def first_onset_ns(self) -> int | None:
        """When the first fault began acting (None: none yet)."""
        return min(self.started_ns.values(), default=None)

    # -- what acts where ----------------------------------------------------------------
    def fan_thrusts(self, thrusts_n: Mapping[str, float], now_ns: int) -> dict[str, float]:
        """The thrust each fan gives for the thrust it is asked for."""
        out = dict(thrusts_n)
        for fan in out:
            for index in self._active('fan_stuck', now_ns, fan):
                out[fan] = self._hold(index, fan, out[fan])  # type: ignore[assignment]
            for index in self._active('fan_weak', now_ns, fan):
                out[fan] *= 1.0 - self.faults[index].size
            if self._active('fan_out', now_ns, fan):
                out[fan] = 0.0
        return out

    def _hold(self, index: int, key: str, value: object) -> object:
        return self._held.setdefault((index, key), value)

    def imu(self, sample: ImuSample, now_ns: int) -> ImuSample | None:
        """What the IMU sends for a sample it measured (None: nothing)."""
        if self._active('imu_silent', now_ns):
            return None
        for index in self._active('imu_frozen', now_ns):
            held = self._hold(index, 'imu', sample)
            assert isinstance(held, ImuSample)
            sample = replace(held, stamp_ns=sample.stamp_ns)
        if self._active('imu_garbage', now_ns):
            wild = 1e6 if self._random.random() < 0.5 else math.nan
            sample = replace(sample, angular_velocity=(wild, math.nan, wild),
                             linear_acceleration=(math.nan, wild, math.nan))
        for index in self._active('imu_bias_step', now_ns):
            size = self.faults[index].size
            sample = replace(sample, angular_velocity=tuple(
                w + size for w in sample.angular_velocity))
        return sample

    def range(self, distance_m: float, now_ns: int) -> float | None:
        """What the rangefinder reports for a distance (None: nothing)."""
        if self._active('range_silent', now_ns):
            return None
        for index in self._active('range_stuck', now_ns):
            distance_m = float(self._hold(index, 'range', distance_m))  # type: ignore[arg-type]
        for index in self._active('range_outliers', now_ns):
            if self._random.random() < self.faults[index].size:
                distance_m = self._random.uniform(contract.RANGE_MIN_M, contract.RANGE_MAX_M)
        return distance_m

    def limp_joints(self, now_ns: int) -> set[str]:
        """Joints whose drive has let go."""
        return {self.faults[i].target for i in self._active('ankle_idle', now_ns)}

    def held_joints(self, now_ns: int, names: Sequence[str]) -> set[str]:
        """Joints that take no new target: stuck, or cut off from the host."""
        if self._active('can_silent', now_ns):
            return set(names)
        return {self.faults[i].target for i in self._active('joint_stuck', now_ns)}

    def joint_states_flow(self, now_ns: int) -> bool:
        return not self._active('can_silent', now_ns)
