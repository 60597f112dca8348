"""range_driver against the TFmini-S emulator on real pseudo-terminals: every distance
code and range edge, corrupt frames and garbage, random bytes, an unplugged and replugged
device, and a port that is not there; and both as processes, as a user runs them."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import Range

import hostile
from jethr2_hw.tfmini import protocol
from jethr2_hw.tfmini.node import RangeDriverNode
from jethr2_msgs_py import contract, qos
from jethr2_sim.emulators.pty_device import PtyDevice
from jethr2_sim.emulators.tfmini import TfminiEmulator
from processes import stop
from serial_devices import driver_on, missing_port_reported, unplug_and_replug

# in range, the edges, too close, beyond 12 m, every documented code and an unknown one
DISTANCES_CM = (42, 10, 1200, 5, 1500, -1, -2, -4, -3, 0)


def cycling(t):
    return DISTANCES_CM[round(t * 100) % len(DISTANCES_CM)], 2000


class RangeListener:
    def __init__(self, node):
        self.ranges, self.diagnostics = [], []
        node.create_subscription(Range, contract.TOPIC_RANGE, self.ranges.append, qos.RECORD)
        node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                 lambda m: self.diagnostics.extend(m.status), 50)

    def latest(self, key):
        return next((kv.value for status in reversed(self.diagnostics) for kv in status.values
                     if kv.key == key), None)


@pytest.fixture
def rangefinder(tmp_path):
    device = PtyDevice(tmp_path / 'tfmini')
    yield device
    device.close()


def range_driver(context, port, **values):
    return driver_on(RangeDriverNode, context, port, **values)


def same(published, expected):
    """sensor_msgs/Range carries float32."""
    expected = float(np.float32(expected))
    return published == expected or (math.isnan(published) and math.isnan(expected))


@pytest.mark.slow  # 600 frames in real time
def test_every_intact_frame_is_published_per_rep117(ros_context, spinner, rangefinder):
    node = spinner.add(range_driver(ros_context, rangefinder.link))
    listener = RangeListener(spinner.add(Node('listener', context=ros_context)))
    spinner.until(lambda: node.link.connected, 10.0, 'the driver to open the pty')
    emulator = TfminiEmulator(rangefinder, cycling, rate_hz=200.0, seed=5,
                              corrupt_fraction=0.03, garbage_fraction=0.03)
    emulator.run(frames=600)
    spinner.until(lambda: len(listener.ranges) >= len(emulator.sent_valid), 20.0,
                  lambda: f'{len(emulator.sent_valid)} frames, got {len(listener.ranges)}')
    assert len(emulator.sent_corrupt) >= 5
    expected = [protocol.to_range(protocol.TfminiFrame(d, 2000, 0), 0.1, 12.0)[0]
                for _, d in emulator.sent_valid]
    got = [m.range for m in listener.ranges]
    assert len(got) == len(expected) and all(map(same, got, expected))  # in order, nothing else
    assert {-math.inf, math.inf, 12.0} <= set(got) and sum(map(math.isnan, got)) >= 4
    msg = listener.ranges[0]
    assert (msg.header.frame_id, msg.radiation_type) == (contract.RANGE_FRAME, Range.INFRARED)
    assert (msg.min_range, msg.max_range) == pytest.approx((0.1, 12.0))
    assert msg.field_of_view == pytest.approx(0.035)
    assert node.parser.checksum_failures >= len(emulator.sent_corrupt)
    codes = [d for _, d in emulator.sent_valid]
    spinner.until(lambda: listener.latest('frames') == str(len(emulator.sent_valid)), 5.0,
                  'the diagnostics to count every frame')
    assert listener.latest('weak_signal') == str(codes.count(-1))
    assert listener.latest('ambient_saturated') == str(codes.count(-4))
    assert listener.latest('unknown_codes') == f'-3: {codes.count(-3)}'


def test_random_bytes_then_frames(ros_context, spinner, rangefinder):
    node = spinner.add(range_driver(ros_context, rangefinder.link))
    listener = RangeListener(spinner.add(Node('listener', context=ros_context)))
    spinner.until(lambda: node.link.connected, 10.0, 'the driver to open the pty')
    rangefinder.write(hostile.random_bytes(11, 5000))
    emulator = TfminiEmulator(rangefinder)
    emulator.run(frames=50)
    spinner.until(lambda: sum(same(m.range, 0.42) for m in listener.ranges) >= 49, 10.0,
                  'the frames after the noise')
    assert node.parser.bytes_discarded > 0


def test_a_weak_signal_warns_and_an_unplugged_device_reconnects(ros_context, spinner, rangefinder):
    node = spinner.add(range_driver(ros_context, rangefinder.link, reconnect_period=0.1,
                                    stale_timeout=1.0))
    listener = RangeListener(spinner.add(Node('listener', context=ros_context)))
    spinner.until(lambda: node.link.connected, 10.0, 'the driver to open the pty')
    emulator = TfminiEmulator(rangefinder, lambda t: (-1, 50))
    emulator.start()
    try:
        spinner.until(lambda: any(s.level == DiagnosticStatus.WARN and 'weak' in s.message
                                  for s in listener.diagnostics), 5.0, 'a weak-signal warning')
        unplug_and_replug(spinner, rangefinder, node.link, listener.ranges, listener.diagnostics)
    finally:
        emulator.stop()
    assert all(math.isnan(m.range) for m in listener.ranges)


def test_a_missing_port_reports_why(ros_context, spinner, tmp_path):
    spinner.add(range_driver(ros_context, tmp_path / 'absent', reconnect_period=0.1))
    listener = RangeListener(spinner.add(Node('listener', context=ros_context)))
    assert missing_port_reported(spinner, listener.diagnostics)


@pytest.mark.slow  # two processes of seconds each
def test_driver_and_emulator_as_processes_survive_corruption_and_an_unplug(
        ros_context, spinner, tmp_path):
    """As a user runs them: the emulator process sends 0.42 m with a fifth of the frames
    corrupt and a fifth behind garbage; range_driver (a process) publishes only the intact
    ones, counts the rest, reports the emulator's end as a lost device and takes the
    restarted one back."""
    link = tmp_path / 'tfmini'

    def emulator():
        return subprocess.Popen(
            [sys.executable, '-m', 'jethr2_sim.emulators.tfmini', '--link', str(link),
             '--corrupt', '0.2', '--garbage', '0.2', '--seed', '3'], env=os.environ,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    device = emulator()
    driver = subprocess.Popen(
        [sys.executable, '-m', 'jethr2_hw.tfmini.node', '--ros-args', '-p', f'port:={link}',
         '-p', 'reconnect_period:=0.1', '-p', 'stale_timeout:=0.5'], env=os.environ,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        listener = RangeListener(spinner.add(Node('listener', context=ros_context)))

        def count(key):
            return int(listener.latest(key) or 0)
        spinner.until(lambda: len(listener.ranges) >= 200 and count('checksum_failures') >= 20,
                      60.0, lambda: f'200 readings and 20 corrupt frames counted: '
                      f'{len(listener.ranges)}, {listener.latest("checksum_failures")}')
        assert {m.range for m in listener.ranges} == {np.float32(0.42)}
        assert {m.header.frame_id for m in listener.ranges} == {contract.RANGE_FRAME}
        stop(device)  # unplugged
        spinner.until(lambda: listener.diagnostics[-1].level == DiagnosticStatus.ERROR, 10.0,
                      'an error once the device is gone')
        before = len(listener.ranges)
        device = emulator()
        spinner.until(lambda: len(listener.ranges) > before + 50, 30.0, 'readings again')
        spinner.until(lambda: count('reconnects') >= 1, 10.0, 'the reconnect counted')
    finally:
        stop(driver)
        stop(device)
    assert driver.returncode == 0
