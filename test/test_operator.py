"""operator: the console's text alone; then the console driven by Textual's own test pilot
against the HIL stack (arm, takeoff, land, a refusal, the e-stop and its release); then the
console as a process in a real pseudo-terminal, rendering the stack's live values."""
import asyncio
import math
import os
import pty
import select
import subprocess
import sys
import time

import pytest

from hil_bench import bench
from jethr2_msgs_py import contract
from jethr2_ops.console import Readings, lines

# a short, low hover that waits for the land key; the IMU timeout as the HIL trials have it
# on a loaded machine (test_hil_node)
CONTROLLER = {'hover_height_m': 0.4, 'hover_time_s': 60.0, 'imu_timeout_periods': 100.0}
DEADLINE_S = 60.0


def test_the_console_shows_the_values_and_says_what_it_does_not_know():
    readings = Readings(status={'phase': 'hover', 'pitch_deg': '1.5', 'height_estimate_m': '0.41'},
                        fan_thrusts_n={contract.LEFT_FOOT_FAN: 40.0}, fan_pack_v=48.2,
                        heard_s={'IMU': 9.9, 'range': 8.0})
    readings.answer('takeoff: refused: takeoff needs the armed phase, not disarmed')
    readings.answer('takeoff: refused: takeoff needs the armed phase, not disarmed')
    readings.warn('fan_bridge', 'timeout ramp')
    readings.warn('odrive_bridge: left_knee', 'stale')
    readings.warn('fan_bridge', 'emergency stop')
    text = '\n'.join(lines(readings, 10.0))
    assert 'HOVER' in text and '+1.50 deg' in text and '+0.410 m' in text
    assert 'left_foot  40.0 N' in text and 'waist_front --' in text and '48.2 V' in text
    assert 'IMU 0.10 s' in text and 'range 2.00 s STALE' in text and 'fan states never' in text
    assert text.count('takeoff needs the armed phase') == 1  # a repeat is not a new line
    assert text.index('left_knee: stale') < text.index('fan_bridge: emergency stop')
    assert 'timeout ramp' not in text  # a source's newer warning replaces its older
    readings.estop = True
    assert 'E-STOP LATCHED' in '\n'.join(lines(readings, 10.0))
    assert math.isnan(Readings().fan_pack_v)


async def until(pilot, condition, what):
    deadline = time.monotonic() + DEADLINE_S
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'{what}: not within {DEADLINE_S:g} s; the console shows:\n'
                                 + '\n'.join(pilot.app.link.snapshot_lines()))
        await pilot.pause(0.1)


def phase(link):
    with link.lock:
        return link.readings.status.get('phase')


def said(link, text):
    with link.lock:
        return any(text in a for a in link.readings.answers)


def fans_at_zero(link):
    with link.lock:
        thrusts = dict(link.readings.fan_thrusts_n)
        heard = link.readings.heard_s.get('fan states', 0.0)
    return (len(thrusts) == len(contract.FAN_NAMES) and not any(thrusts.values())
            and time.monotonic() - heard < 0.5)


@pytest.mark.slow
def test_the_console_flies_the_hil_stack_and_its_e_stop_latches(tmp_path, monkeypatch):
    from jethr2_ops.operator import OperatorApp, StackLink

    with bench(tmp_path / 'stack', controller=CONTROLLER) as stack:
        monkeypatch.setenv('ROS_DOMAIN_ID', stack.env['ROS_DOMAIN_ID'])
        link = StackLink()

        async def session():
            app = OperatorApp(link)
            async with app.run_test(size=(120, 30)) as pilot:
                await until(pilot, lambda: phase(link) == 'disarmed', 'controller/status')
                await pilot.press('t')  # not armed: refused, with the reason
                await until(pilot, lambda: said(link, 'takeoff: refused: takeoff needs the '
                                                'armed phase'), 'the refusal shown')
                await pilot.press('a')
                await until(pilot, lambda: said(link, 'fan_bridge arm: ok'), 'both armed')
                await pilot.press('t')
                await until(pilot, lambda: phase(link) == 'hover', 'the hover')
                await pilot.press('l')
                await until(pilot, lambda: phase(link) == 'disarmed', 'landed')
                await pilot.press('a')
                await until(pilot, lambda: said(link, 'fan_bridge arm: ok') and
                            phase(link) == 'armed', 'armed again')
                await pilot.press('space')
                await until(pilot, lambda: phase(link) == 'emergency_stop' and fans_at_zero(link),
                            'the e-stop: zero thrust')
                await pilot.press('a')  # latched: the controller refuses to arm
                await until(pilot, lambda: said(link, 'emergency stop is active'),
                            'arm refused under the e-stop')
                assert 'E-STOP LATCHED' in str(app.query_one('#live').render())
                await pilot.press('r')
                assert 'Release the e-stop?' in str(app.query_one('#live').render())
                await pilot.press('d')  # not a yes: still latched
                assert link.readings.estop
                await pilot.press('r', 'y')
                await until(pilot, lambda: said(link, 'e-stop released'), 'released')
        try:
            asyncio.run(session())
        finally:
            link.close()


@pytest.mark.slow
def test_the_console_renders_the_live_values_in_a_pseudo_terminal(tmp_path):
    with bench(tmp_path / 'stack', controller=CONTROLLER) as stack:
        leader, follower = pty.openpty()
        env = {**stack.env, 'TERM': 'xterm-256color', 'COLUMNS': '120', 'LINES': '30'}
        process = subprocess.Popen([sys.executable, '-m', 'jethr2_ops.operator'], env=env,
                                   stdin=follower, stdout=follower, stderr=follower,
                                   start_new_session=True)
        os.close(follower)
        screen = b''
        try:
            deadline = time.monotonic() + DEADLINE_S
            while time.monotonic() < deadline and not (
                    b'DISARMED' in screen and b'49.0 V' in screen and b'24.5 V' in screen):
                if select.select([leader], [], [], 0.2)[0]:
                    try:
                        screen += os.read(leader, 65536)
                    except OSError:
                        break
            os.write(leader, b'q')
            code = process.wait(timeout=20)
        finally:
            if process.poll() is None:
                process.kill()
            os.close(leader)
    text = screen.decode(errors='replace')
    assert 'DISARMED' in text and '49.0 V' in text and '24.5 V' in text, text[-3000:]
    assert code == 0
