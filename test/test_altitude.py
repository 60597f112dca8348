"""The hover mission's pure parts: height from the rangefinder, the height estimate and
loop, the roll law, drift damping, and the controller's hover mission without ROS."""
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from jethr2_control.altitude import (
    HeightEstimator,
    HeightLoop,
    LiftLearner,
    RangefinderMount,
    RangeScreen,
    base_height,
    collective_thrust,
    lift_per_fan_newton,
)
from jethr2_control.attitude import RollLaw
from jethr2_control.controller import TvcController
from jethr2_control.drift import DriftDamper
from jethr2_control.supervisor import Phase
from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import GRAVITY
from jethr2_msgs_py.rotations import quaternion_from_euler
from jethr2_msgs_py.samples import ImuSample

DOWN = RangefinderMount((0.08, 0.0, -0.035), (0.0, 0.0, -1.0))
PERIOD_NS = 4_000_000


def level(roll=0.0, pitch=0.0):
    return tuple(quaternion_from_euler(roll, pitch, 0.0))


def test_base_height_corrects_the_tilt_and_the_mount():
    assert base_height(0.6, level(), DOWN) == pytest.approx(0.635)
    # tilted 30 deg in roll: the beam is slant, the mount (on the x axis) stays at -0.035 cos
    tilt = math.radians(30)
    assert base_height(0.6, level(roll=tilt), DOWN) == pytest.approx(
        0.6 * math.cos(tilt) + 0.035 * math.cos(tilt))
    assert base_height(0.6, level(pitch=math.radians(61)), DOWN) is None  # near the horizon


def test_the_estimate_follows_the_range_rejects_outliers_and_bridges_dropouts():
    estimator = HeightEstimator(0.5, 0.03, 0.3, 0.3)
    estimator.correct(0.6, 0)
    for k in range(1, 100):  # standing: readings +-1 cm
        estimator.predict(GRAVITY, 0.004)
        estimator.correct(0.6 + 0.01 * (-1) ** k, k * 10_000_000)
    estimator.set_reference_here()
    assert estimator.height == 0.0
    stamp = 100 * 10_000_000
    assert not estimator.correct(1.5, stamp)  # 0.9 m off: an outlier
    assert estimator.counters['range_outliers'] == 1
    assert not estimator.correct(math.inf, stamp)  # REP-117 no reading
    assert estimator.counters['range_no_reading'] == 1
    for _ in range(50):  # 0.2 s at +1 m/s^2 on the IMU alone
        estimator.predict(GRAVITY + 1.0, 0.004)
    assert estimator.height == pytest.approx(0.5 * 0.2 ** 2, abs=0.005)
    assert estimator.climb_rate == pytest.approx(0.2, abs=0.01)
    assert not estimator.range_lost(stamp + 300_000_000 - 10_000_000 * 1)
    assert estimator.range_lost(stamp + 300_000_000)
    for k in range(10):  # the ground itself moved: after ten outliers the estimate jumps
        fused = estimator.correct(1.1, stamp + k)
    assert fused and estimator.height == pytest.approx(0.5, abs=0.01)


def test_the_height_loop_stops_integrating_into_a_saturation():
    loop = HeightLoop(kp=0.0, ki=1.0, kd=0.0, max_accel_m_s2=3.0, integral_limit_m_s2=2.0)
    loop.acceleration(1.0, 0.0, 0.5)
    assert loop.integral == pytest.approx(0.5)
    loop.saturated = 1
    loop.acceleration(1.0, 0.0, 0.5)
    assert loop.integral == pytest.approx(0.5)  # frozen: more would only wind up
    loop.acceleration(-1.0, 0.0, 0.5)
    assert loop.integral == pytest.approx(0.0)  # away from the limit it may go
    loop.saturated = 0
    for _ in range(10):
        loop.acceleration(1.0, 0.0, 1.0)
    assert loop.integral == 2.0
    assert HeightLoop(10.0, 0.0, 0.0, 3.0, 0.0).acceleration(1.0, 0.0, 0.1) == 3.0
    assert collective_thrust(17.0, 0.0, 1.0) == pytest.approx(17.0 * GRAVITY)
    assert collective_thrust(17.0, 1.0, 0.5) == pytest.approx(17.0 * (GRAVITY + 1.0) / 0.5)


def test_a_roll_to_the_left_side_up_takes_thrust_from_the_left_foot():
    law = RollLaw((10.0, 0.0, 2.0), 5.0, 4.0)
    assert law.update(0.1, 0.0, 0.004) == pytest.approx(-1.0)
    assert law.update(0.0, -0.5, 0.004) == pytest.approx(1.0)
    assert law.update(1.0, 0.0, 0.004) == -4.0  # clamped


def test_the_roll_lead_asks_ahead_of_the_fans_lag_by_its_time():
    """u + T du/dt: a steady error asks the same as without the lead, a growing one asks
    more by T times the rate its P part grows; after a reset the first step has no rate."""
    plain, lead = RollLaw((10.0, 0.0, 0.0), 5.0, 100.0), RollLaw((10.0, 0.0, 0.0), 5.0, 100.0,
                                                                 lead_s=0.05)
    assert lead.update(0.1, 0.0, 0.004) == plain.update(0.1, 0.0, 0.004) == pytest.approx(-1.0)
    assert lead.update(0.1, 0.0, 0.004) == pytest.approx(-1.0)  # steady: no lead
    ramp = 0.5  # rad/s of roll error: the P part grows 5 N/s
    plain.update(0.1, 0.0, 0.004)
    for k in range(1, 4):
        error = 0.1 + ramp * 0.004 * k
        assert lead.update(error, 0.0, 0.004) == pytest.approx(
            plain.update(error, 0.0, 0.004) - 0.05 * 10.0 * ramp)
    lead.reset()
    assert lead.update(0.3, 0.0, 0.004) == pytest.approx(-3.0)
    lead.max_differential_n = 3.05  # the lead is clamped with the rest
    assert lead.update(0.31, 0.0, 0.004) == -3.05 and lead.saturated


def test_the_roll_lead_is_the_hover_missions_only(postures, robot_model):
    """In the paper mission, at 48 N a fan, what the lead asks of the foot fans' difference
    comes out of their lift: seed 3's paper campaign fell from 0.69 to 0.65 with it."""
    def lead(**config):
        return TvcController.with_overrides({'joint_states_timeout_s': 0.0, **config}, postures,
                             robot_model).attitude.roll_law.lead_s
    assert lead() == 0.05 and lead(roll_lead_s=0.1) == 0.1
    assert lead(mission='paper') == 0.0 and lead(mission='paper', roll_lead_s=0.1) == 0.0


