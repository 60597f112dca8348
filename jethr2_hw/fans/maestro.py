"""Pololu Maestro USB servo controller: the serial commands that set pulse widths.

Targets are in quarter-microseconds; 0 stops the pulses of a channel. Compact protocol
Set Target: 0x84, channel, target & 0x7F, (target >> 7) & 0x7F (1500 us on channel 0:
84 00 70 2E). Pololu protocol: 0xAA, device number, 0x04, channel, low, high. Set Multiple
Targets (Mini Maestro): 0x9F, count, first channel, low, high, ...

Get Errors (0xA1; Pololu: 0xAA, device, 0x21) answers the two-byte error register, low byte
first, and clears it. Get Position (0x90, channel; Pololu: 0xAA, device, 0x10, channel)
answers two bytes, low first: on a channel set as an input in the Maestro's saved settings
(they cannot be changed over serial), channels 0-11 read 0-1023 for 0-5 V, which is how
the fan pack's voltage comes in through a resistor divider. On any error the Maestro sends
its channels to their home positions; with its serial timeout set (a setting stored in the
Maestro, not a serial command) that is also what happens when the host goes silent, e.g. a
killed fan_bridge.
"""
import threading
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from typing import Protocol

SET_TARGET = 0x84
SET_MULTIPLE_TARGETS = 0x9F
GET_ERRORS = 0xA1
GET_POSITION = 0x90
ANALOG_CHANNELS = range(12)  # the analog inputs; 12-23 of the larger Maestros are digital
ANALOG_FULL_SCALE = 1023  # the reading at the Maestro's 5 V reference
POLOLU_START = 0xAA
DEFAULT_DEVICE = 12
ERROR_BITS = ('serial signal error', 'serial overrun', 'serial RX buffer full',
              'serial CRC error', 'serial protocol error', 'serial timeout',
              'script stack error', 'script call stack error', 'script program counter error')
SERIAL_TIMEOUT = 1 << ERROR_BITS.index('serial timeout')


class Writer(Protocol):
    def write(self, data: bytes) -> bool: ...


def quarter_us(pulse_us: float) -> int:
    target = round(pulse_us * 4)
    if not 0 <= target <= 0x3FFF:
        raise ValueError(f'pulse {pulse_us} us does not fit the Maestro target range')
    return target


def frame(command: int, payload: Sequence[int], protocol: str = 'compact',
          device: int = DEFAULT_DEVICE) -> bytes:
    """A command in either protocol: the Pololu form is 0xAA, device, command & 0x7F, payload."""
    if protocol == 'compact':
        return bytes([command, *payload])
    if protocol == 'pololu':
        return bytes([POLOLU_START, device, command & 0x7F, *payload])
    raise ValueError(f'protocol must be compact or pololu, not {protocol!r}')


def set_target(channel: int, pulse_us: float, protocol: str = 'compact',
               device: int = DEFAULT_DEVICE) -> bytes:
    if not 0 <= channel <= 23:
        raise ValueError(f'channel {channel} is outside 0..23')
    target = quarter_us(pulse_us)
    return frame(SET_TARGET, (channel, target & 0x7F, (target >> 7) & 0x7F), protocol, device)


def get_errors(protocol: str = 'compact', device: int = DEFAULT_DEVICE) -> bytes:
    return frame(GET_ERRORS, (), protocol, device)


def get_position(channel: int, protocol: str = 'compact', device: int = DEFAULT_DEVICE) -> bytes:
    if not 0 <= channel <= 23:
        raise ValueError(f'channel {channel} is outside 0..23')
    return frame(GET_POSITION, (channel,), protocol, device)


def error_names(bits: int) -> list[str]:
    names = [name for k, name in enumerate(ERROR_BITS) if bits >> k & 1]
    unknown = bits & ~((1 << len(ERROR_BITS)) - 1)
    return names + ([f'0x{unknown:04x}'] if unknown else [])


def set_multiple_targets(first_channel: int, pulses_us: Sequence[float]) -> bytes:
    data = [SET_MULTIPLE_TARGETS, len(pulses_us), first_channel]
    for pulse in pulses_us:
        target = quarter_us(pulse)
        data += [target & 0x7F, (target >> 7) & 0x7F]
    return bytes(data)


MAX_OUTSTANDING_POLLS = 4  # a device that never answers must not make old bytes replies
ERRORS_REPLY = -1  # what a pending reply answers: Get Errors, or Get Position of a channel


class MaestroBackend:
    """The output backend of fan_bridge for a Maestro: {fan: pulse us} -> Set Target bytes,
    the device's error register, and the analog inputs read (the fan pack's voltage).
    Another backend (a DShot flight controller, DroneCAN) offers the same write(), poll(),
    feed(), faults() and name, and the node does not change."""

    name = 'maestro'

    def __init__(self, link: Writer, channels: Iterable[tuple[str, int]] | Mapping[str, int],
                 protocol: str = 'compact', device: int = DEFAULT_DEVICE):
        self.link = link  # links.SerialLink
        self.channels = dict(channels)
        self.protocol = protocol
        self.device = device
        self.error_counts: dict[str, int] = {}  # error name -> replies that reported it
        self.inputs: dict[int, int] = {}  # channel -> its last Get Position answer
        self.unexpected_bytes = 0  # sent without being asked for: line noise, not errors
        self._reply = bytearray()
        self._asked: deque[int] = deque()  # requests not answered yet, in order
        self._lock = threading.Lock()  # poll() in the executor, feed() in the link's thread

    def write(self, pulses_us: Mapping[str, float]) -> bool:
        data = b''.join(set_target(self.channels[fan], pulse, self.protocol, self.device)
                        for fan, pulse in pulses_us.items())
        return self.link.write(data)

    def poll(self) -> bool:
        """Ask for the error register; the answer comes through feed()."""
        return self._ask(ERRORS_REPLY, get_errors(self.protocol, self.device))

    def poll_input(self, channel: int) -> bool:
        """Ask for an input channel's reading; the answer comes through feed()."""
        return self._ask(channel, get_position(channel, self.protocol, self.device))

    def _ask(self, kind: int, request: bytes) -> bool:
        with self._lock:  # counted first: the answer may come before write() returns
            if len(self._asked) >= MAX_OUTSTANDING_POLLS:
                self._asked.popleft()
            self._asked.append(kind)
        sent = self.link.write(request)
        if not sent:
            with self._lock:
                if self._asked and self._asked[-1] == kind:
                    self._asked.pop()
        return sent

    def reset(self) -> None:
        """The device was replugged: a half reply from before must not pair up."""
        with self._lock:
            self._reply.clear()
            self._asked.clear()

    def feed(self, data: bytes) -> None:
        """Bytes from the device (the link's thread): two per request, in the order asked;
        any others are counted and dropped, so that noise cannot pose as device errors."""
        with self._lock:
            self._reply += data
            while len(self._reply) >= 2 and self._asked:
                value = self._reply[0] | self._reply[1] << 8
                del self._reply[:2]
                kind = self._asked.popleft()
                if kind != ERRORS_REPLY:
                    self.inputs[kind] = value
                    continue
                for name in error_names(value):
                    self.error_counts[name] = self.error_counts.get(name, 0) + 1
            if not self._asked and self._reply:
                self.unexpected_bytes += len(self._reply)
                self._reply.clear()

    def faults(self) -> dict[str, int]:
        """{error name: count} the device has reported since start-up."""
        return dict(self.error_counts)
