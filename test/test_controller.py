"""TvcController without ROS: interlocks, the control law's signs, and every failsafe."""
import math

import pytest

from jethr2_control.attitude import LowPass, Pid, TvcAttitudeLaw, euler_rates
from jethr2_control.controller import Commands, TvcController
from jethr2_control.supervisor import Phase, Refusal, Refused
from jethr2_control.takeoff import GroundClearance, LiftoffDetector, ThrustProfile
from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY
from jethr2_msgs_py.robot_model import PAPER_POSTURE, foot_pitch
from jethr2_msgs_py.rotations import euler_from_quaternion, quaternion_from_euler
from jethr2_msgs_py.samples import ImuSample
from jethr2_trials.paper_experiment import PAPER_CONTROLLER

PERIOD_NS = 4_000_000
INVALID = Refusal.INVALID


def refused(result):
    """The kind of refusal, or None for Commands."""
    return result.kind if isinstance(result, Refused) else None


def sample(k, roll=0.0, pitch=0.0, yaw=0.0, rates=(0.0, 0.0, 0.0), accel_z=GRAVITY):
    """Sample k, with a live IMU's least noise: values that never move are a frozen IMU."""
    return ImuSample(stamp_ns=k * PERIOD_NS,
                     orientation=tuple(quaternion_from_euler(roll, pitch, yaw)),
                     angular_velocity=rates,
                     linear_acceleration=(0.0, 0.0, accel_z + 1e-6 * (k % 3)))


# The paper's mission and law, whose numbers these tests know; the hover mission has its own.
PAPER = {'mission': 'paper', **PAPER_CONTROLLER}


@pytest.fixture
def make(postures, robot_model):
    def make(**config):
        return TvcController.with_overrides({'joint_states_timeout_s': 0.0, **PAPER, **config}, postures,
                             robot_model)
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


@pytest.mark.parametrize('axis', ['roll', 'pitch'])
def test_a_robot_not_standing_upright_does_not_arm_nor_take_off(make, axis):
    """Leaning on a slope or a stand, its standing calibrations do not hold and it tips or
    slides as its weight comes off its feet; lying after a fall, its ankle efforts show no
    CoM (which the diagnostics would otherwise weigh as one)."""
    leaning = make()
    leaning.update(sample(0, **{axis: math.radians(-12.0)}), 0)
    ok, message = leaning.arm(True, 0)
    assert not ok and message.startswith('not standing upright') and '-12.0 deg' in message
    assert 'max_standing_tilt_deg 10' in message
    assert leaning.status.phase == Phase.DISARMED
    assert make(max_standing_tilt_deg=15.0).arm(True, 0) == (False, 'no IMU sample received yet')
    within = make(max_standing_tilt_deg=15.0)
    within.update(sample(0, **{axis: math.radians(-12.0)}), 0)
    assert within.arm(True, 0) == (True, 'armed')
    pushed = armed(make())  # armed upright, then tipped before the takeoff
    pushed.update(sample(1, **{axis: math.radians(11.0)}), PERIOD_NS)
    ok, message = pushed.takeoff()
    assert not ok and message.startswith('not standing upright')
    assert pushed.status.phase == Phase.ARMED and pushed.supervisor.takeoff_due_ns is None
    assert not any(pushed.update(sample(2, **{axis: math.radians(11.0)}),
                                 2 * PERIOD_NS).fan_thrusts_n.values())
    lying = make()
    lying.update(sample(0, **{axis: math.radians(80.0)}), 0)
    lying.joint_states_received(0, (1.0, 1.0), 0)
    assert lying.standing_com.samples == 1 and lying.com_ahead_of_model_m() is None
    lying.update(sample(1), PERIOD_NS)  # set upright again
    assert lying.com_ahead_of_model_m() is not None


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


def test_an_imu_gap_holds_the_last_commands_and_the_laws_take_over_again(make):
    controller = armed(make())
    k = airborne(controller)
    last = controller.commands
    gap = controller.check_watchdog((k - 1) * PERIOD_NS + 20_000_000)  # 20 ms: a gap
    assert gap.stamp_ns == (k - 1) * PERIOD_NS + 20_000_000
    assert (gap.fan_thrusts_n, gap.joint_positions) == (last.fan_thrusts_n, last.joint_positions)
    assert controller.status.phase == Phase.TAKEOFF and controller.status.fault_trigger == 'imu_gap'
    after = controller.update(sample(k + 5, accel_z=GRAVITY + 3.0), (k + 5) * PERIOD_NS)
    assert isinstance(after, Commands) and not controller.supervisor.riding_through
    assert controller.check_watchdog((k + 6) * PERIOD_NS) is None
    assert controller.status.counters['failsafes'] == 0


