"""fan_bridge: thrust commands to the four ducted-fan ESCs through a Pololu Maestro.

The safety logic is jethr2_hw.fans.safety.FanSafety; this node wires it: fan_commands and
emergency_stop in, the arm service, an output timer that writes the pulses (and
fan_states: thrust actually commanded after every limit), diagnostics. An e-stop is
written out at once, not at the next period; on exit every channel gets the minimum pulse.
"""
import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import BatteryState, JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from jethr2_hw.fans.maestro import ANALOG_CHANNELS, ANALOG_FULL_SCALE, MaestroBackend
from jethr2_hw.fans.safety import FanPhase, FanSafety
from jethr2_hw.fans.thrust_curve import load_curves
from jethr2_hw.links import SerialLink
from jethr2_msgs_py import contract, qos, resources
from jethr2_msgs_py.convert import JointStateWriter, named_values, time_from_ns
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

PARAMETERS = (
    ParamSpec('port', '/dev/ttyACM0', 'serial port of the Maestro (its command port)'),
    ParamSpec('baud', 115200, 'baud rate (the Maestro USB command port ignores it)',
              choices=(9600, 57600, 115200, 230400)),
    ParamSpec('channels', [0, 1, 2, 3],
              f'Maestro channel of each fan, in the order {", ".join(contract.FAN_NAMES)}'),
    ParamSpec('maestro_protocol', 'compact', 'Maestro serial protocol',
              choices=('compact', 'pololu')),
    ParamSpec('maestro_device', 12, 'device number of the Pololu protocol', 0, 127),
    ParamSpec('calibration_file', 'fans.yaml', 'thrust vs pulse tables: a path or a name in '
              'config/'),
    ParamSpec('pwm_min_us', 1000.0, 'minimum (idle) pulse: disarmed, e-stop, exit [us]',
              800.0, 1500.0),
    ParamSpec('pwm_max_us', 2000.0, 'no pulse above this ever leaves the node [us]',
              1500.0, 2200.0),
    ParamSpec('command_timeout', 0.2, 'no fan_commands for this long starts the ramp-down [s]',
              0.02, 5.0),
    ParamSpec('failsafe_ramp_n_per_s', 40.0, 'thrust ramp-down rate after a timeout [N/s]',
              1.0, 1000.0),
    ParamSpec('slew_limit_n_per_s', 200.0, 'fastest change of a fan thrust when armed [N/s]',
              1.0, 10000.0),
    ParamSpec('output_rate_hz', 100.0, 'pulse updates per second while no command comes in '
              '(the timeout ramp, disarmed); with output_on_command the commands pace them',
              10.0, 500.0),
    ParamSpec('output_on_command', True, 'write the pulses as each fan_commands arrives, not at '
              'the next output period (which adds up to one period of latency)'),
    ParamSpec('voltage_compensation', False, 'compensate thrust for the fan battery voltage '
              '(sensor_msgs/BatteryState on fan_battery)'),
    ParamSpec('reconnect_period', 0.5, 'seconds between attempts to reopen a lost port',
              0.05, 60.0),
    ParamSpec('battery_channel', 4, 'Maestro analog input (set as an input in its settings) '
              'that reads the fan pack through a divider, published as fan_battery; -1: none',
              -1, max(ANALOG_CHANNELS)),
    ParamSpec('battery_divider_ratio', 11.0, 'pack voltage over the voltage at the input pin '
              '(11: 100 kOhm over 10 kOhm, 50.4 V full reads 4.58 V)', 1.0, 100.0),
    ParamSpec('battery_reference_v', 5.0, "the Maestro's 5 V line as measured: the analog "
              'inputs read 0-1023 for 0 V to it [V]', 4.0, 5.5),
    ParamSpec('battery_rate_hz', 10.0, 'fan pack readings per second', 0.5, 50.0),
)
DIAGNOSTICS_PERIOD_S = 1.0
# a fan pack reading outside this fraction of the curves' reference voltage is a broken
# monitor, not a battery: compensating for it would scale every pulse absurdly
PLAUSIBLE_BATTERY_FRACTION = (0.5, 1.5)


