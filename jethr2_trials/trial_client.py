"""The trial runner's own ROS node: service calls, sim time and the recorder's reports, every
wait with a deadline and an eye on the trial's processes."""
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger

from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import ns_from_time
from jethr2_msgs_py.ros_node import TakenByOwner, take_pending
from jethr2_trials.analysis import TakeoffRefused
from jethr2_trials.processes import STOP, TrialError

STARTUP_TIMEOUT_S = 60.0
FAN_BRIDGE_ARM = '/fan_bridge/arm'  # contract.SERVICE_FAN_BRIDGE_ARM, from outside the node
# A reliable reader holds the samples that follow a lost one until the writer's periodic
# heartbeat lets it ask for the repair: every 3 s in Fast DDS by default. Recorder counts
# that stand still for longer than that are final; two reports 0.5 s apart were not (a CI
# bag kept 225 of some 370 range readings, this way or by a publisher's late match).
RECORDER_SETTLE_S = 3.5


class TrialRefused(TrialError, TakeoffRefused):
    """The controller refused the arm or the takeoff."""


def unchanged_for_s(reports):
    """How long the last of reports, [(arrival_s, counts)] in arrival order, has stood
    unchanged: from the first report of the run of equal ones that ends them to the last
    [s]; 0 for none."""
    if not reports:
        return 0.0
    last_arrival_s, last = reports[-1]
    since_s = last_arrival_s
    for arrival_s, counts in reversed(reports):
        if counts != last:
            break
        since_s = arrival_s
    return last_arrival_s - since_s


class TrialClient:
    """The runner's own ROS node: service calls and sim time, all waits with deadlines."""

    def __init__(self, env_domain):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env_domain),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('takeoff_trial', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._sim_time_ns = None
        self.recorder_reports = []
        # taken when read: /clock comes every step, and a wake-up of the executor for each
        # cost the runner more than the rest of its work
        self._clock = self.node.create_subscription(
            Clock, contract.TOPIC_CLOCK, lambda msg: None,  # sim_time_ns takes them
            qos.LATCHED, callback_group=TakenByOwner())
        self.node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                      self._on_diagnostics, 50)
        self.arm = self.node.create_client(SetBool, contract.SERVICE_ARM)
        self.odrive_enable = self.node.create_client(SetBool, contract.SERVICE_ODRIVE_ENABLE)
        self.fan_bridge_arm = self.node.create_client(SetBool, FAN_BRIDGE_ARM)
        self.takeoff = self.node.create_client(Trigger, contract.SERVICE_TAKEOFF)
        self.pause = self.node.create_client(SetBool, contract.SERVICE_PAUSE)

    @property
    def sim_time_ns(self):
        """The newest /clock [ns], None before the first."""
        for msg, _ in take_pending(self._clock):
            self._sim_time_ns = ns_from_time(msg.clock)
        return self._sim_time_ns

    def _on_diagnostics(self, msg):
        counts = sorted((s.name, tuple((kv.key, kv.value) for kv in s.values))
                        for s in msg.status if s.name.startswith('trial_recorder'))
        if counts:
            self.recorder_reports.append((time.monotonic(), counts))

    def recorder_caught_up(self):
        """A condition: with the streams stopped, the recorder has everything once its counts,
        in its reports after now, have stood still for RECORDER_SETTLE_S."""
        start = len(self.recorder_reports)
        # but for the diagnostics themselves: reports on the wall clock (the recorder's own
        # among them) never stop, paused or not
        reports_topic = self.node.resolve_topic_name(contract.TOPIC_DIAGNOSTICS)

        def streams(report):
            return [status for status in report if not status[0].endswith(reports_topic)]

        def condition():
            reports = [(arrival_s, streams(r)) for arrival_s, r in self.recorder_reports[start:]]
            return unchanged_for_s(reports) >= RECORDER_SETTLE_S
        return condition

    def wait_for(self, condition, timeout_s, what, processes):
        deadline = time.monotonic() + timeout_s
        while not condition():
            if STOP.requested:
                raise KeyboardInterrupt
            if time.monotonic() > deadline:
                raise TrialError(f'timed out after {timeout_s} s waiting for {what}')
            processes.check_alive()
            self.executor.spin_once(timeout_sec=0.05)

    def call(self, client, request, processes):
        future = client.call_async(request)
        self.wait_for(future.done, 10.0, f'{client.srv_name}', processes)
        return future.result()

    def recorder_matched(self, topics, receiving=()):
        """True once the recorder reports a matched publisher on every topic, and a received
        message on each of receiving: its subscription matching a publisher does not tell
        that the publisher has matched it, a message does."""
        if not self.recorder_reports:
            return False
        report = dict(self.recorder_reports[-1][1])
        for topic in topics:
            values = dict(report.get(f'trial_recorder: {self.node.resolve_topic_name(topic)}', ()))
            if int(values.get('publishers', 0)) < 1:
                return False
            if topic in receiving and int(values.get('received', 0)) < 1:
                return False
        return True

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def call_until_success(client, service, request, processes, what, error=TrialError,
                       waiting_cures=None):
    """A device that is still opening (the slcan adapter: about 2 s) refuses at first, so
    the request is asked again for up to STARTUP_TIMEOUT_S; with waiting_cures (the
    starts of the messages that waiting can cure), any other refusal ends it at once."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while not (answer := client.call(service, request, processes)).success:
        final = waiting_cures is not None and not answer.message.startswith(waiting_cures)
        if final or time.monotonic() > deadline:
            raise error(f'{what} refused: {answer.message}')
        client.executor.spin_once(timeout_sec=0.2)
