"""trial_campaign's report: DIR/report.md, the sensitivity figure (each drawn error
against the worst attitude, failures marked), what the failures have in common, and the
worst trials flown again through the ROS processes into bags (DIR/worst/trial_NNNNN/bag)."""
from __future__ import annotations

import math
import sys
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from jethr2_trials import uncertainty
from jethr2_trials.flights import fly_ros
from jethr2_trials.review_trial import PAGE, render
from jethr2_trials.success import FAULT_WINDOW_S

FIGURE = 'sensitivity.png'
COMMON_SHOWN = 5  # parameters listed under "what the failures have in common"


def _escaped(text: str) -> str:
    """A table cell: the failures name angles as |pitch|."""
    return text.replace('|', '\\|')


def sensitivity_figure(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    names = uncertainty.NAMES
    cols = 4
    lines = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(lines, cols, figsize=(4 * cols, 2.6 * lines), squeeze=False)
    worst = np.array([min(r['worst_attitude_deg'], 90.0) for r in rows])
    failed = np.array([not r['success'] for r in rows])
    for ax, name in zip(axes.flat, names):
        x = np.array([r[name] for r in rows])
        ax.scatter(x[~failed], worst[~failed], s=8, color='tab:blue', label='success')
        ax.scatter(x[failed], worst[failed], s=18, marker='x', color='tab:red', label='failure')
        ax.set_xlabel(name, fontsize=8)
        ax.set_ylabel('worst |roll|, |pitch| [deg]', fontsize=7)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.axis('off')
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def in_common(rows: list[dict], spread: float) -> list[tuple[str, float, float, float]]:
    """(parameter, mean of the failures, mean of the successes, their difference in
    tolerance widths), largest difference first: what the failures share."""
    failed = [r for r in rows if not r['success']]
    passed = [r for r in rows if r['success']]
    if not failed or not passed:
        return []
    found = []
    for tolerance in uncertainty.TOLERANCES:
        bad = float(np.mean([r[tolerance.name] for r in failed]))
        good = float(np.mean([r[tolerance.name] for r in passed]))
        width = tolerance.width * spread or 1.0
        found.append((tolerance.name, bad, good, (bad - good) / width))
    return sorted(found, key=lambda f: -abs(f[3]))


def by_balance(campaign, rows: list[dict]) -> list[tuple[str, int, int]]:
    """(band, trials, successes) by the hover balance of each flown CoM, as tvc_controller
    weighs it standing (Balance): the waist-fan trim left at hover thrust once the CoM's
    is paid, against balance_margin_n. Beyond what the fans have, the feet carry the rest
    and push the robot forward (README, "Campaigns")."""
    from jethr2_control.controller import TvcController
    from jethr2_msgs_py import resources
    from jethr2_msgs_py.robot_model import RobotModel, load_postures
    postures, _ = load_postures(resources.config_path('postures.yaml'))
    controller = TvcController.with_overrides(campaign.controller_parameters(), postures,
                                              RobotModel.from_file(resources.urdf_path()))
    margin = controller.config.balance_margin_n
    bands = [('short: the feet must carry trim', -math.inf, 0.0),
             (f'0 to {margin:g} N left (a warning standing)', 0.0, margin),
             (f'{margin:g} N or more left', margin, math.inf)]
    counts = {label: [0, 0] for label, _, _ in bands}
    for row in rows:
        left = controller.attitude.trim.balance(flown_plant(campaign, row)['com_offset_m'][0]).left_n
        label = next(label for label, low, high in bands if low <= left < high)
        counts[label][0] += 1
        counts[label][1] += bool(row['success'])
    return [(label, *counts[label]) for label, _, _ in bands]


def worst_rows(rows: list[dict], count: int) -> list[dict]:
    """The worst trial of each way of failing (the most common way first), then the other
    failures and the successes, each by its worst attitude."""
    ranked = sorted(rows, key=lambda r: (bool(r['success']), -r['worst_attitude_deg']))
    ways: dict[str, list[dict]] = {}
    for row in ranked:
        if not row['success']:
            ways.setdefault(row['failure'], []).append(row)
    firsts = [trials[0] for trials in sorted(ways.values(), key=len, reverse=True)]
    return (firsts + [r for r in ranked if r not in firsts])[:count]


def reflow(campaign, row: dict, out: Path, lane: int) -> tuple[Path, dict]:
    """Trial `row` once more, through the ROS processes in lockstep, into a bag in out, on
    the domain of its lane (flights.lane_domain): (bag, metrics)."""
    metrics, bag = fly_ros(campaign, row['trial_seed'], flown_plant(campaign, row), out, lane)
    return bag, metrics


def flown_plant(campaign, row: dict) -> dict:
    """The plant parameters trial `row` flew: its drawn errors, the campaign's what-if
    added (Campaign.plant_parameters)."""
    return campaign.plant_parameters({name: row[name] for name in uncertainty.NAMES})


def write_report(campaign, rows: list[dict], result: dict, out: Path, worst: int,
                 workers: int = 1) -> None:
    """report.md and what it shows. The worst trials fly again workers at a time, each on
    a domain of its own; this process draws the figure and each flight's review page while
    the others fly."""
    # the ROS re-flights inject no fault yet: a fault campaign's report has none
    chosen = worst_rows(rows, 0 if campaign.faults else worst)
    flown: dict[int, Any] = {}  # index -> (bag, metrics, review page), or the error
    slots = max(1, min(workers, len(chosen)))
    # spawn: a worker must not inherit this process's matplotlib state (a pool with no job
    # starts no process)
    with ProcessPoolExecutor(slots, mp_context=get_context('spawn')) as pool:
        waiting = list(chosen)
        flying: dict[Future, int] = {}

        def launch() -> None:  # none waits in the pool's queue: after a Ctrl-C none starts
            while waiting and len(flying) < slots:
                row = waiting.pop(0)
                directory = out / 'worst' / f'trial_{row["index"]:05d}'
                lane = len(chosen) - len(waiting)  # the trials' own indices may share one
                try:
                    flying[pool.submit(reflow, campaign, row, directory, lane)] = row['index']
                except BrokenProcessPool as error:  # a worker died (killed): none flies more
                    flown[row['index']] = error
        launch()
        sensitivity_figure(rows, out / FIGURE)
        while flying:
            for flight in wait(flying, return_when=FIRST_COMPLETED).done:
                index = flying.pop(flight)
                launch()
                try:
                    bag, metrics = flight.result()
                    flown[index] = (bag, metrics, render(bag, bag.parent))
                except Exception as error:  # a report without this one bag, not no report
                    print(f're-flying trial {index} through ROS failed: {error}',
                          file=sys.stderr)
                    flown[index] = error
    _write_report(campaign, rows, result, out, chosen, flown)


def _write_report(campaign, rows: list[dict], result: dict, out: Path, chosen: list[dict],
                  flown: dict[int, Any]) -> None:
    rule = campaign.rule
    low, high = result['wilson_95']
    lines = [
        f'# Campaign: {result["trials"]} trials, {campaign.mission} mission, '
        f'{campaign.condition}, spread {campaign.spread:g}, seed {campaign.seed}', '',
        *([f'What-if: every robot\'s CoM {campaign.com_shift_x_m * 1e3:+g} mm along x from '
           'its drawn offset (--com-shift-x-mm); the table keeps the drawn offsets.', '']
          if campaign.com_shift_x_m else []),
        *([f'Faults in every trial: {", ".join(campaign.faults)} (without at=: drawn uniform '
           f'over {FAULT_WINDOW_S[0]:g}-{FAULT_WINDOW_S[1]:g} s after liftoff); no re-flight through ROS (it '
           'injects no fault yet).', ''] if campaign.faults else []),
        f'Success rule: {rule.text}.', '',
        f'**Success rate {result["success_rate"]:.3f}** ({result["successes"]} of '
        f'{result["trials"]}); 95 % Wilson interval [{low:.3f}, {high:.3f}]. Transport: '
        f'{campaign.transport}; wall time {result["wall_time_s"]} s.', '',
    ]
    if result['failures']:
        lines += ['| failure | trials |', '|---|---|']
        lines += [f'| {_escaped(reason)} | {n} |' for reason, n in
                  sorted(result['failures'].items(), key=lambda item: -item[1])]
        lines.append('')
    lines += [f'![sensitivity]({FIGURE})', '',
              'Each drawn error against the trial\'s worst |roll| or |pitch| (judged window; '
              'capped at 90 deg), failures as red crosses.', '']
    common = in_common(rows, campaign.spread)
    if common:
        lines += ['## What the failures have in common', '',
                  'Mean of each error over the failures and over the successes, and their '
                  'difference in tolerance widths (sigma, or half-width) at this spread:', '',
                  '| error | failures | successes | difference [widths] |', '|---|---|---|---|']
        lines += [f'| {name} | {bad:.4g} | {good:.4g} | {diff:+.2f} |'
                  for name, bad, good, diff in common[:COMMON_SHOWN]]
        lines.append('')
    if campaign.mission == 'hover':
        lines += ['## Hover balance', '',
                  'Trials by the waist-fan trim their CoM leaves at hover thrust (tvc_controller\'s '
                  '`Balance`, README "Campaigns"):', '',
                  '| trim left | trials | successes |', '|---|---|---|']
        lines += [f'| {label} | {n} | {ok} |' for label, n, ok in by_balance(campaign, rows)]
        lines.append('')
    if chosen:
        lines += ['## The worst trials, flown again through ROS', '',
                  f'| trial | failure | worst attitude in the campaign ({campaign.transport}) '
                  '[deg] | flown again | bag | review |', '|---|---|---|---|---|---|']
        for row in chosen:
            flight = flown[row['index']]
            if isinstance(flight, Exception):
                lines.append(f'| {row["index"]} | {_escaped(row["failure"] or "-")} | '
                             f'{row["worst_attitude_deg"]:.2f} | failed: {flight} | - | - |')
                continue
            bag, metrics, page = flight
            ros = [abs(metrics[key]) for key in rule.attitude if metrics.get(key) is not None]
            lines.append(f'| {row["index"]} | {_escaped(row["failure"] or "-")} | '
                         f'{row["worst_attitude_deg"]:.2f} | '
                         f'{max(ros) if ros else float("nan"):.2f} | '
                         f'`{bag.relative_to(out)}` | [{PAGE}]({page.relative_to(out)}) |')
        lines += ['', 'Each review page says what happened in that flight; the metrics again: '
                  '`analyze_trial DIR/worst/trial_NNNNN/bag`.', '']
    (out / 'report.md').write_text('\n'.join(lines))
