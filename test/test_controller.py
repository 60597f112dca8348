"""TvcController without ROS: interlocks, the control law's signs, and every failsafe."""
import math

import pytest

from jethr2_control.controller import TvcController
from jethr2_control.robot_model import foot_pitch
from jethr2_control.takeoff import GRAVITY, GroundClearance, LiftoffDetector, Phase, ThrustProfile
from jethr2_msgs_py import contract
from jethr2_msgs_py.samples import ImuSample
from jethr2_msgs_py.rotations import quaternion_from_euler

PERIOD_NS = 4_000_000


def sample(k, roll=0.0, pitch=0.0, yaw=0.0, rates=(0.0, 0.0, 0.0), accel_z=GRAVITY):
    return ImuSample(stamp_ns=k * PERIOD_NS,
                     orientation=tuple(quaternion_from_euler(roll, pitch, yaw)),
                     angular_velocity=rates, linear_acceleration=(0.0, 0.0, accel_z))


@pytest.fixture
def make(postures, robot_model):
    def make(**config):
        return TvcController({'joint_states_timeout_s': 0.0, **config}, postures, robot_model)
    return make


def armed(controller, k=0):
    controller.update(sample(k), k * PERIOD_NS)
    assert controller.arm(True, k * PERIOD_NS) == (True, 'armed')
    return controller


def airborne(controller, k0=1, **attitude):
    """Take off and climb until the feet may vector fully; returns the next sample index."""
    controller.takeoff()
    k = k0
    while k < k0 + 200:
        controller.update(sample(k, accel_z=GRAVITY + 3.0, **attitude), k * PERIOD_NS)
        k += 1
    assert controller.status.airborne
    return k


def feet(commands):
    return [foot_pitch(commands.joint_positions, leg) for leg in contract.LEGS]


def test_arming_interlocks(make):
    controller = make(joint_states_timeout_s=0.5)
    assert controller.arm(True, 0) == (False, 'no IMU sample received yet')
    controller.update(sample(0), 0)
    ok, message = controller.arm(True, 0)
    assert not ok and 'joint_states' in message
    controller.joint_states_received(0)
    assert controller.arm(True, 0)[0]
    controller.arm(False, 0)
    ok, message = controller.arm(True, 10 * PERIOD_NS)  # the IMU went quiet
    assert not ok and 'stale' in message
    tilted = make()
    tilted.update(sample(0, roll=math.radians(60)), 0)
    assert tilted.arm(True, 0) == (False, 'attitude beyond 45.0 deg')


def test_thrust_stays_zero_without_arm_and_takeoff(make):
    controller = make()
    for k in range(20):
        assert set(controller.update(sample(k), k * PERIOD_NS).fan_thrusts_n.values()) == {0.0}
    assert controller.takeoff()[0] is False
    armed(controller, 20)
    assert set(controller.update(sample(21), 21 * PERIOD_NS).fan_thrusts_n.values()) == {0.0}


def test_thrust_profile_ramps_to_takeoff_thrust(make):
    controller = armed(make(takeoff_thrust_n=40.0, thrust_ramp_time_s=0.4))
    controller.takeoff()
    half = controller.update(sample(50), 50 * PERIOD_NS)  # 0.2 s after takeoff
    assert half.fan_thrusts_n == {name: pytest.approx(20.0) for name in contract.FAN_NAMES}
    later = controller.update(sample(200), 200 * PERIOD_NS)
    assert list(later.fan_thrusts_n.values()) == pytest.approx([40.0] * 4)
    assert ThrustProfile(40.0, 0.0).thrust(0.001) == 40.0 and ThrustProfile(40, 1).thrust(-1) == 0


def test_feet_stay_flat_until_airborne(make, postures):
    controller = armed(make())
    controller.takeoff()
    # on the ground the IMU reads g, whatever the attitude error
    commands = controller.update(sample(5, pitch=math.radians(3)), 5 * PERIOD_NS)
    assert feet(commands) == pytest.approx([0.0, 0.0], abs=1e-4)
    assert not controller.status.airborne


def test_pitch_error_tilts_both_feet_forward(make):
    controller = armed(make())
    k = airborne(controller)
    nose_down = controller.update(sample(k, pitch=math.radians(2)), k * PERIOD_NS)
    left, right = feet(nose_down)
    # + pitch (nose down) is corrected by +foot pitch: thrust forward, below the CoM
    assert left > 0 and right > 0 and left == pytest.approx(right, abs=1e-3)
    assert left == pytest.approx(5.0 * math.radians(2), abs=1e-3)


def test_yaw_error_splits_the_feet(make):
    controller = armed(make())
    k = airborne(controller)
    turned = controller.update(sample(k, yaw=math.radians(4)), k * PERIOD_NS)
    left, right = feet(turned)
    # + yaw (counter-clockwise) is corrected by the left foot ahead of the right
    assert left - right == pytest.approx(2 * 1.5 * math.radians(4), abs=1e-3)


@pytest.mark.parametrize('condition, pitch_on, yaw_on', [
    ('pitch_only', True, False), ('off', False, False)])
def test_conditions_switch_the_loops_off(make, condition, pitch_on, yaw_on):
    controller = armed(make(enable_pitch_control=pitch_on, enable_yaw_control=yaw_on))
    k = airborne(controller)
    left, right = feet(controller.update(
        sample(k, pitch=math.radians(3), yaw=math.radians(5)), k * PERIOD_NS))
    assert left == pytest.approx(right, abs=1e-4)
    assert (abs(left) > 0.01) == pitch_on


