"""CAN Simple 0.5.x codec: golden vectors, scaling and clamping, firmware differences,
error names, the joint mapping of config/joints.yaml and the bus-load arithmetic."""
import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from jethr2_hw.odrive import cansimple as cs
from jethr2_hw.odrive.joints import JointAxis, load_joint_axes
from jethr2_msgs_py import contract, resources


def test_golden_set_input_pos():
    arbitration, data, rtr = cs.set_input_pos(3, 1.25, 0.5, -0.1)
    assert arbitration == 0x06C and not rtr
    assert data == bytes.fromhex('0000a03ff4019cff')


def test_feed_forwards_clamp_instead_of_wrapping():
    _, data, _ = cs.set_input_pos(0, 0.0, 40.0, -40.0)  # 40000 would wrap to -25536
    assert struct.unpack('<fhh', data)[1:] == (32767, -32768)


# built in the test, not at collection: a mutation test must see the encoders run
@pytest.mark.parametrize('frame, expected_id, expected_data', [
    (lambda: cs.set_axis_requested_state(5, cs.AxisState.CLOSED_LOOP_CONTROL), 5 << 5 | 0x07,
     struct.pack('<i', 8)),
    (lambda: cs.set_axis_requested_state(5, -1), 5 << 5 | 0x07, struct.pack('<i', -1)),
    (lambda: cs.set_controller_modes(1, cs.ControlMode.POSITION, cs.InputMode.PASSTHROUGH),
     0x2B, struct.pack('<ii', 3, 1)),
    (lambda: cs.set_controller_modes(1, -2, 7), 0x2B, struct.pack('<ii', -2, 7)),
    (lambda: cs.set_input_vel(2, 1.5, 0.25), 0x4D, struct.pack('<ff', 1.5, 0.25)),
    (lambda: cs.set_input_torque(2, -0.5), 0x4E, struct.pack('<f', -0.5)),
    (lambda: cs.set_limits(9, 40.0, 20.0), 9 << 5 | 0x0F, struct.pack('<ff', 40.0, 20.0)),
    (lambda: cs.set_axis_node_id(0, 7), 0x06, struct.pack('<I', 7)),
    (lambda: cs.set_axis_node_id(0, 2**32 - 1), 0x06, b'\xff\xff\xff\xff'),
    (lambda: cs.estop(4), 4 << 5 | 0x02, b''), (lambda: cs.reboot(4), 4 << 5 | 0x16, b''),
    (lambda: cs.clear_errors(6), 6 << 5 | 0x18, b''),
    (lambda: cs.encode_bus_voltage_current(3, 24.0, 1.5), 3 << 5 | 0x17,
     struct.pack('<ff', 24.0, 1.5)),
    (lambda: cs.encode_motor_error(3, 1 << 63), 3 << 5 | 0x03, struct.pack('<Q', 1 << 63)),
    (lambda: cs.encode_u32_reply(3, cs.Cmd.GET_ENCODER_ERROR, 1 << 31), 3 << 5 | 0x04,
     struct.pack('<I', 1 << 31)),
])
def test_host_commands(frame, expected_id, expected_data):
    assert frame() == (expected_id, expected_data, False)


def test_error_fields_are_unsigned_and_ids_bounded():
    assert cs.decode_motor_error(struct.pack('<Q', 1 << 63)) == 1 << 63
    assert cs.decode_u32(struct.pack('<I', 1 << 31)) == 1 << 31
    with pytest.raises(ValueError) as error:
        cs.arbitration_id(64, cs.Cmd.HEARTBEAT)
    assert str(error.value) == 'node id 64 is outside 0..63'
    assert cs.arbitration_id(63, cs.Cmd.GET_CONTROLLER_ERROR) == 0x7FD
    assert cs.arbitration_id(0, cs.Cmd.HEARTBEAT) == 0x001
    with pytest.raises(ValueError) as error:
        cs.arbitration_id(-1, cs.Cmd.HEARTBEAT)
    with pytest.raises(ValueError) as error:
        cs.get_request(2, cs.Cmd.SET_INPUT_POS)
    assert str(error.value) == 'SET_INPUT_POS is not a request'
    with pytest.raises(ValueError) as error:
        cs.get_request(2, cs.Cmd.GET_CONTROLLER_ERROR, '0.5.4')
    assert str(error.value) == 'Get_Controller_Error exists on firmware 0.5.6 only'
    for request in cs.GET_COMMANDS:
        assert cs.get_request(1, request) == (1 << 5 | int(request), b'', True)


def test_requests_are_rtr_and_controller_error_needs_056():
    assert cs.get_request(2, cs.Cmd.GET_ENCODER_COUNT) == (2 << 5 | 0x0A, b'', True)
    with pytest.raises(ValueError, match=r'0\.5\.6'):
        cs.get_request(2, cs.Cmd.GET_CONTROLLER_ERROR, '0.5.5')
    with pytest.raises(ValueError):
        cs.get_request(2, cs.Cmd.SET_INPUT_POS)
    with pytest.raises(ValueError):
        cs.arbitration_id(64, cs.Cmd.HEARTBEAT)


