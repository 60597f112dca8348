"""The nodes in process, each test on a Context of its own: command validation in the
plant, services, e-stop and parameters of the controller, and the recorder's refusals."""
import gc
import math
import signal

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Imu, JointState, Range
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

import hostile
from jethr2_control import tvc_node
from jethr2_control.supervisor import Phase
from jethr2_control.tvc_node import TvcControllerNode
from jethr2_msgs_py import contract, qos, ros_node
from jethr2_msgs_py.convert import (
    fan_thrusts_msg,
    imu_to_msg,
    joint_state_msg,
    ns_from_time,
    range_msg,
)
from jethr2_msgs_py.ros_node import StopRequest
from jethr2_msgs_py.samples import ImuSample
from jethr2_sim.plant_node import SimPlantNode
from jethr2_trials.recorder import TrialRecorderNode


def parameters(**values):
    return [Parameter(name, value=value) for name, value in values.items()]


@pytest.fixture
def plant(ros_context, spinner):
    return spinner.add(SimPlantNode(context=ros_context, parameter_overrides=parameters(
        pacing='realtime')))


@pytest.fixture
def tester(ros_context, spinner):
    return spinner.add(Node('tester', context=ros_context))


def test_plant_publishes_the_rangefinder_at_its_rate_of_sim_time(plant, tester, spinner):
    ranges = []
    tester.create_subscription(Range, contract.TOPIC_RANGE, ranges.append, qos.RECORD)
    spinner.until(lambda: len(ranges) >= 41, 20.0, 'forty rangefinder readings')
    stamps = [ns_from_time(m.header.stamp) for m in ranges[:41]]
    assert (stamps[-1] - stamps[0]) / 40 == pytest.approx(10_000_000, abs=300_000)  # 100 Hz
    msg = ranges[-1]
    assert (msg.header.frame_id, msg.radiation_type) == (contract.RANGE_FRAME, Range.INFRARED)
    standing = plant.physics.link_pose(contract.RANGE_FRAME)[0][2]
    assert msg.range == pytest.approx(standing, abs=0.1)  # 2 cm noise, whole cm


def test_plant_publishes_no_state_before_its_first_imu_sample(ros_context, tester, spinner):
    """While the IMU latency fills, states would reach only the subscribers that matched
    early (a controller's standing CoM averaged them): a lockstep trial must not depend on
    who did. The subscriptions here match before the plant's first step."""
    latency_s = 0.012  # three IMU periods
    plant = SimPlantNode(context=ros_context, parameter_overrides=parameters(
        start_paused=True, imu_latency_s=latency_s))
    spinner.nodes.append(plant)  # destroyed at the end, spun only once matched
    streams = {contract.TOPIC_IMU: (Imu, plant.imu_pub),
               contract.TOPIC_JOINT_STATES: (JointState, plant.joint_pub),
               contract.TOPIC_FAN_STATES: (JointState, plant.fan_pub),
               contract.TOPIC_GROUND_TRUTH: (Odometry, plant.odom_pub)}
    first = {}
    for topic, (kind, _) in streams.items():
        tester.create_subscription(
            kind, topic, lambda m, t=topic: first.setdefault(t, ns_from_time(m.header.stamp)),
            qos.RECORD)
    spinner.until(lambda: all(tester.count_publishers(topic) and publisher.get_subscription_count()
                              for topic, (_, publisher) in streams.items()), what='the matches')
    spinner.add(plant)
    spinner.until(lambda: len(first) == 4, what='a message on every stream')
    published_at = first[contract.TOPIC_IMU] + round(latency_s * 1e9)
    assert {topic: stamp - published_at for topic, stamp in first.items()
            if topic != contract.TOPIC_IMU} == {
        contract.TOPIC_JOINT_STATES: 0, contract.TOPIC_FAN_STATES: 0,
        contract.TOPIC_GROUND_TRUTH: 0}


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


