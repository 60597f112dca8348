"""The ASENSING INS550 "BD DB 0B" fused-output frame: parsing, encoding, conversion.

Layout (little-endian), as read by the open drivers of the INS550D/INS570D family; see
docs/hardware/ins550.md. One vendor script claims big-endian for the INS550D, so
the byte order is a choice until a hex dump of the real unit settles it. 58-byte frames
(INS550D) end with an XOR checksum at 57; 63-byte frames (INS570D) add the GPS week at 58
and the checksum at 62. Polled fields rotate, one type per frame, and are cached.

Frames of the INS are FRD (body) and NED (world); ROS wants FLU and ENU (REP-103): body
vectors map (x, -y, -z), and q_ENU<-FLU = T_ned->enu * q_NED<-FRD * T_flu->frd
(roll' = roll, pitch' = -pitch, yaw' = pi/2 - heading).
"""
import math
import struct
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from jethr2_msgs_py.contract import STANDARD_GRAVITY
from jethr2_msgs_py.rotations import quaternion_from_euler, wrap_angle
from jethr2_msgs_py.samples import NOT_REPORTED, ImuSample

HEADER = b'\xbd\xdb\x0b'
FRAME_LENGTHS = (58, 63)
MAX_BUFFER = 4096  # bytes kept while looking for a frame

ANGLE_SCALE = 360.0 / 32768  # deg per LSB
GYRO_SCALE = 300.0 / 32768  # deg/s
ACCEL_SCALE = 12.0 / 32768  # g
VELOCITY_SCALE = 100.0 / 32768  # m/s
TIME_SCALE_S = 0.25e-3  # GPS time of week LSB
LATLON_SCALE = 1e-7  # deg
ALTITUDE_SCALE = 1e-3  # m

BYTE_ORDERS = {'little': '<', 'big': '>'}
# 0..56: header, 9 x i16 attitude/gyro/accel, i32 latitude, longitude, altitude (signed:
# below the datum is negative), 3 x i16 velocity, u8 status, 6 reserved, 3 x i16 polled data,
# u32 time of week, u8 poll type
_BODY = {order: struct.Struct(f'{c}3x9h3i3hB6x3hIB') for order, c in BYTE_ORDERS.items()}
_WEEK = {order: struct.Struct(f'{c}I') for order, c in BYTE_ORDERS.items()}

POLL_POSITION_SIGMA, POLL_VELOCITY_SIGMA, POLL_ATTITUDE_SIGMA = 0, 1, 2
POLL_TEMPERATURE, POLL_SOLUTION = 22, 32
STATUS_BITS = ('position', 'velocity', 'attitude', 'heading')


@dataclass
class Ins550Frame:
    roll_deg: float
    pitch_deg: float
    heading_deg: float  # clockwise from north
    gyro_deg_s: tuple[float, float, float]  # FRD
    accel_g: tuple[float, float, float]  # FRD, specific force
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    velocity_ned_m_s: tuple[float, float, float]
    status: int
    poll_data: tuple[int, int, int]
    time_of_week_s: float
    poll_type: int
    gps_week: int | None = None
    length: int = 58


def xor(data: bytes | bytearray | memoryview) -> int:
    checksum = 0
    for byte in data:
        checksum ^= byte
    return checksum


def decode(frame: bytes | bytearray, byte_order: str = 'little') -> Ins550Frame:
    """Ins550Frame of one complete frame (checksum already verified)."""
    (roll, pitch, heading, gx, gy, gz, ax, ay, az, lat, lon, alt, vn, ve, vd, status,
     d1, d2, d3, tow, poll) = _BODY[byte_order].unpack_from(frame)
    return Ins550Frame(
        roll_deg=roll * ANGLE_SCALE, pitch_deg=pitch * ANGLE_SCALE,
        heading_deg=heading * ANGLE_SCALE,
        gyro_deg_s=(gx * GYRO_SCALE, gy * GYRO_SCALE, gz * GYRO_SCALE),
        accel_g=(ax * ACCEL_SCALE, ay * ACCEL_SCALE, az * ACCEL_SCALE),
        latitude_deg=lat * LATLON_SCALE, longitude_deg=lon * LATLON_SCALE,
        altitude_m=alt * ALTITUDE_SCALE,
        velocity_ned_m_s=(vn * VELOCITY_SCALE, ve * VELOCITY_SCALE, vd * VELOCITY_SCALE),
        status=status, poll_data=(d1, d2, d3), time_of_week_s=tow * TIME_SCALE_S,
        poll_type=poll,
        gps_week=_WEEK[byte_order].unpack_from(frame, 58)[0] if len(frame) == 63 else None,
        length=len(frame))


