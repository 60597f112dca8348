"""What odrive_bridge knows of its axes, fed with CAN frames as data: heartbeats, states,
errors by name, encoder estimates (with the 0.5.6 trap), Iq, staleness, which axes are
commanded, and the frames counted for the bus load. No ROS here; the node wires it to the
bus, the topics and the timers. Thread-safe: the CAN thread feeds it while the executor
reads it."""
from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence

from jethr2_hw.odrive import cansimple as cs
from jethr2_hw.odrive.cansimple import AxisState, Cmd
from jethr2_hw.odrive.joints import JointAxis

Report = tuple[str, str, dict[str, object]]  # (level, message, values)


class AxisStatus:
    """What is known of one axis; written under the book's lock."""

    def __init__(self) -> None:
        self.heartbeat: cs.Heartbeat | None = None
        self.heartbeat_s: float | None = None
        self.position_turns: float | None = None
        self.velocity_turns_s = 0.0
        self.estimate_s: float | None = None
        self.iq_a: float | None = None  # measured Iq [A]
        self.iq_s: float | None = None  # and when it came
        self.vbus_v: float | None = None  # the board's bus voltage: the motor pack
        self.seen_closed_loop = False
        self.motor_error = self.encoder_error = self.controller_error = 0
        self.enabled = False  # by enable; dropped when the axis leaves closed loop
        self.reported_stale = False
        self.setpoint_turns: float | None = None
        self.sent_s = 0.0

    def errors(self) -> list[str]:
        hb = self.heartbeat
        names = cs.error_names(hb.axis_error, cs.AXIS_ERRORS) if hb else []
        names += [f'motor:{n}' for n in cs.error_names(self.motor_error, cs.MOTOR_ERRORS)]
        names += [f'encoder:{n}' for n in cs.error_names(self.encoder_error, cs.ENCODER_ERRORS)]
        names += [f'controller:{n}'
                  for n in cs.error_names(self.controller_error, cs.CONTROLLER_ERRORS)]
        return names

    def in_closed_loop(self) -> bool:
        hb = self.heartbeat
        return hb is not None and hb.state == AxisState.CLOSED_LOOP_CONTROL and not hb.axis_error


