"""takeoff_trial as users run it: plant, controller and recorder as separate processes.

Children of a trial are found by a marker in their environment, to prove that none is
left behind, whatever ends the trial."""
import json
import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from jethr2_msgs_py import contract
from jethr2_msgs_py.params import defaults
from jethr2_sim.physics import PLANT_PARAMETERS
from jethr2_trials.success import RULES
from jethr2_trials.takeoff_trial import TrialError, run_trial

pytestmark = pytest.mark.slow  # processes of many seconds: `pytest -m "not slow"` skips them


def marked_env():
    marker = uuid.uuid4().hex
    return marker, {**os.environ, 'JETHR2_TEST_MARKER': marker}


def processes_with(marker):
    """[(pid, command line)] of the live processes started with this marker."""
    found = []
    for proc in Path('/proc').iterdir():
        try:
            if f'JETHR2_TEST_MARKER={marker}'.encode() in (proc / 'environ').read_bytes():
                command = (proc / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
                found.append((int(proc.name), command.strip()))
        except (OSError, ValueError):
            continue
    return found


def wait_until(condition, timeout_s, what):
    """what: a description, or a callable giving one (evaluated only on a timeout)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out waiting for {what() if callable(what) else what}')
        time.sleep(0.05)


def log_tails(folder, lines=15):
    """The last lines of every process log of a trial, for a failure message."""
    return '\n'.join(f'--- {log.name}\n' + '\n'.join(log.read_text().splitlines()[-lines:])
                     for log in sorted(folder.glob('*.log')))


def recorder_summary(folder):
    """The recorder's closing line: what each topic received and wrote."""
    lines = (folder / 'trial_recorder.log').read_text().splitlines()
    return next((line for line in reversed(lines) if 'bag closed' in line), lines[-5:])


def test_pitch_yaw_trial_flies_records_and_reproduces(tmp_path):
    marker, env = marked_env()
    metrics, bag = run_trial('pitch_yaw', 3.0, tmp_path / 'a', seed=0, env=env)
    assert processes_with(marker) == []
    assert metrics['liftoff_time_s'] is not None
    assert metrics['height_at_liftoff_plus_2s_m'] >= 1.0
    assert max(abs(metrics['pitch_min_deg']), abs(metrics['pitch_max_deg'])) <= 5.0
    assert max(abs(metrics['yaw_min_deg']), abs(metrics['yaw_max_deg'])) <= 10.0
    assert json.loads((tmp_path / 'a' / 'metrics.json').read_text()) == metrics
    # every endpoint of the stack matches its peers: no node's graph check found one that
    # could never exchange a message
    assert [log.name for log in (tmp_path / 'a').glob('*.log')
            if 'can never match' in log.read_text()] == []
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    range_rate_hz = defaults(PLANT_PARAMETERS)['range_rate_hz']
    for topic in contract.RECORDED_TOPICS:
        if topic not in contract.LATCHED_TOPICS | contract.REPORT_TOPICS:  # 3 s of samples
            rate_hz = range_rate_hz if topic == contract.TOPIC_RANGE else 250
            assert counts[f'/{topic}'] >= 3.0 * rate_hz, (topic, recorder_summary(tmp_path / 'a'))
    again, _ = run_trial('pitch_yaw', 3.0, tmp_path / 'b', seed=0, env=env)
    for run in (again, metrics):
        del run['real_time_factor']  # wall-clock speed, the one thing that may differ
    assert again == metrics  # lockstep and a fixed seed: the same trial


def test_hover_mission_climbs_holds_and_lands_upright(tmp_path):
    """Issue 11's flight, nominal build, judged from the bag's ground truth."""
    marker, env = marked_env()
    m, bag = run_trial('pitch_yaw', 12.0, tmp_path, seed=7, env=env, mission='hover',
                       hover_height_m=1.0, hover_time_s=3.0)
    assert processes_with(marker) == []
    log = (tmp_path / 'tvc_controller.log').read_text()
    failure = RULES['hover'].check({**m, 'failsafes': log.count('phase failsafe')})
    assert failure is None, hover_failure_report(failure, m, log, bag)  # issue 11's criteria
    with AnyReader([bag]) as reader:  # the height source is in the bag
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts[f'/{contract.TOPIC_RANGE}'] >= 12.0 * 100


def hover_failure_report(failure, metrics, controller_log, bag):
    """What a failed hover trial showed, so that a failure in a loaded CI run explains
    itself: the metrics in full, where the bag's streams end, its last fan command, and the
    controller's last phases."""
    with AnyReader([bag]) as reader:
        last = {}  # topic: (bag time [ns], connection, raw) of its last message
        for connection, stamp_ns, raw in reader.messages():
            last[connection.topic] = (stamp_ns, connection, raw)
        ends = {c.topic: f'{c.msgcount} messages, the last at {last[c.topic][0] * 1e-9:.3f} s'
                for c in reader.connections if c.topic in last}
        _, connection, raw = last[f'/{contract.TOPIC_FAN_COMMANDS}']
        fans = reader.deserialize(raw, connection.msgtype)
    phases = [line for line in controller_log.splitlines() if 'phase' in line][-6:]
    thrusts = {name: float(thrust) for name, thrust in zip(fans.name, fans.effort)}
    return (f'{failure}\nmetrics: {json.dumps(metrics)}\nbag: {json.dumps(ends)}\nlast fan '
            f'command, stamped {fans.header.stamp.sec + fans.header.stamp.nanosec * 1e-9:.3f} s: '
            f'{thrusts}\ncontroller:\n' + '\n'.join(phases))


def test_a_failing_node_ends_the_trial_cleanly(tmp_path):
    marker, env = marked_env()
    with pytest.raises(TrialError, match='sim_plant exited'):
        run_trial('pitch_yaw', 1.0, tmp_path, plant_parameters={'physics_rate_hz': 1e6},
                  env=env)
    assert processes_with(marker) == []
    assert 'physics_rate_hz' in (tmp_path / 'sim_plant.log').read_text()


def test_ctrl_c_stops_every_process_and_keeps_the_bag(tmp_path):
    marker, env = marked_env()
    # lockstep, the default: in realtime pacing a loaded machine may starve the controller of
    # IMU samples, and its watchdog then rightly ends the flight before the liftoff we wait for
    runner = subprocess.Popen(
        [sys.executable, '-m', 'jethr2_trials.takeoff_trial', '--out', str(tmp_path),
         '--duration', '60'], env=env,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    log = tmp_path / 'tvc_controller.log'
    wait_until(lambda: log.exists() and 'airborne' in log.read_text(), 60,
               lambda: f'liftoff\n{log_tails(tmp_path)}')
    runner.send_signal(signal.SIGINT)
    output = runner.communicate(timeout=30)[0].decode(errors='replace')
    assert runner.returncode == 130, f'{output}\n{log_tails(tmp_path)}'
    assert processes_with(marker) == []
    with AnyReader([tmp_path / 'bag']) as reader:
        # readable after Ctrl-C with every topic; how many samples depends on the machine's
        # speed, but what reached the recorder is in it
        assert {c.topic for c in reader.connections} >= {f'/{t}' for t in contract.RECORDED_TOPICS}
    closed = (tmp_path / 'trial_recorder.log').read_text()
    assert 'bag closed' in closed and ' 0 dropped' in closed and 'dropped, ' in closed
    for line in re.findall(r'(\d+) received, (\d+) written', closed):
        assert line[0] == line[1]
