"""Virtual ODrive v3.5 axes (firmware 0.5.6 behaviour the bridge relies on) on a CAN bus:
cyclic heartbeat and encoder estimates, the axis state machine, position tracking with a
velocity limit, the watchdog, and injectable errors. The bus is any object with
send(can.Message) and recv(timeout): a python-can `virtual` bus in process, or an
SlcanDevice on a pseudo-terminal for a bridge in another process.

  python -m jethr2_sim.emulators.odrive --slcan /tmp/can0 --nodes 0-9
"""
import threading
import time
from dataclasses import dataclass, field

import can

from jethr2_hw.odrive import cansimple as cs
from jethr2_hw.odrive.cansimple import AxisState, Cmd
from jethr2_sim.emulators.pty_device import device_parser, serve
from jethr2_sim.emulators.slcan import SlcanDevice


@dataclass
class VirtualAxis:
    node_id: int
    position: float = 0.0  # motor turns
    velocity: float = 0.0  # motor turns/s
    input_pos: float = 0.0
    state: int = AxisState.IDLE
    axis_error: int = 0
    motor_error: int = 0
    encoder_error: int = 0
    controller_error: int = 0
    control_mode: int = cs.ControlMode.POSITION
    input_mode: int = cs.InputMode.PASSTHROUGH
    velocity_limit: float = 40.0  # motor turns/s
    position_gain: float = 60.0  # 1/s: position loop bandwidth
    entered_closed_loop: bool = False
    silenced: bool = False  # sends nothing at all (a cut cable)
    iq_setpoint: float = 0.0  # A, what Get_Iq answers (a test sets them)
    iq_measured: float = 0.0
    last_frame_s: float = field(default_factory=time.monotonic)
    commands: int = 0

    def fail(self, axis_error):
        self.axis_error |= axis_error
        self.state = AxisState.IDLE

    def step(self, dt):
        if self.state == AxisState.CLOSED_LOOP_CONTROL and self.control_mode == cs.ControlMode.POSITION:
            wanted = self.position_gain * (self.input_pos - self.position)
            self.velocity = max(-self.velocity_limit, min(self.velocity_limit, wanted))
        else:
            self.velocity = 0.0
        self.position += self.velocity * dt


