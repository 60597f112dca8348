"""The unchanged tvc_controller on the hardware path: INS550 emulator -> imu_driver ->
tvc_controller -> fan_bridge -> Maestro emulator, TFmini-S emulator -> range_driver (the
hover mission, the controller's default, arms only with a height), and ODrive emulator ->
slcan -> odrive_bridge for joint_states and joint_commands. Every emulator but the
Maestro's, which the test reads, is a process of its own; the nodes are too, as users start
them, or all five in hardware_stack's one process (the test runs both ways).

The emulators, which stand for devices keeping their own time, run at SCHED_FIFO (where
refused, each warns and runs on); the nodes on the normal scheduler. The test is about the
path, not about this host's scheduling, so both ways two parameters differ from their
defaults:
- tvc_controller's imu_timeout_periods is 100 (400 ms, its maximum) instead of 3 (12 ms);
- fan_bridge's command timeout is 2 s instead of 0.2 s, for the same reason.
Whether the stack holds the default 12 ms is a figure of bench/bench_latency.py --part
hardware [--composed], which counts the controller's reports with a gap beyond it. On
2026-12-21 the composed stack took 95 % of a core with nothing beside it (median wire to
wire 7.2 ms, largest IMU gap 22 ms; the code of 2026-12-18 read 16 ms and 46 ms then, and
62-70 %, 1.1-1.6 ms and 8-12 ms on 2026-12-18 beside a busy loop): on this shared host a
12 ms deadline passes or fails with the hour. A loaded CI run then ended all eight takeoffs
in the default watchdog's failsafe (gaps of 12.2-25.3 ms). The watchdog itself has tests of
its own (test_controller, test_nodes). A takeoff that still ends in the watchdog's failsafe,
a stall of 400 ms, is flown again (FLIGHT_ATTEMPTS); any other failsafe between arming and
the e-stop fails the test."""
import functools
import os
import subprocess
import sys

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from jethr2_hw.fans.thrust_curve import load_curves
from jethr2_msgs_py import contract, qos, resources
from jethr2_msgs_py.convert import named_values
from jethr2_msgs_py.robot_model import DEFAULT_POSTURE, load_postures
from jethr2_sim.emulators.maestro import MaestroEmulator
from jethr2_sim.emulators.pty_device import PtyDevice
from jethr2_trials import hardware_stack
from processes import stop

pytestmark = pytest.mark.slow  # processes of many seconds: `pytest -m "not slow"` skips them

# the default posture's knee (config/postures.yaml), which the controller commands
KNEE_RAD = load_postures(resources.config_path('postures.yaml'))[0][DEFAULT_POSTURE].joint_positions[
    'left_knee']
DEVICE_PRIORITY = 30  # the emulated INS550, TFmini-S and ODrive: devices keep their own time
# A host that keeps the stack off the CPU for the relaxed watchdog's 400 ms ends the takeoff
# in its failsafe, as it should: that attempt is flown again, up to this many.
FLIGHT_ATTEMPTS = 8


# each node's own executable, as its module: the nodes hardware_stack composes
NODE_MODULES = {name: node.__module__ for name, node in hardware_stack.NODES.items()}


WATCHDOG_FAILSAFE = 'failsafe: no IMU sample'  # how the controller words the watchdog's


def watchdog_failsafe_since(reasons, seen):
    """Whether the controller has reported the IMU watchdog's failsafe since reasons[seen]."""
    return any(WATCHDOG_FAILSAFE in r for r in reasons[seen:])


