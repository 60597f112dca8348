"""torque_bounds: the pitch-torque bounds of thrust difference (dt) and thrust vectoring
(tvc) about the CoM for a takeoff posture and body pitch (paper, Fig. 5 and Table 3), and
with --axis roll the roll-torque bounds of the foot fans' thrust difference (dt) and of
vectoring a foot fan sideways with its hip roll joint (hip_roll), against body roll.

  torque_bounds --posture P1 --method tvc --pitch-deg 5 [--waist-fan-spacing M] [--json]
  torque_bounds --plot fig5.png [--waist-fan-spacing M]
  torque_bounds --axis roll --posture P1 --method hip_roll --roll-deg 10 [--json]
  torque_bounds --axis roll --plot roll_bounds.png
  torque_bounds --fan-out all [--posture P] [--json]
"""
import argparse
import json
import math
import sys

import numpy as np

from jethr2_control.model import (
    METHODS,
    ROLL_METHODS,
    FanOutLimit,
    ForceModelParameters,
    fan_out_limit,
    pitch_torque_bounds,
    roll_torque_bounds,
)
from jethr2_msgs_py import contract, resources
from jethr2_msgs_py.cli import HelpFormatter
from jethr2_msgs_py.contract import GRAVITY
from jethr2_msgs_py.robot_model import (
    PAPER_POSTURE,
    PAPER_POSTURES,
    POSTURES,
    Posture,
    RobotModel,
    load_postures,
)

PLOT_PITCH_DEG = np.arange(-30, 31, 2.5)
# {posture: {method: [(angle [deg], tau_min, tau_max) [N m], ...]}}
Table = dict[str, dict[str, list[tuple[float, ...]]]]


def robot() -> tuple[dict[str, Posture], RobotModel]:
    """(postures, model) of the shipped robot: config/postures.yaml and the URDF."""
    postures, _ = load_postures(resources.config_path('postures.yaml'))
    return postures, RobotModel.from_file(resources.urdf_path())


def parameters(posture: str, waist_fan_spacing: float | None = None) -> ForceModelParameters:
    postures, model = robot()
    return ForceModelParameters.from_robot(model, postures[posture], waist_fan_spacing)


def _or_nan(bounds: tuple[float, float] | None) -> tuple[float, float]:
    """NaN where no thrust holds the weight at that angle (a gap in the plot)."""
    return bounds if bounds is not None else (math.nan, math.nan)


def roll_table() -> Table:
    """{posture: {method: [(roll_deg, tau_min, tau_max), ...]}} over the plot's angles."""
    postures, model = robot()
    return {posture: {method: [(deg, *_or_nan(roll_torque_bounds(
        model, postures[posture], method, math.radians(deg)))) for deg in PLOT_PITCH_DEG]
        for method in ROLL_METHODS} for posture in PAPER_POSTURES}


def bounds_table(waist_fan_spacing: float | None = None) -> Table:
    """{posture: {method: [(pitch_deg, tau_min, tau_max), ...]}} over the plot's pitches."""
    table: Table = {}
    for posture in PAPER_POSTURES:
        params = parameters(posture, waist_fan_spacing)
        table[posture] = {method: [
            (deg, *_or_nan(pitch_torque_bounds(params, method, math.radians(deg))))
            for deg in PLOT_PITCH_DEG] for method in METHODS}
    return table


def plot(path: str, table: Table, axis: str = 'pitch') -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figure, axes = plt.subplots(1, len(table), figsize=(13, 4.2), sharey=True)
    for ax, (posture, methods) in zip(axes, table.items()):
        for method, colour in zip(methods, ('tab:orange', 'tab:blue')):
            pitch, low, high = np.array(methods[method]).T
            ax.fill_between(pitch, low, high, alpha=0.25, color=colour)
            ax.plot(pitch, high, color=colour, label=f'{method.upper()} max')
            ax.plot(pitch, low, '--', color=colour, label=f'{method.upper()} min')
        ax.set_title(f'{posture}')
        ax.set_xlabel(f'body {axis} [deg] ' + ('(+ nose down)' if axis == 'pitch'
                                                 else '(+ left side up)'))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f'{axis} torque about the CoM [N m]')
    axes[0].legend(loc='lower left', fontsize=8)
    figure.suptitle(f'{axis.capitalize()}-torque bounds, vertical thrust >= Mg'
                    + (' (paper Fig. 5)' if axis == 'pitch' else ''))
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def ratio_lines(table: Table) -> list[str]:
    """The bounds of both methods and their ratio; a ratio of minima only where DT can
    make a nose-up torque at all (its minimum below zero)."""
    lines = ['posture  pitch[deg]        DT [N m]           TVC [N m]   TVC/DT max  TVC/DT min']
    for posture, methods in table.items():
        for (deg, dt_min, dt_max), (_, tvc_min, tvc_max) in zip(methods['dt'], methods['tvc']):
            if deg in (-30, -15, 0, 15, 30):
                ratio_min = f'{tvc_min / dt_min:10.2f}' if dt_min < 0 else '         -'
                lines.append(f'{posture:7}  {deg:10.1f}  {dt_min:6.2f} .. {dt_max:5.2f}  '
                             f'{tvc_min:7.2f} .. {tvc_max:5.2f}  {tvc_max / dt_max:10.2f}  '
                             f'{ratio_min}')
    return lines


