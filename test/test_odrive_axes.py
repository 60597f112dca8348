"""AxisBook, the bridge's knowledge of its axes, fed with CAN frames as data: no ROS, no bus."""
import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jethr2_hw.odrive import cansimple as cs
from jethr2_hw.odrive.axes import AxisBook
from jethr2_hw.odrive.cansimple import AxisState, Cmd
from jethr2_hw.odrive.joints import JointAxis

KNEE = JointAxis('left_knee', 3, 50.0, -1, 2.0, (-1.9, 1.9), 16384, 0.0551)
ANKLE = JointAxis('left_ankle_pitch', 4, 9 * 50 / 28, 1, 0.0, (-2.2, 1.0), 16384, 0.0827)
TIMEOUT_S = 0.3


@pytest.fixture
def book():
    return AxisBook({'left_knee': KNEE, 'left_ankle_pitch': ANKLE}, '0.5.6', TIMEOUT_S)


def feed(book, frame, now):
    arbitration, data, remote = frame
    return book.receive(arbitration, data, now, remote=remote)


def heartbeat(axis, state, now, book, axis_error=0, motor_flag=False):
    return feed(book, cs.encode_heartbeat(axis.node_id, cs.Heartbeat(
        axis_error, state, motor_error_flag=motor_flag)), now)


def test_an_axis_is_stale_until_heard_and_after_the_timeout(book):
    assert book.live(0.0) == [] and not book.all_heard()
    heartbeat(KNEE, AxisState.IDLE, 1.0, book)
    assert book.live(1.0 + TIMEOUT_S - 1e-6) == ['left_knee']
    assert book.live(1.0 + TIMEOUT_S + 0.01) == []
    assert book.report('left_knee', 2.0)[:2] == ('ERROR', 'stale: no heartbeat')


def test_the_056_estimates_read_zero_until_closed_loop_so_the_count_is_used(book):
    heartbeat(KNEE, AxisState.IDLE, 0.0, book)
    assert book.needs_encoder_count(0.0) == ['left_knee']
    feed(book, cs.encode_encoder_estimates(KNEE.node_id, 0.0, 0.0), 0.0)  # the trap: ignored
    assert book.joint_sample(0.0) == ([], [], [], [], None)  # no estimate yet: no time either
    feed(book, cs.encode_encoder_count(KNEE.node_id, 3 * 16384, 0), 0.01)  # 3 motor turns
    names, positions, _, efforts, _ = book.joint_sample(0.01)
    assert names == ['left_knee'] and efforts == []
    assert positions[0] == pytest.approx(KNEE.to_joint_angle(3.0))
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.02, book)
    feed(book, cs.encode_encoder_estimates(KNEE.node_id, 4.0, 1.0), 0.02)
    assert book.needs_encoder_count(0.02) == []
    _, positions, velocities, _, newest = book.joint_sample(0.02)
    assert positions[0] == pytest.approx(KNEE.to_joint_angle(4.0)) and newest == 0.02
    assert velocities[0] == pytest.approx(KNEE.to_joint_velocity(1.0))


def test_an_error_flag_asks_for_the_errors_and_they_come_by_name(book):
    requests = heartbeat(KNEE, AxisState.IDLE, 0.0, book, motor_flag=True)
    assert requests == [cs.get_request(KNEE.node_id, Cmd.GET_MOTOR_ERROR),
                        cs.get_request(KNEE.node_id, Cmd.GET_ENCODER_ERROR)]
    assert book.urgent
    book.urgent = False
    feed(book, cs.encode_motor_error(KNEE.node_id, 0x20000), 0.01)
    assert book.urgent
    level, message, values = book.report('left_knee', 0.02)
    assert level == 'ERROR' and message == 'motor:MOTOR_THERMISTOR_OVER_TEMP'
    assert values['errors'] == message and values['state'] == 'IDLE'
    heartbeat(KNEE, AxisState.IDLE, 0.03, book)  # cleared: no flag, no axis error
    assert book.report('left_knee', 0.03)[:2] == ('OK', 'IDLE')


