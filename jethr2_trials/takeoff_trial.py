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
import contextlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger

from jethr2_control.config import CONDITIONS, MISSIONS, PARAMETERS
from jethr2_control.supervisor import ARM_REFUSALS_WAITING_CURES
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import ns_from_time
from jethr2_msgs_py.params import SCHEDULING_PARAMETERS
from jethr2_msgs_py.robot_model import DEFAULT_POSTURE, POSTURES
from jethr2_msgs_py.ros_node import StopRequest, TakenByOwner, take_pending
from jethr2_msgs_py.scheduling import priority_argument
from jethr2_sim import hil_node, plant_node
from jethr2_sim.pacing import MODES
from jethr2_sim.physics import BUILDS, PLANT_PARAMETERS
from jethr2_trials.analysis import TakeoffRefused, compute_metrics, load_trial, standing_time_s

STARTUP_TIMEOUT_S = 60.0
BACKENDS = ('sim', 'hil')
FAN_BRIDGE_ARM = '/fan_bridge/arm'  # contract.SERVICE_FAN_BRIDGE_ARM, from outside the node
HIL_DEVICES = ('ins550', 'maestro', 'tfmini', 'slcan')
# The simulated world keeps the wall clock whatever the stack under test does, as a HIL
# simulator on its own machine would: on the machine they share, hil_plant runs at this
# SCHED_FIFO priority where the system permits (it warns and runs on where not), and the
# stack at its defaults. --plant-param realtime_priority=0 turns it off.
HIL_PLANT_REALTIME_PRIORITY = 10
STOP_TIMEOUT_S = 10.0
# A reliable reader holds the samples that follow a lost one until the writer's periodic
# heartbeat lets it ask for the repair: every 3 s in Fast DDS by default. Recorder counts
# that stand still for longer than that are final; two reports 0.5 s apart were not (a CI
# bag kept 225 of some 370 range readings, this way or by a publisher's late match).
RECORDER_SETTLE_S = 3.5
# how long a recorder that fell behind on a loaded machine may take to catch up, the settle
# included (10 s ran out in a CI of 2026-12-21, four processes on two cores beside two busy
# loops)
CATCH_UP_TIMEOUT_S = 60.0


class TrialError(RuntimeError):
    pass


class TrialRefused(TrialError, TakeoffRefused):
    """The controller refused the arm or the takeoff."""


def ros_environment(environ=None):
    """The environment for every ROS process of a trial: DDS on loopback, and a domain of
    its own unless the caller chose one."""
    env = dict(os.environ if environ is None else environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))
    env['PYTHONUNBUFFERED'] = '1'
    return env


def ros_args(**parameters):
    args = ['--ros-args']
    for name, value in parameters.items():
        if isinstance(value, bool):
            value = str(value).lower()
        args += ['-p', f'{name}:={value}']
    return args


class Processes:
    """Child processes in their own sessions, stopped in a chosen order, never orphaned:
    each is ended by SIGTERM should this process die without stopping it (trial_child)."""

    def __init__(self, log_dir, env):
        self.log_dir = log_dir
        self.env = env
        self.children = {}

    def start(self, name, module, args):
        log = open(self.log_dir / f'{name}.log', 'w')
        self.children[name] = subprocess.Popen(
            [sys.executable, '-m', 'jethr2_trials.trial_child', str(os.getpid()), module,
             *args], stdout=log, stderr=subprocess.STDOUT, env=self.env,
            start_new_session=True)
        log.close()

    def check_alive(self):
        for name, child in self.children.items():
            if child.poll() is not None:
                tail = (self.log_dir / f'{name}.log').read_text().strip().splitlines()[-5:]
                raise TrialError(f'{name} exited with {child.returncode}: ' + ' | '.join(tail))

    def stop(self, name):
        child = self.children.pop(name, None)
        if child is None or child.poll() is not None:
            return
        child.send_signal(signal.SIGINT)
        try:
            child.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()

    def stop_all(self):
        for name in list(self.children):
            self.stop(name)


# Ctrl-C and SIGTERM while stop_on_signals() is active: the first ends the trial at the next
# wait (between two spins: raised inside rclpy it would surface as an unrelated
# RuntimeError), a second at once.
STOP = StopRequest()


