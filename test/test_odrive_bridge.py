"""odrive_bridge against emulated ODrive axes: in process on a python-can `virtual` bus
here; across processes over slcan on a pty in test_odrive_slcan.py."""
import math
import random
import time
import uuid

import can
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

import hostile
from jethr2_hw.odrive.cansimple import AxisState, Cmd
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_hw.odrive.node import OdriveBridgeNode
from jethr2_msgs_py import contract, qos, resources
from jethr2_msgs_py.convert import joint_state_msg
from jethr2_sim.emulators.odrive import OdriveEmulator


def joints_file(tmp_path):
    """The robot's table with directions and zero offsets that a test can tell apart."""
    data = yaml.safe_load(resources.config_path('joints.yaml').read_text())
    for k, spec in enumerate(data['joints'].values()):
        spec['direction'] = -1 if k % 3 == 0 else 1
        spec['zero_offset_turns'] = 0.37 * k - 1.1
    path = tmp_path / 'joints.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


class Harness:
    def __init__(self, spinner, context, tmp_path, watchdog_timeout_s=0.0, **bridge_values):
        self.channel = f'odrive-{uuid.uuid4().hex}'
        self.path = joints_file(tmp_path)
        self.axes = load_joint_axes(self.path, contract.JOINT_NAMES)
        self.emulator_bus = can.Bus(interface='virtual', channel=self.channel)
        # the joints start where the bridge will read them: at the offsets, joint angle 0
        self.emulator = OdriveEmulator(
            self.emulator_bus, [a.node_id for a in self.axes.values()],
            initial_positions={a.node_id: a.zero_offset_turns for a in self.axes.values()},
            watchdog_timeout_s=watchdog_timeout_s)
        self.emulator.start()
        self.spinner = spinner
        self.bridge = spinner.add(OdriveBridgeNode(context=context, parameter_overrides=[
            Parameter('can_interface', value='virtual'), Parameter('can_channel', value=self.channel),
            Parameter('joints_file', value=str(self.path)),
            *(Parameter(k, value=v) for k, v in bridge_values.items())]))
        self.tester = spinner.add(Node('tester', context=context))
        self.states, self.diagnostics = [], []
        self.tester.create_subscription(JointState, contract.TOPIC_JOINT_STATES,
                                        self.states.append, qos.RECORD)
        self.tester.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                        lambda m: self.diagnostics.extend(m.status), 100)
        self.commands = self.tester.create_publisher(JointState, contract.TOPIC_JOINT_COMMANDS,
                                                     qos.COMMANDS)
        self.estop = self.tester.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP, qos.LATCHED)
        self.enable_client = self.tester.create_client(SetBool, 'enable')

    def axis(self, joint):
        return self.emulator.axes[self.axes[joint].node_id]

    def enable(self, on=True):
        return self.spinner.call(self.enable_client, SetBool.Request(data=on))

    def wait_heartbeats(self):
        book = self.bridge.book
        self.spinner.until(lambda: len(book.live(time.monotonic())) == len(self.axes), 5.0,
                           'heartbeats of every axis')

    def command(self, angles):
        self.commands.publish(joint_state_msg(0, angles.keys(), position=angles.values()))

    def latest(self):
        msg = self.states[-1]
        return dict(zip(msg.name, msg.position))

    def close(self):
        self.emulator.stop()
        self.emulator_bus.shutdown()


@pytest.fixture
def harness(spinner, ros_context, tmp_path):
    harness = Harness(spinner, ros_context, tmp_path)
    yield harness
    harness.close()


