"""odrive_bridge as a process of its own, talking slcan over a pseudo-terminal to ten
emulated axes: every command of 4 s at 250 Hz reaches every axis in order, gear ratio, sign
and offset, a motor error by name, re-arming, a stale axis, and every axis IDLE after the
bridge stops; in process, the adapter pulled and plugged again."""
import math
import os
import struct
import subprocess
import sys
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from jethr2_hw.odrive import cansimple as cs
from jethr2_hw.odrive.cansimple import AxisState, Cmd
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_hw.odrive.node import OdriveBridgeNode
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import joint_state_msg
from jethr2_sim.emulators.odrive import OdriveEmulator
from jethr2_sim.emulators.slcan import SlcanDevice
from processes import stop
from test_odrive_bridge import joints_file

pytestmark = pytest.mark.slow  # processes of many seconds: `pytest -m "not slow"` skips them

RATE_HZ = 250
COMMANDS = 1000  # 4 s of joint_commands at 250 Hz, when the machine keeps up
IN_FLIGHT = 20  # commands published ahead of the axes: well inside every queue's depth


def float32(value):
    return struct.unpack('<f', struct.pack('<f', value))[0]


def without_repeats(values):
    """The keepalive sends the latest setpoint again: consecutive repeats are one command."""
    return [v for k, v in enumerate(values) if k == 0 or v != values[k - 1]]


@pytest.fixture
def rig(tmp_path, spinner, ros_context):
    path = joints_file(tmp_path)
    axes = load_joint_axes(path, contract.JOINT_NAMES)
    device = SlcanDevice(tmp_path / 'can0')
    emulator = OdriveEmulator(device, [a.node_id for a in axes.values()],
                              initial_positions={a.node_id: a.zero_offset_turns for a in axes.values()})
    emulator.start()
    # A heartbeat late by a loaded machine must not make an axis stale here, nor closed loop
    # slow to come: staleness and enable have their own tests; this one is about every
    # command crossing the processes and the bus.
    log = tmp_path / 'odrive_bridge.log'
    with open(log, 'wb') as output:  # a file: a pipe nobody reads would block its logging
        bridge = subprocess.Popen(
            [sys.executable, '-m', 'jethr2_hw.odrive.node', '--ros-args',
             '-p', 'can_interface:=slcan', '-p', f'can_channel:={device.pty.link}',
             '-p', f'joints_file:={path}', '-p', 'heartbeat_timeout:=3.0',
             '-p', 'enable_timeout:=20.0'],
            env=os.environ, stdout=output, stderr=subprocess.STDOUT)
    node = spinner.add(Node('tester', context=ros_context))
    bridge.log = log
    yield axes, emulator, bridge, node
    stop(bridge)
    emulator.stop()
    device.shutdown()


