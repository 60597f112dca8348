"""The pre-flight checks: what preflight saw of the live stack in, a checklist out. No ROS:
jethr2_ops.preflight collects the observations and prints the rows.

Each check returns Rows: an item, PASS, WARN or FAIL, the value seen, and for a FAIL (and a
WARN where there is one) what to do. The limits are those of the bring-up guide
(docs/operations/preflight.md): a FAIL keeps the robot on the ground, a WARN asks for a look.
"""
from __future__ import annotations

import itertools
import math
import statistics
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY
from jethr2_msgs_py.robot_model import RobotModel
from jethr2_msgs_py.rotations import euler_from_quaternion, wrap_angle

PASS, WARN, FAIL = 'PASS', 'WARN', 'FAIL'

IMU_MIN_RATE_HZ = 245.0  # the INS550 runs at 250 Hz
IMU_GRAVITY_TOLERANCE = 0.02  # |specific force| standing, relative to g
IMU_ATTITUDE_TOLERANCE_DEG = 3.0
IMU_GYRO_BIAS_WARN_DEG_S = 0.5  # at rest; the controller holds a few tenths of a degree
IMU_GYRO_BIAS_FAIL_DEG_S = 2.0
STAMP_LAG_WARN_S = 0.05  # the host's clock against the stamps
STAMP_LAG_FAIL_S = 0.5
RANGE_MIN_RATE_HZ = 50.0  # the TFmini-S at its 100 Hz default
RANGE_TOLERANCE_M = 0.05
RANGE_MIN_STRENGTH = 100  # below it the TFmini-S's manual calls the reading unreliable
JOINT_POSTURE_TOLERANCE_DEG = 2.0
JOINT_LIMIT_MARGIN_RAD = math.radians(1.0)  # a posture may sit at a limit: encoder noise
MOTOR_PACK_MIN_V = 22.2  # 6S at 3.7 V a cell, standing: the nominal voltage
FAN_PACK_MIN_V = 46.8  # 12S at 3.9 V a cell, rested: about 60 % charge
FAN_PACK_PLAUSIBLE_V = (30.0, 52.0)  # outside: a broken divider or a channel not set as input
CAN_LOAD_WARN = 0.5
CAN_LOAD_FAIL = 0.8
ESTOP_LATENCY_S = 0.1
# every node a flight needs, each once; and those that may be beside them
STACK_NODES = ('imu_driver', 'range_driver', 'odrive_bridge', 'fan_bridge', 'tvc_controller')
TOOL_NODES = ('preflight', 'operator', 'estop', 'trial_recorder', 'hil_plant', 'takeoff_trial')
COMMAND_TOPICS = (contract.TOPIC_FAN_COMMANDS, contract.TOPIC_JOINT_COMMANDS)
COMMANDER = 'tvc_controller'  # the one node that may publish the commands


@dataclass
class Row:
    item: str
    verdict: str
    value: str
    action: str = ''

    def as_dict(self) -> dict[str, str]:
        return {'item': self.item, 'verdict': self.verdict, 'value': self.value,
                'action': self.action}


@dataclass
class ImuReading:
    stamp_ns: int  # the header's
    received_ns: int  # the host's clock when it came
    orientation: Sequence[float]
    angular_velocity: Sequence[float]
    linear_acceleration: Sequence[float]


@dataclass
class Status:
    """One diagnostic status as last seen."""

    level: str
    message: str
    values: dict[str, str]


@dataclass
class Observed:
    """What preflight saw of the stack in its window."""

    window_s: float
    imu: list[ImuReading] = field(default_factory=list)
    ranges: list[tuple[int, float]] = field(default_factory=list)  # (stamp ns, distance m)
    joint_positions: dict[str, float] = field(default_factory=dict)
    statuses: dict[str, Status] = field(default_factory=dict)  # by status name
    refusals: list[str] = field(default_factory=list)  # twins that refused to run, as they said
    fan_pack_v: list[float] = field(default_factory=list)
    nodes: list[str] = field(default_factory=list)  # names, repeated as often as found
    publishers: dict[str, list[str]] = field(default_factory=dict)  # topic -> node names
    controller_parameters: dict[str, str] | None = None
    controller_phase: str | None = None


@dataclass(frozen=True)
class Expected:
    """What the robot should show standing in its posture, from the URDF and the configs."""

    posture: str
    joint_positions: Mapping[str, float]  # rad
    joint_limits: Mapping[str, tuple[float, float]]  # rad, the bridge's (joints.yaml)
    roll_deg: float
    pitch_deg: float
    range_m: float


