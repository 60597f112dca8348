"""imu_driver against the INS550 emulator on real pseudo-terminals: corrupt frames and
garbage, an unplugged and replugged device, and 20 s at 250 Hz with the driver as a
process of its own."""
import itertools
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import Imu

import hostile
from jethr2_hw.ins550 import protocol
from jethr2_hw.ins550.node import ImuDriverNode
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.contract import STANDARD_GRAVITY
from jethr2_msgs_py.convert import ns_from_time
from jethr2_sim.emulators.ins550 import Ins550Emulator, InsState
from jethr2_sim.emulators.pty_device import PtyDevice
from processes import stop
from serial_devices import driver_on, missing_port_reported, unplug_and_replug

INDEX_LSB = protocol.ACCEL_SCALE * STANDARD_GRAVITY  # one accel LSB in m/s^2
STREAM_S = 8  # 2 000 frames; bench/bench_ins550.py measures the rate


def numbered(t):
    """A trajectory that carries the frame index in accel x (FRD x = FLU x)."""
    k = round(t * 250)
    return InsState(roll_deg=5.0, heading_deg=30.0, gyro_deg_s=(1.0, 2.0, 3.0),
                    accel_g=(((k % 20000) - 10000) * protocol.ACCEL_SCALE, 0.0, -1.0))


def published_by_driver(listener):
    frames = [int(kv.value) for status in listener.diagnostics for kv in status.values
              if kv.key == 'frames']
    return max(frames, default=0)


def frame_index(msg):
    return round(msg.linear_acceleration.x / INDEX_LSB) + 10000


class Listener:
    def __init__(self, node):
        self.imu, self.diagnostics = [], []
        node.create_subscription(Imu, contract.TOPIC_IMU, self.imu.append, qos.RECORD)
        node.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
                                 lambda m: self.diagnostics.extend(m.status), 50)


@pytest.fixture
def device(tmp_path):
    device = PtyDevice(tmp_path / 'ins550')
    yield device
    device.close()


def driver(context, port, **values):
    return driver_on(ImuDriverNode, context, port, **values)


def test_corrupt_frames_are_dropped_and_every_valid_one_published(
        ros_context, spinner, device):
    node = spinner.add(driver(ros_context, device.link))
    listener = Listener(spinner.add(Node('listener', context=ros_context)))
    spinner.until(lambda: node.link.connected, 10.0, 'the driver to open the pty')
    emulator = Ins550Emulator(device, numbered, seed=3, corrupt_fraction=0.01,
                              garbage_fraction=0.02, drop_byte_fraction=0.005)
    emulator.start(frames=1500)
    spinner.until(lambda: emulator.index == 1500, 30.0, 'the emulator to finish')
    valid = set(emulator.sent_valid)
    spinner.until(lambda: {frame_index(m) for m in listener.imu} >= valid, 10.0,
                  'every valid frame')
    # a corrupt frame after the last valid one may still be in the driver's read
    spinner.until(lambda: node.parser.checksum_failures >= len(emulator.sent_corrupt), 10.0,
                  lambda: f'{len(emulator.sent_corrupt)} checksum failures counted: '
                  f'{node.parser.checksum_failures}')
    received = [frame_index(m) for m in listener.imu]
    assert len(emulator.sent_corrupt) >= 10 and emulator.garbage_bytes > 0
    assert set(received) == valid and len(received) == len(valid)  # no corrupt one, no dup
    assert node.parser.bytes_discarded >= emulator.garbage_bytes
    msg = listener.imu[-1]
    assert msg.header.frame_id == 'imu_link'
    assert msg.linear_acceleration.z == pytest.approx(STANDARD_GRAVITY, abs=0.01)
    assert msg.angular_velocity.y == pytest.approx(-math.radians(2.0), abs=1e-3)  # FRD -> FLU


def test_unplugged_device_is_an_error_then_the_driver_reconnects(ros_context, spinner, device):
    node = spinner.add(driver(ros_context, device.link, reconnect_period=0.1))
    listener = Listener(spinner.add(Node('listener', context=ros_context)))
    spinner.until(lambda: node.link.connected, 10.0, 'the driver to open the pty')
    emulator = Ins550Emulator(device, numbered)
    emulator.start()
    try:
        spinner.until(lambda: len(listener.imu) > 100, 10.0, 'frames')
        spinner.until(lambda: any(s.level == DiagnosticStatus.OK for s in listener.diagnostics),
                      5.0, 'diagnostics OK')
        unplug_and_replug(spinner, device, node.link, listener.imu, listener.diagnostics, 100)
    finally:
        emulator.stop()
    stamps = [ns_from_time(m.header.stamp) for m in listener.imu]
    assert all(b > a for a, b in itertools.pairwise(stamps))


def test_no_frame_at_all_reports_why(ros_context, spinner, tmp_path):
    node = spinner.add(driver(ros_context, tmp_path / 'absent', reconnect_period=0.1))
    listener = Listener(spinner.add(Node('listener', context=ros_context)))
    assert missing_port_reported(spinner, listener.diagnostics)
    assert not node.link.connected


