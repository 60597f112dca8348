"""hardware_stack: the robot's nodes in one process and one executor (a composition).

    hardware_stack [--nodes imu_driver,odrive_bridge,fan_bridge,tvc_controller] \\
        --ros-args -p imu_driver:port:=/dev/ttyUSB0 -p fan_bridge:port:=/dev/ttyACM0 ...

The same nodes as their own executables, with the same parameters; a parameter goes to one
node with its name in front (`-p NODE:NAME:=VALUE`, rcl's syntax), without it to every node
that has it. The messages between them then cross no process boundary, and one executor
serves them all. Whether that pays, measured:
`bench/bench_latency.py --part hardware --composed` (bench/README.md). Here, above
jethr2_hw and jethr2_control, because those two never import each other.
"""
import argparse
import sys

from rclpy.utilities import remove_ros_args

from jethr2_control.tvc_node import TvcControllerNode
from jethr2_hw.fans.node import FanBridgeNode
from jethr2_hw.ins550.node import ImuDriverNode
from jethr2_hw.odrive.node import OdriveBridgeNode
from jethr2_hw.tfmini.node import RangeDriverNode
from jethr2_msgs_py.ros_node import run_nodes

# In the order they are made: the controller last, so that it is destroyed first and stops
# commanding before the bridges put the fans and the joints in their safe state.
NODES = {'imu_driver': ImuDriverNode, 'range_driver': RangeDriverNode,
         'odrive_bridge': OdriveBridgeNode, 'fan_bridge': FanBridgeNode,
         'tvc_controller': TvcControllerNode}


def node_names(text):
    names = [name for name in text.split(',') if name]
    unknown = [name for name in names if name not in NODES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f'{text!r}: a comma-separated list of {", ".join(NODES)}')
    return names


def main(args=None):
    argv = sys.argv if args is None else args
    # --help and every other argument are run_nodes' (node_cli): it knows the nodes chosen
    parser = argparse.ArgumentParser(prog='hardware_stack', add_help=False)
    parser.add_argument('--nodes', type=node_names, default=list(NODES))
    options, _ = parser.parse_known_args(remove_ros_args(argv)[1:])
    run_nodes([NODES[name] for name in NODES if name in options.nodes], argv,
              own_options={'--nodes': f'the nodes to run, comma-separated (all: {",".join(NODES)})'})


if __name__ == '__main__':
    main()