def sole_depth_m(urdf_text: str, foot: str = 'left_foot') -> float:
    """How far below the foot's frame its sole is [m]: the bottom of its collision box."""
    link = next(el for el in ET.fromstring(urdf_text).iter('link') if el.get('name') == foot)
    origin, box = link.find('collision/origin'), link.find('collision/geometry/box')
    if origin is None or box is None:
        raise ValueError(f'the URDF gives {foot} no collision box')
    z = float((origin.get('xyz') or '0 0 0').split()[2])
    box_height = float((box.get('size') or '0 0 0').split()[2])
    return -(z - box_height / 2)


def standing(model: RobotModel, urdf_text: str,
             joint_positions: Mapping[str, float]) -> tuple[float, float, float]:
    """(roll, pitch [deg], range reading [m]) of the robot standing with its soles flat on
    level ground in this posture: base_link turned by the inverse of the foot's turn, the
    beam of range_link from its height over the soles."""
    foot = model.link_transform('left_foot', joint_positions)
    sensor = model.link_transform(contract.RANGE_FRAME, joint_positions)
    world_from_base = np.linalg.inv(foot)  # the foot frame sits level on the floor
    world_from_base[2, 3] += sole_depth_m(urdf_text)
    world_sensor = world_from_base @ sensor
    height, beam_down = world_sensor[2, 3], -world_sensor[2, 0]
    rotation = world_from_base[:3, :3]
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, rotation[2, 0])))
    distance = height / beam_down if beam_down > 1e-6 else math.inf
    return math.degrees(roll), math.degrees(pitch), distance


def _fmt(value: float, unit: str, digits: int = 2) -> str:
    return f'{value:.{digits}f} {unit}'


def graded(item: str, value: float, text: str, warn: float, fail: float, action: str) -> Row:
    """A row for a value that is the worse the larger it is."""
    if not value <= fail:  # NaN too
        return Row(item, FAIL, text, action)
    if value > warn:
        return Row(item, WARN, text, action)
    return Row(item, PASS, text)


def stream_rate_hz(stamps_ns: Sequence[int]) -> float:
    """A sensor's rate from its stamps: one over the median step between them. A sample
    that a loaded computer's loopback dropped on its way here makes one step twice as long
    and leaves the median as it was: it is not the sensor's (the largest gap shows it)."""
    steps = [b - a for a, b in itertools.pairwise(stamps_ns) if b > a]
    return 1e9 / statistics.median(steps) if steps else math.nan


# -- IMU ------------------------------------------------------------------------------------
def check_imu(observed: Observed, expected: Expected, timeout_s: float) -> list[Row]:
    readings = observed.imu
    if len(readings) < 2:
        return [Row('IMU: data', FAIL, f'{len(readings)} samples on {contract.TOPIC_IMU}',
                    'start imu_driver; check the INS550 cable and its port (udev: /dev/ins550)')]
    stamps = [r.stamp_ns for r in readings]
    rate = stream_rate_hz(stamps)
    gap_s = max(b - a for a, b in itertools.pairwise(stamps)) * 1e-9
    rows = [Row('IMU: rate', PASS if rate >= IMU_MIN_RATE_HZ else FAIL, _fmt(rate, 'Hz', 1),
                '' if rate >= IMU_MIN_RATE_HZ else
                f'the INS550 must send at 250 Hz: set its output rate (at least '
                f'{IMU_MIN_RATE_HZ:g} Hz) and check the baud rate'),
            graded('IMU: largest gap', gap_s, _fmt(gap_s * 1e3, 'ms', 1), timeout_s / 2,
                   timeout_s, f'gaps beyond the controller\'s IMU timeout '
                   f'({timeout_s * 1e3:.0f} ms) trigger its failsafe: check the USB link and '
                   'the load of the computer')]
    accel = np.mean([r.linear_acceleration for r in readings], axis=0)
    g_error = abs(float(np.linalg.norm(accel)) / GRAVITY - 1.0)
    rows.append(graded('IMU: |g| standing', g_error,
                       f'{np.linalg.norm(accel):.3f} m/s^2 ({100 * g_error:.1f} % off)',
                       IMU_GRAVITY_TOLERANCE / 2, IMU_GRAVITY_TOLERANCE,
                       'the accelerometer is off scale or moving: keep the robot still; '
                       'recalibrate the INS550'))
    roll, pitch = (math.degrees(_mean_angle(readings, axis)) for axis in (0, 1))
    off = max(abs(math.degrees(wrap_angle(math.radians(roll - expected.roll_deg)))),
              abs(pitch - expected.pitch_deg))
    rows.append(graded(
        'IMU: standing attitude', off,
        f'roll {roll:.1f} deg, pitch {pitch:.1f} deg (posture {expected.posture}: '
        f'{expected.roll_deg:.1f}, {expected.pitch_deg:.1f})',
        IMU_ATTITUDE_TOLERANCE_DEG / 2, IMU_ATTITUDE_TOLERANCE_DEG,
        'the IMU is tilted on its mount or the robot is not standing level in its posture: '
        'check the INS550 plate and the floor'))
    gyro = np.degrees(np.mean([r.angular_velocity for r in readings], axis=0))
    bias = float(np.max(np.abs(gyro)))
    rows.append(graded('IMU: gyro bias', bias,
                       'x {:.2f}, y {:.2f}, z {:.2f} deg/s'.format(*gyro),
                       IMU_GYRO_BIAS_WARN_DEG_S, IMU_GYRO_BIAS_FAIL_DEG_S,
                       'the robot moved, or the gyro needs its bias calibration'))
    lag = statistics.median((r.received_ns - r.stamp_ns) * 1e-9 for r in readings)
    rows.append(graded('IMU: stamps against the host clock', abs(lag),
                       _fmt(lag * 1e3, 'ms', 1), STAMP_LAG_WARN_S, STAMP_LAG_FAIL_S,
                       "imu_driver's time_source or time_offset is wrong for this clock"))
    return rows