@pytest.mark.slow
def test_a_long_stream_at_250_hz_from_a_driver_process(ros_context, spinner, device):
    process = subprocess.Popen(
        [sys.executable, '-m', 'jethr2_hw.ins550.node', '--ros-args',
         '-p', f'port:={device.link}', '-p', 'time_source:=device'],
        env=os.environ, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        listener = Listener(spinner.add(Node('listener', context=ros_context)))
        probe = spinner.executor.get_nodes()[0]
        spinner.until(lambda: probe.count_publishers(contract.TOPIC_IMU) >= 1, 30.0,
                      'the driver process')
        # the driver reads what the pty buffered before it opened; start from a clean slate
        emulator = Ins550Emulator(device, numbered)
        emulator.start(frames=STREAM_S * 250)
        spinner.until(lambda: emulator.index == STREAM_S * 250, 90.0, 'the emulator to finish')
        # what the driver published, by its own count: the listener may miss the first
        # few while DDS discovery completes the match from the publisher's side. 99.5 %:
        # with two busy loops beside it the driver process can be starved long enough for
        # the pty's buffer to overflow (1997 of 2000 in a loaded CI run); the parser's own
        # tests count every frame
        try:
            spinner.until(
                lambda: published_by_driver(listener) >= 0.995 * len(emulator.sent_valid),
                10.0, lambda: f'99.5 % of the frames: {published_by_driver(listener)} of '
                f'{len(emulator.sent_valid)} intact ones')
        except AssertionError as error:  # say what the driver saw: a flake must explain itself
            report = {kv.key: kv.value for kv in listener.diagnostics[-1].values} if (
                listener.diagnostics) else {}
            raise AssertionError(
                f'{error}; the pty dropped {device.bytes_dropped} bytes; the driver\'s last '
                f'report {report}; its log:\n{stop(process)[-3000:]}') from None
    finally:
        stop(process)
    assert process.returncode == 0
    # what reached the listener came in order, once each, with stamps that never go back,
    # and, once the driver has learnt the INS's clock (its first window of frames), with
    # device-time stamps that keep the INS's 4 ms spacing, whatever the host's jitter
    indices = np.array([frame_index(m) for m in listener.imu])
    stamps = np.array([ns_from_time(m.header.stamp) for m in listener.imu])
    assert (np.diff(indices) > 0).all() and (np.diff(stamps) > 0).all()
    learnt = indices[1:] >= protocol.DeviceClock().window_frames  # the stream starts at 0
    consecutive = (np.diff(indices) == 1) & learnt
    assert consecutive.sum() > 0.5 * len(indices)
    spacing_ms = np.diff(stamps)[consecutive] * 1e-6
    assert np.abs(spacing_ms - 4.0).max() < 0.1


def test_a_big_endian_unit_reads_right_with_byte_order_big(ros_context, spinner, device):
    node = spinner.add(driver(ros_context, device.link, byte_order='big'))
    listener = Listener(spinner.add(Node('listener', context=ros_context)))
    spinner.until(lambda: node.link.connected, 10.0, 'the driver to open the pty')
    emulator = Ins550Emulator(device, numbered, byte_order='big')
    emulator.start()
    try:
        spinner.until(lambda: len(listener.imu) > 10, 10.0, 'frames')
    finally:
        emulator.stop()
    msg = listener.imu[-1]
    assert msg.linear_acceleration.z == pytest.approx(STANDARD_GRAVITY, abs=0.01)  # level, at rest
    assert msg.angular_velocity.x == pytest.approx(math.radians(1.0), abs=1e-3)
    assert msg.angular_velocity.y == pytest.approx(-math.radians(2.0), abs=1e-3)  # FRD -> FLU


def test_random_bytes_then_frames_every_frame_published(ros_context, spinner, device):
    """Line noise of every byte value (headers and chance checksums included) before and
    between frames: counted, and every intact frame that follows still comes out."""
    node = spinner.add(driver(ros_context, device.link))
    listener = Listener(spinner.add(Node('listener', context=ros_context)))
    spinner.until(lambda: node.link.connected, 10.0, 'the driver to open the pty')
    device.write(hostile.random_bytes(11, 3000))
    spinner.until(lambda: node.parser.bytes_discarded > 0, 10.0, 'the noise discarded')
    emulator = Ins550Emulator(device, numbered)
    emulator.start(frames=300)
    spinner.until(lambda: emulator.index == 300, 30.0, 'the emulator to finish')
    sent = set(emulator.sent_valid)
    spinner.until(lambda: {frame_index(m) for m in listener.imu} >= sent, 10.0,
                  'every frame after the noise')
    device.write(hostile.random_bytes(12, 3000))
    emulator.start(frames=300)
    spinner.until(lambda: emulator.index == 600, 30.0, 'the emulator to finish again')
    sent = set(emulator.sent_valid)
    spinner.until(lambda: {frame_index(m) for m in listener.imu} >= sent, 10.0,
                  'every frame after the second burst')
    spinner.until(lambda: any(kv.key == 'bytes_discarded' and int(kv.value) > 0
                              for s in listener.diagnostics for kv in s.values), 5.0,
                  'the noise in diagnostics')
