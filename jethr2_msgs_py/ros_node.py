"""Node-layer helpers shared by every Jet-HR2 node: parameters declared from ParamSpecs
with descriptors and ranges, diagnostics messages, and the main() of the ROS 2 examples."""
import copy
import gc
import math
import signal
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration, Infinite
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSCompatibility, qos_check_compatible
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.timer import Timer

from jethr2_msgs_py.node_cli import check_arguments
from jethr2_msgs_py.params import SCHEDULING_PARAMETERS
from jethr2_msgs_py.scheduling import set_cpu_affinity, set_realtime_priority

SIGNAL_POLL_S = 0.1
ENDPOINT_CHECK_PERIOD_S = 2.0
UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'  # rmw's name for an endpoint's undiscovered node
DRAIN_LIMIT_S = 1.0  # how long a stopping node may keep taking what has arrived
DRAIN_QUIET_S = 0.1  # no new message for this long: everything that had arrived is taken
LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
          'ERROR': DiagnosticStatus.ERROR, 'STALE': DiagnosticStatus.STALE}
LEVEL_NAMES = {int.from_bytes(level, 'little'): name for name, level in LEVELS.items()}


def _descriptor(spec, read_only):
    description = spec.described()
    if spec.choices:
        description += f' (one of: {", ".join(map(str, spec.choices))})'
    descriptor = ParameterDescriptor(description=description,
                                     read_only=read_only or spec.read_only)
    value = spec.default
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return descriptor
    if spec.min is not None and spec.max is not None:
        if isinstance(value, int):
            descriptor.integer_range = [IntegerRange(
                from_value=int(spec.min), to_value=int(spec.max), step=0)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.min), to_value=float(spec.max), step=0.0)]
    return descriptor


def declare_parameters(node, specs, read_only=True):
    """Declare every spec; returns {name: value}. Values outside a range are refused by
    rclpy itself; choices and cross-checks by the callback installed here.

    read_only: the node reads its values once, at start-up, so a later `ros2 param set`
    is refused ("read-only") instead of being accepted and silently ignored. A node that
    applies changes at run time passes False."""
    by_name = {spec.name: spec for spec in specs}
    values = {}
    for spec in specs:
        values[spec.name] = node.declare_parameter(
            spec.name, spec.default, _descriptor(spec, read_only)).value
        problem = spec.check(values[spec.name])
        if problem:
            raise ValueError(problem)

    def check(parameters):
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            problem = spec.check(parameter.value) if spec else None
            if problem:
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(check)
    return values


class Throttled:
    """A logger that says a thing at most once per period_s, and how often it kept quiet.
    rclpy's own throttle decides only after it has built the caller's identity (inspect,
    realpath): 0.56 ms a suppressed call here, which a stream of bad input at 250 Hz made
    14 % of a core. One per kind of message, as rclpy's is one per call site."""

    def __init__(self, logger, period_s=1.0, clock=time.monotonic):
        self.logger, self.period_s, self._clock = logger, period_s, clock
        self._next_s = -math.inf
        self._quiet = 0

    # one call of rclpy's logger per severity: it refuses one call site that changes it
    def warn(self, message):
        if (message := self._due(message)) is not None:
            self.logger.warn(message)

    def error(self, message):
        if (message := self._due(message)) is not None:
            self.logger.error(message)

    def _due(self, message):
        """message, with how often it kept quiet, if it is time to say it; else None."""
        now = self._clock()
        if now < self._next_s:
            self._quiet += 1
            return None
        if self._quiet:
            message += f' ({self._quiet} more like it in the last {self.period_s:g} s)'
        self._next_s, self._quiet = now + self.period_s, 0
        return message


def apply_scheduling(nodes):
    """The nodes' SCHEDULING_PARAMETERS for their one process: the highest
    realtime_priority any of them asks, and the first cpu_affinity_mask set. A refusal is a
    warning: the process runs on as the system scheduled it."""
    masks = [m for m in (n.get_parameter('cpu_affinity_mask').value for n in nodes) if m]
    priority = max(n.get_parameter('realtime_priority').value for n in nodes)
    for refused in (masks and set_cpu_affinity(masks[0]),
                    priority and set_realtime_priority(priority)):
        if refused:
            nodes[0].get_logger().warn(f'{refused}; running on without it')
    if len(set(masks)) > 1:
        nodes[0].get_logger().warn(f'the nodes of this process ask for the CPU masks {masks}; '
                                   f'it runs on {masks[0]}')


def level_name(status):
    """'OK', 'WARN', 'ERROR' or 'STALE' of a DiagnosticStatus (rclpy gives its level as a
    byte); an unknown level is an ERROR."""
    level = status.level
    number = int.from_bytes(level, 'little') if isinstance(level, bytes) else int(level)
    return LEVEL_NAMES.get(number, 'ERROR')