def test_a_plant_behind_its_command_queue_flies_the_newest_command_at_once(
        plant, monkeypatch):
    """Commands queued behind the one the executor hands out are taken with it, each checked
    and counted, and one pace follows: taken one a wake-up, a queue formed while a realtime
    plant ran behind never drained, and it flew commands 0.1-1 s old."""
    queued = [fan_thrusts_msg(k, {contract.WAIST_FRONT_FAN: float(k)}) for k in range(2, 6)]
    queued.insert(2, fan_thrusts_msg(0, {contract.WAIST_FRONT_FAN: -1.0}))  # a bad one
    monkeypatch.setattr(ros_node, 'take_pending', lambda subscription: [
        (msg, {}) for msg in queued] if subscription is plant.fan_commands_sub else [])
    paces = []
    monkeypatch.setattr(plant, 'pace', lambda: paces.append(plant.physics.fan_commands.copy()))
    plant.pacer.published(10, 0)  # a sample out, whose answers these are
    plant.on_fan_commands(fan_thrusts_msg(1, {contract.WAIST_FRONT_FAN: 1.0}))
    assert plant.physics.fan_commands[contract.WAIST_FRONT_FAN] == 5.0
    assert plant.counters['rejected_fan_commands'] == 1
    assert len(paces) == 1 and paces[0][contract.WAIST_FRONT_FAN] == 5.0
    plant.on_joint_commands(joint_state_msg(3, ['left_knee'], position=[1.0]))  # none queued
    assert plant.physics.joint_targets['left_knee'] == 1.0 and len(paces) == 2


def test_a_controller_behind_its_imu_queue_steps_every_sample_and_answers_the_newest(
        ros_context, spinner, monkeypatch):
    """Samples queued behind the one the executor hands out: the controller steps on each,
    in order (its estimates integrate them all), and publishes the commands of the newest
    only, instead of a publish late on each stale one."""
    node = spinner.add(TvcControllerNode(context=ros_context))
    now = node.get_clock().now().nanoseconds
    msgs = [imu_to_msg(ImuSample(now + k * 4_000_000, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0),
                                 (0.0, 0.0, 9.81))) for k in range(4)]
    monkeypatch.setattr(ros_node, 'take_pending', lambda subscription: [
        (msg, {}) for msg in msgs[1:]] if subscription is node._imu_sub else [])
    published = []
    monkeypatch.setattr(node, 'publish', published.append)
    node.on_imu(msgs[0])
    assert node.controller.status.counters['imu_samples'] == 4
    assert [commands.stamp_ns for commands in published] == [now + 3 * 4_000_000]
    monkeypatch.setattr(ros_node, 'take_pending', lambda subscription: [])
    node.on_imu(imu_to_msg(ImuSample(now + 16_000_000, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0),
                                     (0.0, 0.0, 9.81))))
    assert [commands.stamp_ns for commands in published][1:] == [now + 16_000_000]


def test_the_watchdog_steps_the_samples_it_finds_queued_in_order_with_those_behind_them(
        ros_context, spinner, monkeypatch):
    """The watchdog's tick takes the IMU samples that waited behind it (the process was
    off the CPU), and a third arrives while it steps them: all three are stepped in their
    order, none refused as older than the last."""
    node = spinner.add(TvcControllerNode(context=ros_context))
    now = node.get_clock().now().nanoseconds
    msgs = [imu_to_msg(ImuSample(now + k * 4_000_000, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0),
                                 (0.0, 0.0, 9.81))) for k in range(3)]
    queue, arriving = msgs[:2], msgs[2:]  # the IMU subscription's queue, and what comes

    def take_pending(subscription):
        if subscription is not node._imu_sub:
            return []
        taken = [(msg, {}) for msg in queue]
        queue[:] = arriving
        arriving.clear()
        return taken
    monkeypatch.setattr(ros_node, 'take_pending', take_pending)
    monkeypatch.setattr(tvc_node, 'take_pending', take_pending)
    published = []
    monkeypatch.setattr(node, 'publish', published.append)
    node.on_watchdog()
    for msg in queue:  # the executor hands out what came meanwhile
        node.on_imu(msg)
    counters = node.controller.status.counters
    assert counters['imu_out_of_order'] == 0
    assert counters['imu_samples'] == 3
    assert [commands.stamp_ns for commands in published] == [now + 4_000_000, now + 8_000_000]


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
    spinner.ask_until_success(arm, SetBool.Request(data=True), what='arming to be accepted')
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
    spinner.ask_until_success(arm, SetBool.Request(data=True), what='arming to be accepted')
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
    assert controller.controller.config.pitch_kp == 4.0  # rebuilt with the new gain
    arm = tester.create_client(SetBool, contract.SERVICE_ARM)
    spinner.ask_until_success(arm, SetBool.Request(data=True), what='arming to be accepted')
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