class AxisBook:
    def __init__(self, axes: Mapping[str, JointAxis], firmware: str, heartbeat_timeout_s: float):
        self.axes = axes  # {joint name: JointAxis}
        self.by_node = {axis.node_id: axis for axis in axes.values()}
        self.firmware = firmware
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.status = {name: AxisStatus() for name in axes}
        self.lock = threading.Lock()
        self.urgent = False  # an axis changed state or errors: report at once
        self.foreign_frames = 0  # from a node id that is none of our axes
        # what another host sent our axes (a command, a request): a second bridge on the bus
        self.other_host_frames = 0
        self.other_host_last: tuple[int, str] | None = None  # (node id, command name)
        self.invalid_frames = 0  # ours, but a length or value no firmware sends
        self._frames: dict[int, int] = {}  # payload bytes -> frames, both directions
        self._frames_since_s: float | None = None

    # -- frames ------------------------------------------------------------------------------
    def count_frame(self, payload_bytes: int, now: float) -> None:
        with self.lock:
            self._count(payload_bytes, now)

    def _count(self, payload_bytes: int, now: float) -> None:
        if self._frames_since_s is None:
            self._frames_since_s = now
        self._frames[payload_bytes] = self._frames.get(payload_bytes, 0) + 1

    def receive(self, arbitration_id: int, data: bytes | bytearray, now: float,
                extended: bool = False, remote: bool = False,
                error: bool = False) -> list[cs.Frame]:
        """One frame from the bus. Returns the Get_* request frames it calls for."""
        if extended or error:
            return []
        node, cmd = cs.split_id(arbitration_id)
        axis = self.by_node.get(node)
        if axis is None:
            self.foreign_frames += 1
            return []
        data = bytes(data)
        if remote or cmd in HOST_COMMANDS or (not data and cmd in ANSWERS and cmd != Cmd.HEARTBEAT):
            # an axis never sends these, and a host does not hear its own frames
            with self.lock:
                self.other_host_frames += 1
                self.other_host_last = (node, _command_name(cmd))
            return []
        with self.lock:
            self._count(len(data), now)
            answer = ANSWERS.get(cmd)
            if answer is None:
                return []
            length, exact, read = answer
            if len(data) != length if exact else len(data) < length:
                self.invalid_frames += 1  # too short for what it says it is
                return []
            return [cs.get_request(node, request, self.firmware)
                    for request in read(self, axis, self.status[axis.name], data, now)]

    def _read_heartbeat(self, axis: JointAxis, status: AxisStatus, data: bytes,
                        now: float) -> list[Cmd]:
        return self._heartbeat(status, data, now)

    def _read_estimates(self, axis: JointAxis, status: AxisStatus, data: bytes,
                        now: float) -> list[Cmd]:
        position, velocity = cs.decode_encoder_estimates(data)
        if not (math.isfinite(position) and math.isfinite(velocity)):
            self.invalid_frames += 1
        # 0.5.6 reads 0 here until the axis has been in closed loop once
        elif status.seen_closed_loop or self.firmware != '0.5.6':
            status.position_turns, status.velocity_turns_s = position, velocity
            status.estimate_s = now
        return []

    def _read_count(self, axis: JointAxis, status: AxisStatus, data: bytes,
                    now: float) -> list[Cmd]:
        if not status.seen_closed_loop:
            shadow, _ = cs.decode_encoder_count(data)
            status.position_turns = shadow / axis.encoder_cpr
            status.velocity_turns_s, status.estimate_s = 0.0, now
        return []

    def _read_iq(self, axis: JointAxis, status: AxisStatus, data: bytes, now: float) -> list[Cmd]:
        measured = cs.decode_iq(data, self.firmware).iq_measured
        if measured is not None and not math.isfinite(measured):
            self.invalid_frames += 1
        else:  # None on 0.5.4, which sends no measurement: the effort is NaN
            status.iq_a, status.iq_s = measured, now
        return []

    def _read_bus_voltage(self, axis: JointAxis, status: AxisStatus, data: bytes,
                          now: float) -> list[Cmd]:
        vbus, _ = cs.decode_bus_voltage_current(data)
        if math.isfinite(vbus):
            status.vbus_v = vbus
        else:
            self.invalid_frames += 1
        return []

    def _read_motor_error(self, axis: JointAxis, status: AxisStatus, data: bytes,
                          now: float) -> list[Cmd]:
        self._set_error(status, 'motor_error', cs.decode_motor_error(data))
        return []

    def _read_encoder_error(self, axis: JointAxis, status: AxisStatus, data: bytes,
                            now: float) -> list[Cmd]:
        self._set_error(status, 'encoder_error', cs.decode_u32(data))
        return []

    def _read_controller_error(self, axis: JointAxis, status: AxisStatus, data: bytes,
                               now: float) -> list[Cmd]:
        self._set_error(status, 'controller_error', cs.decode_u32(data))
        return []

    def _heartbeat(self, status: AxisStatus, data: bytes, now: float) -> list[Cmd]:
        """A heartbeat into the status; returns the error requests it calls for."""
        hb = cs.decode_heartbeat(data, self.firmware)
        before = status.errors(), status.heartbeat.state if status.heartbeat else None
        status.heartbeat, status.heartbeat_s = hb, now
        if hb.state == AxisState.CLOSED_LOOP_CONTROL:
            status.seen_closed_loop = True
        elif status.enabled and hb.state == AxisState.IDLE:
            status.enabled = False  # it dropped out (an error, a reboot): re-enable
        requests: list[Cmd] = []
        if hb.axis_error or hb.motor_error_flag or hb.encoder_error_flag:
            requests += [Cmd.GET_MOTOR_ERROR, Cmd.GET_ENCODER_ERROR]
        else:
            status.motor_error = status.encoder_error = 0
        if self.firmware == '0.5.6' and (hb.controller_error_flag
                                         or hb.axis_error & cs.AXIS_ERROR_BITS['CONTROLLER_FAILED']):
            requests.append(Cmd.GET_CONTROLLER_ERROR)
        elif not hb.axis_error:
            status.controller_error = 0
        if (status.errors(), hb.state) != before:
            self.urgent = True
        return requests

    def _set_error(self, status: AxisStatus, field: str, bits: int) -> None:
        self.urgent |= getattr(status, field) != bits
        setattr(status, field, bits)

    # -- questions ---------------------------------------------------------------------------
    def stale(self, name: str, now: float) -> bool:
        status = self.status[name]
        return status.heartbeat_s is None or now - status.heartbeat_s > self.heartbeat_timeout_s

    def commanded(self, name: str, now: float) -> bool:
        """Enabled and heard from: a stale axis is not commanded, until it speaks again."""
        return self.status[name].enabled and not self.stale(name, now)

    def live(self, now: float) -> list[str]:
        return [name for name in self.axes if not self.stale(name, now)]

    def all_heard(self) -> bool:
        return all(status.heartbeat_s is not None for status in self.status.values())

    def in_closed_loop(self, name: str) -> bool:
        return self.status[name].in_closed_loop()

    def failure(self, name: str, live: Sequence[str]) -> str:
        """Why an axis is not enabled, in words."""
        status = self.status[name]
        if name not in live:
            return 'stale'
        state = cs.state_name(status.heartbeat.state) if status.heartbeat else '?'
        return ', '.join(status.errors()) or f'state {state}'

    # -- what the node does with them --------------------------------------------------------
    def set_enabled(self, names: Iterable[str], enabled: bool) -> None:
        with self.lock:
            for name in names:
                self.status[name].enabled = enabled

    def hold_position(self, name: str, now: float) -> float | None:
        """Setpoint where the axis is (enable must not make it jump); the turns, or None."""
        with self.lock:
            status = self.status[name]
            status.setpoint_turns, status.sent_s = status.position_turns, now
            return status.setpoint_turns

    def setpoint(self, name: str, turns: float, now: float) -> bool:
        """Keep a setpoint for an axis; True if it is to be sent: the axis is commanded now
        and the setpoint is not the one it holds. The ODrive holds its last setpoint, and
        keepalive() sends it again before the watchdog could miss it: the joints a flight
        holds still (8 of 10) no longer fill the bus at the command rate."""
        with self.lock:
            if not self.commanded(name, now):
                return False
            status = self.status[name]
            if turns == status.setpoint_turns:
                return False
            status.setpoint_turns, status.sent_s = turns, now
            return True

    def keepalive(self, now: float, period_s: float
                  ) -> tuple[list[tuple[str, bool]], list[tuple[str, float]]]:
        """(stale changes [(name, stale)], setpoints due again [(name, turns)])."""
        changes: list[tuple[str, bool]] = []
        due: list[tuple[str, float]] = []
        with self.lock:
            for name, status in self.status.items():
                stale = self.stale(name, now)
                if stale != status.reported_stale and status.heartbeat_s is not None:
                    status.reported_stale = stale
                    self.urgent = True
                    changes.append((name, stale))
                if (self.commanded(name, now) and status.setpoint_turns is not None
                        and now - status.sent_s > period_s):
                    status.sent_s = now
                    due.append((name, status.setpoint_turns))
        return changes, due

    def joint_sample(self, now: float, iq_age_limit_s: float | None = None
                     ) -> tuple[list[str], list[float], list[float], list[float],
                                float | None]:
        """(names, positions rad, velocities rad/s, efforts N m, newest estimate time) of the
        axes with fresh estimates. Efforts only with iq_age_limit_s: NaN where Iq is older."""
        names: list[str] = []
        positions: list[float] = []
        velocities: list[float] = []
        efforts: list[float] = []
        newest: float | None = None
        with self.lock:
            for name, axis in self.axes.items():
                status = self.status[name]
                if status.position_turns is None or status.estimate_s is None or (
                        now - status.estimate_s > self.heartbeat_timeout_s):
                    continue
                names.append(name)
                positions.append(axis.to_joint_angle(status.position_turns))
                velocities.append(axis.to_joint_velocity(status.velocity_turns_s))
                if iq_age_limit_s is not None:
                    iq = (status.iq_a if status.iq_s is not None
                          and now - status.iq_s <= iq_age_limit_s else None)
                    efforts.append(math.nan if iq is None else axis.joint_torque_from_iq(iq))
                newest = max(newest or 0.0, status.estimate_s)
        return names, positions, velocities, efforts, newest

    def needs_encoder_count(self, now: float) -> list[str]:
        """Axes whose 0.5.6 estimates still read 0 (never in closed loop) and that speak."""
        if self.firmware != '0.5.6':
            return []
        return [name for name in self.axes
                if not self.status[name].seen_closed_loop and not self.stale(name, now)]

    def traffic(self, now: float, window_s: float) -> dict[int, float]:
        """{payload bytes: frames/s} since the window began; a new window after window_s."""
        with self.lock:
            since = self._frames_since_s if self._frames_since_s is not None else now
            elapsed = max(1e-3, now - since)
            rate = {size: count / elapsed for size, count in self._frames.items()}
            if elapsed >= window_s:
                self._frames, self._frames_since_s = {}, now
        return rate

    def report(self, name: str, now: float) -> Report:
        """(level, message, values) of one axis for diagnostics."""
        axis = self.axes[name]
        with self.lock:
            status = self.status[name]
            hb = status.heartbeat
            state = cs.state_name(hb.state) if hb else 'unknown'
            values: dict[str, object] = {
                'node_id': axis.node_id, 'state': state,
                'errors': ', '.join(status.errors()) or 'none',
                'heartbeat_age_s': (f'{now - status.heartbeat_s:.3f}'
                                    if status.heartbeat_s else 'never'),
                'commanded': self.commanded(name, now)}
            if status.vbus_v is not None:
                values['bus_voltage_v'] = f'{status.vbus_v:.2f}'
            if status.position_turns is not None:
                values['position_rad'] = f'{axis.to_joint_angle(status.position_turns):.4f}'
            if self.stale(name, now):
                return 'ERROR', 'stale: no heartbeat', values
            if status.errors():
                return 'ERROR', ', '.join(status.errors()), values
            return 'OK', state, values


