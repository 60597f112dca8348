"""odrive_bridge: all ten ODrive v3.5 axes (CAN Simple, firmware 0.5.x) on one CAN bus.

joint_commands (rad at the joint) go out as Set_Input_Pos (motor turns); the cyclic
encoder estimates come back as joint_states. `enable` (std_srvs/SetBool) clears errors
and enters closed loop on every axis, answering which did not, without blocking the
executor; false = IDLE. Effort comes from polled Get_Iq and each joint's torque constant.
Stale axes (no heartbeat) are reported and not commanded while stale; emergency_stop sends
Estop to every axis (latched until released and re-enabled); on exit every axis is set to
IDLE. A lost CAN adapter is reported and reopened every reconnect_period; its axes are stale
meanwhile. What the bridge knows of the axes lives in the ROS-free AxisBook (axes.py).
"""
import time

import can
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from jethr2_hw.links import CanLink
from jethr2_hw.odrive import cansimple as cs
from jethr2_hw.odrive.axes import AxisBook
from jethr2_hw.odrive.cansimple import AxisState, Cmd
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_msgs_py import contract, qos, resources
from jethr2_msgs_py.convert import joint_state_msg, named_values, time_from_ns
from jethr2_msgs_py.node_cli import NodeInfo
from jethr2_msgs_py.params import ParamSpec
from jethr2_msgs_py.ros_node import (
    LeanNode,
    Throttled,
    declare_parameters,
    diagnostic_array,
    run_node,
)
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
              'long without one sent, to feed its watchdog; a command that repeats the '
              'setpoint an axis holds is not sent [s]', 0.005, 1.0),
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


TWIN_LISTEN_S = 1.0  # at start-up it sends nothing for this long: another bridge would show
TWIN_CHECK_S = 0.1