def test_drift_leans_against_the_velocity_along_the_heading():
    damper = DriftDamper(0.1, math.radians(3), leak_time_s=1e9)
    for k in range(750):  # 1 s at 0.5 m/s^2 forward, then 2 s coasting at 0.5 m/s
        roll, pitch = damper.update(level(), (0.5 if k < 250 else 0.0, 0.0, GRAVITY), 0.004)
    assert damper.velocity == pytest.approx((0.5, 0.0), abs=1e-6)
    assert pitch == pytest.approx(-0.05, rel=0.01) and roll == pytest.approx(0.0, abs=1e-9)
    turned = DriftDamper(0.1, 1.0, leak_time_s=1e9)  # heading 90 deg: world +x is the right
    heading = tuple(quaternion_from_euler(0, 0, math.pi / 2))
    for k in range(750):
        roll, pitch = turned.update(heading, (0.0, -0.5 if k < 250 else 0.0, GRAVITY), 0.004)
    assert roll == pytest.approx(-0.05, rel=0.01) and pitch == pytest.approx(0.0, abs=1e-6)


def test_a_kick_of_the_feet_does_not_reach_the_lean_at_once():
    """One sample of 20 m/s^2 (the feet's own motion) moves the lean by far less than the
    0.46 deg it would unfiltered: fed back at once, it made the feet chatter."""
    damper = DriftDamper(0.1, math.radians(3), leak_time_s=1e9)
    for _ in range(10):
        damper.update(level(), (0.0, 0.0, GRAVITY), 0.004)
    _, pitch = damper.update(level(), (20.0, 0.0, GRAVITY), 0.004)
    assert abs(pitch) < 0.05 * 0.1 * 20.0 * 0.004


def test_the_bias_read_standing_is_taken_out_in_the_air():
    damper = DriftDamper(0.1, math.radians(3), leak_time_s=1e9)
    for _ in range(500):  # standing 2 s: the IMU reads 0.03 m/s^2 forward that is not there
        damper.calibrate(level(), (0.03, -0.02, GRAVITY), 0.004)
    assert damper.bias == pytest.approx((0.03, -0.02), abs=1e-6)
    damper.reset()  # liftoff: the velocity starts again, the bias stays
    for _ in range(2500):  # 10 s of hover on the same biased readings
        damper.update(level(), (0.03, -0.02, GRAVITY), 0.004)
    assert damper.velocity == pytest.approx((0.0, 0.0), abs=1e-6)


def mean_lift(controller, sample):
    """World-vertical force per newton of collective thrust, all four fans equal."""
    lift = lift_per_fan_newton(sample.orientation, controller._feet)
    return sum(lift.values()) / len(lift)


def imu(k, accel_z=GRAVITY):
    """Sample k, with a live IMU's least noise: values that never move are a frozen IMU."""
    return ImuSample(k * PERIOD_NS, level(), (0.0, 0.0, 1e-6 * (k % 3)), (0.0, 0.0, accel_z))


@pytest.fixture
def hover(postures, robot_model):
    return TvcController.with_overrides({'joint_states_timeout_s': 0.0}, postures, robot_model)


def test_the_hover_mission_needs_a_range_and_lands_when_it_stops(hover):
    hover.update(imu(0), 0)
    assert hover.arm(True, 0) == (
        False, 'no altimeter/range reading yet: the hover mission needs the rangefinder')
    hover.range_received(0, 0.6)
    hover.update(imu(1), PERIOD_NS)
    assert hover.arm(True, PERIOD_NS) == (True, 'armed')
    hover.takeoff()
    k = 2
    while not hover.status.airborne:
        hover.range_received(k * PERIOD_NS, 0.6)
        hover.update(imu(k, GRAVITY + 3.0), k * PERIOD_NS)
        k += 1
    assert hover.status.height_setpoint_m is not None
    last_range = (k - 1) * PERIOD_NS
    while hover.status.phase == Phase.TAKEOFF:
        hover.update(imu(k), k * PERIOD_NS)
        assert k * PERIOD_NS - last_range <= 0.3e9 + PERIOD_NS, 'no failsafe'
        k += 1
    assert hover.status.phase == Phase.LANDING  # on the height the IMU carries
    assert hover.status.reason.startswith('failsafe: no altimeter/range reading fused for 30')
    assert hover.status.reason.endswith(': landing') and hover.status.failsafe_action == 'land'


def test_thrust_allocation_keeps_the_differences_under_the_fans_limit(hover):
    hover.thrust_n = 49.0
    hover.status.roll_differential_n, hover.status.pitch_trim_n = -4.0, 3.0
    thrusts = hover._fan_thrusts()
    assert max(thrusts.values()) <= 50.0
    left, right = thrusts[contract.LEFT_FOOT_FAN], thrusts[contract.RIGHT_FOOT_FAN]
    front, rear = thrusts[contract.WAIST_FRONT_FAN], thrusts[contract.WAIST_REAR_FAN]
    assert (left - right) / 2 == pytest.approx(-4.0)
    assert (front - rear) / 2 == pytest.approx(3.0)
    hover.thrust_n = 0.0  # no thrust, no difference: a difference never starts a fan
    assert set(hover._fan_thrusts().values()) == {0.0}


def test_what_one_fan_pair_cannot_carry_the_other_takes_while_it_has_room(hover):
    """Seed 3's paper mission, 2026-12-20: robots with the CoM 10 mm aside held their roll
    with the left foot fan at 33 N under a right one at 50 N, and the 13 N lost kept them
    below 1 m; the waist pair, at 48 N, had 2 N a fan of room to give back."""
    hover.thrust_n = 48.0
    hover.status.roll_differential_n, hover.status.pitch_trim_n = -8.0, 0.0
    thrusts = hover._fan_thrusts()
    left, right = thrusts[contract.LEFT_FOOT_FAN], thrusts[contract.RIGHT_FOOT_FAN]
    front, rear = thrusts[contract.WAIST_FRONT_FAN], thrusts[contract.WAIST_REAR_FAN]
    assert (left, right) == (pytest.approx(34.0), pytest.approx(50.0))
    assert front == rear == pytest.approx(50.0)  # the waist pair at its top
    hover.status.roll_differential_n = -2.0  # within the foot pair's room: nothing to take
    assert set(hover._fan_thrusts().values()) == {46.0, 50.0, 48.0}
    assert hover._fan_thrusts()[contract.WAIST_FRONT_FAN] == 48.0
    hover.status.roll_differential_n, hover.status.pitch_trim_n = -4.0, 1.5
    thrusts = hover._fan_thrusts()  # the waist pair keeps its trim's room
    assert thrusts[contract.WAIST_FRONT_FAN] == pytest.approx(50.0)
    assert thrusts[contract.WAIST_REAR_FAN] == pytest.approx(47.0)
    assert sum(thrusts.values()) == pytest.approx(4 * 48.0 - 2 * 1.5)


