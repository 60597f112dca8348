"""The supervisor alone: the phase it decides, every failsafe trigger and its action, the
arming refusals, the IMU screen and the missions' events; no controller around it."""
import math

import pytest

from jethr2_control.config import ControllerConfig
from jethr2_control.supervisor import (
    ACTION_RAMPS,
    FAILSAFES,
    IMU_STALE,
    NO_IMU_YET,
    NO_JOINT_STATES,
    NO_RANGE_YET,
    TRANSITIONS,
    Action,
    MissionEvent,
    Phase,
    Refusal,
    Supervisor,
    Trigger,
)
from jethr2_msgs_py.rotations import quaternion_from_euler
from jethr2_msgs_py.samples import ImuSample

PERIOD_NS = 4_000_000
CONFIG = ControllerConfig(joint_states_timeout_s=0.0, takeoff_delay_s=0.0)


def sample(k=0, roll=0.0, pitch=0.0):
    return ImuSample(k * PERIOD_NS, tuple(quaternion_from_euler(roll, pitch, 0.0)),
                     (0.0, 0.0, 0.0), (0.0, 0.0, 9.81))


def flying(config=CONFIG):
    s = Supervisor(config)
    s.accepted(0)
    assert s.arm(True, lambda: None) == (True, 'armed')
    s.set_phase(Phase.TAKEOFF, 'takeoff')
    s.status.airborne = True
    return s


def test_every_trigger_has_an_action_and_every_action_but_the_landing_a_ramp():
    assert set(FAILSAFES) == set(Trigger)
    # the landings fly on their laws, a ride-through on the last commands
    assert set(ACTION_RAMPS) == set(Action) - {Action.LAND, Action.EMERGENCY_DESCENT,
                                               Action.RIDE_THROUGH}
    assert {ACTION_RAMPS[f.action](CONFIG) for f in FAILSAFES.values()
            if f.action in ACTION_RAMPS} == {40.0, 400.0}


def test_an_imu_gap_is_ridden_through_and_a_longer_silence_fails_safe_on_the_callers_clock():
    s = flying()
    timeout_ns = round(CONFIG.imu_timeout_s * 1e9)
    ride_ns = round(CONFIG.imu_ride_through_s * 1e9)
    assert s.watchdog(timeout_ns) is None  # exactly the timeout: not beyond it
    assert s.watchdog(timeout_ns + 1) == 0.0 and s.riding_through
    assert s.phase == Phase.TAKEOFF and s.status.counters['failsafes'] == 0
    assert (s.status.fault_trigger, s.status.fault_stamp_ns) == ('imu_gap', timeout_ns + 1)
    assert s.watchdog(ride_ns) == 0.0 and s.status.counters['imu_gaps'] == 1  # one gap
    s.accepted(ride_ns)  # samples again: handed back to the laws
    assert not s.riding_through and s.watchdog(ride_ns + 1) is None
    assert s.watchdog(2 * ride_ns + 2) == 0.0  # beyond the ride-through: the failsafe
    assert s.phase == Phase.FAILSAFE and s.failsafe_ramp_n_per_s == 40.0
    assert s.status.failsafe_reason == 'no IMU sample for 50.0 ms'
    assert s.status.fault_trigger == 'imu_gap'  # the flight's first
    assert s.watchdog(2 * ride_ns + 2 + PERIOD_NS) == pytest.approx(0.004)
    assert s.status.counters['failsafes'] == 1  # entered once
    assert s.ramp_failsafe(0.1, 0.004) == 0.0 and s.phase == Phase.DISARMED


def test_a_run_of_invalid_imu_samples_in_flight_fails_safe():
    s = flying()
    wild = ImuSample(PERIOD_NS, (0.0, 0.0, 0.0, 1.0), (1e6, 0.0, 0.0), (0.0, 0.0, 9.81))
    nan = ImuSample(PERIOD_NS, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (math.nan, 0.0, 9.81))
    for k in range(CONFIG.imu_garbage_samples - 1):
        assert s.screen(wild if k % 2 else nan, PERIOD_NS, None).kind == Refusal.INVALID
    assert s.phase == Phase.TAKEOFF
    s.accepted(PERIOD_NS)  # a good one between: the run starts again
    for _ in range(CONFIG.imu_garbage_samples):
        s.screen(wild, PERIOD_NS, None)
    assert s.phase == Phase.FAILSAFE and s.status.fault_trigger == 'imu_garbage'
    assert s.status.failsafe_reason == '3 IMU samples in a row invalid'


