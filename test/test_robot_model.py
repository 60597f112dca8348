"""The URDF as built, and the takeoff postures of Table 3, read two ways: our own
forward kinematics and PyBullet's."""
import math

import numpy as np
import pybullet
import pytest
import yaml

from jethr2_msgs_py import contract, resources
from jethr2_msgs_py.robot_model import DEFAULT_POSTURE, PAPER_POSTURES, POSTURES, load_postures

TOLERANCE_MM = 10.0


def table3(name):
    data = yaml.safe_load(resources.config_path('postures.yaml').read_text())
    return data['postures'][name]['table3']


@pytest.mark.parametrize('name', PAPER_POSTURES)
def test_posture_reproduces_table3(name, robot_model, postures):
    joints = postures[name].joint_positions
    expected = table3(name)
    com = robot_model.center_of_mass(joints) * 1000
    fan = robot_model.position('left_foot_fan', joints) * 1000
    assert abs(com[0] - expected['com_mm'][0]) <= TOLERANCE_MM
    assert abs(com[2] - expected['com_mm'][1]) <= TOLERANCE_MM
    assert abs(fan[0] - expected['foot_fan_mm'][0]) <= TOLERANCE_MM
    assert abs(fan[2] - expected['foot_fan_mm'][1]) <= TOLERANCE_MM
    # feet flat: the fan thrust points along base_link +z
    axis = robot_model.link_transform('right_foot_fan', joints)[:3, 2]
    assert np.allclose(axis, [0, 0, 1], atol=1e-4)  # postures are given to 0.001 deg


@pytest.mark.parametrize('name', POSTURES)
def test_pybullet_reads_the_same_centre_of_mass(name, robot_model, postures):
    joints = postures[name].joint_positions
    client = pybullet.connect(pybullet.DIRECT)
    try:
        robot = pybullet.loadURDF(str(resources.urdf_path()), physicsClientId=client,
                                  flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        index = {}
        for i in range(pybullet.getNumJoints(robot, physicsClientId=client)):
            info = pybullet.getJointInfo(robot, i, physicsClientId=client)
            index[info[1].decode()] = i
        for joint, angle in joints.items():
            pybullet.resetJointState(robot, index[joint], angle, physicsClientId=client)
        # the base's PyBullet frame is its inertial frame, which sits at base_link + offset
        base_com, _ = pybullet.getBasePositionAndOrientation(robot, physicsClientId=client)
        inertial_offset = pybullet.getDynamicsInfo(robot, -1, physicsClientId=client)[3]
        origin = np.array(base_com) - np.array(inertial_offset)
        total = pybullet.getDynamicsInfo(robot, -1, physicsClientId=client)[0] * np.array(base_com)
        mass = pybullet.getDynamicsInfo(robot, -1, physicsClientId=client)[0]
        for i in index.values():
            m = pybullet.getDynamicsInfo(robot, i, physicsClientId=client)[0]
            total += m * np.array(pybullet.getLinkState(robot, i, physicsClientId=client)[0])
            mass += m
    finally:
        pybullet.disconnect(client)
    assert mass == pytest.approx(17.0, abs=0.01)
    assert np.allclose(total / mass - origin, robot_model.center_of_mass(joints), atol=1e-4)


def test_robot_as_built(robot_model):
    assert robot_model.total_mass == pytest.approx(17.0, abs=0.01)
    assert set(contract.JOINT_NAMES) == {
        name for name, j in robot_model.joints.items() if j.kind == 'revolute'}
    deg = math.radians
    for leg in contract.LEGS:
        assert robot_model.limits(f'{leg}_hip_roll') == pytest.approx((0, deg(90)), abs=1e-4)
        assert robot_model.limits(f'{leg}_hip_yaw') == pytest.approx((0, deg(135)), abs=1e-4)
        assert robot_model.limits(f'{leg}_hip_pitch') == pytest.approx((-deg(90), deg(90)), abs=1e-4)
        assert robot_model.limits(f'{leg}_knee') == pytest.approx((-deg(110), deg(110)), abs=1e-4)
        for joint in ('hip_roll', 'hip_yaw', 'hip_pitch', 'knee'):
            assert robot_model.joints[f'{leg}_{joint}'].effort == 30.0
        ankle = robot_model.joints[f'{leg}_ankle_pitch']
        assert ankle.effort == pytest.approx(18 * 50 / 28, abs=0.01)
        assert ankle.velocity == pytest.approx(245 * 2 * math.pi / 60 * 28 / 50, abs=0.01)
    # the left foot is at +y (REP-103), the waist fans are centred on base_link
    joints = {}
    assert robot_model.position('left_foot_fan', joints)[1] > 0
    front = robot_model.position(contract.WAIST_FRONT_FAN, joints)
    rear = robot_model.position(contract.WAIST_REAR_FAN, joints)
    assert np.allclose(front + rear, 0) and front[0] > 0


@pytest.mark.parametrize('name', POSTURES)
def test_ankle_reaches_the_posture_s_foot_range(name, robot_model, postures):
    posture = postures[name]
    leg_sum = sum(posture.joint_positions[f'left_{j}'] for j in ('hip_pitch', 'knee'))
    low, high = robot_model.limits('left_ankle_pitch')
    foot_low, foot_high = posture.foot_pitch_range
    assert leg_sum + low <= foot_low + 1e-6 and leg_sum + high >= foot_high - 1e-6


def thrust_centre_behind_com_mm(robot_model, joints):
    """How far the CoM sits ahead of where four equal fans on flat feet push [mm]."""
    fans = [robot_model.position(fan, joints)[0] for fan in contract.FAN_NAMES]
    return 1000 * (robot_model.center_of_mass(joints)[0] - np.mean(fans))


def test_the_balanced_posture_stands_over_its_feet_and_needs_no_trim(robot_model, postures):
    """P0: four equal fans push through the model's CoM, and the CoM stands over the
    soles; the paper's crouched postures put it 14-17 mm ahead of that push."""
    joints = postures['P0'].joint_positions
    assert abs(thrust_centre_behind_com_mm(robot_model, joints)) < 1.0
    com = robot_model.center_of_mass(joints)
    for leg in contract.LEGS:
        sole = robot_model.position(f'{leg}_foot', joints)
        assert abs(com[0] - sole[0]) < 0.005
        assert np.allclose(robot_model.link_transform(f'{leg}_foot', joints)[:3, 2], [0, 0, 1])
    for name in PAPER_POSTURES:
        ahead = thrust_centre_behind_com_mm(robot_model, postures[name].joint_positions)
        assert 14.0 < ahead < 17.5
    assert load_postures(resources.config_path('postures.yaml'))[1] == DEFAULT_POSTURE == 'P0'


def test_standing_straight_the_robot_is_830_mm_tall_with_480_mm_legs(robot_model):
    straight = {}
    sole = robot_model.position('left_foot', straight)[2] - 0.13  # foot box bottom
    waist_top = 0.03 + 0.12 / 2  # base_link collision box top
    assert waist_top - sole == pytest.approx(0.83, abs=0.015)
    leg = robot_model.position('left_thigh', straight) - robot_model.position('left_foot', straight)
    assert np.linalg.norm(leg) == pytest.approx(0.48, abs=1e-6)