def test_imu_silence_beyond_the_ride_through_ramps_thrust_down_then_disarms(make):
    controller = armed(make(failsafe_ramp_n_per_s=100.0))
    last = airborne(controller) - 1
    thrust = controller.thrust_n
    assert thrust > 40.0
    now = last * PERIOD_NS
    assert controller.check_watchdog(now + 3 * PERIOD_NS) is None  # 3 periods: not yet
    ride_ns = round(controller.config.imu_ride_through_s * 1e9)
    held = controller.check_watchdog(now + ride_ns)
    assert controller.status.phase == Phase.TAKEOFF and held.fan_thrusts_n == pytest.approx(
        controller.commands.fan_thrusts_n)  # ridden through
    first = controller.check_watchdog(now + ride_ns + 1)
    assert controller.status.phase == Phase.FAILSAFE and 'no IMU sample' in controller.status.reason
    assert first.fan_thrusts_n[contract.LEFT_FOOT_FAN] == pytest.approx(thrust)
    held_feet = feet(first)
    after = controller.check_watchdog(now + ride_ns + 1 + 100_000_000)  # 0.1 s later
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
    assert refused(controller.update(sample(1, rates=(math.nan, 0, 0)), PERIOD_NS)) is INVALID
    zero_quaternion = ImuSample(2 * PERIOD_NS, (0, 0, 0, 0), (0, 0, 0), (0, 0, GRAVITY))
    assert refused(controller.update(zero_quaternion, 2 * PERIOD_NS)) is INVALID
    assert controller.status.counters['imu_rejected'] == 2
    first = controller.update(sample(3), 3 * PERIOD_NS)
    assert isinstance(first, Commands)
    assert controller.update(sample(3), 3 * PERIOD_NS) is first
    assert refused(controller.update(sample(2), 4 * PERIOD_NS)) is Refusal.OUT_OF_ORDER


def test_out_of_range_configuration_is_refused(make):
    with pytest.raises(ValueError, match='takeoff_thrust_n'):
        make(takeoff_thrust_n=80.0)
    with pytest.raises(ValueError, match='posture'):
        make(posture='P9')


# -- the building blocks, to the last term -------------------------------------------------
def test_low_pass_first_order_exactly():
    assert LowPass(15.0).update(2.0, 0.004) == 2.0  # the first value passes
    for cutoff in (0.5, 1.0, 15.0):
        lp = LowPass(cutoff)
        lp.update(0.0, 0.1)
        alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff * 0.1)
        assert lp.update(1.0, 0.1) == pytest.approx(alpha)
        assert lp.update(1.0, 0.1) == pytest.approx(alpha + alpha * (1.0 - alpha))
        assert lp.update(-1.0, 0.1) == pytest.approx(
            alpha + alpha * (1.0 - alpha) + alpha * (-1.0 - alpha - alpha * (1.0 - alpha)))
    through = LowPass(0.0)
    through.update(1.0, 0.01)
    assert through.update(3.0, 0.01) == 3.0
    lp = LowPass(15.0)
    lp.update(5.0, 0.01)
    lp.reset()
    assert lp.value is None and lp.update(-2.0, 0.01) == -2.0


def test_pid_terms_and_anti_windup_exactly():
    pid = Pid(2.0, 0.5, 0.3, 10.0)
    assert pid.update(0.1, 0.2, 0.01) == pytest.approx(2.0 * 0.1 + 0.5 * 0.001 + 0.3 * 0.2)
    assert pid.update(0.1, -0.2, 0.5) == pytest.approx(2.0 * 0.1 + 0.5 * 0.051 - 0.3 * 0.2)
    assert pid.update(0.1, 0.0, 0.0) == pytest.approx(0.2 + 0.5 * 0.051)  # dt 0: no integral
    windup = Pid(0.0, 2.0, 0.0, 1.0)  # the I term alone, at most 1.0
    for _ in range(50):
        out = windup.update(1.0, 0.0, 0.1)
    assert out == pytest.approx(1.0) and windup.integral == pytest.approx(0.5)
    for _ in range(100):
        out = windup.update(-1.0, 0.0, 0.1)
    assert out == pytest.approx(-1.0)
    windup.reset()
    assert windup.integral == 0.0 and windup.update(0.0, 0.0, 0.1) == 0.0
    assert Pid(1.0, 0.0, 0.0, 1.0).update(0.3, 5.0, 0.1) == pytest.approx(0.3)  # ki 0: P only


