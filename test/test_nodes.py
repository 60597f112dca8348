"""The nodes in process, each test on a Context of its own: command validation in the
plant, services, e-stop and parameters of the controller, and the recorder's refusals."""
import math
import signal

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from jethr2_control.takeoff import Phase
from jethr2_control.trials.recorder import TrialRecorderNode
from jethr2_control.tvc_node import TvcControllerNode
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import fan_thrusts_msg, joint_state_msg
from jethr2_msgs_py.ros_node import StopRequest
from jethr2_sim.plant_node import SimPlantNode


def parameters(**values):
    return [Parameter(name, value=value) for name, value in values.items()]


@pytest.fixture
def plant(ros_context, spinner):
    return spinner.add(SimPlantNode(context=ros_context, parameter_overrides=parameters(
        pacing='realtime')))


@pytest.fixture
def tester(ros_context, spinner):
    return spinner.add(Node('tester', context=ros_context))


def test_plant_rejects_bad_commands_and_applies_good_ones(plant, tester, spinner, postures):
    joints = tester.create_publisher(JointState, contract.TOPIC_JOINT_COMMANDS,
                                     qos.COMMANDS)
    fans = tester.create_publisher(JointState, contract.TOPIC_FAN_COMMANDS, qos.COMMANDS)
    spinner.until(lambda: joints.get_subscription_count() and fans.get_subscription_count(),
                  what='the plant to subscribe')
    before = dict(plant.physics.joint_targets)
    bad_joints = [
        joint_state_msg(0, ['left_knee'], position=[math.nan]),
        joint_state_msg(0, ['left_elbow'], position=[0.1]),
        joint_state_msg(0, ['left_knee'], position=[2.5]),  # beyond +110 deg
        joint_state_msg(0, ['left_knee', 'left_knee'], position=[0.1, 0.2]),
        joint_state_msg(0, ['left_knee', 'right_knee'], position=[0.1]),
    ]
    for msg in bad_joints:
        joints.publish(msg)
    for thrusts in ({contract.LEFT_FOOT_FAN: -1.0}, {contract.LEFT_FOOT_FAN: 60.0},
                    {'tail_fan': 10.0}, {contract.WAIST_REAR_FAN: math.inf}):
        fans.publish(fan_thrusts_msg(0, thrusts))
    spinner.until(lambda: plant.counters['rejected_joint_commands'] == 5
                  and plant.counters['rejected_fan_commands'] == 4, what='rejections')
    assert plant.physics.joint_targets == before
    assert set(plant.physics.fan_commands.values()) == {0.0}
    joints.publish(joint_state_msg(0, ['left_knee'], position=[1.0]))
    fans.publish(fan_thrusts_msg(0, {contract.WAIST_FRONT_FAN: 12.5}))
    spinner.until(lambda: plant.physics.fan_commands[contract.WAIST_FRONT_FAN] == 12.5,
                  what='the good fan command')
    spinner.until(lambda: plant.physics.joint_targets['left_knee'] == 1.0,
                  what='the good joint command')


def test_controller_flies_the_plant_in_process(ros_context, spinner, tester):
    plant = spinner.add(SimPlantNode(context=ros_context))  # lockstep, as takeoff_trial runs it
    controller = spinner.add(TvcControllerNode(
        context=ros_context, parameter_overrides=parameters(use_sim_time=True)))
    heights = []
    tester.create_subscription(Odometry, contract.TOPIC_GROUND_TRUTH,
                               lambda m: heights.append(m.pose.pose.position.z), 100)
    arm = tester.create_client(SetBool, contract.SERVICE_ARM)
    takeoff = tester.create_client(Trigger, contract.SERVICE_TAKEOFF)
    land = tester.create_client(Trigger, contract.SERVICE_LAND)
    assert spinner.call(takeoff, Trigger.Request()).success is False  # not armed
    spinner.until(lambda: spinner.call(arm, SetBool.Request(data=True)).success,
                  what='arming to be accepted')
    assert controller.controller.status.phase == Phase.ARMED
    assert spinner.call(takeoff, Trigger.Request()).success
    spinner.until(lambda: controller.controller.status.airborne, 60.0, 'liftoff')
    spinner.until(lambda: heights and heights[-1] > heights[0] + 0.3, 60.0, 'a 0.3 m climb')
    assert plant.counters['rejected_fan_commands'] == plant.counters['rejected_joint_commands'] == 0
    assert spinner.call(land, Trigger.Request()).success
    assert controller.controller.status.phase == Phase.LANDING