def _quantise(value: float, scale: float, bits: int = 16) -> int:
    limit = 2 ** (bits - 1) - 1
    return max(-limit - 1, min(limit, round(value / scale)))


def _representable_deg(angle: float) -> float:
    """An int16 of 360/32768 deg holds [-360, 360): an angle beyond is wrapped into it."""
    return angle if -360.0 <= angle < 360.0 else math.fmod(angle, 360.0)


def encode(frame: Ins550Frame, byte_order: str = 'little') -> bytes:
    """Bytes of an Ins550Frame (the emulator's side of the codec)."""
    body = _BODY[byte_order].pack(
        *(_quantise(_representable_deg(angle), ANGLE_SCALE)
          for angle in (frame.roll_deg, frame.pitch_deg, frame.heading_deg)),
        *(_quantise(v, GYRO_SCALE) for v in frame.gyro_deg_s),
        *(_quantise(v, ACCEL_SCALE) for v in frame.accel_g),
        _quantise(frame.latitude_deg, LATLON_SCALE, 32),
        _quantise(frame.longitude_deg, LATLON_SCALE, 32),
        _quantise(frame.altitude_m, ALTITUDE_SCALE, 32),
        *(_quantise(v, VELOCITY_SCALE) for v in frame.velocity_ned_m_s),
        frame.status, *frame.poll_data, round(frame.time_of_week_s / TIME_SCALE_S) % 2**32,
        frame.poll_type)
    data = HEADER + body[3:]
    data += bytes([xor(data)])  # byte 57: the 58-byte frame's checksum, in both layouts
    if frame.length == 63:
        data += _WEEK[byte_order].pack(frame.gps_week or 0)
        data += bytes([xor(data)])
    return data


