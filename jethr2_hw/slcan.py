"""python-can's slcan interface, reading the serial port a chunk at a time.

python-can 4.6's slcanBus takes one byte per read call (about 22 system calls for one
8-byte frame): at ten ODrive axes x 250 Hz that was most of odrive_bridge's CPU
(bench/README.md). BufferedSlcanBus reads what the port holds at once and hands out one
line at a time, the same lines the original returns. It also sends several frames in one
write (send_all): python-can writes and drains the port for every frame. Everything else,
the lines themselves included, is python-can's.
"""
from collections.abc import Iterable
from typing import Any

import can
import serial
from can.exceptions import error_check
from can.interfaces.slcan import slcanBus

TERMINATORS = (slcanBus._OK[0], slcanBus._ERROR[0])  # a line ends in CR, or BEL for an error


class BufferedSlcanBus(slcanBus):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._held: list[str] | None = None  # the lines of a send_all, not yet written
        super().__init__(*args, **kwargs)

    def send_all(self, msgs: Iterable[can.Message]) -> None:
        """The frames' lines, as send formats them, in one write and one drain."""
        self._held = []
        try:
            for msg in msgs:
                self.send(msg)
            lines = self._held
        finally:
            self._held = None
        if lines:  # _write ends the last line, as it ends every line it writes
            super()._write(self.LINE_TERMINATOR.decode().join(lines))

    def _write(self, string: str) -> None:
        if self._held is None:
            super()._write(string)
        else:
            self._held.append(string)

    def _read(self, timeout: float | None) -> str | None:
        deadline = serial.Timeout(timeout)
        with error_check('Could not read from serial device'):
            while True:
                line = self._take_line()
                if line is not None:
                    return line
                port = self.serialPortOrig
                chunk = port.read(max(1, port.in_waiting))  # blocks for the port's timeout
                if chunk:
                    self._buffer.extend(chunk)
                elif deadline.expired():
                    return None

    def _take_line(self) -> str | None:
        """The first complete line of what was read, terminator included, or None."""
        ends = [i for i in (self._buffer.find(t) for t in TERMINATORS) if i >= 0]
        if not ends:
            return None
        end = min(ends) + 1
        line = self._buffer[:end].decode()
        del self._buffer[:end]
        return line