# -- rangefinder ----------------------------------------------------------------------------
def check_range(observed: Observed, expected: Expected) -> list[Row]:
    readings = observed.ranges
    if len(readings) < 2:
        return [Row('range: data', FAIL, f'{len(readings)} readings on {contract.TOPIC_RANGE}',
                    'start range_driver; check the TFmini-S cable and its port '
                    '(udev: /dev/tfmini)')]
    rate = stream_rate_hz([stamp for stamp, _ in readings])
    distances = [d for _, d in readings if math.isfinite(d)]
    rows = [Row('range: rate', PASS if rate >= RANGE_MIN_RATE_HZ else FAIL, _fmt(rate, 'Hz', 1),
                '' if rate >= RANGE_MIN_RATE_HZ else 'the TFmini-S must run at 100 Hz')]
    if not distances:
        rows.append(Row('range: standing height', FAIL, 'no finite reading',
                        'nothing under the sensor within its range: clean the lens, check '
                        'the mount points down'))
    else:
        distance = statistics.median(distances)
        off = abs(distance - expected.range_m)
        rows.append(graded('range: standing height', off,
                           f'{distance:.3f} m (URDF: {expected.range_m:.3f} m)',
                           RANGE_TOLERANCE_M / 2, RANGE_TOLERANCE_M,
                           'the rangefinder is not where the URDF has it, or the floor under '
                           'it is not clear'))
    status = observed.statuses.get('range_driver: TFmini-S')
    strength = _number(status.values.get('strength')) if status else math.nan
    rows.append(Row('range: signal strength',
                    PASS if strength >= RANGE_MIN_STRENGTH else WARN,
                    'not reported' if math.isnan(strength) else f'{strength:.0f}',
                    '' if strength >= RANGE_MIN_STRENGTH else
                    'a weak return: a dark or shiny floor, or a dirty lens'))
    return rows


def _number(text: Any) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


