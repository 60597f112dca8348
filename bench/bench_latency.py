"""Latency and jitter of the stack end to end, with each process's CPU share (issue 13).

  sim       sim_plant (realtime pacing), tvc_controller and trial_recorder as processes, the
            robot hovering: IMU->command latency between the arrivals of an IMU sample and
            of the fan_commands stamped with it at a probe process (this one), and the
            largest gap between IMU samples as the controller receives them (its diagnostics).
  hardware  the INS550 and Maestro emulators in this process, the ODrive emulator behind
            slcan as a process; imu_driver, odrive_bridge, fan_bridge and tvc_controller as
            processes with their defaults (the paper mission, standing, mid-takeoff), or with
            --composed all four in hardware_stack's one process. The INS
            reports a roll that flips sign every FLIP_PERIOD_S; wire to wire is from the
            emulator's write of the first frame of a flip to the first Maestro command that
            moves the left foot fan's pulse the new way (the roll law's answer). Both
            emulators time-stamp on this host's monotonic clock.
  lockstep  the real-time factor of a lockstep takeoff_trial (plant, controller, recorder).

Run: ./tasks bench latency, or one part and another length:
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=42 .venv/bin/python \\
      bench/bench_latency.py --part sim --seconds 20
Figures and the profiles behind them: bench/README.md."""
import argparse
import bisect
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from proc_cpu import cpu_seconds
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import SetBool, Trigger

from jethr2_control.config import ControllerConfig
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import ns_from_time
from jethr2_msgs_py.scheduling import priority_argument, set_realtime_priority
from jethr2_sim.emulators.ins550 import Ins550Emulator, InsState
from jethr2_sim.emulators.maestro import MaestroEmulator
from jethr2_sim.emulators.pty_device import PtyDevice
from jethr2_trials.processes import Processes, ros_args, ros_environment
from jethr2_trials.takeoff_trial import run_trial
from jethr2_trials.trial_client import FAN_BRIDGE_ARM

FLIP_PERIOD_S = 0.1  # the INS's roll flips sign this often (hardware part)
FLIP_ROLL_DEG = 3.0
SETTLE_S = 3.0  # after the takeoff command, before measuring
LOCKSTEP_TRIAL_S = 3.0
# The roll law answers only in flight, and the default IMU watchdog (3 periods) ends a
# flight at the first long gap: with it, a loaded minute measures no flip at all. The gaps
# are reported; the watchdog is the test's 100 periods (test/test_hardware_path.py).
HARDWARE_CONTROLLER = {'mission': 'paper', 'imu_timeout_periods': 100.0}
DEFAULT_WATCHDOG_MS = ControllerConfig().imu_timeout_s * 1e3


PROFILE_DIR = None  # --profile: py-spy samples every node process over the window, here
PROFILE_RATE_HZ = 250
PRIORITIES = {}  # --priority: SCHED_FIFO priority by process name ('probe': this one)
COMPOSED = False  # --composed: the hardware part's nodes in hardware_stack's one process
PROBE = 'probe'
PRIORITISED = ('sim_plant', 'tvc_controller', 'trial_recorder', 'imu_driver', 'odrive_bridge',
               'fan_bridge', PROBE)


def start(processes, name, module, **parameters):
    """A node process with its parameters, at its --priority (realtime_priority) if given."""
    if PRIORITIES.get(name):
        parameters['realtime_priority'] = PRIORITIES[name]
    processes.start(name, module, ros_args(**parameters))


def prioritise_this_process():
    """This process (the probe, the emulators' threads) at its --priority, before it starts
    the threads that measure: they inherit it."""
    if PRIORITIES.get(PROBE):
        refused = set_realtime_priority(PRIORITIES[PROBE])
        if refused:
            raise SystemExit(refused)