TWIN_LISTEN_S = 1.0  # at start-up, how long it looks for another fan_bridge before it opens
TWIN_CHECK_S = 0.1

class FanBridgeNode(LeanNode):
    INFO = NodeInfo(
        'fan_bridge', __doc__.split('\n')[0].partition(': ')[2], PARAMETERS,
        publishes=((contract.TOPIC_FAN_STATES, 'sensor_msgs/JointState', 'thrust after every limit'),
                   (contract.TOPIC_FAN_BATTERY, 'sensor_msgs/BatteryState', 'battery_rate_hz'),
                   (contract.TOPIC_DIAGNOSTICS, 'diagnostic_msgs/DiagnosticArray', '1 Hz')),
        subscribes=((contract.TOPIC_FAN_COMMANDS, 'sensor_msgs/JointState', 'effort = thrust [N]'),
                    (contract.TOPIC_EMERGENCY_STOP, 'std_msgs/Bool', 'idle at once, latched'),
                    (contract.TOPIC_FAN_BATTERY, 'sensor_msgs/BatteryState', 'with voltage_compensation')),
        services=((contract.SERVICE_FAN_BRIDGE_ARM, 'std_srvs/SetBool', 'arm at zero thrust, disarm'),))

    def __init__(self, **node_options):
        super().__init__('fan_bridge', **node_options)
        self.values = declare_parameters(self, PARAMETERS)
        channels = list(self.values['channels'])
        if len(channels) != len(contract.FAN_NAMES) or len(set(channels)) != len(channels):
            raise ValueError(f'channels needs {len(contract.FAN_NAMES)} distinct channels')
        if self.values['battery_channel'] in channels:
            raise ValueError(f'battery_channel {self.values["battery_channel"]} is a fan channel '
                             '(channels): the fan pack needs an input of its own, or -1')
        curves = load_curves(resources.config_path(self.values['calibration_file']),
                             contract.FAN_NAMES)
        self.safety = FanSafety(curves, self.values['pwm_min_us'], self.values['pwm_max_us'],
                                self.values['command_timeout'],
                                self.values['failsafe_ramp_n_per_s'],
                                self.values['slew_limit_n_per_s'])
        self.rejected = 0
        self._rejected_log = Throttled(self.get_logger())
        self._battery_log = Throttled(self.get_logger())
        self.rejected_battery = 0
        self.output = {}
        # the serial link's thread reports a lost or replugged device: one at a time
        self.lock = threading.RLock()
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_phase = None
        self._faults_seen = {}
        self.link = SerialLink(self.values['port'], self.values['baud'],
                               lambda data: self.backend.feed(data), self.on_link_state,
                               self.values['reconnect_period'])
        self.backend = MaestroBackend(self.link, zip(contract.FAN_NAMES, channels),
                                      self.values['maestro_protocol'],
                                      self.values['maestro_device'])
        self.state_pub = self.create_publisher(JointState, contract.TOPIC_FAN_STATES, qos.PUBLISH)
        self._fan_states = JointStateWriter(contract.FAN_NAMES)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, 10)
        self.create_subscription(JointState, contract.TOPIC_FAN_COMMANDS, self.on_fan_commands,
                                 qos.COMMANDS)
        self.create_subscription(Bool, contract.TOPIC_EMERGENCY_STOP, self.on_emergency_stop,
                                 qos.LATCHED)
        self.battery_pub = self.create_publisher(BatteryState, contract.TOPIC_FAN_BATTERY,
                                                 qos.PUBLISH)
        if self.values['battery_channel'] >= 0:
            self.create_timer(1.0 / self.values['battery_rate_hz'], self.read_battery,
                              clock=self._wall)
        if self.values['voltage_compensation']:
            self.create_subscription(BatteryState, contract.TOPIC_FAN_BATTERY, self.on_battery,
                                     qos.SENSOR_SUBSCRIBE)
        # ~/arm (/fan_bridge/arm): the controller's arm is /arm, in the same namespace
        self.create_service(SetBool, contract.SERVICE_FAN_BRIDGE_ARM, self.on_arm)
        self._output_timer = self.create_timer(1.0 / self.values['output_rate_hz'],
                                               self.on_output_timer, clock=self._wall)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=self._wall)
        # The port opens only once no twin showed in the domain for TWIN_LISTEN_S: two
        # bridges writing pulses to one Maestro would fight over the fans.
        self.refusal = None
        self._listen_until_s = time.monotonic() + TWIN_LISTEN_S
        self._twin_timer = self.create_timer(TWIN_CHECK_S, self.check_twin, clock=self._wall)

    def check_twin(self):
        twin = self.twin_in_domain()
        if twin:
            self.refusal = twin
            self.get_logger().error(f'refusing to open {self.values["port"]}: {self.refusal}; '
                                    'the fans are left as they are')
        elif time.monotonic() < self._listen_until_s:
            return
        else:
            self.link.start()
        self.destroy_timer(self._twin_timer)

    def _now(self):
        return self._wall.now().nanoseconds * 1e-9

    def destroy_node(self):
        """Every channel to the minimum pulse before the port closes (a bridge that refused
        never opened it)."""
        self.backend.write({fan: pulse for fan, (_, pulse) in self.safety.idle().items()})
        self.link.stop()
        if self.refusal is None:
            self.get_logger().info('every channel set to the minimum pulse')
        super().destroy_node()

    # -- inputs ------------------------------------------------------------------------------
    def on_link_state(self, connected, message):
        if connected:
            self.get_logger().info(message)
            self.backend.reset()
            self.write_output()  # a replugged Maestro starts with no pulses: idle at once
        else:
            with self.lock:
                self.safety.device_lost(message)
            if SerialLink.HELD_ELSEWHERE in message and self.refusal is None:
                self.refusal = (f'{self.values["port"]} is held by another process (a second '
                                'fan_bridge?)')  # the diagnostics' timer stops the link
            self.get_logger().error(f'{message}; disarmed')

    def on_fan_commands(self, msg):
        try:
            with self.lock:
                self.safety.command(named_values(msg, 'effort', contract.FAN_NAMES), self._now())
        except CommandError as error:
            self.rejected += 1
            self._rejected_log.error(f'fan_commands rejected: {error}')
            return
        if self.values['output_on_command']:
            self.write_output()
            # the timer writes only after a period without a command: ticking beside the
            # stream of commands it woke the node 100 times a second for nothing
            self._output_timer.reset()

    def on_emergency_stop(self, msg):
        with self.lock:
            self.safety.set_emergency_stop(msg.data)
        if msg.data:
            self.write_output()  # within this callback, not one output period later
            self.get_logger().warn('emergency stop: minimum pulse on every fan, latched')
        else:
            self.get_logger().info('emergency stop released: disarm, then arm, to fly again')
        self.publish_diagnostics()  # a change reported at once: the operator's check waits on it

    def on_battery(self, msg):
        """A voltage outside the band around the curves' reference (NaN: not measured, per
        BatteryState) is refused and counted; the last good one stays in use."""
        reference = next(iter(self.safety.curves.values())).reference_voltage_v
        low, high = (reference * f for f in PLAUSIBLE_BATTERY_FRACTION)
        if not low <= msg.voltage <= high:  # False for NaN too
            self.rejected_battery += 1
            self._battery_log.warn(f'fan_battery {msg.voltage} V refused: outside [{low:.1f}, '
                                   f'{high:.1f}] V')
            return
        self.safety.battery_voltage_v = msg.voltage

    def read_battery(self):
        """Publishes the reading the last request brought, and asks for the next."""
        channel = self.values['battery_channel']
        raw = self.backend.inputs.pop(channel, None)
        if raw is not None:
            pin_v = raw / ANALOG_FULL_SCALE * self.values['battery_reference_v']
            self.battery_pub.publish(fan_pack_state(
                self.get_clock().now().to_msg(), pin_v * self.values['battery_divider_ratio']))
        if self.link.connected:
            self.backend.poll_input(channel)

    def on_arm(self, request, response):
        if self.refusal is not None and request.data:
            response.success, response.message = False, f'refused: {self.refusal}'
            self.get_logger().warn(f'arm refused: {response.message}')
            return response
        with self.lock:
            response.success, response.message = self.safety.arm(request.data, self._now())
        if response.success:
            self.get_logger().info(f'arm: {response.message}')
        else:
            self.get_logger().warn(f'arm refused: {response.message}')
        return response

    # -- output ------------------------------------------------------------------------------
    def on_output_timer(self):
        """A period without a command (with output_on_command, each one resets the timer):
        the ramp after a timeout and the idle pulses need the timer, a stream of commands
        does not."""
        self.write_output()

    def write_output(self):
        with self.lock:
            self.output = self.safety.step(self._now())
            self.backend.write({fan: pulse for fan, (_, pulse) in self.output.items()})
        stamp = self.get_clock().now().nanoseconds
        self.state_pub.publish(self._fan_states.named(
            stamp, 'effort', {fan: thrust for fan, (thrust, _) in self.output.items()}))
        phase = (self.safety.phase, self.safety.reason)
        if phase != self._last_phase:
            self._last_phase = phase
            if self.safety.phase in (FanPhase.EMERGENCY_STOP, FanPhase.TIMEOUT_RAMP):
                self.get_logger().warn(f'{self.safety.phase.value}: {self.safety.reason}')
            else:
                self.get_logger().info(f'{self.safety.phase.value}: {self.safety.reason}')

    def publish_diagnostics(self):
        """Also asks the device for its errors: what it answers shows in the next report."""
        phase = self.safety.phase
        faults = self.backend.faults()
        new = [name for name, count in faults.items() if count > self._faults_seen.get(name, 0)]
        self._faults_seen = faults
        if new:
            self.get_logger().warn(f'{self.backend.name} reported: {", ".join(new)} (on any '
                                   f'error it sends every channel to its home position)')
        if self.refusal is not None:
            if self.link.running:
                self.link.stop()  # it never opened the port: nothing to set idle
            level, message = 'ERROR', f'refuses to drive the fans: {self.refusal}'
        elif not self.link.connected:
            level, message = 'ERROR', self.link.last_error or 'not connected'
        elif phase in (FanPhase.EMERGENCY_STOP, FanPhase.TIMEOUT_RAMP):
            level, message = 'ERROR' if phase == FanPhase.EMERGENCY_STOP else 'WARN', self.safety.reason
        elif new:
            level, message = 'WARN', f'{self.backend.name} reported: {", ".join(new)}'
        else:
            level, message = 'OK', self.safety.reason
        self.backend.poll()
        values = {'phase': phase.value, 'port': self.values['port'],
                  'backend': self.backend.name, 'rejected_commands': self.rejected,
                  'rejected_battery_states': self.rejected_battery,
                  'unexpected_device_bytes': self.backend.unexpected_bytes,
                  'reconnects': self.link.reconnects,
                  'device_errors': ', '.join(f'{n} x{c}' for n, c in faults.items()) or 'none',
                  'battery_voltage_v': self.safety.battery_voltage_v or 'not compensated'}
        for fan, (thrust, pulse) in self.output.items():
            values[f'{fan}_thrust_n'] = f'{thrust:.2f}'
            values[f'{fan}_pulse_us'] = f'{pulse:.1f}'
        self.diagnostics_pub.publish(diagnostic_array(
            time_from_ns(self.get_clock().now().nanoseconds),
            [('fan_bridge', self.values['port'], level, message, values)]))


def fan_pack_state(stamp, voltage_v):
    """The fan pack as BatteryState: the voltage is all the divider measures (NaN fields are
    the message's way of saying not measured)."""
    msg = BatteryState()
    msg.header.stamp = stamp
    msg.voltage = float(voltage_v)
    msg.current = msg.charge = msg.capacity = msg.percentage = math.nan
    msg.temperature = math.nan
    msg.design_capacity = math.nan
    msg.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
    msg.present = True
    msg.location = 'fan pack'
    return msg


def main(args=None):
    run_node(FanBridgeNode, args)


if __name__ == '__main__':
    main()