def test_commanded_only_while_enabled_heard_and_in_closed_loop(book):
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.0, book)
    assert not book.setpoint('left_knee', 1.0, 0.0)  # not enabled
    book.set_enabled(['left_knee'], True)
    assert book.setpoint('left_knee', 1.0, 0.0) and book.commanded('left_knee', 0.1)
    assert not book.commanded('left_knee', 0.5)  # stale: held back, still enabled
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.6, book)
    assert book.commanded('left_knee', 0.6)  # heard again
    heartbeat(KNEE, AxisState.IDLE, 0.7, book, axis_error=0x800)  # the watchdog dropped it
    assert not book.commanded('left_knee', 0.7)
    assert book.failure('left_knee', book.live(0.7)) == 'WATCHDOG_TIMER_EXPIRED'
    assert book.failure('left_ankle_pitch', book.live(0.7)) == 'stale'


def test_a_setpoint_the_axis_holds_is_not_sent_again_until_the_keepalive(book):
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.0, book)
    book.set_enabled(['left_knee'], True)
    assert book.setpoint('left_knee', 1.5, 0.0)
    assert not book.setpoint('left_knee', 1.5, 0.004)  # held already
    assert book.keepalive(0.04, 0.05) == ([], [])  # counted from when it was sent
    assert book.keepalive(0.06, 0.05) == ([], [('left_knee', 1.5)])
    assert book.setpoint('left_knee', 1.25, 0.07)  # a new one goes at once
    assert book.hold_position('left_knee', 0.08) is None  # enable: the ODrive holds its place
    assert book.setpoint('left_knee', 1.25, 0.09)  # no longer what the axis holds


def test_keepalive_repeats_setpoints_and_tells_stale_changes_once(book):
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.0, book)
    book.set_enabled(['left_knee'], True)
    book.setpoint('left_knee', 1.5, 0.0)
    assert book.keepalive(0.03, 0.05) == ([], [])
    assert book.keepalive(0.06, 0.05) == ([], [('left_knee', 1.5)])
    assert book.keepalive(0.07, 0.05) == ([], [])  # sent again at 0.06
    assert book.keepalive(0.4, 0.05) == ([('left_knee', True)], [])
    assert book.keepalive(0.45, 0.05) == ([], [])
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.5, book)
    assert book.keepalive(0.5, 0.05) == ([('left_knee', False)], [('left_knee', 1.5)])


def test_effort_from_a_fresh_iq_and_nan_without_one(book):
    for axis in (KNEE, ANKLE):
        heartbeat(axis, AxisState.CLOSED_LOOP_CONTROL, 0.0, book)
        feed(book, cs.encode_encoder_estimates(axis.node_id, 0.0, 0.0), 0.0)
    feed(book, cs.encode_iq(KNEE.node_id, 2.5, 2.0), 0.0)
    names, _, _, efforts, _ = book.joint_sample(0.1, iq_age_limit_s=0.3)
    effort = dict(zip(names, efforts))
    assert effort['left_knee'] == pytest.approx(-1 * 2.0 * 0.0551 * 50.0)  # measured, not set
    assert math.isnan(effort['left_ankle_pitch'])
    _, _, _, efforts, _ = book.joint_sample(0.25, iq_age_limit_s=0.2)  # too old now
    assert all(math.isnan(e) for e in efforts)


def test_foreign_frames_are_ignored_and_traffic_is_counted(book):
    arbitration, data, _ = cs.encode_heartbeat(KNEE.node_id, cs.Heartbeat(0, AxisState.IDLE))
    assert book.receive(arbitration, data, 0.0, extended=True) == []
    assert book.receive(cs.arbitration_id(40, Cmd.HEARTBEAT), data, 0.0) == []  # no such axis
    assert book.live(0.0) == []
    book.receive(arbitration, data, 0.0)
    book.count_frame(8, 0.25)
    book.count_frame(0, 0.5)
    assert book.traffic(0.5, window_s=1.0) == {8: 4.0, 0: 2.0}  # 2 + 1 frames in 0.5 s
    assert book.traffic(1.0, window_s=1.0) == {8: 2.0, 0: 1.0}  # a window ends: new counts
    assert book.traffic(1.5, window_s=1.0) == {}


