"""estop: the emergency stop from a terminal, one command.

    estop              # every node on emergency_stop goes to its safe state, latched
    estop --release    # releases it; arming again is still needed everywhere

It publishes std_msgs/Bool on emergency_stop with the contract's latched QoS (reliable,
transient-local), waits until every subscriber the graph shows has acknowledged it, says
which nodes those are, and exits: 0 when at least one took it, 1 when nobody is listening
(nothing was stopped). A node that starts later hears it only while a publisher holds it:
--hold keeps this one until Ctrl-C. It moves nothing else: on the robot, `estop` stops the
fans (fan_bridge, tvc_controller) and puts every ODrive axis in Estop (odrive_bridge).
"""
import argparse
import sys
import time

import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from std_msgs.msg import Bool

from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.cli import HelpFormatter

LINGER_S = 0.5  # after the first subscriber matched, for the others of the stack


def parse(argv):
    parser = argparse.ArgumentParser(prog='estop', description=__doc__.split('\n\n')[0],
                                     formatter_class=HelpFormatter)
    parser.add_argument('--release', action='store_true',
                        help='release the emergency stop (publish false)')
    parser.add_argument('--timeout', type=float, default=5.0, metavar='S',
                        help='how long to wait for a subscriber to match, and for every one to '
                        'acknowledge [s] (a discovery announcement missed is repeated after 3 s)')
    parser.add_argument('--hold', action='store_true',
                        help='keep publishing (latched) until Ctrl-C, for nodes that start later')
    args = parser.parse_args(remove_ros_args(argv)[1:])
    if not 0.0 < args.timeout <= 60.0:
        parser.error('--timeout must be within (0, 60] s')
    return args


def listeners(node, topic):
    """The nodes subscribed to topic, as the graph names them."""
    return sorted({f'{info.node_namespace.rstrip("/")}/{info.node_name}'
                   for info in node.get_subscriptions_info_by_topic(topic)})


def named_listeners(node, topic, deadline):
    """listeners() but this one, once the graph has named them all (a node's name arrives
    after its endpoints) or the deadline passed."""
    while True:
        heard = [name for name in listeners(node, topic) if name != '/estop']
        if not any('_UNKNOWN_' in name for name in heard) or time.monotonic() >= deadline:
            return heard
        rclpy.spin_once(node, timeout_sec=0.05)


def main(argv=None):
    argv = sys.argv if argv is None else argv
    args = parse(argv)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('estop')
    what = 'release' if args.release else 'emergency stop'
    try:
        publisher = node.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP, qos.LATCHED)
        deadline = time.monotonic() + args.timeout
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        publisher.publish(Bool(data=not args.release))
        # the subscribers found a moment later get it too (transient-local) while we live
        linger = time.monotonic() + LINGER_S
        while time.monotonic() < min(linger, deadline):
            rclpy.spin_once(node, timeout_sec=0.05)
        acked = publisher.wait_for_all_acked(
            rclpy.duration.Duration(seconds=max(0.1, deadline - time.monotonic())))
        topic = node.resolve_topic_name(contract.TOPIC_EMERGENCY_STOP)
        heard = named_listeners(node, topic, max(deadline, time.monotonic() + 1.0))
        if not heard:
            print(f'estop: nobody subscribes to {topic}: no {what} was received '
                  f'({publisher.get_subscription_count()} matched)', file=sys.stderr)
            return 1
        state = 'acknowledged by' if acked else 'sent, not every one acknowledged it, to'
        print(f'{what} {state} {len(heard)}: {", ".join(heard)}')
        if args.hold:
            print('holding it for nodes that start later; Ctrl-C ends', file=sys.stderr)
            while rclpy.ok():
                rclpy.spin_once(node, timeout_sec=0.2)
        return 0 if acked else 1
    except KeyboardInterrupt:
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