def roll_lines(table: Table) -> list[str]:
    lines = ['posture  roll[deg]        DT [N m]    hip roll [N m]']
    for posture, methods in table.items():
        for (deg, dt_min, dt_max), (_, hr_min, hr_max) in zip(methods['dt'],
                                                              methods['hip_roll']):
            if deg in (-30, -15, 0, 15, 30):
                lines.append(f'{posture:7}  {deg:9.1f}  {dt_min:6.2f} .. {dt_max:5.2f}  '
                             f'{hr_min:7.2f} .. {hr_max:5.2f}')
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                     formatter_class=HelpFormatter)
    parser.add_argument('--axis', choices=('pitch', 'roll'), default='pitch',
                        help='the torque axis')
    parser.add_argument('--posture', choices=POSTURES, default=PAPER_POSTURE,
                        help='the posture whose bounds to compute')
    parser.add_argument('--method', choices=tuple(dict.fromkeys(METHODS + ROLL_METHODS)),
                        help='pitch: dt or tvc (default tvc); roll: dt or hip_roll (default dt)')
    parser.add_argument('--pitch-deg', type=float, default=0.0, help='body pitch [deg]')
    parser.add_argument('--roll-deg', type=float, default=0.0, help='body roll [deg]')
    parser.add_argument('--waist-fan-spacing', type=float, metavar='M',
                        help='L in m (none: the URDF waist-fan spacing)')
    parser.add_argument('--json', action='store_true', help='print {"tau_min", "tau_max"}')
    parser.add_argument('--plot', metavar='FILE.png', help='draw Fig. 5 and print TVC/DT ratios')
    parser.add_argument('--fan-out', choices=(*contract.FAN_NAMES, 'all'), metavar='FAN',
                        help='with that fan lost (or each, with all): the largest vertical '
                        'thrust at zero pitch and roll torque, and the touchdown speed it '
                        f'gives from {FAN_OUT_HEIGHT_M:g} m')
    args = parser.parse_args(argv)
    if args.fan_out:
        return fan_out_main(args)
    if args.waist_fan_spacing is not None and not 0 < args.waist_fan_spacing < 5:
        parser.error('--waist-fan-spacing must be between 0 and 5 m')
    if args.axis == 'roll':
        return roll_main(parser, args)
    method = args.method or 'tvc'
    if method not in METHODS:
        parser.error(f'--method for the pitch axis is one of {", ".join(METHODS)}')
    if args.plot:
        table = bounds_table(args.waist_fan_spacing)
        plot(args.plot, table)
        print('\n'.join(ratio_lines(table)))
        print(f'figure: {args.plot}')
        return 0
    bounds = pitch_torque_bounds(parameters(args.posture, args.waist_fan_spacing), method,
                                 math.radians(args.pitch_deg))
    return print_bounds(args, method, args.pitch_deg, bounds)


FAN_OUT_HEIGHT_M = 1.0  # the hover mission's height


def fan_out_lines(limits: list[FanOutLimit], mass_kg: float) -> list[str]:
    lines = [f'{"fan lost":16} {"lift [N]":>8} {"of Mg":>6} {"touchdown from 1 m":>19}  '
             'thrusts left [N]; foot pitch [deg]; push along x [N]']
    for r in limits:
        thrusts = ', '.join(f'{fan} {x:.1f}' for fan, x in r.thrusts_n.items())
        feet = ', '.join(f'{leg} {p:+.1f}' for leg, p in r.foot_pitch_deg.items()
                         if r.thrusts_n[f'{leg}_foot_fan'] > 0.0) or '-'
        speed = r.touchdown_speed(mass_kg, FAN_OUT_HEIGHT_M)
        lines.append(f'{r.lost:16} {r.lift_n:8.1f} {r.lift_n / (mass_kg * GRAVITY):6.2f} '
                     f'{speed:15.2f} m/s  {thrusts}; {feet}; {r.horizontal_n:+.1f}')
    return lines


def fan_out_main(args: argparse.Namespace) -> int:
    postures, model = robot()
    fans = contract.FAN_NAMES if args.fan_out == 'all' else (args.fan_out,)
    limits = [fan_out_limit(model, postures[args.posture], fan) for fan in fans]
    if args.json:
        print(json.dumps([{'lost': r.lost, 'lift_n': round(r.lift_n, 2),
                           'thrusts_n': {k: round(v, 2) for k, v in r.thrusts_n.items()},
                           'foot_pitch_deg': {k: round(v, 1) for k, v in r.foot_pitch_deg.items()},
                           'horizontal_n': round(r.horizontal_n, 2),
                           'touchdown_speed_m_s': round(r.touchdown_speed(
                               model.total_mass, FAN_OUT_HEIGHT_M), 2)} for r in limits]))
    else:
        print(f'{args.posture}, level, zero pitch and roll torque about the CoM, fans 0-50 N, '
              'feet within their reach (hips as they stand):')
        print('\n'.join(fan_out_lines(limits, model.total_mass)))
    return 0


def roll_main(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    method = args.method or 'dt'
    if method not in ROLL_METHODS:
        parser.error(f'--method for the roll axis is one of {", ".join(ROLL_METHODS)}')
    if args.plot:
        table = roll_table()
        plot(args.plot, table, 'roll')
        print('\n'.join(roll_lines(table)))
        print(f'figure: {args.plot}')
        return 0
    postures, model = robot()
    bounds = roll_torque_bounds(model, postures[args.posture], method, math.radians(args.roll_deg))
    return print_bounds(args, method, args.roll_deg, bounds)


def print_bounds(args: argparse.Namespace, method: str, angle_deg: float,
                 bounds: tuple[float, float] | None) -> int:
    if bounds is None:
        print(f'no thrust holds the weight at {angle_deg} deg', file=sys.stderr)
        return 1
    tau_min, tau_max = (round(v, 2) for v in bounds)
    if args.json:
        print(json.dumps({'tau_min': tau_min, 'tau_max': tau_max}))
    else:
        print(f'{args.posture} {args.axis} {method} at {angle_deg} deg: '
              f'{tau_min} ... {tau_max} N m')
    return 0


if __name__ == '__main__':
    sys.exit(main())