def test_heartbeat_flags_exist_on_056_only_and_trajectory_done_on_every_05x():
    hb = cs.Heartbeat(0x40, 1, motor_error_flag=True, trajectory_done=True)
    _, data, _ = cs.encode_heartbeat(3, hb, '0.5.6')
    assert cs.decode_heartbeat(data, '0.5.6') == hb
    for firmware in ('0.5.4', '0.5.5'):
        _, old, _ = cs.encode_heartbeat(3, hb, firmware)
        assert old[5:7] == b'\0\0' and old[7] == 0x80
        assert cs.decode_heartbeat(old, firmware) == cs.Heartbeat(0x40, 1, trajectory_done=True)


def test_replies_round_trip():
    _, data, _ = cs.encode_encoder_estimates(1, -3.5, 0.25)
    assert cs.decode_encoder_estimates(data) == (-3.5, 0.25)
    assert cs.decode_encoder_count(cs.encode_encoder_count(1, -20000, 12768)[1]) == (-20000, 12768)
    assert cs.decode_motor_error(cs.encode_motor_error(1, 0x1000)[1]) == 0x1000
    assert cs.decode_bus_voltage_current(cs.encode_bus_voltage_current(1, 24.0, 1.5)[1]) == (24.0, 1.5)
    assert cs.decode_bus_voltage_current(
        cs.encode_bus_voltage_current(1, 24.0, 1.5, '0.5.5')[1]) == (24.0, None)


def test_error_bits_by_name():
    assert cs.error_names(0x40 | 0x800, cs.AXIS_ERRORS) == ['MOTOR_FAILED', 'WATCHDOG_TIMER_EXPIRED']
    assert cs.error_names(0x1008, cs.MOTOR_ERRORS) == ['DRV_FAULT', 'CURRENT_LIMIT_VIOLATION']
    assert cs.error_names(0x10000000, cs.MOTOR_ERRORS) == ['UNKNOWN_TORQUE']
    assert cs.error_names(0x800000000 | 1 << 36, cs.MOTOR_ERRORS) == ['UNBALANCED_PHASES', 'bit 36']
    assert cs.error_names(0x200, cs.ENCODER_ERRORS) == ['HALL_NOT_CALIBRATED_YET']
    assert cs.error_names(0x80 | 0x100, cs.CONTROLLER_ERRORS) == ['SPINOUT_DETECTED', 'bit 8']
    assert cs.error_names(0, cs.AXIS_ERRORS) == []


def test_the_firmware_s_axis_states():
    assert cs.state_name(12) == 'ENCODER_HALL_POLARITY_CALIBRATION'
    assert cs.state_name(13) == 'ENCODER_HALL_PHASE_CALIBRATION'
    assert cs.state_name(5) == '5 (unknown)'  # SENSORLESS_CONTROL left 0.5.x
    assert cs.state_name(255) == '255 (unknown)'


@given(st.integers(0, 255))
def test_property_every_state_byte_has_a_name(state):
    name = cs.state_name(state)
    known = {s.value: s.name for s in cs.AxisState}
    assert name == known.get(state, f'{state} (unknown)')


@pytest.mark.parametrize('table, width', [
    (cs.AXIS_ERRORS, 32), (cs.MOTOR_ERRORS, 64), (cs.ENCODER_ERRORS, 32),
    (cs.CONTROLLER_ERRORS, 32)])
@given(bits=st.integers(0, 2**64 - 1))
def test_property_every_error_bit_is_named_or_numbered(table, width, bits):
    bits &= (1 << width) - 1
    names = cs.error_names(bits, table)
    assert len(names) == bin(bits).count('1')  # one entry per set bit, none hidden
    for bit in range(width):
        if bits >> bit & 1:
            assert table.get(1 << bit, f'bit {bit}') in names


@given(st.sampled_from(cs.FIRMWARES), st.binary(min_size=5, max_size=8))
def test_property_any_heartbeat_decodes(firmware, data):
    hb = cs.decode_heartbeat(data, firmware)
    assert hb.axis_error == int.from_bytes(data[:4], 'little') and hb.state == data[4]
    full = len(data) == 8
    assert hb.trajectory_done == (full and bool(data[7] & 0x80))
    flags = (hb.motor_error_flag, hb.encoder_error_flag, hb.controller_error_flag)
    if firmware == '0.5.6' and full:
        assert flags == (bool(data[5]), bool(data[6]), bool(data[7] & 1))
    else:
        assert flags == (False, False, False)


def test_get_iq_of_054_is_two_setpoints():
    _, data, _ = cs.encode_iq(2, 0.5, 3.0)
    assert cs.decode_iq(data, '0.5.4') == cs.IqReply(iq_setpoint=3.0, id_setpoint=0.5)
    for firmware in ('0.5.5', '0.5.6'):
        assert cs.decode_iq(data, firmware) == cs.IqReply(iq_setpoint=0.5, iq_measured=3.0)


