"""review_trial BAG [--out DIR]: one page per flight, DIR/review.html, as PX4's Flight
Review gives for drones: a verdict, the metrics, the timeline of events, the plots that
say why, saturation, every warning and the run's parameters. Self-contained (figures
inline, no network): it opens in any browser, also copied off the machine. Works on sim,
hardware-in-the-loop and robot bags; what a bag lacks is said on the page."""
import argparse
import base64
import html
import io
import math
import sys
from datetime import datetime
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

from jethr2_msgs_py import contract
from jethr2_msgs_py.cli import HelpFormatter
from jethr2_trials import review
from jethr2_trials.analysis import (
    ANGLES,
    compute_metrics,
    liftoff_and_takeoff,
    load_trial,
)
from jethr2_trials.success import RULES

PAGE = 'review.html'
SOURCE = {True: 'simulation (ground truth present)', False: 'no ground truth: robot or HIL'}
MARKED_EVENTS = ('takeoff', 'liftoff (controller)', 'failsafe', 'e-stop', 'e-stop pressed',
                 'landing', 'touchdown (controller)')
# the limits the verdict holds the attitude to, with the window they apply in (campaign's rules)
ATTITUDE_LIMITS = {
    'paper': ('in the 2 s after liftoff', '_abs_max_within_2s_deg',
              {'roll': 10.0, 'pitch': 5.0, 'yaw': 10.0}),
    'hover': ('from 1 s after liftoff to touchdown', '_abs_max_flight_deg',
              {'roll': 2.0, 'pitch': 2.0, 'yaw': 5.0}),
}
# how the headline names a failed check
FAILED = {'took off': 'no liftoff', 'reached height': 'height not reached',
          'attitude within limits': 'attitude beyond its limits', 'no failsafe': 'failsafe',
          'no e-stop': 'e-stop'}
# The page checks itself once loaded: every figure decoded, no script or resource error.
# A browser test reads the result from the body's data attributes.
SELF_CHECK = """<script>
window.reviewErrors = [];
window.addEventListener('error', function (e) {
  window.reviewErrors.push(e.message || ('cannot load ' + (e.target && e.target.src)));
}, true);
window.addEventListener('load', function () {
  var images = Array.prototype.slice.call(document.images);
  var drawn = images.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.dataset.figures = images.length;
  document.body.dataset.drawn = drawn.length;
  document.body.dataset.errors = window.reviewErrors.join('; ');
  document.body.dataset.ready = 'yes';
});
</script>"""
STYLE = """<style>
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1150px; color: #222; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; } h2 { font-size: 1.15em; margin-top: 1.6em;
border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
td, th { border: 1px solid #ddd; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } .num { text-align: right; font-family: monospace; }
.verdict { font-size: 1.2em; padding: 0.6em 0.9em; border-radius: 4px; margin: 0.8em 0; }
.good { background: #e3f4e3; } .bad { background: #fbe3e3; } .unknown { background: #f4f0dc; }
.pass { color: #1a7f1a; } .fail { color: #b01c1c; font-weight: bold; } .open { color: #8a6d00; }
img { max-width: 100%; } .note { color: #666; font-size: 0.9em; }
.WARN { background: #fff5d6; } .ERROR, .STALE { background: #fbe3e3; }
</style>"""


def _png(figure):
    buffer = io.BytesIO()
    figure.tight_layout()
    figure.savefig(buffer, format='png', dpi=90)
    plt.close(figure)
    return base64.b64encode(buffer.getvalue()).decode('ascii')


def _mark(axes, events, t0):
    for ax in np.atleast_1d(axes).ravel():
        for event in events:
            if event.what in MARKED_EVENTS:
                color = 'tab:red' if event.what in ('failsafe', 'e-stop', 'e-stop pressed') \
                    else '0.6'
                ax.axvline(event.t - t0, color=color, lw=0.8, ls='--')


def _finish(axes, xlabel='time [s]'):
    for ax in np.atleast_1d(axes).ravel():
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc='best')
    np.atleast_1d(axes).ravel()[-1].set_xlabel(xlabel)


