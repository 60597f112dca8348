"""fan_bridge through a Maestro emulator on a real pseudo-terminal: pulses, arming, the
timeout ramp, the e-stop, exits and kills, device errors, parameters, battery compensation
and hostile inputs; and the emulator itself."""
import itertools
import os
import subprocess
import sys
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState, JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

import hostile
from jethr2_hw.fans import maestro
from jethr2_hw.fans.node import FanBridgeNode
from jethr2_hw.fans.safety import FanPhase
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import fan_thrusts_msg
from jethr2_sim.emulators.maestro import MaestroEmulator
from jethr2_sim.emulators.pty_device import PtyDevice
from processes import stop
from test_fan_logic import CURVES, FANS


def test_the_emulator_speaks_both_protocols(tmp_path):
    device = PtyDevice(tmp_path / 'maestro')
    host = os.open(device.link, os.O_RDONLY | os.O_NONBLOCK)
    try:
        emulator = MaestroEmulator(device)
        emulator.feed(maestro.set_target(3, 1250, 'pololu') + maestro.set_target(4, 1500)
                      + maestro.set_multiple_targets(5, [1100, 1200])
                      + maestro.set_target(6, 1900, 'pololu', device=7))  # another device
        emulator.feed(maestro.set_target(7, 1600)[:2])  # half a command waits for the rest
        assert [emulator.pulse_us(c) for c in (3, 4, 5, 6, 7)] == [1250, 1500, 1100, 1200, None]
        emulator.feed(maestro.set_target(7, 1600)[2:] + bytes([0x80]))  # 0x80: no command
        assert emulator.pulse_us(7) == 1600
        emulator.feed(maestro.get_errors('pololu'))
        assert emulator.errors == 0
        assert os.read(host, 16) == bytes([0x10, 0x00])  # the protocol error, then cleared
    finally:
        os.close(host)
        device.close()


@pytest.fixture
def rig(tmp_path, spinner, ros_context):
    device = PtyDevice(tmp_path / 'maestro')
    emulator = MaestroEmulator(device)
    emulator.start()
    yield device, emulator, spinner, ros_context
    emulator.stop()
    device.close()


def start_bridge(rig, **values):
    device, emulator, spinner, context = rig
    bridge = spinner.add(FanBridgeNode(context=context, parameter_overrides=[
        Parameter('port', value=str(device.link)), Parameter('channels', value=[4, 5, 6, 7]),
        Parameter('battery_channel', value=8), *(Parameter(k, value=v) for k, v in values.items())]))
    tester = spinner.add(Node('tester', context=context))
    commands = tester.create_publisher(JointState, contract.TOPIC_FAN_COMMANDS, qos.COMMANDS)
    estop = tester.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP, qos.LATCHED)
    arm = tester.create_client(SetBool, '/fan_bridge/arm')
    spinner.until(lambda: all(emulator.pulse_us(c) == 1000.0 for c in (4, 5, 6, 7)), 10.0,
                  'the idle pulse on every fan channel')
    return bridge, commands, estop, arm


def send(commands, thrust):
    commands.publish(fan_thrusts_msg(0, {fan: thrust for fan in FANS}))


def arm_and_fly(rig, commands, arm, thrust, first_channel=4):
    _, emulator, spinner, _ = rig
    send(commands, 0.0)
    spinner.ask_until_success(arm, SetBool.Request(data=True), 5.0, 'arming')

    def at_thrust():
        send(commands, thrust)
        return all(emulator.pulse_us(first_channel + i) == pytest.approx(
            CURVES[fan].pulse_for(thrust), abs=1.0) for i, fan in enumerate(FANS))
    spinner.until(at_thrust, 5.0, f'pulses for {thrust} N on every fan')


def test_thrust_maps_to_pulses_within_a_microsecond(rig):
    _, commands, _, arm = start_bridge(rig, slew_limit_n_per_s=5000.0)
    arm_and_fly(rig, commands, arm, 3.0)
    _, emulator, spinner, _ = rig
    for thrust in (17.5, 42.0, 8.25):
        def close(thrust=thrust):
            send(commands, thrust)
            return all(abs(emulator.pulse_us(4 + i) - CURVES[fan].pulse_for(thrust)) <= 1.0
                       for i, fan in enumerate(FANS))
        spinner.until(close, 5.0, f'{thrust} N')