def test_controller_warns_standing_when_its_com_is_too_far_ahead_for_a_hover(
        ros_context, spinner, tester, robot_model):
    """The ankles show a CoM 45 mm ahead, beyond the campaigns' 3 sigma: diagnostics warn
    before arming and say which way to move mass."""
    node = TvcControllerNode(context=ros_context)
    controller = node.controller
    ahead = 9.81 * robot_model.total_mass * 0.045
    half = (controller.standing_com.expected_effort(0.0) + ahead) / 2
    controller.update(ImuSample(0, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)), 0)
    for k in range(5):
        controller.joint_states_received(k * 4_000_000, (half, half), k * 4_000_000)
    reports = []
    tester.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                               lambda m: reports.extend(m.status), 10)
    spinner.add(node)
    spinner.until(lambda: reports, 5.0, 'diagnostics')
    values = {kv.key: kv.value for kv in reports[0].values}
    assert reports[0].level == DiagnosticStatus.WARN
    assert 'further back' in reports[0].message and values['com_ahead_of_model_mm'] == '45.0'
    assert float(values['pitch_trim_needed_at_hover_n']) > float(
        values['pitch_trim_available_at_hover_n'])


def test_controller_publishes_its_status_with_every_step_and_its_parameters_latched(
        ros_context, spinner, tester):
    spinner.add(TvcControllerNode(context=ros_context, parameter_overrides=parameters(
        pitch_kp=4.0)))
    statuses, parameter_reports, answers = [], [], []
    tester.create_subscription(DiagnosticArray, contract.TOPIC_CONTROLLER_STATUS,
                               statuses.append, qos.RECORD)
    tester.create_subscription(JointState, contract.TOPIC_FAN_COMMANDS, answers.append,
                               qos.RECORD)
    imu = tester.create_publisher(Imu, contract.TOPIC_IMU, qos.PUBLISH)
    spinner.until(lambda: imu.get_subscription_count(), what='the controller to subscribe')
    # a late subscriber still gets the parameters
    tester.create_subscription(DiagnosticArray, contract.TOPIC_CONTROLLER_PARAMETERS,
                               parameter_reports.append, qos.LATCHED)
    spinner.until(lambda: parameter_reports, what='the latched parameters')
    values = {kv.key: kv.value for kv in parameter_reports[0].status[0].values}
    assert values['pitch_kp'] == '4.0' and values['mission'] == 'hover'
    stamp = tester.get_clock().now().nanoseconds
    imu.publish(imu_to_msg(ImuSample(stamp, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0),
                                     (0.0, 0.0, 9.81))))
    spinner.until(lambda: statuses and answers, what='the status of the step')
    assert ns_from_time(statuses[0].header.stamp) == ns_from_time(answers[0].header.stamp) == stamp
    status = statuses[0].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert status.message == 'not armed yet' and status.level == DiagnosticStatus.OK
    assert values['phase'] == 'disarmed' and values['airborne'] == 'False'
    assert float(values['pitch_deg']) == 0.0 and values['height_setpoint_m'] == 'nan'
    assert {'pitch_p_deg', 'roll_i_n', 'height_d_m_s2', 'left_foot_fan_saturated',
            'right_ankle_pitch_saturated'} <= set(values)