def profile_processes(processes, seconds, part):
    """py-spy record of every child over the window (sampling: the processes run at speed),
    as collapsed stacks in PROFILE_DIR/<part>-<name>.txt."""
    if PROFILE_DIR is None:
        return []
    spy = Path(sys.executable).with_name('py-spy')
    return [subprocess.Popen(
        [str(spy), 'record', '--pid', str(child.pid), '--duration', str(round(seconds)),
         '--rate', str(PROFILE_RATE_HZ), '--format', 'raw', '--nonblocking',
         '--output', str(PROFILE_DIR / f'{part}-{name}.txt')],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for name, child in processes.children.items()]


def print_profiles():
    """Each profiled process's ten frames with the most samples of their own (leaf frames),
    """
    for path in sorted(PROFILE_DIR.glob('*.txt')):
        own, total = {}, 0
        for line in path.read_text().splitlines():
            stack, _, count = line.rpartition(" ")
            if not count.isdigit():
                continue
            leaf = stack.rsplit(';', 1)[-1]
            own[leaf] = own.get(leaf, 0) + int(count)
            total += int(count)
        print(f'--- {path.stem}: {total} samples; the ten largest own shares')
        for leaf, count in sorted(own.items(), key=lambda item: -item[1])[:10]:
            print(f'  {100 * count / total:5.1f} %  {leaf}')


def summary(name, values_ms):
    if not len(values_ms):
        return f'{name}: no samples'
    v = np.asarray(values_ms)
    return (f'{name}: median {np.median(v):.2f} ms, p99 {np.percentile(v, 99):.2f} ms, '
            f'max {v.max():.2f} ms ({len(v)} samples)')


class Probe:
    """This process's ROS node: service calls, controller diagnostics, receive times."""

    def __init__(self, domain):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(domain))
        self.node = rclpy.create_node('latency_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.controller_gaps_ms = []  # the controller's largest IMU gap, per report
        self.reports = {}
        self.node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                      self._on_diagnostics, 50)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.reports[status.name] = (status.message, values)
            if status.name.startswith('tvc_controller') and 'imu_gap_max_ms' in values:
                self.controller_gaps_ms.append(float(values['imu_gap_max_ms']))

    def until(self, condition, timeout_s, what, processes):
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise SystemExit(f'timed out waiting for {what}')
            processes.check_alive()
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, service_type, name, request, processes, retry_s=0.0):
        """The answer; with retry_s, asks again until success or retry_s passes."""
        client = self.node.create_client(service_type, name)
        self.until(client.service_is_ready, 30.0, f'service {name}', processes)
        deadline = time.monotonic() + retry_s
        while True:
            future = client.call_async(request)
            self.until(future.done, 10.0, f'the answer of {name}', processes)
            answer = future.result()
            if answer.success or time.monotonic() > deadline:
                return answer
            self.executor.spin_once(timeout_sec=0.2)

    def spin_for(self, seconds, processes):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            processes.check_alive()
            self.executor.spin_once(timeout_sec=0.01)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def measured(processes, probe, seconds, part, reset):
    """Spins seconds; returns ({process: CPU share of a core}, the controller's IMU gaps,
    its phase and reason at the end). reset() is called at the start of the window."""
    pids = {name: child.pid for name, child in processes.children.items()}
    before = {name: cpu_seconds(pid) for name, pid in pids.items()}
    own_before = time.process_time()
    gaps_from = len(probe.controller_gaps_ms) + 1  # the report that spans the start is out
    spies = profile_processes(processes, seconds, part)
    reset()
    start = time.monotonic()
    probe.spin_for(seconds, processes)
    wall = time.monotonic() - start
    shares = {name: (cpu_seconds(pid) - before[name]) / wall for name, pid in pids.items()}
    shares['this process (probe, emulators)'] = (time.process_time() - own_before) / wall
    for spy in spies:
        spy.wait(60)
    reason, values = probe.reports.get('tvc_controller: takeoff', ('?', {}))
    return shares, probe.controller_gaps_ms[gaps_from:], f'{values.get("phase")}, "{reason}"'


def print_shares(shares):
    print('  CPU, share of one core: ' + ', '.join(
        f'{name} {100 * share:.0f} %' for name, share in shares.items()))


def sim_realtime(seconds):
    env = ros_environment()
    prioritise_this_process()
    with tempfile.TemporaryDirectory() as folder:
        processes = Processes(Path(folder), env)
        probe = None
        try:
            start(processes, 'sim_plant', 'jethr2_sim.plant_node', pacing='realtime')
            start(processes, 'tvc_controller', 'jethr2_control.tvc_node',
                  use_sim_time=True, mission='hover', hover_time_s=0.0)
            start(processes, 'trial_recorder', 'jethr2_trials.recorder',
                  use_sim_time=True, output=str(Path(folder) / 'bag'))
            probe = Probe(env['ROS_DOMAIN_ID'])
            # arrival = when DDS received the message here, not when this process took it
            imu_at, command_at = {}, {}
            probe.node.create_subscription(
                Imu, contract.TOPIC_IMU, lambda m, info: imu_at.setdefault(
                    ns_from_time(m.header.stamp), info['received_timestamp']), qos.RECORD)
            probe.node.create_subscription(
                JointState, contract.TOPIC_FAN_COMMANDS, lambda m, info: command_at.setdefault(
                    ns_from_time(m.header.stamp), info['received_timestamp']), qos.RECORD)
            answer = probe.call(SetBool, contract.SERVICE_ARM, SetBool.Request(data=True),
                                processes, retry_s=30.0)
            if not answer.success:
                raise SystemExit(f'arm refused: {answer.message}')
            probe.call(Trigger, contract.SERVICE_TAKEOFF, Trigger.Request(), processes)
            probe.spin_for(SETTLE_S, processes)

            def reset():
                imu_at.clear()
                command_at.clear()
            shares, gaps, phase = measured(processes, probe, seconds, 'sim', reset)
        finally:
            if probe is not None:
                probe.close()
            processes.stop_all()
    latency = [(command_at[s] - imu_at[s]) * 1e-6 for s in imu_at if s in command_at]
    print(f'sim realtime path, {seconds:.0f} s hovering (the controller at the end: {phase}):')
    print('  ' + summary('IMU->command at the probe', latency))
    print(f'  {gap_summary(gaps)}; IMU samples answered {len(latency)} of {len(imu_at)}')
    print_shares(shares)


