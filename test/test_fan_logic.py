"""Fan bridge logic without ROS: Maestro golden bytes, the backend's error register, thrust
curves and the safety rules (with a property test over any sequence of commands, times and
e-stops). The node and the Maestro emulator: test_fan_bridge.py."""
import contextlib
import itertools
import math

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from jethr2_hw.fans import maestro
from jethr2_hw.fans.safety import FanPhase, FanSafety
from jethr2_hw.fans.thrust_curve import ThrustCurve, load_curves
from jethr2_msgs_py import contract, resources
from jethr2_msgs_py.samples import CommandError

CURVES = load_curves(resources.config_path('fans.yaml'), contract.FAN_NAMES)
FANS = contract.FAN_NAMES


@pytest.mark.parametrize('pulse, expected', [(1500, '84 00 70 2e'), (1000, '84 00 20 1f'),
                                             (2000, '84 00 40 3e')])
def test_golden_set_target(pulse, expected):
    assert maestro.set_target(0, pulse).hex(' ') == expected


def test_pololu_and_multiple_target_forms():
    assert maestro.set_target(3, 1000, 'pololu').hex(' ') == 'aa 0c 04 03 20 1f'
    assert maestro.set_multiple_targets(1, [1000, 2000]).hex(' ') == '9f 02 01 20 1f 40 3e'
    with pytest.raises(ValueError):
        maestro.set_target(24, 1500)


def test_get_errors_and_error_names():
    assert maestro.get_errors().hex(' ') == 'a1'
    assert maestro.get_errors('pololu').hex(' ') == 'aa 0c 21'
    assert maestro.error_names(maestro.SERIAL_TIMEOUT) == ['serial timeout']
    assert maestro.error_names(0x0011) == ['serial signal error', 'serial protocol error']
    assert maestro.error_names(0x8000) == ['0x8000']


class Wire:
    """What a backend writes, and a device's answers fed back as the link would."""

    def __init__(self):
        self.sent = b''

    def write(self, data):
        self.sent += data
        return True


def test_backend_counts_the_errors_the_device_reports():
    wire = Wire()
    backend = maestro.MaestroBackend(wire, {FANS[0]: 2}, 'pololu', 12)
    assert backend.poll() and wire.sent == bytes.fromhex('aa 0c 21')
    backend.feed(bytes([maestro.SERIAL_TIMEOUT]))  # a reply may come in pieces
    assert backend.faults() == {}
    backend.feed(b'\x00' + bytes([0x01, 0x00]))  # the rest, and two bytes nobody asked for
    assert backend.faults() == {'serial timeout': 1} and backend.unexpected_bytes == 2
    backend.poll()
    backend.feed(b'\x20')
    backend.reset()  # replugged: the half reply is dropped
    backend.poll()
    backend.feed(bytes([0x10, 0x00]))
    assert backend.faults() == {'serial timeout': 1, 'serial protocol error': 1}


def test_thrust_curve_is_monotone_and_inverts():
    curve = CURVES[contract.LEFT_FOOT_FAN]
    pulses = [curve.pulse_for(t) for t in range(0, 51)]
    assert all(b >= a for a, b in itertools.pairwise(pulses))
    for thrust in (0.5, 12.0, 33.3, curve.max_thrust_n):
        assert curve.thrust_at(curve.pulse_for(thrust)) == pytest.approx(thrust)
    assert curve.pulse_for(500.0) == curve.pulse_us[-1]  # clamped to the table
    # at 44 V the same thrust needs more throttle than at the 48 V reference
    assert curve.pulse_for(20.0, 44.0) == curve.pulse_for(20.0 * (48 / 44) ** 2)
    with pytest.raises(ValueError, match='rise strictly'):
        ThrustCurve((1000, 1500, 1400), (0, 10, 20), 48.0)


def safety(**overrides):
    values = dict(pwm_min_us=1000.0, pwm_max_us=2000.0, command_timeout_s=0.2,
                  failsafe_ramp_n_per_s=40.0, slew_limit_n_per_s=200.0)
    values.update(overrides)
    return FanSafety(CURVES, **values)


def zero():
    return {fan: 0.0 for fan in FANS}


def test_arming_interlock():
    s = safety()
    assert s.arm(True, 0.0) == (False, 'send a zero-thrust fan_commands first (none fresh)')
    s.command({**zero(), contract.LEFT_FOOT_FAN: 5.0}, 0.0)
    assert s.arm(True, 0.0) == (False, 'the latest fan_commands is not zero thrust')
    s.command(zero(), 0.1)
    assert s.arm(True, 0.5) == (False, 'send a zero-thrust fan_commands first (none fresh)')
    s.command(zero(), 0.5)
    assert s.arm(True, 0.5) == (True, 'armed')