def test_054_effort_is_nan_not_a_setpoint():
    book = AxisBook({'left_knee': KNEE}, '0.5.4', TIMEOUT_S)
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.0, book)
    feed(book, cs.encode_encoder_estimates(KNEE.node_id, 0.0, 0.0), 0.0)
    feed(book, cs.encode_iq(KNEE.node_id, 0.0, 2.5), 0.0)  # (Id setpoint, Iq setpoint)
    _, _, _, efforts, _ = book.joint_sample(0.1, iq_age_limit_s=0.3)
    assert math.isnan(efforts[0])


def test_unknown_states_and_error_bits_are_reported_by_number(book):
    heartbeat(KNEE, 13, 0.0, book)  # ENCODER_HALL_PHASE_CALIBRATION, 0.5.4-0.5.6
    assert book.report('left_knee', 0.0)[2]['state'] == 'ENCODER_HALL_PHASE_CALIBRATION'
    heartbeat(KNEE, 200, 0.1, book, axis_error=0x40, motor_flag=True)
    feed(book, cs.encode_motor_error(KNEE.node_id, 1 << 36 | 0x8), 0.11)
    level, message, values = book.report('left_knee', 0.12)
    assert values['state'] == '200 (unknown)' and level == 'ERROR'
    assert message == 'MOTOR_FAILED, motor:DRV_FAULT, motor:bit 36'
    assert book.failure('left_knee', book.live(0.12)) == message
    heartbeat(ANKLE, 77, 0.12, book)
    assert book.failure('left_ankle_pitch', book.live(0.12)) == 'state 77 (unknown)'


def test_a_controller_error_of_056_is_asked_for_and_named(book):
    requests = feed(book, cs.encode_heartbeat(KNEE.node_id, cs.Heartbeat(
        0x200, AxisState.IDLE, controller_error_flag=True)), 0.0)
    assert cs.get_request(KNEE.node_id, Cmd.GET_CONTROLLER_ERROR) in requests
    feed(book, cs.encode_u32_reply(KNEE.node_id, Cmd.GET_CONTROLLER_ERROR, 0x80), 0.01)
    assert 'controller:SPINOUT_DETECTED' in book.report('left_knee', 0.02)[1]


def test_non_finite_estimates_are_refused_and_counted(book):
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.0, book)
    feed(book, cs.encode_encoder_estimates(KNEE.node_id, 1.0, 0.0), 0.0)
    feed(book, cs.encode_encoder_estimates(KNEE.node_id, math.nan, math.inf), 0.01)
    _, positions, _, _, _ = book.joint_sample(0.02)
    assert positions == [pytest.approx(KNEE.to_joint_angle(1.0))]
    assert book.invalid_frames == 1


CAN_FRAMES = st.tuples(
    st.one_of(st.integers(0, 0x7FF), st.builds(lambda n, c: n << 5 | c, st.sampled_from(
        [KNEE.node_id, ANKLE.node_id]), st.sampled_from([int(c) for c in Cmd]))),
    st.binary(max_size=8), st.booleans(), st.booleans(), st.booleans())


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(cs.FIRMWARES), st.lists(CAN_FRAMES, max_size=60))
def test_property_no_frame_on_the_bus_breaks_the_book(firmware, frames):
    """Any id, length, bytes, flags and order, duplicates included: nothing raises, and
    each axis's state is what its last well-formed heartbeat said."""
    book = AxisBook({'left_knee': KNEE, 'left_ankle_pitch': ANKLE}, firmware, TIMEOUT_S)
    expected = {}
    for k, (arbitration, data, extended, remote, error) in enumerate(frames * 2):
        now = 0.001 * k
        for request in book.receive(arbitration, data, now, extended, remote, error):
            assert request[2] and cs.split_id(request[0])[0] in (KNEE.node_id, ANKLE.node_id)
        node, cmd = cs.split_id(arbitration)
        if (cmd == Cmd.HEARTBEAT and len(data) >= 5 and not (extended or remote or error)
                and node in (KNEE.node_id, ANKLE.node_id)):
            expected[node] = data[4]
        for name in ('left_knee', 'left_ankle_pitch'):
            book.report(name, now)
            book.failure(name, book.live(now))
        book.keepalive(now, 0.05)
        _names, positions, velocities, _efforts, _ = book.joint_sample(now, 0.3)
        assert all(math.isfinite(v) for v in positions + velocities)
    for axis in (KNEE, ANKLE):
        status = book.status[axis.name]
        assert (status.heartbeat.state if status.heartbeat else None) == expected.get(axis.node_id)


