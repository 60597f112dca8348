"""trial_campaign: how often the controller survives a robot built a little differently.

  trial_campaign --trials N --seed S [--mission paper|hover] [--condition pitch_yaw|...]
                 [--spread K] [--workers W] [--engine local|ray] [--ray-address ADDR]
                 [--transport offline|ros] [--com-shift-x-mm D] [--controller-param N=V ...]
                 [--worst K] [--resume] --out DIR

Trial i of campaign S flies the error set uncertainty.draw(S, i, K) with its own plant
seed, whatever the worker count or engine. It is judged by one rule per mission (RULES)
and becomes row i of DIR/campaign.csv. DIR/summary.json gives the success rate with its
95 % Wilson interval. DIR/report.md has the sensitivity figure and the worst trials,
flown again through the ROS processes into bags (DIR/worst/) that analyze_trial opens.
Ctrl-C keeps the finished rows, and --resume goes on from them. --com-shift-x-mm is a
design what-if, not a tolerance: every robot's CoM moved that far forward (negative: back),
as moving mass on the real robot would; campaign.csv keeps the drawn offsets.

Engines: local (a process pool on this machine) or ray (the same trial function as Ray
tasks, on a local instance or on the cluster at --ray-address; README "Campaigns").
Transports: offline (jethr2_trials.offline: the same controller and plant classes, no
DDS) or ros (takeoff_trial's processes in lockstep, one ROS domain per trial).
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import random
import signal
import sys
import time
from collections.abc import Generator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import MISSING, asdict, dataclass, field, fields
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from jethr2_control.config import CONDITIONS, MISSIONS, PARAMETERS
from jethr2_msgs_py.cli import HelpFormatter
from jethr2_msgs_py.params import parse_overrides
from jethr2_sim.faults import Fault, FaultSchedule, parse_fault
from jethr2_trials import uncertainty
from jethr2_trials.analysis import TakeoffRefused
from jethr2_trials.flights import fly_offline, fly_ros_scratch
from jethr2_trials.success import (
    FAULT_WINDOW_S,
    HOVER_HEIGHT_M,
    HOVER_TIME_S,
    RULES,
    Rule,
    fault_rule,
)

ENGINES = ('local', 'ray')
TRANSPORTS = ('offline', 'ros')
WALL_TIME_COLUMN = 'wall_time_s'
# the controller parameters a campaign sets from its own flags and rules
OWN_FLAGS = {'mission': '--mission', 'enable_pitch_control': '--condition',
             'enable_yaw_control': '--condition', 'hover_height_m': "the mission's rule",
             'hover_time_s': "the mission's rule"}
MAX_COM_SHIFT_MM = 100.0  # --com-shift-x-mm: 8 sigma of the CoM tolerance, ample for a what-if


@dataclass(frozen=True)
class Campaign:
    """What makes the campaign's table: the same values give the same campaign.csv."""
    trials: int
    seed: int
    mission: str = 'paper'
    condition: str = 'pitch_yaw'
    spread: float = 1.0
    transport: str = 'offline'
    com_shift_x_m: float = 0.0  # the design what-if of --com-shift-x-mm
    # --controller-param: tvc_controller parameters other than their defaults
    controller_overrides: dict[str, Any] = field(default_factory=dict, hash=False)
    # --fault: what fails in every trial (jethr2_sim.faults), a time drawn where none given
    faults: tuple[str, ...] = ()

    @property
    def rule(self) -> Rule:
        return fault_rule([parse_fault(f) for f in self.faults]) if self.faults else RULES[
            self.mission]

    def fault_schedule(self, trial_seed: int) -> tuple[FaultSchedule | None, list[Fault]]:
        """The trial's faults, each without a time given one drawn uniform over
        FAULT_WINDOW_S after liftoff (its own draw: the build's draws stay as they are)."""
        if not self.faults:
            return None, []
        draw = random.Random(trial_seed * 7919 + 37)
        faults = [fault if fault.at_s is not None else
                  dataclasses.replace(fault, at_s=round(draw.uniform(*FAULT_WINDOW_S), 3),
                                      after='liftoff')
                  for fault in map(parse_fault, self.faults)]
        return FaultSchedule(faults, seed=trial_seed), faults

    def plant_parameters(self, errors: dict[str, float]) -> dict[str, Any]:
        """sim_plant parameters of a trial's error set, the CoM shift added."""
        parameters = uncertainty.plant_parameters(errors)
        parameters['com_offset_m'][0] += self.com_shift_x_m
        return parameters

    def controller_parameters(self) -> dict:
        return {'mission': self.mission, 'hover_height_m': HOVER_HEIGHT_M,
                'hover_time_s': HOVER_TIME_S, **self.controller_overrides}

    def columns(self) -> list[str]:
        fault_columns = ['fault', 'fault_detected_after_s'] if self.faults else []
        return ['index', 'trial_seed', *uncertainty.NAMES, 'success', 'failure',
                *self.rule.metrics, *fault_columns, 'worst_attitude_deg', WALL_TIME_COLUMN]