class OdriveEmulator:
    def __init__(self, bus, node_ids, firmware='0.5.6', heartbeat_period_s=0.1,
                 encoder_period_s=0.004, watchdog_timeout_s=0.0, initial_positions=None):
        self.bus = bus
        self.firmware = firmware
        self.axes = {n: VirtualAxis(n) for n in node_ids}
        for node, turns in (initial_positions or {}).items():
            self.axes[node].position = self.axes[node].input_pos = turns
        self.heartbeat_period_s = heartbeat_period_s
        self.encoder_period_s = encoder_period_s
        self.watchdog_timeout_s = watchdog_timeout_s
        self.lock = threading.Lock()
        self.frames_received = 0
        self.vbus_v = 24.0  # the motor pack as every board measures it (6S: 25.2 V full)
        self.frames_sent = 0
        self.observer = None  # called (node, cmd, data) for every frame an axis takes
        # False: the axes stay where they are put (hardware in the loop moves them from the
        # physics), and only report
        self.simulate_motion = True
        self._stop = threading.Event()
        self._thread = None

    # -- faults and observation (thread-safe) ---------------------------------------------
    def inject_motor_error(self, node, bits):
        with self.lock:
            axis = self.axes[node]
            axis.motor_error |= bits
            axis.fail(0x40)  # MOTOR_FAILED

    def silence(self, node, silenced=True):
        with self.lock:
            self.axes[node].silenced = silenced

    def states(self):
        with self.lock:
            return {n: AxisState(a.state) for n, a in self.axes.items()}

    # -- the bus ----------------------------------------------------------------------------
    def _send(self, frame):
        arbitration, data, rtr = frame
        self.bus.send(can.Message(arbitration_id=arbitration, data=data, is_extended_id=False,
                                  is_remote_frame=rtr))
        self.frames_sent += 1

    def handle(self, msg):
        """One frame from the host; replies go out on the bus."""
        if msg.is_extended_id:
            return  # an ODrive drops frames whose IDE flag does not match
        node, cmd = cs.split_id(msg.arbitration_id)
        axis = self.axes.get(node)
        if axis is None or axis.silenced:
            return
        self.frames_received += 1
        axis.last_frame_s = time.monotonic()
        axis.commands += 1
        data = bytes(msg.data)
        if self.observer is not None:
            self.observer(node, cmd, data)
        reply = None
        if cmd == Cmd.SET_INPUT_POS and len(data) >= 8:
            axis.input_pos = cs.decode_set_input_pos(data)[0]
        elif cmd == Cmd.SET_AXIS_REQUESTED_STATE:
            self._request_state(axis, int.from_bytes(data[:4], 'little', signed=True))
        elif cmd == Cmd.SET_CONTROLLER_MODES:
            axis.control_mode = int.from_bytes(data[:4], 'little', signed=True)
            axis.input_mode = int.from_bytes(data[4:8], 'little', signed=True)
        elif cmd == Cmd.ESTOP:
            axis.fail(0x4000)
        elif cmd == Cmd.CLEAR_ERRORS:
            self._clear_errors(node // 2)
        elif msg.is_remote_frame or (not data and self.firmware != '0.5.4'):
            reply = self._reply(axis, cmd)
        if reply is not None:
            self._send(reply)

    @staticmethod
    def _request_state(axis, requested):
        if requested == AxisState.CLOSED_LOOP_CONTROL and not axis.axis_error:
            axis.state = AxisState.CLOSED_LOOP_CONTROL
            axis.entered_closed_loop = True
            axis.input_pos = axis.position  # the ODrive holds where it is
        elif requested == AxisState.IDLE:
            axis.state = AxisState.IDLE

    def _clear_errors(self, board):
        """Clear_Errors clears both axes of the board."""
        for other in self.axes.values():
            if other.node_id // 2 == board:
                other.axis_error = other.motor_error = other.encoder_error = 0
                other.controller_error = 0

    def _reply(self, axis, cmd):
        node = axis.node_id
        if cmd == Cmd.GET_MOTOR_ERROR:
            return cs.encode_motor_error(node, axis.motor_error)
        if cmd in (Cmd.GET_ENCODER_ERROR, Cmd.GET_CONTROLLER_ERROR):
            bits = axis.encoder_error if cmd == Cmd.GET_ENCODER_ERROR else axis.controller_error
            return cs.encode_u32_reply(node, cmd, bits)
        if cmd == Cmd.GET_ENCODER_COUNT:
            shadow = round(axis.position * 16384)
            return cs.encode_encoder_count(node, shadow, shadow % 16384)
        if cmd == Cmd.GET_ENCODER_ESTIMATES:
            return self._estimates(axis)
        if cmd == Cmd.GET_BUS_VOLTAGE_CURRENT:
            return cs.encode_bus_voltage_current(node, self.vbus_v, 0.5, self.firmware)
        if cmd == Cmd.GET_IQ:
            if self.firmware == '0.5.4':  # (Id setpoint, Iq setpoint): no measurement
                return cs.encode_iq(node, 0.0, axis.iq_setpoint)
            return cs.encode_iq(node, axis.iq_setpoint, axis.iq_measured)
        return None

    def _estimates(self, axis):
        # 0.5.6 trap: the estimates read 0 until the axis has been in closed loop once
        if self.firmware == '0.5.6' and not axis.entered_closed_loop:
            return cs.encode_encoder_estimates(axis.node_id, 0.0, 0.0)
        return cs.encode_encoder_estimates(axis.node_id, axis.position, axis.velocity)

    def _heartbeat(self, axis):
        return cs.encode_heartbeat(axis.node_id, cs.Heartbeat(
            axis.axis_error, axis.state, bool(axis.motor_error), bool(axis.encoder_error),
            bool(axis.controller_error)), self.firmware)

    # -- the loop ---------------------------------------------------------------------------
    def run(self):
        now = time.monotonic()
        next_encoder, next_heartbeat, last_step = now, now, now
        while not self._stop.is_set():
            due = min(next_encoder, next_heartbeat)
            msg = self.bus.recv(timeout=max(0.0, due - time.monotonic()))
            with self.lock:
                if msg is not None:
                    self.handle(msg)
                now = time.monotonic()
                if now >= next_encoder:
                    for axis in self.axes.values():
                        if self.simulate_motion:
                            axis.step(now - last_step)
                        self._watchdog(axis, now)
                    last_step = now
                    for axis in self.axes.values():
                        if not axis.silenced:
                            self._send(self._estimates(axis))
                    next_encoder = max(next_encoder + self.encoder_period_s, now - 0.05)
                if now >= next_heartbeat:
                    for axis in self.axes.values():
                        if not axis.silenced:
                            self._send(self._heartbeat(axis))
                    next_heartbeat += self.heartbeat_period_s

    def _watchdog(self, axis, now):
        if (self.watchdog_timeout_s > 0 and axis.state == AxisState.CLOSED_LOOP_CONTROL
                and now - axis.last_frame_s > self.watchdog_timeout_s):
            axis.fail(0x800)  # WATCHDOG_TIMER_EXPIRED: disarmed

    def start(self):
        self._thread = threading.Thread(target=self.run, daemon=True, name='odrive emulator')
        self._thread.start()

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)


def parse_nodes(text):
    nodes = []
    for part in text.split(','):
        low, _, high = part.partition('-')
        nodes += range(int(low), int(high or low) + 1)
    return nodes


def main(argv=None):
    parser = device_parser('ODrive axes behind an slcan pty', '--slcan')
    parser.add_argument('--nodes', default='0-9')
    parser.add_argument('--firmware', choices=cs.FIRMWARES, default='0.5.6')
    parser.add_argument('--watchdog', type=float, default=0.0, help='timeout [s]; 0 = off')
    args = parser.parse_args(argv)
    device = SlcanDevice(args.slcan)
    emulator = OdriveEmulator(device, parse_nodes(args.nodes), args.firmware,
                              watchdog_timeout_s=args.watchdog)
    serve(emulator.run, device.shutdown,
          f'ODrive emulator: nodes {args.nodes} behind slcan at {args.slcan}',
          args.realtime_priority)


if __name__ == '__main__':
    main()