def test_recorder_never_overwrites(ros_context, tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(ValueError, match='never overwrites'):
        TrialRecorderNode(context=ros_context, parameter_overrides=parameters(
            output=str(tmp_path / 'bag')))
    with pytest.raises(ValueError, match='required'):
        TrialRecorderNode(context=ros_context)
    # and leaves no node behind: a destroyed one holds no publisher
    assert not [node for node in gc.get_objects()
                if isinstance(node, TrialRecorderNode) and list(node.publishers)]


def test_the_first_stop_signal_waits_for_the_running_callback_the_second_does_not():
    stop = StopRequest()
    stop(signal.SIGINT, None)  # returns: the spin loop ends after the callback running now
    assert stop.requested
    with pytest.raises(KeyboardInterrupt):
        stop(signal.SIGINT, None)


def test_controller_survives_hostile_inputs_and_keeps_its_safe_state(ros_context, spinner,
                                                                     tester):
    """Every subscription and service fed with what a broken publisher sends: each bad
    message refused and counted by kind, the node still answering, disarmed while disarmed
    and, flying, still flying on the good samples with nothing non-finite sent out."""
    # samples come at the test's pace, not at 250 Hz: a 10 s watchdog (it has its own tests),
    # and a takeoff at once (the standing delay has its own test)
    controller = spinner.add(TvcControllerNode(context=ros_context, parameter_overrides=parameters(
        imu_period_s=0.1, imu_timeout_periods=100.0, takeoff_delay_s=0.0)))
    imu = tester.create_publisher(Imu, contract.TOPIC_IMU, qos.PUBLISH)
    joints = tester.create_publisher(JointState, contract.TOPIC_JOINT_STATES, qos.PUBLISH)
    estop = tester.create_publisher(Bool, contract.TOPIC_EMERGENCY_STOP, qos.LATCHED)
    ranges = tester.create_publisher(Range, contract.TOPIC_RANGE, qos.PUBLISH)
    sent_out = []
    for topic in (contract.TOPIC_JOINT_COMMANDS, contract.TOPIC_FAN_COMMANDS):
        tester.create_subscription(JointState, topic, sent_out.append, qos.RECORD)
    reports = []
    tester.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                               lambda m: reports.extend(m.status), 50)
    arm = tester.create_client(SetBool, contract.SERVICE_ARM)
    takeoff = tester.create_client(Trigger, contract.SERVICE_TAKEOFF)
    land = tester.create_client(Trigger, contract.SERVICE_LAND)
    spinner.until(lambda: imu.get_subscription_count() and joints.get_subscription_count(),
                  what='the controller to subscribe')
    counters = controller.controller.status.counters

    def refused():
        return (sum(counters[k] for k in ('imu_rejected', 'imu_out_of_order',
                                          'imu_stamp_rejected'))
                + sum(controller.rejected.values()))

    def now():
        return controller.get_clock().now().to_msg()

    def feed(publisher, messages):
        for msg in messages:  # one at a time: the sensor-data queue is 5 deep
            before = refused()
            publisher.publish(msg)
            spinner.until(lambda before=before: refused() == before + 1, 10.0,
                          lambda msg=msg: f'a refusal of {msg}')

    def good_sample():
        msg = hostile.imu_samples(now())[0]
        msg.orientation.w = 1.0
        imu.publish(msg)

    feed(joints, hostile.joint_states(contract.JOINT_NAMES, 'position'))
    feed(imu, hostile.imu_samples(now()))
    assert controller.rejected['joint_states_rejected'] == 10
    assert counters['imu_rejected'] == 5 and counters['imu_stamp_rejected'] == 2
    assert controller.rejected['imu_wrong_frame'] == 2
    good_sample()
    spinner.until(lambda: counters['imu_samples'] >= 1, 10.0, 'a good sample')
    answer = spinner.call(arm, SetBool.Request(data=True))  # no good joint_states came
    assert not answer.success and 'joint_states' in answer.message
    for client in (takeoff, land):
        assert not spinner.call(client, Trigger.Request()).success
    assert controller.controller.status.phase == Phase.DISARMED

    # flying: good samples keep it flying, the hostile ones between them change nothing (a
    # run of imu_garbage_samples invalid ones in a row is an IMU gone bad: the failsafe)
    def fresh_joints():
        joints.publish(joint_state_msg(0, contract.JOINT_NAMES,
                                       position=[0.0] * len(contract.JOINT_NAMES)))
        # the hover mission (the default) needs a height too; REP-117 no-readings first
        for stamp_ns, distance in enumerate((math.nan, -math.inf, math.inf, 0.6)):
            ranges.publish(range_msg(stamp_ns, distance, contract.RANGE_MIN_M,
                                     contract.RANGE_MAX_M, contract.RANGE_FIELD_OF_VIEW_RAD))
        good_sample()
        return spinner.call(arm, SetBool.Request(data=True)).success
    spinner.until(fresh_joints, 10.0, 'arming')
    assert spinner.call(takeoff, Trigger.Request()).success
    for _ in range(3):
        for msg in hostile.imu_samples(now()):
            good_sample()
            feed(imu, [msg])
        feed(joints, hostile.joint_states(contract.JOINT_NAMES, 'position')[:3])
    good_sample()
    spinner.until(lambda: sent_out, 10.0, 'commands')
    assert controller.controller.status.phase == Phase.TAKEOFF
    assert all(math.isfinite(v) for msg in sent_out for v in (*msg.position, *msg.effort))
    estop.publish(Bool(data=True))
    spinner.until(lambda: controller.controller.status.phase == Phase.EMERGENCY_STOP, 10.0,
                  'the e-stop')
    spinner.until(lambda: any(kv.key == 'imu_stamp_rejected' and int(kv.value) >= 8
                              for s in reports for kv in s.values), 10.0,
                  'the refusals in diagnostics')