# -- every rule pinned down: exact reports, counters and boundaries --------------------------
def exact_book(timeout_s=0.25, firmware='0.5.6'):
    return AxisBook({'left_knee': KNEE, 'left_ankle_pitch': ANKLE}, firmware, timeout_s)


def test_a_new_book_knows_nothing_and_says_so():
    book = exact_book()
    assert book.urgent is False and book.foreign_frames == 0 and book.invalid_frames == 0
    assert not book.in_closed_loop('left_knee')
    assert book.report('left_knee', 1.0) == ('ERROR', 'stale: no heartbeat', {
        'node_id': 3, 'state': 'unknown', 'errors': 'none', 'heartbeat_age_s': 'never',
        'commanded': False})


def test_report_of_a_healthy_and_of_a_failing_axis_exactly():
    book = exact_book()
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 1.0, book)
    feed(book, cs.encode_encoder_estimates(KNEE.node_id, 2.0, 0.0), 1.0)
    book.set_enabled(['left_knee'], True)
    assert book.report('left_knee', 1.125) == ('OK', 'CLOSED_LOOP_CONTROL', {
        'node_id': 3, 'state': 'CLOSED_LOOP_CONTROL', 'errors': 'none',
        'heartbeat_age_s': '0.125', 'commanded': True,
        'position_rad': f'{KNEE.to_joint_angle(2.0):.4f}'})
    heartbeat(KNEE, AxisState.IDLE, 1.2, book, axis_error=0x40 | 0x800, motor_flag=True)
    level, message, values = book.report('left_knee', 1.2)
    assert (level, message) == ('ERROR', 'MOTOR_FAILED, WATCHDOG_TIMER_EXPIRED')
    assert values['errors'] == message and values['commanded'] is False


def test_counters_count_each_bad_frame_once():
    book = exact_book()
    for node in (20, 21):
        book.receive(node << 5 | Cmd.HEARTBEAT, bytes(8), 0.0)
    assert book.foreign_frames == 2
    short = [(Cmd.HEARTBEAT, bytes(4)), (Cmd.GET_ENCODER_ESTIMATES, bytes(7)),
             (Cmd.GET_ENCODER_ERROR, bytes(3)), (Cmd.GET_CONTROLLER_ERROR, bytes(2)),
             (Cmd.GET_IQ, bytes(4)), (Cmd.GET_MOTOR_ERROR, bytes(7)),
             (Cmd.GET_ENCODER_COUNT, bytes(5))]
    for cmd, data in short:
        book.receive(KNEE.node_id << 5 | cmd, data, 0.0)
    assert book.invalid_frames == len(short)
    feed(book, cs.encode_encoder_estimates(KNEE.node_id, math.inf, 0.0), 0.0)
    feed(book, cs.encode_iq(KNEE.node_id, 0.0, math.nan), 0.0)
    assert book.invalid_frames == len(short) + 2
    # a command another host sends to the axis, and a reply no one asked for: not invalid
    feed(book, cs.set_input_pos(KNEE.node_id, 1.0), 0.0)
    feed(book, cs.encode_bus_voltage_current(KNEE.node_id, 24.0, 1.0), 0.0)
    assert book.invalid_frames == len(short) + 2
    assert book.status['left_knee'].controller_error == 0