class ReferenceFilter:
    """The textbook Kalman filter, matrices written out, for the estimator to agree with."""

    def __init__(self, accel_sigma, range_sigma, bias_walk):
        self.x = np.zeros(3)
        self.p = np.diag([1.0, 1.0, 0.1])
        self.q_a, self.r, self.q_b = accel_sigma ** 2, range_sigma ** 2, bias_walk ** 2

    def predict(self, force, dt):
        f = np.array([[1, dt, -dt * dt / 2], [0, 1, -dt], [0, 0, 1]])
        b = np.array([dt * dt / 2, dt, 0.0])
        self.x = f @ self.x + b * (force - GRAVITY)
        q = self.q_a * np.outer(b, b) + np.diag([0.0, 0.0, self.q_b * dt])
        self.p = f @ self.p @ f.T + q

    def correct(self, z):
        h = np.array([[1.0, 0.0, 0.0]])
        s = (h @ self.p @ h.T)[0, 0] + self.r
        k = (self.p @ h.T)[:, 0] / s
        self.x = self.x + k * (z - self.x[0])
        self.p = (np.eye(3) - np.outer(k, h[0])) @ self.p


@settings(max_examples=60, deadline=None)
# failed an element-wise rtol of 1e-9 by round-off alone (1.95e-9 on the climb rate)
@example(steps=[(0.0, 0.015625, 0.25), (0.0, 0.015625, 0.0), (0.0, 0.015625, 0.25)],
         accel_sigma=0.5, range_sigma=0.0078125, walk=0.0625)
@given(st.lists(st.tuples(st.floats(-5.0, 5.0), st.floats(0.001, 0.02),
                          st.one_of(st.none(), st.floats(-0.25, 0.25))),
                min_size=1, max_size=40),
       st.floats(0.05, 2.0), st.floats(0.005, 0.1), st.floats(0.001, 0.1))
def test_the_estimate_is_the_textbook_kalman_filter(steps, accel_sigma, range_sigma, walk):
    """Every prediction and every fused reading (within the outlier gate) as the reference
    computes it, state and covariance."""
    estimator = HeightEstimator(accel_sigma, range_sigma, 10.0, 1.0, bias_walk_m_s3=walk)
    reference = ReferenceFilter(accel_sigma, range_sigma, walk)
    estimator.correct(0.7, 0)  # the first reading is the reference height
    stamp = 0
    for accel, dt, reading in steps:
        estimator.predict(GRAVITY + accel, dt)
        reference.predict(GRAVITY + accel, dt)
        stamp += round(dt * 1e9)
        if reading is not None:
            assert estimator.correct(0.7 + reading, stamp)
            reference.correct(reading)
            assert estimator.last_fused_ns == stamp
        assert_close_to_its_scale(estimator.x, reference.x)
        assert_close_to_its_scale(estimator.p, reference.p)


def assert_close_to_its_scale(actual, desired):
    """Equal to 1e-9 of the array's largest element: a small element that comes out of a
    cancellation (a climb rate corrected by a range sigma of 8 mm) carries the round-off of
    the large ones, so an element-wise relative tolerance would fail on the last bits."""
    np.testing.assert_allclose(actual, desired, rtol=0,
                               atol=1e-12 + 1e-9 * float(np.max(np.abs(desired))))


def test_the_estimator_s_bookkeeping():
    estimator = HeightEstimator(0.5, 0.03, 0.3, 0.3)
    assert not estimator.initialised and estimator.range_age_ns(5) is None
    assert not estimator.range_lost(10**12)  # no stream to lose yet
    estimator.predict(GRAVITY + 5.0, 0.1)  # nothing to predict from before a reading
    estimator.set_reference_here()
    assert estimator.x.tolist() == [0.0, 0.0, 0.0] and estimator.reference is None
    assert estimator.correct(0.6, 7) and estimator.initialised
    assert estimator.reference == 0.6 and estimator.range_age_ns(10) == 3
    assert estimator.counters == {'range_fused': 1, 'range_outliers': 0, 'range_no_reading': 0,
                                  'range_stuck': 0, 'range_wild': 0}
    estimator.predict(GRAVITY + 1.0, 0.1)
    estimator.predict(GRAVITY, 0.0)  # a repeat stamp: nothing moves
    assert estimator.height == pytest.approx(0.005) and estimator.climb_rate == pytest.approx(0.1)
    estimator.set_reference_here()  # here is zero now, at rest
    assert (estimator.height, estimator.climb_rate) == (0.0, 0.0)
    assert estimator.reference == pytest.approx(0.605)
    for k in range(9):  # nine outliers are dropped, the tenth moves the estimate
        assert not estimator.correct(0.605 + 0.31, 100 + k)
    assert estimator.last_fused_ns == 7 and estimator.counters['range_outliers'] == 9
    assert estimator.correct(0.605 + 0.31, 200) and estimator.height == pytest.approx(0.31)
    assert estimator.counters['range_outliers'] == 10 and estimator.last_fused_ns == 200
    assert not estimator.correct(0.605 + 0.31 + 0.31, 300)  # a fresh run of outliers
    assert estimator.correct(0.605 + 0.31 + 0.29, 301)  # inside the gate: fused, run reset
    for k in range(9):
        assert not estimator.correct(0.0, 400 + k)
    assert not estimator.correct(math.nan, 500)
    assert estimator.counters['range_no_reading'] == 1
    assert estimator.range_lost(301 + 300_000_001) and not estimator.range_lost(301 + 300_000_000)


def test_the_height_loop_in_every_direction():
    loop = HeightLoop(kp=2.0, ki=1.0, kd=0.5, max_accel_m_s2=3.0, integral_limit_m_s2=1.0)
    assert loop.acceleration(0.1, 0.2, 0.5) == pytest.approx(2.0 * 0.1 + 0.5 * 0.2 + 0.05)
    loop.saturated = -1  # at zero thrust: down is frozen, up is free
    loop.acceleration(-1.0, 0.0, 0.5)
    assert loop.integral == pytest.approx(0.05)
    loop.acceleration(1.0, 0.0, 0.5)
    assert loop.integral == pytest.approx(0.55)
    loop.saturated = 0
    loop.acceleration(1.0, 0.0, 0.5, integrate=False)  # the climb holds it
    assert loop.integral == pytest.approx(0.55)
    for _ in range(10):
        loop.acceleration(-1.0, 0.0, 1.0)
    assert loop.integral == -1.0
    assert loop.acceleration(-10.0, 0.0, 0.0) == -3.0
    loop.saturated = 1
    loop.reset()
    assert (loop.integral, loop.saturated) == (0.0, 0)
    assert collective_thrust(17.0, 0.0, 0.2) == pytest.approx(17.0 * GRAVITY / 0.5)  # floor