def test_a_command_is_written_as_it_arrives_not_one_output_period_later(rig):
    bridge, commands, _, arm = start_bridge(rig, slew_limit_n_per_s=5000.0)
    arm_and_fly(rig, commands, arm, 10.0)
    _, emulator, spinner, _ = rig
    for timer in bridge.timers:  # only the command callback can write now
        timer.cancel()
    bridge.values['output_on_command'] = False
    before = dict(bridge.output)
    bridge.on_fan_commands(fan_thrusts_msg(0, {fan: 20.0 for fan in FANS}))
    assert bridge.output == before  # left to the output timer
    bridge.values['output_on_command'] = True  # the default

    def at_30_n():  # the slew limit may take more than one command to get there
        send(commands, 30.0)
        return all(emulator.pulse_us(4 + i) == pytest.approx(CURVES[fan].pulse_for(30.0), abs=1.0)
                   for i, fan in enumerate(FANS))
    spinner.until(at_30_n, 5.0, 'the pulses of 30 N, written by the command callback')


def test_arming_interlock_through_the_service(rig):
    _, commands, _, arm = start_bridge(rig)
    _, emulator, spinner, _ = rig
    answer = spinner.call(arm, SetBool.Request(data=True))
    assert not answer.success and 'zero-thrust' in answer.message
    send(commands, 10.0)
    spinner.until(lambda: 'not zero' in spinner.call(arm, SetBool.Request(data=True)).message,
                  5.0, 'the non-zero refusal')
    assert emulator.pulse_us(4) == 1000.0


def test_command_timeout_ramps_the_pulses_down(rig):
    bridge, commands, _, arm = start_bridge(rig, failsafe_ramp_n_per_s=60.0,
                                            slew_limit_n_per_s=5000.0)
    arm_and_fly(rig, commands, arm, 30.0)
    _, emulator, spinner, _ = rig
    silence_from = time.monotonic()
    spinner.until(lambda: bridge.safety.phase == FanPhase.DISARMED, 5.0, 'the ramp to end')
    spinner.until(lambda: emulator.pulse_us(4) == 1000.0, 2.0, 'the idle pulse at the end')
    ramp = emulator.pulses_since(silence_from, 4)
    pulses = [p for _, p in ramp]
    assert pulses[-1] == 1000.0 and max(pulses) <= CURVES[FANS[0]].pulse_for(30.0) + 1.0
    assert all(b <= a for a, b in itertools.pairwise(pulses))  # only down
    # 30 N at 60 N/s is 0.5 s on the bridge's clock: a ramp, not a cut (a loaded machine
    # only stretches it; how long it takes is no property of the bridge)
    assert ramp[-1][0] - ramp[0][0] >= 0.3


def test_emergency_stop_cuts_at_once_and_latches(rig):
    bridge, commands, estop, arm = start_bridge(rig, slew_limit_n_per_s=5000.0,
                                                output_rate_hz=50.0)
    arm_and_fly(rig, commands, arm, 25.0)
    _, emulator, spinner, _ = rig
    # With its output timer stopped, only the e-stop callback itself can cut the fans: the
    # cut comes within that callback, not one output period later, at any machine speed.
    for timer in bridge.timers:
        timer.cancel()
    estop.publish(Bool(data=True))
    spinner.until(lambda: all(emulator.pulse_us(c) == 1000.0 for c in (4, 5, 6, 7)), 10.0,
                  'the minimum pulse')
    cut = time.monotonic()  # commands queued before the e-stop were written before it
    for timer in bridge.timers:
        timer.reset()
    for _ in range(20):  # commands keep coming: nothing rises
        send(commands, 25.0)
        spinner.executor.spin_once(timeout_sec=0.01)
    estop.publish(Bool(data=False))
    spinner.until(lambda: not bridge.safety.emergency_stop_active, 2.0, 'the release')
    # the emulator reads the pty in a thread of its own: the pulses may still be on the way
    spinner.until(lambda: emulator.pulses_since(cut, 4), 5.0, 'the pulses after the e-stop')
    assert max(p for _, p in emulator.pulses_since(cut, 4)) == 1000.0
    send(commands, 0.0)
    assert 'disarm first' in spinner.call(arm, SetBool.Request(data=True)).message
    assert spinner.call(arm, SetBool.Request(data=False)).success
    spinner.ask_until_success(arm, SetBool.Request(data=True), 5.0, 're-arming')