def test_frozen_imu_values_newly_stamped_fail_safe_in_flight_only():
    s = flying()
    frozen_periods = math.ceil(CONFIG.imu_frozen_s * 1e9 / PERIOD_NS)
    s.check_frozen(sample(1), sample(0))
    assert s.phase == Phase.TAKEOFF  # one repeat is no freeze yet
    s.check_frozen(sample(2, roll=0.01), sample(1))  # a value moved: the count starts again
    for k in range(2, 2 + frozen_periods):
        s.check_frozen(sample(k + 1, roll=0.01), sample(k, roll=0.01))
    assert s.phase == Phase.FAILSAFE and s.status.fault_trigger == 'imu_frozen'
    standing = Supervisor(CONFIG)
    for k in range(3 * frozen_periods):
        standing.check_frozen(sample(k + 1), sample(k))
    assert standing.phase == Phase.DISARMED  # standing still on a test stand is no fault


def test_the_watchdog_is_quiet_standing_and_before_a_stream():
    s = Supervisor(CONFIG)
    assert s.watchdog(10**12) is None  # no stream to lose yet
    s.accepted(0)
    assert s.watchdog(10**12) is None and s.phase == Phase.DISARMED


def test_the_attitude_beyond_its_limit_for_its_time_cuts():
    s = flying()
    beyond = math.radians(CONFIG.attitude_limit_deg + 1.0)
    s.check_attitude(beyond, 0.0, 0)
    s.check_attitude(beyond, 0.0, 99_000_000)
    assert s.phase == Phase.TAKEOFF  # not for attitude_limit_time_s yet
    s.check_attitude(0.0, 0.0, 99_500_000)  # back within: the count starts again
    s.check_attitude(0.0, beyond, 100_000_000)
    s.check_attitude(0.0, beyond, 200_000_000)
    assert s.phase == Phase.FAILSAFE and s.failsafe_ramp_n_per_s == 400.0
    assert s.status.reason.startswith('failsafe: attitude roll 0.0 pitch 46.0 deg')


class Range:
    """A height estimator's range health, as the test sets it."""

    def __init__(self, lost, problem=''):
        self.lost = lost
        self.range_problem = problem

    def range_lost(self, now_ns):
        return self.lost

    def range_age_ns(self, now_ns):
        return 400_000_000


def test_a_lost_rangefinder_lands_only_airborne_in_a_flying_phase():
    s = flying()
    s.status.airborne = False
    s.check_range(Range(True), 0)
    assert s.phase == Phase.TAKEOFF
    s.status.airborne = True
    s.check_range(Range(False), 0)
    assert s.phase == Phase.TAKEOFF
    s.check_range(Range(True), 0)
    assert s.phase == Phase.LANDING and s.status.failsafe_reason == (
        'no altimeter/range reading fused for 400 ms')


def test_a_stuck_rangefinder_lands_and_says_why():
    s = flying()
    s.status.airborne = True
    s.check_range(Range(True, 'stuck'), 0)
    assert s.phase == Phase.LANDING and s.status.failsafe_action == Action.LAND.value
    assert s.status.failsafe_reason.endswith('(the rangefinder is stuck)')


@pytest.mark.parametrize('event, phase', sorted(TRANSITIONS.items(), key=lambda e: e[0].value))
def test_each_mission_event_leads_where_the_table_says(event, phase):
    s = flying()
    s.mission_event(event, 'why')
    assert s.phase == phase and s.status.reason == 'why'
    assert s.status.airborne == (phase not in (Phase.DISARMED, Phase.ARMED))


