"""preflight: checks the live stack before a flight and prints the checklist.

    preflight                          # watch the stack for 3 s, check, write preflight.json
    preflight --params-file my.yaml    # also: the controller runs with these parameters
    preflight --estop-test             # also: the e-stop path (robot on its stand or tether)
    preflight --interactive            # also: the IMU's mounting signs, tipping the robot

It only listens, through the nodes' topics and diagnostics and the ROS graph: it opens no
device, and commands nothing, but with --estop-test the e-stop (which also idles every
ODrive axis: the legs go limp) and its release, after which it disarms the controller and
fan_bridge. Exit 0 when no item FAILs, 1 when one does, 2 on a bad option.
"""
import argparse
import functools
import json
import sys
import threading
import time
from pathlib import Path

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import BatteryState, Imu, JointState, Range
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from jethr2_control.config import ControllerConfig
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_msgs_py import contract, qos, resources
from jethr2_msgs_py.cli import HelpFormatter
from jethr2_msgs_py.convert import ns_from_time
from jethr2_msgs_py.params import SCHEDULING_PARAMETERS
from jethr2_msgs_py.robot_model import RobotModel, load_postures
from jethr2_msgs_py.ros_node import level_name, take_pending
from jethr2_ops import preflight_checks as checks

DIAGNOSTICS = ('odrive_bridge', 'fan_bridge', 'range_driver', 'imu_driver')
FAN_BRIDGE_ARM = '/fan_bridge/arm'
SCHEDULING = {spec.name for spec in SCHEDULING_PARAMETERS}
REFUSING = 'refuses to'  # the bridges' report of a twin in the domain
ESTOP_NODES = ('fan_bridge', 'tvc_controller')
REPORT_WAIT_S = 2.0  # for a node to report the e-stop, and its release
SIGN_TEST_HOLD_S = 0.5  # standing still before each prompt
SIGN_TEST_SAMPLES = 100  # 0.4 s of the INS550
CATCH_UP_S = 15.0  # for the samples stamped up to a moment to be taken
# the IMU's 250 Hz for the whole window, however late this process spins: reliable, for
# a sample lost on a loaded computer's loopback would count against the sensor's rate
DEEP = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
# the streams of which the newest is enough (250 Hz each): what was missed is dropped, not
# queued, so that a loaded computer does not leave the checks seconds behind
NEWEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def parse(argv):
    parser = argparse.ArgumentParser(prog='preflight', description=__doc__.split('\n\n')[0],
                                     formatter_class=HelpFormatter)
    parser.add_argument('--window', type=float, default=3.0, metavar='S',
                        help='how long to watch the stack [s]')
    parser.add_argument('--params-file', metavar='YAML',
                        help="tvc_controller's params file: the running controller must have "
                        'its values (and the defaults for the rest)')
    parser.add_argument('--estop-test', action='store_true',
                        help='publish the e-stop, see fan_bridge and tvc_controller latch it, '
                        'release it and disarm both; the ODrive axes go to Estop too')
    parser.add_argument('--interactive', action='store_true',
                        help="the IMU's mounting-sign test: asks you to tip the robot")
    parser.add_argument('--out', default='preflight.json', metavar='FILE',
                        help='where the checklist is written as JSON')
    parser.add_argument('--discovery', type=float, default=4.0, metavar='S',
                        help='how long to let the graph fill before the checks [s]')
    args = parser.parse_args(remove_ros_args(argv)[1:])
    if not 0.5 <= args.window <= 60.0:
        parser.error('--window must be within [0.5, 60] s')
    if not 0.0 <= args.discovery <= 30.0:
        parser.error('--discovery must be within [0, 30] s')
    if args.params_file:
        try:
            controller_values(args.params_file)
        except (OSError, ValueError, TypeError, AttributeError) as error:
            parser.error(f'--params-file {args.params_file}: {error}')
    return args


