"""ODrive "CAN Simple" protocol of firmware 0.5.x (ODrive v3.x), as plain functions.

Arbitration ID = node_id << 5 | cmd_id, standard 11-bit frames only (an ODrive drops
frames whose IDE flag does not match). Every field is little-endian. See
docs/hardware/odrive.md (from the firmware sources of fw-v0.5.1 to fw-v0.5.6). Frames
are (arbitration_id, data, is_rtr) so that this module needs no CAN library; the bridge
wraps them in python-can messages.
"""
import enum
import struct
from collections.abc import Mapping
from dataclasses import dataclass

Frame = tuple[int, bytes, bool]  # (arbitration id, data, remote): one CAN frame to send

FIRMWARES = ('0.5.4', '0.5.5', '0.5.6')


class Cmd(enum.IntEnum):
    HEARTBEAT = 0x01
    ESTOP = 0x02
    GET_MOTOR_ERROR = 0x03
    GET_ENCODER_ERROR = 0x04
    SET_AXIS_NODE_ID = 0x06
    SET_AXIS_REQUESTED_STATE = 0x07
    GET_ENCODER_ESTIMATES = 0x09
    GET_ENCODER_COUNT = 0x0A
    SET_CONTROLLER_MODES = 0x0B
    SET_INPUT_POS = 0x0C
    SET_INPUT_VEL = 0x0D
    SET_INPUT_TORQUE = 0x0E
    SET_LIMITS = 0x0F
    GET_IQ = 0x14
    REBOOT = 0x16
    GET_BUS_VOLTAGE_CURRENT = 0x17
    CLEAR_ERRORS = 0x18
    GET_CONTROLLER_ERROR = 0x1D


# The enums below are those of Firmware/odrive-interface.yaml at fw-v0.5.4, fw-v0.5.5 and
# fw-v0.5.6, which agree on every value used here. A value outside them (newer firmware,
# a faulty node) is data: it is reported by number, never raised.
class AxisState(enum.IntEnum):
    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8
    LOCKIN_SPIN = 9
    ENCODER_DIR_FIND = 10
    HOMING = 11
    ENCODER_HALL_POLARITY_CALIBRATION = 12
    ENCODER_HALL_PHASE_CALIBRATION = 13


def state_name(state: int) -> str:
    """The name of an axis state, or its number for one the firmware does not define."""
    try:
        return AxisState(state).name
    except ValueError:
        return f'{state} (unknown)'


class ControlMode(enum.IntEnum):
    VOLTAGE = 0
    TORQUE = 1
    VELOCITY = 2
    POSITION = 3


class InputMode(enum.IntEnum):
    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2
    POS_FILTER = 3
    MIX_CHANNELS = 4
    TRAP_TRAJ = 5
    TORQUE_RAMP = 6
    MIRROR = 7
    TUNING = 8


AXIS_ERRORS = {0x1: 'INVALID_STATE', 0x40: 'MOTOR_FAILED', 0x80: 'SENSORLESS_ESTIMATOR_FAILED',
               0x100: 'ENCODER_FAILED', 0x200: 'CONTROLLER_FAILED',
               0x800: 'WATCHDOG_TIMER_EXPIRED', 0x1000: 'MIN_ENDSTOP_PRESSED',
               0x2000: 'MAX_ENDSTOP_PRESSED', 0x4000: 'ESTOP_REQUESTED',
               0x20000: 'HOMING_WITHOUT_ENDSTOP', 0x40000: 'OVER_TEMP',
               0x80000: 'UNKNOWN_POSITION'}
