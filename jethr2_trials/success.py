"""What counts as a successful flight in a campaign: one rule per mission, judged from the
metrics of jethr2_trials.analysis (ground truth), and the missions' fixed setpoints that
the rules are written for. No ROS here."""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from jethr2_sim.faults import Fault

HOVER_HEIGHT_M = 1.0
HOVER_TIME_S = 3.0
DURATION_S = {'paper': 4.0, 'hover': 12.0}  # from the fans' start, as takeoff_trial's


@dataclass(frozen=True)
class Rule:
    text: str
    metrics: tuple[str, ...]  # the judged metrics, campaign.csv columns
    attitude: tuple[str, ...]  # the metrics whose largest is the trial's worst attitude
    check: Callable[[dict], str | None]  # metrics -> None, or why the trial failed


def _paper_failure(m: dict) -> str | None:
    if m['liftoff_time_s'] is None:
        return 'no liftoff'
    if m['failsafes']:
        return 'failsafe'
    if m.get('max_height_within_2s_m') is None or m['max_height_within_2s_m'] < 1.0:
        return 'below 1.0 m 2 s after liftoff'
    for angle, limit in (('roll', 10.0), ('pitch', 5.0), ('yaw', 10.0)):
        if m[f'{angle}_abs_max_within_2s_deg'] > limit:
            return f'|{angle}| beyond {limit:g} deg'
    return None


def _hover_failure(m: dict) -> str | None:
    if m['liftoff_time_s'] is None:
        return 'no liftoff'
    if m['failsafes']:
        return 'failsafe'
    if m.get('time_to_hover_height_s') is None or m['time_to_hover_height_s'] > 4.0:
        return 'not within 5 cm of the height within 4 s'
    if m['hover_rms_height_error_m'] > 0.05:
        return 'hover RMS height error beyond 5 cm'
    if m['touchdown_vertical_speed_m_s'] is None:
        return 'no touchdown'
    for angle, limit in (('roll', 2.0), ('pitch', 2.0), ('yaw', 5.0)):
        if m[f'{angle}_abs_max_flight_deg'] > limit:
            return f'|{angle}| beyond {limit:g} deg in flight'
    if m['touchdown_vertical_speed_m_s'] > 0.5:
        return 'touchdown faster than 0.5 m/s'
    if abs(m['roll_final_deg']) > 5.0 or abs(m['pitch_final_deg']) > 5.0:
        return 'not upright at the end'
    if m['final_fan_thrust_max_n'] != 0.0:
        return 'fans still running at the end'
    return None


RULES = {
    'paper': Rule(
        'at least 1.0 m within 2 s of liftoff; |roll| <= 10 deg, |pitch| <= 5 deg and '
        '|yaw| <= 10 deg in those 2 s; no failsafe',
        ('liftoff_time_s', 'max_height_within_2s_m', 'roll_abs_max_within_2s_deg',
         'pitch_abs_max_within_2s_deg', 'yaw_abs_max_within_2s_deg', 'failsafes'),
        ('roll_abs_max_within_2s_deg', 'pitch_abs_max_within_2s_deg'),
        _paper_failure),
    'hover': Rule(
        'issue 11: within 5 cm of 1.0 m within 4 s of liftoff; RMS height error <= 5 cm over '
        'the 3 s hover; |roll|, |pitch| <= 2 deg and |yaw| <= 5 deg from 1 s after liftoff to '
        'touchdown; touchdown at <= 0.5 m/s; upright (|roll|, |pitch| <= 5 deg) and every fan '
        'at 0 at the end; no failsafe',
        ('liftoff_time_s', 'time_to_hover_height_s', 'hover_rms_height_error_m',
         'roll_abs_max_flight_deg', 'pitch_abs_max_flight_deg', 'yaw_abs_max_flight_deg',
         'touchdown_vertical_speed_m_s', 'roll_final_deg', 'pitch_final_deg',
         'final_fan_thrust_max_n', 'failsafes'),
        ('roll_abs_max_flight_deg', 'pitch_abs_max_flight_deg'),
        _hover_failure),
}

# a flight with a fault injected (trial_campaign --fault): it need not fly the mission, only
# come down whole (issue 37's bar for the rangefinder's faults)
# --fault without at=: its onset after liftoff, uniform between the hover's first second
# and the start of its descent (the climb to 1 m takes about 2 s, the hover 3 s)
FAULT_WINDOW_S = (1.0, 5.0)
# a landing on the IMU alone flares on a height that may sit a decimetre low, and a late
# fault lands late: a fault trial flies longer than the mission's 12 s
FAULT_DURATION_S = 18.0
RIDE_THROUGH_S = 0.05  # tvc_controller's imu_ride_through_s
FAULT_TOUCHDOWN_M_S = 0.8
FAULT_UPRIGHT_DEG = 10.0


def _fault_failure(m: dict) -> str | None:
    if m['liftoff_time_s'] is None:
        return 'no liftoff'
    if m['touchdown_vertical_speed_m_s'] is None:
        return 'no touchdown'
    if m['touchdown_vertical_speed_m_s'] > FAULT_TOUCHDOWN_M_S:
        return f'touchdown faster than {FAULT_TOUCHDOWN_M_S:g} m/s'
    if max(abs(m['roll_final_deg']), abs(m['pitch_final_deg'])) > FAULT_UPRIGHT_DEG:
        return 'not upright at the end'
    if m['final_fan_thrust_max_n'] != 0.0:
        return 'fans still running at the end'
    return None


FAULT_RULE = Rule(
    f'with the fault: touchdown at <= {FAULT_TOUCHDOWN_M_S:g} m/s, upright (|roll|, |pitch| '
    f'<= {FAULT_UPRIGHT_DEG:g} deg) and every fan at 0 at the end',
    ('liftoff_time_s', 'touchdown_vertical_speed_m_s', 'roll_final_deg', 'pitch_final_deg',
     'final_fan_thrust_max_n', 'failsafes'),
    ('roll_final_deg', 'pitch_final_deg'), _fault_failure)


def fault_rule(faults: Sequence[Fault]) -> Rule:
    """The rule a fault campaign's trial is judged by: the mission's own where every fault
    is one the robot should fly through (an IMU gap the controller rides through, a fan
    15 % weak that the height loop makes up for), else FAULT_RULE."""
    flown_through = all(
        (f.kind == 'imu_silent' and 0 < f.duration_s <= RIDE_THROUGH_S) or f.kind == 'fan_weak'
        for f in faults)
    return RULES['hover'] if faults and flown_through else FAULT_RULE