def test_disarmed_sends_the_minimum_pulse_whatever_is_commanded():
    s = safety()
    s.command({fan: 40.0 for fan in FANS}, 0.0)
    assert s.step(0.0) == s.idle() and s.step(0.1) == s.idle()


def test_slew_limit_and_clamps():
    s = safety(slew_limit_n_per_s=100.0)
    s.command(zero(), 0.0)
    s.arm(True, 0.0)
    s.step(0.0)
    s.command({fan: 80.0 for fan in FANS}, 0.0)  # beyond every fan's maximum
    thrust, _ = s.step(0.1)[contract.WAIST_FRONT_FAN]
    assert thrust == pytest.approx(10.0)
    for k in range(2, 12):
        s.command({fan: 80.0 for fan in FANS}, 0.1 * k)
        out = s.step(0.1 * k)
    for fan, (thrust, pulse) in out.items():
        assert pulse == pytest.approx(2000.0) and thrust == pytest.approx(CURVES[fan].max_thrust_n)


def test_bad_commands_change_nothing():
    s = safety()
    for bad in ({contract.LEFT_FOOT_FAN: -1.0}, {contract.LEFT_FOOT_FAN: math.nan},
                {'tail_fan': 1.0}):
        with pytest.raises(CommandError):
            s.command(bad, 0.0)
    assert s.last_command_s is None


def test_timeout_ramps_down_then_disarms():
    s = safety(failsafe_ramp_n_per_s=40.0)
    s.command(zero(), 0.0)
    s.arm(True, 0.0)
    for k in range(40):  # 0.4 s to 30 N
        s.command({fan: 30.0 for fan in FANS}, 0.01 * k)
        s.step(0.01 * k)
    start = s.output_n[contract.WAIST_REAR_FAN]
    s.step(0.39 + 0.25)  # 0.25 s of silence: past the 0.2 s timeout
    assert s.phase == FanPhase.TIMEOUT_RAMP
    timed_out = 0.39 + 0.2  # the ramp runs from here
    assert s.output_n[contract.WAIST_REAR_FAN] == pytest.approx(start - 40.0 * (0.64 - timed_out))
    s.step(0.74)
    assert s.output_n[contract.WAIST_REAR_FAN] == pytest.approx(start - 40.0 * (0.74 - timed_out))
    s.command({fan: 30.0 for fan in FANS}, 0.8)  # back too late: not followed
    s.step(0.81)
    assert s.output_n[contract.WAIST_REAR_FAN] == pytest.approx(start - 40.0 * (0.81 - timed_out))
    s.step(2.0)
    assert s.phase == FanPhase.DISARMED and s.step(2.1) == s.idle()


def test_emergency_stop_latches_until_released_and_disarmed():
    s = safety()
    s.command(zero(), 0.0)
    s.arm(True, 0.0)
    s.command({fan: 20.0 for fan in FANS}, 0.05)
    s.step(0.05)
    s.set_emergency_stop(True)
    assert s.step(0.06) == s.idle()
    s.set_emergency_stop(False)
    s.command(zero(), 0.07)
    assert s.arm(True, 0.07) == (False, 'emergency stop latched: disarm first, then arm')
    assert s.step(0.08) == s.idle()
    s.arm(False, 0.09)
    assert s.arm(True, 0.09) == (True, 'armed')


EVENTS = st.lists(st.one_of(
    st.tuples(st.just('command'), st.lists(st.one_of(st.floats(-10, 80), st.just(math.nan)),
                                           min_size=4, max_size=4)),
    st.tuples(st.just('wait'), st.floats(0.0, 0.5)),
    st.tuples(st.just('estop'), st.booleans()),
    st.tuples(st.just('arm'), st.booleans()),
), max_size=60)


@settings(max_examples=400, deadline=None)
@given(EVENTS)
def test_property_pulses_stay_in_limits_and_never_rise_while_estop_latched(events):
    s = safety()
    now, latched, previous = 0.0, False, None
    for kind, value in events:
        if kind == 'command':
            with contextlib.suppress(CommandError):
                s.command(dict(zip(FANS, value)), now)
        elif kind == 'wait':
            now += value
        elif kind == 'estop':
            s.set_emergency_stop(value)
            latched = latched or value
        else:
            s.arm(value, now)
            if not value and not s.emergency_stop_active:
                latched = False
        out = s.step(now)
        for fan, (thrust, pulse) in out.items():
            assert 1000.0 <= pulse <= 2000.0
            assert thrust >= 0.0
            if latched:
                assert pulse == 1000.0
                if previous is not None:
                    assert pulse <= previous[fan][1]
        previous = out


