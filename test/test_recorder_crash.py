"""trial_recorder survives SIGKILL: every message older than 1 s before the kill is
readable, directly or after bag_recover. The recorder is a real process, killed while a
publisher streams 250 Hz IMU messages at it."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import Imu

from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import time_from_ns
from jethr2_trials import segmented_bag
from processes import stop

pytestmark = pytest.mark.slow  # processes of many seconds: `pytest -m "not slow"` skips them

RATE_HZ = 250


def start_recorder(bag, storage, extra=()):
    return subprocess.Popen(
        [sys.executable, '-m', 'jethr2_trials.recorder', '--ros-args',
         '-p', f'output:={bag}', '-p', f"topics:=['{contract.TOPIC_IMU}']",
         '-p', f'storage:={storage}', *extra],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=os.environ)


def stream_until_killed(spinner, node, recorder, stream_s):
    publisher = node.create_publisher(Imu, contract.TOPIC_IMU, qos.PUBLISH)
    spinner.until(lambda: publisher.get_subscription_count() >= 1, 30.0, 'the recorder')
    published = []
    start = time.monotonic()
    while time.monotonic() - start < stream_s:
        msg = Imu()
        stamp_ns = time.time_ns()
        msg.header.stamp = time_from_ns(stamp_ns)
        publisher.publish(msg)
        published.append(stamp_ns)
        spinner.executor.spin_once(timeout_sec=0)
        time.sleep(1 / RATE_HZ)  # the stream's own pace, not a wait for a condition
    recorder.send_signal(signal.SIGKILL)
    killed_ns = time.time_ns()
    recorder.wait(10)
    return published, killed_ns


def recorded_stamps(bag):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([Path(bag)], default_typestore=typestore) as reader:
        return {reader.deserialize(raw, c.msgtype).header.stamp.sec * 10**9
                + reader.deserialize(raw, c.msgtype).header.stamp.nanosec
                for c, _, raw in reader.messages()}


@pytest.mark.parametrize('storage, stream_s', [('mcap', 2.3), ('mcap', 3.05), ('sqlite3', 2.7)])
def test_sigkill_loses_nothing_older_than_one_second(storage, stream_s, tmp_path, spinner,
                                                     ros_context):
    bag = tmp_path / 'bag'
    recorder = start_recorder(bag, storage)
    node = spinner.add(rclpy.create_node('streamer', context=ros_context))
    published, killed_ns = stream_until_killed(spinner, node, recorder, stream_s)
    assert recorder.returncode == -signal.SIGKILL
    try:
        stamps = recorded_stamps(bag)
    except Exception:  # the kill came between moving a segment and listing it
        assert segmented_bag.main([str(bag)]) == 0
        stamps = recorded_stamps(bag)
    old_enough = [s for s in published if s < killed_ns - 1_000_000_000]
    assert len(old_enough) > 100  # the check is not empty
    missing = [s for s in old_enough if s not in stamps]
    assert missing == []


def test_bag_recover_rebuilds_lost_metadata(tmp_path, spinner, ros_context):
    bag = tmp_path / 'bag'
    recorder = start_recorder(bag, 'mcap')
    node = spinner.add(rclpy.create_node('streamer', context=ros_context))
    published, _ = stream_until_killed(spinner, node, recorder, 1.6)
    listed = len(recorded_stamps(bag))
    (bag / 'metadata.yaml').unlink()
    report = segmented_bag.recover(bag)
    # a kill inside a rotation leaves a complete file unlisted: recover lists it too
    assert report['messages'] == len(recorded_stamps(bag)) >= listed
    assert report['unreadable'] == [] and report['files'] >= 2
    assert listed <= len(published)


def test_clean_stop_closes_every_message_into_the_bag(tmp_path, spinner, ros_context):
    bag = tmp_path / 'bag'
    recorder = start_recorder(bag, 'mcap', ['-p', 'segment_duration_s:=60.0'])
    node = spinner.add(rclpy.create_node('streamer', context=ros_context))
    publisher = node.create_publisher(Imu, contract.TOPIC_IMU, qos.PUBLISH)
    spinner.until(lambda: publisher.get_subscription_count() >= 1, 30.0, 'the recorder')
    received = []
    node.create_subscription(
        DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
        lambda m: received.extend(kv.value for s in m.status for kv in s.values
                                  if kv.key == 'received'), 10)
    for k in range(300):
        msg = Imu()
        msg.header.stamp = time_from_ns(k)
        publisher.publish(msg)
        spinner.executor.spin_once(timeout_sec=0)
        time.sleep(1 / RATE_HZ)  # a 250 Hz stream
    spinner.until(lambda: '300' in received, 10.0, 'the recorder to report 300 received')
    output = stop(recorder, signal.SIGTERM)
    assert recorder.returncode == 0, output
    assert recorded_stamps(bag) == set(range(300))
    assert '300 received, 300 written, 0 dropped' in output
    assert not (bag / segmented_bag.STAGING).exists()