FLOAT32 = st.floats(width=32, allow_nan=False)


@given(st.integers(0, 63), FLOAT32, st.floats(-1e6, 1e6), st.floats(-1e6, 1e6))
def test_property_set_input_pos_round_trips_and_clamps(node, position, velocity_ff, torque_ff):
    arbitration, data, _rtr = cs.set_input_pos(node, position, velocity_ff, torque_ff)
    assert cs.split_id(arbitration) == (node, cs.Cmd.SET_INPUT_POS) and len(data) == 8
    got_position, got_velocity, got_torque = cs.decode_set_input_pos(data)
    assert got_position == position
    for sent, got in ((velocity_ff, got_velocity), (torque_ff, got_torque)):
        assert got == pytest.approx(max(-32.768, min(32.767, round(sent * 1000) / 1000)),
                                    abs=1e-9)


def test_bus_load_of_ten_axes_at_250_hz_matches_the_reference():
    traffic = {8: 10 * 2 * 250}  # encoder estimates + Set_Input_Pos
    assert cs.frame_bits(8, 'none') == 111 and cs.frame_bits(8, 'worst') == 135
    assert cs.bus_load(traffic, 1_000_000, 'typical') == pytest.approx(0.625)
    assert cs.bus_load(traffic, 1_000_000, 'worst') == pytest.approx(0.675)
    with_heartbeats = {8: 10 * 2 * 250 + 10 * 10}
    assert cs.bus_load(with_heartbeats, 1_000_000, 'worst') == pytest.approx(0.69, abs=0.005)


def test_joint_mapping_gear_sign_offset():
    axis = JointAxis('left_knee', 3, 50.0, -1, 2.0, (-1.9, 1.9), 16384)
    assert axis.to_motor_turns(math.pi / 2) == pytest.approx(2.0 - 12.5)
    assert axis.to_joint_angle(axis.to_motor_turns(0.7)) == pytest.approx(0.7)
    assert axis.to_joint_velocity(-50.0) == pytest.approx(2 * math.pi)
    assert math.isnan(axis.joint_torque_from_iq(3.0))  # no torque constant: unknown
    knee = JointAxis('left_knee', 3, 50.0, -1, 2.0, (-1.9, 1.9), 16384, 0.0551)
    assert knee.joint_torque_from_iq(3.0) == pytest.approx(-3.0 * 0.0551 * 50.0)


def test_joints_file_matches_the_robot(robot_model):
    axes = load_joint_axes(resources.config_path('joints.yaml'), contract.JOINT_NAMES)
    assert set(axes) == set(contract.JOINT_NAMES)
    assert len({a.node_id for a in axes.values()}) == 10
    for name, axis in axes.items():
        ratio = 9 * 50 / 28 if name.endswith('ankle_pitch') else 50.0
        assert axis.gear_ratio == pytest.approx(ratio, rel=1e-4)
        low, high = robot_model.limits(name)
        assert low - 1e-6 <= axis.limits[0] < axis.limits[1] <= high + 1e-6
        # 8.27 / KV: U8-Lite KV150 at hip and knee; the A80-9's motor taken as KV100
        kv = 100 if name.endswith('ankle_pitch') else 150
        assert axis.torque_constant_nm_per_a == pytest.approx(8.27 / kv, rel=0.01)


def test_bad_joints_files_are_refused(tmp_path):
    bad = tmp_path / 'joints.yaml'
    bad.write_text('joints:\n  left_elbow: {node_id: 1, gear_ratio: 1, direction: 1, limits_deg: [0, 1]}\n')
    with pytest.raises(ValueError, match='unknown joint'):
        load_joint_axes(bad, contract.JOINT_NAMES)
    bad.write_text('joints:\n  left_knee: {node_id: 1, gear_ratio: 1, direction: 1, limits_deg: [0, 1]}\n'
                   '  right_knee: {node_id: 1, gear_ratio: 1, direction: 1, limits_deg: [0, 1]}\n')
    with pytest.raises(ValueError, match='share a node_id'):
        load_joint_axes(bad, contract.JOINT_NAMES)


def test_the_defaults_of_the_codec():
    assert cs.decode_set_input_pos(cs.set_input_pos(3, 1.0)[1]) == (1.0, 0.0, 0.0)
    assert struct.unpack('<ff', cs.set_input_vel(3, 2.0)[1]) == (2.0, 0.0)
    flags = bytes([0x40, 0, 0, 0, 1, 1, 0, 0x81])
    assert cs.decode_heartbeat(flags) == cs.Heartbeat(0x40, 1, True, False, True, True)
    assert cs.decode_iq(struct.pack('<ff', 1.0, 2.0)) == cs.IqReply(1.0, 2.0)
    assert cs.frame_bits(8) == 125 and cs.bus_load({8: 8000}, 1_000_000) == 1.0