def test_the_bias_is_a_mean_at_first_then_a_running_one():
    damper = DriftDamper(0.1, 0.1)
    damper.calibrate(level(), (0.02, 0.0, GRAVITY), 0.004)
    damper.calibrate(level(), (0.04, 0.01, GRAVITY), 0.004)
    assert damper.bias == pytest.approx((0.03, 0.005))  # the plain mean of two
    for _ in range(2000):
        damper.calibrate(level(), (0.0, 0.0, GRAVITY), 0.004)
    assert damper.bias == pytest.approx((0.0, 0.0), abs=1e-6)
    weight = 1.0 - math.exp(-0.004 / 0.5)
    damper.calibrate(level(), (1.0, 0.0, GRAVITY), 0.004)
    assert damper.bias[0] == pytest.approx(weight, rel=1e-3)


def test_the_drift_velocity_leaks_and_the_lean_is_clamped_both_ways():
    damper = DriftDamper(1.0, 0.02, leak_time_s=2.0)
    damper.velocity = np.array([1.0, -1.0])
    damper.lean_roll.value, damper.lean_pitch.value = 0.0, 0.0
    roll, pitch = damper.update(level(), (0.0, 0.0, GRAVITY), 0.1)
    assert damper.velocity == pytest.approx((math.exp(-0.05), -math.exp(-0.05)))
    alpha = 1.0 - math.exp(-2.0 * math.pi * 1.0 * 0.1)
    assert pitch == pytest.approx(-0.02 * alpha) and roll == pytest.approx(-0.02 * alpha)
    damper.velocity = np.array([-1.0, 1.0])
    damper.lean_roll.value, damper.lean_pitch.value = 0.0, 0.0
    roll, pitch = damper.update(level(), (0.0, 0.0, GRAVITY), 0.1)
    assert pitch == pytest.approx(0.02 * alpha) and roll == pytest.approx(0.02 * alpha)


def test_the_edges_of_the_gates_and_the_defaults():
    """A beam exactly 60 deg off the vertical still measures; an innovation exactly at the
    gate is fused; the watchdog's edge; the documented defaults (bias walk 0.01 m/s^3, a
    60 s drift leak)."""
    slant = RangefinderMount((0.0, 0.0, 0.0), (math.sqrt(0.75), 0.0, -0.5))
    assert base_height(1.0, level(), slant) == pytest.approx(0.5)
    estimator = HeightEstimator(0.5, 0.03, 0.25, 2.0)
    assert estimator.bias_variance == pytest.approx(0.01 ** 2)
    estimator.correct(0.5, 0)
    assert estimator.correct(0.75, 1) and estimator.counters['range_outliers'] == 0
    assert estimator.counters['range_fused'] == 2
    estimator.correct(None, 2)
    estimator.correct(math.inf, 3)
    assert estimator.counters['range_no_reading'] == 2
    assert not estimator.range_lost(1 + 2_000_000_000) and estimator.range_lost(2 + 2_000_000_000)
    assert DriftDamper(0.1, 0.1).leak_time_s == 60.0


def test_a_heading_of_90_deg_turns_forward_onto_world_y():
    damper = DriftDamper(0.1, 1.0, leak_time_s=1e9)
    heading = tuple(quaternion_from_euler(0, 0, math.pi / 2))
    for k in range(750):  # pushed along the body's x, which is world +y
        roll, pitch = damper.update(heading, (0.5 if k < 250 else 0.0, 0.0, GRAVITY), 0.004)
    assert damper.velocity == pytest.approx((0.0, 0.5), abs=1e-6)
    assert pitch == pytest.approx(-0.05, rel=0.01) and roll == pytest.approx(0.0, abs=1e-6)


class PointMass:
    """The robot as a point mass on a flat floor, level: what its IMU and rangefinder read
    for the controller's fan commands. Enough for the mission's logic, not for attitude."""

    def __init__(self, controller, floor_kick=True):
        self.controller = controller
        self.mass = controller.model.total_mass
        self.z, self.v, self.k = 0.0, 0.0, 0
        self.floor_kick = floor_kick
        self.mount = controller.ranges.mount
        self.phases = []
        self.contact_ns = None  # the last arrival on the floor
        self.setpoints = []  # (phase, height setpoint) after every sample

    def step(self, thrust_n):
        dt = PERIOD_NS * 1e-9
        lift = sum(thrust_n.values()) * mean_lift(self.controller, imu(self.k))
        specific = lift / self.mass
        arriving = self.z > 0.0 and self.v < 0.0
        self.v += (specific - GRAVITY) * dt
        self.z += self.v * dt
        if self.z <= 0.0:  # the floor holds the robot up; arriving, the IMU feels the stop
            if arriving:
                self.contact_ns = (self.k + 1) * PERIOD_NS
            kick = -self.v / dt if self.floor_kick and arriving else 0.0
            specific = max(GRAVITY + kick, specific)
            self.z, self.v = 0.0, 0.0
        self.k += 1
        if self.k % 2 == 0:  # 125 Hz of readings, fused by stamp
            self.controller.range_received(self.k * PERIOD_NS, self.z - self.mount.position[2])
        return imu(self.k, specific)

    def fly(self, seconds):
        sample = imu(self.k)
        commands = self.controller.update(sample, sample.stamp_ns)
        for _ in range(round(seconds / (PERIOD_NS * 1e-9))):
            sample = self.step(commands.fan_thrusts_n)
            commands = self.controller.update(sample, sample.stamp_ns)
            status = self.controller.status
            self.setpoints.append((status.phase, status.height_setpoint_m, status.reason))
            if not self.phases or self.phases[-1][0] != status.phase:
                self.phases.append((status.phase, self.k * PERIOD_NS * 1e-9, self.z))
        return commands


def pitch_trim(controller, pitch_error, pitch_rate, dt, waist_share):
    """The trim the controller's PitchTrim gives in the controller's state now [N]."""
    return controller.attitude.trim.update(
        controller.mission, pitch_error, pitch_rate, dt, controller.thrust_n,
        controller.status.roll_differential_n, waist_share, controller.status.airborne,
        controller.altitude.flying_mass_kg)


def hover_controller(postures, robot_model, **config):
    controller = TvcController.with_overrides({'joint_states_timeout_s': 0.0, 'hover_time_s': 1.0,
                                'takeoff_delay_s': 0.0, **config},
                               postures, robot_model)
    controller.range_received(0, -controller.ranges.mount.position[2])
    controller.update(imu(0), 0)
    assert controller.arm(True, 0) == (True, 'armed')
    assert controller.takeoff() == (True, 'takeoff started')
    return controller


