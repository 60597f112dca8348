"""analyze_trial BAG: the metrics of any takeoff bag (sim or hardware) as JSON, and its
attitude and foot-pitch figures. A hardware bag has no ground truth: attitude comes from
the IMU, liftoff from the IMU's vertical specific force, and height metrics are null."""
import argparse
import json
import sys
from pathlib import Path

from jethr2_msgs_py.cli import HelpFormatter
from jethr2_trials.analysis import compute_metrics, load_trial
from jethr2_trials.figures import attitude_figure, feet_figure


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0], formatter_class=HelpFormatter)
    parser.add_argument('bag', help='bag directory (or a bare .mcap / .db3 file)')
    parser.add_argument('--out', help='folder for the figures (none: next to the bag)')
    parser.add_argument('--duration', type=float,
                        help='only the first S seconds after the takeoff command (none: all)')
    args = parser.parse_args(argv)
    bag = Path(args.bag)
    try:
        trial = load_trial(bag)
    except Exception as error:  # rosbags raises several kinds for a bad bag
        print(f'analyze_trial: cannot read {bag}: {error}', file=sys.stderr)
        return 1
    metrics = compute_metrics(trial, args.duration)
    out = Path(args.out) if args.out else bag.resolve().parent
    out.mkdir(parents=True, exist_ok=True)
    stem = bag.stem if bag.is_file() else bag.name
    attitude_figure(out / f'{stem}_attitude.png', {stem: [(stem, trial)]},
                    angles=('roll', 'pitch', 'yaw'))
    feet_figure(out / f'{stem}_feet.png', [(stem, trial)])
    print(json.dumps(metrics, indent=2))
    print(f'figures: {out / f"{stem}_attitude.png"}, {out / f"{stem}_feet.png"}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
