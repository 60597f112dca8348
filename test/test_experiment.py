"""paper_experiment end to end (one repetition per condition), the figures redrawn from the
bags alone, and analyze_trial on a sim bag and on a hardware-like bag without ground truth."""
import csv
import json

import pytest

from bags import rewrite_bag
from jethr2_msgs_py import contract
from jethr2_trials import analysis, analyze_trial, paper_experiment

pytestmark = pytest.mark.slow  # processes of many seconds: `pytest -m "not slow"` skips them


@pytest.fixture(scope='module')
def experiment(tmp_path_factory):
    out = tmp_path_factory.mktemp('experiment')
    code = paper_experiment.main(['--repetitions', '1', '--out', str(out), '--seed', '7'])
    return out, code


def rows(out):
    with open(out / 'metrics.csv') as f:
        return {r['condition']: r for r in csv.DictReader(f)}


def test_the_paper_s_phenomena_appear(experiment):
    out, code = experiment
    assert code == 0
    table = rows(out)
    assert float(table['off']['pitch_max_within_1_5s_deg']) >= 25.0  # dives
    assert float(table['pitch_only']['yaw_abs_max_within_1_5s_deg']) >= 40.0  # spins
    stable = table['pitch_yaw']  # on the paper build, the default
    assert float(stable['height_at_liftoff_plus_2s_m']) >= 0.8
    assert float(stable['pitch_max_deg']) < 25.0  # no dive
    assert max(abs(float(stable['yaw_min_deg'])), abs(float(stable['yaw_max_deg']))) <= 15.0
    assert 3.0 <= float(stable['pitch_settled_deg']) <= 7.0  # the paper: about 5
    assert 15.0 <= float(stable['foot_pitch_mean_settled_deg']) <= 30.0  # the paper: about 25
    assert all(r['reproduces_paper'] == 'True' for r in table.values())
    report = (out / 'report.md').read_text()
    assert '| mean foot pitch after 1.3 s [deg] | 25 |' in report
    for condition in ('pitch_yaw', 'pitch_only', 'off'):
        assert (out / f'{condition}_1' / 'bag' / 'metadata.yaml').is_file()
        assert f'[review.html]({condition}_1/review.html) |' in report
        assert (out / f'{condition}_1' / 'review.html').is_file()
    assert '3 trials' in (out / 'report.md').read_text()


def test_figures_and_tables_come_from_the_bags(experiment):
    out, _ = experiment
    before = (out / 'metrics.csv').read_text()
    for name in ('fig9_attitude.png', 'fig10_feet.png', 'metrics.csv', 'report.md'):
        (out / name).unlink()
    assert paper_experiment.main(['--out', str(out), '--reanalyze']) == 0
    assert (out / 'metrics.csv').read_text() == before
    assert (out / 'fig9_attitude.png').stat().st_size > 20_000
    assert (out / 'fig10_feet.png').stat().st_size > 20_000


def test_analyze_trial_prints_metrics_and_draws(experiment, tmp_path, capsys):
    out, _ = experiment
    assert analyze_trial.main([str(out / 'pitch_yaw_1' / 'bag'), '--out', str(tmp_path),
                               '--duration', '3']) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['attitude_source'] == 'ground_truth'
    assert metrics['height_at_liftoff_plus_2s_m'] >= 0.8
    assert (tmp_path / 'bag_attitude.png').is_file() and (tmp_path / 'bag_feet.png').is_file()


def test_hardware_bag_without_ground_truth(experiment, tmp_path, capsys):
    """The same trial with ground_truth/odom left out, as a robot's bag would be."""
    out, _ = experiment
    hardware = tmp_path / 'hardware'
    rewrite_bag(out / 'pitch_yaw_1' / 'bag', hardware,
                keep=lambda topic: not topic.endswith(contract.TOPIC_GROUND_TRUTH))
    assert analyze_trial.main([str(hardware), '--out', str(tmp_path)]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['attitude_source'] == 'imu'
    assert metrics['height_at_liftoff_plus_2s_m'] is None and metrics['max_height_m'] is None
    sim = json.loads((out / 'pitch_yaw_1' / 'metrics.json').read_text())
    # the IMU sees the climb start; ground truth counts 1 cm of climb, which at ~1.4 m/s^2
    # takes ~0.12 s more
    assert sim['liftoff_time_s'] - 0.2 <= metrics['liftoff_time_s'] <= sim['liftoff_time_s']
    assert abs(metrics['pitch_max_deg'] - sim['pitch_max_deg']) < 1.0


def test_analyze_trial_reports_an_unreadable_bag(tmp_path, capsys):
    (tmp_path / 'nothing').mkdir()
    assert analyze_trial.main([str(tmp_path / 'nothing')]) == 1
    assert 'cannot read' in capsys.readouterr().err


def test_a_repeated_sample_or_command_counts_once(experiment, tmp_path):
    """A lockstep resend repeats an IMU sample and the commands that answer it, as often
    as the machine's load makes it: the metrics must not change with it."""
    out, _ = experiment
    source = out / 'pitch_yaw_1' / 'bag'
    repeated = tmp_path / 'repeated'
    resent = (contract.TOPIC_IMU, contract.TOPIC_JOINT_COMMANDS, contract.TOPIC_FAN_COMMANDS)
    rewrite_bag(source, repeated,
                copies=lambda topic, k: 3 if topic.endswith(resent) and k % 7 == 0 else 1)
    assert (analysis.compute_metrics(analysis.load_trial(repeated), 3.0)
            == analysis.compute_metrics(analysis.load_trial(source), 3.0))