class FrameParser:
    """Finds frames in a byte stream. On a bad checksum it drops one byte and rescans;
    a partial header at the end of the buffer is kept; the buffer is capped.

    Detection (frame_length 0) rests on what data cannot fake: a checksum matches by
    chance one time in 256 (and, at some attitudes, every time), but a header that
    follows each of LOCK_FRAMES frames of one length, longer than any chain of the other
    length from the same start, does not happen by chance. Until then nothing is emitted;
    at lock every frame in the buffer is emitted, in order, including one that garbage
    followed. Locked, a frame at the locked length is emitted when its checksum holds;
    a checksum failure or a frame that no header follows counts as a failure, and a run
    of UNLOCK_AFTER_FAILURES of them (the device changed its format) starts detection
    again. A fixed frame_length never unlocks."""

    LOCK_FRAMES = 3
    UNLOCK_AFTER_FAILURES = 10

    def __init__(self, frame_length: int = 0):
        if frame_length not in (0, *FRAME_LENGTHS):
            raise ValueError(f'frame_length must be 0 (auto), 58 or 63, not {frame_length}')
        self.frame_length = frame_length
        self.locked_length: int | None = frame_length or None
        self.buffer = bytearray()
        self.frames = 0
        self.checksum_failures = 0
        self.bytes_discarded = 0
        self.locks = 0  # how often detection settled on a length
        self._failures_in_a_row = 0
        self._after_frame = False  # the buffer starts where the last emitted frame ended

    def feed(self, data: bytes | bytearray) -> list[bytes]:
        """Complete, checksum-valid frames (bytes) found in the stream so far."""
        self.buffer += data
        found: list[bytes] = []
        while True:
            if self.locked_length is None and not self._detect():
                self._to_header()
                break
            if self._parse_locked(found):
                break
        if len(self.buffer) > MAX_BUFFER:
            self._discard(len(self.buffer) - MAX_BUFFER)
            self._after_frame = False
        return found

    def _valid(self, start: int, length: int) -> bool:
        end = start + length
        return (len(self.buffer) >= end
                and xor(memoryview(self.buffer)[start:end - 1]) == self.buffer[end - 1])

    def _chain(self, start: int, length: int) -> tuple[int, bool]:
        """(frames of this length from start, each checksum-valid and followed by a
        header; whether the chain may still grow with more bytes)."""
        count = 0
        while True:
            end = start + length
            if len(self.buffer) < end + len(HEADER):
                return count, True
            if not self._valid(start, length) or self.buffer[end:end + len(HEADER)] != HEADER:
                return count, False
            count += 1
            start = end

    def _detect(self) -> bool:
        """Lock onto a length if the buffer proves one; True once locked."""
        start = self.buffer.find(HEADER)
        while start >= 0:
            chains = {length: self._chain(start, length) for length in FRAME_LENGTHS}
            for length, (count, _) in chains.items():
                rivals = [chains[other] for other in FRAME_LENGTHS if other != length]
                if count >= self.LOCK_FRAMES and all(
                        rival < count and not growing for rival, growing in rivals):
                    self.locked_length = length
                    self.locks += 1
                    self._failures_in_a_row = 0
                    self._after_frame = False
                    return True
            if any(growing for _, growing in chains.values()):
                return False  # this start may still prove a length: wait for bytes
            start = self.buffer.find(HEADER, start + 1)
        return False

    def _to_header(self) -> bool:
        """Drop what cannot begin a frame (a partial header at the end stays); True if a
        header now starts the buffer."""
        start = self.buffer.find(HEADER)
        if start < 0:
            keep = next((k for k in (2, 1) if self.buffer.endswith(HEADER[:k])), 0)
            self._discard(len(self.buffer) - keep)
            return False
        self._discard(start)
        return True

    def _parse_locked(self, found: list[bytes]) -> bool:
        """Frames at the locked length into found; True when the buffer is used up,
        False when detection must start again."""
        buffer = self.buffer
        while True:
            discarded = self.bytes_discarded
            at_header = self._to_header()
            if self._after_frame and (at_header or self.bytes_discarded > discarded):
                # a header right after a frame confirms its length; other bytes do not
                if self.bytes_discarded > discarded:
                    self._fail()
                else:
                    self._failures_in_a_row = 0
                self._after_frame = False
            if self.locked_length is None:
                return False
            length = self.locked_length
            if not at_header or len(buffer) < length:
                return True
            if self._valid(0, length):
                found.append(bytes(buffer[:length]))
                self.frames += 1
                del buffer[:length]
                self._after_frame = True
            else:
                self.checksum_failures += 1
                self._fail()
                self._discard(1)

    def _fail(self) -> None:
        self._failures_in_a_row += 1
        if not self.frame_length and self._failures_in_a_row >= self.UNLOCK_AFTER_FAILURES:
            self.locked_length = None  # the device may have changed its format

    def _discard(self, count: int) -> None:
        if count > 0:
            del self.buffer[:count]
            self.bytes_discarded += count


@dataclass
class PolledFields:
    """The latest value of each rotating polled field; None until reported."""

    position_sigma_m: tuple[float, ...] | None = None
    velocity_sigma_m_s: tuple[float, ...] | None = None
    attitude_sigma_deg: tuple[float, ...] | None = None  # roll, pitch, yaw
    temperature_c: float | None = None
    solution: dict[str, int] | None = field(default=None)

    def update(self, frame: Ins550Frame) -> None:
        d1, d2, d3 = frame.poll_data
        sigma = tuple(math.exp(d / 100.0) for d in frame.poll_data)
        if frame.poll_type == POLL_POSITION_SIGMA:
            self.position_sigma_m = sigma
        elif frame.poll_type == POLL_VELOCITY_SIGMA:
            self.velocity_sigma_m_s = sigma
        elif frame.poll_type == POLL_ATTITUDE_SIGMA:
            self.attitude_sigma_deg = sigma
        elif frame.poll_type == POLL_TEMPERATURE:
            self.temperature_c = d1 * 200.0 / 32768
        elif frame.poll_type == POLL_SOLUTION:
            self.solution = {'position_type': d1, 'satellites': d2, 'heading_type': d3}


def status_flags(status: int) -> dict[str, bool]:
    return {name: bool(status >> bit & 1) for bit, name in enumerate(STATUS_BITS)}


def orientation_enu_flu(frame: Ins550Frame) -> np.ndarray:
    """Quaternion (x, y, z, w) of FLU in ENU from the INS's roll, pitch, heading (ZYX)."""
    return quaternion_from_euler(math.radians(frame.roll_deg), -math.radians(frame.pitch_deg),
                                 wrap_angle(math.pi / 2 - math.radians(frame.heading_deg)))


