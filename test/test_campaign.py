"""Campaigns: the as-built uncertainty, the success rules, the table that the same seed
reproduces on any engine and worker count, Ctrl-C and --resume, and the fast offline
trial standing for the same trial through the ROS processes."""
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from jethr2_msgs_py.params import defaults
from jethr2_sim.physics import BUILDS, PLANT_PARAMETERS, plant_config
from jethr2_trials import campaign, offline, uncertainty
from jethr2_trials.campaign import Campaign, run, run_one, wilson_interval, write_rows
from jethr2_trials.campaign_report import by_balance, worst_rows, write_report
from jethr2_trials.flights import lane_domain
from jethr2_trials.success import FAULT_RULE, FAULT_WINDOW_S, RULES
from processes import live_processes

FAST = Campaign(trials=4, seed=3)


def strip_wall_time(path):
    with path.open(newline='') as f:
        rows = list(csv.reader(f))
    column = rows[0].index(campaign.WALL_TIME_COLUMN)
    return [row[:column] + row[column + 1:] for row in rows]


# -- the uncertainty ---------------------------------------------------------------
def test_every_tolerance_has_a_kind_a_width_and_a_reason():
    assert len(set(uncertainty.NAMES)) == len(uncertainty.NAMES)
    for tolerance in uncertainty.TOLERANCES:
        assert tolerance.kind in ('normal', 'uniform'), tolerance.name
        assert tolerance.width > 0.0 and len(tolerance.reason) > 30, tolerance.name
        assert tolerance.low <= tolerance.centre <= tolerance.high, tolerance.name


def test_a_trial_draws_the_same_errors_whatever_else_is_drawn():
    assert uncertainty.draw(3, 17) == uncertainty.draw(3, 17)
    assert uncertainty.draw(3, 17) != uncertainty.draw(3, 18) != uncertainty.draw(4, 17)
    assert uncertainty.trial_seed(3, 17) == uncertainty.trial_seed(3, 17) != uncertainty.trial_seed(3, 18)


def test_spread_scales_every_deviation_from_its_centre():
    centres = {t.name: t.centre for t in uncertainty.TOLERANCES}
    assert uncertainty.draw(5, 0, spread=0.0) == centres
    for index in range(20):
        one, two = uncertainty.draw(5, index, 1.0), uncertainty.draw(5, index, 2.0)
        for t in uncertainty.TOLERANCES:
            if t.low < two[t.name] < t.high:  # not clipped at a physical bound
                assert two[t.name] - t.centre == pytest.approx(2 * (one[t.name] - t.centre)), t.name
    with pytest.raises(ValueError):
        uncertainty.draw(5, 0, spread=-1.0)


def test_normal_errors_are_cut_at_three_sigma_and_uniform_ones_at_their_width():
    draws = [uncertainty.draw(1, i) for i in range(2000)]
    for t in uncertainty.TOLERANCES:
        values = np.array([d[t.name] for d in draws])
        reach = (uncertainty.NORMAL_CUT_SIGMA if t.kind == 'normal' else 1.0) * t.width
        assert np.all(np.abs(values - t.centre) <= reach + 1e-12), t.name
        if t.kind == 'normal' and t.low == -math.inf:
            assert np.std(values) == pytest.approx(t.width, rel=0.1), t.name


def test_the_spread_reaches_from_the_nominal_build_to_the_paper_build():
    """Issue 12: every error of the paper build lies inside the tolerances at spread 1."""
    by_name = {t.name: t for t in uncertainty.TOLERANCES}
    paper = plant_config({**defaults(PLANT_PARAMETERS), 'build': 'paper'})
    nominal = plant_config(defaults(PLANT_PARAMETERS))
    values = {'com_offset_x_m': (nominal.com_offset_m[0], paper.com_offset_m[0]),
              'ankle_position_error_deg': (nominal.ankle_position_error_deg,
                                           paper.ankle_position_error_deg),
              'ankle_backlash_deg': (nominal.ankle_backlash_deg, paper.ankle_backlash_deg)}
    for column, fan in zip(uncertainty.FAN_COLUMNS, paper.fan_thrust_error):
        values[column] = (nominal.fan_thrust_error[fan], paper.fan_thrust_error[fan])
    assert set(BUILDS['paper']) <= {'com_offset_m', 'fan_thrust_error',
                                    'ankle_position_error_deg', 'ankle_backlash_deg'}
    for name, ends in values.items():
        t = by_name[name]
        reach = (uncertainty.NORMAL_CUT_SIGMA if t.kind == 'normal' else 1.0) * t.width
        for value in ends:
            assert abs(value - t.centre) <= reach, (name, value)