class Watch:
    """The subscriptions of the checks: everything they read, as it comes."""

    def __init__(self, node):
        self.node = node
        self.clock = node.get_clock()
        self.observed = checks.Observed(0.0)
        self.recording = False
        self.imu_buffer = []  # every sample, recording or not (the sign test reads them)
        # {node: (phase, header stamp ns)} as first reported: the e-stop's latency is the
        # node's, not this process's queue
        self.reported = {}
        self.imu_subscription = node.create_subscription(Imu, contract.TOPIC_IMU, self.on_imu, DEEP)
        node.create_subscription(Range, contract.TOPIC_RANGE, self.on_range, DEEP)
        node.create_subscription(JointState, contract.TOPIC_JOINT_STATES, self.on_joints, NEWEST)
        node.create_subscription(BatteryState, contract.TOPIC_FAN_BATTERY, self.on_battery,
                                 qos.STATES_SUBSCRIBE)
        node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                 self.on_diagnostics, 50)
        node.create_subscription(DiagnosticArray, contract.TOPIC_CONTROLLER_STATUS,
                                 self.on_controller_status, NEWEST)
        node.create_subscription(DiagnosticArray, contract.TOPIC_CONTROLLER_PARAMETERS,
                                 self.on_controller_parameters, qos.LATCHED)

    def on_imu(self, msg, info):
        """info: the middleware's message info; its reception time is when the sample came,
        however long it then waited for this process to take it."""
        o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        received = info.get('received_timestamp') if isinstance(info, dict) else None
        self.imu_buffer.append(checks.ImuReading(
            ns_from_time(msg.header.stamp), received or self.clock.now().nanoseconds,
            (o.x, o.y, o.z, o.w), (w.x, w.y, w.z), (a.x, a.y, a.z)))
        if self.recording:
            self.observed.imu.append(self.imu_buffer[-1])

    def on_range(self, msg):
        if self.recording:
            self.observed.ranges.append((ns_from_time(msg.header.stamp), msg.range))

    def on_joints(self, msg):
        self.observed.joint_positions.update(zip(msg.name, msg.position))

    def on_battery(self, msg):
        if self.recording:
            self.observed.fan_pack_v.append(msg.voltage)

    def on_diagnostics(self, msg):
        for status in msg.status:
            if status.message.startswith(REFUSING):  # a twin that stood back, not the device
                if f'{status.name}: {status.message}' not in self.observed.refusals:
                    self.observed.refusals.append(f'{status.name}: {status.message}')
                continue
            if status.name == 'fan_bridge':
                phase = next((kv.value for kv in status.values if kv.key == 'phase'), None)
                if phase != self.reported.get('fan_bridge', (None,))[0]:
                    self.reported['fan_bridge'] = (phase, ns_from_time(msg.header.stamp))
            self.observed.statuses[status.name] = checks.Status(
                level_name(status), status.message,
                {kv.key: kv.value for kv in status.values})

    def on_controller_status(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if 'phase' in values and values['phase'] != self.controller_phase:
                self.reported['tvc_controller'] = (values['phase'], ns_from_time(msg.header.stamp))

    def on_controller_parameters(self, msg):
        for status in msg.status:
            self.observed.controller_parameters = {kv.key: kv.value for kv in status.values}

    def spin_once(self):
        """The IMU's samples taken in one go (a wake-up of the executor for each would keep a
        loaded computer's preflight behind the stream), then one of the rest."""
        for msg, info in take_pending(self.imu_subscription):
            self.on_imu(msg, info)
        rclpy.spin_once(self.node, timeout_sec=0.02)

    def imu_only(self):
        """Every subscription but the IMU's ends: the sign test reads the IMU alone, and on a
        loaded computer the other streams would keep this process behind it."""
        for subscription in list(self.node.subscriptions):
            if subscription is not self.imu_subscription:
                self.node.destroy_subscription(subscription)

    @property
    def controller_phase(self):
        return self.reported.get('tvc_controller', (None,))[0]

    def fan_bridge_phase(self):
        status = self.observed.statuses.get('fan_bridge')
        return status.values.get('phase') if status else None


def spin_for(watch, seconds, until=None):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        watch.spin_once()
        if until is not None and until():
            return True
    return until() if until is not None else True


def graph(node, observed):
    observed.nodes = [name for name, _ in node.get_node_names_and_namespaces()
                      if name != node.get_name()]
    for topic in checks.COMMAND_TOPICS:
        observed.publishers[topic] = [
            info.node_name for info in node.get_publishers_info_by_topic(
                node.resolve_topic_name(topic))]


def estop_test(node, watch):
    """(latencies, released, skipped): the e-stop published, the time until fan_bridge and
    tvc_controller report it, then released, and both disarmed."""
    phase = watch.controller_phase
    if phase not in (None, 'disarmed', 'armed'):
        return {}, {}, f'tvc_controller is {phase}: the e-stop test needs a standing robot'
    if watch.fan_bridge_phase() == 'emergency_stop':
        return {}, {}, 'the e-stop is already latched: it is left as it is'
    publisher = node.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP, qos.LATCHED)
    spin_for(watch, 2.0, lambda: publisher.get_subscription_count() >= 3)
    published_ns = node.get_clock().now().nanoseconds
    publisher.publish(Bool(data=True))

    def latched():
        return all(watch.reported.get(n, (None,))[0] == 'emergency_stop' for n in ESTOP_NODES)
    spin_for(watch, REPORT_WAIT_S, latched)
    latencies = {n: (watch.reported[n][1] - published_ns) * 1e-9
                 if watch.reported.get(n, (None,))[0] == 'emergency_stop' else None
                 for n in ESTOP_NODES}
    publisher.publish(Bool(data=False))
    for service in ('/' + contract.SERVICE_ARM, FAN_BRIDGE_ARM):
        call(watch, service, False)
    released = {}

    def left():
        released['fan_bridge'] = watch.fan_bridge_phase() == 'disarmed'
        released['tvc_controller'] = watch.controller_phase == 'disarmed'
        return all(released.values())
    spin_for(watch, REPORT_WAIT_S, left)
    return latencies, released, ''


