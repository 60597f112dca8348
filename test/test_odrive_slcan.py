"""odrive_bridge as a process of its own, talking slcan over a pseudo-terminal to ten
emulated axes: 10 axes at 250 Hz for 10 s, gear ratio, sign and offset, a motor error by
name, re-arming, a stale axis, and every axis IDLE after the bridge stops; in process, the
adapter pulled and plugged again."""
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from jethr2_hw.odrive.cansimple import AxisState
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_hw.odrive.node import OdriveBridgeNode
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import joint_state_msg
from jethr2_sim.emulators.odrive import OdriveEmulator
from jethr2_sim.emulators.slcan import SlcanDevice
from test_odrive_bridge import joints_file
from processes import stop

RATE_HZ = 250
RUN_S = 10.0


@pytest.fixture
def rig(tmp_path, spinner, ros_context):
    path = joints_file(tmp_path)
    axes = load_joint_axes(path, contract.JOINT_NAMES)
    device = SlcanDevice(tmp_path / 'can0')
    emulator = OdriveEmulator(device, [a.node_id for a in axes.values()],
                              initial_positions={a.node_id: a.zero_offset_turns for a in axes.values()})
    emulator.start()
    bridge = subprocess.Popen(
        [sys.executable, '-m', 'jethr2_hw.odrive.node', '--ros-args',
         '-p', 'can_interface:=slcan', '-p', f'can_channel:={device.pty.link}',
         '-p', f'joints_file:={path}'],
        env=os.environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    node = spinner.add(Node('tester', context=ros_context))
    yield axes, emulator, bridge, node
    stop(bridge)
    emulator.stop()
    device.shutdown()


def test_ten_axes_at_250_hz_over_slcan(rig, spinner):
    axes, emulator, bridge, node = rig
    states, diagnostics = [], []
    node.create_subscription(JointState, contract.TOPIC_JOINT_STATES, states.append, qos.RECORD)
    node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                             lambda m: diagnostics.extend(m.status), 200)
    commands = node.create_publisher(JointState, contract.TOPIC_JOINT_COMMANDS, qos.COMMANDS)
    enable = node.create_client(SetBool, 'enable')
    spinner.until(lambda: enable.service_is_ready(), 60.0, 'the bridge process')
    spinner.until(lambda: states and len(states[-1].name) == 10, 30.0, 'joint_states of 10 axes')
    answer = spinner.call(enable, SetBool.Request(data=True))
    assert answer.success, answer.message

    centre = {name: (a.limits[0] + a.limits[1]) / 2 for name, a in axes.items()}
    amplitude = {name: min(0.3, (a.limits[1] - a.limits[0]) / 4) for name, a in axes.items()}

    def target(t):
        return {n: centre[n] + amplitude[n] * math.sin(2 * math.pi * 0.5 * t + k)
                for k, n in enumerate(axes)}
    start = time.monotonic()
    received_before = len(states)
    next_send = start
    while (t := time.monotonic() - start) < RUN_S:
        if time.monotonic() >= next_send:
            angles = target(t)
            commands.publish(joint_state_msg(0, angles.keys(), position=angles.values()))
            next_send += 1 / RATE_HZ
        spinner.executor.spin_once(timeout_sec=0)
    rate = (len(states) - received_before) / RUN_S
    # python-can's slcan reads byte by byte: with the bridge, the emulated axes and this
    # 250 Hz loop on 2 cores, 220-250 Hz of joint_states come through
    assert rate >= 0.8 * RATE_HZ
    # then hold still: the joints settle exactly where commanded (gear ratio, sign, offset)
    final = target(RUN_S)
    commands.publish(joint_state_msg(0, final.keys(), position=final.values()))
    def settled():
        latest = dict(zip(states[-1].name, states[-1].position))
        return all(abs(latest.get(n, math.inf) - v) < 1e-3 for n, v in final.items())
    spinner.until(settled, 5.0, lambda: 'the joints to settle: ' + ', '.join(
        f'{n} {dict(zip(states[-1].name, states[-1].position)).get(n, math.nan):.4f}/{v:.4f}'
        for n, v in final.items()))
    for name, angle in final.items():
        turns = emulator.axes[axes[name].node_id].position
        assert turns == pytest.approx(axes[name].to_motor_turns(angle), abs=1e-3 * 50)
    sample = dict(zip(states[-1].name, states[-1].position))
    assert np.allclose([sample[n] for n in final], list(final.values()), atol=1e-3)

    # a motor error on one axis: named in diagnostics within 3 heartbeat periods
    diagnostics.clear()
    emulator.inject_motor_error(axes['left_ankle_pitch'].node_id, 0x20000)
    spinner.until(lambda: any(s.name == 'odrive_bridge: left_ankle_pitch'
                              and 'MOTOR_THERMISTOR_OVER_TEMP' in s.message
                              and s.level == DiagnosticStatus.ERROR for s in diagnostics),
                  0.3 + 0.2, 'the motor error by name')  # 3 heartbeats, + DDS between processes
    answer = spinner.call(enable, SetBool.Request(data=True))
    assert answer.success, answer.message
    assert emulator.states()[axes['left_ankle_pitch'].node_id] == AxisState.CLOSED_LOOP_CONTROL

    # a silenced axis is reported stale
    emulator.silence(axes['right_hip_roll'].node_id)
    spinner.until(lambda: any(s.name == 'odrive_bridge: right_hip_roll' and 'stale' in s.message
                              for s in diagnostics), 3.0, 'the stale report')
    emulator.silence(axes['right_hip_roll'].node_id, False)

    # stopped, the bridge leaves every axis IDLE
    output = stop(bridge)
    assert bridge.returncode == 0, output
    assert set(emulator.states().values()) == {AxisState.IDLE}


