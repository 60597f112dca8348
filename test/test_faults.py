"""Faults injected into the plant (jethr2_sim.faults): their text, their times, what each
does to the thrust, the sensors and the joints; and the supervisor's landing on a lost
rangefinder."""
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from jethr2_control.config import ControllerConfig
from jethr2_control.supervisor import FAILSAFES, Action, Phase, Supervisor, Trigger
from jethr2_msgs_py import contract
from jethr2_msgs_py.samples import ImuSample
from jethr2_sim.faults import KINDS, Fault, FaultSchedule, parse_fault
from test_supervisor import Range

S = 1_000_000_000
SAMPLE = ImuSample(0, (0.0, 0.0, 0.0, 1.0), (0.01, 0.02, 0.03), (0.0, 0.0, 9.81))
THRUSTS = {fan: 40.0 for fan in contract.FAN_NAMES}


def started(*texts, liftoff_ns=10 * S):
    schedule = FaultSchedule([parse_fault(t) for t in texts], seed=1)
    schedule.mark('takeoff', 0)
    schedule.mark('liftoff', liftoff_ns)
    return schedule


@pytest.mark.parametrize('text, problem', [
    ('fan_gone:left_foot_fan,at=1', 'unknown fault kind'),
    ('fan_out,at=1', 'needs a target'),
    ('fan_out:left_fan,at=1', "not 'left_fan'"),
    ('imu_silent:imu,at=1', 'takes no target'),
    ('imu_silent,at=1,after=landing', 'after= is one of'),
    ('imu_silent,at=-1', 'at= must be'),
    ('imu_silent,at=1,for=x', 'take numbers'),
    ('imu_silent,at=1,when=2', 'is not one of'),
    ('fan_weak:waist_rear_fan,at=1,size=1.5', 'out of range'),
])
def test_a_fault_that_means_nothing_is_an_error_that_names_it(text, problem):
    with pytest.raises(ValueError, match=problem):
        parse_fault(text)


def test_a_fault_without_a_time_cannot_be_flown():
    assert parse_fault('range_silent').at_s is None  # a campaign draws it
    with pytest.raises(ValueError, match='no at= time'):
        FaultSchedule([parse_fault('range_silent')])


@given(st.sampled_from(sorted(KINDS)), st.floats(0, 100), st.floats(0, 10))
def test_a_fault_reads_back_from_its_text(kind, at, duration):
    targets = KINDS[kind][0]
    fault = Fault(kind, targets[0] if targets else '', at, 'takeoff', duration)
    assert parse_fault(fault.text) == fault


def test_a_fault_acts_from_its_time_after_its_reference_for_its_duration():
    schedule = started('fan_out:left_foot_fan,at=2,for=0.5')
    assert schedule.fan_thrusts(THRUSTS, 11 * S)[contract.LEFT_FOOT_FAN] == 40.0
    assert schedule.fan_thrusts(THRUSTS, 12 * S)[contract.LEFT_FOOT_FAN] == 0.0
    assert schedule.fan_thrusts(THRUSTS, 12 * S)[contract.RIGHT_FOOT_FAN] == 40.0
    assert schedule.fan_thrusts(THRUSTS, 12 * S + S // 2)[contract.LEFT_FOOT_FAN] == 40.0
    assert schedule.first_onset_ns() == 12 * S
    never = FaultSchedule([parse_fault('fan_out:left_foot_fan,at=0')])
    assert never.fan_thrusts(THRUSTS, 99 * S) == THRUSTS  # no liftoff: no reference yet


def test_weak_and_stuck_fans():
    schedule = started('fan_weak:waist_rear_fan,at=0', 'fan_stuck:waist_front_fan,at=1')
    assert schedule.fan_thrusts(THRUSTS, 10 * S)[contract.WAIST_REAR_FAN] == pytest.approx(34.0)
    assert schedule.fan_thrusts({**THRUSTS, contract.WAIST_FRONT_FAN: 30.0}, 11 * S)[
        contract.WAIST_FRONT_FAN] == 30.0
    assert schedule.fan_thrusts({**THRUSTS, contract.WAIST_FRONT_FAN: 10.0}, 12 * S)[
        contract.WAIST_FRONT_FAN] == 30.0  # it holds what it had


def test_the_imu_faults():
    assert started('imu_silent,at=0').imu(SAMPLE, 10 * S) is None
    frozen = started('imu_frozen,at=0')
    first = frozen.imu(SAMPLE, 10 * S)
    later = frozen.imu(ImuSample(5, SAMPLE.orientation, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)),
                       11 * S)
    assert later.angular_velocity == first.angular_velocity and later.stamp_ns == 5
    garbage = started('imu_garbage,at=0').imu(SAMPLE, 10 * S)
    assert not all(math.isfinite(v) for v in (*garbage.angular_velocity,
                                              *garbage.linear_acceleration))
    biased = started('imu_bias_step,at=0,size=0.1').imu(SAMPLE, 10 * S)
    assert biased.angular_velocity == pytest.approx((0.11, 0.12, 0.13))


def test_the_rangefinder_faults():
    assert started('range_silent,at=0').range(1.0, 10 * S) is None
    stuck = started('range_stuck,at=0')
    assert stuck.range(0.8, 10 * S) == stuck.range(1.5, 11 * S) == 0.8
    wild = started('range_outliers,at=0,size=1')
    readings = [wild.range(1.0, 10 * S) for _ in range(50)]
    assert all(contract.RANGE_MIN_M <= r <= contract.RANGE_MAX_M for r in readings)
    assert len(set(readings)) > 40


def test_the_joint_and_can_faults():
    schedule = started('ankle_idle:left_ankle_pitch,at=0', 'joint_stuck:right_knee,at=1')
    assert schedule.limp_joints(10 * S) == {'left_ankle_pitch'}
    assert schedule.held_joints(10 * S, contract.JOINT_NAMES) == set()
    assert schedule.held_joints(11 * S, contract.JOINT_NAMES) == {'right_knee'}
    can = started('can_silent,at=0')
    assert can.held_joints(10 * S, contract.JOINT_NAMES) == set(contract.JOINT_NAMES)
    assert not can.joint_states_flow(10 * S) and can.joint_states_flow(9 * S)


def test_a_lost_rangefinder_lands_on_the_imu_and_is_not_judged_again():
    assert FAILSAFES[Trigger.RANGE_LOST].action == Action.LAND
    supervisor = Supervisor(ControllerConfig(mission='hover'))
    supervisor.set_phase(Phase.HOVER, 'hovering')
    supervisor.status.airborne = True
    supervisor.check_range(Range(False), 5 * S)
    assert supervisor.phase == Phase.HOVER
    supervisor.check_range(Range(True), 6 * S)
    assert supervisor.phase == Phase.LANDING and 'landing' in supervisor.status.reason
    assert (supervisor.status.failsafe_action, supervisor.status.failsafe_stamp_ns) == ('land', 6 * S)
    supervisor.check_range(Range(True), 7 * S)  # still lost: the landing goes on
    assert supervisor.phase == Phase.LANDING and supervisor.status.counters['failsafes'] == 1
    supervisor.check_attitude(1.0, 0.0, 8 * S)
    supervisor.check_attitude(1.0, 0.0, 9 * S)  # beyond the attitude limit: the cut still acts
    assert supervisor.phase == Phase.FAILSAFE and supervisor.status.failsafe_action == 'cut'