def test_the_hover_mission_climbs_holds_descends_touches_down_and_disarms(postures, robot_model):
    controller = hover_controller(postures, robot_model)
    robot = PointMass(controller)
    commands = robot.fly(12.0)
    phases = [p for p, _, _ in robot.phases]
    assert phases == [Phase.TAKEOFF, Phase.HOVER, Phase.LANDING, Phase.DISARMED]
    (_, _, _), (_, hover_t, hover_z), (_, landing_t, landing_z), (_, end_t, end_z) = robot.phases
    assert hover_z == pytest.approx(1.0, abs=0.1) and landing_t - hover_t == pytest.approx(1.0)
    assert landing_z == pytest.approx(1.0, abs=0.05) and end_z == 0.0
    assert controller.status.reason == 'landed: touched down, fans idle, disarmed'
    assert controller.status.touchdown_stamp_ns is not None
    assert set(commands.fan_thrusts_n.values()) == {0.0}
    # the descent: 0.3 m/s, then 0.15 m/s below the flare height; landing took about that
    assert end_t - landing_t == pytest.approx(0.7 / 0.3 + 0.3 / 0.15, abs=0.6)


def test_a_landing_too_soft_to_kick_is_found_by_the_stopped_descent(postures, robot_model):
    controller = hover_controller(postures, robot_model)
    robot = PointMass(controller, floor_kick=False)
    robot.fly(12.0)
    assert controller.status.phase == Phase.DISARMED
    assert controller.status.reason == 'landed: touched down, fans idle, disarmed'


def test_land_ends_an_endless_hover_and_a_land_before_liftoff_ramps_down(postures, robot_model):
    controller = hover_controller(postures, robot_model, hover_time_s=0.0)
    robot = PointMass(controller)
    robot.fly(6.0)
    assert controller.status.phase == Phase.HOVER  # 0 = until land
    assert controller.land() == (True, 'landing: descending at 0.3 m/s')
    robot.fly(8.0)
    assert controller.status.phase == Phase.DISARMED
    early = hover_controller(postures, robot_model)
    robot = PointMass(early)
    robot.fly(0.1)  # the thrust ramps up, not airborne yet
    assert early.land() == (True, 'landing: thrust ramps down')
    robot.fly(1.0)
    assert (early.status.phase, early.status.reason) == (Phase.ARMED, 'landed: thrust at zero')


def test_weak_fans_climb_saturated_and_the_integral_does_not_wind_up(postures, robot_model):
    controller = hover_controller(postures, robot_model, max_fan_thrust_n=44.0)
    robot = PointMass(controller)
    saturated = []
    for _ in range(40):
        robot.fly(0.1)
        saturated.append(controller.status.thrust_saturated)
    assert any(saturated)
    assert controller.altitude.loop.integral <= controller.config.height_integral_limit_m_s2


def test_the_lift_learner_finds_the_ratio_and_keeps_inside_its_bounds():
    mass, dt = 17.0, 0.004
    idle = LiftLearner(0.0, 0.08)
    learner = LiftLearner(0.5, 0.08)
    assert learner.gain == 1.0  # nothing learnt yet: the model
    learner.update(170.0, 170.0 * 1.06 / mass, mass, 0.0)  # no time passed: nothing
    assert learner.gain == 1.0
    for _ in range(round(3.0 / dt)):  # a robot 6 % light, or its fans 6 % strong
        learner.update(170.0, 170.0 * 1.06 / mass, mass, dt)
        idle.update(170.0, 170.0 * 1.06 / mass, mass, dt)
    assert learner.gain == pytest.approx(1.06, rel=0.001) and idle.gain == 1.0
    for ratio, bound in ((2.0, 1.25), (0.3, 0.8)):
        learner.reset()
        for _ in range(round(3.0 / dt)):
            learner.update(170.0, 170.0 * ratio / mass, mass, dt)
        assert learner.gain == bound


def test_the_lift_learner_does_not_take_the_fans_lag_for_a_lighter_robot():
    """A thrust step that the fans follow with their spool-up lag: the lag model keeps the
    gain near 1; without it, the 18 % step reads as a robot some 2 % off for a while."""
    mass, dt, lag = 17.0, 0.004, 0.08
    worst = {}
    for expected in (lag, 0.0):
        learner = LiftLearner(0.5, expected)
        actual = 170.0
        gains = []
        for k in range(round(2.0 / dt)):
            command = 170.0 if k * dt < 1.0 else 200.0
            actual += (command - actual) * dt / lag
            learner.update(command, actual / mass, mass, dt)
            gains.append(learner.gain)
        worst[expected] = max(abs(g - 1.0) for g in gains)
    assert worst[lag] < 0.002 and worst[0.0] > 0.015


def test_a_robot_lighter_than_its_model_climbs_to_its_height_not_past_it(postures, robot_model):
    """6 % light: on the model's weight alone the climb overshoots and the hover holds off
    its height while the I term (held in the climb) catches up; the lift learnt in the air
    takes both away."""
    flights = {}
    for learning_s in (0.0, 0.5):
        controller = hover_controller(postures, robot_model, lift_learning_time_s=learning_s,
                                      fan_time_constant_s=0.0, hover_time_s=3.0)
        robot = PointMass(controller)
        robot.mass *= 0.94
        heights = []
        for _ in range(600):
            robot.fly(0.01)
            heights.append((controller.status.phase, robot.z))
        hover = np.array([z for phase, z in heights if phase == Phase.HOVER])
        flights[learning_s] = (max(z for _, z in heights), float(np.sqrt(np.mean((hover - 1.0) ** 2))),
                               controller.altitude.lift.gain)
    (off_top, off_rms, off_gain), (on_top, on_rms, on_gain) = flights[0.0], flights[0.5]
    assert off_gain == 1.0 and on_gain == pytest.approx(1 / 0.94, rel=0.01)
    assert off_top > 1.10 and off_rms > 0.05
    assert on_top < 1.06 and on_rms < 0.02


