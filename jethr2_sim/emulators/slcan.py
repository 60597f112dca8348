"""The device side of an slcan (LAWICEL) USB-CAN adapter on a pseudo-terminal.

python-can's `slcan` interface on the host talks to it as to a CANable: `S8`/`O`/`C`
commands, frames as `tIIILDD..` (data) and `rIIIL` (remote) lines ended by CR. The device
offers send()/recv() like a python-can bus, so an emulator written for a `virtual` bus
runs behind it unchanged.
"""
import threading
import time

import can

from jethr2_sim.emulators.pty_device import PtyDevice

OK, ERROR = b'\r', b'\a'
# An adapter queues what the host has not read yet and drops whole frames when its queue is
# full: a line is never cut (a UART would cut it; USB adapters do not).
OUT_QUEUE_BYTES = 4096
BITRATES = {'S0': 10_000, 'S1': 20_000, 'S2': 50_000, 'S3': 100_000, 'S4': 125_000,
            'S5': 250_000, 'S6': 500_000, 'S7': 800_000, 'S8': 1_000_000}


def encode_line(msg):
    if msg.is_extended_id:
        head = f'{"R" if msg.is_remote_frame else "T"}{msg.arbitration_id:08X}{msg.dlc:d}'
    else:
        head = f'{"r" if msg.is_remote_frame else "t"}{msg.arbitration_id:03X}{msg.dlc:d}'
    body = '' if msg.is_remote_frame else bytes(msg.data).hex().upper()
    return (head + body).encode() + OK


def decode_line(line):
    """can.Message of a frame line, None for a command, ValueError for garbage."""
    kind = line[:1]
    if kind in 'tr':
        arbitration, dlc, extended = int(line[1:4], 16), int(line[4]), False
        data = line[5:5 + 2 * dlc]
    elif kind in 'TR':
        arbitration, dlc, extended = int(line[1:9], 16), int(line[9]), True
        data = line[10:10 + 2 * dlc]
    else:
        return None
    remote = kind in 'rR'
    return can.Message(arbitration_id=arbitration, is_extended_id=extended, is_remote_frame=remote,
                       dlc=dlc, data=b'' if remote else bytes.fromhex(data))


class SlcanDevice:
    def __init__(self, link):
        self.pty = PtyDevice(link)
        self.is_open = False
        self.bitrate = None
        self._buffer = bytearray()
        self._pending = []
        self._out = bytearray()
        self._out_lock = threading.Lock()  # the emulator's thread and inject_line()
        self.bad_lines = 0
        self.frames_dropped = 0  # the host did not read them in time

    def send(self, msg):
        if self.is_open:
            self._answer(encode_line(msg), frame=True)

    def inject_line(self, line):
        """Queue raw bytes as the adapter would send them (a garbled line, say), after the
        lines queued before, even into a full queue: from any thread."""
        with self._out_lock:
            self._out += line
        self._flush()

    def _answer(self, line, frame=False):
        """Queued; recv() writes the queue out before it waits, so that a burst (ten axes'
        estimates) goes to the host in one write instead of one per frame."""
        with self._out_lock:
            if len(self._out) + len(line) > OUT_QUEUE_BYTES:
                self.frames_dropped += frame
            else:
                self._out += line

    def _flush(self):
        with self._out_lock:
            if self._out:
                del self._out[:self.pty.write_some(bytes(self._out))]

    def recv(self, timeout=None):
        """The next frame from the host, or None after timeout seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        self._flush()
        while not self._pending:
            remaining = 0.1 if deadline is None else max(0.0, deadline - time.monotonic())
            if self.pty.wait_readable(remaining):
                self._take(self.pty.read(65536))
                self._flush()  # the answers to the commands just taken
            if not self._pending and deadline is not None and time.monotonic() >= deadline:
                return None
        return self._pending.pop(0)

    def _take(self, data):
        self._buffer += data
        while True:
            end = self._buffer.find(OK)
            if end < 0:
                if len(self._buffer) > 4096:
                    self._buffer.clear()
                return
            line = self._buffer[:end].decode(errors='replace')
            del self._buffer[:end + 1]
            self._command(line)

    def _command(self, line):
        if line in ('O', 'L'):
            self.is_open = True
        elif line == 'C':
            self.is_open = False
        elif line in BITRATES:
            self.bitrate = BITRATES[line]
        elif line and line[0] in 'tTrR':
            try:
                msg = decode_line(line)
            except ValueError:
                self.bad_lines += 1
                self._answer(ERROR)
                return
            if self.is_open:
                self._pending.append(msg)
            return  # frames are not acknowledged, to keep the line lean
        elif line:
            self._answer(ERROR if line[0] not in 'VvNFZ' else line[0].encode() + b'0' + OK)
            return
        self._answer(OK)

    def unplug(self):
        """The adapter vanishes (USB pulled): the host reads EIO; plugged again it is closed
        until the host opens its channel."""
        self.pty.unplug()
        self.is_open = False
        self._buffer.clear()
        self._pending.clear()
        with self._out_lock:
            self._out.clear()

    def plug(self):
        self.pty.plug()

    def shutdown(self):
        self.pty.close()