def test_enable_then_commands_come_back_with_gear_sign_and_offset(harness):
    harness.wait_heartbeats()
    # before closed loop the 0.5.6 estimates read 0: the bridge reads the encoder count
    harness.spinner.until(lambda: harness.states and len(harness.latest()) == 10, 5.0,
                          'joint_states before enable')
    assert all(abs(v) < 1e-3 for v in harness.latest().values())
    answer = harness.enable()
    assert answer.success, answer.message
    assert set(harness.emulator.states().values()) == {AxisState.CLOSED_LOOP_CONTROL}
    target = {'left_knee': 0.8, 'right_ankle_pitch': -0.6, 'left_hip_roll': 0.3}
    harness.command(target)
    harness.spinner.until(
        lambda: all(abs(harness.latest().get(j, 9) - v) < 1e-3 for j, v in target.items()),
        5.0, 'the joints to reach the targets')
    knee = harness.axes['left_knee']
    assert harness.axis('left_knee').input_pos == pytest.approx(knee.to_motor_turns(0.8), abs=1e-5)
    assert harness.axis('left_knee').input_pos == pytest.approx(
        knee.zero_offset_turns + knee.direction * 50 * 0.8 / (2 * math.pi), abs=1e-5)


def test_a_held_setpoint_is_not_resent_per_command_yet_feeds_the_watchdog(
        spinner, ros_context, tmp_path):
    """Commands that repeat what an axis holds send nothing; the keepalive alone (no Iq
    polls either) keeps the ODrive's watchdog, 0.5 s here, from disarming it."""
    harness = Harness(spinner, ros_context, tmp_path, watchdog_timeout_s=0.5, effort_rate_hz=0.0)
    try:
        harness.wait_heartbeats()
        assert harness.enable().success
        knee = harness.axes['left_knee'].node_id
        frames = []
        harness.emulator.observer = lambda node, cmd, data: (
            frames.append(time.monotonic()) if node == knee and cmd == Cmd.SET_INPUT_POS else None)
        held = {name: 0.2 for name in harness.axes}
        start, commands = time.monotonic(), 0
        while time.monotonic() - start < 1.5:  # three watchdog timeouts
            harness.command(held)
            commands += 1
            spinner.executor.spin_once(timeout_sec=0.004)
        elapsed = time.monotonic() - start
        spinner.until(lambda: len(frames) >= 1, 5.0, 'the first setpoint')
        assert set(harness.emulator.states().values()) == {AxisState.CLOSED_LOOP_CONTROL}
        assert not any(a.axis_error for a in harness.emulator.axes.values())
        # the first command's setpoint, then the keepalive's, at most one each 0.05 s
        assert len(frames) <= 2 + elapsed / 0.05 < commands, (len(frames), elapsed, commands)
    finally:
        harness.close()


def test_effort_is_the_measured_iq_at_the_joint(harness):
    harness.wait_heartbeats()
    knee, ankle = harness.axes['left_knee'], harness.axes['right_ankle_pitch']
    harness.axis('left_knee').iq_measured = 2.0
    harness.axis('right_ankle_pitch').iq_measured = -1.5
    expected = {'left_knee': knee.direction * 2.0 * knee.torque_constant_nm_per_a * 50.0,
                'right_ankle_pitch': ankle.direction * -1.5 * ankle.torque_constant_nm_per_a
                * 9 * 50 / 28}

    def efforts():
        msg = harness.states[-1] if harness.states else None
        return dict(zip(msg.name, msg.effort)) if msg and len(msg.effort) == len(msg.name) else {}
    harness.spinner.until(lambda: all(abs(efforts().get(j, math.nan) - v) < 1e-3
                                      for j, v in expected.items()), 3.0,
                          lambda: f'the efforts {expected}, got {efforts()}')
    assert efforts()['left_hip_roll'] == 0.0


def test_bad_commands_are_rejected_and_nothing_is_sent(harness):
    harness.wait_heartbeats()
    assert harness.enable().success
    before = {j: harness.axis(j).input_pos for j in harness.axes}
    harness.command({'left_knee': math.nan})
    harness.command({'left_elbow': 0.1})
    harness.command({'left_knee': 3.0})  # beyond 110 deg
    harness.commands.publish(joint_state_msg(0, ['left_knee', 'right_knee'], position=[0.1]))
    harness.spinner.until(lambda: harness.bridge.rejected == 4, 5.0, 'four rejections')
    assert {j: harness.axis(j).input_pos for j in harness.axes} == before


