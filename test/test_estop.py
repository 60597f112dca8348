"""estop as a user runs it: a process that latches the e-stop on every subscriber, or
releases it, and says who took it; with nobody listening it says so and fails."""
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import rclpy
from std_msgs.msg import Bool

from jethr2_msgs_py import contract, qos

pytestmark = pytest.mark.slow  # processes


def estop(*arguments):
    return subprocess.run([Path(sys.executable).with_name('estop'), *arguments],
                          capture_output=True, text=True, timeout=120)


def test_estop_latches_and_releases_every_subscriber(ros_context, spinner):
    received = []
    node = spinner.add(rclpy.create_node('fan_bridge', context=ros_context))
    node.create_subscription(Bool, contract.TOPIC_EMERGENCY_STOP,
                             lambda msg: received.append(msg.data), qos.LATCHED)
    for arguments, state in (((), True), (('--release',), False)):
        done = run_beside(spinner, arguments)
        assert done.returncode == 0, done.stderr
        assert 'by 1: /fan_bridge' in done.stdout
        spinner.until(lambda s=state: s in received[-1:], 10.0, f'e-stop {state}')


def run_beside(spinner, arguments):
    """estop with these arguments, the spinner spinning meanwhile; its CompletedProcess."""
    result = {}
    thread = threading.Thread(target=lambda: result.update(done=estop(*arguments)))
    thread.start()
    spinner.until(lambda: 'done' in result, 120.0, 'estop to end')
    thread.join()
    return result['done']


def test_estop_with_nobody_listening_fails_and_says_so():
    done = estop('--timeout', '0.5')
    assert done.returncode == 1
    assert 'nobody subscribes to /emergency_stop' in done.stderr


def test_estop_refuses_a_timeout_out_of_range():
    done = estop('--timeout', '0')
    assert done.returncode == 2 and '--timeout must be within' in done.stderr