def test_every_command_reaches_the_ten_axes_over_slcan(rig, spinner):
    """Whatever the machine's speed: every joint command reaches every axis, in order, at
    the right motor turns (gear ratio, sign, offset); joint_states follow them. The rate
    that gets through is a bench figure (bench/bench_odrive.py)."""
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

    received = {axis.node_id: [] for axis in axes.values()}

    def observe(node_id, cmd, data):  # the emulator's thread
        if cmd == Cmd.SET_INPUT_POS:
            received[node_id].append(cs.decode_set_input_pos(data)[0])
    emulator.observer = observe
    centre = {name: (a.limits[0] + a.limits[1]) / 2 for name, a in axes.items()}
    amplitude = {name: min(0.3, (a.limits[1] - a.limits[0]) / 4) for name, a in axes.items()}

    def target(k):
        return {n: centre[n] + amplitude[n] * math.sin(2 * math.pi * 0.5 * k / RATE_HZ + j)
                for j, n in enumerate(axes)}
    sent = [target(k) for k in range(COMMANDS)]
    expected = {axes[n].node_id: [float32(axes[n].to_motor_turns(s[n])) for s in sent]
                for n in axes}
    arrived = {node_id: set() for node_id in received}
    scanned = dict.fromkeys(received, 0)

    def arrived_up_to(k):
        for node_id, values in received.items():
            count = len(values)
            arrived[node_id].update(values[scanned[node_id]:count])
            scanned[node_id] = count
        return all(expected[node_id][k] in arrived[node_id] for node_id in received)
    states_before = len(states)
    next_send = time.monotonic()
    for k, angles in enumerate(sent):
        if k >= IN_FLIGHT:  # flow control: never more than IN_FLIGHT ahead of the axes
            spinner.until(lambda k=k: arrived_up_to(k - IN_FLIGHT), 30.0, lambda k=k: (
                f'command {k - IN_FLIGHT} at every axis; missing at nodes '
                + ', '.join(f'{i} (expected {expected[i][k - IN_FLIGHT]!r}, last got '
                            f'{received[i][-3:]})' for i in received
                            if expected[i][k - IN_FLIGHT] not in arrived[i])
                + '\n--- bridge log\n' + bridge.log.read_text()[-3000:]))
        while time.monotonic() < next_send:
            spinner.executor.spin_once(timeout_sec=max(0.0, next_send - time.monotonic()))
        commands.publish(joint_state_msg(0, angles.keys(), position=angles.values()))
        next_send = max(next_send + 1 / RATE_HZ, time.monotonic() - 0.1)
    spinner.until(lambda: all(without_repeats(received[i])[-1:] == expected[i][-1:]
                              for i in received), 30.0, 'the last command at every axis')
    for node_id, values in received.items():
        got = without_repeats(values)
        assert got[-COMMANDS:] == expected[node_id], f'node {node_id}'
        assert len(got) <= COMMANDS + 1, f'node {node_id}'  # and at most enable's hold before
    assert len(states) > states_before  # joint_states kept coming

    # held still, the joints settle exactly where commanded
    final = sent[-1]
    def settled():
        latest = dict(zip(states[-1].name, states[-1].position))
        return all(abs(latest.get(n, math.inf) - v) < 1e-3 for n, v in final.items())
    spinner.until(settled, 10.0, lambda: 'the joints to settle: ' + ', '.join(
        f'{n} {dict(zip(states[-1].name, states[-1].position)).get(n, math.nan):.4f}/{v:.4f}'
        for n, v in final.items()))
    for name, angle in final.items():
        turns = emulator.axes[axes[name].node_id].position
        assert turns == pytest.approx(axes[name].to_motor_turns(angle), abs=1e-3 * 50)

    # a motor error on one axis is named in diagnostics, and enable re-arms it
    diagnostics.clear()
    emulator.inject_motor_error(axes['left_ankle_pitch'].node_id, 0x20000)
    spinner.until(lambda: any(s.name == 'odrive_bridge: left_ankle_pitch'
                              and 'MOTOR_THERMISTOR_OVER_TEMP' in s.message
                              and s.level == DiagnosticStatus.ERROR for s in diagnostics),
                  10.0, 'the motor error by name')
    answer = spinner.call(enable, SetBool.Request(data=True))
    assert answer.success, answer.message
    assert emulator.states()[axes['left_ankle_pitch'].node_id] == AxisState.CLOSED_LOOP_CONTROL

    # a silenced axis is reported stale
    emulator.silence(axes['right_hip_roll'].node_id)
    spinner.until(lambda: any(s.name == 'odrive_bridge: right_hip_roll' and 'stale' in s.message
                              for s in diagnostics), 15.0, 'the stale report')
    emulator.silence(axes['right_hip_roll'].node_id, False)

    # stopped, the bridge leaves every axis IDLE
    stop(bridge)
    assert bridge.returncode == 0, bridge.log.read_text()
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
        # enabling needs every axis's heartbeat fresh: a starved machine can stale one
        spinner.ask_until_success(enable, SetBool.Request(data=True), 30.0,
                                  'the axes to enable', answer_s=25.0)  # enable_timeout 20 s

        # a line the adapter garbled is counted; it is no reason to drop the bus
        device.inject_line(b't06C8ZZ00a03ff4019cff\r')
        spinner.until(lambda: bridge.link.malformed_frames == 1, 10.0, 'the garbled line')
        assert bridge.link.connected and bridge.link.reconnects == 0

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
