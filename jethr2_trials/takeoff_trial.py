"""takeoff_trial: one simulated takeoff, end to end.

Starts sim_plant (paused, lockstep unless told otherwise), tvc_controller and
trial_recorder as separate processes, arms, takes off, runs --duration seconds of sim
time, stops everything (also on Ctrl-C or when a node fails) and writes metrics.json
next to the bag. With --backend hil, hil_plant serves the simulation through the devices'
wire protocols and the hardware stack flies it in real time: imu_driver, range_driver,
odrive_bridge (slcan), fan_bridge and tvc_controller, armed as on the robot (ODrive
enable, controller arm, fan_bridge arm). Exit status: 0 done, 1 the trial failed, 130
interrupted.
"""
import argparse
import json
import os
import sys
from datetime import datetime
from pathlib import Path

from std_srvs.srv import SetBool, Trigger

from jethr2_control.config import CONDITIONS, MISSIONS, PARAMETERS
from jethr2_control.supervisor import ARM_REFUSALS_WAITING_CURES
from jethr2_msgs_py import contract
from jethr2_msgs_py.cli import HelpFormatter
from jethr2_msgs_py.params import SCHEDULING_PARAMETERS, parse_overrides
from jethr2_msgs_py.robot_model import DEFAULT_POSTURE, POSTURES
from jethr2_msgs_py.scheduling import priority_argument
from jethr2_sim import hil_node, plant_node
from jethr2_sim.pacing import MODES
from jethr2_sim.physics import BUILDS, PLANT_PARAMETERS
from jethr2_trials.analysis import compute_metrics, load_trial, standing_time_s
from jethr2_trials.processes import Processes, TrialError, ros_args, ros_environment, stop_on_signals
from jethr2_trials.stacks import BACKENDS, HIL_PLANT_REALTIME_PRIORITY, make_stack
from jethr2_trials.trial_client import (
    STARTUP_TIMEOUT_S,
    TrialClient,
    TrialRefused,
    call_until_success,
)


def run_trial(condition='pitch_yaw', duration_s=3.0, out_dir=None, seed=0, pacing='lockstep',
              posture=DEFAULT_POSTURE, plant_parameters=None, controller_parameters=None, env=None,
              mission='paper', hover_height_m=1.0, hover_time_s=3.0, build='nominal',
              backend='sim', stack_priority=0):
    """Run one trial; returns (metrics dict, bag path). Raises TrialError on failure.
    backend hil: the hardware stack behind hil_plant, in real time (pacing is ignored),
    its nodes at SCHED_FIFO stack_priority when that is > 0 (stacks.HilStack)."""
    pitch, yaw = CONDITIONS[condition]
    controller_parameters = {'mission': mission, 'hover_height_m': hover_height_m,
                             'hover_time_s': hover_time_s, **(controller_parameters or {})}
    out = Path(out_dir or Path('trials') / datetime.now().strftime(f'%Y%m%d-%H%M%S-{condition}'))
    bag = out / 'bag'
    if bag.exists():
        raise TrialError(f'{bag} exists already; choose another --out')
    out.mkdir(parents=True, exist_ok=True)
    env = ros_environment(env)
    # The runner's own participant lives under the same network settings as its children.
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env['ROS_AUTOMATIC_DISCOVERY_RANGE']
    stack = make_stack(backend, pacing, stack_priority)
    processes = Processes(out, env)
    client = None
    plant_args = {'seed': seed, 'posture': posture, 'build': build, **stack.plant_defaults(),
                  **(plant_parameters or {})}
    controller_args = dict(use_sim_time=stack.sim_time, enable_pitch_control=pitch,
                           enable_yaw_control=yaw, posture=posture, **controller_parameters)
    # the bag holds duration_s from the fans' start, where compute_metrics counts from
    standing_s = standing_time_s(controller_parameters)
    try:
        client = TrialClient(env['ROS_DOMAIN_ID'])
        stack.start(processes, client, out, plant_args, controller_args)
        processes.start('trial_recorder', 'jethr2_trials.recorder', ros_args(
            use_sim_time=stack.sim_time, output=str(bag)))
        for service in (client.arm, client.takeoff, *stack.services(client)):
            client.wait_for(service.service_is_ready, STARTUP_TIMEOUT_S,
                            f'service {service.srv_name}', processes)
        published = [t for t in contract.RECORDED_TOPICS if t not in contract.LATCHED_TOPICS]
        # the rangefinder reads on while paused (sim_plant repeats it for late joiners)
        client.wait_for(lambda: client.recorder_matched(published, (contract.TOPIC_RANGE,)),
                        STARTUP_TIMEOUT_S, 'the recorder to match every publisher', processes)
        stack.before_arm(client, processes)
        call_until_success(client, client.arm, SetBool.Request(data=True), processes, 'arm',
                           TrialRefused, ARM_REFUSALS_WAITING_CURES)
        stack.after_arm(client, processes)
        answer = client.call(client.takeoff, Trigger.Request(), processes)
        if not answer.success:
            raise TrialRefused(f'takeoff refused: {answer.message}')
        real_time_factor = stack.fly(client, processes, standing_s + duration_s)
    finally:
        processes.stop('trial_recorder')
        processes.stop_all()
        if client is not None:
            client.close()
    hovering = controller_parameters['mission'] == 'hover'
    metrics = compute_metrics(load_trial(bag), duration_s,
                              hover_height_m if hovering else None, hover_time_s)
    metrics.update(condition=condition, mission=mission, build=build, seed=seed,
                   backend=backend, posture=posture, duration_s=duration_s,
                   real_time_factor=round(real_time_factor, 3), **stack.metrics(plant_args))
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n')
    return metrics, bag


