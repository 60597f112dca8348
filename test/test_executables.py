"""Every executable in setup.py is safe to ask: `--help` prints and exits 0, an unknown
argument (and, for a node, a parameter out of its range) is exit 2 with the reason; none of
them opens a device or puts a node on the domain meanwhile. The device parameters point at
paths whose every open a hook in the children records (sitecustomize's audit hook)."""
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import rclpy

from setup_executables import EXECUTABLES

pytestmark = pytest.mark.slow  # some 50 process starts

RECORDER = '''import os, sys
_log, _watched = os.environ['JETHR2_OPEN_LOG'], os.environ['JETHR2_WATCHED']
def _hook(event, args):
    if event in ('open', 'os.symlink', 'socket.connect') and args and isinstance(args[0], (str, bytes)):
        path = os.fsdecode(args[0])
        if path.startswith(_watched):
            with open(_log, 'a') as log:
                log.write(f'{event} {path}\\n')
sys.addaudithook(_hook)
'''
NODES = {'tvc_controller', 'sim_plant', 'hil_plant', 'imu_driver', 'range_driver',
         'odrive_bridge', 'fan_bridge', 'trial_recorder', 'hardware_stack'}


def device_parameters(name, devices):
    """The parameters that name a device or a file the executable would write, at devices/."""
    ports = {'imu_driver': {'port': devices / 'ttyUSB0'},
             'range_driver': {'port': devices / 'ttyUSB1'},
             'fan_bridge': {'port': devices / 'ttyACM0'},
             'odrive_bridge': {'can_interface': 'slcan', 'can_channel': devices / 'ttyACM1'},
             'hil_plant': {f'{d}_link': devices / d for d in ('ins550', 'maestro', 'tfmini', 'slcan')},
             'trial_recorder': {'output': devices / 'bag'}}
    if name == 'hardware_stack':
        return {f'{node}:{key}': value for node in ('imu_driver', 'range_driver', 'fan_bridge',
                                                   'odrive_bridge')
                for key, value in ports[node].items()}
    return ports.get(name, {})


def ros_args(parameters, extra=()):
    if not parameters and not extra:
        return []
    return ['--ros-args', *[a for k, v in parameters.items() for a in ('-p', f'{k}:={v}')], *extra]


def run(name, arguments, env):
    return subprocess.run([Path(sys.executable).with_name(name), *arguments], env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.fixture
def watched(tmp_path, ros_domain):
    """(environment of the children, the devices folder, the log of opens)."""
    (tmp_path / 'site').mkdir()
    (tmp_path / 'site' / 'sitecustomize.py').write_text(RECORDER)
    devices = tmp_path / 'devices'
    devices.mkdir()
    log = tmp_path / 'opens.log'
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(tmp_path / 'site'), *filter(None, [os.environ.get('PYTHONPATH')])]),
        JETHR2_OPEN_LOG=str(log), JETHR2_WATCHED=str(devices))
    return env, devices, log


class NodeNames:
    """Every node name seen on the domain while it runs (a thread polls the graph)."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('graph_watch', context=self.context)
        self.seen = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()

    def _poll(self):
        while not self._stop.is_set():
            self.seen.update(self.node.get_node_names())
            time.sleep(0.02)

    def close(self):
        self._stop.set()
        self._thread.join()
        self.node.destroy_node()
        self.context.try_shutdown()
        return self.seen - {'graph_watch'}


def test_every_executable_answers_help_and_refuses_what_it_does_not_take(watched):
    env, devices, log = watched
    names = NodeNames()
    try:
        for name in EXECUTABLES:
            parameters = device_parameters(name, devices)
            asked = run(name, ['--help', *ros_args(parameters)], env)
            assert asked.returncode == 0, (name, asked.stderr)
            assert asked.stdout.startswith('usage:'), name
            wrong = run(name, ['--no-such-option', *ros_args(parameters)], env)
            assert wrong.returncode == 2, (name, wrong.stdout, wrong.stderr)
            # a tool may name a required argument first; either way it says why
            assert 'error:' in wrong.stderr and (name not in NODES or 'no-such-option' in wrong.stderr), name
            if name in NODES:
                prefix = 'fan_bridge:' if name == 'hardware_stack' else ''
                bad = run(name, ros_args(parameters, ['-p', f'{prefix}realtime_priority:=100']), env)
                assert bad.returncode == 2, (name, bad.stderr)
                assert 'realtime_priority = 100 is above its maximum 99' in bad.stderr, name
                assert 'parameters (-p NAME:=VALUE' in asked.stdout, name
    finally:
        appeared = names.close()
    assert not log.exists(), log.read_text()
    assert not any(devices.iterdir())
    assert appeared == set()


def test_the_open_recorder_and_the_graph_watch_see_a_driver_started_for_real(watched):
    """The checks above can fail: a driver started for real opens its port, and the hook
    records it; its node appears on the domain, and the watch sees it."""
    env, devices, log = watched
    names = NodeNames()
    process = subprocess.Popen([Path(sys.executable).with_name('imu_driver'),
                                *ros_args({'port': devices / 'ttyUSB0', 'reconnect_period': 0.1})],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not (log.exists() and 'ttyUSB0' in log.read_text()):
            assert time.monotonic() < deadline, 'imu_driver never tried its port'
            time.sleep(0.1)
        while 'imu_driver' not in names.seen:
            assert time.monotonic() < deadline, 'the watch never saw imu_driver'
            time.sleep(0.1)
    finally:
        process.terminate()
        process.wait(30)
        names.close()


def test_the_help_of_a_node_lists_every_parameter_with_its_range():
    from jethr2_hw.fans.node import FanBridgeNode
    from jethr2_msgs_py.node_cli import help_text
    text = help_text([FanBridgeNode.INFO], 'fan_bridge')
    for spec in FanBridgeNode.INFO.parameters:
        assert f'  {spec.name} = {spec.default!r}' in text
    assert 'pwm_max_us = 2000.0  (1500.0 … 2200.0)' in text
    assert '~/arm (std_srvs/SetBool)' in text