# -- through the emulator ---------------------------------------------------------------------


# -- every rule pinned down: exact answers, reasons and boundaries --------------------------
def test_load_curves_reads_every_fan_exactly(tmp_path):
    curves = load_curves(resources.config_path('fans.yaml'), FANS)  # in the test: mutable
    data = yaml.safe_load(resources.config_path('fans.yaml').read_text())
    for fan in FANS:
        assert curves[fan].pulse_us == tuple(float(p) for p in data['fans'][fan]['pulse_us'])
        assert curves[fan].thrust_n == tuple(float(t) for t in data['fans'][fan]['thrust_n'])
        assert curves[fan].reference_voltage_v == 48.0
    path = tmp_path / 'fans.yaml'
    path.write_text('reference_voltage_v: 48\nfans: {}\n')
    with pytest.raises(ValueError) as error:
        load_curves(path, FANS[:1])
    assert str(error.value) == f'{path}: no calibration for {FANS[0]}'
    path.write_text(f'reference_voltage_v: 48\nfans:\n  {FANS[0]}: {{pulse_us: [1000, 2000]}}\n')
    with pytest.raises(ValueError) as error:
        load_curves(path, FANS[:1])
    assert str(error.value) == f"{path}: {FANS[0]}: 'thrust_n'"
    path.write_text(f'reference_voltage_v: 48\nfans:\n  {FANS[0]}: '
                    '{pulse_us: [1000, 2000], thrust_n: [0, 5]}\n')
    assert load_curves(path, FANS[:1])[FANS[0]].thrust_n == (0.0, 5.0)


@pytest.mark.parametrize('pulses, thrusts, message', [
    ((1000,), (0,), 'a calibration needs as many pulses as thrusts, at least two'),
    ((1000, 2000), (0, 5, 9), 'a calibration needs as many pulses as thrusts, at least two'),
    ((1000, 1000, 2000), (0, 5, 9), 'calibration pulse_us must rise strictly'),
    ((1000, 1500, 2000), (0, 5, 5), 'calibration thrust_n must rise strictly'),
    ((1000, 2000), (1, 5), 'the first calibration point must be zero thrust (the idle pulse)'),
])
def test_bad_calibrations_are_refused_with_the_reason(pulses, thrusts, message):
    with pytest.raises(ValueError) as error:
        ThrustCurve(pulses, thrusts, 48.0)
    assert str(error.value) == message


def test_the_smallest_calibration_and_its_ends():
    curve = ThrustCurve((1000.0, 2000.0), (0.0, 10.0), 48.0)  # two points are enough
    assert curve.idle_pulse_us == 1000.0 and curve.max_thrust_n == 10.0
    assert curve.thrust_at(900.0) == 0.0 and curve.thrust_at(2100.0) == 10.0
    three = ThrustCurve((1000.0, 1400.0, 2000.0), (0.0, 2.0, 10.0), 48.0)
    assert three.thrust_at(1700.0) == pytest.approx(6.0)  # between the last two points
    assert three.pulse_for(6.0) == pytest.approx(1700.0)
    assert three.thrust_at(1400.0) == 2.0 and three.pulse_for(2.0) == 1400.0


def test_voltage_compensation_both_ways():
    curve = CURVES[contract.LEFT_FOOT_FAN]
    pulse = curve.pulse_for(20.0)
    assert curve.thrust_at(pulse, 48.0) == pytest.approx(20.0)
    assert curve.thrust_at(pulse, 44.0) == pytest.approx(20.0 * (44 / 48) ** 2)
    assert curve.thrust_at(curve.pulse_for(20.0, 44.0), 44.0) == pytest.approx(20.0)


def test_a_new_safety_is_disarmed_idle_and_uncompensated():
    s = safety()
    assert s.phase == FanPhase.DISARMED and s.reason == 'not armed yet'
    assert s.target_n == zero() and s.output_n == zero()
    assert s.emergency_stop_active is False and s.battery_voltage_v is None
    with pytest.raises(ValueError) as error:
        safety(pwm_min_us=1500.0, pwm_max_us=1500.0)
    assert str(error.value) == 'pwm_min_us 1500.0 must be below pwm_max_us 1500.0'