# -- ODrive ---------------------------------------------------------------------------------
def check_odrive(observed: Observed, expected: Expected) -> list[Row]:
    rows = []
    voltages = []
    for joint in contract.JOINT_NAMES:
        status = observed.statuses.get(f'odrive_bridge: {joint}')
        if status is None:
            rows.append(Row(f'ODrive {joint}', FAIL, 'no report from odrive_bridge',
                            'start odrive_bridge; check the CAN wiring and the termination'))
            continue
        rows.append(_axis_row(joint, status, observed, expected))
        voltage = _number(status.values.get('bus_voltage_v'))
        if math.isfinite(voltage):
            voltages.append(voltage)
    if voltages:
        low = min(voltages)
        rows.append(Row('ODrive: motor pack', PASS if low >= MOTOR_PACK_MIN_V else FAIL,
                        _fmt(low, 'V', 1) + ' (lowest bus voltage)',
                        '' if low >= MOTOR_PACK_MIN_V else
                        f'charge the 6S motor pack (at least {MOTOR_PACK_MIN_V:g} V)'))
    else:
        rows.append(Row('ODrive: motor pack', FAIL, 'no bus voltage reported',
                        'the ODrives answer no Get_Bus_Voltage_Current: check their power'))
    bus = observed.statuses.get('odrive_bridge: bus')
    if bus is None:
        rows.append(Row('CAN bus', FAIL, 'no report', 'start odrive_bridge'))
        return rows
    load = _number(bus.values.get('bus_load_worst_pct')) / 100
    errors = sum(_number(bus.values.get(k)) or 0 for k in
                 ('malformed_frames', 'invalid_frames', 'send_failures'))
    rows.append(graded('CAN bus load', load, f'{100 * load:.0f} % (worst-case stuffing)',
                       CAN_LOAD_WARN, CAN_LOAD_FAIL, 'lower the joint_states and Iq rates'))
    rows.append(Row('CAN error frames', PASS if errors == 0 else WARN,
                    f'{errors:.0f} malformed, invalid or failed',
                    '' if errors == 0 else 'check termination (120 Ohm at both ends) and the '
                    'baud rate'))
    if bus.level == 'ERROR':
        rows.append(Row('odrive_bridge', FAIL, bus.message,
                        'see the bring-up guide: the bridge does not command the axes'))
    return rows


def _axis_row(joint: str, status: Status, observed: Observed, expected: Expected) -> Row:
    item = f'ODrive {joint}'
    state = status.values.get('state', 'unknown')
    errors = status.values.get('errors', 'none')
    if status.level == 'ERROR':
        return Row(item, FAIL, f'{state}: {status.message}',
                   'read the error by name in the ODrive docs, fix its cause, then clear '
                   'it (odrive_bridge enable clears errors)')
    position = observed.joint_positions.get(joint, _number(status.values.get('position_rad')))
    if not math.isfinite(position):
        return Row(item, FAIL, f'{state}: no position', 'the encoder is not read: check it')
    low, high = expected.joint_limits[joint]
    degrees = math.degrees(position)
    if not low - JOINT_LIMIT_MARGIN_RAD <= position <= high + JOINT_LIMIT_MARGIN_RAD:
        return Row(item, FAIL, f'{degrees:.1f} deg, outside the joint limits '
                   f'[{math.degrees(low):.0f}, {math.degrees(high):.0f}] deg',
                   'the encoder is off (slipped, or the homing is wrong): re-home the axis '
                   'and check zero_offset_turns in joints.yaml')
    off = abs(degrees - math.degrees(expected.joint_positions[joint]))
    value = f'{state}, {degrees:.1f} deg ({off:.1f} off posture {expected.posture}), errors {errors}'
    if off > JOINT_POSTURE_TOLERANCE_DEG:
        return Row(item, FAIL, value, f'bring the joint to posture {expected.posture} '
                   '(odrive_bridge enable holds it there)')
    if state != 'CLOSED_LOOP_CONTROL':
        return Row(item, WARN, value, 'not holding: call odrive_bridge enable before arming')
    return Row(item, PASS, value)


# -- fans -----------------------------------------------------------------------------------
def check_fans(observed: Observed) -> list[Row]:
    status = observed.statuses.get('fan_bridge')
    if status is None:
        return [Row('Maestro', FAIL, 'no report from fan_bridge',
                    'start fan_bridge; check the Maestro cable (udev: /dev/maestro)')]
    device_errors = status.values.get('device_errors', 'none')
    rows = [Row('Maestro', FAIL if status.level == 'ERROR' or device_errors != 'none' else PASS,
                f'{status.message}; device errors: {device_errors}',
                '' if status.level != 'ERROR' and device_errors == 'none' else
                'the Maestro reported errors or the link is down: check its serial settings '
                '(docs/operations/bring-up.md)')]
    phase = status.values.get('phase', 'unknown')
    rows.append(Row('fans disarmed', PASS if phase == 'disarmed' else FAIL, phase,
                    '' if phase == 'disarmed' else 'disarm the fans before the checks'))
    if not observed.fan_pack_v:
        rows.append(Row('fan pack', WARN, f'nothing on {contract.TOPIC_FAN_BATTERY}',
                        'measure the pack by hand (at least '
                        f'{FAN_PACK_MIN_V:g} V); fan_bridge battery_channel reads it'))
        return rows
    voltage = statistics.median(observed.fan_pack_v)
    low, high = FAN_PACK_PLAUSIBLE_V
    if not low <= voltage <= high:
        rows.append(Row('fan pack', FAIL, _fmt(voltage, 'V', 1) + ', not a 12S pack',
                        'check the divider and that the Maestro channel is set as an input'))
    elif voltage < FAN_PACK_MIN_V:
        rows.append(Row('fan pack', FAIL, _fmt(voltage, 'V', 1) + ' (low)',
                        f'charge the 12S fan pack (at least {FAN_PACK_MIN_V:g} V)'))
    else:
        rows.append(Row('fan pack', PASS, _fmt(voltage, 'V', 1)))
    return rows


