"""review_trial: the timeline, saturation and warnings of constructed bags; and pages of
real flights (a sim hover flight, the same bag without ground truth as a robot's, and a
flight with an injected IMU dropout) opened in headless Chromium."""
import pytest
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

import browser
from bags import rewrite_bag
from jethr2_msgs_py import contract
from jethr2_trials import review, review_trial
from jethr2_trials.review import Event, FlightLog
from jethr2_trials.success import RULES
from jethr2_trials.takeoff_trial import run_trial

DROPOUT_START_S = 1.5  # sim time: about 0.3 s after liftoff
DROPOUT_S = 1.0
IMU_TIMEOUT_S = 3 * 0.004  # the controller's default watchdog: 3 periods


def status(phase, message='', airborne=False, failsafe_reason='', touched_down=False, **flags):
    return {'phase': phase, 'airborne': str(airborne), 'touched_down': str(touched_down),
            'failsafe_reason': failsafe_reason, 'message': message,
            **{f'{name}_saturated': str(value) for name, value in flags.items()}}


def log_of(tmp_path, rows, estops=()):
    """The review's reading of a bag written here: controller/status of the rows (t, status
    values with its message), emergency_stop presses (t, pressed) logged at t."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    types = typestore.types
    bag = tmp_path / 'constructed'
    writer = Writer(bag, version=9)
    writer.open()
    status_topic = writer.add_connection(f'/{contract.TOPIC_CONTROLLER_STATUS}',
                                         'diagnostic_msgs/msg/DiagnosticArray',
                                         typestore=typestore)
    estop_topic = writer.add_connection(f'/{contract.TOPIC_EMERGENCY_STOP}',
                                        'std_msgs/msg/Bool', typestore=typestore)
    messages = []
    for t, values in rows:
        ns = round(t * 1e9)
        header = types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id='')
        pairs = [types['diagnostic_msgs/msg/KeyValue'](key=k, value=v)
                 for k, v in values.items() if k != 'message']
        array = types['diagnostic_msgs/msg/DiagnosticArray'](header=header, status=[
            types['diagnostic_msgs/msg/DiagnosticStatus'](
                level=0, name='tvc_controller: status', message=values['message'],
                hardware_id='/tvc_controller', values=pairs)])
        messages.append((ns, status_topic, typestore.serialize_cdr(
            array, 'diagnostic_msgs/msg/DiagnosticArray')))
    for t, pressed in estops:
        messages.append((round(t * 1e9), estop_topic, typestore.serialize_cdr(
            types['std_msgs/msg/Bool'](data=pressed), 'std_msgs/msg/Bool')))
    for ns, connection, raw in sorted(messages, key=lambda m: m[0]):
        writer.write(connection, ns, raw)
    writer.close()
    return review.load_flight(bag)


def test_the_timeline_has_every_phase_change_the_liftoff_and_the_failsafe_s_reason(tmp_path):
    reason = 'no IMU sample for 13.0 ms'
    log = log_of(tmp_path, [
        (0.0, status('disarmed', 'not armed yet')),
        (1.0, status('armed', 'armed: takeoff in 0.5 s')),
        (1.5, status('takeoff', 'takeoff')),
        (1.504, status('takeoff', 'takeoff')),
        (2.0, status('takeoff', 'takeoff', airborne=True)),
        (3.0, status('failsafe', f'failsafe: {reason}', True, reason)),
        (3.004, status('failsafe', f'failsafe: {reason}', True, reason)),
        (4.0, status('disarmed', f'failsafe: {reason}; thrust at zero, disarmed', False,
                     reason))],
        estops=[(4.5, True), (4.6, True), (5.0, False)])
    assert review.timeline(log, ground_truth_liftoff_t=2.05) == [
        Event(1.0, 'arm', 'armed: takeoff in 0.5 s'),
        Event(1.5, 'takeoff', 'takeoff'),
        Event(2.0, 'liftoff (controller)'),
        Event(2.05, 'liftoff (ground truth)'),
        Event(3.0, 'failsafe', reason),
        Event(4.0, 'disarm', f'failsafe: {reason}; thrust at zero, disarmed'),
        Event(4.5, 'e-stop pressed'),
        Event(5.0, 'e-stop released')]
    assert review.first_failsafe(review.timeline(log)) == Event(3.0, 'failsafe', reason)


def test_the_timeline_shows_the_fault_its_action_and_each_imu_gap_ridden_through(tmp_path):
    gap = {'fault_trigger': 'imu_gap', 'riding_through': 'True'}
    reason = 'no altimeter/range reading fused for 300 ms (the rangefinder is stuck)'
    lost = {'fault_trigger': 'imu_gap', 'failsafe_action': 'land', 'failsafe_reason': reason}
    log = log_of(tmp_path, [
        (1.0, status('hover', 'hovering at 1.0 m', True)),
        (2.0, {**status('hover', 'hovering at 1.0 m', True), **gap}),
        (2.004, {**status('hover', 'hovering at 1.0 m', True), **gap}),
        (2.02, {**status('hover', 'hovering at 1.0 m', True), 'fault_trigger': 'imu_gap'}),
        (3.0, {**status('landing', f'failsafe: {reason}: landing', True), **lost})])
    assert [e for e in review.timeline(log) if e.what in ('fault', 'IMU gap ridden through')] == [
        Event(2.0, 'fault', 'imu_gap: IMU gap -> ride_through'),
        Event(2.0, 'IMU gap ridden through')]
    range_lost = {**lost, 'fault_trigger': 'range_lost'}
    log = log_of(tmp_path / 'second', [
        (1.0, status('hover', 'hovering at 1.0 m', True)),
        (3.0, {**status('landing', f'failsafe: {reason}: landing', True), **range_lost})])
    assert Event(3.0, 'fault', f'range_lost: {reason} -> land') in review.timeline(log)


def test_a_hover_flight_s_timeline_ends_in_a_landing_touchdown_and_disarm(tmp_path):
    log = log_of(tmp_path, [
        (0.0, status('armed', 'armed')),
        (0.5, status('takeoff', 'takeoff')),
        (1.0, status('takeoff', 'takeoff', airborne=True)),
        (3.0, status('hover', 'hovering at 1.0 m', airborne=True)),
        (6.0, status('landing', 'landing after 3.0 s of hover', airborne=True)),
        (9.0, status('landing', 'touched down: fans ramp down', True, touched_down=True)),
        (9.2, status('disarmed', 'landed: touched down, fans idle, disarmed', False,
                     touched_down=True))])
    assert [(e.t, e.what) for e in review.timeline(log)] == [
        (0.0, 'arm'), (0.5, 'takeoff'), (1.0, 'liftoff (controller)'), (3.0, 'hover'),
        (6.0, 'landing'), (9.0, 'touchdown (controller)'), (9.2, 'disarm')]


def test_saturation_is_the_share_of_flight_time_each_actuator_was_at_its_limit(tmp_path):
    """Each status sample stands until the next; standing samples are no flight time."""
    log = log_of(tmp_path, [
        (0.0, status('takeoff', left_foot_fan=True, left_ankle_pitch=False)),  # on the ground
        (1.0, status('takeoff', airborne=True, left_foot_fan=True, left_ankle_pitch=False)),
        (1.5, status('takeoff', airborne=True, left_foot_fan=False, left_ankle_pitch=True)),
        (3.0, status('hover', airborne=True, left_foot_fan=True, left_ankle_pitch=False)),
        (4.0, status('disarmed', left_foot_fan=True, left_ankle_pitch=True))])
    fractions, flight_s = review.saturation(log)
    assert flight_s == pytest.approx(3.0)
    assert fractions == pytest.approx({'left_foot_fan': 1.5 / 3.0, 'left_ankle_pitch': 1.5 / 3.0})


def test_every_warning_is_listed_once_per_run_with_its_first_time():
    log = FlightLog(diagnostics=[
        (1.0, 'imu_driver', 'OK', 'streaming', {}),
        (2.0, 'imu_driver', 'WARN', 'CRC errors', {}),
        (3.0, 'imu_driver', 'WARN', 'CRC errors', {}),
        (4.0, 'odrive_bridge', 'ERROR', 'axis 3 silent', {}),
        (5.0, 'imu_driver', 'OK', 'streaming', {}),
        (6.0, 'imu_driver', 'WARN', 'CRC errors', {}),
        (7.0, 'odrive_bridge: left_knee', 'ERROR', 'stale: no heartbeat', {}),
        (7.0, 'odrive_bridge: right_knee', 'ERROR', 'stale: no heartbeat', {}),
        (7.0, 'odrive_bridge: bus', 'WARN', 'bus load 80 %', {})])
    assert review.problems(log) == [
        (2.0, 'imu_driver', 'WARN', 'CRC errors', 2),
        (4.0, 'odrive_bridge', 'ERROR', 'axis 3 silent', 1),
        (6.0, 'imu_driver', 'WARN', 'CRC errors', 1),
        (7.0, 'odrive_bridge: left_knee, right_knee', 'ERROR', 'stale: no heartbeat', 1),
        (7.0, 'odrive_bridge: bus', 'WARN', 'bus load 80 %', 1)]


# -- pages of real flights -------------------------------------------------------------

@pytest.fixture(scope='module')
def hover_flight(tmp_path_factory):
    out = tmp_path_factory.mktemp('hover')
    metrics, bag = run_trial('pitch_yaw', 10.0, out / 'trial', seed=3, mission='hover',
                             hover_time_s=1.0)
    return metrics, bag


@pytest.fixture(scope='module')
def dropout_flight(tmp_path_factory):
    out = tmp_path_factory.mktemp('dropout')
    _, bag = run_trial('pitch_yaw', 3.0, out / 'trial', seed=7, plant_parameters={
        'imu_dropout_start_s': DROPOUT_START_S, 'imu_dropout_duration_s': DROPOUT_S})
    return bag


@pytest.mark.slow
def test_a_sim_flight_s_page_gives_the_verdict_the_timeline_and_every_figure(
        hover_flight, tmp_path):
    metrics, bag = hover_flight
    page = review_trial.render(bag, tmp_path)
    assert page == tmp_path / 'review.html'
    text = page.read_text()
    log = review.load_flight(bag)
    assert len(log.status) > 1000 and log.parameters['mission'] == 'hover'
    assert len(log.thrust_produced) > 1000  # fan_states are recorded
    assert [e.what for e in review.timeline(log) if e.what in (
        'arm', 'takeoff', 'liftoff (controller)', 'hover', 'landing', 'touchdown (controller)',
        'disarm')] == ['arm', 'takeoff', 'liftoff (controller)', 'hover', 'landing',
                       'touchdown (controller)', 'disarm']
    # the verdict is the campaign's rule for the mission, whichever way this flight went
    assert ('A good flight' in text) == (RULES['hover'].check({**metrics, 'failsafes': 0}) is None)
    for heading in ('Timeline', 'Attitude and setpoint', 'Foot pitch, commanded and measured',
                    'Thrust per fan, commanded and produced', "P, I and D contributions",
                    'Height and climb rate', 'IMU gaps and controller latency', 'Saturation',
                    'Warnings and errors', 'Parameters of the run'):
        assert heading in text
    assert 'no ground_truth' not in text
    browser.assert_loads_and_draws(page, tmp_path, figures=7)


@pytest.mark.slow
def test_a_robot_s_bag_without_ground_truth_says_what_it_cannot_judge(hover_flight, tmp_path):
    _, bag = hover_flight
    robot = tmp_path / 'robot_bag'
    rewrite_bag(bag, robot, keep=lambda topic: not topic.endswith(contract.TOPIC_GROUND_TRUTH))
    assert review_trial.main([str(robot), '--out', str(tmp_path / 'page')]) == 0
    page = tmp_path / 'page' / 'review.html'
    text = page.read_text()
    assert 'no ground_truth/odom' in text and 'not judged (no ground truth)' in text
    assert 'A good flight' not in text
    browser.assert_loads_and_draws(page, tmp_path, figures=6)


@pytest.mark.slow
def test_an_imu_dropout_shows_as_a_failsafe_with_its_reason_when_it_happened(
        dropout_flight, tmp_path):
    log = review.load_flight(dropout_flight)
    events = review.timeline(log)
    failsafe = review.first_failsafe(events)
    assert failsafe is not None, events
    assert failsafe.detail.startswith('no IMU sample for')
    silence_s = float(failsafe.detail.split()[4]) * 1e-3
    assert silence_s > IMU_TIMEOUT_S
    # while the IMU was silent, not before and not after it came back; how late within
    # that the watchdog ran is the machine's load (a latency, bench/README.md)
    assert DROPOUT_START_S + IMU_TIMEOUT_S < failsafe.t < DROPOUT_START_S + DROPOUT_S
    # the silence it reports began with the last sample before the dropout, not earlier
    last_sample_t = max(t for t in log.imu.t if t < DROPOUT_START_S)
    assert failsafe.t - silence_s >= last_sample_t - 1e-4
    assert [e.what for e in events if e.t < failsafe.t and e.what == 'failsafe'] == []
    page = review_trial.render(dropout_flight, tmp_path)
    text = page.read_text()
    assert f'The flight went wrong: failsafe ({failsafe.detail})' in text
    browser.assert_loads_and_draws(page, tmp_path, figures=7)


@pytest.mark.slow
def test_a_bag_recorded_before_the_status_topic_is_reviewed_with_what_it_has(
        hover_flight, tmp_path):
    _, bag = hover_flight
    old = tmp_path / 'old_bag'
    rewrite_bag(bag, old, keep=lambda topic: 'controller/' not in topic)
    page = review_trial.render(old, tmp_path)
    text = page.read_text()
    assert 'no controller/status' in text and 'no controller/parameters' in text
    assert 'A good flight' not in text  # the failsafe check is left open
    assert 'Attitude and setpoint' in text and 'Thrust per fan' in text
