"""The node layer's lean pieces: LeanNode's endpoints without QoS event handlers, the graph
check that reports what those handlers would have, and LeanExecutor, which every node
process (run_node) and every in-process test (conftest's Spinner) spins."""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.event_handler import EventHandler
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import Imu
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from jethr2_msgs_py import ros_node
from jethr2_msgs_py.ros_node import LeanNode, Throttled, endpoint_problems

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
EVERY_ONE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def event_handlers(node):
    return [w for w in node.waitables if isinstance(w, EventHandler)]


def test_lean_endpoints_carry_no_event_handlers(ros_context):
    lean = LeanNode('lean', context=ros_context)
    stock = rclpy.create_node('stock', context=ros_context)
    for node in (lean, stock):
        node.create_publisher(Imu, 'x', RELIABLE)
        node.create_subscription(Imu, 'y', lambda msg: None, RELIABLE)
    assert event_handlers(stock)  # what LeanNode leaves out is there by default
    assert event_handlers(lean) == []
    for node in (lean, stock):
        node.destroy_node()


def test_the_graph_check_reports_peers_that_can_never_match(spinner, ros_context):
    lean = spinner.add(LeanNode('lean', context=ros_context))
    lean.create_publisher(Imu, 'x', BEST_EFFORT)
    lean.create_subscription(Imu, 'z', lambda msg: None, BEST_EFFORT)
    lean.create_publisher(Imu, 'w', RELIABLE)
    peers = spinner.add(rclpy.create_node('peers', context=ros_context))
    peers.create_subscription(Imu, 'x', lambda msg: None, RELIABLE)  # asks more than offered
    # another type, from a participant of its own: one cannot hold both types on a topic
    other_context = Context()
    rclpy.init(context=other_context)
    other = rclpy.create_node('other', context=other_context)
    other.create_subscription(Bool, 'x', lambda msg: None, BEST_EFFORT)
    peers.create_publisher(Imu, 'z', RELIABLE)  # offers more than asked: fine
    # From another participant the graph says "no deadline" as Infinite, where a local
    # profile holds 0: that alone is no problem, a deadline the publisher lacks is one.
    other.create_publisher(Imu, 'z', RELIABLE)
    other.create_subscription(Imu, 'w', lambda msg: None, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE, deadline=Duration(seconds=0.1)))
    spinner.until(lambda: len(endpoint_problems(lean)) == 3, what=lambda: endpoint_problems(lean))
    problems = sorted(endpoint_problems(lean))
    assert [(topic, peer) for topic, peer, _ in problems] == [
        ('/w', 'subscription of /other'), ('/x', 'subscription of /other'),
        ('/x', 'subscription of /peers')]
    texts = [problem for _, _, problem in problems]
    assert 'Subscription has a deadline, but publisher does not' in texts[0]
    assert 'deadline' not in texts[2] and texts[2].startswith('incompatible QoS')
    assert 'std_msgs/msg/Bool, not sensor_msgs/msg/Imu' in texts
    lean.check_endpoints()
    lean.check_endpoints()  # logged once; checked again, nothing new
    other.destroy_node()
    other_context.try_shutdown()


def test_lean_executor_delivers_every_message_and_resumes_coroutines(spinner, ros_context):
    """A subscription's callback no longer wakes the executor again; a service that awaits
    a future a timer completes (odrive_bridge's enable) still gets its answer."""
    node = spinner.add(LeanNode('server', context=ros_context))
    waits = ReentrantCallbackGroup()  # the service's own group is busy while it awaits
    received = []
    node.create_subscription(Bool, 'flags', lambda msg: received.append(msg.data), EVERY_ONE)

    async def answer_later(request, response):
        future = Future()
        timer = node.create_timer(0.02, lambda: future.done() or future.set_result(True),
                                  callback_group=waits)
        response.success = await future
        node.destroy_timer(timer)
        response.message = 'answered after the timer'
        return response
    node.create_service(Trigger, 'later', answer_later)
    peer = spinner.add(rclpy.create_node('client', context=ros_context))
    publisher = peer.create_publisher(Bool, 'flags', EVERY_ONE)
    spinner.until(lambda: publisher.get_subscription_count() == 1)
    for k in range(50):
        publisher.publish(Bool(data=k % 2 == 0))
    spinner.until(lambda: len(received) == 50, what=lambda: f'{len(received)} of 50 messages')
    assert received == [k % 2 == 0 for k in range(50)]
    answer = spinner.call(peer.create_client(Trigger, 'later'), Trigger.Request())
    assert (answer.success, answer.message) == (True, 'answered after the timer')


def fifo_allowed():
    """Whether this host lets a process take SCHED_FIFO (root without CAP_SYS_NICE may not)."""
    return subprocess.run([sys.executable, '-c', 'import os; os.sched_setscheduler('
                           '0, os.SCHED_FIFO, os.sched_param(1))']).returncode == 0


def scheduling_of(pid):
    """{thread id: (policy, allowed CPUs)} of a live process."""
    threads = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        status = (task / 'status').read_text()
        cpus = re.search(r'Cpus_allowed_list:\s*(\S+)', status).group(1)
        threads[int(task.name)] = (os.sched_getscheduler(int(task.name)), cpus)
    return threads


