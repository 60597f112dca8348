"""BufferedSlcanBus against bytes written on a pseudo-terminal as an slcan adapter sends
them: every frame in order whatever the chunks it comes in, an adapter's error (BEL)
between frames costs none, and half a line waits for its end."""
import contextlib
import os
import select
import time
import tty

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jethr2_hw.slcan import BufferedSlcanBus

FRAMES = st.lists(st.tuples(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8)),
                  min_size=1, max_size=40)


def line(can_id, data):
    return f't{can_id:03X}{len(data)}{data.hex().upper()}\r'.encode()


@contextlib.contextmanager
def opened_adapter():
    master, slave = os.openpty()
    tty.setraw(slave)
    bus = BufferedSlcanBus(channel=os.ttyname(slave), sleep_after_open=0)
    os.read(master, 100)  # what the bus sent opening the channel
    yield master, bus
    bus.shutdown()
    os.close(master)
    os.close(slave)


@pytest.fixture
def adapter():
    with opened_adapter() as opened:
        yield opened


def received(bus, count):
    frames = []
    for _ in range(count):
        msg = bus.recv(2.0)
        assert msg is not None, f'frame {len(frames)} of {count} never came'
        frames.append((msg.arbitration_id, bytes(msg.data)))
    return frames


@settings(max_examples=30, deadline=None)
@given(frames=FRAMES, cuts=st.lists(st.integers(1, 30), max_size=20), error_at=st.integers(0, 40))
def test_every_frame_comes_in_order_whatever_the_chunks(frames, cuts, error_at):
    with opened_adapter() as (master, bus):
        assert_all_come(master, bus, frames, cuts, error_at)


def assert_all_come(master, bus, frames, cuts, error_at):
    lines = [line(*frame) for frame in frames]
    lines.insert(min(error_at, len(lines)), b'\a')  # the adapter refused something
    stream = b''.join(lines)
    for cut in cuts:  # written in pieces, as a USB adapter hands them over
        os.write(master, stream[:cut])
        stream = stream[cut:]
    os.write(master, stream)
    got, reads = [], 0
    while len(got) < len(frames) and reads <= len(frames):  # the error line gives no frame
        msg = bus.recv(2.0)
        reads += 1
        if msg is not None:
            got.append((msg.arbitration_id, bytes(msg.data)))
    assert got == frames


def test_half_a_line_waits_for_its_end(adapter):
    master, bus = adapter
    frame = line(0x123, b'\x01\x02\x03')
    os.write(master, frame[:6])
    assert bus.recv(0.05) is None
    os.write(master, frame[6:] + line(0x7FF, b''))
    assert received(bus, 2) == [(0x123, b'\x01\x02\x03'), (0x7FF, b'')]


def read_lines(master, count, timeout_s=5.0):
    """What the bus wrote, up to its count-th line end (a pty hands it over in pieces)."""
    got = b''
    deadline = time.monotonic() + timeout_s
    while got.count(b'\r') < count:
        ready, _, _ = select.select([master], [], [], max(0.0, deadline - time.monotonic()))
        assert ready, f'{count} lines never came within {timeout_s} s, only {got!r}'
        got += os.read(master, 4096)
    return got


@settings(max_examples=30, deadline=None)
@given(frames=st.lists(st.tuples(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8),
                                 st.booleans()), min_size=0, max_size=20))
def test_send_all_writes_the_lines_send_writes_one_by_one(frames):
    """The same bytes on the wire as python-can's send frame by frame, data and remote
    frames alike; nothing for no frames."""
    msgs = [can.Message(arbitration_id=can_id, is_extended_id=False, is_remote_frame=rtr,
                        data=None if rtr else data, dlc=len(data)) for can_id, data, rtr in frames]
    with opened_adapter() as (master, bus):
        for msg in msgs:
            bus.send(msg)
        one_by_one = read_lines(master, len(msgs))
        bus.send_all(msgs)
        bus.send(can.Message(arbitration_id=0x1, data=b'', is_extended_id=False))
        # the same lines, then a send after send_all on its own
        assert read_lines(master, len(msgs) + 1) == one_by_one + b't0010\r'