AXIS_ERROR_BITS = {name: bit for bit, name in AXIS_ERRORS.items()}
MOTOR_ERRORS = {  # 64 bits wide: bits 32-35 exist
    0x1: 'PHASE_RESISTANCE_OUT_OF_RANGE', 0x2: 'PHASE_INDUCTANCE_OUT_OF_RANGE',
    0x8: 'DRV_FAULT', 0x10: 'CONTROL_DEADLINE_MISSED', 0x80: 'MODULATION_MAGNITUDE',
    0x400: 'CURRENT_SENSE_SATURATION', 0x1000: 'CURRENT_LIMIT_VIOLATION',
    0x10000: 'MODULATION_IS_NAN', 0x20000: 'MOTOR_THERMISTOR_OVER_TEMP',
    0x40000: 'FET_THERMISTOR_OVER_TEMP', 0x80000: 'TIMER_UPDATE_MISSED',
    0x100000: 'CURRENT_MEASUREMENT_UNAVAILABLE', 0x200000: 'CONTROLLER_FAILED',
    0x400000: 'I_BUS_OUT_OF_RANGE', 0x800000: 'BRAKE_RESISTOR_DISARMED',
    0x1000000: 'SYSTEM_LEVEL', 0x2000000: 'BAD_TIMING', 0x4000000: 'UNKNOWN_PHASE_ESTIMATE',
    0x8000000: 'UNKNOWN_PHASE_VEL', 0x10000000: 'UNKNOWN_TORQUE',
    0x20000000: 'UNKNOWN_CURRENT_COMMAND', 0x40000000: 'UNKNOWN_CURRENT_MEASUREMENT',
    0x80000000: 'UNKNOWN_VBUS_VOLTAGE', 0x100000000: 'UNKNOWN_VOLTAGE_COMMAND',
    0x200000000: 'UNKNOWN_GAINS', 0x400000000: 'CONTROLLER_INITIALIZING',
    0x800000000: 'UNBALANCED_PHASES'}
ENCODER_ERRORS = {0x1: 'UNSTABLE_GAIN', 0x2: 'CPR_POLEPAIRS_MISMATCH', 0x4: 'NO_RESPONSE',
                  0x8: 'UNSUPPORTED_ENCODER_MODE', 0x10: 'ILLEGAL_HALL_STATE',
                  0x20: 'INDEX_NOT_FOUND_YET', 0x40: 'ABS_SPI_TIMEOUT', 0x80: 'ABS_SPI_COM_FAIL',
                  0x100: 'ABS_SPI_NOT_READY', 0x200: 'HALL_NOT_CALIBRATED_YET'}
CONTROLLER_ERRORS = {0x1: 'OVERSPEED', 0x2: 'INVALID_INPUT_MODE', 0x4: 'UNSTABLE_GAIN',
                     0x8: 'INVALID_MIRROR_AXIS', 0x10: 'INVALID_LOAD_ENCODER',
                     0x20: 'INVALID_ESTIMATE', 0x40: 'INVALID_CIRCULAR_RANGE',
                     0x80: 'SPINOUT_DETECTED'}

FF_SCALE = 0.001  # Set_Input_Pos feed-forwards: int16 in 0.001 turn/s and 0.001 N m
INT16 = (-32768, 32767)


def error_names(bits: int, table: Mapping[int, str]) -> list[str]:
    """Names of the set bits, lowest first; a bit the table does not know as 'bit N', so
    nothing is hidden."""
    return [table.get(1 << bit, f'bit {bit}') for bit in range(bits.bit_length())
            if bits >> bit & 1]


def arbitration_id(node_id: int, cmd: int) -> int:
    if not 0 <= node_id <= 63:
        raise ValueError(f'node id {node_id} is outside 0..63')
    return node_id << 5 | int(cmd)


def split_id(arbitration: int) -> tuple[int, int]:
    return arbitration >> 5, arbitration & 0x1F


def _ff(value: float) -> int:
    """int16 feed-forward, clamped: a wrapped value would reverse its sign."""
    return max(INT16[0], min(INT16[1], round(value / FF_SCALE)))


# -- host -> axis ------------------------------------------------------------------
def estop(node: int) -> Frame:
    return arbitration_id(node, Cmd.ESTOP), b'', False


def set_axis_node_id(node: int, new_id: int) -> Frame:
    return arbitration_id(node, Cmd.SET_AXIS_NODE_ID), struct.pack('<I', new_id), False


def set_axis_requested_state(node: int, state: int) -> Frame:
    return arbitration_id(node, Cmd.SET_AXIS_REQUESTED_STATE), struct.pack('<i', int(state)), False