@contextlib.contextmanager
def stop_on_signals():
    """SIGINT and SIGTERM ask STOP to end the trial; the previous handlers come back after."""
    STOP.requested = False
    previous = {number: signal.signal(number, STOP) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def unchanged_for_s(reports):
    """How long the last of reports, [(arrival_s, counts)] in arrival order, has stood
    unchanged: from the first report of the run of equal ones that ends them to the last
    [s]; 0 for none."""
    if not reports:
        return 0.0
    last_arrival_s, last = reports[-1]
    since_s = last_arrival_s
    for arrival_s, counts in reversed(reports):
        if counts != last:
            break
        since_s = arrival_s
    return last_arrival_s - since_s


class TrialClient:
    """The runner's own ROS node: service calls and sim time, all waits with deadlines."""

    def __init__(self, env_domain):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env_domain),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('takeoff_trial', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._sim_time_ns = None
        self.recorder_reports = []
        # taken when read: /clock comes every step, and a wake-up of the executor for each
        # cost the runner more than the rest of its work
        self._clock = self.node.create_subscription(
            Clock, contract.TOPIC_CLOCK, lambda msg: None,  # sim_time_ns takes them
            qos.LATCHED, callback_group=TakenByOwner())
        self.node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                      self._on_diagnostics, 50)
        self.arm = self.node.create_client(SetBool, contract.SERVICE_ARM)
        self.odrive_enable = self.node.create_client(SetBool, contract.SERVICE_ODRIVE_ENABLE)
        self.fan_bridge_arm = self.node.create_client(SetBool, FAN_BRIDGE_ARM)
        self.takeoff = self.node.create_client(Trigger, contract.SERVICE_TAKEOFF)
        self.pause = self.node.create_client(SetBool, contract.SERVICE_PAUSE)

    @property
    def sim_time_ns(self):
        """The newest /clock [ns], None before the first."""
        for msg, _ in take_pending(self._clock):
            self._sim_time_ns = ns_from_time(msg.clock)
        return self._sim_time_ns

    def _on_diagnostics(self, msg):
        counts = sorted((s.name, tuple((kv.key, kv.value) for kv in s.values))
                        for s in msg.status if s.name.startswith('trial_recorder'))
        if counts:
            self.recorder_reports.append((time.monotonic(), counts))

    def recorder_caught_up(self):
        """A condition: with the streams stopped, the recorder has everything once its counts,
        in its reports after now, have stood still for RECORDER_SETTLE_S."""
        start = len(self.recorder_reports)
        # but for the diagnostics themselves: reports on the wall clock (the recorder's own
        # among them) never stop, paused or not
        reports_topic = self.node.resolve_topic_name(contract.TOPIC_DIAGNOSTICS)

        def streams(report):
            return [status for status in report if not status[0].endswith(reports_topic)]

        def condition():
            reports = [(arrival_s, streams(r)) for arrival_s, r in self.recorder_reports[start:]]
            return unchanged_for_s(reports) >= RECORDER_SETTLE_S
        return condition

    def wait_for(self, condition, timeout_s, what, processes):
        deadline = time.monotonic() + timeout_s
        while not condition():
            if STOP.requested:
                raise KeyboardInterrupt
            if time.monotonic() > deadline:
                raise TrialError(f'timed out after {timeout_s} s waiting for {what}')
            processes.check_alive()
            self.executor.spin_once(timeout_sec=0.05)

    def call(self, client, request, processes):
        future = client.call_async(request)
        self.wait_for(future.done, 10.0, f'{client.srv_name}', processes)
        return future.result()

    def recorder_matched(self, topics, receiving=()):
        """True once the recorder reports a matched publisher on every topic, and a received
        message on each of receiving: its subscription matching a publisher does not tell
        that the publisher has matched it, a message does."""
        if not self.recorder_reports:
            return False
        report = dict(self.recorder_reports[-1][1])
        for topic in topics:
            values = dict(report.get(f'trial_recorder: {self.node.resolve_topic_name(topic)}', ()))
            if int(values.get('publishers', 0)) < 1:
                return False
            if topic in receiving and int(values.get('received', 0)) < 1:
                return False
        return True

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def start_hil_stack(processes, client, out, plant_args, controller_args, stack_priority=0):
    """hil_plant with its devices' ptys in out/devices, then the hardware stack on them,
    each with its defaults but the port: imu_driver, range_driver, odrive_bridge (slcan),
    fan_bridge, and tvc_controller on the wall clock. stack_priority > 0: each of them at
    that SCHED_FIFO priority (realtime_priority), as on a robot's computer set up for it."""
    links = {name: out / 'devices' / name for name in HIL_DEVICES}
    processes.start('hil_plant', 'jethr2_sim.hil_node', ros_args(
        **{f'{name}_link': str(link) for name, link in links.items()}, **plant_args))
    client.wait_for(lambda: all(link.exists() for link in links.values()), STARTUP_TIMEOUT_S,
                    "hil_plant's devices", processes)
    scheduling = {'realtime_priority': stack_priority} if stack_priority else {}
    processes.start('imu_driver', 'jethr2_hw.ins550.node', ros_args(
        port=str(links['ins550']), **scheduling))
    processes.start('range_driver', 'jethr2_hw.tfmini.node', ros_args(
        port=str(links['tfmini']), **scheduling))
    processes.start('odrive_bridge', 'jethr2_hw.odrive.node', ros_args(
        can_interface='slcan', can_channel=str(links['slcan']), **scheduling))
    processes.start('fan_bridge', 'jethr2_hw.fans.node', ros_args(
        port=str(links['maestro']), **scheduling))
    processes.start('tvc_controller', 'jethr2_control.tvc_node', ros_args(
        **{**scheduling, **controller_args}))