def test_attitude_law_allocation_exactly():
    law = TvcAttitudeLaw((2.0, 1.0, 0.5), (1.0, 0.5, 0.25), 0.2, 0.6, 0.3, (-1.0, 1.0))
    foot = law.update(0.1, 0.2, 0.05, -0.4, 0.1)  # no rate filter by default: rates as given
    common = 2.0 * 0.1 + 1.0 * 0.01 + 0.5 * 0.2
    differential = 1.0 * 0.05 + 0.5 * 0.005 + 0.25 * -0.4
    assert (foot.common, foot.differential) == pytest.approx((common, differential))
    assert (foot.left, foot.right) == pytest.approx((common + differential, common - differential))
    foot = law.update(0.1, 0.6, 0.05, 0.0, 0.1)  # the rates change: seen unfiltered
    assert foot.common == pytest.approx(2.0 * 0.1 + 1.0 * 0.02 + 0.5 * 0.6)
    for _ in range(100):  # the I terms saturate at 0.2 each: common at 0.6, then clamped
        foot = law.update(1.0, 0.0, 1.0, 0.0, 0.1)
    assert law.pitch.integral == pytest.approx(0.2) and law.yaw.integral == pytest.approx(0.4)
    assert (foot.common, foot.differential) == pytest.approx((0.6, 0.3))
    assert (foot.left, foot.right) == pytest.approx((0.9, 0.3))
    foot = law.update(10.0, 0.0, -1.0, 0.0, 0.1)
    assert (foot.left, foot.right) == pytest.approx((0.3, 0.9))
    off = law.update(0.1, 0.0, 0.1, 0.0, 0.1, pitch_enabled=False, yaw_enabled=False)
    assert (off.common, off.differential, off.left, off.right) == (0.0, 0.0, 0.0, 0.0)
    law.reset()
    assert law.pitch.integral == 0.0 and law.yaw.integral == 0.0
    wrapped = law.update(0.0, 0.0, 2 * math.pi + 0.01, 0.0, 0.1)  # yaw error wraps
    assert wrapped.differential == pytest.approx(1.0 * 0.01 + 0.5 * 0.001)
    narrow = TvcAttitudeLaw((5.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 1.0, 1.0, (-0.2, 0.5))
    foot = narrow.update(0.2, 0.0, 0.0, 0.0, 0.1)
    assert (foot.common, foot.left, foot.right) == pytest.approx((1.0, 0.5, 0.5))
    foot = narrow.update(-0.2, 0.0, 0.0, 0.0, 0.1)
    assert (foot.left, foot.right) == pytest.approx((-0.2, -0.2))


def test_attitude_law_filters_the_rates_of_the_d_terms():
    law = TvcAttitudeLaw((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), 0.0, 9.0, 9.0, (-9.0, 9.0), 10.0)
    law.update(0.0, 0.0, 0.0, 0.0, 0.01)
    foot = law.update(0.0, 1.0, 0.0, -1.0, 0.01)
    alpha = 1.0 - math.exp(-2.0 * math.pi * 10.0 * 0.01)
    assert (foot.common, foot.differential) == pytest.approx((alpha, -alpha))


def test_euler_rates_exactly():
    roll, pitch, wx, wy, wz = 0.3, 0.2, 9.0, 0.5, -0.4
    got = euler_rates(roll, pitch, (wx, wy, wz))
    sr, cr = math.sin(roll), math.cos(roll)
    assert got == pytest.approx((wx + math.tan(pitch) * (sr * wy + cr * wz),
                                 cr * wy - sr * wz, (sr * wy + cr * wz) / math.cos(pitch)))
    assert euler_rates(0.0, math.pi / 2, (0.0, 0.0, 0.001))[2] == pytest.approx(1.0)  # clamped


def test_thrust_profile_and_detector_edges():
    assert ThrustProfile(40.0, 0.0).thrust(0.0) == 0.0  # not before takeoff, even unramped
    assert ThrustProfile(40.0, 0.0).thrust(1e-6) == 40.0
    assert ThrustProfile(40.0, 0.5).thrust(0.25) == pytest.approx(20.0)
    assert ThrustProfile(40.0, 0.5).thrust(-0.1) == 0.0
    detector = LiftoffDetector(0.3, 2)
    assert not detector.update(GRAVITY + 0.3)  # the margin itself is not beyond it
    assert [detector.update(GRAVITY + 0.31) for _ in range(2)] == [False, True]
    assert GroundClearance(0.0).max_foot_pitch() == math.pi / 2


def test_every_answer_and_reason_of_the_lifecycle(make):
    controller = make()
    assert controller.thrust_n == 0.0 and controller.emergency_stop is False
    assert (controller.status.phase, controller.status.reason) == (Phase.DISARMED, 'not armed yet')
    assert controller.takeoff() == (False, 'takeoff needs the armed phase, not disarmed')
    assert controller.land() == (False, 'land needs the takeoff or hover phase, not disarmed')
    controller.update(sample(0), 0)
    assert controller.arm(False, 0) == (True, 'disarmed')
    assert controller.status.reason == 'disarmed on request' and controller.thrust_n == 0.0
    assert controller.arm(True, 0) == (True, 'armed') and controller.status.reason == 'armed'
    assert controller.arm(True, 0) == (True, 'cannot arm while armed')
    controller.set_emergency_stop(False)  # a release while nothing is pressed changes nothing
    assert controller.status.phase == Phase.ARMED
    assert controller.land() == (False, 'land needs the takeoff or hover phase, not armed')
    assert controller.takeoff() == (True, 'takeoff started')
    assert (controller.status.phase, controller.status.reason) == (Phase.TAKEOFF, 'takeoff')
    assert controller.arm(True, 0) == (False, 'cannot arm while takeoff')
    assert controller.land() == (True, 'landing: thrust ramps down')
    assert (controller.status.phase, controller.status.reason) == (Phase.LANDING, 'landing')
    controller.set_emergency_stop(True)
    assert controller.emergency_stop is True and controller.thrust_n == 0.0
    assert controller.status.reason == 'emergency stop'
    assert controller.arm(True, 0) == (False, 'emergency stop is active: release it first')
    controller.set_emergency_stop(False)
    assert controller.emergency_stop is False and controller.status.phase == Phase.EMERGENCY_STOP


def test_refusals_say_why_and_count_apart(make):
    controller = make(imu_stamp_tolerance_s=1.0)
    assert controller.update(sample(1, rates=(math.nan, 0, 0)), PERIOD_NS) == Refused(
        INVALID, 'IMU sample with non-finite or out-of-range values or a zero quaternion')
    future = sample(250)  # 1.0 s ahead of the clock: just inside
    assert isinstance(controller.update(future, 0), Commands)
    late = ImuSample(future.stamp_ns + 1_500_000_001, future.orientation, (0, 0, 0),
                     (0, 0, GRAVITY))
    assert controller.update(late, future.stamp_ns) == Refused(
        Refusal.STAMP, 'IMU stamp 2.500 s is +1.500 s from the clock')
    assert controller.update(sample(249), 250 * PERIOD_NS) == Refused(
        Refusal.OUT_OF_ORDER, 'IMU sample older than the last one')
    assert controller.status.counters == {'imu_samples': 1, 'imu_rejected': 1,
                                          'imu_out_of_order': 1, 'imu_stamp_rejected': 1,
                                          'failsafes': 0, 'imu_gaps': 0}
    assert isinstance(make(imu_stamp_tolerance_s=0.0).update(sample(10**6), 0), Commands)
    edge = make(imu_stamp_tolerance_s=1.0)
    assert isinstance(edge.update(sample(0), -1_000_000_000), Commands)  # exactly the tolerance
    assert refused(edge.update(sample(1), PERIOD_NS - 1_000_000_001)) is Refusal.STAMP


def test_commands_carry_the_sample_stamp_and_the_feet_stay_flat_until_liftoff(make):
    controller = armed(make(), 5)
    assert controller.takeoff()[0]
    commands = controller.update(sample(6, pitch=math.radians(4)), 6 * PERIOD_NS)
    assert commands.stamp_ns == 6 * PERIOD_NS
    assert feet(commands) == pytest.approx([0.0, 0.0], abs=1e-12)  # on the ground: flat
    assert controller.status.foot is None


def test_thrust_follows_the_profile_from_the_takeoff_stamp(make):
    controller = armed(make(takeoff_thrust_n=40.0, thrust_ramp_time_s=0.5), 100)
    controller.takeoff()  # at the stamp of sample 100
    controller.update(sample(100 + 62), (100 + 62) * PERIOD_NS)
    assert controller.thrust_n == pytest.approx(40.0 * 62 * 0.004 / 0.5)


def test_liftoff_stamp_setpoints_and_the_law_in_the_air(make):
    controller = armed(make(pitch_setpoint_deg=5.0, rate_filter_hz=0.0), 0)
    controller.update(sample(1, yaw=0.3), PERIOD_NS)
    controller.takeoff()  # the yaw setpoint is the yaw at takeoff
    k, lifted = 2, None
    while not controller.status.airborne:
        assert k < 50, 'no liftoff'
        controller.update(sample(k, yaw=0.3, accel_z=GRAVITY + 3.0), k * PERIOD_NS)
        lifted, k = k, k + 1
    assert controller.status.liftoff_stamp_ns == lifted * PERIOD_NS
    for _ in range(200):  # climbed: the feet may pitch fully
        commands = controller.update(sample(k, pitch=math.radians(5.0), yaw=0.3,
                                            accel_z=GRAVITY + 3.0), k * PERIOD_NS)
        k += 1
    foot = controller.status.foot
    assert foot.common == pytest.approx(0.0, abs=1e-9)  # at the pitch setpoint
    assert foot.differential == pytest.approx(0.0, abs=1e-9)  # at the takeoff yaw
    assert commands.stamp_ns == (k - 1) * PERIOD_NS


def test_the_attitude_limit_holds_for_exactly_its_time_and_only_in_flight(make):
    controller = armed(make(attitude_limit_deg=30.0, attitude_limit_time_s=0.1))
    for i in range(1, 40):  # on the ground, tilted: no failsafe while armed
        controller.update(sample(i, roll=math.radians(35)), i * PERIOD_NS)
    assert controller.status.phase == Phase.ARMED
    controller.update(sample(40), 40 * PERIOD_NS)
    k = airborne(controller, 41)
    for i in range(25):  # 24 periods beyond: 0.096 s
        controller.update(sample(k + i, roll=math.radians(35)), (k + i) * PERIOD_NS)
    assert controller.status.phase == Phase.TAKEOFF
    controller.update(sample(k + 25, roll=math.radians(35)), (k + 25) * PERIOD_NS)  # 0.1 s
    assert controller.status.phase == Phase.FAILSAFE and controller.status.airborne is True
    assert controller.status.reason == ('failsafe: attitude roll 35.0 pitch 0.0 deg beyond '
                                        '30.0 deg')
    assert controller.status.counters['failsafes'] == 1


def test_the_watchdog_holds_the_last_feet_and_says_for_how_long(make):
    controller = armed(make(failsafe_ramp_n_per_s=100.0))
    assert controller.check_watchdog(10**9) is None  # armed: the watchdog does not act
    last = airborne(controller, 1, pitch=math.radians(3)) - 1
    flying = controller.update(sample(last + 1, pitch=math.radians(3), accel_z=GRAVITY + 3.0),
                               (last + 1) * PERIOD_NS)
    now = (last + 1) * PERIOD_NS + 13 * PERIOD_NS
    held = controller.check_watchdog(now)
    assert controller.status.reason == 'failsafe: no IMU sample for 52.0 ms'
    assert held.stamp_ns == now and held.joint_positions == flying.joint_positions
    assert controller.check_watchdog(now + 2 * 10**9) is not None
    assert controller.status.phase == Phase.DISARMED and controller.status.airborne is False
    assert controller.status.reason == ('failsafe: no IMU sample for 52.0 ms; thrust at zero, '
                                        'disarmed')
    assert controller.check_watchdog(now + 3 * 10**9) is None  # disarmed: nothing to hold


def test_a_robot_tilted_beyond_the_limit_loses_its_thrust_fast(make):
    """Beyond the attitude limit the fans cannot carry the robot any more: its ramp is the
    attitude failsafe's (400 N/s: from 48 N in 0.12 s), not the gentle one of an IMU loss."""
    controller = armed(make(attitude_limit_time_s=0.0))
    k = airborne(controller)
    flying = controller.thrust_n
    controller.update(sample(k, pitch=math.radians(50)), k * PERIOD_NS)
    assert controller.status.phase == Phase.FAILSAFE
    thrust = controller.thrust_n
    controller.update(sample(k + 1, pitch=math.radians(55)), (k + 1) * PERIOD_NS)
    assert controller.thrust_n == pytest.approx(thrust - 400.0 * 0.004)
    steps = 2
    while controller.status.phase == Phase.FAILSAFE:
        controller.update(sample(k + steps, pitch=math.radians(60)), (k + steps) * PERIOD_NS)
        steps += 1
    assert controller.status.phase == Phase.DISARMED and controller.thrust_n == 0.0
    assert steps * 0.004 <= flying / 400.0 + 0.01


def test_landing_ramps_at_its_rate_then_says_landed(make):
    controller = armed(make(landing_ramp_n_per_s=100.0))
    k = airborne(controller)
    thrust = controller.thrust_n
    controller.land()
    controller.update(sample(k), k * PERIOD_NS)
    assert controller.status.phase == Phase.LANDING
    assert controller.thrust_n == pytest.approx(thrust - 100.0 * 0.004)
    for i in range(1, 200):
        controller.update(sample(k + i), (k + i) * PERIOD_NS)
    assert (controller.status.phase, controller.status.reason) == (
        Phase.ARMED, 'landed: thrust at zero')
    assert controller.status.airborne is False


def test_the_failsafe_ramp_by_samples_ends_disarmed_with_its_reason(make):
    controller = armed(make(attitude_limit_deg=30.0, attitude_limit_time_s=0.0,
                            attitude_failsafe_ramp_n_per_s=100.0))
    k = airborne(controller)
    controller.update(sample(k, roll=math.radians(40)), k * PERIOD_NS)
    thrust = controller.thrust_n
    controller.update(sample(k + 1), (k + 1) * PERIOD_NS)
    assert controller.thrust_n == pytest.approx(thrust - 100.0 * 0.004)
    for i in range(2, 300):
        controller.update(sample(k + i), (k + i) * PERIOD_NS)
    assert controller.status.phase == Phase.DISARMED
    assert controller.status.reason.endswith('; thrust at zero, disarmed')


def test_arming_freshness_edges(make):
    controller = make(joint_states_timeout_s=0.5)
    controller.update(sample(0), 0)
    controller.joint_states_received(2 * PERIOD_NS)
    assert controller.arm(True, 3 * PERIOD_NS) == (True, 'armed')  # 12 ms: exactly fresh
    stale = make(joint_states_timeout_s=0.5)
    stale.update(sample(0), 0)
    stale.joint_states_received(0)
    assert stale.arm(True, 3 * PERIOD_NS + 1) == (False, 'IMU stream is stale')
    late = make(joint_states_timeout_s=0.5)
    late.update(sample(100), 100 * PERIOD_NS)
    late.joint_states_received(100 * PERIOD_NS - 500_000_000)  # exactly 0.5 s old
    assert late.arm(True, 100 * PERIOD_NS) == (True, 'armed')
    older = make(joint_states_timeout_s=0.5)
    older.update(sample(100), 100 * PERIOD_NS)
    older.joint_states_received(100 * PERIOD_NS - 500_000_001)
    assert older.arm(True, 100 * PERIOD_NS) == (
        False, 'no fresh joint_states: are the joints (or the plant) running?')
    tight = make(joint_states_timeout_s=1e-9)  # any limit above zero asks for joint_states
    tight.update(sample(0), 0)
    assert tight.arm(True, 0)[0] is False
    tilted = make(attitude_limit_deg=30.0)
    tilted.update(sample(0, pitch=math.radians(31)), 0)
    assert tilted.arm(True, 0) == (False, 'attitude beyond 30.0 deg')


def exactly_at_the_limit(orientation, axis):
    """A limit in degrees whose radians equal, to the bit, the angle the controller reads."""
    angle = abs(euler_from_quaternion(orientation)[axis])
    limit = math.degrees(angle)
    for _ in range(100):
        if math.radians(limit) == angle:
            return limit
        limit = math.nextafter(limit, math.inf if math.radians(limit) < angle else -math.inf)
    pytest.skip('no limit in degrees meets this angle to the bit')


def test_counts_thrust_and_the_law_s_settings_reach_the_controller(make):
    controller = make()
    controller.update(sample(0), 0)
    controller.update(sample(1), PERIOD_NS)
    assert controller.status.counters['imu_samples'] == 2
    controller.arm(True, PERIOD_NS)
    assert controller.thrust_n == 0.0
    integrating = armed(make(pitch_ki=4.0, integral_limit_deg=1.0, rate_filter_hz=0.0))
    k = airborne(integrating, pitch=math.radians(2))
    assert integrating.attitude.law.pitch.integral == pytest.approx(math.radians(1.0) / 4.0)
    filtered = armed(make(pitch_kp=0.0, pitch_kd=1.0, rate_filter_hz=15.0))
    direct = armed(make(pitch_kp=0.0, pitch_kd=1.0, rate_filter_hz=0.0))
    for controller in (filtered, direct):
        k = airborne(controller)
        controller.update(sample(k, rates=(0.0, 0.0, 0.0), accel_z=GRAVITY + 3.0), k * PERIOD_NS)
        controller.update(sample(k + 1, rates=(0.0, -0.1, 0.0), accel_z=GRAVITY + 3.0),
                          (k + 1) * PERIOD_NS)
    alpha = 1.0 - math.exp(-2.0 * math.pi * 15.0 * 0.004)
    assert filtered.status.foot.common == pytest.approx(alpha * direct.status.foot.common)


def test_two_failsafes_count_two(make):
    controller = armed(make())
    k = airborne(controller)
    controller.check_watchdog(k * PERIOD_NS + 10**9)
    controller.check_watchdog(k * PERIOD_NS + 2 * 10**9)
    controller.update(sample(k + 500), (k + 500) * PERIOD_NS)
    assert controller.arm(True, (k + 500) * PERIOD_NS)[0]
    k = airborne(controller, k + 501)
    controller.check_watchdog(k * PERIOD_NS + 10**9)
    assert controller.status.counters['failsafes'] == 2


def test_long_timeouts_are_exact_to_the_nanosecond(make):
    slow = make(imu_period_s=0.1, imu_timeout_periods=100.0, joint_states_timeout_s=10.0)
    slow.update(sample(0), 0)
    slow.joint_states_received(0)
    assert slow.arm(True, 10**10 + 5) == (False, 'IMU stream is stale')
    slow = make(imu_period_s=0.1, imu_timeout_periods=100.0, joint_states_timeout_s=10.0)
    slow.update(sample(2500), 10**10)
    slow.joint_states_received(0)
    assert slow.arm(True, 10**10 + 5)[1] == ('no fresh joint_states: are the joints (or the '
                                             'plant) running?')
    watched = armed(make(imu_period_s=0.1, imu_timeout_periods=100.0, imu_stamp_tolerance_s=0.0))
    k = airborne(watched)
    last = (k - 1) * PERIOD_NS
    assert watched.check_watchdog(last + 10**10 + 5) is not None


@pytest.mark.parametrize('axis', [0, 1])  # roll, pitch
def test_attitude_exactly_at_the_limit_is_within_it(make, axis):
    tilt = [0.0, 0.0, 0.0]
    tilt[axis] = math.radians(20.0)
    orientation = tuple(quaternion_from_euler(*tilt))
    limit = exactly_at_the_limit(orientation, axis)
    controller = make(attitude_limit_deg=limit, attitude_limit_time_s=0.0,
                      max_standing_tilt_deg=0.0)
    controller.update(ImuSample(0, orientation, (0, 0, 0), (0, 0, GRAVITY)), 0)
    assert controller.arm(True, 0) == (True, 'armed')
    k = airborne(controller, 1)
    for i in range(5):
        controller.update(ImuSample((k + i) * PERIOD_NS, orientation, (0, 0, 0),
                                    (0, 0, GRAVITY + 3.0)), (k + i) * PERIOD_NS)
    assert controller.status.phase == Phase.TAKEOFF  # at the limit is not beyond it


def test_a_reset_detector_needs_every_confirming_sample_again():
    detector = LiftoffDetector(0.3, 3)
    detector.update(GRAVITY + 1)
    detector.reset()
    assert [detector.update(GRAVITY + 1) for _ in range(3)] == [False, False, True]


def test_the_waist_fans_hold_the_pitch_from_the_takeoff_command_on(make):
    """Before liftoff the feet stand flat: the waist fans' difference acts on the pitch
    error and rate (nose down: more front thrust), within the fans' room only."""
    controller = armed(make(pitch_dt_kp=300.0, pitch_dt_kd=20.0, rate_filter_hz=0.0))
    controller.takeoff()
    for k in range(1, 100):  # the ramp, on the ground
        commands = controller.update(sample(k, pitch=0.02, rates=(0.0, 0.1, 0.0)), k * PERIOD_NS)
    assert not controller.status.airborne
    assert controller.status.pitch_trim_n == pytest.approx(300.0 * 0.02 + 20.0 * 0.1)
    fans = commands.fan_thrusts_n
    assert fans[contract.WAIST_FRONT_FAN] - fans[contract.WAIST_REAR_FAN] == pytest.approx(16.0)
    assert feet(commands) == [0.0, 0.0]
    off = armed(make(pitch_dt_kp=300.0, enable_pitch_control=False))
    off.takeoff()
    off.update(sample(1, pitch=0.02), PERIOD_NS)
    assert off.status.pitch_trim_n == 0.0


def test_the_roll_difference_acts_from_the_takeoff_command_on(make):
    """A robot light on its feet can tip sideways before it is airborne."""
    controller = armed(make(enable_roll_control=True, roll_kp=100.0, roll_ki=0.0, roll_kd=0.0))
    assert controller.update(sample(1, roll=0.02), PERIOD_NS).fan_thrusts_n[
        contract.LEFT_FOOT_FAN] == 0.0  # armed: nothing runs
    controller.takeoff()
    for k in range(2, 60):
        commands = controller.update(sample(k, roll=0.02), k * PERIOD_NS)
    assert not controller.status.airborne
    assert controller.status.roll_differential_n == pytest.approx(-2.0)
    fans = commands.fan_thrusts_n
    assert fans[contract.RIGHT_FOOT_FAN] - fans[contract.LEFT_FOOT_FAN] == pytest.approx(4.0)


def test_the_paper_mission_hands_the_pitch_trim_from_the_waist_to_the_feet(make):
    """At the paper's 48 N a fan each newton of waist trim costs lift: after liftoff the
    feet take the feed-forward over, in pitch_dt_fade_s."""
    controller = armed(make(pitch_feedforward=True, pitch_dt_kp=0.0, pitch_dt_kd=0.0,
                            pitch_dt_fade_s=0.4, posture=PAPER_POSTURE))
    controller.takeoff()
    shares, commons = {}, {}
    for k in range(1, 300):
        controller.update(sample(k, accel_z=GRAVITY + 3.0), k * PERIOD_NS)
        if controller.status.liftoff_stamp_ns is not None:
            since = round((k * PERIOD_NS - controller.status.liftoff_stamp_ns) / PERIOD_NS)
            shares[since] = controller.status.pitch_trim_n / (
                controller.attitude.trim.flight_per_newton * controller.thrust_n)
            commons[since] = controller.status.foot.common
    full_foot = controller.attitude.trim.foot_pitch_per_trim * controller.attitude.trim.flight_per_newton
    assert controller.attitude.trim.flight_per_newton > 0.0 and full_foot > 0.01  # the CoM sits ahead
    assert shares[0] == pytest.approx(1.0) and commons[0] == pytest.approx(0.0, abs=1e-9)
    assert shares[50] == pytest.approx(0.5) and commons[50] == pytest.approx(full_foot / 2)
    assert shares[100] == 0.0 and commons[150] == pytest.approx(full_foot)
    off = armed(make(pitch_feedforward=False, pitch_dt_kp=0.0, pitch_dt_kd=0.0))
    airborne(off)
    assert off.status.pitch_trim_n == 0.0 and off.status.foot.common == 0.0


def test_the_paper_mission_s_waist_trim_never_costs_lift(make):
    """Beyond the front fan's room each newton of waist trim costs two of lift. The paper
    mission leaves that trim to the feet: the lift it cost kept robots in the first
    centimetres, where the feet may hardly pitch, and the waist pair's unequal reaction
    torques spun them (README, "Campaigns"). The hover mission spends it down to 105 % of
    the weight."""
    controller = armed(make(pitch_dt_kp=300.0, pitch_dt_kd=0.0, pitch_dt_fade_s=10.0))
    k = airborne(controller, pitch=0.1)
    controller.update(sample(k, pitch=0.1, accel_z=GRAVITY + 3.0), k * PERIOD_NS)
    room = controller.config.max_fan_thrust_n - controller.thrust_n
    assert controller.thrust_n == 48.0 and controller.status.roll_differential_n == 0.0
    # the fans make 192 N against 1.05 x 17 kg x g = 175 N: 8.5 N more would be spare
    assert 4 * controller.thrust_n > 1.05 * controller.model.total_mass * GRAVITY + 16.0
    assert controller.status.pitch_trim_n == pytest.approx(2 * room)
    fans = controller.commands.fan_thrusts_n
    assert fans[contract.WAIST_FRONT_FAN] - fans[contract.WAIST_REAR_FAN] == pytest.approx(8.0)
    assert sum(fans.values()) == pytest.approx(4 * 48.0)  # the feet took the waist's 4 N over


def test_the_yaw_difference_s_limit_is_the_mission_s(make):
    """The paper mission's feet carry the pitch trim, and its yaw difference rides on that
    common pitch: it may reach further (README, "Campaigns")."""
    paper = armed(make(paper_max_differential_foot_pitch_deg=20.0, yaw_kp=20.0, yaw_kd=0.0,
                       yaw_ki=0.0))
    k = airborne(paper, yaw=0.0)
    paper.update(sample(k, yaw=-0.5, accel_z=GRAVITY + 3.0), k * PERIOD_NS)
    assert paper.status.foot.differential == pytest.approx(-math.radians(20.0))
    hover = make(mission='hover', max_differential_foot_pitch_deg=15.0,
                 paper_max_differential_foot_pitch_deg=20.0)
    assert hover.attitude.law.max_differential == pytest.approx(math.radians(15.0))


def test_takeoff_stands_still_for_its_delay_first(make):
    """The standing calibrations (height reference, IMU bias, CoM) average over the delay,
    counted in IMU stamps; disarming cancels it."""
    controller = armed(make(takeoff_delay_s=0.2))
    assert controller.takeoff() == (True, 'takeoff in 0.2 s: standing still meanwhile')
    assert controller.takeoff() == (True, 'takeoff already counting down')
    for k in range(1, 50):  # 0.196 s
        commands = controller.update(sample(k), k * PERIOD_NS)
        assert controller.status.phase == Phase.ARMED
        assert not any(commands.fan_thrusts_n.values())
    controller.update(sample(50), 50 * PERIOD_NS)
    assert controller.status.phase == Phase.TAKEOFF
    assert controller._takeoff_stamp_ns == 50 * PERIOD_NS  # the thrust ramp starts here
    cancelled = armed(make(takeoff_delay_s=0.2))
    cancelled.takeoff()
    cancelled.arm(False, PERIOD_NS)
    cancelled.update(sample(1), PERIOD_NS)
    assert cancelled.arm(True, PERIOD_NS)[0]
    for k in range(2, 100):
        cancelled.update(sample(k), k * PERIOD_NS)
    assert cancelled.status.phase == Phase.ARMED


def test_the_standing_com_samples_end_before_the_countdown_does(make):
    """In lockstep the last joint states of the countdown may come in after the IMU sample
    that ends it: the estimate takes none of the last 50 ms, so it is the same at any speed."""
    controller = armed(make(takeoff_delay_s=0.2, pitch_feedforward=True))
    controller.takeoff()  # due at 0.2 s
    for k in range(1, 60):
        controller.joint_states_received(k * PERIOD_NS, (1.0, 1.0), k * PERIOD_NS)
    assert controller.standing_com.samples == 37  # stamps 4..148 ms


def test_telemetry_gives_the_laws_contributions_setpoints_and_saturation(make):
    """What the status topic carries: the P, I and D terms add up to what each law asked
    for, the errors are measured minus setpoint, and a limit shows as saturation."""
    controller = armed(make(enable_roll_control=True, roll_ki=0.0))
    standing = controller.telemetry()
    assert standing['phase'] == 'armed' and standing['airborne'] is False
    assert all(standing[f'{law}_{term}_deg'] == 0.0 for law in ('pitch', 'yaw') for term in 'pid')
    assert not any(v for k, v in standing.items() if k.endswith('_saturated'))
    k = airborne(controller, pitch=math.radians(2.0), roll=math.radians(1.0))
    commands = controller.update(sample(k, pitch=math.radians(2.0), roll=math.radians(1.0),
                                        accel_z=GRAVITY + 3.0), k * PERIOD_NS)
    values = controller.telemetry()
    assert values['phase'] == 'takeoff' and values['airborne'] is True
    assert values['pitch_error_deg'] == pytest.approx(values['pitch_deg'] - values['pitch_setpoint_deg'])
    assert values['pitch_deg'] == pytest.approx(2.0) and values['roll_deg'] == pytest.approx(1.0)
    assert values['pitch_p_deg'] == pytest.approx(5.0 * 2.0)  # pitch_kp 5 rad/rad
    pitch_sum = values['pitch_p_deg'] + values['pitch_i_deg'] + values['pitch_d_deg']
    assert values['foot_common_deg'] == pytest.approx(pitch_sum)  # within its limit
    roll_sum = values['roll_p_n'] + values['roll_i_n'] + values['roll_d_n']
    assert values['roll_differential_n'] == pytest.approx(roll_sum)
    assert values['roll_p_n'] == pytest.approx(-controller.config.roll_kp * math.radians(1.0))
    assert values['roll_law_saturated'] is False
    assert values['left_foot_fan_saturated'] is (
        commands.fan_thrusts_n[contract.LEFT_FOOT_FAN] >= 50.0)
    tilted = armed(make(enable_roll_control=True, max_roll_differential_n=1.0))
    k = airborne(tilted, roll=math.radians(20.0))
    tilted.update(sample(k, roll=math.radians(20.0), accel_z=GRAVITY + 3.0), k * PERIOD_NS)
    assert tilted.telemetry()['roll_law_saturated'] is True
    steep = armed(make(max_common_foot_pitch_deg=5.0))
    k = airborne(steep, pitch=math.radians(10.0))
    steep.update(sample(k, pitch=math.radians(10.0), accel_z=GRAVITY + 3.0), k * PERIOD_NS)
    values = steep.telemetry()
    assert values['pitch_law_saturated'] is True and values['foot_common_deg'] == pytest.approx(5.0)


def test_telemetry_keeps_the_failsafe_s_reason_until_the_next_arming(make):
    controller = armed(make(failsafe_ramp_n_per_s=500.0))
    airborne(controller)
    controller.check_watchdog(10_000 * PERIOD_NS)
    values = controller.telemetry()
    assert values['phase'] == 'failsafe'
    assert values['failsafe_reason'].startswith('no IMU sample for')
    assert all(values[f'pitch_{term}_deg'] == 0.0 for term in 'pid')  # no law ran
    for k in range(10_001, 10_100):  # 0.4 s: the thrust ramps down to zero, disarmed
        controller.check_watchdog(k * PERIOD_NS)
    assert controller.telemetry()['phase'] == 'disarmed'
    assert controller.telemetry()['failsafe_reason'].startswith('no IMU sample for')
    armed(controller, 10_100)
    assert controller.telemetry()['failsafe_reason'] == ''
