"""What a message costs a node's process: rclpy's stock Node and executor against LeanNode
and LeanExecutor (jethr2_msgs_py.ros_node).

A publisher process sends sensor_msgs/Imu at RATE_HZ; this process receives them on a node
shaped like tvc_controller (one busy subscription, three idle ones, five publishers) and
measures its own CPU time (user + system, every thread: rclpy and Fast DDS) per message
received, for each combination in turn.

  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=42 .venv/bin/python bench/bench_executor.py
"""
import argparse
import os
import resource
import subprocess
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState

from jethr2_msgs_py import qos
from jethr2_msgs_py.ros_node import LeanExecutor, LeanNode

TOPIC = 'bench_executor/imu'
RATE_HZ = 500.0
SETTLE_S = 2.0
COMBINATIONS = (('Node', Node, SingleThreadedExecutor), ('LeanNode', LeanNode, SingleThreadedExecutor),
                ('LeanNode + LeanExecutor', LeanNode, LeanExecutor))


def publish_forever(rate_hz):
    rclpy.init()
    node = rclpy.create_node('bench_executor_publisher')
    publisher = node.create_publisher(Imu, TOPIC, qos.PUBLISH)
    msg, period, due = Imu(), 1.0 / rate_hz, time.monotonic()
    try:
        while True:
            due += period
            time.sleep(max(0.0, due - time.monotonic()))
            publisher.publish(msg)
    except KeyboardInterrupt:
        pass


def cpu_s():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def measure(node_class, executor_class, seconds):
    context = Context()
    rclpy.init(context=context)
    node = node_class('bench_executor_subscriber', context=context)
    received = [0]

    def count(msg):
        received[0] += 1
    node.create_subscription(Imu, TOPIC, count, qos.SENSOR_SUBSCRIBE)
    for k in range(3):
        node.create_subscription(JointState, f'bench_executor/idle_{k}', count, qos.COMMANDS)
    for k in range(5):
        node.create_publisher(JointState, f'bench_executor/out_{k}', qos.PUBLISH)
    executor = executor_class(context=context)
    executor.add_node(node)
    try:
        settle = time.monotonic() + SETTLE_S
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.1)
        start_cpu, start, before = cpu_s(), time.monotonic(), received[0]
        while time.monotonic() < start + seconds:
            executor.spin_once(timeout_sec=0.1)
        elapsed, used, messages = time.monotonic() - start, cpu_s() - start_cpu, received[0] - before
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    return messages / elapsed, used / elapsed, used / max(1, messages)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='measuring window per combination')
    parser.add_argument('--publish', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.publish:
        publish_forever(RATE_HZ)
        return
    publisher = subprocess.Popen([sys.executable, __file__, '--publish'])
    try:
        print(f'{RATE_HZ:.0f} Imu/s from another process; a node of 4 subscriptions and 5 '
              f'publishers; CPU of this whole process ({os.getloadavg()[0]:.1f} load average)')
        for name, node_class, executor_class in COMBINATIONS:
            rate, share, per_message = measure(node_class, executor_class, args.seconds)
            print(f'  {name:24s} {rate:5.0f} msg/s  {100 * share:5.1f} % of a core  '
                  f'{per_message * 1e6:5.0f} us a message')
    finally:
        publisher.send_signal(2)
        publisher.wait(10)


if __name__ == '__main__':
    main()