def test_a_vanished_adapter_is_reported_and_reopened(tmp_path, spinner, ros_context):
    path = joints_file(tmp_path)
    axes = load_joint_axes(path, contract.JOINT_NAMES)
    device = SlcanDevice(tmp_path / 'can0')
    emulator = OdriveEmulator(device, [a.node_id for a in axes.values()])
    emulator.start()
    try:
        bridge = spinner.add(OdriveBridgeNode(context=ros_context, parameter_overrides=[
            Parameter('can_interface', value='slcan'),
            Parameter('can_channel', value=str(device.pty.link)),
            Parameter('joints_file', value=str(path)), Parameter('reconnect_period', value=0.1)]))
        node = spinner.add(Node('tester', context=ros_context))
        bus_reports = []
        node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                 lambda m: bus_reports.extend(
                                     s for s in m.status if s.name == 'odrive_bridge: bus'), 100)
        enable = node.create_client(SetBool, contract.SERVICE_ODRIVE_ENABLE)
        # python-can's slcan waits 2 s after opening the port
        spinner.until(lambda: bridge.link.connected, 10.0, 'the bridge to open the adapter')
        assert spinner.call(enable, SetBool.Request(data=True)).success

        device.unplug()
        spinner.until(lambda: any(s.level == DiagnosticStatus.ERROR and 'lost' in s.message
                                  for s in bus_reports), 3.0, 'the lost bus in diagnostics')
        spinner.until(lambda: not bridge.book.live(time.monotonic()), 3.0, 'every axis stale')
        answer = spinner.call(enable, SetBool.Request(data=True))
        assert not answer.success and 'CAN bus not open' in answer.message

        device.plug()
        spinner.until(lambda: bridge.link.connected and bridge.link.reconnects == 1, 5.0,
                      'the bridge to reopen the adapter')
        spinner.until(lambda: len(bridge.book.live(time.monotonic())) == len(axes), 3.0,
                      'heartbeats again')
        answer = spinner.call(enable, SetBool.Request(data=True))
        assert answer.success, answer.message
        knee = axes['left_knee']
        node.create_publisher(JointState, contract.TOPIC_JOINT_COMMANDS, qos.COMMANDS).publish(
            joint_state_msg(0, ['left_knee'], position=[0.5]))
        spinner.until(lambda: abs(emulator.axes[knee.node_id].input_pos
                                  - knee.to_motor_turns(0.5)) < 1e-4, 3.0, 'commands through again')
        bus_reports.clear()
        spinner.until(lambda: any(s.level == DiagnosticStatus.OK for s in bus_reports), 3.0,
                      'the bus OK in diagnostics')
    finally:
        emulator.stop()
        device.shutdown()