def test_foot_angles_stay_within_posture_range_and_limits(make, robot_model, postures):
    controller = armed(make(max_common_foot_pitch_deg=90.0))
    k = airborne(controller)
    commands = controller.update(sample(k, pitch=math.radians(40)), k * PERIOD_NS)
    low, high = postures['P1'].foot_pitch_range
    for leg, pitch in zip(contract.LEGS, feet(commands)):
        assert low - 1e-9 <= pitch <= high + 1e-9
        lower, upper = robot_model.limits(f'{leg}_ankle_pitch')
        assert lower <= commands.joint_positions[f'{leg}_ankle_pitch'] <= upper


def test_ground_clearance_limits_the_first_moments():
    clearance = GroundClearance(0.11)
    assert clearance.max_foot_pitch() == 0.0
    for _ in range(100):  # 0.4 s at 1 m/s^2 of climb: h = 0.08 m
        reach = clearance.update(GRAVITY + 1.0, 0.004)
    assert reach == pytest.approx(math.asin(0.08 / 0.11), abs=0.02)


def test_liftoff_needs_consecutive_samples():
    detector = LiftoffDetector(0.3, 3)
    assert not detector.update(GRAVITY + 1) and not detector.update(GRAVITY + 1)
    assert not detector.update(GRAVITY)  # a dip restarts the count
    assert [detector.update(GRAVITY + 1) for _ in range(3)] == [False, False, True]


def test_imu_silence_ramps_thrust_down_then_disarms(make):
    controller = armed(make(failsafe_ramp_n_per_s=100.0))
    last = airborne(controller) - 1
    thrust = controller.thrust_n
    assert thrust > 40.0
    now = last * PERIOD_NS
    assert controller.check_watchdog(now + 3 * PERIOD_NS) is None  # 3 periods: not yet
    first = controller.check_watchdog(now + 4 * PERIOD_NS)
    assert controller.status.phase == Phase.FAILSAFE and 'no IMU sample' in controller.status.reason
    assert first.fan_thrusts_n[contract.LEFT_FOOT_FAN] == pytest.approx(thrust)
    held_feet = feet(first)
    after = controller.check_watchdog(now + 4 * PERIOD_NS + 100_000_000)  # 0.1 s later
    assert list(after.fan_thrusts_n.values()) == pytest.approx([thrust - 10.0] * 4)
    assert feet(after) == pytest.approx(held_feet)
    controller.check_watchdog(now + 2_000_000_000)
    assert controller.status.phase == Phase.DISARMED and controller.thrust_n == 0.0


def test_attitude_beyond_limit_triggers_failsafe(make):
    controller = armed(make(attitude_limit_deg=30.0, attitude_limit_time_s=0.1))
    k = airborne(controller)
    for i in range(30):  # 0.12 s beyond the limit
        controller.update(sample(k + i, roll=math.radians(35)), (k + i) * PERIOD_NS)
    assert controller.status.phase == Phase.FAILSAFE
    assert 'attitude' in controller.status.reason
    before = controller.thrust_n
    controller.update(sample(k + 40), (k + 40) * PERIOD_NS)
    assert controller.thrust_n < before


def test_emergency_stop_cuts_thrust_and_latches(make):
    controller = armed(make())
    k = airborne(controller)
    controller.set_emergency_stop(True)
    assert controller.thrust_n == 0.0
    commands = controller.update(sample(k), k * PERIOD_NS)
    assert set(commands.fan_thrusts_n.values()) == {0.0}
    assert controller.status.phase == Phase.EMERGENCY_STOP
    assert controller.arm(True, k * PERIOD_NS)[0] is False
    controller.set_emergency_stop(False)
    assert controller.status.phase == Phase.EMERGENCY_STOP  # released, still latched
    assert controller.takeoff()[0] is False
    assert controller.arm(True, k * PERIOD_NS) == (True, 'armed')


def test_land_ramps_down_to_armed(make):
    controller = armed(make(landing_ramp_n_per_s=100.0))
    k = airborne(controller)
    assert controller.land()[0]
    for i in range(200):
        controller.update(sample(k + i), (k + i) * PERIOD_NS)
    assert controller.status.phase == Phase.ARMED and controller.thrust_n == 0.0


def test_bad_samples_are_dropped_and_repeats_answered_alike(make):
    controller = armed(make())
    assert controller.update(sample(1, rates=(math.nan, 0, 0)), PERIOD_NS) is None
    zero_quaternion = ImuSample(2 * PERIOD_NS, (0, 0, 0, 0), (0, 0, 0), (0, 0, GRAVITY))
    assert controller.update(zero_quaternion, 2 * PERIOD_NS) is None
    assert controller.status.counters['imu_rejected'] == 2
    first = controller.update(sample(3), 3 * PERIOD_NS)
    assert controller.update(sample(3), 3 * PERIOD_NS) is first
    assert controller.update(sample(2), 4 * PERIOD_NS) is None  # older than the last


def test_out_of_range_configuration_is_refused(make):
    with pytest.raises(ValueError, match='takeoff_thrust_n'):
        make(takeoff_thrust_n=80.0)
    with pytest.raises(ValueError, match='posture'):
        make(posture='P9')