def test_plant_survives_hostile_commands(plant, tester, spinner):
    joints = tester.create_publisher(JointState, contract.TOPIC_JOINT_COMMANDS, qos.COMMANDS)
    fans = tester.create_publisher(JointState, contract.TOPIC_FAN_COMMANDS, qos.COMMANDS)
    pause = tester.create_client(SetBool, contract.SERVICE_PAUSE)
    spinner.until(lambda: joints.get_subscription_count() and fans.get_subscription_count(),
                  what='the plant to subscribe')
    before = dict(plant.physics.joint_targets)
    bad_joints = hostile.joint_states(contract.JOINT_NAMES, 'position')
    bad_fans = hostile.joint_states(contract.FAN_NAMES, 'effort')
    for msg in bad_joints:
        joints.publish(msg)
    for msg in bad_fans:
        fans.publish(msg)
    spinner.until(lambda: plant.counters['rejected_joint_commands'] == len(bad_joints)
                  and plant.counters['rejected_fan_commands'] == len(bad_fans),
                  what='every refusal counted')
    assert plant.physics.joint_targets == before
    assert set(plant.physics.fan_commands.values()) == {0.0}
    # valid values under stamps far in the past and future: applied, and the future one
    # answers no sample, so lockstep pacing cannot be fooled into running ahead
    steps = plant.pacer.counters['commands_stamped_ahead']
    for msg in hostile.timed_joint_states(contract.FAN_NAMES, 'effort', 1.0):
        fans.publish(msg)
    spinner.until(lambda: plant.pacer.counters['commands_stamped_ahead'] == steps + 1, what='the stamp')
    assert plant.physics.fan_commands[contract.WAIST_FRONT_FAN] == 1.0
    spinner.ask_until_success(pause, SetBool.Request(data=True), what='the plant to pause')
    time_ns = plant.physics.time_ns
    spinner.ask_until_success(pause, SetBool.Request(data=False), what='the plant to go on')
    spinner.until(lambda: plant.physics.time_ns > time_ns, what='the plant stepping on')


def test_recorder_keeps_every_message_a_hostile_publisher_sends(ros_context, spinner, tester,
                                                                tmp_path):
    """The recorder judges nothing: malformed, huge or oddly stamped messages are data of
    the trial, written as they came, and the good ones after them too."""
    recorder = spinner.add(TrialRecorderNode(context=ros_context, parameter_overrides=parameters(
        output=str(tmp_path / 'bag'))))
    commands = tester.create_publisher(JointState, contract.TOPIC_JOINT_COMMANDS, qos.RECORD)
    spinner.until(lambda: commands.get_subscription_count(), what='the recorder to subscribe')
    messages = (hostile.joint_states(contract.JOINT_NAMES, 'position')
                + hostile.timed_joint_states(contract.JOINT_NAMES, 'position', 0.1)
                + [joint_state_msg(0, ['left_knee'], position=[0.5])])
    for msg in messages:
        commands.publish(msg)
    counts = recorder.counts
    spinner.until(lambda: counts.get('/' + contract.TOPIC_JOINT_COMMANDS, {}).get('written')
                  == len(messages), 20.0, lambda: f'{len(messages)} written: {counts}')
    spinner.executor.remove_node(recorder)
    recorder.destroy_node()
    spinner.nodes.remove(recorder)
    with AnyReader([tmp_path / 'bag']) as reader:
        connection = next(c for c in reader.connections if c.topic == '/joint_commands')
        read = [reader.deserialize(raw, connection.msgtype)
                for _, _, raw in reader.messages([connection])]
    assert len(read) == len(messages) and list(read[-1].name) == ['left_knee']
    assert len(read[8].name) == hostile.HUGE and read[0].position[0] != read[0].position[0]
