"""Control allocation on its own: the laws' collective, roll difference and pitch trim to four
fan thrusts, with the priorities the flights rely on, over the whole input range."""
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from jethr2_control.allocation import (
    ankle_targets,
    collective_saturation,
    fan_thrusts,
    feet_limited,
    feet_within_reach,
)
from jethr2_control.attitude import FootPitch
from jethr2_msgs_py import contract
from jethr2_msgs_py.robot_model import foot_pitch

TOP = 50.0
FRONT, REAR = contract.WAIST_FRONT_FAN, contract.WAIST_REAR_FAN
LEFT, RIGHT = contract.LEFT_FOOT_FAN, contract.RIGHT_FOOT_FAN
thrust = st.floats(-10.0, 120.0)
difference = st.floats(-30.0, 30.0)


def differences(t):
    return (t[LEFT] - t[RIGHT]) / 2, (t[FRONT] - t[REAR]) / 2


@given(thrust, difference, difference, st.floats(1.0, 100.0))
def test_property_every_fan_within_its_range_and_the_order_fixed(collective, roll, trim, top):
    thrusts = fan_thrusts(collective, roll, trim, top)
    assert tuple(thrusts) == contract.FAN_NAMES
    if collective <= 0.0:
        assert set(thrusts.values()) == {collective}  # a difference never starts a fan
    else:
        assert all(0.0 <= t <= top for t in thrusts.values())


@given(st.floats(5.0, 40.0), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_property_with_room_the_differences_and_the_lift_are_given_exactly(collective, roll, trim):
    thrusts = fan_thrusts(collective, roll, trim, TOP)
    assert differences(thrusts) == (pytest.approx(roll), pytest.approx(trim))
    assert sum(thrusts.values()) == pytest.approx(4 * collective)


@given(st.floats(30.0, 60.0), st.floats(-12.0, 12.0), st.floats(-12.0, 12.0))
def test_property_attitude_before_altitude_at_the_top(collective, roll, trim):
    """Near the top the differences keep their room: the collective gives way."""
    thrusts = fan_thrusts(collective, roll, trim, TOP)
    assert differences(thrusts) == (pytest.approx(roll), pytest.approx(trim))
    assert sum(thrusts.values()) <= 4 * collective + 1e-9


def test_what_one_pair_cannot_carry_the_other_takes_while_it_has_room():
    thrusts = fan_thrusts(48.0, -8.0, 0.0, TOP)
    assert (thrusts[LEFT], thrusts[RIGHT]) == (pytest.approx(34.0), pytest.approx(50.0))
    assert thrusts[FRONT] == thrusts[REAR] == pytest.approx(50.0)
    assert fan_thrusts(48.0, -2.0, 0.0, TOP) == {FRONT: 48.0, REAR: 48.0, LEFT: 46.0, RIGHT: 50.0}


@given(thrust, difference, difference)
def test_property_the_height_loop_is_told_where_the_differences_keep_room(per_fan, roll, trim):
    headroom = (abs(roll) + abs(trim)) / 2
    saturated = collective_saturation(per_fan, roll, trim, TOP)
    assert saturated == int(per_fan >= TOP - headroom) - int(per_fan <= headroom)
    assert collective_saturation(25.0, 1.0, 1.0, TOP) == 0


@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(0.0, math.pi / 2))
def test_property_the_feet_stay_within_their_reach(left, right, reach):
    feet = feet_within_reach(FootPitch(left, right, 0.0, 0.0), reach)
    assert all(-reach <= f <= reach for f in feet)
    assert feet == (left, right) or max(abs(left), abs(right)) > reach


def test_ankle_targets_pitch_each_foot_as_asked_within_the_ankle_limits(postures, robot_model):
    posture = postures['P0'].joint_positions
    limits = {f'{leg}_ankle_pitch': robot_model.limits(f'{leg}_ankle_pitch') for leg in contract.LEGS}
    joints = ankle_targets(posture, (0.2, -0.1), limits)
    assert [foot_pitch(joints, leg) for leg in contract.LEGS] == [pytest.approx(0.2), pytest.approx(-0.1)]
    assert {n: v for n, v in joints.items() if 'ankle' not in n} == {
        n: v for n, v in posture.items() if 'ankle' not in n}
    assert feet_limited(joints, (0.2, -0.1)) == (False, False)
    far = ankle_targets(posture, (3.0, 0.0), limits)
    assert far['left_ankle_pitch'] == limits['left_ankle_pitch'][1]
    assert feet_limited(far, (3.0, 0.0)) == (True, False)
    assert feet_limited(far, None) == (False, False)
    reach = foot_pitch(far, 'left')  # as far as the ankle goes: a little more is cut too
    assert feet_limited(ankle_targets(posture, (reach + 0.1, 0.0), limits), (reach + 0.1, 0.0)) == (
        True, False)


def test_the_differences_act_from_the_first_newton_and_a_fan_goes_down_to_zero():
    thrusts = fan_thrusts(0.5, 0.2, 0.1, TOP)
    assert differences(thrusts) == (pytest.approx(0.2), pytest.approx(0.1))
    low = fan_thrusts(2.0, -3.0, 0.0, TOP)
    assert low[LEFT] == 0.0 and low[RIGHT] == pytest.approx(5.0)


def test_the_collective_at_the_edge_of_the_room_is_saturated():
    assert collective_saturation(TOP - 2.0, 2.0, 2.0, TOP) == 1  # exactly at the headroom
    assert collective_saturation(2.0, 2.0, 2.0, TOP) == -1
