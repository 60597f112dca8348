"""The unchanged tvc_controller on the hardware path: INS550 emulator -> imu_driver ->
tvc_controller -> fan_bridge -> Maestro emulator, TFmini-S emulator -> range_driver (the
hover mission, the controller's default, arms only with a height), and ODrive emulator ->
slcan -> odrive_bridge for joint_states and joint_commands. Every node and every emulator
but the Maestro's, which the test reads, is a process of its own, as users start them.

The emulators, which stand for devices keeping their own time, run at SCHED_FIFO (refused,
each warns and runs on); the nodes on the normal scheduler. One controller parameter
differs from the defaults: imu_timeout_periods, 100 (400 ms, its maximum) instead of 3
(12 ms). Beside two busy loops on this 2-core machine, 2026-12-17:
- on the normal scheduler, with the default watchdog, this test failed 1 run of 3 (IMU gaps
  of 56-202 ms at the controller);
- with the nodes at SCHED_FIFO too (`realtime_priority`), it failed 9 runs of 274 (3 %),
  each on a gap of 13 ms or more: a pty's bytes reach their reader through a kernel worker
  on the normal scheduler, which the busy loops delayed by up to 26 ms, and once every
  thread of imu_driver stood still for 314 ms. And one run hung: Fast DDS's asynchronous
  writer thread (`dds.asyn`) of odrive_bridge and of fan_bridge spun at 90 % of a core each
  while a reader lagged, and at SCHED_FIFO that starves every process below it (README).
The watchdog then rightly ends the flight in its failsafe; it has tests of its own. The
test asserts that no failsafe came between arming and the e-stop. fan_bridge keeps a 2 s
command timeout instead of 0.2 s for the same reason."""
import math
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
from jethr2_sim.emulators.maestro import MaestroEmulator
from jethr2_sim.emulators.pty_device import PtyDevice
from processes import stop

pytestmark = pytest.mark.slow  # processes of many seconds: `pytest -m "not slow"` skips them

P1_KNEE_RAD = math.radians(75.266)  # config/postures.yaml
DEVICE_PRIORITY = 30  # the emulated INS550, TFmini-S and ODrive: devices keep their own time


def test_controller_drives_the_hardware_bridges(spinner, ros_context, tmp_path):
    maestro_device = PtyDevice(tmp_path / 'maestro')
    maestro = MaestroEmulator(maestro_device)
    maestro.start()
    device = ('--realtime-priority', str(DEVICE_PRIORITY))  # refused, each warns and runs on
    ins_link, range_link, can_link = tmp_path / 'ins550', tmp_path / 'tfmini', tmp_path / 'can0'
    commands = {
        'odrive_emulator': ('jethr2_sim.emulators.odrive', '--slcan', str(can_link), *device),
        'ins550_emulator': ('jethr2_sim.emulators.ins550', '--link', str(ins_link), *device),
        'imu_driver': ('jethr2_hw.ins550.node', '--ros-args', '-p', f'port:={ins_link}',
                       '-p', 'reconnect_period:=0.1'),
        'tfmini_emulator': ('jethr2_sim.emulators.tfmini', '--link', str(range_link),
                            '--distance-cm', '60', *device),
        'range_driver': ('jethr2_hw.tfmini.node', '--ros-args', '-p', f'port:={range_link}',
                         '-p', 'reconnect_period:=0.1'),
        'tvc_controller': ('jethr2_control.tvc_node', '--ros-args',
                           '-p', 'imu_timeout_periods:=100.0'),
        'odrive_bridge': ('jethr2_hw.odrive.node', '--ros-args', '-p', 'can_interface:=slcan',
                          '-p', f'can_channel:={can_link}',
                          '-p', 'publish_rate_hz:=100.0'),
        'fan_bridge': ('jethr2_hw.fans.node', '--ros-args', '-p', f'port:={maestro_device.link}',
                       '-p', 'command_timeout:=2.0')}
    processes = []
    for name, command in commands.items():
        with open(tmp_path / f'{name}.log', 'wb') as log:  # a pipe nobody reads would block it
            processes.append(subprocess.Popen([sys.executable, '-m', *command], env=os.environ,
                                              stdout=log, stderr=subprocess.STDOUT))
    try:
        operator = spinner.add(Node('operator', context=ros_context))
        reasons, phases, failsafes = [], [], []

        def on_diagnostics(msg):
            for status in msg.status:
                if status.name.startswith('tvc_controller'):
                    phases.extend(kv.value for kv in status.values if kv.key == 'phase')
                    failsafes.extend(kv.value for kv in status.values if kv.key == 'failsafes')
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
        spinner.until(lambda: spinner.call(enable, SetBool.Request(data=True)).success, 30.0,
                      'the joints in closed loop')  # once the bridge has the bus open
        # the controller arms once the IMU and the joints are fresh; it then commands zero
        # thrust, which is what the fan bridge needs to arm
        spinner.until(lambda: spinner.call(arm_controller, SetBool.Request(data=True)).success,
                      30.0, 'the controller to arm')
        spinner.until(lambda: spinner.call(arm_fans, SetBool.Request(data=True)).success,
                      5.0, 'the fan bridge to arm')
        assert spinner.call(takeoff, Trigger.Request()).success
        curve = load_curves(resources.config_path('fans.yaml'), contract.FAN_NAMES)[
            contract.WAIST_FRONT_FAN]
        spinner.until(lambda: (maestro.pulse_us(0) or 0) > curve.pulse_for(30.0), 10.0,
                      lambda: f'the thrust profile on the Maestro (controller: {reasons[-1:]})')
        # the posture on the knee, as its axis's encoder reports it over the bus
        spinner.until(lambda: joint_states and abs(
            named_values(joint_states[-1], 'position', contract.JOINT_NAMES)['left_knee']
            - P1_KNEE_RAD) < 1e-3, 5.0, 'the posture on the knee axis')
        emergency_stop.publish(Bool(data=True))
        spinner.until(lambda: all(maestro.pulse_us(c) == 1000.0 for c in range(4)), 10.0,
                      'idle pulses after the e-stop')
        spinner.until(lambda: phases and phases[-1] == 'emergency_stop', 10.0,
                      'the controller in its e-stop phase')
        # no failsafe (the IMU watchdog's above all) from arming to the e-stop
        assert failsafes[-1] == '0', [r for r in reasons if 'failsafe' in r][:3]
    finally:
        for process in reversed(processes):
            stop(process)
        for name in commands:  # pytest shows them when the test fails
            print(f'--- {name}:', (tmp_path / f'{name}.log').read_text(errors='replace')[-2000:])
        maestro.stop()
        maestro_device.close()