def call_until_success(client, service, request, processes, what, error=TrialError,
                       waiting_cures=None):
    """A device that is still opening (the slcan adapter: about 2 s) refuses at first, so
    the request is asked again for up to STARTUP_TIMEOUT_S; with waiting_cures (the
    starts of the messages that waiting can cure), any other refusal ends it at once."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while not (answer := client.call(service, request, processes)).success:
        final = waiting_cures is not None and not answer.message.startswith(waiting_cures)
        if final or time.monotonic() > deadline:
            raise error(f'{what} refused: {answer.message}')
        client.executor.spin_once(timeout_sec=0.2)


def run_trial(condition='pitch_yaw', duration_s=3.0, out_dir=None, seed=0, pacing='lockstep',
              posture=DEFAULT_POSTURE, plant_parameters=None, controller_parameters=None, env=None,
              mission='paper', hover_height_m=1.0, hover_time_s=3.0, build='nominal',
              backend='sim', stack_priority=0):
    """Run one trial; returns (metrics dict, bag path). Raises TrialError on failure.
    backend hil: the hardware stack behind hil_plant, in real time (pacing is ignored),
    its nodes at SCHED_FIFO stack_priority when that is > 0."""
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
    processes = Processes(out, env)
    client = None
    hil = backend == 'hil'
    plant_args = {'seed': seed, 'posture': posture, 'build': build,
                  **({'realtime_priority': HIL_PLANT_REALTIME_PRIORITY} if hil else {}),
                  **(plant_parameters or {})}
    controller_args = dict(use_sim_time=not hil, enable_pitch_control=pitch,
                           enable_yaw_control=yaw, posture=posture, **controller_parameters)
    # the bag holds duration_s from the fans' start, where compute_metrics counts from
    flight_s = standing_time_s(controller_parameters) + duration_s
    try:
        client = TrialClient(env['ROS_DOMAIN_ID'])
        if hil:
            start_hil_stack(processes, client, out, plant_args, controller_args,
                            stack_priority)
        else:
            processes.start('sim_plant', 'jethr2_sim.plant_node', ros_args(
                pacing=pacing, start_paused=True, **plant_args))
            processes.start('tvc_controller', 'jethr2_control.tvc_node',
                            ros_args(**controller_args))
        processes.start('trial_recorder', 'jethr2_trials.recorder', ros_args(
            use_sim_time=not hil, output=str(bag)))
        services = ((client.odrive_enable, client.fan_bridge_arm) if hil else (client.pause,))
        for service in (client.arm, client.takeoff, *services):
            client.wait_for(service.service_is_ready, STARTUP_TIMEOUT_S,
                            f'service {service.srv_name}', processes)
        published = [t for t in contract.RECORDED_TOPICS if t not in contract.LATCHED_TOPICS]
        # the rangefinder reads on while paused (sim_plant repeats it for late joiners)
        client.wait_for(lambda: client.recorder_matched(published, (contract.TOPIC_RANGE,)),
                        STARTUP_TIMEOUT_S, 'the recorder to match every publisher', processes)
        on = SetBool.Request(data=True)
        if hil:  # the joints hold the posture in closed loop before the controller arms
            call_until_success(client, client.odrive_enable, on, processes, 'ODrive enable')
        else:
            client.wait_for(lambda: client.sim_time_ns is not None, STARTUP_TIMEOUT_S,
                            '/clock', processes)
        call_until_success(client, client.arm, on, processes, 'arm', TrialRefused,
                           ARM_REFUSALS_WAITING_CURES)
        if hil:  # the controller commands zero thrust once armed: what the bridge arms on
            call_until_success(client, client.fan_bridge_arm, on, processes, 'fan_bridge arm')
        answer = client.call(client.takeoff, Trigger.Request(), processes)
        if not answer.success:
            raise TrialRefused(f'takeoff refused: {answer.message}')
        if hil:
            end = time.monotonic() + flight_s
            client.wait_for(lambda: time.monotonic() >= end, flight_s + 10.0,
                            f'{duration_s} s of flight', processes)
            real_time_factor = 1.0  # the devices run on the wall clock
            # the devices go quiet with their plant, and then a recorder that fell behind
            # in real time can catch up before it stops (what pausing does in sim); but
            # fan_bridge reports fan_states on its own output timer, plant or not
            processes.stop('hil_plant')
            processes.stop('fan_bridge')
            client.wait_for(client.recorder_caught_up(), CATCH_UP_TIMEOUT_S,
                            'the recorder to catch up', processes)
        else:
            end_ns = client.sim_time_ns + int(flight_s * 1e9)
            client.call(client.pause, SetBool.Request(data=False), processes)
            flight_start = time.monotonic()
            client.wait_for(lambda: client.sim_time_ns >= end_ns, 30.0 + 20.0 * duration_s,
                            f'{duration_s} s of sim time', processes)
            real_time_factor = duration_s / (time.monotonic() - flight_start)
            client.call(client.pause, SetBool.Request(data=True), processes)
            client.wait_for(client.recorder_caught_up(), CATCH_UP_TIMEOUT_S,
                            'the recorder to catch up', processes)
    finally:
        processes.stop('trial_recorder')
        processes.stop_all()
        if client is not None:
            client.close()
    hovering = controller_parameters['mission'] == 'hover'
    metrics = compute_metrics(load_trial(bag), duration_s,
                              hover_height_m if hovering else None, hover_time_s)
    metrics.update(condition=condition, mission=mission, build=build, seed=seed,
                   backend=backend, pacing='realtime' if hil else pacing, posture=posture,
                   duration_s=duration_s, real_time_factor=round(real_time_factor, 3))
    if hil:  # what the real-time processes ran at: runs compare only alike
        metrics.update(plant_realtime_priority=plant_args.get('realtime_priority', 0),
                       stack_priority=stack_priority)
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
    """{name: value} of NAME=VALUE items, each checked against its node's ParamSpec; a
    parameter that has a flag of its own (own_flags: name -> flag) is refused."""
    specs = {spec.name: spec for spec in specs}
    values = {}
    for item in items:
        name, _, text = item.partition('=')
        if name not in specs:
            parser.error(f'{flag}: {node} has no parameter {name!r}')
        if name in own_flags:
            parser.error(f'{flag} {item}: {name} is set with {own_flags[name]}')
        default = specs[name].default
        try:
            value = yaml.safe_load(text)
            value = ([type(default[0])(v) for v in value] if isinstance(default, (list, tuple))
                     else type(default)(value))
        except (TypeError, ValueError, yaml.YAMLError):
            parser.error(f'{flag} {item}: not a {type(default).__name__}')
        problem = specs[name].check(value)
        if problem:
            parser.error(f'{flag} {item}: {problem}')
        values[name] = value
    return values


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--condition', choices=tuple(CONDITIONS), default='pitch_yaw')
    parser.add_argument('--duration', type=float, default=3.0,
                        help='seconds of sim time from the fans\' start (default 3); the '
                        'controller first stands still for its takeoff_delay_s')
    parser.add_argument('--out', help='output directory (default trials/<date>-<condition>)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--pacing', choices=MODES, default='lockstep',
                        help='sim backend: how sim time advances (default lockstep)')
    parser.add_argument('--backend', choices=BACKENDS, default='sim',
                        help='sim: sim_plant and the controller over ROS topics (default); hil: '
                        'hil_plant behind the devices\' wire protocols, flown by imu_driver, '
                        'range_driver, odrive_bridge, fan_bridge and the controller, in real time')
    parser.add_argument('--posture', choices=POSTURES, default=DEFAULT_POSTURE)
    parser.add_argument('--mission', choices=MISSIONS, default='paper',
                        help="paper: the paper's open-loop thrust (default); hover: climb to "
                        '--hover-height, hold it --hover-time, land and disarm')
    parser.add_argument('--build', choices=tuple(BUILDS), default='nominal',
                        help="the plant's as-built error set (default nominal; paper: "
                        "calibrated to the paper's flights)")
    parser.add_argument('--hover-height', type=float, default=1.0, metavar='M')
    parser.add_argument('--hover-time', type=float, default=3.0, metavar='S')
    parser.add_argument('--controller-param', action='append', default=[], metavar='NAME=VALUE',
                        help="a tvc_controller parameter other than its default (repeatable), "
                        "e.g. imu_timeout_periods=25")
    parser.add_argument('--plant-param', action='append', default=[], metavar='NAME=VALUE',
                        help='a sim_plant (or, with --backend hil, hil_plant) parameter other '
                        'than its default (repeatable), e.g. an injected IMU dropout: '
                        'imu_dropout_start_s=1.5 imu_dropout_duration_s=1')
    parser.add_argument('--stack-priority', type=priority_argument, default=0, metavar='N',
                        help='with --backend hil: run imu_driver, range_driver, odrive_bridge, '
                        'fan_bridge and tvc_controller at SCHED_FIFO N (1-99; above the '
                        f"plant's {HIL_PLANT_REALTIME_PRIORITY}), as on a robot's computer set "
                        'up for it; 0 (default): their defaults')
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
