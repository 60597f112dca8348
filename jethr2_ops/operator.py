"""operator: the terminal console for the person next to the robot.

    operator        # live: phase, attitude, height, fans, batteries, links, warnings

Keys: space = e-stop (latched; r releases it, after a y to confirm), a = arm (the controller,
then fan_bridge), t = takeoff, l = land, d = disarm (both), q = quit (the e-stop stays as it
is). Each refusal shows with its reason. It opens no device: it talks to the stack through
its topics and services, in the Textual terminal UI.
"""
import argparse
import sys
import threading
import time
from typing import ClassVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import BatteryState, Imu, JointState, Range
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.widgets import Static

from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.cli import HelpFormatter
from jethr2_msgs_py.ros_node import level_name
from jethr2_ops.console import Readings, lines

FAN_BRIDGE_ARM = '/fan_bridge/arm'
REFRESH_S = 0.1
CALL_TIMEOUT_S = 5.0
FAN_BRIDGE_ARM_TRIES = 10  # it arms once the controller's zero-thrust commands are fresh


def parse(argv):
    parser = argparse.ArgumentParser(prog='operator', description=__doc__.split('\n\n')[0],
                                     formatter_class=HelpFormatter)
    return parser.parse_args(remove_ros_args(argv)[1:])


class StackLink:
    """The console's ROS node, spun in a thread of its own: readings in, commands out."""

    def __init__(self, args=None):
        self.context = Context()
        rclpy.init(args=args, context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('operator', context=self.context)
        self.readings = Readings()
        self.lock = threading.Lock()
        node = self.node
        node.create_subscription(DiagnosticArray, contract.TOPIC_CONTROLLER_STATUS,
                                 self.on_status, qos.STATES_SUBSCRIBE)
        node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                 self.on_diagnostics, 50)
        node.create_subscription(JointState, contract.TOPIC_FAN_STATES, self.on_fan_states,
                                 qos.STATES_SUBSCRIBE)
        node.create_subscription(BatteryState, contract.TOPIC_FAN_BATTERY, self.on_battery,
                                 qos.STATES_SUBSCRIBE)
        for topic, msg_type, link, profile in (
                (contract.TOPIC_IMU, Imu, 'IMU', qos.SENSOR_SUBSCRIBE),
                (contract.TOPIC_RANGE, Range, 'range', qos.RANGE_SUBSCRIBE),
                (contract.TOPIC_JOINT_STATES, JointState, 'joint states', qos.STATES_SUBSCRIBE)):
            node.create_subscription(msg_type, topic, self._heard(link), profile)
        self.estop_pub = node.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP, qos.LATCHED)
        self.clients = {name: node.create_client(kind, service) for name, kind, service in (
            ('arm', SetBool, '/' + contract.SERVICE_ARM),
            ('fan_bridge_arm', SetBool, FAN_BRIDGE_ARM),
            ('takeoff', Trigger, '/' + contract.SERVICE_TAKEOFF),
            ('land', Trigger, '/' + contract.SERVICE_LAND))}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(node)
        self.thread = threading.Thread(target=self._spin, daemon=True, name='ros')
        self.thread.start()

    def _spin(self):
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # shut down under it
                return

    def close(self):
        self.context.try_shutdown()
        self.thread.join(timeout=5.0)
        self.executor.shutdown()
        self.node.destroy_node()

    def snapshot_lines(self):
        with self.lock:
            return lines(self.readings, time.monotonic())

    # -- readings --------------------------------------------------------------------------
    def _heard(self, link):
        def on_message(_msg):
            with self.lock:
                self.readings.heard_s[link] = time.monotonic()
        return on_message

    def on_status(self, msg):
        with self.lock:
            for status in msg.status:
                self.readings.status = {kv.key: kv.value for kv in status.values}

    def on_fan_states(self, msg):
        with self.lock:
            self.readings.heard_s['fan states'] = time.monotonic()
            self.readings.fan_thrusts_n = dict(zip(msg.name, msg.effort))

    def on_battery(self, msg):
        with self.lock:
            self.readings.fan_pack_v = msg.voltage

    def on_diagnostics(self, msg):
        with self.lock:
            volts = []
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if level_name(status) != 'OK':
                    self.readings.warn(status.name, status.message)
                else:
                    self.readings.clear(status.name)
                if 'bus_voltage_v' in values:
                    volts.append(float(values['bus_voltage_v']))
                if status.name == 'odrive_bridge: bus' and 'bus_load_worst_pct' in values:
                    self.readings.can_load_pct = float(values['bus_load_worst_pct'])
            if volts:
                self.readings.motor_pack_v = min(volts)

    # -- commands --------------------------------------------------------------------------
    def estop(self, active):
        self.estop_pub.publish(Bool(data=active))
        with self.lock:
            self.readings.estop = active
            self.readings.answer('e-stop sent: latched' if active else 'e-stop released')

    def call(self, name, value=None, then=None):
        """A service call in the background; its answer (or refusal) is shown."""
        client = self.clients[name]
        request = client.srv_type.Request()
        if value is not None:
            request.data = value
        label = name.replace('_', ' ') + ('' if value in (None, True) else ' false')
        if not client.service_is_ready():
            self._say(f'{label}: no service (is the stack running?)')
            return
        future = client.call_async(request)

        def answered(done):
            result = done.result()
            self._say(f'{label}: {"ok" if result.success else "refused"}: {result.message}')
            if result.success and then is not None:
                then()
        future.add_done_callback(answered)

    def _say(self, text):
        with self.lock:
            self.readings.answer(text)

    def arm(self):
        """The controller first: fan_bridge arms on its zero-thrust commands."""
        self.call('arm', True, then=lambda: self._arm_fan_bridge(FAN_BRIDGE_ARM_TRIES))

    def _arm_fan_bridge(self, tries):
        client = self.clients['fan_bridge_arm']
        future = client.call_async(SetBool.Request(data=True))

        def answered(done):
            result = done.result()
            if result.success or tries <= 1:
                self._say(f'fan_bridge arm: {"ok" if result.success else "refused"}: '
                          f'{result.message}')
            else:
                timer = self.node.create_timer(0.2, lambda: (self.node.destroy_timer(timer),
                                                             self._arm_fan_bridge(tries - 1)))
        future.add_done_callback(answered)

    def disarm(self):
        self.call('arm', False)
        self.call('fan_bridge_arm', False)