def fly_a_bridge_process(rig, thrust):
    """fan_bridge as a process on the rig's Maestro (channels 0-3), armed, at thrust N.
    Returns the process (running) and the fan_commands publisher."""
    device, _emulator, spinner, context = rig
    process = subprocess.Popen(
        [sys.executable, '-m', 'jethr2_hw.fans.node', '--ros-args', '-p', f'port:={device.link}',
         '-p', 'slew_limit_n_per_s:=5000.0'], env=os.environ,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        tester = spinner.add(Node('tester', context=context))
        commands = tester.create_publisher(JointState, contract.TOPIC_FAN_COMMANDS, qos.COMMANDS)
        arm = tester.create_client(SetBool, '/fan_bridge/arm')
        spinner.until(arm.service_is_ready, 30.0, 'the bridge process')
        arm_and_fly(rig, commands, arm, thrust, first_channel=0)
    except BaseException:
        stop(process)
        raise
    return process, commands


def test_a_bridge_process_leaves_every_channel_at_the_minimum_on_exit(rig):
    _, emulator, spinner, _ = rig
    process, commands = fly_a_bridge_process(rig, 20.0)
    try:
        # fan_commands keep coming at the moment of the signal
        for _ in range(5):
            send(commands, 20.0)
            spinner.executor.spin_once(timeout_sec=0.01)
    finally:
        output = stop(process)
    assert process.returncode == 0, output
    assert all(emulator.pulse_us(c) == 1000.0 for c in range(4)), output


def test_device_errors_show_in_diagnostics(rig):
    start_bridge(rig)
    _, emulator, spinner, context = rig
    reports = []
    listener = spinner.add(Node('listener', context=context))
    listener.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, lambda m: reports.extend(
        s for s in m.status if s.name == 'fan_bridge'), 20)
    with emulator.lock:
        emulator.errors |= maestro.SERIAL_TIMEOUT  # as after a stall of the host
    spinner.until(lambda: any(s.level == DiagnosticStatus.WARN and 'serial timeout' in s.message
                              for s in reports), 5.0, 'the serial timeout in diagnostics')
    assert emulator.errors == 0  # read, and so cleared, by Get Errors


def test_a_killed_bridge_leaves_the_fans_to_the_maestro_serial_timeout(tmp_path, spinner,
                                                                        ros_context):
    """SIGKILL leaves no exit handler: the Maestro's own serial timeout (set in its settings;
    here 0.1 s with home 1000 us on the fan channels) must idle the ESCs."""
    device = PtyDevice(tmp_path / 'maestro')
    emulator = MaestroEmulator(device, serial_timeout_s=0.1, home_us=[1000.0] * 4)
    emulator.start()
    try:
        process, _ = fly_a_bridge_process((device, emulator, spinner, ros_context), 20.0)
        process.kill()
        process.wait(10)
        spinner.until(lambda: all(emulator.pulse_us(c) == 1000.0 for c in range(4)), 10.0,
                      'the home pulse after the serial timeout')
        # the Maestro's own timeout did it: the bridge died with the fans at 20 N
        assert emulator.errors & maestro.SERIAL_TIMEOUT
    finally:
        emulator.stop()
        device.close()


def test_parameters_are_fixed_at_start_up(rig):
    bridge, _, _, _ = start_bridge(rig)
    answer = bridge.set_parameters([Parameter('pwm_max_us', value=1800.0)])[0]
    assert not answer.successful and 'read-only' in answer.reason  # not accepted and ignored
    assert bridge.get_parameter('pwm_max_us').value == 2000.0
    assert bridge.describe_parameter('pwm_max_us').floating_point_range[0].to_value == 2200.0