def attitude_plot(log, trial, events):
    figure, axes = plt.subplots(3, 1, figsize=(11, 6.5), sharex=True)
    t0 = log.t0
    for row, axis in enumerate(ANGLES):
        ax = axes[row]
        if len(log.status):
            t, measured = log.status.array(f'{axis}_deg')
            ax.plot(t - t0, measured, label=f'{axis} (IMU, as the controller saw it)')
            ax.plot(t - t0, log.status.array(f'{axis}_setpoint_deg')[1], 'k--', lw=1,
                    label='setpoint')
        elif trial.attitude_source == 'imu' and len(trial.attitude.t):
            ax.plot(trial.attitude.t - t0, np.degrees(trial.attitude.values[:, row]),
                    label=f'{axis} (IMU)')
        if trial.attitude_source == 'ground_truth' and len(trial.attitude.t):
            ax.plot(trial.attitude.t - t0, np.degrees(trial.attitude.values[:, row]),
                    color='0.5', lw=0.8, label=f'{axis} (ground truth)')
        ax.set_ylabel(f'{axis} [deg]')
    _mark(axes, events, t0)
    _finish(axes)
    return _png(figure)


def feet_plot(log, events):
    figure, axes = plt.subplots(1, 2, figsize=(11, 3.3), sharey=True)
    for column, leg in enumerate(contract.LEGS):
        ax = axes[column]
        for stream, label in ((log.feet_commanded, 'commanded'),
                              (log.feet_measured, 'measured (joint_states)')):
            if len(stream):
                t = np.array(stream.t) - log.t0
                ax.plot(t, np.degrees([v[column] for v in stream.values]), label=label)
        ax.set_title(f'{leg} foot pitch (base_link)', fontsize=10)
        ax.set_ylabel('[deg]')
    _mark(axes, events, log.t0)
    for ax in axes:
        ax.set_xlabel('time [s]')
    _finish(axes)
    return _png(figure)


def thrust_plot(log, events):
    figure, axes = plt.subplots(2, 2, figsize=(11, 5), sharex=True, sharey=True)
    for ax, fan in zip(axes.ravel(), contract.FAN_NAMES):
        for stream, label in ((log.thrust_commanded, 'commanded'),
                              (log.thrust_produced, 'produced (fan_states)')):
            if len(stream):
                ax.plot(np.array(stream.t) - log.t0,
                        [v.get(fan, math.nan) for v in stream.values], label=label)
        ax.set_title(fan, fontsize=10)
        ax.set_ylabel('thrust [N]')
    _mark(axes, events, log.t0)
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    _finish(axes)
    return _png(figure)


def contributions_plot(log, events):
    laws = (('pitch', 'deg', 'pitch law: common foot pitch [deg]'),
            ('yaw', 'deg', 'yaw law: differential foot pitch [deg]'),
            ('roll', 'n', 'roll law: foot-fan thrust difference [N]'),
            ('height', 'm_s2', 'height law: vertical acceleration [m/s^2]'))
    figure, axes = plt.subplots(4, 1, figsize=(11, 8), sharex=True)
    for ax, (law, unit, title) in zip(axes, laws):
        for term in 'pid':
            t, values = log.status.array(f'{law}_{term}_{unit}')
            ax.plot(t - log.t0, values, lw=1, label=term.upper())
        ax.set_title(title, fontsize=10)
    _mark(axes, events, log.t0)
    _finish(axes)
    return _png(figure)


def height_plot(log, events):
    figure, axes = plt.subplots(2, 1, figsize=(11, 5), sharex=True)
    if log.has_ground_truth:
        t, z = log.height_truth.array()
        axes[0].plot(t - log.t0, z - z[0], label='ground truth (above the start)')
        climb = np.gradient(z, t) if len(t) > 1 else np.zeros_like(z)
        axes[1].plot(t - log.t0, climb, label='ground truth')
    if len(log.status):
        t, estimate = log.status.array('height_estimate_m')
        axes[0].plot(t - log.t0, estimate, label="controller's estimate")
        axes[0].plot(t - log.t0, log.status.array('height_setpoint_m')[1], 'k--', lw=1,
                     label='setpoint (hover mission)')
        axes[1].plot(t - log.t0, log.status.array('climb_rate_estimate_m_s')[1],
                     label="controller's estimate")
    axes[0].set_ylabel('height [m]')
    axes[1].set_ylabel('climb rate [m/s]')
    _mark(axes, events, log.t0)
    _finish(axes)
    return _png(figure)


