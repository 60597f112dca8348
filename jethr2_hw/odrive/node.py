"""odrive_bridge: all ten ODrive v3.5 axes (CAN Simple, firmware 0.5.x) on one CAN bus.

joint_commands (rad at the joint) go out as Set_Input_Pos (motor turns); the cyclic
encoder estimates come back as joint_states. `enable` (std_srvs/SetBool) clears errors
and enters closed loop on every axis, answering which did not, without blocking the
executor; false = IDLE. Effort comes from polled Get_Iq and each joint's torque constant. Stale axes (no heartbeat) are reported and no longer commanded;
emergency_stop sends Estop to every axis (latched until released and re-enabled); on
exit every axis is set to IDLE. A lost CAN adapter is reported and reopened every
reconnect_period; its axes are stale meanwhile.
"""
import math
import threading
import time

import can
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from jethr2_control.params import ParamSpec
from jethr2_hw.odrive import cansimple as cs
from jethr2_hw.odrive.cansimple import AxisState, Cmd
from jethr2_hw.links import CanLink
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_msgs_py import contract, qos, resources
from jethr2_msgs_py.convert import joint_state_msg, named_values, time_from_ns
from jethr2_msgs_py.ros_node import declare_parameters, diagnostic_array, run_node
from jethr2_msgs_py.samples import CommandError

# udp_multicast is left out on purpose: it sends beyond this machine.
INTERFACES = ('socketcan', 'slcan', 'virtual', 'gs_usb', 'pcan', 'kvaser')
PARAMETERS = (
    ParamSpec('can_interface', 'socketcan', 'python-can interface', choices=INTERFACES),
    ParamSpec('can_channel', 'can0', 'python-can channel (slcan: the serial port)'),
    ParamSpec('can_bitrate', 1000000, 'CAN bitrate [bit/s] (10 axes at 250 Hz need 1 Mbit/s)',
              choices=(125000, 250000, 500000, 1000000)),
    ParamSpec('joints_file', 'joints.yaml', 'joint -> axis table: a path or a name in config/'),
    ParamSpec('heartbeat_timeout', 0.3, 'no heartbeat for this long: the axis is stale [s]',
              0.05, 10.0),
    ParamSpec('firmware', '0.5.6', 'ODrive firmware: heartbeat flags and replies differ',
              choices=cs.FIRMWARES),
    ParamSpec('publish_rate_hz', 250.0, 'joint_states rate [Hz]', 1.0, 1000.0),
    ParamSpec('keepalive_period', 0.05, 'an enabled axis gets its setpoint again after this '
              'long without a command, to feed its watchdog [s]', 0.005, 1.0),
    ParamSpec('enable_timeout', 1.0, 'how long enable waits for closed loop [s]', 0.1, 30.0),
    ParamSpec('input_mode', 'passthrough', 'ODrive input mode for position setpoints',
              choices=('passthrough', 'pos_filter')),
    ParamSpec('effort_rate_hz', 10.0, 'Get_Iq polls per second and axis for the effort in '
              'joint_states; 0: no effort (each poll is 2 frames on the bus)', 0.0, 100.0),
    ParamSpec('reconnect_period', 1.0, 'seconds between attempts to reopen a lost CAN bus',
              0.05, 60.0),
)
INPUT_MODES = {'passthrough': cs.InputMode.PASSTHROUGH, 'pos_filter': cs.InputMode.POS_FILTER}
DIAGNOSTICS_PERIOD_S = 1.0
URGENT_CHECK_S = 0.02
COUNT_POLL_S = 0.1  # Get_Encoder_Count while the estimates read 0 (the 0.5.6 trap)


class AxisStatus:
    """What the bridge knows of one axis; written by the CAN thread under the lock."""

    def __init__(self, joint):
        self.joint = joint
        self.heartbeat = None
        self.heartbeat_s = None
        self.position_turns = None
        self.velocity_turns_s = 0.0
        self.estimate_s = None
        self.iq_a = self.iq_s = None  # measured Iq [A] and when it came
        self.seen_closed_loop = False
        self.motor_error = self.encoder_error = self.controller_error = 0
        self.enabled = False  # by enable; dropped when the axis leaves closed loop
        self.reported_stale = False
        self.setpoint_turns = None
        self.sent_s = 0.0

    def errors(self):
        hb = self.heartbeat
        names = cs.error_names(hb.axis_error, cs.AXIS_ERRORS) if hb else []
        names += [f'motor:{n}' for n in cs.error_names(self.motor_error, cs.MOTOR_ERRORS)]
        names += [f'encoder:{n}' for n in cs.error_names(self.encoder_error, cs.ENCODER_ERRORS)]
        if self.controller_error:
            names.append(f'controller:0x{self.controller_error:x}')
        return names