def test_an_out_of_range_parameter_stops_the_bridge_with_a_clear_error(tmp_path):
    result = subprocess.run(
        [sys.executable, '-m', 'jethr2_hw.fans.node', '--ros-args',
         '-p', f'port:={tmp_path / "none"}', '-p', 'pwm_max_us:=2500.0'],
        env=os.environ, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert 'pwm_max_us = 2500.0 is above its maximum 2200.0' in result.stderr
    assert 'Traceback' not in result.stderr


def test_battery_voltage_compensation_through_the_node(rig):
    _, commands, _, arm = start_bridge(rig, voltage_compensation=True, slew_limit_n_per_s=5000.0)
    _, emulator, spinner, context = rig
    battery = spinner.add(Node('battery', context=context)).create_publisher(
        BatteryState, contract.TOPIC_FAN_BATTERY, qos.PUBLISH)
    arm_and_fly(rig, commands, arm, 20.0)  # no battery reading yet: the reference table

    def compensated():
        battery.publish(BatteryState(voltage=44.0))
        send(commands, 20.0)
        return all(abs(emulator.pulse_us(4 + i) - CURVES[fan].pulse_for(20.0, 44.0)) <= 1.0
                   for i, fan in enumerate(FANS))
    spinner.until(compensated, 5.0, 'the pulses for 20 N at 44 V')
    assert CURVES[FANS[0]].pulse_for(20.0, 44.0) > CURVES[FANS[0]].pulse_for(20.0) + 5.0


def test_hostile_inputs_are_refused_and_the_fans_stay_safe(rig):
    """Bad fan_commands, absurd battery readings and random bytes from the device side:
    refused and counted, the channels idle while disarmed, and the bridge still flies."""
    bridge, commands, _estop, arm = start_bridge(rig, voltage_compensation=True,
                                                slew_limit_n_per_s=5000.0)
    device, emulator, spinner, context = rig
    battery = spinner.add(Node('battery', context=context)).create_publisher(
        BatteryState, contract.TOPIC_FAN_BATTERY, qos.PUBLISH)
    bad = [*hostile.joint_states(FANS, 'effort'), fan_thrusts_msg(0, {FANS[0]: -1.0})]
    for msg in bad:
        commands.publish(msg)
    spinner.until(lambda: bridge.rejected == len(bad), 10.0,
                  lambda: f'{len(bad)} refusals, not {bridge.rejected}')
    spinner.until(lambda: battery.get_subscription_count(), 10.0, 'the battery subscription')
    for k, msg in enumerate(hostile.battery_states(), 1):  # one at a time: a 5-deep queue
        battery.publish(msg)
        spinner.until(lambda k=k: bridge.rejected_battery == k, 10.0, f'battery refusal {k}')
    assert bridge.safety.battery_voltage_v is None  # nothing good came: uncompensated
    device.write(hostile.random_bytes(7, 5000))  # the Maestro side of the port
    spinner.until(lambda: bridge.backend.unexpected_bytes > 0, 10.0, 'the stray bytes counted')
    assert bridge.backend.faults() == {} and bridge.link.connected
    assert all(emulator.pulse_us(c) == 1000.0 for c in (4, 5, 6, 7))
    assert bridge.safety.phase == FanPhase.DISARMED
    arm_and_fly(rig, commands, arm, 10.0)  # and it still flies, exactly


def test_a_second_fan_bridge_refuses_and_never_opens_the_port(rig, tmp_path):
    """Two bridges writing to one Maestro would fight over the fans: the second sees the
    first in the domain and never opens its port; arm says why."""
    device, _, spinner, context = rig
    first = spinner.add(FanBridgeNode(context=context, parameter_overrides=[
        Parameter('port', value=str(device.link))]))
    spinner.until(lambda: first.link.connected, 10.0, 'the first bridge on its port')
    twin = spinner.add(FanBridgeNode(context=context, parameter_overrides=[
        Parameter('port', value=str(tmp_path / 'maestro_2'))]))
    spinner.until(lambda: twin.refusal is not None, 10.0, 'the twin to refuse')
    assert 'runs in this ROS domain' in twin.refusal
    assert twin.link._thread.ident is None  # the port was never opened
    assert twin.on_arm(SetBool.Request(data=True), SetBool.Response()).message.startswith('refused: ')
    spinner.executor.remove_node(twin)
    spinner.nodes.remove(twin)
    twin.destroy_node()
    assert first.refusal is None and first.link.connected


class Sent:
    def __init__(self):
        self.data = b''

    def write(self, data):
        self.data += data
        return True


def test_replies_pair_with_their_requests_in_order_and_an_input_reads_its_volts(tmp_path):
    """Get Errors and Get Position both answer two bytes: the backend pairs each with what it
    asked, in order; the emulator answers an input channel's volts as 0-1023 for 0-5 V."""
    link = Sent()
    backend = maestro.MaestroBackend(link, {'fan': 0})
    backend.poll_input(4)
    backend.poll()
    assert link.data == bytes([0x90, 4, 0xA1])
    backend.feed(bytes([0xFF, 0x03]))
    backend.feed(bytes([0x20, 0x00]))  # serial timeout
    assert backend.inputs == {4: 1023} and backend.faults() == {'serial timeout': 1}
    device = PtyDevice(tmp_path / 'maestro')
    host = os.open(device.link, os.O_RDONLY | os.O_NONBLOCK)
    try:
        emulator = MaestroEmulator(device)
        emulator.inputs[4] = lambda: 49.0 / 11.0
        emulator.feed(maestro.get_position(4) + maestro.get_position(4, 'pololu'))
        time.sleep(0.05)
        reply = os.read(host, 16)
        assert reply == bytes([0x8F, 0x03]) * 2  # round(4.4545 / 5 * 1023) = 911 = 0x38F
    finally:
        os.close(host)
        device.close()