def set_controller_modes(node: int, control_mode: int, input_mode: int) -> Frame:
    return (arbitration_id(node, Cmd.SET_CONTROLLER_MODES),
            struct.pack('<ii', int(control_mode), int(input_mode)), False)


def set_input_pos(node: int, position_turns: float, velocity_ff: float = 0.0,
                  torque_ff: float = 0.0) -> Frame:
    return (arbitration_id(node, Cmd.SET_INPUT_POS),
            struct.pack('<fhh', position_turns, _ff(velocity_ff), _ff(torque_ff)), False)


def set_input_vel(node: int, velocity: float, torque_ff: float = 0.0) -> Frame:
    return arbitration_id(node, Cmd.SET_INPUT_VEL), struct.pack('<ff', velocity, torque_ff), False


def set_input_torque(node: int, torque: float) -> Frame:
    return arbitration_id(node, Cmd.SET_INPUT_TORQUE), struct.pack('<f', torque), False


def set_limits(node: int, velocity_limit: float, current_limit: float) -> Frame:
    return (arbitration_id(node, Cmd.SET_LIMITS),
            struct.pack('<ff', velocity_limit, current_limit), False)


def reboot(node: int) -> Frame:
    return arbitration_id(node, Cmd.REBOOT), b'', False


def clear_errors(node: int) -> Frame:
    """Clears the errors of BOTH axes of the board that node is on."""
    return arbitration_id(node, Cmd.CLEAR_ERRORS), b'', False


GET_COMMANDS = (Cmd.GET_MOTOR_ERROR, Cmd.GET_ENCODER_ERROR, Cmd.GET_ENCODER_ESTIMATES,
                Cmd.GET_ENCODER_COUNT, Cmd.GET_IQ, Cmd.GET_BUS_VOLTAGE_CURRENT,
                Cmd.GET_CONTROLLER_ERROR)


def get_request(node: int, cmd: int, firmware: str = '0.5.6') -> Frame:
    """A Get_* request: an RTR frame, which every 0.5.x answers (0.5.5+ also take DLC=0)."""
    cmd = Cmd(cmd)
    if cmd not in GET_COMMANDS:
        raise ValueError(f'{cmd.name} is not a request')
    if cmd == Cmd.GET_CONTROLLER_ERROR and firmware != '0.5.6':
        raise ValueError('Get_Controller_Error exists on firmware 0.5.6 only')
    return arbitration_id(node, cmd), b'', True


# -- axis -> host ----------------------------------------------------------------------
@dataclass
class Heartbeat:
    axis_error: int
    state: int
    motor_error_flag: bool = False  # the flag bytes exist on 0.5.6 only
    encoder_error_flag: bool = False
    controller_error_flag: bool = False
    trajectory_done: bool = False


def encode_heartbeat(node: int, hb: Heartbeat, firmware: str = '0.5.6') -> Frame:
    last = int(hb.trajectory_done) << 7  # byte 7 bit 7 on every firmware here
    if firmware == '0.5.6':
        data = struct.pack('<IBBBB', hb.axis_error, hb.state, hb.motor_error_flag,
                           hb.encoder_error_flag, int(hb.controller_error_flag) | last)
    else:
        data = struct.pack('<IB2xB', hb.axis_error, hb.state, last)
    return arbitration_id(node, Cmd.HEARTBEAT), data, False


def decode_heartbeat(data: bytes, firmware: str = '0.5.6') -> Heartbeat:
    """Heartbeat of 5 to 8 bytes: the error flags exist on 0.5.6 only, trajectory_done
    (byte 7 bit 7) from 0.5.3 on."""
    axis_error, state = struct.unpack_from('<IB', data)
    if len(data) < 8:
        return Heartbeat(axis_error, state)
    trajectory_done = bool(data[7] & 0x80)
    if firmware != '0.5.6':
        return Heartbeat(axis_error, state, trajectory_done=trajectory_done)
    return Heartbeat(axis_error, state, bool(data[5]), bool(data[6]), bool(data[7] & 1),
                     trajectory_done)


def encode_encoder_estimates(node: int, position_turns: float, velocity_turns_s: float) -> Frame:
    return (arbitration_id(node, Cmd.GET_ENCODER_ESTIMATES),
            struct.pack('<ff', position_turns, velocity_turns_s), False)