def test_an_error_set_is_a_valid_plant_configuration():
    specs = {spec.name: spec for spec in PLANT_PARAMETERS}
    for index in range(50):
        parameters = uncertainty.plant_parameters(uncertainty.draw(2, index, spread=3.0))
        for name, value in parameters.items():
            if not isinstance(value, list):
                assert specs[name].check(value) is None, (name, value)
        config = plant_config({**defaults(PLANT_PARAMETERS), **parameters})
        assert config.com_offset_m == tuple(parameters['com_offset_m'])


# -- the rules ---------------------------------------------------------------------
PAPER_OK = {'liftoff_time_s': 0.6, 'failsafes': 0, 'max_height_within_2s_m': 2.0,
            'roll_abs_max_within_2s_deg': 1.0, 'pitch_abs_max_within_2s_deg': 4.0,
            'yaw_abs_max_within_2s_deg': 9.0}
HOVER_OK = {'liftoff_time_s': 0.6, 'failsafes': 0, 'time_to_hover_height_s': 2.0,
            'hover_rms_height_error_m': 0.03, 'roll_abs_max_flight_deg': 1.0,
            'pitch_abs_max_flight_deg': 1.5, 'yaw_abs_max_flight_deg': 4.0,
            'touchdown_vertical_speed_m_s': 0.2, 'roll_final_deg': 0.5,
            'pitch_final_deg': -0.5, 'final_fan_thrust_max_n': 0.0}


@pytest.mark.parametrize('change, reason', [
    ({'liftoff_time_s': None}, 'no liftoff'),
    ({'failsafes': 1}, 'failsafe'),
    ({'max_height_within_2s_m': 0.99}, 'below 1.0 m'),
    ({'roll_abs_max_within_2s_deg': 10.1}, '|roll| beyond 10'),
    ({'pitch_abs_max_within_2s_deg': 5.1}, '|pitch| beyond 5'),
    ({'yaw_abs_max_within_2s_deg': 10.1}, '|yaw| beyond 10'),
])
def test_the_paper_rule_names_what_failed(change, reason):
    assert RULES['paper'].check(PAPER_OK) is None
    assert reason in RULES['paper'].check({**PAPER_OK, **change})


@pytest.mark.parametrize('change, reason', [
    ({'failsafes': 2}, 'failsafe'),
    ({'time_to_hover_height_s': None}, 'within 4 s'),
    ({'time_to_hover_height_s': 4.01}, 'within 4 s'),
    ({'hover_rms_height_error_m': 0.051}, 'RMS'),
    ({'touchdown_vertical_speed_m_s': None}, 'no touchdown'),
    ({'roll_abs_max_flight_deg': 2.1}, '|roll| beyond 2'),
    ({'pitch_abs_max_flight_deg': 2.1}, '|pitch| beyond 2'),
    ({'yaw_abs_max_flight_deg': 5.1}, '|yaw| beyond 5'),
    ({'touchdown_vertical_speed_m_s': 0.51}, 'faster than 0.5'),
    ({'pitch_final_deg': 80.0}, 'not upright'),
    ({'final_fan_thrust_max_n': 3.0}, 'fans still running'),
])
def test_the_hover_rule_names_what_failed(change, reason):
    assert RULES['hover'].check(HOVER_OK) is None
    assert reason in RULES['hover'].check({**HOVER_OK, **change})


@pytest.mark.parametrize('ours', [0, 1, 5, 42, 99, 100, 101, 232])
def test_flights_side_by_side_get_domains_of_their_own_never_ours(ours):
    """A ROS trial's nodes must never join the domain the campaign was started on (a lab's
    robot may live there), nor another flight's: 99 lanes in a row, 99 domains of 1-100."""
    domains = [lane_domain(lane, ours) for lane in range(1000)]
    assert ours not in domains and all(1 <= d <= 100 for d in domains)
    assert len(set(domains[:99])) == 99
    assert domains[99] == domains[0]  # the 100th lane comes round again