def call(watch, service, value, timeout_s=3.0):
    node = watch.node
    client = node.create_client(SetBool, service)
    try:
        if not client.wait_for_service(timeout_sec=timeout_s):
            return None
        future = client.call_async(SetBool.Request(data=value))
        spin_for(watch, timeout_s, future.done)
        return future.result() if future.done() else None
    finally:
        node.destroy_client(client)


def answered(watch, ask, prompt):
    """ask(prompt) in a thread while this node spins on, so that no sample waits behind the
    operator; the ROS time of the answer."""
    thread = threading.Thread(target=ask, args=(prompt,), daemon=True)
    thread.start()
    while thread.is_alive():
        watch.spin_once()
    return watch.node.get_clock().now().nanoseconds


def reached(buffer, stamp_ns, count=1):
    """Whether count samples stamped at or after stamp_ns have been taken."""
    return sum(1 for r in buffer[-count:] if r.stamp_ns >= stamp_ns) >= count


def sign_test(node, watch, ask):
    """Each tip: the samples just before the prompt, those while the robot was being tipped,
    and those held tipped after the answer, SIGN_TEST_SAMPLES of each still phase (counted,
    not timed: a loaded computer may give the drivers no time for a while)."""
    rows = []
    buffer = watch.imu_buffer
    for tip in checks.TIPS:
        spin_for(watch, SIGN_TEST_HOLD_S)
        prompted = node.get_clock().now().nanoseconds
        spin_for(watch, CATCH_UP_S, functools.partial(reached, buffer, prompted))
        before = [r for r in buffer if r.stamp_ns < prompted][-SIGN_TEST_SAMPLES:]
        held = answered(watch, ask, f'{tip.prompt}, then press Enter')
        spin_for(watch, CATCH_UP_S, functools.partial(reached, buffer, held, SIGN_TEST_SAMPLES))
        during = [r for r in buffer if prompted <= r.stamp_ns < held]
        after = [r for r in buffer if r.stamp_ns >= held][:SIGN_TEST_SAMPLES]
        rows.append(checks.check_tip(tip, before, during, after))
        answered(watch, ask, 'Set it back upright on its feet, then press Enter')
    return rows