def timing_plot(log):
    figure, axes = plt.subplots(1, 2, figsize=(11, 3.3))
    for (t, gaps), label in zip(review.imu_gaps(log), ('between stamps',
                                                       'between arrivals at the recorder')):
        axes[0].plot(t, gaps * 1e3, '.', ms=2, label=label)
    axes[0].set_title('IMU inter-sample gaps', fontsize=10)
    axes[0].set_ylabel('[ms]')
    axes[0].set_xlabel('time from the first sample [s]')
    stamps, latency = review.command_latency_s(log)
    if len(stamps):
        axes[1].plot(stamps - log.t0, latency * 1e3, '.', ms=2)
    axes[1].set_title('controller latency: fan_commands arrival - IMU arrival (recorder clock)',
                      fontsize=9)
    axes[1].set_ylabel('[ms]')
    axes[1].set_xlabel('time [s]')
    _finish(axes[:1], 'time from the first sample [s]')
    return _png(figure)


def bus_plot(log):
    """CAN bus load (odrive_bridge) and recorder drops, the panels the bag has data for, or
    None when it has neither."""
    panels = [(series, title, unit) for series, title, unit in (
        (review.diagnostic_series(log, 'odrive_bridge', 'bus_load_typical_pct'),
         'CAN bus load, typical frame (odrive_bridge)', '[%]'),
        (review.diagnostic_series(log, 'trial_recorder', 'dropped'),
         'messages the recorder could not write (all topics)', 'messages'))
        if len(series[0])]
    if not panels:
        return None
    figure, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.0), squeeze=False)
    for ax, ((t, values), title, unit) in zip(axes[0], panels):
        ax.plot(t - log.t0, values, '.-')
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(unit)
        ax.set_xlabel('time [s]')
        ax.grid(alpha=0.3)
    return _png(figure)


def _table(header, rows, classes=None):
    head = ''.join(f'<th>{html.escape(str(h))}</th>' for h in header)
    body = []
    for k, row in enumerate(rows):
        css = f' class="{classes[k]}"' if classes and classes[k] else ''
        cells = ''.join(
            f'<td class="num">{_format(c)}</td>' if isinstance(c, (int, float))
            and not isinstance(c, bool) else f'<td>{html.escape(_format(c))}</td>' for c in row)
        body.append(f'<tr{css}>{cells}</tr>')
    return f'<table><tr>{head}</tr>{"".join(body)}</table>'


def _format(value):
    if value is None:
        return '-'
    if isinstance(value, float):
        return f'{value:.3f}' if math.isfinite(value) else '-'
    return str(value)