class OdriveBridgeNode(Node):
    def __init__(self, **node_options):
        super().__init__('odrive_bridge', **node_options)
        self.values = declare_parameters(self, PARAMETERS)
        self.axes = load_joint_axes(resources.config_path(self.values['joints_file']),
                                    contract.JOINT_NAMES)
        self.by_node = {axis.node_id: axis for axis in self.axes.values()}
        self.status = {name: AxisStatus(name) for name in self.axes}
        self.lock = threading.Lock()
        self.emergency_stop = False
        self.rejected = 0
        self.frames = {'rx': {}, 'tx': {}}  # payload bytes -> count, for the bus load
        self._frames_window_s = time.monotonic()
        self._urgent = False
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.joint_pub = self.create_publisher(JointState, contract.TOPIC_JOINT_STATES,
                                               qos.PUBLISH)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, 10)
        self.create_subscription(JointState, contract.TOPIC_JOINT_COMMANDS,
                                 self.on_joint_commands, qos.COMMANDS)
        self.create_subscription(Bool, contract.TOPIC_EMERGENCY_STOP, self.on_emergency_stop,
                                 qos.LATCHED)
        # enable awaits the axes: in a group of its own it holds back no other callback
        self.create_service(SetBool, contract.SERVICE_ODRIVE_ENABLE, self.on_enable,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self._waits = ReentrantCallbackGroup()
        self.create_timer(1.0 / self.values['publish_rate_hz'], self.publish_joint_states,
                          clock=self._wall)
        self.create_timer(self.values['keepalive_period'] / 2, self.keep_alive, clock=self._wall)
        self.create_timer(COUNT_POLL_S, self.poll_positions_before_closed_loop, clock=self._wall)
        if self.values['effort_rate_hz'] > 0:
            self.create_timer(1.0 / self.values['effort_rate_hz'], self.poll_iq, clock=self._wall)
        self.create_timer(URGENT_CHECK_S, self.check_urgent, clock=self._wall)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=self._wall)
        interface = self.values['can_interface']
        # socketcan and virtual take no bitrate: the interface's own configuration sets it
        options = {} if interface in ('socketcan', 'virtual') else {
            'bitrate': self.values['can_bitrate']}
        self.link = CanLink(interface, self.values['can_channel'], self.on_frame,
                            self.on_link_state, self.values['reconnect_period'], **options)
        self.link.start()

    def destroy_node(self):
        """Every axis to IDLE before the bus closes."""
        for axis in self.axes.values():
            self._send(cs.set_axis_requested_state(axis.node_id, AxisState.IDLE))
        self.link.stop()
        self.get_logger().info('every axis set to IDLE')
        super().destroy_node()

    # -- CAN ---------------------------------------------------------------------------------
    def on_link_state(self, connected, message):
        """The link's thread: the adapter is open, or lost (its axes turn stale)."""
        self._urgent = True
        if connected:
            self.get_logger().info(message)
        else:
            self.get_logger().error(f'{message}; retrying every '
                                    f'{self.values["reconnect_period"]} s')

    def _send(self, frame):
        arbitration, data, rtr = frame
        msg = can.Message(arbitration_id=arbitration, data=data, is_extended_id=False,
                          is_remote_frame=rtr)
        if not self.link.write(msg):
            if self.link.connected:  # a lost bus is reported once, by on_link_state
                self.get_logger().error(f'CAN send failed: {self.link.last_send_error}',
                                        throttle_duration_sec=1.0)
            return False
        with self.lock:
            self.frames['tx'][len(data)] = self.frames['tx'].get(len(data), 0) + 1
        return True

    def on_frame(self, msg):
        """The CAN thread: decode and keep; no ROS calls beyond logging."""
        if msg.is_extended_id or msg.is_error_frame:
            return
        node, cmd = cs.split_id(msg.arbitration_id)
        axis = self.by_node.get(node)
        if axis is None or msg.is_remote_frame:
            return
        data, now = bytes(msg.data), time.monotonic()
        requests = []
        with self.lock:
            self.frames['rx'][len(data)] = self.frames['rx'].get(len(data), 0) + 1
            status = self.status[axis.name]
            if cmd == Cmd.HEARTBEAT and len(data) >= 5:
                hb = cs.decode_heartbeat(data, self.values['firmware'])
                before = status.errors(), status.heartbeat.state if status.heartbeat else None
                status.heartbeat, status.heartbeat_s = hb, now
                if hb.state == AxisState.CLOSED_LOOP_CONTROL:
                    status.seen_closed_loop = True
                elif status.enabled and hb.state == AxisState.IDLE:
                    status.enabled = False  # it dropped out (an error, a reboot): re-enable
                if hb.axis_error or hb.motor_error_flag or hb.encoder_error_flag:
                    requests += [Cmd.GET_MOTOR_ERROR, Cmd.GET_ENCODER_ERROR]
                elif not hb.axis_error:
                    status.motor_error = status.encoder_error = 0
                if (status.errors(), hb.state) != before:
                    self._urgent = True
            elif cmd == Cmd.GET_ENCODER_ESTIMATES and len(data) == 8:
                if status.seen_closed_loop or self.values['firmware'] != '0.5.6':
                    status.position_turns, status.velocity_turns_s = cs.decode_encoder_estimates(data)
                    status.estimate_s = now
            elif cmd == Cmd.GET_ENCODER_COUNT and len(data) == 8 and not status.seen_closed_loop:
                shadow, _ = cs.decode_encoder_count(data)
                status.position_turns, status.velocity_turns_s = shadow / self.axes[axis.name].encoder_cpr, 0.0
                status.estimate_s = now
            elif cmd == Cmd.GET_IQ and len(data) == 8:
                status.iq_a, status.iq_s = cs.decode_iq(data)[1], now
            elif cmd == Cmd.GET_MOTOR_ERROR and len(data) == 8:
                self._urgent |= status.motor_error != cs.decode_motor_error(data)
                status.motor_error = cs.decode_motor_error(data)
            elif cmd == Cmd.GET_ENCODER_ERROR and len(data) >= 4:
                status.encoder_error = cs.decode_u32(data)
        for request in requests:
            self._send(cs.get_request(node, request, self.values['firmware']))

    # -- ROS inputs --------------------------------------------------------------------------
    def on_joint_commands(self, msg):
        try:
            targets = named_values(msg, 'position', tuple(self.axes))
            for name, angle in targets.items():
                if not self.axes[name].within_limits(angle):
                    low, high = self.axes[name].limits
                    raise CommandError(f'{name} = {angle:.4f} rad is outside [{low:.4f}, {high:.4f}]')
        except CommandError as error:
            self.rejected += 1
            self.get_logger().error(f'joint_commands rejected, nothing sent: {error}',
                                    throttle_duration_sec=1.0)
            return
        if self.emergency_stop:
            return
        for name, angle in targets.items():
            axis, status = self.axes[name], self.status[name]
            turns = axis.to_motor_turns(angle)
            with self.lock:
                if not self._commanded(name):
                    continue
                status.setpoint_turns, status.sent_s = turns, time.monotonic()
            self._send(cs.set_input_pos(axis.node_id, turns))

    def on_emergency_stop(self, msg):
        if msg.data and not self.emergency_stop:
            for axis in self.axes.values():
                self._send(cs.estop(axis.node_id))
            with self.lock:
                for status in self.status.values():
                    status.enabled = False
            self.get_logger().warn('emergency stop: Estop sent to every axis')
        elif not msg.data and self.emergency_stop:
            self.get_logger().info('emergency stop released: call enable to re-arm')
        self.emergency_stop = bool(msg.data)

    async def on_enable(self, request, response):
        if not request.data:
            for name, axis in self.axes.items():
                with self.lock:
                    self.status[name].enabled = False
                self._send(cs.set_axis_requested_state(axis.node_id, AxisState.IDLE))
            response.success, response.message = True, 'every axis set to IDLE'
            return response
        if self.emergency_stop:
            response.success, response.message = False, 'emergency stop is active'
            return response
        # just after start-up no heartbeat has come yet: give the axes a moment to speak
        await self._wait_until(lambda: all(self.status[n].heartbeat_s for n in self.axes),
                               self.values['enable_timeout'] / 2)
        if not self.link.connected:
            response.success = False
            response.message = f'CAN bus not open: {self.link.last_error or "not yet"}'
            return response
        live = [name for name in self.axes if not self._stale(name)]
        for board in sorted({self.axes[n].node_id // 2 for n in live}):
            node = next(self.axes[n].node_id for n in live if self.axes[n].node_id // 2 == board)
            self._send(cs.clear_errors(node))
        for name in live:
            axis, status = self.axes[name], self.status[name]
            with self.lock:
                hold = status.position_turns  # hold where it is, do not jump
            self._send(cs.set_controller_modes(axis.node_id, cs.ControlMode.POSITION,
                                               INPUT_MODES[self.values['input_mode']]))
            if hold is not None:
                self._send(cs.set_input_pos(axis.node_id, hold))
            self._send(cs.set_axis_requested_state(axis.node_id, AxisState.CLOSED_LOOP_CONTROL))
            with self.lock:
                status.setpoint_turns, status.sent_s = hold, time.monotonic()

        def closed_loop(name):
            hb = self.status[name].heartbeat
            return hb is not None and hb.state == AxisState.CLOSED_LOOP_CONTROL and not hb.axis_error
        await self._wait_until(lambda: all(closed_loop(n) for n in live),
                               self.values['enable_timeout'])
        failed = []
        for name in self.axes:
            status = self.status[name]
            if name in live and closed_loop(name):
                with self.lock:
                    status.enabled = True
                continue
            reason = 'stale' if name not in live else (
                ', '.join(status.errors()) or
                f'state {AxisState(status.heartbeat.state).name if status.heartbeat else "?"}')
            failed.append(f'{name} ({reason})')
        response.success = not failed
        response.message = ('every axis in closed loop' if not failed
                            else 'not enabled: ' + '; '.join(failed))
        self._log_enable(response)
        return response

    def _log_enable(self, response):
        if response.success:
            self.get_logger().info(f'enable: {response.message}')
        else:
            self.get_logger().warn(f'enable: {response.message}')

    async def _wait_until(self, condition, timeout_s):
        """Await a condition without blocking the executor (polled on a timer)."""
        future = Future()
        deadline = time.monotonic() + timeout_s

        def check():
            if not future.done() and (condition() or time.monotonic() > deadline):
                future.set_result(condition())
        timer = self.create_timer(0.01, check, clock=self._wall, callback_group=self._waits)
        try:
            return await future
        finally:
            self.destroy_timer(timer)

    # -- timers ------------------------------------------------------------------------------
    def _stale(self, name, now=None):
        status = self.status[name]
        now = time.monotonic() if now is None else now
        return (status.heartbeat_s is None
                or now - status.heartbeat_s > self.values['heartbeat_timeout'])

    def _commanded(self, name, now=None):
        """Enabled and heard from: a stale axis is not commanded, until it speaks again."""
        return self.status[name].enabled and not self._stale(name, now)

    def publish_joint_states(self):
        """Fresh axes only; effort (when polled) is NaN for an axis whose Iq is not fresh."""
        now = time.monotonic()
        rate = self.values['effort_rate_hz']
        iq_age_limit = max(3.0 / rate, self.values['heartbeat_timeout']) if rate else 0.0
        names, positions, velocities, efforts, newest = [], [], [], [], None
        with self.lock:
            for name, axis in self.axes.items():
                status = self.status[name]
                if status.position_turns is None or status.estimate_s is None or (
                        now - status.estimate_s > self.values['heartbeat_timeout']):
                    continue
                names.append(name)
                positions.append(axis.to_joint_angle(status.position_turns))
                velocities.append(axis.to_joint_velocity(status.velocity_turns_s))
                if rate:
                    fresh = status.iq_s is not None and now - status.iq_s <= iq_age_limit
                    efforts.append(axis.joint_torque_from_iq(status.iq_a) if fresh else math.nan)
                newest = max(newest or 0.0, status.estimate_s)
        if names:
            stamp = self.get_clock().now().nanoseconds - round((now - newest) * 1e9)
            self.joint_pub.publish(joint_state_msg(stamp, names, positions, velocities, efforts))

    def keep_alive(self):
        now = time.monotonic()
        for name, axis in self.axes.items():
            status = self.status[name]
            with self.lock:
                stale = self._stale(name, now)
                if stale != status.reported_stale and status.heartbeat_s is not None:
                    status.reported_stale = stale
                    self._urgent = True
                    if stale:
                        self.get_logger().error(f'{name} (node {axis.node_id}) is stale: no '
                                                f'heartbeat; not commanded while it lasts')
                    else:
                        self.get_logger().info(f'{name} (node {axis.node_id}) heard again')
                due = (self._commanded(name, now) and status.setpoint_turns is not None
                       and now - status.sent_s > self.values['keepalive_period'])
                if due:
                    status.sent_s = now
            if due:
                self._send(cs.set_input_pos(axis.node_id, status.setpoint_turns))

    def poll_iq(self):
        for name, axis in self.axes.items():
            if not self._stale(name):
                self._send(cs.get_request(axis.node_id, Cmd.GET_IQ, self.values['firmware']))

    def poll_positions_before_closed_loop(self):
        if self.values['firmware'] != '0.5.6':
            return
        for name, axis in self.axes.items():
            if not self.status[name].seen_closed_loop and not self._stale(name):
                self._send(cs.get_request(axis.node_id, Cmd.GET_ENCODER_COUNT))

    def check_urgent(self):
        if self._urgent:
            self._urgent = False
            self.publish_diagnostics()

    def bus_load(self):
        """(typical, worst) fraction of the bus, from the frames of the last window."""
        now = time.monotonic()
        window = max(1e-3, now - self._frames_window_s)
        with self.lock:
            counts = {}
            for direction in self.frames.values():
                for size, count in direction.items():
                    counts[size] = counts.get(size, 0) + count
            rate = {size: count / window for size, count in counts.items()}
            if window >= DIAGNOSTICS_PERIOD_S:
                self.frames = {'rx': {}, 'tx': {}}
                self._frames_window_s = now
        bitrate = self.values['can_bitrate']
        return cs.bus_load(rate, bitrate, 'typical'), cs.bus_load(rate, bitrate, 'worst'), rate

    def publish_diagnostics(self):
        now = time.monotonic()
        statuses = []
        with self.lock:
            for name, axis in self.axes.items():
                status = self.status[name]
                hb = status.heartbeat
                values = {'node_id': axis.node_id,
                          'state': AxisState(hb.state).name if hb else 'unknown',
                          'errors': ', '.join(status.errors()) or 'none',
                          'heartbeat_age_s': (f'{now - status.heartbeat_s:.3f}'
                                              if status.heartbeat_s else 'never'),
                          'commanded': self._commanded(name, now)}
                if status.position_turns is not None:
                    values['position_rad'] = f'{axis.to_joint_angle(status.position_turns):.4f}'
                if self._stale(name, now):
                    level, message = 'ERROR', 'stale: no heartbeat'
                elif status.errors():
                    level, message = 'ERROR', ', '.join(status.errors())
                else:
                    level, message = 'OK', values['state']
                statuses.append((f'odrive_bridge: {name}', f'node {axis.node_id}', level,
                                 message, values))
        typical, worst, rate = self.bus_load()
        frames_per_s = sum(rate.values())
        if not self.link.connected:
            level, message = 'ERROR', self.link.last_error or 'not open yet'
        else:
            level = 'WARN' if worst > 0.8 else 'OK'
            message = f'bus load {100 * typical:.0f}-{100 * worst:.0f} %'
        statuses.append(('odrive_bridge: bus', self.values['can_channel'], level, message,
                         {'frames_per_s': f'{frames_per_s:.0f}',
                          'bus_load_typical_pct': f'{100 * typical:.1f}',
                          'bus_load_worst_pct': f'{100 * worst:.1f}',
                          'reconnects': self.link.reconnects,
                          'send_failures': self.link.send_failures,
                          'rejected_commands': self.rejected,
                          'emergency_stop': self.emergency_stop}))
        self.diagnostics_pub.publish(diagnostic_array(
            time_from_ns(self.get_clock().now().nanoseconds), statuses))


def main(args=None):
    run_node(OdriveBridgeNode, args)


if __name__ == '__main__':
    main()