def test_wilson_interval_matches_its_formula_at_known_points():
    assert wilson_interval(95, 100) == pytest.approx((0.8883, 0.9785), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


# -- the table ---------------------------------------------------------------------
def test_a_row_holds_the_errors_the_verdict_and_the_judged_metrics():
    row = run_one(FAST, 2)
    errors = uncertainty.draw(FAST.seed, 2)
    assert {name: row[name] for name in uncertainty.NAMES} == errors
    assert row['trial_seed'] == uncertainty.trial_seed(FAST.seed, 2)
    assert list(row) == FAST.columns()
    assert row['success'] == (row['failure'] == '')
    assert row['liftoff_time_s'] is not None
    assert row['worst_attitude_deg'] == max(row['roll_abs_max_within_2s_deg'],
                                            row['pitch_abs_max_within_2s_deg'])


def test_a_robot_the_controller_will_not_arm_is_a_failed_row_not_a_crash():
    """Trial 42 of seed 3 at spread 3 stands tilted 10.4 deg: the campaign goes on, and
    its row says why the robot never flew."""
    row = run_one(Campaign(trials=100, seed=3, spread=3.0), 42)
    assert row['success'] is False
    assert row['failure'].startswith('arm refused: not standing upright')
    assert row['liftoff_time_s'] is None and row['worst_attitude_deg'] == math.inf
    assert list(row) == FAST.columns()
    assert campaign.summary(FAST, [row, {**row, 'failure': 'arm refused: tilted'}], 1.0,
                            True)['failures'] == {'arm refused': 2}


@pytest.mark.slow
def test_through_ros_too_a_robot_the_controller_will_not_arm_is_a_failed_row(tmp_path):
    """The same robot through the ROS processes: the runner's refused arm is the row's
    failure, and the trial's processes are gone."""
    row = run_one(Campaign(trials=100, seed=3, spread=3.0, transport='ros'), 42, str(tmp_path))
    assert row['success'] is False
    assert row['failure'].startswith('arm refused: not standing upright'), row['failure']
    assert row['liftoff_time_s'] is None and row['worst_attitude_deg'] == math.inf
    assert list(tmp_path.iterdir()) == []  # the scratch directory of the trial, removed


def test_a_com_shift_moves_every_flown_robot_and_the_table_keeps_the_drawn_offsets(
        monkeypatch):
    shifted = Campaign(trials=4, seed=3, com_shift_x_m=-0.02)
    errors = uncertainty.draw(3, 2)
    flown = {}

    class Flown(Exception):
        pass

    def fly(*args, plant, **kwargs):
        flown.update(plant)
        raise Flown
    monkeypatch.setattr(offline, 'fly', fly)
    with pytest.raises(Flown):
        run_one(shifted, 2)
    assert flown['com_offset_m'] == pytest.approx(
        [errors['com_offset_x_m'] - 0.02, errors['com_offset_y_m'], errors['com_offset_z_m']])
    assert shifted.plant_parameters(errors) == {
        **uncertainty.plant_parameters(errors), 'com_offset_m': flown['com_offset_m']}
    assert shifted.columns() == FAST.columns()  # the drawn offsets, not the shifted ones


@pytest.mark.parametrize('shift', ['120', '-100.5', 'nan'])
def test_a_com_shift_beyond_its_range_is_refused(shift, tmp_path, capsys):
    with pytest.raises(SystemExit):
        campaign.main(['--trials', '1', '--seed', '3', '--com-shift-x-mm', shift,
                       '--out', str(tmp_path / 'out')])
    assert '--com-shift-x-mm must be within +-100 mm' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


def test_a_controller_parameter_flies_every_trial_and_is_part_of_the_campaign(tmp_path, capsys):
    """--controller-param: a gain tried across robots before it goes on the real one."""
    tried = Campaign(trials=2, seed=3, controller_overrides={'enable_roll_control': False})
    assert tried.controller_parameters()['enable_roll_control'] is False
    row = run_one(tried, 0)
    assert not row['success'] and row['roll_abs_max_within_2s_deg'] > 10.0  # it rolls over
    assert run_one(Campaign(trials=2, seed=3), 0)['roll_abs_max_within_2s_deg'] < 10.0
    out = tmp_path / 'out'
    argv = ['--trials', '1', '--seed', '3', '--worst', '0', '--out', str(out)]
    assert campaign.main([*argv, '--controller-param', 'roll_kp=200']) == 0
    assert json.loads((out / 'campaign.json').read_text())['controller_overrides'] == {
        'roll_kp': 200.0}
    with pytest.raises(SystemExit, match='another campaign'):
        campaign.main([*argv, '--controller-param', 'roll_kp=190', '--resume'])
    for wrong, reason in (('no_such=1', "has no parameter 'no_such'"),
                          ('roll_kp=9000', 'above its maximum'), ('roll_kp=fast', 'not a float'),
                          ('mission=hover', 'is set with --mission')):
        with pytest.raises(SystemExit):
            campaign.main([*argv, '--controller-param', wrong])
        assert reason in capsys.readouterr().err


def test_a_fault_flies_every_trial_at_its_drawn_time_and_is_part_of_the_campaign(tmp_path,
                                                                                  capsys):
    """--fault: each trial's onset drawn from its own seed, the fault rule judging, the
    detection in the row; another fault is another campaign."""
    faulted = Campaign(trials=2, seed=3, mission='hover', faults=('range_silent',))
    row = run_one(faulted, 0)
    again = run_one(faulted, 0)
    assert row['fault'] == again['fault'] and row['fault'].startswith('range_silent,at=')
    at = float(row['fault'].split('at=')[1].split(',')[0])
    assert FAULT_WINDOW_S[0] <= at <= FAULT_WINDOW_S[1]
    assert row['fault'] != run_one(faulted, 1)['fault']  # each trial its own time
    assert 0.3 <= row['fault_detected_after_s'] < 0.4  # range_timeout_s, a reading late
    assert faulted.rule is FAULT_RULE and 'fault' in faulted.columns()
    out = tmp_path / 'out'
    argv = ['--trials', '1', '--seed', '3', '--mission', 'hover', '--worst', '0',
            '--out', str(out)]
    assert campaign.main([*argv, '--fault', 'range_silent,at=2']) == 0
    assert json.loads((out / 'campaign.json').read_text())['faults'] == ['range_silent,at=2']
    with pytest.raises(SystemExit, match='another campaign'):
        campaign.main([*argv, '--fault', 'range_stuck,at=2', '--resume'])
    for wrong, reason in ((['--fault', 'range_gone'], 'unknown fault kind'),
                          (['--fault', 'fan_out'], 'needs a target'),
                          (['--mission', 'paper', '--fault', 'range_silent'], 'needs --mission')):
        with pytest.raises(SystemExit):
            campaign.main([*argv, *wrong])
        assert reason in capsys.readouterr().err


def test_resume_reads_a_campaign_from_before_a_field_was_added(tmp_path):
    """campaign.json of a campaign begun before com_shift_x_m and controller_overrides existed."""
    stored = asdict(FAST)
    del stored['com_shift_x_m'], stored['controller_overrides']
    (tmp_path / 'campaign.json').write_text(json.dumps(stored))
    write_rows(tmp_path / 'campaign.csv', FAST.columns(),
               [{**{c: None for c in FAST.columns()}, 'index': i} for i in range(FAST.trials)])
    rows, finished = run(FAST, tmp_path, resume=True)
    assert finished and len(rows) == FAST.trials  # nothing left to fly
    with pytest.raises(SystemExit, match='another campaign'):
        run(Campaign(trials=4, seed=3, com_shift_x_m=0.01), tmp_path, resume=True)


@pytest.mark.slow
def test_the_same_seed_gives_the_same_table_on_any_worker_count(tmp_path):
    rows_two, finished = run(FAST, tmp_path / 'two', workers=2)
    assert finished and [r['index'] for r in rows_two] == list(range(FAST.trials))
    run(FAST, tmp_path / 'one', workers=1)
    assert strip_wall_time(tmp_path / 'two' / 'campaign.csv') == \
        strip_wall_time(tmp_path / 'one' / 'campaign.csv')


@pytest.mark.slow
def test_resume_goes_on_from_the_rows_that_are_done(tmp_path):
    full, partial = tmp_path / 'full', tmp_path / 'partial'
    run(FAST, full, workers=2)
    partial.mkdir()
    (partial / 'campaign.json').write_text((full / 'campaign.json').read_text())
    lines = (full / 'campaign.csv').read_text().splitlines(keepends=True)
    (partial / 'campaign.csv').write_text(''.join(lines[:3]))  # the header and two rows
    with pytest.raises(SystemExit, match='exists'):
        run(FAST, partial)
    with pytest.raises(SystemExit, match='another campaign'):
        run(Campaign(trials=4, seed=4), partial, resume=True)
    rows, finished = run(FAST, partial, workers=2, resume=True)
    assert finished and len(rows) == FAST.trials
    assert strip_wall_time(partial / 'campaign.csv') == strip_wall_time(full / 'campaign.csv')


@pytest.mark.slow
def test_ctrl_c_keeps_the_finished_trials_and_resume_finishes(tmp_path):
    command = [sys.executable, '-m', 'jethr2_trials.campaign', '--trials', '16', '--seed', '1',
               '--workers', '2', '--worst', '0', '--out', str(tmp_path)]
    table = tmp_path / 'campaign.csv'
    child = subprocess.Popen(command, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
    deadline = time.monotonic() + 120
    while not (table.exists() and len(table.read_text().splitlines()) >= 3):
        assert child.poll() is None and time.monotonic() < deadline, child.stderr.read()
        time.sleep(0.1)
    os.killpg(child.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
    assert child.wait(60) == 130
    assert 'interrupted' in child.stderr.read()
    kept = campaign.read_rows(table)
    assert 2 <= len(kept) < 16 and len({r['index'] for r in kept}) == len(kept)
    done = subprocess.run([*command, '--resume'], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = campaign.read_rows(table)
    assert [r['index'] for r in rows] == list(range(16))
    for row in kept:  # what was done before Ctrl-C is kept as it was
        assert rows[row['index']] == row


@pytest.mark.slow
def test_ctrl_c_in_the_re_flights_starts_no_other_and_keeps_the_summary(tmp_path):
    """Three worst trials, two at a time: a Ctrl-C once they fly ends the campaign with
    the table and the summary written and every process gone, the third never started."""
    command = [sys.executable, '-m', 'jethr2_trials.campaign', '--trials', '4', '--seed', '3',
               '--workers', '2', '--worst', '3', '--out', str(tmp_path)]
    child = subprocess.Popen(command, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
    deadline = time.monotonic() + 180
    while len(list((tmp_path / 'worst').glob('trial_*'))) < 2:
        assert child.poll() is None and time.monotonic() < deadline, child.stderr.read()
        time.sleep(0.1)

    def left():  # the campaign's group, and the flights' recorders (in sessions of their own)
        return [pid for pid, (group, command) in live_processes().items()
                if group == child.pid or str(tmp_path) in command]
    os.killpg(child.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
    try:
        assert child.wait(90) == 130
        assert 'interrupted: no report.md' in child.stderr.read()
        assert json.loads((tmp_path / 'summary.json').read_text())['trials'] == 4
        assert not (tmp_path / 'report.md').exists()
        assert len(list((tmp_path / 'worst').glob('trial_*'))) == 2
        deadline = time.monotonic() + 30
        while left():  # the pool's workers and the flights' nodes end after the campaign
            assert time.monotonic() < deadline, f'outlived the campaign: {left()}'
            time.sleep(0.1)
    finally:
        for pid in left():
            os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
def test_a_ray_instance_of_two_cpus_gives_the_same_table(tmp_path):
    pytest.importorskip('ray')
    run(FAST, tmp_path / 'local', workers=2)
    rows, finished = run(FAST, tmp_path / 'ray', workers=2, engine='ray')
    assert finished and len(rows) == FAST.trials
    assert strip_wall_time(tmp_path / 'ray' / 'campaign.csv') == \
        strip_wall_time(tmp_path / 'local' / 'campaign.csv')


@pytest.mark.slow
@pytest.mark.parametrize('mission', ['paper', 'hover'])
def test_an_offline_trial_stands_for_the_same_trial_through_ros(mission, tmp_path):
    """Issue 12: the judged metrics agree within 0.1 deg and 1 cm. Trial 1 flies its
    whole mission in both; a robot that falls over (trial 0 in the hover mission) parts the
    two paths as it parts any two runs that differ by a sample."""
    spec = Campaign(trials=2, seed=3, mission=mission)
    offline = run_one(spec, 1)
    ros = run_one(Campaign(2, 3, mission, transport='ros'), 1, str(tmp_path))
    assert ros['failure'] == offline['failure'] and ros['failsafes'] == offline['failsafes']
    for key in RULES[mission].metrics:
        if key.endswith('_deg'):  # a robot on its back reads about 180 or -180: the same
            assert (ros[key] - offline[key] + 180.0) % 360.0 - 180.0 == pytest.approx(
                0.0, abs=0.1), key
        elif key.endswith('_m'):
            assert ros[key] == pytest.approx(offline[key], abs=0.01), key
        elif key.endswith('_s'):
            assert ros[key] == pytest.approx(offline[key], abs=0.0041), key  # a sample


def test_the_report_flies_the_worst_of_each_way_of_failing_first():
    rows = [{'index': i, 'success': failure == '', 'failure': failure, 'worst_attitude_deg': worst}
            for i, (failure, worst) in enumerate([
                ('failsafe', 180.0), ('failsafe', 170.0), ('|pitch| beyond 5 deg', 7.0),
                ('', 3.0), ('|pitch| beyond 5 deg', 9.0), ('below 1.0 m', 2.0), ('', 4.0)])]
    assert [r['index'] for r in worst_rows(rows, 4)] == [0, 4, 5, 1]
    assert [r['index'] for r in worst_rows(rows, 10)] == [0, 4, 5, 1, 2, 6, 3]


def test_the_hover_report_counts_the_trials_by_the_balance_of_their_com(tmp_path):
    """45 mm ahead is short of trim; 0 is the model; 30 mm leaves less than the margin. A
    what-if shift moves every robot before it is weighed."""
    hover = Campaign(trials=3, seed=3, mission='hover')
    rows = [{**{name: 0.0 for name in uncertainty.NAMES}, 'index': i, 'com_offset_x_m': com,
             'success': ok, 'failure': '' if ok else 'failsafe', 'worst_attitude_deg': 1.0}
            for i, (com, ok) in enumerate([(0.045, False), (0.0, True), (0.030, True)])]
    short, warned, fine = (r[1:] for r in by_balance(hover, rows))
    assert (short, warned, fine) == ((1, 0), (1, 1), (1, 1))
    shifted = Campaign(trials=3, seed=3, mission='hover', com_shift_x_m=-0.020)
    assert [r[1] for r in by_balance(shifted, rows)] == [0, 0, 3]
    write_report(hover, rows, campaign.summary(hover, rows, 1.0, True), tmp_path, worst=0)
    report = (tmp_path / 'report.md').read_text()
    assert '## Hover balance' in report and '| short: the feet must carry trim | 1 | 0 |' in report


@pytest.mark.slow
def test_the_report_links_the_review_of_each_worst_trial_it_flew_again(tmp_path):
    """Two worst trials fly side by side (each on a domain of its own), each into its
    own bag and review page."""
    spec = Campaign(trials=2, seed=3)
    rows, finished = run(spec, tmp_path)
    assert finished
    write_report(spec, rows, campaign.summary(spec, rows, 1.0, True), tmp_path, worst=2,
                 workers=2)
    report = (tmp_path / 'report.md').read_text()
    assert 'failed:' not in report
    for worst in worst_rows(rows, 2):
        page = Path('worst') / f'trial_{worst["index"]:05d}' / 'review.html'
        assert f'[review.html]({page}) |' in report
        assert 'Flight review' in (tmp_path / page).read_text()