def test_arm_answers_and_reasons():
    s = safety()
    s.command(zero(), 0.0)
    s.set_emergency_stop(True)
    assert s.emergency_stop_active is True and s.reason == 'emergency stop'
    assert s.arm(True, 0.0) == (False, 'emergency stop is active')
    assert s.phase == FanPhase.EMERGENCY_STOP
    assert s.arm(False, 0.0) == (True, 'disarmed')  # answered, but the latch holds
    assert s.phase == FanPhase.EMERGENCY_STOP and s.reason == 'emergency stop'
    s.set_emergency_stop(False)
    assert s.emergency_stop_active is False
    assert s.arm(False, 0.0) == (True, 'disarmed')
    assert s.phase == FanPhase.DISARMED and s.reason == 'disarmed on request'
    assert s.arm(True, 0.0) == (True, 'armed') and s.reason == 'armed'
    assert s.arm(True, 0.0) == (True, 'already armed')
    assert s.phase == FanPhase.ARMED


def test_the_first_step_after_arming_does_not_jump():
    s = safety(slew_limit_n_per_s=100.0)
    s.command(zero(), 0.0)
    s.arm(True, 0.0)
    s.command({fan: 30.0 for fan in FANS}, 0.0)
    first = s.step(0.0)
    assert s.output_n == zero()
    assert all(pulse == CURVES[fan].idle_pulse_us for fan, (_, pulse) in first.items())


def test_the_timeout_starts_after_exactly_command_timeout():
    s = safety(command_timeout_s=0.2)
    s.command(zero(), 0.0)
    s.arm(True, 0.0)
    s.step(0.0)
    s.command({fan: 10.0 for fan in FANS}, 0.0)
    s.step(0.2)
    assert s.phase == FanPhase.ARMED  # 0.2 s of silence is not yet beyond 0.2 s
    s.step(0.2001)
    assert s.phase == FanPhase.TIMEOUT_RAMP
    assert s.reason == 'no fan_commands for 0.2 s: ramping down'
    s.step(1.0)
    assert s.phase == FanPhase.DISARMED and s.reason == 'command timeout: ramped down, disarmed'
    assert s.output_n == zero() and all(type(v) is float for v in s.output_n.values())


def test_armed_pulses_are_the_compensated_curve_within_the_limits():
    s = safety(slew_limit_n_per_s=1e6)
    s.battery_voltage_v = 44.0
    s.command(zero(), 0.0)
    s.arm(True, 0.0)
    s.step(0.0)
    s.command({fan: 20.0 for fan in FANS}, 0.01)
    for fan, (thrust, pulse) in s.step(0.01).items():
        assert pulse == pytest.approx(CURVES[fan].pulse_for(20.0, 44.0))
        assert thrust == pytest.approx(20.0)
    narrow = safety(slew_limit_n_per_s=1e6, pwm_max_us=1500.0)
    narrow.command(zero(), 0.0)
    narrow.arm(True, 0.0)
    narrow.step(0.0)
    narrow.command({fan: 40.0 for fan in FANS}, 0.01)
    for fan, (thrust, pulse) in narrow.step(0.01).items():
        assert pulse == 1500.0 and thrust == pytest.approx(CURVES[fan].thrust_at(1500.0))


def test_a_lost_device_disarms_but_keeps_an_emergency_stop():
    s = safety()
    s.command(zero(), 0.0)
    s.arm(True, 0.0)
    s.device_lost('unplugged')
    assert s.phase == FanPhase.DISARMED and s.reason == 'output device lost: unplugged'
    s.set_emergency_stop(True)
    s.device_lost('unplugged again')
    assert s.phase == FanPhase.EMERGENCY_STOP and s.reason == 'emergency stop'


def test_command_errors_say_why():
    s = safety()
    with pytest.raises(CommandError) as error:
        s.command({'tail_fan': 1.0}, 0.0)
    assert str(error.value) == "unknown fan 'tail_fan'"
    with pytest.raises(CommandError) as error:
        s.command({FANS[0]: -1.0}, 0.0)
    assert str(error.value) == f'{FANS[0]} thrust -1.0 N is not a thrust'
    s.command({FANS[0]: 0.0}, 0.0)  # zero is a thrust
    assert s.last_command_s == 0.0


def test_arming_takes_a_command_exactly_command_timeout_old():
    s = safety(command_timeout_s=0.25)
    s.command(zero(), 1.0)
    assert s.arm(True, 1.25) == (True, 'armed')