def verdict(log, metrics, events, mission, hover_height_m):
    """(css class, headline, [(check, 'pass'/'fail'/'open', text)])."""
    checks = []
    liftoff = metrics.get('liftoff_time_s')
    checks.append(('took off', 'pass' if liftoff is not None else 'fail',
                   f'liftoff {liftoff:.2f} s after the fans started ({metrics["attitude_source"]})'
                   if liftoff is not None else 'no liftoff'))
    target = 1.0 if mission == 'paper' else hover_height_m
    if log.has_ground_truth:
        if mission == 'paper':
            height = metrics.get('max_height_within_2s_m')
            ok = height is not None and height >= target
            text = f'{_format(height)} m within 2 s of liftoff (needed: {target:g} m)'
        else:
            reached = metrics.get('time_to_hover_height_s')
            ok = reached is not None and reached <= 4.0
            text = (f'within 5 cm of {target:g} m {_format(reached)} s after liftoff'
                    if reached is not None else f'never within 5 cm of {target:g} m')
        checks.append(('reached height', 'pass' if ok else 'fail', text))
    else:
        _, estimate = log.status.array('height_estimate_m') if len(log.status) else ([], [])
        best = float(np.nanmax(estimate)) if len(estimate) else None
        checks.append(('reached height', 'open', 'not judged (no ground truth); the '
                       f"controller's estimate peaked at {_format(best)} m (target {target:g} m)"))
    window, suffix, limits = ATTITUDE_LIMITS[mission]
    worst = {axis: metrics.get(f'{axis}{suffix}') for axis in limits}
    if any(v is None for v in worst.values()):
        checks.append(('attitude within limits', 'open', f'not judged: no attitude {window}'))
    else:
        beyond = [f'|{a}| {v:.1f} > {limits[a]:g} deg' for a, v in worst.items() if v > limits[a]]
        checks.append(('attitude within limits', 'fail' if beyond else 'pass',
                       '; '.join(beyond) if beyond else
                       ', '.join(f'|{a}| {v:.1f} <= {limits[a]:g} deg' for a, v in worst.items())
                       + f' {window} ({metrics["attitude_source"]})'))
    failsafe = review.first_failsafe(events)
    if failsafe:
        checks.append(('no failsafe', 'fail',
                       f'failsafe at {failsafe.t - log.t0:.3f} s: {failsafe.detail}'))
    elif len(log.status):
        checks.append(('no failsafe', 'pass', 'none'))
    else:
        checks.append(('no failsafe', 'open', 'unknown (no controller/status)'))
    stops = [e for e in events if e.what in ('e-stop', 'e-stop pressed')]
    checks.append(('no e-stop', 'fail' if stops else 'pass',
                   f'e-stop at {stops[0].t - log.t0:.3f} s' if stops else 'none'))
    # a failsafe or an e-stop first: what followed came from it
    failed = [FAILED[name] for name, state, _ in sorted(
        checks, key=lambda c: c[0] not in ('no failsafe', 'no e-stop')) if state == 'fail']
    if failsafe:
        failed[failed.index(FAILED['no failsafe'])] = f'failsafe ({failsafe.detail})'
    if failed:
        return 'bad', 'The flight went wrong: ' + '; '.join(failed), checks
    if any(state == 'open' for _, state, _ in checks):
        return 'unknown', 'No fault seen, but not everything could be judged from this bag', \
            checks
    rule = RULES[mission]
    failure = rule.check({**metrics, 'failsafes': 0})
    if failure:
        return 'bad', f'The flight misses the {mission} mission\'s rule: {failure}', checks
    return 'good', f'A good flight: it meets the {mission} mission\'s rule', checks