def _diagonal(stddev: Sequence[float]) -> tuple[float, ...]:
    """Row-major 3x3 covariance with the given standard deviations on the diagonal."""
    return (stddev[0] ** 2, 0.0, 0.0, 0.0, stddev[1] ** 2, 0.0, 0.0, 0.0, stddev[2] ** 2)


def to_imu_sample(frame: Ins550Frame, stamp_ns: int, polled: PolledFields,
                  orientation_stddev: float = 0.0, angular_velocity_stddev: float = 0.0,
                  linear_acceleration_stddev: float = 0.0) -> ImuSample:
    """REP-145 ImuSample (FLU, ENU, rad, rad/s, m/s^2). A stddev override > 0 wins; the
    orientation covariance otherwise comes from the INS's attitude sigma once reported;
    what is not reported gets covariance[0] = -1."""
    gx, gy, gz = (math.radians(v) for v in frame.gyro_deg_s)
    ax, ay, az = (v * STANDARD_GRAVITY for v in frame.accel_g)
    if orientation_stddev > 0:
        orientation_cov = _diagonal((orientation_stddev,) * 3)
    elif polled.attitude_sigma_deg is not None:
        orientation_cov = _diagonal(tuple(math.radians(s) for s in polled.attitude_sigma_deg))
    else:
        orientation_cov = NOT_REPORTED
    return ImuSample(
        stamp_ns=stamp_ns,
        orientation=tuple(orientation_enu_flu(frame)),
        angular_velocity=(gx, -gy, -gz),
        linear_acceleration=(ax, -ay, -az),
        orientation_covariance=orientation_cov,
        angular_velocity_covariance=(_diagonal((angular_velocity_stddev,) * 3)
                                     if angular_velocity_stddev > 0 else NOT_REPORTED),
        linear_acceleration_covariance=(_diagonal((linear_acceleration_stddev,) * 3)
                                        if linear_acceleration_stddev > 0 else NOT_REPORTED),
    )


class DeviceClock:
    """Maps the INS's 0.25 ms time of week to host time.

    A frame cannot arrive before it was sent: host receive time - device time is the clocks'
    offset plus that frame's transport delay, and its least value over the last
    window_frames frames is the offset plus the least delay. The mapping follows that
    minimum: at once for the first window after a start or reset(), when the first frames
    may be a backlog that the port held for up to seconds, then by at most max_slew_ns a
    frame, so that the stamps keep the device's even spacing and follow slow drift. A
    stalled host delivers frames late, never early, so a stall moves nothing. A device
    clock that goes back (reset, weekly wrap) or disagrees with the mapping by more than
    jump_ns starts again. Stamps never go backwards."""

    def __init__(self, window_frames: int = 250, max_slew_ns: int = 10_000,
                 jump_ns: int = 1_000_000_000):
        self.window_frames = window_frames
        self.max_slew_ns = max_slew_ns
        self.jump_ns = jump_ns
        self.offset_ns: int | None = None
        self.last_device_ns = 0
        self.last_stamp_ns: int | None = None
        self.resets = 0
        self._frames = 0  # since the last start
        # (frame, host - device) with rising offsets: the window's least is the first
        self._window: deque[tuple[int, int]] = deque()

    def reset(self) -> None:
        self.offset_ns = None  # the next stamp starts again

    def stamp(self, device_s: float, host_ns: int) -> int:
        device_ns = round(device_s * 1e9)
        raw = host_ns - device_ns
        if (self.offset_ns is None or device_ns <= self.last_device_ns
                or abs(raw - self.offset_ns) > self.jump_ns):
            if self.offset_ns is not None:
                self.resets += 1
            self._frames = 0
            self._window.clear()
        self._frames += 1
        while self._window and self._window[-1][1] >= raw:
            self._window.pop()
        self._window.append((self._frames, raw))
        if self._window[0][0] <= self._frames - self.window_frames:
            self._window.popleft()
        least = self._window[0][1]
        if self.offset_ns is None or self._frames <= self.window_frames:
            self.offset_ns = least
        else:
            self.offset_ns += max(-self.max_slew_ns, min(self.max_slew_ns, least - self.offset_ns))
        self.last_device_ns = device_ns
        return self.monotonic(device_ns + self.offset_ns)

    def monotonic(self, stamp_ns: int) -> int:
        if self.last_stamp_ns is not None and stamp_ns <= self.last_stamp_ns:
            stamp_ns = self.last_stamp_ns + 1
        self.last_stamp_ns = stamp_ns
        return stamp_ns
