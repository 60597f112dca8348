"""The HIL stack as a lab would run it before a flight, for the operator tools' tests: the
plant playing every device, the drivers and bridges on its ptys, the controller, each a
process; the joints enabled (holding the posture), as an operator does before preflight.

  python test/hil_bench.py DIR [plant NAME:=VALUE ...]   # by hand: runs until Ctrl-C
"""
import contextlib
import os
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import SetBool

from jethr2_trials.processes import Processes, ros_environment
from jethr2_trials.stacks import HIL_DEVICES, HilStack
from processes import stop

STARTUP_TIMEOUT_S = 60.0
# the stack as on a robot's computer set up for it (docs/performance.md), below the plant:
# the e-stop's 100 ms are the nodes', not those of a machine shared with busy loops
STACK_PRIORITY = 5


class Bench:
    def __init__(self, out, plant=None, controller=None):
        self.out = Path(out)
        self.env = ros_environment()
        self.processes = Processes(self.out, self.env)
        self.links = {name: self.out / 'devices' / name for name in HIL_DEVICES}
        # the processes a HIL trial starts (stacks.HilStack), the plant at its priority
        self.stack = HilStack(STACK_PRIORITY)
        self.plant = {**self.stack.plant_defaults(), **(plant or {})}
        self.controller = dict(controller or {})
        self.extras = []

    def start(self):
        self.out.mkdir(parents=True, exist_ok=True)
        self.stack.start(self.processes, self, self.out, self.plant, self.controller)

    def start_more(self, *command):
        """One more process beside the stack (a twin, a stray publisher), on its domain."""
        with open(self.out / f'extra{len(self.extras)}.log', 'w') as log:  # the child keeps it
            self.extras.append(subprocess.Popen(
                [sys.executable, *command], stdout=log, stderr=subprocess.STDOUT, env=self.env))
        return self.extras[-1]

    def stop_more(self):
        while self.extras:
            stop(self.extras.pop())

    def wait_for(self, condition, timeout_s, what, processes):
        """What HilStack.start asks of a trial's client: the condition, with a deadline and
        an eye on the processes."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            processes.check_alive()
            if time.monotonic() > deadline:
                raise TimeoutError(f'{what}: not within {timeout_s:g} s')
            time.sleep(0.1)

    @contextlib.contextmanager
    def _node(self):
        """A node of the bench's own on the stack's domain, with its executor."""
        context = Context()
        rclpy.init(context=context, domain_id=int(self.env['ROS_DOMAIN_ID']),
                   signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node('bench', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            yield node, executor
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.shutdown(context=context)

    def call(self, service, value, what, timeout_s=STARTUP_TIMEOUT_S):
        """A SetBool service called until it succeeds."""
        with self._node() as (node, executor):
            client = node.create_client(SetBool, service)
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                self.processes.check_alive()
                if client.wait_for_service(timeout_sec=0.5):
                    future = client.call_async(SetBool.Request(data=value))
                    executor.spin_until_future_complete(future, timeout_sec=5.0)
                    if future.done() and future.result().success:
                        return future.result().message
                time.sleep(0.5)
            raise TimeoutError(f'{what}: no success within {timeout_s:g} s')

    def enable_joints(self):
        return self.call('/enable', True, 'ODrive enable')

    def set_plant_parameter(self, name, value):
        """A parameter of hil_plant set at run time (the hand's tilt)."""
        with self._node() as (node, executor):
            client = node.create_client(SetParameters, '/hil_plant/set_parameters')
            if not client.wait_for_service(timeout_sec=STARTUP_TIMEOUT_S):
                raise TimeoutError('hil_plant/set_parameters')
            future = client.call_async(SetParameters.Request(
                parameters=[Parameter(name, value=value).to_parameter_msg()]))
            executor.spin_until_future_complete(future, timeout_sec=STARTUP_TIMEOUT_S)
            result = future.result().results[0]
            if not result.successful:
                raise ValueError(f'{name}: {result.reason}')

    def stop(self):
        self.stop_more()
        self.processes.stop_all()


@contextlib.contextmanager
def bench(out, plant=None, controller=None, enable=True):
    stack = Bench(out, plant, controller)
    try:
        stack.start()
        if enable:
            stack.enable_joints()
        yield stack
    finally:
        stack.stop()


def main(argv):
    out, *overrides = argv
    plant = dict(item.split(':=', 1) for item in overrides)
    with bench(out, plant) as stack:
        print(f'HIL stack up: ROS_DOMAIN_ID={stack.env["ROS_DOMAIN_ID"]}, logs in {out}',
              flush=True)
        with contextlib.suppress(KeyboardInterrupt):
            while True:
                stack.processes.check_alive()
                time.sleep(1.0)


if __name__ == '__main__':
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    main(sys.argv[1:])