def test_the_pitch_trim_starts_from_the_model_and_never_costs_lift(postures, robot_model):
    """Feed-forward: the pitch torque of four equal fans on flat feet over the waist fans'
    spacing, (4 x_c - 2 p_fx) / L by eq. (3); beyond the fans' room only while 5 % of the
    weight is spare."""
    joints = postures['P1'].joint_positions  # crouched: the CoM 17 mm ahead of the thrust
    com = robot_model.center_of_mass(joints)
    fan_x = robot_model.position(contract.LEFT_FOOT_FAN, joints)[0]
    spacing = (robot_model.position(contract.WAIST_FRONT_FAN, joints)
               - robot_model.position(contract.WAIST_REAR_FAN, joints))[0]
    controller = hover_controller(postures, robot_model, posture='P1')
    assert controller.attitude.trim.per_newton == pytest.approx((4 * com[0] - 2 * fan_x) / spacing)
    PointMass(controller).fly(0.1)  # the ramp: 9.6 N a fan, plenty of room
    assert controller.status.pitch_trim_n == pytest.approx(
        controller.attitude.trim.per_newton * controller.thrust_n)
    controller.thrust_n, controller.status.roll_differential_n = 49.0, 1.0
    controller.attitude.trim.learned_n = 5.0  # asks for more than the lift margin allows
    weight = robot_model.total_mass * GRAVITY
    level = (0.0, 0.0, 0.004, 1.0)  # pitch error, rate, dt, waist share: no PD part
    assert pitch_trim(controller, *level) == 2 * 1.0 - 1.0  # standing: the fans' room only
    controller.status.airborne = True
    assert pitch_trim(controller, *level) == pytest.approx(
        2 * 1.0 - 1.0 + (4 * 49.0 - 1.05 * weight) / 2)
    controller.thrust_n = 40.0  # hover: all the room it needs, up to max_pitch_trim_n
    controller.status.roll_differential_n = 0.0
    controller.attitude.trim.learned_n = 30.0
    assert pitch_trim(controller, *level) == controller.config.max_pitch_trim_n == 20.0
    controller.attitude.trim.learned_n = -30.0
    assert pitch_trim(controller, *level) == -20.0
    controller.status.roll_differential_n = 2.0  # the front fan's room, 10 N, less the roll's
    assert pitch_trim(controller, *level) == -18.0


def test_the_pitch_trim_costs_lift_only_down_to_the_weight_learnt_in_the_air(
        postures, robot_model):
    """The lift margin is kept against the weight the robot shows in the air, the model's
    over the lift learnt there. On the model's weight alone, seed 3's hover trials 49 and
    92 (5 and 8.5 % heavy, 2026-12-20) spent their margin on the trim and could not climb
    to the height in time."""
    controller = hover_controller(postures, robot_model)
    controller.thrust_n, controller.status.roll_differential_n = 49.0, 1.0
    controller.status.airborne = True
    controller.attitude.trim.learned_n = 20.0  # asks for more than the lift margin allows
    level = (0.0, 0.0, 0.004, 1.0)  # pitch error, rate, dt, waist share: no PD part
    weight = robot_model.total_mass * GRAVITY
    assert pitch_trim(controller, *level) == pytest.approx(
        2 * 1.0 - 1.0 + (4 * 49.0 - 1.05 * weight) / 2)
    lift = 4 * 49.0
    for _ in range(5000):  # 20 s of a robot 6 % heavier than its model (or its fans weaker)
        controller.altitude.lift.update(lift, 0.94 * lift / robot_model.total_mass,
                               robot_model.total_mass, 0.004)
    assert controller.altitude.lift.gain == pytest.approx(0.94, abs=1e-3)
    assert pitch_trim(controller, *level) == pytest.approx(
        2 * 1.0 - 1.0 + (4 * 49.0 - 1.05 * weight / controller.altitude.lift.gain) / 2)


def test_the_learnt_pitch_trim_stops_where_the_fans_stop(postures, robot_model):
    """Hover mission: what the feet hold, the waist fans learn, but not beyond the trim the
    fans can give. Seed 3's hover campaign, 2026-12-17: a trim wound up at hover thrust came
    free at once when the descent's lower thrust widened the limit, and kicked 11 robots
    past 2 deg of pitch there."""
    controller = hover_controller(postures, robot_model)
    controller.thrust_n, controller.status.roll_differential_n = 44.0, 0.0
    controller.status.airborne = True
    level = (0.0, 0.0, 0.004, 1.0)  # pitch error, rate, dt, waist share: no PD part
    weight = robot_model.total_mass * GRAVITY
    limit = 2 * (50.0 - 44.0) + (4 * 44.0 - 1.05 * weight) / 2  # the front fan's room, spare lift
    feedforward = controller.attitude.trim.flight_per_newton * 44.0
    assert 0.0 < feedforward < limit
    for _ in range(1000):  # the feet hold a pitch the whole time: learning goes on
        assert pitch_trim(controller, *level) <= limit
        controller.attitude.trim.learn(0.1)
    assert controller.attitude.trim.learned_n == pytest.approx(limit - feedforward, abs=0.1)
    assert pitch_trim(controller, *level) == pytest.approx(limit, abs=0.1)
    controller.attitude.trim.learn(-0.1)  # back inside: taken at once
    assert controller.attitude.trim.learned_n == pytest.approx(limit - feedforward - 0.1, abs=0.1)
    controller.thrust_n = 40.0  # into the descent: the limit widens, the trim stays
    assert pitch_trim(controller, *level) == pytest.approx(
        limit - feedforward + controller.attitude.trim.flight_per_newton * 40.0, abs=0.2)
    for _ in range(1000):  # with room, it learns on to max_pitch_trim_n
        pitch_trim(controller, *level)
        controller.attitude.trim.learn(0.1)
    assert controller.attitude.trim.learned_n == pytest.approx(
        20.0 - controller.attitude.trim.flight_per_newton * 40.0, abs=0.1)


def test_the_feet_striking_the_floor_end_the_flight_at_once(postures, robot_model):
    controller = hover_controller(postures, robot_model, touchdown_time_s=5.0)
    robot = PointMass(controller)
    robot.fly(12.0)
    assert controller.status.phase == Phase.DISARMED
    assert controller.status.touchdown_stamp_ns - robot.contact_ns <= 2 * PERIOD_NS
    reasons = [r for _, _, r in robot.setpoints]
    assert 'hovering at 1.0 m' in reasons and 'landing after 1.0 s of hover' in reasons
    assert 'touched down: fans ramp down' in reasons


def test_a_stopped_descent_ends_it_after_touchdown_time_s(postures, robot_model):
    controller = hover_controller(postures, robot_model, touchdown_accel_m_s2=50.0,
                                  touchdown_time_s=0.2)
    robot = PointMass(controller, floor_kick=False)
    robot.fly(12.0)
    assert controller.status.phase == Phase.DISARMED
    waited = (controller.status.touchdown_stamp_ns - robot.contact_ns) * 1e-9
    assert 0.2 <= waited <= 0.8  # the lead builds up, then touchdown_time_s
    stopped_for = controller.status.touchdown_stamp_ns - controller.mission.touchdown.since_ns
    assert stopped_for == 200_000_000  # exactly touchdown_time_s, on the 4 ms sample grid


