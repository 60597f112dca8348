"""hil_plant: the simulation behind the devices' wire protocols. In process: fan_bridge's
pulses become the plant's thrust, and an e-stop idles every Maestro channel from its own
callback. As processes: a HIL takeoff_trial whose bag shows which drivers made its data."""
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

import browser
from jethr2_hw.fans.node import FanBridgeNode
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import fan_thrusts_msg
from jethr2_sim.hil_node import HilPlantNode
from jethr2_trials import review_trial
from jethr2_trials.stacks import HIL_PLANT_REALTIME_PRIORITY
from jethr2_trials.takeoff_trial import run_trial
from jethr2_trials.trial_client import FAN_BRIDGE_ARM

IDLE_US = 1000.0  # fan_bridge's pwm_min_us


def test_fan_bridge_flies_the_hil_plant_and_an_e_stop_idles_every_channel(
        tmp_path, ros_context, spinner):
    plant = spinner.add(HilPlantNode(context=ros_context, parameter_overrides=[
        Parameter(f'{name}_link', value=str(tmp_path / name))
        for name in ('ins550', 'maestro', 'tfmini', 'slcan')]))
    # command_timeout 2 s: a loaded run stalled this process's spinner beyond the default
    # 0.2 s between arming and the first command, and the bridge rightly timed out and
    # disarmed (CI, 2026-12-17); the timeout has tests of its own (test_fan_bridge)
    bridge = spinner.add(FanBridgeNode(context=ros_context, parameter_overrides=[
        Parameter('port', value=str(tmp_path / 'maestro')),
        Parameter('slew_limit_n_per_s', value=5000.0), Parameter('command_timeout', value=2.0)]))
    tester = spinner.add(Node('tester', context=ros_context))
    commands = tester.create_publisher(JointState, contract.TOPIC_FAN_COMMANDS, qos.COMMANDS)
    estop = tester.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP, qos.LATCHED)
    arm = tester.create_client(SetBool, FAN_BRIDGE_ARM)
    maestro, devices = plant.maestro, plant.devices
    channels = range(len(contract.FAN_NAMES))

    def send(thrust):
        commands.publish(fan_thrusts_msg(0, {fan: thrust for fan in contract.FAN_NAMES}))
    spinner.until(lambda: all(maestro.pulse_us(c) == IDLE_US for c in channels), 20.0,
                  'the idle pulse on every channel')
    send(0.0)
    spinner.ask_until_success(arm, SetBool.Request(data=True), 10.0, 'arming')

    def flying():
        send(20.0)
        return all(abs(t - 20.0) < 0.1 for t in devices.fan_thrusts().values())
    spinner.until(flying, 10.0, lambda: f'20 N a fan through the pulses: {devices.fan_thrusts()}')
    spinner.until(lambda: min(plant.physics.fan_commands.values()) > 19.9, 5.0,
                  'the thrust commanded to the physics')
    for timer in bridge.timers:  # only the e-stop callback itself can write now
        timer.cancel()
    estop.publish(Bool(data=True))
    spinner.until(lambda: all(maestro.pulse_us(c) == IDLE_US for c in channels), 10.0,
                  'the idle pulse on every channel after the e-stop')
    assert set(devices.fan_thrusts().values()) == {0.0}


@pytest.mark.slow
def test_a_hil_trial_records_the_drivers_that_made_its_data(tmp_path):
    metrics, bag = run_trial('pitch_yaw', 3.0, tmp_path / 'hil', seed=7, backend='hil',
                             controller_parameters={'imu_timeout_periods': 100.0})
    assert metrics['backend'] == 'hil'  # how it flew depends on the machine's speed
    assert metrics['plant_realtime_priority'] == HIL_PLANT_REALTIME_PRIORITY
    assert metrics['stack_priority'] == 0
    names = set()
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == '/diagnostics']
        for connection, _, raw in reader.messages(connections=connections):
            names |= {s.name.split(':')[0] for s in reader.deserialize(raw, connection.msgtype).status}
    assert {'imu_driver', 'odrive_bridge', 'fan_bridge', 'hil_plant', 'tvc_controller'} <= names
    # its review page shows the CAN bus the joints ran on, whichever way the flight went
    page = review_trial.render(bag, tmp_path / 'review')
    text = page.read_text()
    assert 'CAN bus load and recorder drops' in text and 'no ground_truth' not in text
    browser.assert_loads_and_draws(page, tmp_path, figures=7)
