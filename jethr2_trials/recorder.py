"""trial_recorder: records topics to a rosbag2 bag (written with rosbags).

Subscriptions are raw: the CDR bytes that arrive are the bytes written, with no
deserialise/serialise on the way. The executor does not wait on them: every TAKE_PERIOD_S
the recorder takes what each holds and logs it at its DDS arrival time, since waking
the executor once per message cost ten times the write (bench/README.md). Topic types
come from the contract, or from the graph for topics outside it (recorded from when they
first appear). The bag is written in segments of segment_duration_s
(jethr2_trials.segmented_bag): killed, the recorder loses at most the open segment and
what it has not taken yet; SIGINT/SIGTERM close the bag completely.
"""
import importlib
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType

from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.node_cli import NodeInfo
from jethr2_msgs_py.params import ParamSpec
from jethr2_msgs_py.ros_node import (
    LeanNode,
    TakenByOwner,
    Throttled,
    declare_parameters,
    diagnostic_array,
    run_node,
    take_pending,
)
from jethr2_trials.segmented_bag import STORAGE, SegmentedBagWriter

PARAMETERS = (
    ParamSpec('output', '', 'bag directory to create; it must not exist yet'),
    ParamSpec('topics', list(contract.RECORDED_TOPICS), 'topics to record (relative names are '
              'resolved in the node namespace)'),
    ParamSpec('storage', 'mcap', 'storage plugin', choices=tuple(STORAGE)),
    ParamSpec('segment_duration_s', 0.5, 'wall time after which the open storage file is '
              'closed and listed in metadata.yaml: what a kill can lose [s]', 0.1, 600.0),
)
DISCOVERY_PERIOD_S = 0.5
TAKE_PERIOD_S = 0.02  # a few messages a topic each time, far inside qos.RECORD's depth
DIAGNOSTICS_PERIOD_S = 0.5


def arrival_ns(received_ns, previous, now):
    """The node-clock time at which a message arrived, from its DDS arrival on the system
    clock (received_ns, 0 where the rmw gives none): placed between the previous take and
    this one, each a (system_ns, node_ns) pair, as the node clock ran between them. On
    the system clock that is the arrival itself; on sim time, linear within a take."""
    (system_before, node_before), (system_now, node_now) = previous, now
    if received_ns <= 0 or received_ns >= system_now:
        return node_now
    if received_ns <= system_before:
        return node_before
    return node_before + (received_ns - system_before) * (node_now - node_before) // (
        system_now - system_before)


def message_class(type_name):
    """'sensor_msgs/msg/Imu' -> the generated Python class."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


class TrialRecorderNode(LeanNode):
    INFO = NodeInfo(
        'trial_recorder', __doc__.split('\n')[0].partition(': ')[2], PARAMETERS,
        publishes=((contract.TOPIC_DIAGNOSTICS, 'diagnostic_msgs/DiagnosticArray',
                    'counts per topic, 1 Hz'),),
        subscribes=(('topics', 'as published', 'the contract\'s by default'),))

    def __init__(self, **node_options):
        super().__init__('trial_recorder', **node_options)
        values = declare_parameters(self, PARAMETERS)
        self.path = Path(values['output'])
        problem = None
        if not values['output']:
            problem = 'parameter output (the bag directory) is required'
        elif self.path.exists():
            problem = f'{self.path} exists already; the recorder never overwrites a bag'
        if problem:
            # no half-built node stays on the graph (it has no bag to close): its endpoints
            # would outlive a test's context, where Fast DDS may still deliver to them
            super().destroy_node()
            raise ValueError(problem)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = SegmentedBagWriter(self.path, values['storage'])
        self.wanted = {}
        for topic in values['topics']:
            resolved = self.resolve_topic_name(topic)
            relative = topic.lstrip('/')
            self.wanted[resolved] = contract.RECORDED_TOPICS.get(relative)
        self.counts = {}
        self._not_written_log = Throttled(self.get_logger())
        self._recorded = {}
        self._taken = TakenByOwner()
        self._last_take = (time.time_ns(), self.get_clock().now().nanoseconds)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, 10)
        self.subscribe_known()
        self.create_timer(DISCOVERY_PERIOD_S, self.subscribe_known, clock=self._wall)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=self._wall)
        self.create_timer(TAKE_PERIOD_S, self.take_arrived, clock=self._wall)
        self.create_timer(values['segment_duration_s'], self.writer.rotate, clock=self._wall)
        self.get_logger().info(f'recording {len(self.wanted)} topics to {self.path}')

    def subscribe_known(self):
        graph = dict(self.get_topic_names_and_types())
        for topic, type_name in self.wanted.items():
            if topic in self._recorded:
                continue
            if type_name is None and topic in graph:
                type_name = graph[topic][0]
            if type_name is None:
                continue
            self.writer.add_topic(topic, type_name)
            self.counts[topic] = {'received': 0, 'written': 0, 'dropped': 0}
            latched = topic.lstrip('/') in contract.LATCHED_TOPICS
            self._recorded[topic] = self.create_subscription(
                message_class(type_name), topic, lambda data: None,  # take_arrived takes them
                qos.LATCHED if latched else qos.RECORD, raw=True, callback_group=self._taken)

    def take_arrived(self):
        """Everything the subscriptions hold, written in arrival order, each message logged
        at its arrival on the node's clock (arrival_ns)."""
        now = (time.time_ns(), self.get_clock().now().nanoseconds)
        arrived = []
        for topic, subscription in self._recorded.items():
            for data, info in take_pending(subscription):
                received_ns = info['received_timestamp']
                arrived.append((arrival_ns(received_ns, self._last_take, now), received_ns,
                                topic, data))
        self._last_take = now
        arrived.sort(key=lambda message: message[:2])
        for log_ns, _, topic, data in arrived:
            self._write(topic, log_ns, data)

    def _write(self, topic, log_ns, data):
        counts = self.counts[topic]
        counts['received'] += 1
        try:
            self.writer.write(topic, log_ns, data)
            counts['written'] += 1
        except Exception as error:  # a full disk must not end the recording of the rest
            counts['dropped'] += 1
            self._not_written_log.error(f'{topic}: message not written: {error}')

    def publish_diagnostics(self):
        statuses = []
        for topic in self.wanted:
            counts = self.counts.get(topic)
            if counts is None:
                statuses.append((f'trial_recorder: {topic}', str(self.path), 'WARN',
                                 'topic not seen yet', {}))
                continue
            level = 'ERROR' if counts['dropped'] else 'OK'
            publishers = self._recorded[topic].get_publisher_count()
            statuses.append((f'trial_recorder: {topic}', str(self.path), level,
                             f'{counts["written"]} written', {**counts, 'publishers': publishers}))
        self.diagnostics_pub.publish(diagnostic_array(self.get_clock().now().to_msg(), statuses))

    def destroy_node(self):
        self.take_arrived()
        self.writer.close()
        summary = ', '.join(f'{t}: {c["received"]} received, {c["written"]} written, '
                            f'{c["dropped"]} dropped' for t, c in self.counts.items())
        self.get_logger().info(f'bag closed: {self.path} ({summary})')
        super().destroy_node()


def main(args=None):
    # on SIGINT/SIGTERM, what already reached the recorder goes into the bag before it closes
    run_node(TrialRecorderNode, args, drain_progress=lambda node: sum(
        counts['received'] for counts in node.counts.values()))


if __name__ == '__main__':
    main()
