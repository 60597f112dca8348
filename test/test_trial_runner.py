"""takeoff_trial's judgement of the recorder's reports and of refused requests, without
processes; and its node processes, which end with their runner."""
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest

from jethr2_control.supervisor import ARM_REFUSALS_WAITING_CURES, IMU_STALE
from jethr2_trials.trial_client import TrialRefused, call_until_success, unchanged_for_s
from processes import live_processes


def test_counts_are_unchanged_from_the_first_of_the_equal_reports_that_end_them():
    reports = [(0.0, {'imu': 1}), (0.5, {'imu': 2}), (1.0, {'imu': 3}), (1.5, {'imu': 3}),
               (2.0, {'imu': 3})]
    assert unchanged_for_s(reports) == 1.0
    assert unchanged_for_s(reports[:3]) == 0.0
    assert unchanged_for_s([]) == 0.0


def test_counts_that_move_again_start_their_stillness_over():
    """A repair that lands after a pause in the counts (samples held behind a lost one)."""
    still = [(t * 0.5, {'range': 225}) for t in range(6)]
    repaired = [*still, (3.0, {'range': 372}), (3.5, {'range': 372})]
    assert unchanged_for_s(still) == 2.5
    assert unchanged_for_s(repaired) == 0.5


class Answers:
    """A client whose service answers the messages given, one a call (None: success)."""

    def __init__(self, *messages):
        self.messages = list(messages)
        self.calls = 0
        self.executor = SimpleNamespace(spin_once=lambda timeout_sec: None)

    def call(self, service, request, processes):
        self.calls += 1
        message = self.messages.pop(0)
        return SimpleNamespace(success=message is None, message=message or 'armed')


def test_an_arm_refused_for_a_stream_not_there_yet_is_asked_again():
    client = Answers('no IMU sample received yet', IMU_STALE,
                     'no fresh joint_states: are the joints (or the plant) running?', None)
    call_until_success(client, 'arm', None, None, 'arm', TrialRefused, ARM_REFUSALS_WAITING_CURES)
    assert client.calls == 4


def test_an_arm_refused_for_the_robot_itself_ends_at_once():
    """A tilted robot stays tilted while the runner asks: the trial says so at once (it
    asked for 60 s before)."""
    client = Answers('not standing upright: roll 10.4 deg, pitch 0.3 deg', None)
    with pytest.raises(TrialRefused, match=r'^arm refused: not standing upright'):
        call_until_success(client, 'arm', None, None, 'arm', TrialRefused,
                           ARM_REFUSALS_WAITING_CURES)
    assert client.calls == 1


def test_without_the_cures_every_refusal_is_asked_again():
    """ODrive enable and the fan bridge's arm: a device still opening refuses at first."""
    client = Answers('axis 3 not in closed loop', None)
    call_until_success(client, 'enable', None, None, 'ODrive enable')
    assert client.calls == 2


RUNNER = '''
import os, sys, time
from pathlib import Path
from jethr2_trials.processes import Processes
processes = Processes(Path(sys.argv[1]), dict(os.environ, PYTHONPATH=sys.argv[1]))
processes.start('idle', 'idle_node', ['--ros-args'])
print(processes.children['idle'].pid, flush=True)
time.sleep(120)
'''


@pytest.mark.slow
def test_a_killed_runner_leaves_no_node_process_behind(tmp_path):
    """The runner cannot stop what it started once it is SIGKILLed (out of memory, say):
    the kernel ends its node processes for it."""
    (tmp_path / 'idle_node.py').write_text(
        'import pathlib, sys, time\n'
        'pathlib.Path(sys.argv[0]).with_name("started").write_text(" ".join(sys.argv[1:]))\n'
        'time.sleep(120)\n')
    runner = subprocess.Popen([sys.executable, '-c', RUNNER, str(tmp_path)],
                              stdout=subprocess.PIPE, text=True)
    try:
        child = int(runner.stdout.readline())
        deadline = time.monotonic() + 60
        while not (tmp_path / 'started').exists():  # running idle_node as __main__, its args
            assert time.monotonic() < deadline and child in live_processes()
            time.sleep(0.05)
        assert (tmp_path / 'started').read_text() == '--ros-args'
        runner.kill()
        runner.wait()
        deadline = time.monotonic() + 30
        while child in live_processes():
            assert time.monotonic() < deadline, 'the node process outlived its runner'
            time.sleep(0.05)
    finally:
        runner.kill()
        runner.wait()