def expectations(posture_name, postures_file):
    postures, _ = load_postures(resources.config_path(postures_file))
    posture = postures[posture_name]
    urdf = resources.urdf_path().read_text()
    roll, pitch, distance = checks.standing(RobotModel(urdf), urdf, posture.joint_positions)
    axes = load_joint_axes(resources.config_path('joints.yaml'), contract.JOINT_NAMES)
    return checks.Expected(posture_name, posture.joint_positions,
                           {name: axis.limits for name, axis in axes.items()},
                           roll, pitch, distance)


def controller_values(params_file):
    """The controller's parameters in the file (not the process's scheduling, which
    controller/parameters does not carry); a ValueError for a name the node does not have."""
    values = checks.load_params_file(params_file)
    ControllerConfig.from_mapping({k: v for k, v in values.items() if k not in SCHEDULING})
    return {k: v for k, v in values.items() if k not in SCHEDULING}


def running_config(published):
    """The running controller's configuration as controller/parameters gives it (the
    defaults where it gave nothing readable): its posture and IMU timeout are the checks'."""
    try:
        return ControllerConfig.from_mapping(
            {name: yaml.safe_load(text) for name, text in (published or {}).items()})
    except (ValueError, TypeError, yaml.YAMLError):
        return ControllerConfig()


def wanted_parameters(params_file):
    return {**ControllerConfig().as_dict(), **controller_values(params_file)}


def print_rows(rows, out=sys.stdout):
    width = max(len(row.item) for row in rows)
    for row in rows:
        print(f'{row.verdict:4}  {row.item:{width}}  {row.value}', file=out)
        if row.action and row.verdict != checks.PASS:
            print(f'{"":4}  {"":{width}}  -> {row.action}', file=out)


def ask_on_terminal(prompt):
    print(prompt, flush=True)
    sys.stdin.readline()


def run(node, args, ask=ask_on_terminal):
    watch = Watch(node)
    spin_for(watch, args.discovery,
             lambda: watch.observed.controller_parameters is not None and
             all(any(k.startswith(d) for k in watch.observed.statuses) for d in DIAGNOSTICS))
    watch.recording = True
    spin_for(watch, args.window)
    watch.recording = False
    observed = watch.observed
    observed.window_s = args.window
    graph(node, observed)
    config = running_config(observed.controller_parameters)
    expected = expectations(config.posture, config.postures_file)
    rows = [*checks.check_imu(observed, expected, config.imu_timeout_s),
            *checks.check_range(observed, expected),
            *checks.check_odrive(observed, expected),
            *checks.check_fans(observed),
            *checks.check_domain(observed)]
    if args.params_file:
        rows += checks.check_parameters(observed.controller_parameters,
                                        wanted_parameters(args.params_file))
    if args.estop_test:
        rows += checks.check_estop(*estop_test(node, watch))
    else:
        rows += checks.check_estop({}, {}, asked=False)
    if args.interactive:
        watch.imu_only()
        rows += sign_test(node, watch, ask)
    return rows


def main(argv=None):
    argv = sys.argv if argv is None else argv
    args = parse(argv)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('preflight')
    try:
        rows = run(node, args)
    except KeyboardInterrupt:
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print_rows(rows)
    passed, warned, failed = checks.summary(rows)
    print(f'\n{passed} PASS, {warned} WARN, {failed} FAIL: '
          + ('ready for the operator\'s own checks' if not failed else 'do not fly'))
    Path(args.out).write_text(json.dumps(
        {'passed': passed, 'warned': warned, 'failed': failed,
         'rows': [row.as_dict() for row in rows]}, indent=2) + '\n')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