def render(bag, out_dir):
    """Writes out_dir/review.html for the bag; returns its path."""
    bag = Path(bag)
    # a trial's bag is DIR/bag: the trial is DIR
    name = f'{bag.resolve().parent.name}/{bag.name}' if bag.name == 'bag' else bag.name
    log = review.load_flight(bag)
    trial = load_trial(bag)
    parameters = log.parameters
    mission = parameters.get('mission', 'paper')
    if mission not in ATTITUDE_LIMITS:
        mission = 'paper'
    hover_height = review.number(parameters.get('hover_height_m', 1.0))
    hover_time = review.number(parameters.get('hover_time_s', 3.0))
    metrics = compute_metrics(trial, None, hover_height if mission == 'hover' else None,
                              hover_time)
    _, truth_liftoff_t = liftoff_and_takeoff(trial)
    events = review.timeline(
        log, truth_liftoff_t if trial.attitude_source == 'ground_truth' else None)
    metrics['failsafes'] = sum(e.what == 'failsafe' for e in events)
    css, headline, checks = verdict(log, metrics, events, mission, hover_height)
    fractions, flight_s = review.saturation(log)
    parts = [f'<h1>Flight review: {html.escape(name)}</h1>',
             f'<p class="note">{html.escape(str(bag.resolve()))} &middot; mission '
             f'<b>{html.escape(mission)}</b> &middot; '
             f'{SOURCE[log.has_ground_truth]}'
             f' &middot; reviewed {datetime.now():%Y-%m-%d %H:%M}. Times are seconds from the '
             'bag\'s first sample; + pitch is nose down, + yaw counter-clockwise (REP-103).</p>',
             f'<div class="verdict {css}" id="verdict">{html.escape(headline)}</div>',
             _table(('check', 'result', 'detail'),
                    [(name, {'pass': 'yes', 'fail': 'NO', 'open': '?'}[state], text)
                     for name, state, text in checks],
                    [{'pass': 'pass', 'fail': 'fail', 'open': 'open'}[s] for _, s, _ in checks])]
    gaps = log.missing()
    if gaps:
        parts += ['<h2>What this bag lacks</h2><ul>'] + [
            f'<li>{html.escape(g)}</li>' for g in gaps] + ['</ul>']
    parts += ['<h2 id="timeline">Timeline</h2>',
              _table(('t [s]', 'event', 'detail'),
                     [(e.t - log.t0, e.what, e.detail) for e in events],
                     ['fail' if e.what in ('failsafe', 'e-stop', 'e-stop pressed') else ''
                      for e in events])
              if events else '<p class="note">no events (no controller/status)</p>']
    parts += ['<h2>Metrics</h2>', _table(('metric', 'value'), sorted(metrics.items()))]
    figures = [('Attitude and setpoint', attitude_plot(log, trial, events))]
    if len(log.feet_commanded) or len(log.feet_measured):
        figures.append(('Foot pitch, commanded and measured', feet_plot(log, events)))
    if len(log.thrust_commanded) or len(log.thrust_produced):
        figures.append(('Thrust per fan, commanded and produced', thrust_plot(log, events)))
    if len(log.status):
        figures.append(("The laws' P, I and D contributions", contributions_plot(log, events)))
    if log.has_ground_truth or len(log.status):
        figures.append(('Height and climb rate', height_plot(log, events)))
    if len(log.imu):
        figures.append(('IMU gaps and controller latency', timing_plot(log)))
    bus = bus_plot(log)
    if bus is not None:
        figures.append(('CAN bus load and recorder drops', bus))
    for title, png in figures:
        parts += [f'<h2>{html.escape(title)}</h2>',
                  f'<img alt="{html.escape(title)}" src="data:image/png;base64,{png}">']
    parts.append('<p class="note">Dashed lines: takeoff, liftoff, landing, touchdown (grey); '
                 'failsafe and e-stop (red).</p>')
    parts += [f'<h2>Saturation ({flight_s:.2f} s of flight)</h2>',
              _table(('actuator or law', 'share of flight time saturated'),
                     [(name, f'{100 * share:.1f} %') for name, share in fractions.items()])
              if fractions else '<p class="note">no controller/status: unknown</p>']
    warnings = review.problems(log)
    parts += ['<h2>Warnings and errors (diagnostics)</h2>',
              _table(('t [s]', 'source', 'level', 'message', 'reports'),
                     [(t - log.t0, name, level, message, repeats)
                      for t, name, level, message, repeats in warnings],
                     [level for _, _, level, _, _ in warnings])
              if warnings else '<p class="note">none</p>']
    parts += ['<h2>Parameters of the run (tvc_controller)</h2>',
              _table(('parameter', 'value'), sorted(parameters.items()))
              if parameters else '<p class="note">not in this bag</p>']
    page = ('<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<title>Flight review: {html.escape(name)}</title>{STYLE}{SELF_CHECK}'
            '</head><body>\n' + '\n'.join(parts) + '\n</body></html>\n')
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / PAGE
    path.write_text(page, encoding='utf-8')
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                     formatter_class=HelpFormatter)
    parser.add_argument('bag', help='bag directory (or a bare .mcap / .db3 file)')
    parser.add_argument('--out', help='folder for review.html (none: the bag\'s folder)')
    args = parser.parse_args(argv)
    bag = Path(args.bag)
    if not bag.exists():
        print(f'review_trial: no bag at {bag}', file=sys.stderr)
        return 1
    out = Path(args.out) if args.out else bag.resolve().parent
    try:
        path = render(bag, out)
    except Exception as error:  # rosbags raises several kinds for a bad bag
        print(f'review_trial: cannot review {bag}: {error}', file=sys.stderr)
        return 1
    print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