class TimedWrites:
    """A device whose every write is time-stamped (monotonic ns): the INS550 emulator writes
    one frame per write."""

    def __init__(self, device):
        self.device = device
        self.times_ns = []

    def write(self, data):
        written = self.device.write(data)
        self.times_ns.append(time.monotonic_ns())
        return written


def flipping_roll(t):
    # t is frame k's k / rate: without the nudge, 0.3 / 0.1 floors to 2 and a flip's
    # first frame would still carry the old sign
    sign = 1.0 if math.floor(t / FLIP_PERIOD_S + 1e-9) % 2 == 0 else -1.0
    return InsState(roll_deg=sign * FLIP_ROLL_DEG)


def wire_to_wire(frame_times_ns, rate_hz, history, channel, since_ns):
    """Latencies [ms]: from each flip's first frame to the first Maestro command after it
    that moves the channel's pulse the new way. REP-103: a positive roll lifts the left
    side, and the roll law takes thrust from the left foot fan (test_controller); a negative
    roll gives it more."""
    frames_per_flip = round(FLIP_PERIOD_S * rate_hz)
    pulses = [(t, pulse) for t, ch, pulse in history if ch == channel]
    times = [int(t * 1e9) for t, _ in pulses]
    latencies = []
    for k in range(frames_per_flip, len(frame_times_ns), frames_per_flip):
        flip_ns = frame_times_ns[k]
        if flip_ns < since_ns:
            continue
        up = flipping_roll(k / rate_hz).roll_deg < 0
        i = bisect.bisect_right(times, flip_ns)
        while i < len(pulses) and i > 0:
            change = pulses[i][1] - pulses[i - 1][1]
            if (change > 0) == up and change != 0:
                latencies.append((times[i] - flip_ns) * 1e-6)
                break
            i += 1
    return latencies


def hardware_path(seconds):
    env = ros_environment()
    prioritise_this_process()
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        ins_device = PtyDevice(folder / 'ins550')
        timed = TimedWrites(ins_device)
        ins = Ins550Emulator(timed, trajectory=flipping_roll)
        maestro_device = PtyDevice(folder / 'maestro')
        maestro = MaestroEmulator(maestro_device)
        processes = Processes(folder, env)
        probe = None
        try:
            ins.start()
            maestro.start()
            slcan = folder / 'can0'
            processes.start('odrive_emulator', 'jethr2_sim.emulators.odrive',
                            ['--slcan', str(slcan)])
            probe = Probe(env['ROS_DOMAIN_ID'])
            probe.until(slcan.exists, 30.0, 'the ODrive emulator', processes)
            nodes = {
                'imu_driver': ('jethr2_hw.ins550.node', {'port': str(ins_device.link)}),
                'odrive_bridge': ('jethr2_hw.odrive.node', {'can_interface': 'slcan',
                                                            'can_channel': str(slcan)}),
                'fan_bridge': ('jethr2_hw.fans.node', {'port': str(maestro_device.link)}),
                'tvc_controller': ('jethr2_control.tvc_node', HARDWARE_CONTROLLER)}
            if COMPOSED:
                # one process: each parameter named for its node, --priority's too (the
                # process takes the highest, apply_scheduling)
                parameters = {f'{node}:{name}': value for node, (_, values) in nodes.items()
                              for name, value in values.items()}
                parameters.update({f'{node}:realtime_priority': PRIORITIES[node]
                                   for node in nodes if PRIORITIES.get(node)})
                processes.start('hardware_stack', 'jethr2_trials.hardware_stack',
                                ['--nodes', ','.join(nodes), *ros_args(**parameters)])
            else:
                for node, (module, values) in nodes.items():
                    start(processes, node, module, **values)
            for service, request in ((contract.SERVICE_ODRIVE_ENABLE, SetBool.Request(data=True)),
                                     (contract.SERVICE_ARM, SetBool.Request(data=True)),
                                     (FAN_BRIDGE_ARM, SetBool.Request(data=True))):
                answer = probe.call(SetBool, service, request, processes, retry_s=30.0)
                if not answer.success:
                    raise SystemExit(f'{service} refused: {answer.message}')
            probe.call(Trigger, contract.SERVICE_TAKEOFF, Trigger.Request(), processes)
            probe.spin_for(SETTLE_S, processes)
            start_ns = time.monotonic_ns()
            shares, gaps, phase = measured(processes, probe, seconds, 'hardware', lambda: None)
        finally:
            if probe is not None:
                probe.close()
            processes.stop_all()
            ins.stop()
            maestro.stop()
            ins_device.close()
            maestro_device.close()
    channel = contract.FAN_NAMES.index(contract.LEFT_FOOT_FAN)  # fan_bridge's default channels
    latency = wire_to_wire(timed.times_ns, ins.rate_hz, maestro.history, channel, start_ns)
    flips = round(seconds / FLIP_PERIOD_S)
    print(f'hardware path{", composed (hardware_stack)" if COMPOSED else ""}, {seconds:.0f} s, '
          f'tvc_controller with {HARDWARE_CONTROLLER} (the controller at the end: {phase}):')
    print('  ' + summary('wire to wire, INS550 frame -> Maestro command', latency)
          + f'; {len(latency)} of ~{flips} roll flips answered')
    print(f'  {gap_summary(gaps)}')
    print_shares(shares)