def test_the_shortest_frames_each_kind_accepts():
    book = exact_book()
    assert feed(book, (cs.arbitration_id(KNEE.node_id, Cmd.HEARTBEAT),
                       struct.pack('<IB', 0, AxisState.IDLE), False), 0.0) == []
    assert book.status['left_knee'].heartbeat.state == AxisState.IDLE
    feed(book, cs.encode_u32_reply(KNEE.node_id, Cmd.GET_ENCODER_ERROR, 0x4), 0.0)
    assert book.status['left_knee'].encoder_error == 0x4 and book.invalid_frames == 0


def test_error_requests_and_their_resets():
    book = exact_book()
    hb = cs.Heartbeat(0, AxisState.CLOSED_LOOP_CONTROL, controller_error_flag=True)
    assert feed(book, cs.encode_heartbeat(KNEE.node_id, hb), 0.0) == [
        cs.get_request(KNEE.node_id, Cmd.GET_CONTROLLER_ERROR)]
    hb = cs.Heartbeat(0x200, AxisState.IDLE)  # CONTROLLER_FAILED, no flag
    assert cs.get_request(KNEE.node_id, Cmd.GET_CONTROLLER_ERROR) in feed(
        book, cs.encode_heartbeat(KNEE.node_id, hb), 0.1)
    feed(book, cs.encode_u32_reply(KNEE.node_id, Cmd.GET_CONTROLLER_ERROR, 0x1), 0.11)
    assert book.status['left_knee'].controller_error == 0x1
    heartbeat(KNEE, AxisState.IDLE, 0.2, book)  # clean again
    assert book.status['left_knee'].errors() == []
    old = exact_book(firmware='0.5.5')
    hb = cs.Heartbeat(0x200, AxisState.IDLE)
    assert feed(old, cs.encode_heartbeat(KNEE.node_id, hb, '0.5.5'), 0.0) == [
        cs.get_request(KNEE.node_id, Cmd.GET_MOTOR_ERROR, '0.5.5'),
        cs.get_request(KNEE.node_id, Cmd.GET_ENCODER_ERROR, '0.5.5')]


def test_urgency_is_kept_until_reported():
    book = exact_book()
    heartbeat(KNEE, AxisState.IDLE, 0.0, book, axis_error=0x40, motor_flag=True)
    assert book.urgent is True
    feed(book, cs.encode_motor_error(KNEE.node_id, 0), 0.01)  # no change: still urgent
    assert book.urgent is True
    book.urgent = False
    feed(book, cs.encode_motor_error(KNEE.node_id, 0x8), 0.02)
    assert book.urgent is True


def test_enabled_survives_other_states_but_not_idle():
    book = exact_book()
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.0, book)
    book.set_enabled(['left_knee'], True)
    heartbeat(KNEE, AxisState.ENCODER_OFFSET_CALIBRATION, 0.01, book)
    assert book.status['left_knee'].enabled is True
    heartbeat(KNEE, AxisState.IDLE, 0.02, book)
    assert book.status['left_knee'].enabled is False


def test_staleness_estimates_and_iq_at_exactly_their_limits():
    book = exact_book(timeout_s=0.25)
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 1.0, book)
    heartbeat(ANKLE, AxisState.CLOSED_LOOP_CONTROL, 1.0, book)
    assert not book.stale('left_knee', 1.25) and book.stale('left_knee', 1.2500001)
    feed(book, cs.encode_encoder_estimates(ANKLE.node_id, 1.0, 0.5), 1.0)  # knee: none
    feed(book, cs.encode_iq(ANKLE.node_id, 0.0, 2.0), 1.0)
    names, _positions, velocities, efforts, newest = book.joint_sample(1.25, iq_age_limit_s=0.25)
    assert names == ['left_ankle_pitch'] and newest == 1.0
    assert efforts == [pytest.approx(ANKLE.joint_torque_from_iq(2.0))]  # exactly 0.25 s old
    assert velocities == [pytest.approx(ANKLE.to_joint_velocity(0.5))]
    assert book.joint_sample(1.2500001)[0] == []
    _, _, _, efforts, _ = book.joint_sample(1.2, iq_age_limit_s=0.125)
    assert math.isnan(efforts[0])


