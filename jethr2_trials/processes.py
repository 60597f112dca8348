"""The process supervisor of a trial: its node processes, started in sessions of their own,
stopped in a chosen order, never orphaned, and the signals that end a trial."""
import contextlib
import os
import random
import signal
import subprocess
import sys

from jethr2_msgs_py.ros_node import StopRequest

STOP_TIMEOUT_S = 10.0


class TrialError(RuntimeError):
    pass


def ros_environment(environ=None):
    """The environment for every ROS process of a trial: DDS on loopback, and a domain of
    its own unless the caller chose one."""
    env = dict(os.environ if environ is None else environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))
    env['PYTHONUNBUFFERED'] = '1'
    return env


def ros_args(**parameters):
    args = ['--ros-args']
    for name, value in parameters.items():
        if isinstance(value, bool):
            value = str(value).lower()
        args += ['-p', f'{name}:={value}']
    return args


class Processes:
    """Child processes in their own sessions, stopped in a chosen order, never orphaned:
    each is ended by SIGTERM should this process die without stopping it (trial_child)."""

    def __init__(self, log_dir, env):
        self.log_dir = log_dir
        self.env = env
        self.children = {}

    def start(self, name, module, args):
        with open(self.log_dir / f'{name}.log', 'w') as log:  # the child keeps its own
            self.children[name] = subprocess.Popen(
                [sys.executable, '-m', 'jethr2_trials.trial_child', str(os.getpid()), module,
                 *args], stdout=log, stderr=subprocess.STDOUT, env=self.env,
                start_new_session=True)

    def check_alive(self):
        for name, child in self.children.items():
            if child.poll() is not None:
                tail = (self.log_dir / f'{name}.log').read_text().strip().splitlines()[-5:]
                raise TrialError(f'{name} exited with {child.returncode}: ' + ' | '.join(tail))

    def stop(self, name):
        child = self.children.pop(name, None)
        if child is None or child.poll() is not None:
            return
        child.send_signal(signal.SIGINT)
        try:
            child.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()

    def stop_all(self):
        for name in list(self.children):
            self.stop(name)


# Ctrl-C and SIGTERM while stop_on_signals() is active: the first ends the trial at the next
# wait (between two spins: raised inside rclpy it would surface as an unrelated
# RuntimeError), a second at once.
STOP = StopRequest()


@contextlib.contextmanager
def stop_on_signals():
    """SIGINT and SIGTERM ask STOP to end the trial; the previous handlers come back after."""
    STOP.requested = False
    previous = {number: signal.signal(number, STOP) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
