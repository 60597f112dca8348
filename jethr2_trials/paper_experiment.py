"""paper_experiment: the paper's three-condition takeoff experiment (Figs. 8-10).

Runs takeoff_trial for pitch_yaw, pitch_only and off, N times each with different seeds,
on the paper build of the plant (--build nominal for the robot as modelled), keeps every
bag, and from the bags (not from memory) writes fig9_attitude.png, fig10_feet.png,
metrics.csv and report.md, with the paper's four numbers beside ours. --reanalyze redraws
from an existing DIR.
"""
import argparse
import csv
import json
import sys
from pathlib import Path

from jethr2_control.config import CONDITIONS
from jethr2_msgs_py.cli import HelpFormatter
from jethr2_msgs_py.robot_model import PAPER_POSTURE
from jethr2_sim.physics import BUILDS
from jethr2_trials.analysis import compute_metrics, load_trial
from jethr2_trials.figures import attitude_figure, feet_figure
from jethr2_trials.review_trial import PAGE, render
from jethr2_trials.takeoff_trial import TrialError, run_trial, stop_on_signals

# What the paper reports (Sec. IV), and what a trial must show to count as reproducing it.
PAPER = {
    'pitch_yaw': 'reached 1000 mm in 2 s; pitch about -5 deg after 1.5 s; yaw oscillating '
                 'about +-13 deg; mean foot pitch near 25 deg',
    'pitch_only': 'spun: yaw beyond 40 deg (Fig. 9e), more than 90 deg within 1 s (text)',
    'off': 'dived forward about 1 s after takeoff, lost control near 30 deg of pitch',
}
# The paper's four numbers with both loops on (Sec. IV, Figs. 8-10), beside ours in report.md
PAPER_NUMBERS = (
    ('pitch it settles at, 1.5-2.2 s [deg]', 'pitch_settled_deg', 5.0),
    ('mean foot pitch after 1.3 s [deg]', 'foot_pitch_mean_settled_deg', 25.0),
    ('yaw oscillation, half peak-to-peak [deg]', 'yaw_oscillation_deg', 13.0),
    ('height 2 s after liftoff [m]', 'height_at_liftoff_plus_2s_m', 1.0),
)
CHECKS = {
    # suppressed: no dive (the off condition's 25 deg), no spin beyond the paper's +-13 deg
    'pitch_yaw': ('height >= 0.8 m at liftoff + 2 s, pitch < 25 deg, |yaw| <= 15 deg',
                  lambda m: (m['height_at_liftoff_plus_2s_m'] or 0) >= 0.8
                  and m['pitch_max_deg'] < 25.0
                  and max(abs(m['yaw_min_deg']), abs(m['yaw_max_deg'])) <= 15.0),
    'pitch_only': ('|yaw| >= 40 deg within 1.5 s of liftoff',
                   lambda m: m['yaw_abs_max_within_1_5s_deg'] >= 40.0),
    'off': ('pitch >= 25 deg within 1.5 s of liftoff',
            lambda m: m['pitch_max_within_1_5s_deg'] >= 25.0),
}
COLUMNS = ('condition', 'repetition', 'seed', 'liftoff_time_s', 'height_at_liftoff_plus_2s_m',
           'max_height_m', 'pitch_min_deg', 'pitch_max_deg', 'pitch_final_deg', 'yaw_min_deg',
           'yaw_max_deg', 'yaw_final_deg', 'roll_min_deg', 'roll_max_deg',
           'pitch_max_within_1_5s_deg', 'yaw_abs_max_within_1_5s_deg',
           *(key for _, key, _ in PAPER_NUMBERS[:3]), 'reproduces_paper')


# The paper's controller: open-loop thrust, PD on pitch and yaw, nothing on roll. The yaw
# difference keeps the 15 deg limit that the README's figures of this experiment were taken
# with: the wider paper-mission default is for feet that carry the waist fans' trim, and
# these carry none (README, "Campaigns").
PAPER_CONTROLLER = {'enable_roll_control': False, 'pitch_ki': 0.0, 'yaw_ki': 0.0,
                    'pitch_dt_kp': 0.0, 'pitch_dt_kd': 0.0, 'pitch_feedforward': False,
                    'takeoff_delay_s': 0.0, 'paper_max_differential_foot_pitch_deg': 15.0}


def trial_dir(out, condition, repetition):
    return Path(out) / f'{condition}_{repetition + 1}'


def run(out, repetitions, duration_s, seed, build='paper'):
    for repetition in range(repetitions):
        for condition in CONDITIONS:
            run_trial(condition, duration_s, trial_dir(out, condition, repetition),
                      seed=seed + repetition, mission='paper', posture=PAPER_POSTURE,
                      controller_parameters=PAPER_CONTROLLER, build=build)
            print(f'{condition} #{repetition + 1} done', file=sys.stderr)