def gap_summary(gaps):
    """The controller's largest IMU gap, and in how many of its reports (about 1 s each) the
    default watchdog would have ended a flight."""
    beyond = sum(gap > DEFAULT_WATCHDOG_MS for gap in gaps)
    return (f'largest IMU gap at the controller: {max(gaps, default=math.nan):.1f} ms; '
            f'{beyond} of {len(gaps)} reports with a gap beyond the default watchdog '
            f'({DEFAULT_WATCHDOG_MS:.0f} ms)')


def lockstep():
    with tempfile.TemporaryDirectory() as out:
        metrics, _ = run_trial('pitch_yaw', LOCKSTEP_TRIAL_S, os.path.join(out, 'trial'))
    print(f'lockstep takeoff_trial ({LOCKSTEP_TRIAL_S} s of flight, plant, controller and '
          f'recorder over ROS 2): real-time factor {metrics["real_time_factor"]:.2f}')


def named_priority(text):
    name, _, priority = text.partition('=')
    if name not in PRIORITISED:
        raise argparse.ArgumentTypeError(f'{text!r}: NAME=PRIO with NAME one of '
                                         f'{", ".join(PRIORITISED)}')
    return name, priority_argument(priority)


PARTS = {'sim': sim_realtime, 'hardware': hardware_path, 'lockstep': lambda seconds: lockstep()}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--part', choices=tuple(PARTS), action='append',
                        help='one part (repeatable); all by default')
    parser.add_argument('--seconds', type=float, default=60.0, help='measuring window [s]')
    parser.add_argument('--priority', action='append', default=[], metavar='NAME=PRIO',
                        type=named_priority, help='sim and hardware parts: run the process NAME '
                        '(sim_plant, tvc_controller, trial_recorder, imu_driver, odrive_bridge, '
                        'fan_bridge, or probe: this one) at SCHED_FIFO priority PRIO '
                        '(repeatable; default: the normal scheduler, as the nodes start)')
    parser.add_argument('--composed', action='store_true',
                        help='hardware part: the four nodes in one process (hardware_stack) '
                        'instead of a process each')
    parser.add_argument('--profile', type=Path, metavar='DIR',
                        help='sample every node process with py-spy over the window, keep the '
                        'collapsed stacks in DIR, print the largest own shares')
    args = parser.parse_args(argv)
    PRIORITIES.update(args.priority)
    global PROFILE_DIR, COMPOSED
    COMPOSED = args.composed
    if args.profile:
        PROFILE_DIR = args.profile.resolve()
        PROFILE_DIR.mkdir(parents=True, exist_ok=True)
    print(f'{time.strftime("%Y-%m-%d %H:%M")}, {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f}; {" ".join(sys.argv)}')
    for part in args.part or PARTS:
        PARTS[part](args.seconds)
    if PROFILE_DIR is not None:
        print_profiles()


if __name__ == '__main__':
    main()
