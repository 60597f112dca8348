"""trial_recorder takes what arrived on a timer: each message is still logged at its
arrival, not at the take."""
import itertools
import time

import rclpy
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Imu

from jethr2_msgs_py import contract, qos
from jethr2_trials.recorder import TrialRecorderNode, arrival_ns


def test_an_arrival_is_placed_between_the_takes_as_the_node_clock_ran():
    wall = ((1_000, 1_000), (2_000, 2_000))  # the node on the system clock
    assert [arrival_ns(r, *wall) for r in (1_500, 900, 2_500, 0)] == [1_500, 1_000, 2_000, 2_000]
    sim = ((1_000, 50), (2_000, 70))  # on sim time, 20 ns of it while 1 000 ns passed
    assert [arrival_ns(r, *sim) for r in (1_500, 1_000, 2_000, 0)] == [60, 50, 70, 70]
    paused = ((1_000, 50), (2_000, 50))
    assert arrival_ns(1_500, *paused) == 50


def test_messages_taken_together_keep_their_own_arrival_times(tmp_path, spinner, ros_context):
    bag = tmp_path / 'bag'
    recorder = TrialRecorderNode(context=ros_context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('topics', value=[contract.TOPIC_IMU])])
    spinner.executor.add_node(recorder)  # destroyed here, which closes the bag
    source = spinner.add(rclpy.create_node('source', context=ros_context))
    publisher = source.create_publisher(Imu, contract.TOPIC_IMU, qos.PUBLISH)
    spinner.until(lambda: publisher.get_subscription_count() == 1)
    published = []
    for _ in range(3):  # no spin meanwhile: the recorder takes all three at once
        publisher.publish(Imu())
        published.append(time.time_ns())
        time.sleep(0.25)
    counts = recorder.counts[recorder.resolve_topic_name(contract.TOPIC_IMU)]
    spinner.until(lambda: counts['written'] == 3, what=lambda: f'{counts} of 3')
    spinner.executor.remove_node(recorder)
    recorder.destroy_node()
    with AnyReader([bag]) as reader:
        logged = [t for _, t, _ in reader.messages()]
    assert logged == sorted(logged)
    assert all(b - a > 100_000_000 for a, b in itertools.pairwise(logged)), (logged, published)
    assert logged[0] >= published[0] - 1_000_000  # not before it was sent (1 ms of clocks)