@pytest.mark.parametrize('mask, cpus', [(1, '0'), (1 << 30, None)])
def test_a_node_process_takes_its_scheduling_parameters(tmp_path, mask, cpus):
    """Every thread of the process (the serial link's, the DDS ones) on SCHED_FIFO and the
    mask's CPUs; a mask of no CPU this host has is refused with a warning, and the node
    runs on."""
    log = tmp_path / 'range_driver.log'
    with log.open('w') as out:
        node = subprocess.Popen(
            [sys.executable, '-m', 'jethr2_hw.tfmini.node', '--ros-args',
             '-p', f'port:={tmp_path / "no_such_port"}', '-p', f'cpu_affinity_mask:={mask}',
             '-p', 'realtime_priority:=3'], stdout=out, stderr=subprocess.STDOUT)
    want_policy = os.SCHED_FIFO if fifo_allowed() else os.SCHED_OTHER
    # the warnings come after the scheduling they are about (CI 106 read the log between)
    warnings = (['CPU affinity [30] refused'] if cpus is None else []) + (
        ['SCHED_FIFO 3 refused'] if want_policy == os.SCHED_OTHER else [])
    try:
        deadline = time.monotonic() + 30
        while not ('cannot open' in log.read_text()
                   and all(warning in log.read_text() for warning in warnings)
                   and all(policy == want_policy for policy, _ in scheduling_of(node.pid).values())):
            assert node.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        threads = scheduling_of(node.pid)
        assert len(threads) > 3  # the link's thread and the middleware's took it too
        if cpus is not None:
            assert {allowed for _, allowed in threads.values()} == {cpus}
    finally:
        node.send_signal(signal.SIGINT)
        assert node.wait(timeout=30) == 0


def test_an_emulator_process_takes_its_realtime_priority(tmp_path):
    """A device emulator (the TFmini-S's) with --realtime-priority runs every thread at
    SCHED_FIFO; refused, it warns and serves on the normal scheduler."""
    log, link = tmp_path / 'tfmini.log', tmp_path / 'tfmini'
    with log.open('w') as out:
        emulator = subprocess.Popen(
            [sys.executable, '-m', 'jethr2_sim.emulators.tfmini', '--link', str(link),
             '--realtime-priority', '4'], stdout=out, stderr=subprocess.STDOUT)
    want_policy = os.SCHED_FIFO if fifo_allowed() else os.SCHED_OTHER
    try:
        deadline = time.monotonic() + 30
        while 'TFmini-S emulator at' not in log.read_text():
            assert emulator.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        assert {policy for policy, _ in scheduling_of(emulator.pid).values()} == {want_policy}
        if want_policy == os.SCHED_FIFO:
            assert os.sched_getparam(emulator.pid).sched_priority == 4
        else:
            assert 'SCHED_FIFO 4 refused' in log.read_text()
    finally:
        emulator.send_signal(signal.SIGINT)
        assert emulator.wait(timeout=30) == 0


def test_a_throttled_logger_says_a_thing_once_a_period_and_how_often_it_kept_quiet():
    said, now = [], [0.0]
    logger = type('Logger', (), {'warn': lambda self, m: said.append(('warn', m)),
                                 'error': lambda self, m: said.append(('error', m))})()
    log = Throttled(logger, 1.0, clock=lambda: now[0])
    log.warn('bad sample')
    for now[0] in (0.1, 0.5, 0.99):
        log.error('bad sample')
    assert said == [('warn', 'bad sample')]
    now[0] = 1.0
    log.error('bad sample')
    now[0] = 2.5
    log.warn('bad sample')
    assert said[1:] == [('error', 'bad sample (3 more like it in the last 1 s)'),
                        ('warn', 'bad sample')]


def test_a_composition_takes_the_highest_priority_and_the_first_mask(ros_context, monkeypatch):
    """hardware_stack's nodes share one process: it runs at the highest realtime_priority
    any of them asks, on the first cpu_affinity_mask set, and says so when masks differ."""
    asked = []
    monkeypatch.setattr(ros_node, 'set_realtime_priority', lambda p: asked.append(('prio', p)))
    monkeypatch.setattr(ros_node, 'set_cpu_affinity', lambda m: asked.append(('mask', m)))
    nodes = [LeanNode(name, context=ros_context, parameter_overrides=[
        Parameter('realtime_priority', value=priority), Parameter('cpu_affinity_mask', value=mask)])
        for name, priority, mask in (('a', 10, 0), ('b', 30, 2), ('c', 20, 1))]
    warnings = []
    monkeypatch.setattr(type(nodes[0].get_logger()), 'warn',
                        lambda self, message, **kwargs: warnings.append(message))
    ros_node.apply_scheduling(nodes)
    assert asked == [('mask', 2), ('prio', 30)]
    assert warnings and '[2, 1]' in warnings[0]
    ros_node.apply_scheduling(nodes[:1])
    assert asked[2:] == [('prio', 10)]  # no mask asked, none set
    for node in nodes:
        node.destroy_node()
