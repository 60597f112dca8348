"""The fan-loss test and the emergency descent's allocation, without ROS."""
import math

import pytest

from jethr2_control.allocation import without_fan
from jethr2_control.config import ControllerConfig
from jethr2_control.fan_loss import FanLossDetector
from jethr2_control.model import fan_torques
from jethr2_control.supervisor import Action, Phase, Supervisor
from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY

PERIOD_NS = 4_000_000
MASS = 17.0


@pytest.fixture
def torques(robot_model, postures):
    return fan_torques(robot_model, postures['P0'].joint_positions)


def detector(torques, turn=0.1):
    return FanLossDetector(torques, 0.84, 0.02, 0.02, 0.08, turn)


def fly(detect, seconds, lift_share, rates=lambda t: (0.0, 0.0), start_s=0.0):
    """Hover samples: the fans commanded the weight, the IMU reading lift_share(t) of it."""
    found = None
    for k in range(round(seconds / (PERIOD_NS * 1e-9))):
        t = start_s + k * PERIOD_NS * 1e-9
        found = detect.update(round(t * 1e9), MASS * GRAVITY, MASS * GRAVITY * lift_share(t),
                              1.0, rates(t), PERIOD_NS * 1e-9)
        if found:
            return found, t
    return found, None


def test_each_fan_s_missing_torque_turns_the_body_its_own_way(torques):
    # a waist fan's lift is a pitch torque, a foot fan's a roll torque, each opposite its twin
    assert torques[contract.WAIST_FRONT_FAN][1] < 0 < torques[contract.WAIST_REAR_FAN][1]
    assert torques[contract.RIGHT_FOOT_FAN][0] < 0 < torques[contract.LEFT_FOOT_FAN][0]
    for fan, (roll, pitch) in torques.items():
        turn = (-roll * 3.0, -pitch * 3.0)  # the body starts to turn against the lost torque
        detect = detector(torques)
        assert fly(detect, 0.3, lambda t: 1.0)[0] is None
        lost, at = fly(detect, 0.3, lambda t: 0.75, lambda t, turn=turn: (turn[0] * t,
                                                                          turn[1] * t), 0.3)
        assert lost == fan and at - 0.3 < 0.1  # found within 100 ms


def test_a_fan_15_percent_weak_or_a_lift_short_without_a_turn_is_no_fan_lost(torques):
    detect = detector(torques)
    assert fly(detect, 1.0, lambda t: 1.0 - 0.15 / 4)[0] is None
    assert fly(detect, 1.0, lambda t: 0.75)[0] is None  # short, but nothing turns
    assert detect.ratio < 0.8


def test_a_lost_fan_is_off_and_a_lost_foot_fan_takes_the_other_with_it():
    thrusts = {fan: 40.0 for fan in contract.FAN_NAMES}
    assert without_fan(thrusts, '') == thrusts
    assert without_fan(thrusts, contract.WAIST_REAR_FAN) == {**thrusts, contract.WAIST_REAR_FAN: 0.0}
    assert without_fan(thrusts, contract.LEFT_FOOT_FAN) == {
        **thrusts, contract.LEFT_FOOT_FAN: 0.0, contract.RIGHT_FOOT_FAN: 0.0}


def test_a_fan_lost_in_the_air_starts_the_emergency_descent_once():
    s = Supervisor(ControllerConfig(joint_states_timeout_s=0.0))
    s.accepted(0)
    s.arm(True, lambda: None)
    s.set_phase(Phase.HOVER, 'hovering')
    s.check_fan(contract.LEFT_FOOT_FAN, 5)
    assert s.phase == Phase.HOVER  # not airborne: nothing to descend from
    s.status.airborne = True
    s.check_fan(None, 6)
    assert s.phase == Phase.HOVER
    s.check_fan(contract.LEFT_FOOT_FAN, 7)
    assert (s.phase, s.status.lost_fan, s.status.failsafe_action) == (
        Phase.LANDING, contract.LEFT_FOOT_FAN, Action.EMERGENCY_DESCENT.value)
    assert s.status.reason == 'failsafe: left_foot_fan lost: emergency descent'
    s.check_fan(contract.WAIST_REAR_FAN, 8)
    assert s.status.lost_fan == contract.LEFT_FOOT_FAN and s.status.counters['failsafes'] == 1
    assert math.isfinite(s.status.fault_stamp_ns) and s.status.fault_trigger == 'fan_lost'
