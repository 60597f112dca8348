"""The Benewake TFmini-S standard output frame: parsing, encoding, REP-117 conversion.

Nine bytes, multi-byte values little-endian (docs/hardware/tfmini-s.md, from the manual):
59 59, distance (int16, cm), signal strength (uint16), chip temperature (uint16,
deg C = raw / 8 - 256), checksum = low byte of the sum of bytes 0-7. The sensor marks an
unreliable reading with a negative distance: -1 weak signal (strength <= 100), -2 signal
strength saturated, -4 ambient light saturated; any other negative code is reported by
number. The header can occur inside a frame, so on a bad checksum the parser drops one
byte and searches again.
"""
import enum
import math
import struct
from dataclasses import dataclass

from jethr2_msgs_py.samples import rep117_range

HEADER = b'\x59\x59'
FRAME_LENGTH = 9
_BODY = struct.Struct('<2shHH')  # header, distance, strength, temperature


class Reading(enum.Enum):
    """What a distance code says, beside a distance in range."""
    OK = 'ok'
    TOO_CLOSE = 'below min_range'
    OUT_OF_RANGE = 'beyond max_range'
    WEAK_SIGNAL = 'weak signal (code -1)'
    STRENGTH_SATURATED = 'signal strength saturated (code -2)'
    AMBIENT_SATURATED = 'ambient light saturated (code -4)'
    UNKNOWN_CODE = 'unknown negative code'


CODES = {-1: Reading.WEAK_SIGNAL, -2: Reading.STRENGTH_SATURATED, -4: Reading.AMBIENT_SATURATED}
OUT_OF_BOUNDS = {-math.inf: Reading.TOO_CLOSE, math.inf: Reading.OUT_OF_RANGE}


@dataclass(frozen=True)
class TfminiFrame:
    distance_cm: int  # signed: a negative value is a code, not a distance
    strength: int
    temperature_raw: int

    @property
    def temperature_c(self) -> float:
        return self.temperature_raw / 8.0 - 256.0


def checksum(data: bytes | bytearray | memoryview) -> int:
    return sum(data) & 0xFF


def encode(frame: TfminiFrame) -> bytes:
    """Bytes of a frame (the emulator's side of the codec)."""
    body = _BODY.pack(HEADER, frame.distance_cm, frame.strength, frame.temperature_raw)
    return body + bytes([checksum(body)])


def decode(raw: bytes | bytearray) -> TfminiFrame:
    """TfminiFrame of one complete frame (checksum already verified)."""
    _, distance, strength, temperature = _BODY.unpack_from(raw)
    return TfminiFrame(distance, strength, temperature)


def to_range(frame: TfminiFrame, min_range_m: float, max_range_m: float) -> tuple[float, Reading]:
    """(range [m] per REP-117, what the reading is): -inf below min_range, +inf beyond
    max_range, NaN for a code; never clamped."""
    if frame.distance_cm < 0:
        return math.nan, CODES.get(frame.distance_cm, Reading.UNKNOWN_CODE)
    distance_m = rep117_range(frame.distance_cm / 100.0, min_range_m, max_range_m)
    return distance_m, OUT_OF_BOUNDS.get(distance_m, Reading.OK)


class FrameParser:
    """Complete, checksum-valid frames out of a byte stream; everything else is counted."""

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.frames = 0
        self.checksum_failures = 0
        self.bytes_discarded = 0

    def feed(self, data: bytes | bytearray) -> list[bytes]:
        self.buffer += data
        found: list[bytes] = []
        while True:
            start = self.buffer.find(HEADER)
            if start < 0:
                # a lone 0x59 at the end may be the first half of the next header
                self._discard(len(self.buffer) - (1 if self.buffer.endswith(HEADER[:1]) else 0))
                break
            self._discard(start)
            if len(self.buffer) < FRAME_LENGTH:
                break
            if checksum(memoryview(self.buffer)[:FRAME_LENGTH - 1]) != self.buffer[FRAME_LENGTH - 1]:
                self.checksum_failures += 1
                self._discard(1)
                continue
            found.append(bytes(self.buffer[:FRAME_LENGTH]))
            del self.buffer[:FRAME_LENGTH]
            self.frames += 1
        return found

    def _discard(self, count: int) -> None:
        del self.buffer[:count]
        self.bytes_discarded += count