# -- the e-stop path ------------------------------------------------------------------------
ESTOP_NOT_ASKED = ('not tested: --estop-test runs it, with the robot on its stand or its '
                   'tether (the e-stop also puts every ODrive axis in Estop: the legs go limp)')


def check_estop(latencies_s: Mapping[str, float | None], released: Mapping[str, bool],
                skipped: str = '', asked: bool = True) -> list[Row]:
    """latencies_s: {node: seconds until it reported the e-stop latched, None: never};
    released: {node: whether it left the e-stop when released}; skipped: why it was not
    tried although asked."""
    if not asked:
        return [Row('e-stop path', WARN, ESTOP_NOT_ASKED, 'press the e-stop by hand and see '
                    'the fans stop, or run preflight --estop-test')]
    if skipped:
        return [Row('e-stop path', FAIL, skipped, 'release or disarm first, then run again')]
    rows = []
    for node, latency in latencies_s.items():
        if latency is None:
            rows.append(Row(f'e-stop: {node}', FAIL, 'never reported it',
                            f'{node} does not hear {contract.TOPIC_EMERGENCY_STOP}: is it '
                            'running, on this domain?'))
            continue
        text = _fmt(latency * 1e3, 'ms', 0)
        if not released.get(node, False):
            rows.append(Row(f'e-stop: {node}', FAIL, text + ', not released again',
                            f'{node} stayed in its e-stop: see its log'))
        elif latency > ESTOP_LATENCY_S:
            rows.append(Row(f'e-stop: {node}', FAIL, text,
                            f'latched after more than {ESTOP_LATENCY_S * 1e3:.0f} ms: a '
                            'loaded computer or link'))
        else:
            rows.append(Row(f'e-stop: {node}', PASS, text + ', released again'))
    return rows


# -- the domain -----------------------------------------------------------------------------
def check_domain(observed: Observed) -> list[Row]:
    rows = []
    counts = {name: observed.nodes.count(name) for name in set(observed.nodes)}
    for name in STACK_NODES:
        count = counts.get(name, 0)
        if count == 1:
            rows.append(Row(f'node {name}', PASS, 'running'))
        elif count == 0:
            rows.append(Row(f'node {name}', FAIL, 'not found', f'start {name}'))
        else:
            said = [r for r in observed.refusals if r.startswith(name)]
            rows.append(Row(f'node {name}', FAIL, f'{count} of them in the domain'
                            + (f' ({said[0]})' if said else ''),
                            f'stop every {name} but one: two would fight over the devices'))
    unknown = sorted(set(observed.nodes) - set(STACK_NODES) - set(TOOL_NODES))
    if unknown:
        rows.append(Row('other nodes', WARN, ', '.join(unknown),
                        'nodes the stack does not know: make sure they command nothing'))
    for topic in COMMAND_TOPICS:
        others = sorted(n for n in observed.publishers.get(topic, []) if n != COMMANDER)
        rows.append(Row(f'publishers on {topic}', FAIL if others else PASS,
                        ', '.join(observed.publishers.get(topic, [])) or 'none',
                        f'only {COMMANDER} may publish {topic}: stop '
                        f'{", ".join(others)}' if others else ''))
    return rows


