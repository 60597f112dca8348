"""preflight: the checks alone, then the tool as an operator runs it, against the HIL stack
(the plant playing every device), clean and with one fault at a time. Each fault must give
its own FAIL, naming it, and no other FAIL."""
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from hil_bench import bench
from jethr2_msgs_py import resources
from jethr2_msgs_py.robot_model import RobotModel
from jethr2_msgs_py.rotations import quaternion_from_euler
from jethr2_ops import preflight_checks as checks

HERE = Path(__file__).parent
# a loaded machine stalls the stack's processes for more than the 3 IMU periods of the
# default: the gap row is judged against the timeout the controller runs with
CONTROLLER = {'imu_timeout_periods': 100.0}


# -- the checks alone -------------------------------------------------------------------------
def test_the_standing_range_and_attitude_come_from_the_urdf(postures):
    urdf = resources.urdf_path().read_text()
    model = RobotModel(urdf)
    roll, pitch, distance = checks.standing(model, urdf, postures['P0'].joint_positions)
    assert (roll, pitch) == pytest.approx((0.0, 0.0), abs=0.01)  # P0's feet are flat
    assert distance == pytest.approx(0.714, abs=0.002)  # the HIL plant reads 0.72 standing
    _, pitch_p1, distance_p1 = checks.standing(model, urdf, postures['P1'].joint_positions)
    assert abs(pitch_p1) < 0.1 and distance_p1 < distance - 0.05  # a crouch, feet flat: lower
    tilted = {**postures['P0'].joint_positions, 'left_ankle_pitch': math.radians(4.0)}
    assert checks.standing(model, urdf, tilted)[1] == pytest.approx(-10.0, abs=0.05)


def readings(roll_deg, pitch_deg, n=50, rate=(0.0, 0.0, 0.0), period_ns=4_000_000):
    q = tuple(quaternion_from_euler(math.radians(roll_deg), math.radians(pitch_deg), 0.0))
    g = 9.81
    force = (-g * math.sin(math.radians(pitch_deg)), g * math.sin(math.radians(roll_deg)),
             g * math.cos(math.radians(pitch_deg)) * math.cos(math.radians(roll_deg)))
    return [checks.ImuReading(k * period_ns, k * period_ns + 1_000_000, q, rate, force)
            for k in range(n)]


def test_a_nose_down_tip_passes_and_the_same_seen_upside_down_fails():
    tip = checks.TIPS[0]
    moving = readings(8, 8, rate=(0.0, 0.3, 0.0))
    good = checks.check_tip(tip, readings(0, 0), moving, readings(0, 15))
    assert good.verdict == checks.PASS, good
    wrong = checks.check_tip(tip, readings(0, 0), readings(0, -8, rate=(0.0, -0.3, 0.0)),
                             readings(0, -15))
    assert wrong.verdict == checks.FAIL and 'attitude' in wrong.value and 'gyro' in wrong.value
    assert checks.check_tip(tip, readings(0, 0), [], readings(0, 2)).verdict == checks.FAIL


def test_a_running_parameter_that_differs_is_named_with_both_values():
    rows = checks.check_parameters({'pitch_kp': '5.0', 'posture': 'P0', 'gains': '[1.0, 2.0]'},
                                   {'pitch_kp': 6.0, 'posture': 'P0', 'gains': [1, 2], 'x': 1})
    assert [r.verdict for r in rows] == [checks.FAIL]
    assert 'pitch_kp: 5.0 running, 6.0 in the file' in rows[0].value
    assert 'x: not a parameter' in rows[0].value and 'gains' not in rows[0].value
    assert checks.check_parameters(None, {})[0].verdict == checks.FAIL


def test_a_second_node_or_a_stray_commander_fails_the_domain():
    observed = checks.Observed(3.0, nodes=[*checks.STACK_NODES, 'fan_bridge', 'rviz'],
                               publishers={'fan_commands': ['tvc_controller', 'teleop'],
                                           'joint_commands': ['tvc_controller']})
    rows = {r.item: r for r in checks.check_domain(observed)}
    assert rows['node fan_bridge'].verdict == checks.FAIL
    assert rows['publishers on fan_commands'].verdict == checks.FAIL
    assert 'teleop' in rows['publishers on fan_commands'].action
    assert rows['other nodes'].verdict == checks.WARN
    assert rows['publishers on joint_commands'].verdict == checks.PASS


def test_the_estop_is_warned_of_unless_asked_and_slow_or_unreleased_fails():
    assert checks.check_estop({}, {}, asked=False)[0].verdict == checks.WARN
    rows = checks.check_estop({'fan_bridge': 0.01, 'tvc_controller': 0.3, 'x': None},
                              {'fan_bridge': False, 'tvc_controller': True})
    assert [r.verdict for r in rows] == [checks.FAIL] * 3