def test_the_encoder_count_reads_still():
    book = exact_book()
    heartbeat(KNEE, AxisState.IDLE, 0.0, book)
    feed(book, cs.encode_encoder_count(KNEE.node_id, 16384, 0), 0.0)
    _, positions, velocities, _, _ = book.joint_sample(0.0)
    assert positions == [pytest.approx(KNEE.to_joint_angle(1.0))] and velocities == [0.0]


def test_hold_and_keepalive_at_exactly_the_period():
    book = exact_book()
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 1.0, book)
    book.set_enabled(['left_knee'], True)
    assert book.keepalive(1.0, 0.125) == ([], [])  # enabled, no setpoint yet: nothing due
    assert book.hold_position('left_knee', 1.0) is None  # no estimate yet
    feed(book, cs.encode_encoder_estimates(KNEE.node_id, 3.0, 0.0), 1.0)
    assert book.hold_position('left_knee', 1.0) == 3.0
    assert book.status['left_knee'].setpoint_turns == 3.0
    assert book.keepalive(1.125, 0.125) == ([], [])
    assert book.keepalive(1.1250001, 0.125) == ([], [('left_knee', 3.0)])
    book.urgent = False
    assert book.keepalive(1.5, 0.125)[0] == [('left_knee', True)] and book.urgent is True


def test_traffic_rate_over_its_window():
    book = exact_book()
    book.count_frame(8, 1.0)
    for _ in range(3):
        book.receive(KNEE.node_id << 5 | Cmd.GET_ENCODER_ESTIMATES, bytes(8), 1.5)
    assert book.traffic(2.0, 10.0) == {8: 4.0}  # 4 frames in the 1 s since the first
    assert book.traffic(3.0, 1.0) == {8: 2.0}  # the same 4 in 2 s; the window renews
    assert book.traffic(3.5, 1.0) == {}
    assert exact_book().traffic(5.0, 1.0) == {}


def test_in_closed_loop_means_the_state_and_no_error():
    book = exact_book()
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.0, book)
    assert book.in_closed_loop('left_knee') is True
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.01, book, axis_error=0x800)
    assert book.in_closed_loop('left_knee') is False
    heartbeat(KNEE, AxisState.IDLE, 0.02, book)
    assert book.in_closed_loop('left_knee') is False


def test_heartbeats_are_read_for_the_book_s_firmware_and_urgent_only_on_change():
    old = exact_book(firmware='0.5.5')
    # bytes 5 and 6 mean nothing before 0.5.6: no flag, so no error request
    assert old.receive(KNEE.node_id << 5 | Cmd.HEARTBEAT, bytes([0, 0, 0, 0, 1, 1, 1, 0]),
                       0.0) == []
    book = exact_book()
    heartbeat(KNEE, AxisState.IDLE, 0.0, book)
    book.urgent = False
    heartbeat(KNEE, AxisState.IDLE, 0.1, book)  # nothing changed
    assert book.urgent is False
    heartbeat(KNEE, AxisState.CLOSED_LOOP_CONTROL, 0.2, book)
    assert book.urgent is True


@given(st.floats(-50.0, 50.0), st.floats(-100.0, 100.0))
def test_the_motor_side_of_a_joint_velocity_and_torque_inverts_the_joint_side(rad_s, torque):
    for joint in (KNEE, ANKLE):  # both directions
        assert joint.to_joint_velocity(joint.to_motor_velocity(rad_s)) == pytest.approx(
            rad_s, abs=1e-9)
        assert joint.joint_torque_from_iq(joint.iq_for_joint_torque(torque)) == pytest.approx(
            torque, abs=1e-9)
    unknown = JointAxis('left_knee', 3, 50.0, -1, 2.0, (-1.9, 1.9), 16384, None)
    assert unknown.iq_for_joint_torque(torque) == 0.0
