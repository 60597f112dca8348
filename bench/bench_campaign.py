"""Campaign speed: issue 12's command, `trial_campaign --trials 100 --seed 3 --workers 2
--out DIR` (the paper mission, offline, then its three worst trials through ROS), as a user
runs it, and the trials per second of the offline part.

Run: ./tasks bench campaign (figures: bench/README.md)."""
import json
import os
import subprocess
import sys
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

COMMAND = ['--trials', '100', '--seed', '3', '--workers', '2']


def main():
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, '-m', 'jethr2_trials.campaign', *COMMAND,
                        '--out', out], check=True, stderr=subprocess.DEVNULL,
                       stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        with open(os.path.join(out, 'summary.json')) as f:
            summary = json.load(f)
    trials = summary['trials']
    print(f'trial_campaign {" ".join(COMMAND)}: {wall:.0f} s in all; the {trials} offline '
          f'trials {summary["wall_time_s"]:.0f} s ({trials / summary["wall_time_s"]:.2f} '
          f'trials/s), the rest the report and its 3 trials through ROS')


if __name__ == '__main__':
    main()