def test_emergency_stop_reaches_controller_and_plant(ros_context, spinner, tester):
    plant = spinner.add(SimPlantNode(context=ros_context))
    controller = spinner.add(TvcControllerNode(
        context=ros_context, parameter_overrides=parameters(use_sim_time=True)))
    arm = tester.create_client(SetBool, contract.SERVICE_ARM)
    spinner.until(lambda: spinner.call(arm, SetBool.Request(data=True)).success,
                  what='arming to be accepted')
    zero_thrust = []
    tester.create_subscription(
        JointState, contract.TOPIC_FAN_COMMANDS,
        lambda m: zero_thrust.append(not any(m.effort)), qos.COMMANDS)
    stop = tester.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP, qos.LATCHED)
    stop.publish(Bool(data=True))
    spinner.until(lambda: controller.controller.status.phase == Phase.EMERGENCY_STOP
                  and plant.emergency_stop, what='the e-stop')
    spinner.until(lambda: zero_thrust and zero_thrust[-1], what='zero thrust commands')
    answer = spinner.call(arm, SetBool.Request(data=True))
    assert not answer.success and 'emergency stop' in answer.message


def test_controller_parameters_have_ranges_and_lock_while_armed(ros_context, spinner, tester):
    plant = spinner.add(SimPlantNode(context=ros_context))
    controller = spinner.add(TvcControllerNode(
        context=ros_context, parameter_overrides=parameters(use_sim_time=True)))
    descriptor = controller.describe_parameter('takeoff_thrust_n')
    assert descriptor.floating_point_range[0].to_value == 50.0 and descriptor.description
    refused = controller.set_parameters(parameters(takeoff_thrust_n=80.0, posture='P9'))
    assert not any(r.successful for r in refused)
    assert 'one of' in refused[1].reason
    assert controller.set_parameters(parameters(pitch_kp=4.0))[0].successful
    assert controller.controller.config['pitch_kp'] == 4.0  # rebuilt with the new gain
    arm = tester.create_client(SetBool, contract.SERVICE_ARM)
    spinner.until(lambda: spinner.call(arm, SetBool.Request(data=True)).success,
                  what='arming to be accepted')
    locked = controller.set_parameters(parameters(pitch_kp=6.0))[0]
    assert not locked.successful and 'disarmed' in locked.reason
    assert plant.counters['steps'] > 0


def test_controller_publishes_diagnostics(ros_context, spinner, tester):
    spinner.add(TvcControllerNode(context=ros_context))
    reports = []
    tester.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                               lambda m: reports.extend(m.status), 10)
    spinner.until(lambda: reports, 5.0, 'diagnostics')
    values = {kv.key: kv.value for kv in reports[0].values}
    assert values['phase'] == 'disarmed' and reports[0].message == 'not armed yet'


def test_recorder_never_overwrites(ros_context, tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(ValueError, match='never overwrites'):
        TrialRecorderNode(context=ros_context, parameter_overrides=parameters(
            output=str(tmp_path / 'bag')))
    with pytest.raises(ValueError, match='required'):
        TrialRecorderNode(context=ros_context)


def test_the_first_stop_signal_waits_for_the_running_callback_the_second_does_not():
    stop = StopRequest()
    stop(signal.SIGINT, None)  # returns: the spin loop ends after the callback running now
    assert stop.requested
    with pytest.raises(KeyboardInterrupt):
        stop(signal.SIGINT, None)