def test_the_setpoint_climbs_slows_down_descends_and_flares(postures, robot_model):
    controller = hover_controller(postures, robot_model)
    robot = PointMass(controller)
    robot.fly(12.0)
    dt = PERIOD_NS * 1e-9
    rates = [(phase, (b - a) / dt, a) for (phase, a, _), (_, b, _) in
             zip(robot.setpoints, robot.setpoints[1:]) if a is not None and b is not None]
    climbing = [(r, sp) for phase, r, sp in rates if phase == Phase.TAKEOFF]
    assert climbing[0][0] == pytest.approx(0.6)
    late = [(r, sp) for r, sp in climbing if sp > 0.9]
    assert all(r == pytest.approx(2.0 * (1.0 - sp), rel=1e-6) for r, sp in late)
    descending = [r for phase, r, _ in rates if phase == Phase.LANDING]
    assert min(descending) == pytest.approx(-0.3) and max(descending) <= 0.0
    assert any(r == pytest.approx(-0.15) for r in descending)
    assert min(sp for _, sp, _ in robot.setpoints if sp is not None) >= -0.5


def test_a_steady_hover_is_not_saturated_and_the_lift_follows_tilt_and_feet(postures,
                                                                           robot_model):
    controller = hover_controller(postures, robot_model, hover_time_s=0.0)
    robot = PointMass(controller)
    robot.fly(5.0)
    assert controller.status.phase == Phase.HOVER and not controller.status.thrust_saturated
    assert controller.altitude.loop.saturated == 0
    controller._feet = (0.3, -0.1)
    pitch = 0.2
    sample = ImuSample(0, level(pitch=pitch), (0.0, 0.0, 0.0), (0.0, 0.0, GRAVITY))
    expected = (2 * math.cos(pitch) + math.cos(pitch + 0.3) + math.cos(pitch - 0.1)) / 4
    assert mean_lift(controller, sample) == pytest.approx(expected)
    sample = ImuSample(0, level(roll=0.2), (0.0, 0.0, 0.0), (0.0, 0.0, GRAVITY))
    expected = math.cos(0.2) * (2 + math.cos(0.3) + math.cos(0.1)) / 4
    assert mean_lift(controller, sample) == pytest.approx(expected)


def test_range_readings_repeat_and_overflow(postures, robot_model):
    controller = TvcController.with_overrides({'joint_states_timeout_s': 0.0}, postures, robot_model)
    controller.range_received(5, 0.6)
    controller.range_received(5, 0.7)  # a repeat of stamp 5: ignored
    controller.range_received(4, 0.8)  # older: ignored
    assert controller.ranges.pending == [(5, 0.6)]
    for k in range(6, 206):
        controller.range_received(k, 0.6)
    assert len(controller.ranges.pending) == 100 and controller.ranges.pending[0][0] == 106


def test_the_ankle_efforts_standing_show_how_far_the_com_sits_ahead(postures, robot_model):
    """The URDF's own CoM gives the efforts it predicts; 1.7 N m more is 10 mm ahead."""
    from jethr2_control.standing_com import StandingCom
    from jethr2_msgs_py.contract import GRAVITY as G
    com = StandingCom(robot_model, postures['P1'].joint_positions)
    assert com.offset_m(0.0) is None
    level = com.expected_effort(0.0)
    assert 0.5 < level < 2.0  # the sim's 1.12 N m at the URDF's CoM
    ahead = G * robot_model.total_mass * 0.010  # 10 mm ahead, all of it above the ankles
    for noise in (-0.3, 0.3, -0.3, 0.3):  # averaged
        com.update(level + ahead + noise, 0.004)
    assert com.offset_m(0.0) == pytest.approx(0.010)
    tilted = StandingCom(robot_model, postures['P1'].joint_positions)
    tilted.update(tilted.expected_effort(0.05), 0.004)  # a sloped floor is no error
    assert tilted.offset_m(0.05) == pytest.approx(0.0, abs=1e-12)
    tilted.update(math.nan, 0.004)  # ignored
    assert tilted.samples == 1
    wrong = StandingCom(robot_model, postures['P1'].joint_positions)
    wrong.update(level + 100.0, 0.004)  # 0.6 m: a bad reading, not a CoM
    assert wrong.offset_m(0.0) is None


def test_balance_warns_standing_when_the_fans_cannot_trim_the_com_for_a_hover(
        postures, robot_model):
    def controller(**config):
        return TvcController.with_overrides(config, postures, robot_model)
    c = controller()
    nominal = c.attitude.trim.balance(0.0)
    assert nominal.warning() is None and nominal.move_m == 0.0
    ahead = 0.045  # beyond the campaigns' 3 sigma: it drifts and tips over on touchdown
    paper = c.attitude.trim.balance(ahead)
    assert paper.needed_n > paper.available_n
    assert 'further back' in paper.warning() and paper.move_m < -0.010
    moved = c.attitude.trim.balance(ahead + paper.move_m)  # the move it asks for gives the margin, no more
    assert moved.available_n - moved.needed_n == pytest.approx(c.config.balance_margin_n)
    assert c.attitude.trim.balance(ahead + paper.move_m - 1e-4).warning() is None  # 0.1 mm more
    assert 'further forward' in c.attitude.trim.balance(-0.080).warning()
    # what the fans have: their room under the top at hover thrust, plus the lean's share
    assert controller(max_lean_deg=0.0).attitude.trim.balance(0.0).available_n < nominal.available_n
    assert controller(max_fan_thrust_n=46.0).attitude.trim.balance(0.0).available_n < nominal.available_n
    # the trim needed is the weight feed-forward's at hover thrust (eq. 3)
    hover_n = robot_model.total_mass * GRAVITY / 4
    spacing = (robot_model.position(contract.WAIST_FRONT_FAN, {})
               - robot_model.position(contract.WAIST_REAR_FAN, {}))[0]
    assert paper.needed_n - nominal.needed_n == pytest.approx(4 * ahead / spacing * hover_n)


def test_the_flight_is_weighed_with_the_com_the_ankles_showed_at_the_takeoff_command(
        postures, robot_model):
    """In the air the ankle efforts carry the feet's own loads: the balance and the CoM shown
    stay those the takeoff started with; the paper mission has no balance to weigh."""
    ahead = GRAVITY * robot_model.total_mass * 0.036  # the paper build's CoM
    for mission in ('hover', 'paper'):
        c = TvcController.with_overrides({'joint_states_timeout_s': 0.0, 'takeoff_delay_s': 0.0,
                           'mission': mission}, postures, robot_model)
        assert c.com_ahead_of_model_m() is None and c.balance_now() is None
        c.range_received(0, -c.ranges.mount.position[2])
        half = (c.standing_com.expected_effort(0.0) + ahead) / 2
        c.update(imu(0), 0)
        for k in range(5):
            c.joint_states_received(k * PERIOD_NS, (half, half), k * PERIOD_NS)
        assert c.com_ahead_of_model_m() == pytest.approx(0.036)
        if mission == 'paper':
            assert c.balance_now() is None
            continue
        assert c.balance_now() == c.attitude.trim.balance(c.com_ahead_of_model_m())
        assert c.balance_now().warning() is not None
        assert c.arm(True, 0)[0] and c.takeoff()[0]
        c.update(imu(6), 6 * PERIOD_NS)  # the takeoff starts here
        assert c.status.phase == Phase.TAKEOFF
        pitched = ImuSample(7 * PERIOD_NS, level(pitch=0.1), (0.0, 0.0, 0.0), (0.0, 0.0, GRAVITY))
        c.update(pitched, 7 * PERIOD_NS)  # what the ankles now show is not a CoM
        assert c.standing_com.offset_m(0.1) != pytest.approx(0.036, abs=1e-3)
        assert c.com_ahead_of_model_m() == pytest.approx(0.036)
        assert c.balance_now().warning() is not None