def diagnostic_array(stamp, statuses):
    """statuses: iterable of (name, hardware_id, level 'OK'/'WARN'/..., message, {key: value})."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    for name, hardware_id, level, message, values in statuses:
        msg.status.append(DiagnosticStatus(
            level=LEVELS[level], name=name, hardware_id=hardware_id, message=message,
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()]))
    return msg


def type_name(msg_type):
    """sensor_msgs.msg.Imu -> 'sensor_msgs/msg/Imu', as the graph names it."""
    return f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'


def comparable_qos(profile):
    """A copy of profile with "no deadline, lifespan or lease" said one way. The graph
    reports a peer's absent deadline as Infinite while a local profile holds the default
    (0), and rmw's compatibility check, which compares against the default, would take
    Infinite for a deadline the other side lacks."""
    profile = copy.copy(profile)
    for policy in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        if getattr(profile, policy) == Infinite:
            setattr(profile, policy, Duration())
    return profile


def endpoint_problems(node):
    """{(topic, peer node, problem)} for every peer of node's publishers and subscriptions
    that can never exchange a message with it: another type, or incompatible QoS (what
    rclpy's default event handlers report)."""
    problems = set()
    for endpoints, peers_of, mine_publishes in (
            (node.publishers, node.get_subscriptions_info_by_topic, True),
            (node.subscriptions, node.get_publishers_info_by_topic, False)):
        for endpoint in endpoints:
            mine = comparable_qos(endpoint.qos_profile)
            for peer in peers_of(endpoint.topic_name):
                if peer.node_name == UNKNOWN_NODE_NAME:  # its node is not discovered yet
                    continue
                if peer.topic_type != type_name(endpoint.msg_type):
                    problem = f'{peer.topic_type}, not {type_name(endpoint.msg_type)}'
                else:
                    theirs = comparable_qos(peer.qos_profile)
                    compatibility, reason = qos_check_compatible(
                        *((mine, theirs) if mine_publishes else (theirs, mine)))
                    if compatibility != QoSCompatibility.ERROR:
                        continue
                    problem = f'incompatible QoS: {reason}'
                role = 'subscription' if mine_publishes else 'publisher'
                peer_name = f'{role} of {peer.node_namespace.rstrip("/")}/{peer.node_name}'
                problems.add((endpoint.topic_name, peer_name, problem))
    return problems


class LeanNode(Node):
    """A Node whose publishers and subscriptions carry no QoS event handlers. rclpy gives
    each endpoint two by default (incompatible QoS, incompatible type), and its executor
    walks every one in Python on every wait: for a node with ten endpoints that cost more
    per message than the message itself (bench/README.md). What those handlers report, a
    peer that can never match, a graph check logs instead, once per peer."""

    def __init__(self, node_name, **kwargs):
        super().__init__(node_name, **kwargs)
        declare_parameters(self, SCHEDULING_PARAMETERS)  # run_node applies them
        self._endpoint_problems = set()
        self.create_timer(ENDPOINT_CHECK_PERIOD_S, self.check_endpoints,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def create_publisher(self, *args, event_callbacks=None, **kwargs):
        return super().create_publisher(*args, event_callbacks=event_callbacks or (
            PublisherEventCallbacks(use_default_callbacks=False)), **kwargs)

    def create_subscription(self, *args, event_callbacks=None, **kwargs):
        return super().create_subscription(*args, event_callbacks=event_callbacks or (
            SubscriptionEventCallbacks(use_default_callbacks=False)), **kwargs)

    def twin_in_domain(self):
        """Why another node of this one's name and namespace is in the domain, or None."""
        me = (self.get_name(), self.get_namespace())
        if self.get_node_names_and_namespaces().count(me) > 1:
            return f'another {self.get_fully_qualified_name()} runs in this ROS domain'
        return None

    def check_endpoints(self):
        problems = endpoint_problems(self)
        for topic, peer, problem in sorted(problems - self._endpoint_problems):
            self.get_logger().warn(f'{topic}: {peer} can never match it: {problem}')
        self._endpoint_problems = problems


class _NoWake:
    def trigger(self):
        pass


class LeanExecutor(SingleThreadedExecutor):
    """A SingleThreadedExecutor whose subscription and timer callbacks do not wake it
    again. rclpy's handler triggers the executor's guard condition twice per callback, for
    other threads and for callback groups waiting their turn; one thread runs every
    callback here and builds the next wait set after this one returned anyway, so each
    trigger only bought one more wait that found nothing: a third of the cost of a message.
    Services, clients and guard conditions keep the wake-up; a coroutine that such a
    callback resumes (odrive_bridge's enable awaits a timer's future) runs at the next
    wake-up, a message or run_node's SIGNAL_POLL_S, instead of at once. The guard is
    rclpy's private attribute (rclpy 7.1, Jazzy): test_ros_node checks it is there."""

    def _make_handler(self, entity, node, take_from_wait_list):
        if not isinstance(entity, (Subscription, Timer)):
            return super()._make_handler(entity, node, take_from_wait_list)
        guard, self._guard = self._guard, _NoWake()
        try:
            return super()._make_handler(entity, node, take_from_wait_list)
        finally:
            self._guard = guard


class TakenByOwner(CallbackGroup):
    """A group whose entities the executor never waits on nor runs: their owner takes
    their messages itself (take_pending), when it needs them. Each message then costs no
    wait of the executor of its own, which costs more than most messages' work."""

    def can_execute(self, entity):
        return False

    def beginning_execution(self, entity):
        return False

    def ending_execution(self, entity):
        pass


def take_pending(subscription):
    """[(message, info)] of everything subscription holds, oldest first; the message is
    bytes for a raw subscription. info['received_timestamp'] is its DDS arrival."""
    taken = []
    with subscription.handle:
        while (message := subscription.handle.take_message(subscription.msg_type,
                                                           subscription.raw)):
            taken.append(message)
    return taken


def with_queued(msg, subscription):
    """[msg, then every message queued behind it on subscription], oldest first. The
    executor hands a subscription's messages out one a wake-up: a node that acts on each
    and fell behind acts on stale ones, each a wake-up late, and may never catch up (a
    realtime sim_plant flew commands 0.1-1 s old; bench/README). Handled together, they
    are checked and counted each, and the node acts once, on the newest."""
    return [msg, *(queued for queued, _ in take_pending(subscription))]


class StopRequest:
    """The SIGINT/SIGTERM handler of a node process. The first signal asks the spin loop to
    end between two callbacks, so that no callback is cut in half (a bag segment moved but
    not yet listed, a frame half written); a second one interrupts at once, for a callback
    that hangs."""

    def __init__(self):
        self.requested = False

    def __call__(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True


def drain(executor, progress, limit_s=DRAIN_LIMIT_S):
    """Spin until progress() stops changing (what had arrived is taken) or limit_s passes."""
    deadline = time.monotonic() + limit_s
    before = None
    while time.monotonic() < deadline and progress() != before:
        before = progress()
        executor.spin_once(timeout_sec=DRAIN_QUIET_S)


def run_node(node_factory, args=None, drain_progress=None):
    """main() of ros2/examples: init, spin, and on Ctrl-C, SIGTERM or an external
    shutdown destroy the node (its destroy_node puts devices in their safe state) and
    try_shutdown. drain_progress(node): a node that must not lose what has already reached
    its process (the recorder) takes it first, for as long as that count grows."""
    run_nodes((node_factory,), args,
              None if drain_progress is None else lambda nodes: drain_progress(nodes[0]))


def run_nodes(node_factories, args=None, drain_progress=None, own_options=None):
    """run_node for several nodes in one process and one executor (a composition: the
    messages between them cross no process boundary). They are made in the order given and
    destroyed in the reverse one, so that a controller made last stops commanding before
    the bridges made before it put their devices in the safe state. First the command line
    (each factory's INFO, node_cli): --help, a wrong argument or parameter end the process
    before any node or device exists."""
    argv = sys.argv if args is None else args
    verdict = check_arguments([factory.INFO for factory in node_factories], argv, own_options)
    if verdict is not None:
        status, text = verdict
        print(text, file=sys.stdout if status == 0 else sys.stderr)
        sys.exit(status)
    # rclpy's own SIGINT handler would invalidate the context before destroy_node runs;
    # with ours the nodes still log and reach their devices there.
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    # Explicit, since a process started in the background inherits SIGINT ignored.
    stop = StopRequest()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    nodes = []
    spinning = False
    try:
        for factory in node_factories:
            nodes.append(factory())
        apply_scheduling(nodes)
        executor = LeanExecutor()
        for node in nodes:
            executor.add_node(node)
        # What start-up built (robot model, tables, PyBullet's world) lives as long as the
        # process: out of the collector's generations, a full collection no longer walks it
        # in the middle of the control loop.
        gc.freeze()
        spinning = True
        # A bounded wait: with rclpy's handler off nothing else wakes the executor for a
        # signal (a node on sim time without /clock has no timer firing).
        while rclpy.ok() and not stop.requested:
            executor.spin_once(timeout_sec=SIGNAL_POLL_S)
        if drain_progress is not None and rclpy.ok():
            drain(executor, lambda: drain_progress(nodes))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError, ParameterException) as error:
        if spinning:
            raise
        # Bad parameters or configuration: say so plainly instead of a traceback.
        print(f'error: {error}', file=sys.stderr)
        sys.exit(2)
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