class OperatorApp(App):
    TITLE = 'Jet-HR2 operator'
    BINDINGS: ClassVar = [Binding('space', 'estop', 'E-STOP'), Binding('a', 'arm', 'arm'),
                Binding('t', 'takeoff', 'takeoff'), Binding('l', 'land', 'land'),
                Binding('d', 'disarm', 'disarm'), Binding('r', 'release', 'release'),
                Binding('y', 'confirm', 'yes', show=False), Binding('q', 'quit', 'quit')]

    def __init__(self, link):
        super().__init__()
        self.link = link
        self.releasing = False
        # held, not queried: a refresh timed against a loaded machine's mount found no
        # '#live' on the screen yet, and its exception ended the console
        self.live = Static(id='live')

    def compose(self) -> ComposeResult:
        yield self.live

    def on_mount(self):
        self.refresh_view()
        self.set_interval(REFRESH_S, self.refresh_view)

    def refresh_view(self):
        text = '\n'.join(self.link.snapshot_lines())
        if self.releasing:
            text += '\n\nRelease the e-stop? y = yes, any other action = no'
        self.live.update(text)

    def action_estop(self):
        self.releasing = False
        self.link.estop(True)

    def action_release(self):
        self.releasing = True

    def action_confirm(self):
        if self.releasing:
            self.releasing = False
            self.link.estop(False)

    def _action(self, do):
        self.releasing = False
        do()

    def action_arm(self):
        self._action(self.link.arm)

    def action_takeoff(self):
        self._action(lambda: self.link.call('takeoff'))

    def action_land(self):
        self._action(lambda: self.link.call('land'))

    def action_disarm(self):
        self._action(self.link.disarm)


def main(argv=None):
    argv = sys.argv if argv is None else argv
    parse(argv)
    link = StackLink(argv)
    try:
        OperatorApp(link).run()
    finally:
        link.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