@pytest.mark.parametrize('composed', [False, True], ids=['processes', 'hardware_stack'])
def test_controller_drives_the_hardware_bridges(spinner, ros_context, tmp_path, composed):
    """The nodes as processes of their own, or together in hardware_stack's one process
    (each parameter then named for its node)."""
    maestro_device = PtyDevice(tmp_path / 'maestro')
    maestro = MaestroEmulator(maestro_device)
    maestro.start()
    device = ('--realtime-priority', str(DEVICE_PRIORITY))  # where refused, each warns and runs on
    ins_link, range_link, can_link = tmp_path / 'ins550', tmp_path / 'tfmini', tmp_path / 'can0'
    parameters = {
        'imu_driver': {'port': ins_link, 'reconnect_period': 0.1},
        'range_driver': {'port': range_link, 'reconnect_period': 0.1},
        'tvc_controller': {'imu_timeout_periods': 100.0},
        'odrive_bridge': {'can_interface': 'slcan', 'can_channel': can_link,
                          'publish_rate_hz': 100.0},
        'fan_bridge': {'port': maestro_device.link, 'command_timeout': 2.0}}
    commands = {
        'odrive_emulator': ('jethr2_sim.emulators.odrive', '--slcan', str(can_link), *device),
        'ins550_emulator': ('jethr2_sim.emulators.ins550', '--link', str(ins_link), *device),
        'tfmini_emulator': ('jethr2_sim.emulators.tfmini', '--link', str(range_link),
                            '--distance-cm', '60', *device)}
    if composed:
        commands['hardware_stack'] = ('jethr2_trials.hardware_stack', '--ros-args', *(
            arg for node, values in parameters.items() for name, value in values.items()
            for arg in ('-p', f'{node}:{name}:={value}')))
    else:
        commands.update({node: (NODE_MODULES[node], '--ros-args', *(
            arg for name, value in values.items() for arg in ('-p', f'{name}:={value}')))
            for node, values in parameters.items()})
    processes = []
    for name, command in commands.items():
        with open(tmp_path / f'{name}.log', 'wb') as log:  # a pipe nobody reads would block it
            processes.append(subprocess.Popen([sys.executable, '-m', *command], env=os.environ,
                                              stdout=log, stderr=subprocess.STDOUT))
    try:
        operator = spinner.add(Node('operator', context=ros_context))
        reasons, phases = [], []

        def on_diagnostics(msg):
            for status in msg.status:
                if status.name.startswith('tvc_controller'):
                    phases.extend(kv.value for kv in status.values if kv.key == 'phase')
                    reasons.append(status.message)
        operator.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                     on_diagnostics, 50)
        joint_states = []
        operator.create_subscription(JointState, contract.TOPIC_JOINT_STATES,
                                     joint_states.append, qos.SENSOR_SUBSCRIBE)
        enable = operator.create_client(SetBool, 'enable')
        arm_controller = operator.create_client(SetBool, contract.SERVICE_ARM)
        arm_fans = operator.create_client(SetBool, '/fan_bridge/arm')
        takeoff = operator.create_client(Trigger, contract.SERVICE_TAKEOFF)
        emergency_stop = operator.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP,
                                                   qos.LATCHED)

        spinner.until(enable.service_is_ready, 30.0, 'the ODrive bridge')
        # once the bridge has the bus open; enabling answers within its enable_timeout (1 s)
        spinner.ask_until_success(enable, SetBool.Request(data=True), 30.0,
                                  'the joints in closed loop', answer_s=10.0)
        curve = load_curves(resources.config_path('fans.yaml'), contract.FAN_NAMES)[
            contract.WAIST_FRONT_FAN]
        for _ in range(FLIGHT_ATTEMPTS):
            watchdog_failsafe = functools.partial(watchdog_failsafe_since, reasons, len(reasons))

            # the controller arms once the IMU and the joints are fresh; it then commands zero
            # thrust, which is what the fan bridge needs to arm
            spinner.ask_until_success(arm_controller, SetBool.Request(data=True), 30.0,
                                      'the controller to arm')
            spinner.ask_until_success(arm_fans, SetBool.Request(data=True), 5.0,
                                      'the fan bridge to arm')
            assert spinner.call(takeoff, Trigger.Request()).success
            spinner.until(lambda failsafe=watchdog_failsafe: failsafe() or (
                maestro.pulse_us(0) or 0) > curve.pulse_for(30.0), 10.0,
                lambda: f'the thrust profile on the Maestro (controller: {reasons[-1:]})')
            # the posture on the knee, as its axis's encoder reports it over the bus
            spinner.until(lambda failsafe=watchdog_failsafe: failsafe() or (joint_states and abs(
                named_values(joint_states[-1], 'position', contract.JOINT_NAMES)['left_knee']
                - KNEE_RAD) < 1e-3), 5.0, 'the posture on the knee axis')
            if not watchdog_failsafe():
                break
            # the watchdog did its job: the fans ramp down, the controller disarms
            spinner.until(lambda: phases and phases[-1] == 'disarmed', 10.0,
                          'the failsafe to disarm the controller')
        else:
            raise AssertionError(f'each of {FLIGHT_ATTEMPTS} takeoffs ended in the IMU '
                                 f'watchdog\'s failsafe: {[r for r in reasons if "failsafe" in r]}')
        emergency_stop.publish(Bool(data=True))
        spinner.until(lambda: all(maestro.pulse_us(c) == 1000.0 for c in range(4)), 10.0,
                      'idle pulses after the e-stop')
        spinner.until(lambda: phases and phases[-1] == 'emergency_stop', 10.0,
                      'the controller in its e-stop phase')
    finally:
        for process in reversed(processes):
            stop(process)
        for name in commands:  # pytest shows them when the test fails
            print(f'--- {name}:', (tmp_path / f'{name}.log').read_text(errors='replace')[-2000:])
        maestro.stop()
        maestro_device.close()
    # from arming to the e-stop no failsafe but the IMU watchdog's: the controller logs each
    # (its diagnostics may not have told one that came just before the e-stop)
    log = (tmp_path / ('hardware_stack.log' if composed else 'tvc_controller.log')).read_text(
        errors='replace')
    entered = [line for line in log.splitlines() if 'phase failsafe:' in line]
    assert all(WATCHDOG_FAILSAFE in line for line in entered), entered
