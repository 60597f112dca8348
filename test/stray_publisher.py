"""A node that publishes on a command topic beside the stack, as a forgotten script would:
what preflight must catch. It sends zero thrust (a disarmed fan_bridge ignores it anyway).

  python test/stray_publisher.py fan_commands
"""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState

from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import fan_thrusts_msg


def main(topic):
    rclpy.init()
    node = rclpy.create_node('stray_script')
    publisher = node.create_publisher(JointState, topic, qos.COMMANDS)
    node.create_timer(0.1, lambda: publisher.publish(
        fan_thrusts_msg(0, {fan: 0.0 for fan in contract.FAN_NAMES})))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main(sys.argv[1])