def test_emergency_stop_latches_until_released_and_reenabled(harness):
    harness.wait_heartbeats()
    assert harness.enable().success
    harness.estop.publish(Bool(data=True))
    harness.spinner.until(lambda: set(harness.emulator.states().values()) == {AxisState.IDLE},
                          5.0, 'every axis idle')
    assert harness.axis('left_knee').axis_error & 0x4000  # ESTOP_REQUESTED
    answer = harness.enable()
    assert not answer.success and 'emergency stop' in answer.message
    harness.estop.publish(Bool(data=False))
    harness.spinner.until(lambda: not harness.bridge.emergency_stop, 5.0, 'the release')
    assert harness.enable().success  # clears ESTOP_REQUESTED, closed loop again


def test_motor_error_is_named_then_enable_rearms(harness):
    harness.wait_heartbeats()
    assert harness.enable().success
    harness.diagnostics.clear()
    harness.emulator.inject_motor_error(harness.axes['right_knee'].node_id, 0x1000)

    def named():
        return any(s.name == 'odrive_bridge: right_knee' and s.level == DiagnosticStatus.ERROR
                   and 'CURRENT_LIMIT_VIOLATION' in s.message for s in harness.diagnostics)
    harness.spinner.until(named, 10.0, 'the motor error by name')
    assert not harness.bridge.book.commanded('right_knee', time.monotonic())
    answer = harness.enable()
    assert answer.success, answer.message
    assert harness.axis('right_knee').state == AxisState.CLOSED_LOOP_CONTROL


def test_a_silent_axis_is_stale_and_not_commanded(harness):
    harness.wait_heartbeats()
    assert harness.enable().success
    harness.diagnostics.clear()  # start-up reports, from before the first heartbeats
    harness.emulator.silence(harness.axes['left_hip_yaw'].node_id)
    harness.spinner.until(lambda: any(
        s.name == 'odrive_bridge: left_hip_yaw' and 'stale' in s.message
        for s in harness.diagnostics), 2.0, 'the stale report')
    assert not harness.bridge.book.commanded('left_hip_yaw', time.monotonic())
    answer = harness.enable()
    assert not answer.success and 'left_hip_yaw (stale)' in answer.message
    # heard again, and enabled before: commanded again, without a new enable
    harness.emulator.silence(harness.axes['left_hip_yaw'].node_id, False)
    book = harness.bridge.book
    harness.spinner.until(lambda: book.commanded('left_hip_yaw', time.monotonic()), 2.0,
                          'the axis commanded again')
    harness.command({'left_hip_yaw': 0.4})
    harness.spinner.until(lambda: abs(harness.latest().get('left_hip_yaw', 9) - 0.4) < 1e-3, 5.0,
                          'the axis to follow again')


def test_executor_keeps_serving_while_enable_waits(harness):
    harness.wait_heartbeats()
    harness.spinner.until(lambda: harness.states, 5.0, 'joint_states')  # after the listening
    harness.emulator.inject_motor_error(harness.axes['left_knee'].node_id, 0x8)
    harness.emulator.silence(harness.axes['left_knee'].node_id)  # it will not come up
    future = harness.enable_client.call_async(SetBool.Request(data=True))
    count = len(harness.states)
    harness.spinner.until(lambda: len(harness.states) > count + 20 or future.done(), 5.0,
                          'joint_states during enable')
    assert not future.done()  # still waiting for the axes, and joint_states flow
    harness.spinner.until(future.done, 5.0, 'the answer')
    assert not future.result().success


def test_destroying_the_bridge_sets_every_axis_idle(harness):
    harness.wait_heartbeats()
    assert harness.enable().success
    harness.spinner.executor.remove_node(harness.bridge)
    harness.spinner.nodes.remove(harness.bridge)
    harness.bridge.destroy_node()
    harness.spinner.until(lambda: set(harness.emulator.states().values()) == {AxisState.IDLE},
                          2.0, 'every axis idle')
    assert all(not axis.axis_error for axis in harness.emulator.axes.values())