# -- the tool against the HIL stack -------------------------------------------------------------
def params_file(tmp_path, **changes):
    """config/tvc_controller.yaml as the bench's controller runs it, with changes."""
    data = yaml.safe_load(resources.config_path('tvc_controller.yaml').read_text())
    data['tvc_controller']['ros__parameters'].update({**CONTROLLER, **changes})
    path = tmp_path / f'params{len(changes)}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def preflight(stack, tmp_path, *options, answers=None):
    """preflight as a process on the stack's domain: (exit code, {item: row}, output)."""
    out = tmp_path / f'preflight{time.monotonic_ns()}.json'
    process = subprocess.Popen(
        [sys.executable, '-m', 'jethr2_ops.preflight', '--out', str(out), '--discovery', '8',
         *options], env=stack.env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        for line in process.stdout:
            lines.append(line)
            if answers and line.strip() and line.split()[0] in ('Tip', 'Set'):
                answers(line)
                process.stdin.write('\n')
                process.stdin.flush()
        process.wait(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    text = ''.join(lines)
    rows = {row['item']: row for row in json.loads(out.read_text())['rows']} if out.exists() else {}
    return process.returncode, rows, text


def failures(rows):
    return {item: row['value'] for item, row in rows.items() if row['verdict'] == 'FAIL'}


def only_fail(rows, item_part, value_part=''):
    failed = failures(rows)
    assert len(failed) == 1, failed
    item, value = next(iter(failed.items()))
    assert item_part in item and value_part in value, failed


@pytest.mark.slow
def test_preflight_passes_the_hil_stack_and_finds_each_fault_on_the_domain(tmp_path):
    with bench(tmp_path / 'stack', controller=CONTROLLER) as stack:
        good = params_file(tmp_path)
        code, rows, text = preflight(stack, tmp_path, '--params-file', str(good), '--estop-test')
        assert code == 0 and not failures(rows), text
        assert rows['e-stop: fan_bridge']['verdict'] == 'PASS', text
        assert rows['controller parameters']['verdict'] == 'PASS'
        stack.enable_joints()  # the e-stop put the axes in Estop

        code, rows, text = preflight(stack, tmp_path, '--params-file',
                                     str(params_file(tmp_path, pitch_kp=6.5)))
        assert code == 1, text
        only_fail(rows, 'controller parameters', 'pitch_kp: 5.0 running, 6.5 in the file')

        stack.start_more(str(HERE / 'stray_publisher.py'), 'fan_commands')
        code, rows, text = preflight(stack, tmp_path)
        only_fail(rows, 'publishers on fan_commands', 'stray_script')
        stack.stop_more()

        stack.start_more('-m', 'jethr2_hw.fans.node', '--ros-args', '-p',
                         f'port:={stack.links["maestro"]}')
        code, rows, text = preflight(stack, tmp_path)
        only_fail(rows, 'node fan_bridge', '2 of them')
        stack.stop_more()

        code, rows, text = preflight(
            stack, tmp_path, '--interactive',
            answers=lambda line: tip_as_asked(stack, line))
        assert code == 0 and rows['sign test: nose down']['verdict'] == 'PASS', text
        assert rows['sign test: left side down']['verdict'] == 'PASS', text


def tip_as_asked(stack, prompt):
    """What the operator does at each prompt, done to the plant: tipped, or set back."""
    tilt = ([0.0, 15.0, 0.0] if 'NOSE DOWN' in prompt else
            [-15.0, 0.0, 0.0] if 'LEFT SIDE DOWN' in prompt else [0.0, 0.0, 0.0])
    stack.set_plant_parameter('hand_tilt_rpy_deg', tilt)
    time.sleep(1.5)  # 15 deg at a hand's 30 deg/s, and held


FAULTS = {
    'imu tilted 5 deg': ({'imu_mount_rpy_deg': '[0.0, 5.0, 0.0]'}, True, 'IMU: standing attitude',
                         'pitch 5.0'),
    'imu at 100 Hz': ({'imu_rate_hz': 100.0}, True, 'IMU: rate', ' Hz'),
    'axis in a motor error': ({'motor_error_joint': 'right_knee'}, False, 'ODrive right_knee',
                              'DRV_FAULT'),
    'encoder beyond its limits': ({'encoder_offset_joint': 'left_knee',
                                   'encoder_offset_deg': -130.0}, False, 'ODrive left_knee',
                                  'outside the joint limits'),
    'no rangefinder': ({'range_rate_hz': 0.0}, True, 'range: data', '0 readings'),
    'fan pack low': ({'fan_pack_voltage_v': 42.0}, True, 'fan pack', '(low)'),
}


@pytest.mark.slow
@pytest.mark.parametrize('fault', FAULTS)
def test_preflight_fails_each_plant_fault_with_its_own_reason(tmp_path, fault):
    plant, enable, item, value = FAULTS[fault]
    with bench(tmp_path / 'stack', plant=plant, controller=CONTROLLER, enable=enable) as stack:
        code, rows, text = preflight(stack, tmp_path)
    assert code == 1, text
    only_fail(rows, item, value)


@pytest.mark.slow
def test_the_sign_test_fails_an_imu_mounted_upside_down(tmp_path):
    with bench(tmp_path / 'stack', plant={'imu_mount_rpy_deg': '[180.0, 0.0, 0.0]'},
               controller=CONTROLLER) as stack:
        code, rows, text = preflight(stack, tmp_path, '--interactive',
                                     answers=lambda line: tip_as_asked(stack, line))
    assert code == 1, text
    assert rows['sign test: nose down']['verdict'] == 'FAIL', text
    assert rows['sign test: left side down']['verdict'] == 'FAIL', text
    assert 'wrong sign' in rows['sign test: nose down']['value']


def test_a_stream_s_rate_is_its_sensor_s_not_what_a_loaded_loopback_dropped():
    stamps = [k * 4_000_000 for k in range(1000)]
    dropped = [s for k, s in enumerate(stamps) if k % 10 != 3]  # every tenth lost here
    assert checks.stream_rate_hz(dropped) == pytest.approx(250.0)
    assert checks.stream_rate_hz(stamps[::2]) == pytest.approx(125.0)  # a slow IMU
    assert math.isnan(checks.stream_rate_hz([5, 5]))
