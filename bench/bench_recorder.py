"""Recorder throughput: the segmented bag writer alone, one rotation of a bag of every
recorded topic (the recorder closes a segment every 0.5 s), and trial_recorder end to end
(raw subscription -> bag) with a publisher on the same executor.

Run: ./tasks bench recorder (figures: bench/README.md)."""
import os
import tempfile
import time
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu

from jethr2_msgs_py import contract, qos
from jethr2_trials.recorder import TrialRecorderNode
from jethr2_trials.segmented_bag import SegmentedBagWriter

MESSAGES = 20000
SEGMENT_MESSAGES = 1250  # 0.5 s of the five 250 Hz topics of a trial
# Well inside the publishers' history depth (qos.PUBLISH); the recorder takes what arrived
# every 20 ms, so this many in flight caps the rate at 25 000/s
IN_FLIGHT = 500


def writer_alone(folder):
    writer = SegmentedBagWriter(Path(folder) / 'alone')
    writer.add_topic('/imu/data', 'sensor_msgs/msg/Imu')
    data = serialize_message(Imu())
    start = time.perf_counter()
    for k in range(MESSAGES):
        writer.write('/imu/data', k * 4_000_000, data)
        if k % SEGMENT_MESSAGES == SEGMENT_MESSAGES - 1:
            writer.rotate()
    writer.close()
    rate = MESSAGES / (time.perf_counter() - start)
    print(f'segmented bag writer: {rate:.0f} Imu messages/s (a segment every '
          f'{SEGMENT_MESSAGES} messages)')


def rotation(folder):
    writer = SegmentedBagWriter(Path(folder) / 'rotation')
    for topic, msgtype in contract.RECORDED_TOPICS.items():
        writer.add_topic(f'/{topic}', msgtype)
    data = serialize_message(Imu())
    took = []
    for segment in range(20):
        for k in range(SEGMENT_MESSAGES):
            writer.write('/imu/data', (segment * SEGMENT_MESSAGES + k) * 4_000_000, data)
        start = time.perf_counter()
        writer.rotate()
        took.append(time.perf_counter() - start)
    writer.close()
    took.sort()
    print(f'rotation, {len(contract.RECORDED_TOPICS)} topics: median {took[10] * 1e3:.1f} ms, '
          f'max {took[-1] * 1e3:.1f} ms (20 segments)')


def recorder_node(folder):
    context = Context()
    rclpy.init(context=context)
    recorder = TrialRecorderNode(context=context, parameter_overrides=[
        Parameter('output', value=str(Path(folder) / 'node')),
        Parameter('topics', value=[contract.TOPIC_IMU])])
    source = rclpy.create_node('source', context=context)
    publisher = source.create_publisher(Imu, contract.TOPIC_IMU, qos.PUBLISH)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    executor.add_node(source)
    while publisher.get_subscription_count() < 1:
        executor.spin_once(timeout_sec=0.05)
    topic = recorder.resolve_topic_name(contract.TOPIC_IMU)
    counts = recorder.counts[topic]
    msg = Imu()
    start = time.perf_counter()
    for sent in range(1, MESSAGES + 1):
        publisher.publish(msg)
        # at most IN_FLIGHT unwritten: the rate the recorder sustains without loss
        while sent - counts['written'] > IN_FLIGHT:
            executor.spin_once(timeout_sec=0.01)
    while counts['written'] < MESSAGES and time.perf_counter() - start < 60:
        executor.spin_once(timeout_sec=0.01)
    elapsed = time.perf_counter() - start
    print(f'trial_recorder end to end: {counts["written"] / elapsed:.0f} messages/s '
          f'({counts["written"]} of {MESSAGES} written, {counts["dropped"]} dropped; publisher '
          f'and recorder share one executor and core)')
    executor.shutdown()
    recorder.destroy_node()
    source.destroy_node()
    context.try_shutdown()


if __name__ == '__main__':
    with tempfile.TemporaryDirectory() as folder:
        writer_alone(folder)
        rotation(folder)
        recorder_node(folder)