class OdriveBridgeNode(LeanNode):
    INFO = NodeInfo(
        'odrive_bridge', __doc__.split('\n')[0].partition(': ')[2], PARAMETERS,
        publishes=((contract.TOPIC_JOINT_STATES, 'sensor_msgs/JointState', 'publish_rate_hz'),
                   (contract.TOPIC_DIAGNOSTICS, 'diagnostic_msgs/DiagnosticArray', 'axes, errors, CAN load')),
        subscribes=((contract.TOPIC_JOINT_COMMANDS, 'sensor_msgs/JointState', 'position [rad]'),
                    (contract.TOPIC_EMERGENCY_STOP, 'std_msgs/Bool', 'Estop to every axis, latched')),
        services=((contract.SERVICE_ODRIVE_ENABLE, 'std_srvs/SetBool',
                   'closed loop on every axis; false: IDLE (a standing robot collapses)'),))

    def __init__(self, **node_options):
        super().__init__('odrive_bridge', **node_options)
        self.values = declare_parameters(self, PARAMETERS)
        self.axes = load_joint_axes(resources.config_path(self.values['joints_file']),
                                    contract.JOINT_NAMES)
        self.book = AxisBook(self.axes, self.values['firmware'], self.values['heartbeat_timeout'])
        self.emergency_stop = False
        self.rejected = 0
        self._rejected_log = Throttled(self.get_logger())
        self._send_failed_log = Throttled(self.get_logger())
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
        if self.values['effort_rate_hz'] > 0 and self.values['firmware'] == '0.5.4':
            # its Get_Iq answers (Id, Iq) setpoints: no measurement to present as effort
            self.get_logger().warn('firmware 0.5.4 reports no measured Iq: effort is NaN')
        elif self.values['effort_rate_hz'] > 0:
            self.create_timer(1.0 / self.values['effort_rate_hz'], self.poll_iq, clock=self._wall)
        self.create_timer(URGENT_CHECK_S, self.check_urgent, clock=self._wall)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=self._wall)
        interface = self.values['can_interface']
        # socketcan and virtual take no bitrate: the interface's own configuration sets it
        options = {} if interface in ('socketcan', 'virtual') else {
            'bitrate': self.values['can_bitrate']}
        # First it listens, sending nothing, for a twin: another host commanding these axes
        # on the bus, or another odrive_bridge in the domain. With one it refuses for good.
        self.listening, self.refusal = True, None
        self._listen_until_s = time.monotonic() + TWIN_LISTEN_S
        self._twin_log = Throttled(self.get_logger(), 5.0)
        self._twin_timer = self.create_timer(TWIN_CHECK_S, self.check_twin, clock=self._wall)
        self.link = CanLink(interface, self.values['can_channel'], self.on_frame,
                            self.on_link_state, self.values['reconnect_period'], **options)
        self.link.start()

    def destroy_node(self):
        """Every axis to IDLE before the bus closes; a bridge that refused leaves them."""
        self._idle_every_axis()
        self.link.stop()
        if self.refusal is None:
            self.get_logger().info('every axis set to IDLE')
        else:
            self.get_logger().info('every axis left as it was: this bridge commanded none')
        super().destroy_node()

    # -- a twin ------------------------------------------------------------------------------
    def _twins(self):
        """Why another bridge commands these axes, or None."""
        twin = self.twin_in_domain()
        if twin:
            return twin
        if self.book.other_host_frames:
            node, command = self.book.other_host_last
            return (f'another host sends {command} to node {node} on '
                    f'{self.values["can_channel"]}: a second bridge on the bus')
        return None

    def check_twin(self):
        """While listening, a twin makes this bridge refuse (the timer ends with the
        listening; publish_diagnostics reports a later twin)."""
        reason = self._twins()
        if reason:
            self.refusal = reason
            self.get_logger().error(f'refusing to command any axis: {reason}; every axis is '
                                    'left as it was. Stop the other bridge, then this one')
            self.book.urgent = True
        elif time.monotonic() < self._listen_until_s:
            return
        self.listening = False
        self.destroy_timer(self._twin_timer)

    def _report_twin(self):
        """A twin that came after the listening is reported, not obeyed: the axes this
        bridge holds must not drop (their watchdogs) while the other runs."""
        reason = None if self.listening or self.refusal is not None else self._twins()
        if reason:
            self._twin_log.error(f'{reason}: stop the other one (this bridge commands on)')

    # -- CAN ---------------------------------------------------------------------------------
    def on_link_state(self, connected, message):
        """The link's thread: the adapter is open, or lost (its axes turn stale)."""
        self.book.urgent = True
        if connected:
            self.get_logger().info(message)
        else:
            self.get_logger().error(f'{message}; retrying every '
                                    f'{self.values["reconnect_period"]} s')

    def _send(self, *frames):
        """The frames onto the bus, in one write where the link can (slcan); none while it
        listens for a twin or after it refused."""
        if self.listening or self.refusal is not None:
            return False
        if not frames:
            return True
        msgs = [can.Message(arbitration_id=arbitration, data=data, is_extended_id=False,
                            is_remote_frame=rtr) for arbitration, data, rtr in frames]
        if not self.link.write(*msgs):
            if self.link.connected:  # a lost bus is reported once, by on_link_state
                self._send_failed_log.error(f'CAN send failed: {self.link.last_send_error}')
            return False
        now = time.monotonic()
        for _, data, _ in frames:
            self.book.count_frame(len(data), now)
        return True

    def _idle_every_axis(self):
        self._send(*[cs.set_axis_requested_state(axis.node_id, AxisState.IDLE)
                     for axis in self.axes.values()])

    def on_frame(self, msg):
        """The CAN thread: into the book, and the requests it calls for onto the bus."""
        self._send(*self.book.receive(msg.arbitration_id, msg.data, time.monotonic(),
                                      msg.is_extended_id, msg.is_remote_frame,
                                      msg.is_error_frame))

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
            self._rejected_log.error(f'joint_commands rejected, nothing sent: {error}')
            return
        if self.emergency_stop:
            return
        now = time.monotonic()
        frames = []
        for name, angle in targets.items():
            axis = self.axes[name]
            turns = axis.to_motor_turns(angle)
            if self.book.setpoint(name, turns, now):
                frames.append(cs.set_input_pos(axis.node_id, turns))
        self._send(*frames)

    def on_emergency_stop(self, msg):
        if msg.data and not self.emergency_stop:
            self._send(*[cs.estop(axis.node_id) for axis in self.axes.values()])
            self.book.set_enabled(self.axes, False)
            self.get_logger().warn('emergency stop: Estop sent to every axis')
        elif not msg.data and self.emergency_stop:
            self.get_logger().info('emergency stop released: call enable to re-arm')
        self.emergency_stop = bool(msg.data)

    async def on_enable(self, request, response):
        if not request.data:
            self.book.set_enabled(self.axes, False)
            self._idle_every_axis()
            response.success, response.message = True, 'every axis set to IDLE'
            return response
        if self.emergency_stop:
            response.success, response.message = False, 'emergency stop is active'
            return response
        await self._wait_until(lambda: not self.listening, TWIN_LISTEN_S + 1.0)
        if self.refusal is not None:
            response.success, response.message = False, f'refused: {self.refusal}'
            return response
        # just after start-up no heartbeat has come yet: give the axes a moment to speak
        await self._wait_until(self.book.all_heard, self.values['enable_timeout'] / 2)
        if not self.link.connected:
            response.success = False
            response.message = f'CAN bus not open: {self.link.last_error or "not yet"}'
            return response
        live = self.book.live(time.monotonic())
        for board in sorted({self.axes[n].node_id // 2 for n in live}):
            node = next(self.axes[n].node_id for n in live if self.axes[n].node_id // 2 == board)
            self._send(cs.clear_errors(node))
        for name in live:
            axis = self.axes[name]
            hold = self.book.hold_position(name, time.monotonic())  # hold, do not jump
            self._send(cs.set_controller_modes(axis.node_id, cs.ControlMode.POSITION,
                                               INPUT_MODES[self.values['input_mode']]))
            if hold is not None:
                self._send(cs.set_input_pos(axis.node_id, hold))
            self._send(cs.set_axis_requested_state(axis.node_id, AxisState.CLOSED_LOOP_CONTROL))
        await self._wait_until(lambda: all(self.book.in_closed_loop(n) for n in live),
                               self.values['enable_timeout'])
        up = [name for name in live if self.book.in_closed_loop(name)]
        self.book.set_enabled(up, True)
        failed = [f'{name} ({self.book.failure(name, live)})' for name in self.axes
                  if name not in up]
        response.success = not failed
        response.message = ('every axis in closed loop' if not failed
                            else 'not enabled: ' + '; '.join(failed))
        if response.success:
            self.get_logger().info(f'enable: {response.message}')
        else:
            self.get_logger().warn(f'enable: {response.message}')
        return response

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
    def publish_joint_states(self):
        """Fresh axes only; effort (when polled) is NaN for an axis whose Iq is not fresh."""
        now = time.monotonic()
        rate = self.values['effort_rate_hz']
        iq_age_limit = max(3.0 / rate, self.values['heartbeat_timeout']) if rate else None
        names, positions, velocities, efforts, newest = self.book.joint_sample(now, iq_age_limit)
        if names:
            stamp = self.get_clock().now().nanoseconds - round((now - newest) * 1e9)
            self.joint_pub.publish(joint_state_msg(stamp, names, positions, velocities, efforts))

    def keep_alive(self):
        changes, due = self.book.keepalive(time.monotonic(), self.values['keepalive_period'])
        for name, stale in changes:
            node = self.axes[name].node_id
            if stale:
                self.get_logger().error(f'{name} (node {node}) is stale: no heartbeat; not '
                                        f'commanded while it lasts')
            else:
                self.get_logger().info(f'{name} (node {node}) heard again')
        self._send(*[cs.set_input_pos(self.axes[name].node_id, turns) for name, turns in due])

    def poll_iq(self):
        self._send(*[cs.get_request(self.axes[name].node_id, Cmd.GET_IQ, self.values['firmware'])
                     for name in self.book.live(time.monotonic())])

    def poll_positions_before_closed_loop(self):
        self._send(*[cs.get_request(self.axes[name].node_id, Cmd.GET_ENCODER_COUNT)
                     for name in self.book.needs_encoder_count(time.monotonic())])

    def check_urgent(self):
        if self.book.urgent:
            self.book.urgent = False
            self.publish_diagnostics()

    def publish_diagnostics(self):
        """Also asks every live axis for its bus voltage: the answers show in the next report."""
        now = time.monotonic()
        self._report_twin()
        statuses = [(f'odrive_bridge: {name}', f'node {axis.node_id}',
                     *self.book.report(name, now)) for name, axis in self.axes.items()]
        rate = self.book.traffic(now, DIAGNOSTICS_PERIOD_S)
        bitrate = self.values['can_bitrate']
        typical, worst = cs.bus_load(rate, bitrate, 'typical'), cs.bus_load(rate, bitrate, 'worst')
        if self.refusal is not None:
            level, message = 'ERROR', f'refuses to command any axis: {self.refusal}'
        elif not self.link.connected:
            level, message = 'ERROR', self.link.last_error or 'not open yet'
        else:
            level = 'WARN' if worst > 0.8 else 'OK'
            message = f'bus load {100 * typical:.0f}-{100 * worst:.0f} %'
        effort = ('NaN: firmware 0.5.4 reports no measured Iq'
                  if self.values['firmware'] == '0.5.4' else
                  f'Get_Iq at {self.values["effort_rate_hz"]} Hz')
        statuses.append(('odrive_bridge: bus', self.values['can_channel'], level, message,
                         {'effort': effort,
                          'frames_per_s': f'{sum(rate.values()):.0f}',
                          'bus_load_typical_pct': f'{100 * typical:.1f}',
                          'bus_load_worst_pct': f'{100 * worst:.1f}',
                          'reconnects': self.link.reconnects,
                          'send_failures': self.link.send_failures,
                          'malformed_frames': self.link.malformed_frames,
                          'invalid_frames': self.book.invalid_frames,
                          'foreign_frames': self.book.foreign_frames,
                          'other_host_frames': self.book.other_host_frames,
                          'rejected_commands': self.rejected,
                          'emergency_stop': self.emergency_stop}))
        self.diagnostics_pub.publish(diagnostic_array(
            time_from_ns(self.get_clock().now().nanoseconds), statuses))
        self._send(*[cs.get_request(self.axes[name].node_id, Cmd.GET_BUS_VOLTAGE_CURRENT,
                                    self.values['firmware'])
                     for name in self.book.live(now)])


def main(args=None):
    run_node(OdriveBridgeNode, args)


if __name__ == '__main__':
    main()