def decode_encoder_estimates(data: bytes) -> tuple[float, float]:
    """(position [turns, multi-turn], velocity [turns/s])."""
    return struct.unpack_from('<ff', data)


def encode_encoder_count(node: int, shadow_count: int, count_in_cpr: int) -> Frame:
    return (arbitration_id(node, Cmd.GET_ENCODER_COUNT),
            struct.pack('<ii', shadow_count, count_in_cpr), False)


def decode_encoder_count(data: bytes) -> tuple[int, int]:
    return struct.unpack_from('<ii', data)


def encode_motor_error(node: int, bits: int) -> Frame:
    return arbitration_id(node, Cmd.GET_MOTOR_ERROR), struct.pack('<Q', bits), False


def decode_motor_error(data: bytes) -> int:
    return struct.unpack_from('<Q', data)[0]


def encode_u32_reply(node: int, cmd: int, bits: int) -> Frame:
    """Get_Encoder_Error / Get_Controller_Error replies."""
    return arbitration_id(node, cmd), struct.pack('<I', bits), False


def decode_u32(data: bytes) -> int:
    return struct.unpack_from('<I', data)[0]


def encode_iq(node: int, setpoint: float, measured: float) -> Frame:
    return arbitration_id(node, Cmd.GET_IQ), struct.pack('<ff', setpoint, measured), False


@dataclass
class IqReply:
    iq_setpoint: float  # A
    iq_measured: float | None = None  # A; None where the firmware does not send it
    id_setpoint: float | None = None  # A; 0.5.4 only


def decode_iq(data: bytes, firmware: str = '0.5.6') -> IqReply:
    """Get_Iq: 0.5.5 and 0.5.6 answer (Iq setpoint, Iq measured); 0.5.4 answers (Id
    setpoint, Iq setpoint) and so no measurement at all."""
    first, second = struct.unpack_from('<ff', data)
    if firmware == '0.5.4':
        return IqReply(iq_setpoint=second, id_setpoint=first)
    return IqReply(iq_setpoint=first, iq_measured=second)


def encode_bus_voltage_current(node: int, vbus: float, ibus: float,
                               firmware: str = '0.5.6') -> Frame:
    data = struct.pack('<ff', vbus, ibus) if firmware == '0.5.6' else struct.pack('<f', vbus)
    return arbitration_id(node, Cmd.GET_BUS_VOLTAGE_CURRENT), data, False


def decode_bus_voltage_current(data: bytes) -> tuple[float, float | None]:
    """(vbus [V], ibus [A] or None): 0.5.2-0.5.5 send vbus only."""
    vbus = struct.unpack_from('<f', data)[0]
    return vbus, struct.unpack_from('<f', data, 4)[0] if len(data) >= 8 else None


def decode_set_input_pos(data: bytes) -> tuple[float, float, float]:
    position, vel_ff, torque_ff = struct.unpack_from('<fhh', data)
    return position, vel_ff * FF_SCALE, torque_ff * FF_SCALE


# -- bus load --------------------------------------------------------------------------
STUFFING = ('none', 'typical', 'worst')


def frame_bits(payload_bytes: int, stuffing: str = 'typical') -> int:
    """Bits of a classic CAN frame with an 11-bit ID on the wire: 47 + 8 n without bit
    stuffing, up to (34 + 8 n - 1) / 4 more in the worst case; 'typical' takes 7/12 of
    that (125 bits for 8 bytes, the reference's figure; 111 nominal, 135 worst)."""
    nominal = 47 + 8 * payload_bytes
    worst_extra = (34 + 8 * payload_bytes - 1) // 4
    return nominal + {'none': 0, 'typical': round(worst_extra * 7 / 12),
                      'worst': worst_extra}[stuffing]


def bus_load(frames_per_s_by_payload: Mapping[int, float], bitrate: float,
             stuffing: str = 'typical') -> float:
    """Fraction of the bus a traffic mix takes: {payload bytes: frames/s}."""
    bits = sum(rate * frame_bits(n, stuffing) for n, rate in frames_per_s_by_payload.items())
    return bits / bitrate