# the node parameters that run_trial sets from a flag of their own
OWN_FLAGS = {
    'tvc_controller': {'mission': '--mission', 'hover_height_m': '--hover-height',
                       'hover_time_s': '--hover-time', 'posture': '--posture',
                       'enable_pitch_control': '--condition', 'enable_yaw_control': '--condition'},
    'plant': {'seed': '--seed', 'posture': '--posture', 'build': '--build'},
}


def _overrides(parser, flag, items, specs, node, own_flags):
    """parse_overrides, a problem as the parser's error (exit 2)."""
    try:
        return parse_overrides(items, specs, node, own_flags)
    except ValueError as error:
        parser.error(f'{flag}: {error}')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0], formatter_class=HelpFormatter)
    parser.add_argument('--condition', choices=tuple(CONDITIONS), default='pitch_yaw',
                        help='which of the pitch and yaw loops are on (the paper\'s three)')
    parser.add_argument('--duration', type=float, default=3.0, metavar='S',
                        help='seconds of sim time from the fans\' start; the controller first '
                        'stands still for its takeoff_delay_s')
    parser.add_argument('--out', metavar='DIR',
                        help='output directory (none: trials/<date>-<condition>)')
    parser.add_argument('--seed', type=int, default=0, help="the plant's IMU noise and bias")
    parser.add_argument('--pacing', choices=MODES, default='lockstep',
                        help='sim backend: how sim time advances')
    parser.add_argument('--backend', choices=BACKENDS, default='sim',
                        help='sim: sim_plant and the controller over ROS topics; hil: '
                        'hil_plant behind the devices\' wire protocols, flown by imu_driver, '
                        'range_driver, odrive_bridge, fan_bridge and the controller, in real time')
    parser.add_argument('--posture', choices=POSTURES, default=DEFAULT_POSTURE,
                        help='the takeoff posture (P0 balanced, P1-P3 the paper\'s)')
    parser.add_argument('--mission', choices=MISSIONS, default='paper',
                        help="paper: the paper's open-loop thrust; hover: climb to "
                        '--hover-height, hold it --hover-time, land and disarm')
    parser.add_argument('--build', choices=tuple(BUILDS), default='nominal',
                        help="the plant's as-built error set (paper: calibrated to the paper's "
                        'flights)')
    parser.add_argument('--hover-height', type=float, default=1.0, metavar='M',
                        help='hover mission: the height held [m]')
    parser.add_argument('--hover-time', type=float, default=3.0, metavar='S',
                        help='hover mission: how long it is held [s]')
    parser.add_argument('--controller-param', action='append', default=[], metavar='NAME=VALUE',
                        help='a tvc_controller parameter other than its default (repeatable), '
                        'e.g. imu_timeout_periods=25')
    parser.add_argument('--plant-param', action='append', default=[], metavar='NAME=VALUE',
                        help='a sim_plant (or, with --backend hil, hil_plant) parameter other '
                        'than its default (repeatable), e.g. an injected IMU dropout: '
                        'imu_dropout_start_s=1.5 imu_dropout_duration_s=1')
    parser.add_argument('--stack-priority', type=priority_argument, default=0, metavar='N',
                        help='with --backend hil: run imu_driver, range_driver, odrive_bridge, '
                        'fan_bridge and tvc_controller at SCHED_FIFO N (1-99; above the '
                        f"plant's {HIL_PLANT_REALTIME_PRIORITY}), as on a robot's computer set "
                        'up for it; 0: their defaults')
    args = parser.parse_args(argv)
    if args.duration <= 0:
        parser.error('--duration must be positive')
    if args.stack_priority and args.backend != 'hil':
        parser.error('--stack-priority is for --backend hil')
    specs = {spec.name: spec for spec in PARAMETERS}
    for flag, name, value in (('--hover-height', 'hover_height_m', args.hover_height),
                              ('--hover-time', 'hover_time_s', args.hover_time)):
        problem = specs[name].check(value)
        if problem:
            parser.error(f'{flag}: {problem}')
    controller_parameters = _overrides(parser, '--controller-param', args.controller_param,
                                       PARAMETERS + SCHEDULING_PARAMETERS, 'tvc_controller',
                                       OWN_FLAGS['tvc_controller'])
    plant = hil_node if args.backend == 'hil' else plant_node
    plant_parameters = _overrides(parser, '--plant-param', args.plant_param,
                                  plant.NODE_PARAMETERS + PLANT_PARAMETERS + SCHEDULING_PARAMETERS,
                                  f'{args.backend}_plant', OWN_FLAGS['plant'])
    try:
        with stop_on_signals():  # explicit: also when started in the background
            metrics, bag = run_trial(args.condition, args.duration, args.out, args.seed,
                                     args.pacing, args.posture, mission=args.mission,
                                     hover_height_m=args.hover_height,
                                     hover_time_s=args.hover_time, build=args.build,
                                     backend=args.backend,
                                     stack_priority=args.stack_priority,
                                     controller_parameters=controller_parameters,
                                     plant_parameters=plant_parameters)
    except KeyboardInterrupt:
        print('interrupted: every process stopped', file=sys.stderr)
        return 130
    except TrialError as error:
        print(f'trial failed: {error}', file=sys.stderr)
        return 1
    print(json.dumps(metrics, indent=2))
    print(f'bag: {bag}\nmetrics: {bag.parent / "metrics.json"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