def run_one(campaign: Campaign, index: int, work_dir: str | None = None) -> dict[str, Any]:
    """Trial `index`: its row of campaign.csv. The one trial function of every engine."""
    started = time.monotonic()
    errors = uncertainty.draw(campaign.seed, index, campaign.spread)
    seed = uncertainty.trial_seed(campaign.seed, index)
    plant = campaign.plant_parameters(errors)
    rule = campaign.rule
    schedule, faults = campaign.fault_schedule(seed)
    failure: str | None
    try:
        if campaign.transport == 'ros':
            metrics, failsafes = fly_ros_scratch(campaign, index, seed, plant, work_dir)
        else:
            metrics, failsafes = fly_offline(campaign, seed, plant, schedule)
    except TakeoffRefused as refusal:  # the robot never flew: the row says why
        metrics, failure = {}, str(refusal)
    else:
        metrics['failsafes'] = failsafes
        failure = rule.check(metrics)
    attitude = [abs(metrics[key]) for key in rule.attitude if metrics.get(key) is not None]
    fault_cells = ({'fault': ' '.join(f.text for f in faults),
                    'fault_detected_after_s': metrics.get('fault_detected_after_s')}
                   if faults else {})
    return {'index': index, 'trial_seed': seed, **errors, 'success': failure is None,
            'failure': failure or '', **{key: metrics.get(key) for key in rule.metrics},
            **fault_cells,
            'worst_attitude_deg': max(attitude) if attitude else math.inf,
            WALL_TIME_COLUMN: round(time.monotonic() - started, 3)}


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate."""
    if trials == 0:
        return 0.0, 1.0
    rate = successes / trials
    centre = (rate + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(rate * (1 - rate) / trials + z * z / (4 * trials * trials)) / (
        1 + z * z / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


# -- engines -------------------------------------------------------------------------
def _local(campaign: Campaign, indices: list[int], workers: int) -> Generator[dict, None, None]:
    # spawn: a worker must not inherit the parent's ROS or PyBullet state
    with ProcessPoolExecutor(workers, mp_context=get_context('spawn')) as pool:
        pending = {pool.submit(run_one, campaign, i) for i in indices}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        finally:
            for future in pending:
                future.cancel()


def _ray(campaign: Campaign, indices: list[int], workers: int,
         address: str | None) -> Generator[dict, None, None]:
    os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')  # no usage report leaves the machine
    if address is None:
        # a local instance: every Ray process on the loopback address
        os.environ.setdefault('RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER', '0')
    import ray
    if address is None:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1)(run_one)
        pending = [task.remote(campaign, i) for i in indices]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        ray.shutdown()


# -- the table -----------------------------------------------------------------------
def _cell(value: Any) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if isinstance(value, float) else str(value)


def _parse(text: str) -> Any:
    if text in ('true', 'false'):
        return text == 'true'
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text if text else None


def read_rows(path: Path) -> list[dict]:
    with path.open(newline='') as f:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(f)]


def write_rows(path: Path, columns: list[str], rows: list[dict]) -> None:
    tmp = path.with_suffix('.csv.tmp')
    with tmp.open('w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(columns)
        for row in sorted(rows, key=lambda r: r['index']):
            writer.writerow([_cell(row[c]) for c in columns])
    tmp.replace(path)


class Progress:
    """trials done, successes and an ETA on stderr."""

    def __init__(self, total: int, done: int, successes: int):
        self.total, self.done, self.successes = total, done, successes
        self.started, self.at_start = time.monotonic(), done

    def update(self, row: dict) -> None:
        self.done += 1
        self.successes += bool(row['success'])
        flown = self.done - self.at_start
        eta = (time.monotonic() - self.started) / flown * (self.total - self.done)
        print(f'{self.done}/{self.total} trials, {self.successes} ok, ETA {eta:.0f} s'
              + (f'; #{row["index"]}: {row["failure"]}' if not row['success'] else ''),
              file=sys.stderr, flush=True)


def _as_json(values: dict[str, Any]) -> Any:
    return json.loads(json.dumps(values))


def _defaults() -> dict[str, Any]:
    """Every field's default, a factory's made: what a field added since a campaign began
    holds there."""
    made = {}
    for f in fields(Campaign):
        if f.default is not MISSING:
            made[f.name] = f.default
        elif f.default_factory is not MISSING:
            made[f.name] = f.default_factory()
    return made


def run(campaign: Campaign, out: Path, workers: int = 1, engine: str = 'local',
        ray_address: str | None = None, resume: bool = False) -> tuple[list[dict], bool]:
    """Fly the campaign into out/campaign.csv; (rows, finished). Ctrl-C stops it with
    every finished row written."""
    out.mkdir(parents=True, exist_ok=True)
    table, spec = out / 'campaign.csv', out / 'campaign.json'
    rows: list[dict] = []
    if resume:
        if not spec.exists() or not table.exists():
            raise SystemExit(f'--resume: no campaign in {out}')
        # a field added since the campaign began holds its default there
        stored = {**_defaults(), **json.loads(spec.read_text())}
        if _as_json(stored) != _as_json(asdict(campaign)):  # a tuple is a list in JSON
            raise SystemExit(f'--resume: {spec} describes another campaign: '
                             f'{spec.read_text().strip()}')
        rows = read_rows(table)
    elif table.exists():
        raise SystemExit(f'{table} exists: --resume it or choose another --out')
    spec.write_text(json.dumps(asdict(campaign), indent=2) + '\n')
    columns = campaign.columns()
    done = {row['index'] for row in rows}
    todo = [i for i in range(campaign.trials) if i not in done]
    progress = Progress(campaign.trials, len(done), sum(bool(r['success']) for r in rows))
    results = (_ray(campaign, todo, workers, ray_address) if engine == 'ray'
               else _local(campaign, todo, workers))
    finished = False
    if not rows:
        write_rows(table, columns, rows)
    try:
        with table.open('a', newline='') as f:  # each row as it lands: a crash loses none
            writer = csv.writer(f, lineterminator='\n')
            for row in results:
                rows.append(row)
                writer.writerow([_cell(row[c]) for c in columns])
                f.flush()
                progress.update(row)
        finished = True
    except KeyboardInterrupt:
        print(f'interrupted: {len(rows)} of {campaign.trials} trials in {table}; '
              '--resume goes on', file=sys.stderr)
    finally:
        results.close()
        write_rows(table, columns, rows)  # in index order
    return sorted(rows, key=lambda r: r['index']), finished


def summary(campaign: Campaign, rows: list[dict], wall_time_s: float, finished: bool) -> dict:
    successes = sum(bool(r['success']) for r in rows)
    low, high = wilson_interval(successes, len(rows))
    reasons: dict[str, int] = {}
    for row in rows:
        if not row['success']:  # a refusal counts by its kind; its row has the details
            reason = row['failure'].split(':')[0]
            reasons[reason] = reasons.get(reason, 0) + 1
    return {'trials': len(rows), 'successes': successes,
            'success_rate': successes / len(rows) if rows else None,
            'wilson_95': [low, high], 'finished': finished, 'wall_time_s': round(wall_time_s, 1),
            'rule': campaign.rule.text, 'failures': reasons,
            'campaign': asdict(campaign)}


def main(argv: list[str] | None = None) -> int:
    # Ctrl-C keeps what is done, also when started from a shell that ignores SIGINT for
    # its background jobs
    signal.signal(signal.SIGINT, signal.default_int_handler)
    parser = argparse.ArgumentParser(prog='trial_campaign', description=__doc__.split('\n')[0],
                                     formatter_class=HelpFormatter)
    parser.add_argument('--trials', type=int, required=True, help='how many robots to fly')
    parser.add_argument('--seed', type=int, required=True,
                        help='the campaign seed: trial i flies uncertainty.draw(seed, i)')
    parser.add_argument('--mission', choices=MISSIONS, default='paper',
                        help="paper: the paper's open-loop thrust; hover: climb, hold, land")
    parser.add_argument('--condition', choices=tuple(CONDITIONS), default='pitch_yaw',
                        help='which of the pitch and yaw loops are on')
    parser.add_argument('--spread', type=float, default=1.0,
                        help='scale of every tolerance')
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1,
                        help='trials flown at once')
    parser.add_argument('--engine', choices=ENGINES, default='local',
                        help='local: a process pool here; ray: Ray tasks')
    parser.add_argument('--ray-address', help='a Ray cluster (none: a local instance)')
    parser.add_argument('--transport', choices=TRANSPORTS, default='offline',
                        help='offline: the loop without ROS; ros: the node processes')
    parser.add_argument('--com-shift-x-mm', type=float, default=0.0,
                        help='what-if: every robot\'s CoM this far forward (negative: back) '
                        'of its drawn offset, as moving mass on the robot would')
    parser.add_argument('--worst', type=int, default=3,
                        help='worst trials flown again through ROS for the report, --workers '
                        'of them at a time')
    parser.add_argument('--controller-param', action='append', default=[], metavar='NAME=VALUE',
                        help='a tvc_controller parameter other than its default, for every '
                        'trial (repeatable); part of the campaign: a --resume must give the same')
    parser.add_argument('--fault', action='append', default=[], metavar='KIND[:TARGET][,...]',
                        help='a fault in every trial, as jethr2_sim.faults writes it (repeatable;'
                        ' without at= its time is drawn after liftoff); the hover mission, '
                        'offline; trials are judged by the fault rule')
    parser.add_argument('--resume', action='store_true',
                        help='go on from DIR/campaign.csv')
    parser.add_argument('--out', type=Path, required=True, metavar='DIR',
                        help='the campaign folder')
    args = parser.parse_args(argv)
    if args.trials < 1 or args.workers < 1 or args.spread < 0:
        parser.error('--trials and --workers must be >= 1, --spread >= 0')
    if not abs(args.com_shift_x_mm) <= MAX_COM_SHIFT_MM:  # NaN too
        parser.error(f'--com-shift-x-mm must be within +-{MAX_COM_SHIFT_MM:g} mm')
    if args.ray_address and args.engine != 'ray':
        parser.error('--ray-address needs --engine ray')
    try:
        overrides = parse_overrides(args.controller_param, PARAMETERS, 'tvc_controller',
                                    OWN_FLAGS)
    except ValueError as error:
        parser.error(f'--controller-param: {error}')
    for text in args.fault:
        try:
            parse_fault(text)
        except ValueError as error:
            parser.error(f'--fault: {error}')
    if args.fault and (args.mission != 'hover' or args.transport != 'offline'):
        parser.error('--fault needs --mission hover and --transport offline')
    campaign = Campaign(args.trials, args.seed, args.mission, args.condition, args.spread,
                        args.transport, args.com_shift_x_mm * 1e-3, overrides,
                        tuple(args.fault))
    started = time.monotonic()
    rows, finished = run(campaign, args.out, args.workers, args.engine, args.ray_address,
                         args.resume)
    result = summary(campaign, rows, time.monotonic() - started, finished)
    (args.out / 'summary.json').write_text(json.dumps(result, indent=2) + '\n')
    if finished:
        from jethr2_trials.campaign_report import write_report
        try:
            write_report(campaign, rows, result, args.out, args.worst, args.workers)
        except KeyboardInterrupt:
            print(f'interrupted: no report.md; the campaign is in {args.out}/campaign.csv '
                  'and summary.json', file=sys.stderr)
            return 130
    print(json.dumps({k: result[k] for k in ('trials', 'successes', 'success_rate',
                                             'wilson_95', 'wall_time_s')}))
    return 0 if finished else 130


if __name__ == '__main__':
    sys.exit(main())