def test_the_measured_com_moves_the_waist_fans_trim_from_the_takeoff_command_on(
        postures, robot_model):
    ahead = GRAVITY * robot_model.total_mass * 0.010  # what 10 mm ahead adds to the efforts
    flown = {}
    for measure in (True, False):
        c = TvcController.with_overrides({'joint_states_timeout_s': 0.0, 'com_from_ankle_efforts': measure,
                           'takeoff_delay_s': 0.0},
                          postures, robot_model)
        c.range_received(0, -c.ranges.mount.position[2])
        half = (c.standing_com.expected_effort(0.0) + ahead) / 2
        c.update(imu(0), 0)
        for k in range(5):  # standing; a resend (the same stamp) is no new sample
            c.joint_states_received(0, (half, half), k * PERIOD_NS)
            c.joint_states_received(0, (half + 50.0, half), k * PERIOD_NS)
        assert c.standing_com.samples == (5 if measure else 0)
        assert c.arm(True, 0)[0] and c.takeoff()[0]
        c.joint_states_received(6 * PERIOD_NS, (half + 50.0, half), 6 * PERIOD_NS)  # flying
        PointMass(c).fly(0.1)  # the ramp, level
        flown[measure] = c
    assert flown[True].status.com_offset_m == pytest.approx(0.010)
    assert flown[False].status.com_offset_m is None
    spacing = (robot_model.position(contract.WAIST_FRONT_FAN, {})
               - robot_model.position(contract.WAIST_REAR_FAN, {}))[0]
    assert flown[True].status.pitch_trim_n - flown[False].status.pitch_trim_n == pytest.approx(
        4 * 0.010 / spacing * flown[True].thrust_n)


def test_a_range_reading_that_comes_after_its_sample_is_fused_as_it_arrives(postures, robot_model):
    """A paused plant sends no next sample (and, answered, no resend): a reading that came
    in after the sample it is due at must still let the hover mission arm."""
    controller = TvcController.with_overrides({'joint_states_timeout_s': 0.0}, postures, robot_model)
    controller.update(imu(1), PERIOD_NS)
    controller.range_received(2 * PERIOD_NS, -controller.ranges.mount.position[2])
    assert not controller.height.initialised  # due at a later sample: it waits for it
    controller.range_received(0, -controller.ranges.mount.position[2])
    assert not controller.height.initialised  # older than the newest reading: a repeat
    late = TvcController.with_overrides({'joint_states_timeout_s': 0.0}, postures, robot_model)
    late.update(imu(1), PERIOD_NS)
    late.range_received(0, -late.ranges.mount.position[2])
    assert late.height.initialised
    assert late.arm(True, PERIOD_NS) == (True, 'armed')


def hovering(screen, height_m=1.0):
    """An estimator that has fused readings at height_m, 250 Hz IMU, 100 Hz range."""
    estimator = HeightEstimator(0.5, 0.03, 0.3, 0.3, screen=screen)
    estimator.correct(0.0, 0)
    estimator.x[0] = height_m
    return estimator


def climbing_past_a_stuck_sensor(screen):
    """Climbing at 0.5 m/s from 1 m; the sensor shows the truth for 0.1 s, then sticks
    for 0.7 s. The estimator and the last stamp."""
    estimator = hovering(screen)
    estimator.x[1] = 0.5
    now = 0
    for step in range(1, 200):
        estimator.predict(GRAVITY, 0.004)
        now = step * 4_000_000
        if step % 2 == 0:  # 100 Hz readings, to the centimetre
            distance = round(1.0 + 0.5 * 0.004 * min(step, 26), 2)
            estimator.correct(distance, now, distance)
    return estimator, now


def test_a_reading_stuck_in_the_air_is_taken_back_and_not_fused_until_it_changes():
    believed, _ = climbing_past_a_stuck_sensor(RangeScreen(0.0, 0.05, 1.0))
    assert believed.climb_rate < 0.3  # the stuck readings pull the climb rate down
    estimator, now = climbing_past_a_stuck_sensor(RangeScreen(0.5, 0.05, 1.0))
    assert estimator.range_problem == 'stuck' and estimator.counters['range_stuck'] > 0
    # taken back to the run's first reading: the IMU's climb rate is back, the reading lost
    assert estimator.climb_rate == pytest.approx(0.5, abs=0.05)
    # (1.05 m from step 24 on, to the centimetre)
    assert estimator.last_fused_ns == 24 * 4_000_000 and estimator.range_lost(now)
    assert estimator.correct(1.5, now + 1, 1.5)  # a new distance is believed again
    assert estimator.range_problem == ''


def test_a_still_hover_on_one_reading_is_no_stuck_sensor():
    estimator = hovering(RangeScreen(0.1, 0.05, 1.0))
    for step in range(1, 200):
        estimator.predict(GRAVITY, 0.004)
        if step % 2 == 0:
            assert estimator.correct(1.0, step * 4_000_000, 1.0)
    assert estimator.range_problem == ''


def test_standing_still_on_one_reading_is_no_stuck_sensor():
    estimator = hovering(RangeScreen(0.1, 0.0, 1.0), height_m=0.0)
    for step in range(1, 200):
        estimator.predict(GRAVITY, 0.004)
        assert estimator.correct(0.0, step * 10_000_000, 0.25)
    assert estimator.range_problem == ''


def test_a_wild_rangefinder_is_not_fused_until_its_outliers_fall_back():
    screen = RangeScreen(0.0, 0.0, 0.2)
    estimator = hovering(screen)
    for step in range(1, 60):  # every third reading wild: a third beyond the fifth allowed
        estimator.correct(5.0 if step % 3 == 0 else 1.0, step * 10_000_000, None)
    assert estimator.range_problem == 'wild' and estimator.counters['range_wild'] > 0
    assert not estimator.correct(1.0, 61 * 10_000_000, None)
    for step in range(62, 130):  # good readings again: the share falls back under the limit
        estimator.correct(1.0, step * 10_000_000, None)
    assert estimator.range_problem == '' and estimator.correct(1.0, 131 * 10_000_000, None)