# What only a host sends an axis (a remote frame or an empty data frame for a Get_* is a
# request too): the book's own bridge never hears its own frames on the bus.
HOST_COMMANDS = frozenset({Cmd.ESTOP, Cmd.SET_AXIS_NODE_ID, Cmd.SET_AXIS_REQUESTED_STATE,
                           Cmd.SET_CONTROLLER_MODES, Cmd.SET_INPUT_POS, Cmd.SET_INPUT_VEL,
                           Cmd.SET_INPUT_TORQUE, Cmd.SET_LIMITS, Cmd.REBOOT, Cmd.CLEAR_ERRORS})


def _command_name(cmd: int) -> str:
    return Cmd(cmd).name if cmd in Cmd._value2member_map_ else f'0x{cmd:02X}'


# The answers the book reads: (payload length, whether exactly that long or at least, reader).
Reader = Callable[[AxisBook, JointAxis, AxisStatus, bytes, float], list[Cmd]]
ANSWERS: dict[int, tuple[int, bool, Reader]] = {
    Cmd.HEARTBEAT: (5, False, AxisBook._read_heartbeat),
    Cmd.GET_ENCODER_ESTIMATES: (8, True, AxisBook._read_estimates),
    Cmd.GET_ENCODER_COUNT: (8, True, AxisBook._read_count),
    Cmd.GET_IQ: (8, True, AxisBook._read_iq),
    Cmd.GET_BUS_VOLTAGE_CURRENT: (4, False, AxisBook._read_bus_voltage),
    Cmd.GET_MOTOR_ERROR: (8, True, AxisBook._read_motor_error),
    Cmd.GET_ENCODER_ERROR: (4, False, AxisBook._read_encoder_error),
    Cmd.GET_CONTROLLER_ERROR: (4, False, AxisBook._read_controller_error),
}