def test_arming_refusals_in_order():
    s = Supervisor(ControllerConfig(joint_states_timeout_s=0.5))
    assert s.arming_problem(None, 0, False) == NO_IMU_YET
    s.accepted(0)
    assert s.arming_problem(sample(), 10**9, False) == IMU_STALE
    assert s.arming_problem(sample(), 0, False).startswith(NO_JOINT_STATES)
    s.last_joint_states_ns = 0
    assert s.arming_problem(sample(), 0, True).startswith(NO_RANGE_YET)
    assert s.arming_problem(sample(roll=0.9), 0, False) == 'attitude beyond 45.0 deg'
    assert s.arming_problem(sample(pitch=0.2), 0, False).startswith('not standing upright')
    assert s.arming_problem(sample(), 0, False) is None


def test_the_e_stop_latches_and_arming_waits_for_its_release():
    s = flying()
    s.set_emergency_stop(True)
    assert s.phase == Phase.EMERGENCY_STOP and not s.status.airborne
    assert s.arm(True, lambda: None) == (False, 'emergency stop is active: release it first')
    s.set_emergency_stop(False)
    assert s.phase == Phase.EMERGENCY_STOP  # released, still latched until armed again
    assert s.arm(True, lambda: None) == (True, 'armed')


def test_takeoff_counts_down_in_stamps_and_land_needs_a_flight():
    s = Supervisor(ControllerConfig(joint_states_timeout_s=0.0, takeoff_delay_s=0.5))
    assert s.land() == (False, 'land needs the takeoff or hover phase, not disarmed')
    s.accepted(0)
    s.arm(True, lambda: None)
    assert s.takeoff(sample(10)) == (True, 'takeoff in 0.5 s: standing still meanwhile', False)
    assert s.takeoff(sample(11)) == (True, 'takeoff already counting down', False)
    assert not s.takeoff_due(10 * PERIOD_NS + 499_999_999) and s.takeoff_due(10 * PERIOD_NS + 5 * 10**8)
    s.set_phase(Phase.TAKEOFF, 'takeoff')
    assert s.takeoff_due_ns is None and s.land() == (True, 'landing')


def test_the_screen_refuses_and_counts_each_kind():
    s = Supervisor(CONFIG)
    bad = ImuSample(0, (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 9.81))
    assert s.screen(bad, 0, None).kind == Refusal.INVALID
    assert s.screen(sample(1000), 0, None).kind == Refusal.STAMP
    assert s.screen(sample(1), PERIOD_NS, sample(2)).kind == Refusal.OUT_OF_ORDER
    assert s.screen(sample(2), 2 * PERIOD_NS, sample(2)) is None  # a repeat steps again
    assert [s.status.counters[k.value] for k in Refusal] == [1, 1, 1]


def test_an_idle_phase_clears_the_differences_and_the_watchdog_needs_a_stream():
    s = flying()
    s.status.roll_differential_n, s.status.pitch_trim_n = 3.0, -2.0
    s.mission_event(MissionEvent.HOVER_DONE, 'landing')  # a flying phase keeps them
    assert (s.status.roll_differential_n, s.status.pitch_trim_n) == (3.0, -2.0)
    s.mission_event(MissionEvent.TOUCHED_DOWN, 'landed')
    assert (s.status.roll_differential_n, s.status.pitch_trim_n) == (0.0, 0.0)
    fresh = Supervisor(CONFIG)
    fresh.set_phase(Phase.TAKEOFF, 'takeoff')
    assert fresh.watchdog(10**12) is None  # no sample ever: no stream to lose


def test_the_countdown_ends_on_the_stamp_to_the_nanosecond_and_upright_includes_the_limit():
    s = Supervisor(ControllerConfig(joint_states_timeout_s=0.0, takeoff_delay_s=0.7))
    s.accepted(0)
    s.arm(True, lambda: None)
    s.takeoff(sample(0))
    assert s.takeoff_due_ns == 700_000_000 and s.status.reason == 'armed: takeoff in 0.7 s'
    limit = math.radians(CONFIG.max_standing_tilt_deg)
    assert s.arming_problem(sample(roll=limit), 0, False) is None