def analyze(out, duration_s):
    """Everything from the bags in out; returns the rows of metrics.csv."""
    trials = {condition: [] for condition in CONDITIONS}
    rows = []
    for directory in sorted(Path(out).glob('*_*')):
        condition, _, repetition = directory.name.rpartition('_')
        if condition not in CONDITIONS or not (directory / 'bag').is_dir():
            continue
        trial = load_trial(directory / 'bag')
        metrics = compute_metrics(trial, duration_s)
        trials[condition].append((f'#{repetition}', trial))
        seed = _seed_of(directory)
        rows.append({'condition': condition, 'repetition': int(repetition), 'seed': seed,
                     **{k: metrics.get(k) for k in COLUMNS[3:-1]},
                     'reproduces_paper': CHECKS[condition][1](metrics)})
    return trials, rows


def _seed_of(directory):
    metrics = directory / 'metrics.json'
    return json.loads(metrics.read_text()).get('seed') if metrics.exists() else None


def write_outputs(out, trials, rows):
    out = Path(out)
    attitude_figure(out / 'fig9_attitude.png', trials)
    feet_figure(out / 'fig10_feet.png', trials['pitch_yaw'], title='pitch_yaw foot pitch')
    with open(out / 'metrics.csv', 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    lines = ['# Three-condition takeoff experiment vs. the paper', '',
             f'{len(rows)} trials, read from the bags in this folder.', '',
             '| condition | the paper | required here | trials reproducing it |',
             '|---|---|---|---|']
    for condition in CONDITIONS:
        mine = [r for r in rows if r['condition'] == condition]
        ok = sum(r['reproduces_paper'] for r in mine)
        lines.append(f'| `{condition}` | {PAPER[condition]} | {CHECKS[condition][0]} | '
                     f'{ok} of {len(mine)} |')
    lines += ['', '| condition | # | liftoff [s] | height at +2 s [m] | pitch [deg] | '
              'yaw [deg] | pitch max in 1.5 s | abs yaw max in 1.5 s | review |',
              '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        height = r['height_at_liftoff_plus_2s_m']
        directory = trial_dir(out, r['condition'], r['repetition'] - 1)
        review = render(directory / 'bag', directory).relative_to(out)
        lines.append(
            f'| {r["condition"]} | {r["repetition"]} | {r["liftoff_time_s"]:.3f} | '
            f'{"-" if height is None else f"{height:.2f}"} | '
            f'{r["pitch_min_deg"]:.1f} .. {r["pitch_max_deg"]:.1f} | '
            f'{r["yaw_min_deg"]:.1f} .. {r["yaw_max_deg"]:.1f} | '
            f'{r["pitch_max_within_1_5s_deg"]:.1f} | {r["yaw_abs_max_within_1_5s_deg"]:.1f} | '
            f'[{PAGE}]({review}) |')
    flights = [r for r in rows if r['condition'] == 'pitch_yaw']
    lines += ['', f'The paper\'s numbers with both loops on, and the mean of our {len(flights)} '
              '`pitch_yaw` flights (the plant\'s build is in each metrics.json):', '',
              '| | the paper | here |', '|---|---|---|']
    for label, key, paper in PAPER_NUMBERS:
        values = [r[key] for r in flights if r[key] is not None]
        ours = f'{sum(values) / len(values):.2f}' if values else '-'
        lines.append(f'| {label} | {paper:g} | {ours} |')
    lines += ['', 'Figures: `fig9_attitude.png` (pitch and yaw after liftoff, every repetition, '
              'as the paper\'s Fig. 9) and `fig10_feet.png` (foot pitch with both loops on, '
              'Fig. 10).', '',
              'Signs are REP-103: + pitch is nose down, + yaw counter-clockwise seen from above.']
    (out / 'report.md').write_text('\n'.join(lines) + '\n')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0], formatter_class=HelpFormatter)
    parser.add_argument('--repetitions', type=int, default=3, help='per condition (paper: 3)')
    parser.add_argument('--out', required=True, help='experiment folder')
    parser.add_argument('--duration', type=float, default=3.0,
                        help='seconds of sim time after each takeoff command')
    parser.add_argument('--seed', type=int, default=0, help='seed of the first repetition')
    parser.add_argument('--build', choices=tuple(BUILDS), default='paper',
                        help="the plant's as-built error set")
    parser.add_argument('--reanalyze', action='store_true',
                        help='do not fly: redraw figures and tables from the bags in --out')
    args = parser.parse_args(argv)
    if args.repetitions < 1:
        parser.error('--repetitions must be at least 1')
    try:
        if not args.reanalyze:
            with stop_on_signals():
                run(args.out, args.repetitions, args.duration, args.seed, args.build)
    except KeyboardInterrupt:
        print('interrupted: every process stopped; the bags so far are kept', file=sys.stderr)
        return 130
    except TrialError as error:
        print(f'experiment failed: {error}', file=sys.stderr)
        return 1
    trials, rows = analyze(args.out, args.duration)
    if not rows:
        print(f'no trial bags in {args.out}', file=sys.stderr)
        return 1
    write_outputs(args.out, trials, rows)
    print((Path(args.out) / 'report.md').read_text())
    return 0 if all(r['reproduces_paper'] for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