def test_hostile_commands_and_frames_leave_the_axes_where_they_are(harness):
    """Bad joint_commands are refused whole and counted; random frames from a faulty node
    on the bus (any id, length, bytes) break nothing: the axes hold, enable still answers."""
    harness.wait_heartbeats()
    harness.spinner.until(lambda: harness.states and len(harness.latest()) == 10, 5.0,
                          'joint_states of every axis')
    assert harness.enable().success
    book = harness.bridge.book
    held = {name: book.status[name].setpoint_turns for name in harness.axes}  # enable's hold
    bad = hostile.joint_states(contract.JOINT_NAMES, 'position')
    outside = joint_state_msg(0, ['left_knee'], position=[10.0])  # beyond the joint limits
    for msg in [*bad, outside]:
        harness.commands.publish(msg)
    harness.spinner.until(lambda: harness.bridge.rejected == len(bad) + 1, 10.0,
                          lambda: f'{len(bad) + 1} refusals, not {harness.bridge.rejected}')
    assert {name: book.status[name].setpoint_turns for name in harness.axes} == held
    harness.spinner.until(lambda: all(abs(harness.axis(n).input_pos - held[n]) < 1e-5
                                      for n in held), 10.0, 'the axes at the held setpoints')

    rng = random.Random(5)
    faulty = can.Bus(interface='virtual', channel=harness.channel)
    try:
        for _ in range(2000):
            faulty.send(can.Message(arbitration_id=rng.randrange(0x800), is_extended_id=False,
                                    data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
                                    is_remote_frame=rng.random() < 0.05))
    finally:
        faulty.shutdown()
    answer = harness.enable()  # whatever the random heartbeats said, enable answers
    assert answer.message
    harness.spinner.until(lambda: harness.bridge.book.invalid_frames > 0, 10.0, 'counted frames')
    harness.wait_heartbeats()
    assert harness.enable().success, 'the real axes speak again and come up'
    harness.command({'left_knee': 0.3})
    harness.spinner.until(lambda: abs(harness.latest().get('left_knee', 9) - 0.3) < 1e-3, 10.0,
                          'the knee to follow again')


def second_bridge(harness, context, **options):
    return harness.spinner.add(OdriveBridgeNode(context=context, parameter_overrides=[
        Parameter('can_interface', value='virtual'), Parameter('can_channel', value=harness.channel),
        Parameter('joints_file', value=str(harness.path))], **options))


@pytest.mark.parametrize('how', ['the graph', 'the bus'])
def test_a_second_bridge_beside_a_running_one_refuses_and_leaves_every_axis(harness, ros_context,
                                                                           how):
    """Found by its twin's name in the domain, or, renamed, by the frames on the bus that
    only a host sends (the running bridge's keepalives and polls); either way it never sends
    a frame, and on exit no axis goes IDLE."""
    harness.wait_heartbeats()
    assert harness.enable().success
    renamed = {'graph': {}, 'bus': {'cli_args': ['--ros-args', '-r', '__node:=odrive_bridge_2']}}
    twin = second_bridge(harness, ros_context, **renamed[how.split()[1]])
    harness.spinner.until(lambda: twin.refusal is not None or not twin.listening, 10.0,
                          'the twin to decide')
    expected = 'runs in this ROS domain' if how == 'the graph' else 'a second bridge on the bus'
    assert twin.refusal is not None and expected in twin.refusal, twin.refusal
    harness.spinner.executor.remove_node(twin)
    harness.spinner.nodes.remove(twin)
    twin.destroy_node()
    time.sleep(0.2)
    assert set(harness.emulator.states().values()) == {AxisState.CLOSED_LOOP_CONTROL}
    assert not harness.bridge.refusal  # the running bridge commands on
    harness.command({'left_knee': 0.5})
    harness.spinner.until(lambda: abs(harness.latest().get('left_knee', 9) - 0.5) < 1e-3, 5.0,
                          'the running bridge to move the knee')
