"""The unchanged tvc_controller on the hardware path: INS550 emulator -> imu_driver ->
tvc_controller -> fan_bridge -> Maestro emulator, TFmini-S emulator -> range_driver (the
hover mission, the controller's default, arms only with a height), and odrive_bridge with
emulated axes for joint_states and joint_commands.

One controller parameter differs from the defaults: imu_timeout_periods, 100 (400 ms, its
maximum) instead of 3. With four busy Python processes on this 2-core machine the IMU stream
reaching the controller showed gaps of 56 ms (its own processes) to 111 ms (threads in this
test's process), and once 202 ms in a full fresh-clone run; the default 12 ms watchdog then
rightly ends the flight in its failsafe. The IMU chain still runs as processes of its own,
as on the robot. For the same reason fan_bridge's command timeout is 2 s instead of 0.2 s: a
loaded run saw the controller's commands pause beyond 0.2 s, and the bridge rightly ramped
the fans down. Both timeouts have tests of their own. On 2026-12-17, with the default
watchdog and two busy loops beside it, this test passed 2 runs of 3: the bridges share this
process with the test's spinner, and the stack as processes (bench_latency, hardware part)
holds the period with one busy loop, not yet this."""
import math
import os
import subprocess
import sys
import uuid

import can
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from jethr2_hw.fans.node import FanBridgeNode
from jethr2_hw.fans.thrust_curve import load_curves
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_hw.odrive.node import OdriveBridgeNode
from jethr2_msgs_py import contract, qos, resources
from jethr2_sim.emulators.maestro import MaestroEmulator
from jethr2_sim.emulators.odrive import OdriveEmulator
from jethr2_sim.emulators.pty_device import PtyDevice
from processes import stop

pytestmark = pytest.mark.slow  # processes of many seconds: `pytest -m "not slow"` skips them

P1_KNEE_RAD = math.radians(75.266)  # config/postures.yaml


def test_controller_drives_the_hardware_bridges(spinner, ros_context, tmp_path):
    ins_link, range_link = tmp_path / 'ins550', tmp_path / 'tfmini'
    maestro_device = PtyDevice(tmp_path / 'maestro')
    maestro = MaestroEmulator(maestro_device)
    channel = f'hw-{uuid.uuid4().hex}'
    can_bus = can.Bus(interface='virtual', channel=channel)
    axes = load_joint_axes(resources.config_path('joints.yaml'), contract.JOINT_NAMES)
    # the ODrive's own default of 10 ms for the cyclic estimates (250 Hz is a setting), so
    # that the bridges and emulators sharing this process leave the IMU chain some CPU
    odrives = OdriveEmulator(can_bus, [a.node_id for a in axes.values()], encoder_period_s=0.01)
    for emulator in (maestro, odrives):
        emulator.start()
    processes = [subprocess.Popen([sys.executable, '-m', *command], env=os.environ,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
                 for command in (('jethr2_sim.emulators.ins550', '--link', str(ins_link)),
                                 ('jethr2_hw.ins550.node', '--ros-args', '-p', f'port:={ins_link}',
                                  '-p', 'reconnect_period:=0.1'),
                                 ('jethr2_sim.emulators.tfmini', '--link', str(range_link),
                                  '--distance-cm', '60'),
                                 ('jethr2_hw.tfmini.node', '--ros-args', '-p', f'port:={range_link}',
                                  '-p', 'reconnect_period:=0.1'),
                                 ('jethr2_control.tvc_node', '--ros-args',
                                  '-p', 'imu_timeout_periods:=100.0'))]
    try:
        spinner.add(OdriveBridgeNode(context=ros_context, parameter_overrides=[
            Parameter('can_interface', value='virtual'), Parameter('can_channel', value=channel),
            Parameter('publish_rate_hz', value=100.0)]))
        fans = spinner.add(FanBridgeNode(context=ros_context, parameter_overrides=[
            Parameter('port', value=str(maestro_device.link)),
            Parameter('command_timeout', value=2.0)]))
        operator = spinner.add(Node('operator', context=ros_context))
        reasons, phases = [], []

        def on_diagnostics(msg):
            for status in msg.status:
                if status.name.startswith('tvc_controller'):
                    phases.extend(kv.value for kv in status.values if kv.key == 'phase')
                    reasons.append(status.message)
        operator.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                     on_diagnostics, 50)
        enable = operator.create_client(SetBool, 'enable')
        arm_controller = operator.create_client(SetBool, contract.SERVICE_ARM)
        arm_fans = operator.create_client(SetBool, '/fan_bridge/arm')
        takeoff = operator.create_client(Trigger, contract.SERVICE_TAKEOFF)
        emergency_stop = operator.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP,
                                                   qos.LATCHED)

        spinner.until(enable.service_is_ready, 30.0, 'the ODrive bridge')
        assert spinner.call(enable, SetBool.Request(data=True)).success  # joints closed loop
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
                      lambda: f'the thrust profile on the Maestro (controller: {reasons[-1:]}; '
                      f'fans: {fans.safety.reason})')
        knee = axes['left_knee']
        spinner.until(lambda: abs(odrives.axes[knee.node_id].input_pos
                                  - knee.to_motor_turns(P1_KNEE_RAD)) < 1e-3, 5.0,
                      'the posture on the knee axis, in motor turns')
        emergency_stop.publish(Bool(data=True))
        spinner.until(lambda: all(maestro.pulse_us(c) == 1000.0 for c in range(4)), 10.0,
                      'idle pulses after the e-stop')
        spinner.until(lambda: phases and phases[-1] == 'emergency_stop', 10.0,
                      'the controller in its e-stop phase')
    finally:
        for process in reversed(processes):
            stop(process)
        for emulator in (maestro, odrives):
            emulator.stop()
        can_bus.shutdown()
        maestro_device.close()