# -- the controller's parameters ------------------------------------------------------------
def load_params_file(path: str, node: str = COMMANDER) -> dict[str, Any]:
    """The ros__parameters of node (or of /**) in a ROS 2 params file."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    values: dict[str, Any] = {}
    for key in ('/**', '**', node, f'/{node}'):
        entry = data.get(key)
        if isinstance(entry, Mapping):
            values.update(entry.get('ros__parameters') or {})
    return values


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b or a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def check_parameters(running: Mapping[str, str] | None, wanted: Mapping[str, Any]) -> list[Row]:
    """running: controller/parameters' values (text); wanted: every parameter's value the
    params file gives or its default."""
    if running is None:
        return [Row('controller parameters', FAIL, 'controller/parameters not heard',
                    'start tvc_controller')]
    differences = []
    for name, value in wanted.items():
        if name not in running:
            differences.append(f'{name}: not a parameter of the running controller')
            continue
        seen = yaml.safe_load(running[name]) if running[name] != '' else ''
        if not _same(seen, value):
            differences.append(f'{name}: {running[name]} running, {value!r} in the file')
    if differences:
        return [Row('controller parameters', FAIL, '; '.join(differences),
                    'restart tvc_controller with the params file, or fix the file')]
    return [Row('controller parameters', PASS, f'{len(wanted)} as the file has them')]


# -- the mounting-sign test -----------------------------------------------------------------
SIGN_TEST_MIN_DEG = 5.0  # a tip smaller than this is not an answer


@dataclass(frozen=True)
class Tip:
    """One step of the sign test: the robot tipped as asked, what REP-103 says it reads."""

    item: str
    prompt: str
    axis: int  # 0 roll, 1 pitch
    sign: int  # of the angle and of the rate about that axis
    gravity_axis: int  # the specific force's axis that then changes (x nose down, y left down)
    gravity_sign: int  # and its sign: the accelerometer reads up, so it falls on the lowered side


TIPS = (Tip('sign test: nose down', 'Tip the robot NOSE DOWN by about 10-20 deg and hold it',
            1, +1, 0, -1),
        Tip('sign test: left side down', 'Tip the robot LEFT SIDE DOWN by about 10-20 deg and '
            'hold it', 0, -1, 1, -1))


def _mean_angle(readings: Sequence[ImuReading], axis: int) -> float:
    """The mean Euler angle [rad] taken on the circle: a roll about 180 deg does not wrap."""
    angles = [euler_from_quaternion(r.orientation)[axis] for r in readings]
    return math.atan2(statistics.fmean(map(math.sin, angles)),
                      statistics.fmean(map(math.cos, angles)))


def check_tip(tip: Tip, before: Sequence[ImuReading], during: Sequence[ImuReading],
              after: Sequence[ImuReading]) -> Row:
    """before: standing; during: while being tipped; after: held tipped. REP-103: FLU body,
    a nose-down tip is a positive pitch (about +y), left side down a negative roll (about
    +x); the specific force (pointing up, against gravity) then leans back, or right."""
    if not before or not after:
        return Row(tip.item, FAIL, f'no IMU data ({len(before)} samples before the tip, '
                   f'{len(after)} held after it)', 'is imu_driver running?')
    change = math.degrees(wrap_angle(_mean_angle(after, tip.axis) - _mean_angle(before, tip.axis)))
    rate = sum(r.angular_velocity[tip.axis] for r in during) if during else 0.0
    gravity = (statistics.fmean(r.linear_acceleration[tip.gravity_axis] for r in after)
               - statistics.fmean(r.linear_acceleration[tip.gravity_axis] for r in before))
    text = (f'angle {change:+.1f} deg, rate sum {rate:+.2f}, '
            f'specific force {gravity:+.2f} m/s^2 on {"xyz"[tip.gravity_axis]}')
    if abs(change) < SIGN_TEST_MIN_DEG:
        return Row(tip.item, FAIL, text, f'tip the robot further (more than {SIGN_TEST_MIN_DEG:g} '
                   'deg), or the IMU does not feel it')
    signs = (math.copysign(1, change) == tip.sign,
             math.copysign(1, rate) == tip.sign if during else True,
             math.copysign(1, gravity) == tip.gravity_sign)
    if all(signs):
        return Row(tip.item, PASS, text)
    wrong = [name for name, ok in zip(('attitude', 'gyro', 'accelerometer'), signs) if not ok]
    return Row(tip.item, FAIL, text + f'; wrong sign: {", ".join(wrong)}',
               'the IMU is mounted turned (upside down or swapped axes) or its driver '
               'converts wrongly: fix the mount to REP-103 (x forward, y left, z up)')


def summary(rows: Iterable[Row]) -> tuple[int, int, int]:
    verdicts = [row.verdict for row in rows]
    return verdicts.count(PASS), verdicts.count(WARN), verdicts.count(FAIL)
