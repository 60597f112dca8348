"""INS550 codec: frame sync, checksums, scales, polled fields, the FRD/NED -> FLU/ENU
conversion (checked against rotation matrices built independently), the device clock,
and a fuzz test of the parser on arbitrary bytes."""
import functools
import math
import operator
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jethr2_hw.ins550 import protocol
from jethr2_msgs_py.contract import STANDARD_GRAVITY
from jethr2_msgs_py.rotations import rotation_matrix

ANGLE_Q = math.radians(protocol.ANGLE_SCALE)  # one LSB of the angles, in rad


def frame(**fields):
    base = dict(roll_deg=0.0, pitch_deg=0.0, heading_deg=0.0, gyro_deg_s=(0, 0, 0),
                accel_g=(0, 0, -1.0), latitude_deg=23.0, longitude_deg=113.0, altitude_m=10.0,
                velocity_ned_m_s=(0, 0, 0), status=15, poll_data=(0, 0, 0),
                time_of_week_s=100.0, poll_type=22)
    base.update(fields)
    return protocol.Ins550Frame(**base)


def parse_one(data, length=0):
    """The frame decoded from a short clean stream of it: detection needs several frames,
    each followed by a header, before it trusts a length."""
    parser = protocol.FrameParser(length)
    copies = protocol.FrameParser.LOCK_FRAMES + 1
    frames = parser.feed(data * copies)
    assert frames == [data] * copies
    return protocol.decode(frames[0])


def test_layout_offsets_and_scales_of_the_reference():
    raw = bytearray(58)
    raw[0:3] = protocol.HEADER
    struct.pack_into('<h', raw, 3, 8192)  # roll 90 deg
    struct.pack_into('<h', raw, 9, -16384)  # gyro x -150 deg/s
    struct.pack_into('<h', raw, 19, -2731)  # accel z about -1 g
    struct.pack_into('<i', raw, 21, 230463000)  # latitude 23.0463 deg
    struct.pack_into('<i', raw, 29, 12345)  # altitude 12.345 m
    struct.pack_into('<h', raw, 33, 3277)  # v north ~10 m/s
    raw[39] = 0b0101
    struct.pack_into('<hhh', raw, 46, 7, 8, 9)
    struct.pack_into('<I', raw, 52, 400000)  # 100 s in 0.25 ms
    raw[56] = 2
    raw[57] = protocol.xor(raw[:57])
    decoded = parse_one(bytes(raw))
    assert decoded.roll_deg == pytest.approx(90.0)
    assert decoded.gyro_deg_s[0] == pytest.approx(-150.0)
    assert decoded.accel_g[2] == pytest.approx(-1.0, abs=1e-3)
    assert decoded.latitude_deg == pytest.approx(23.0463)
    assert decoded.altitude_m == pytest.approx(12.345)
    assert decoded.velocity_ned_m_s[0] == pytest.approx(10.0, abs=0.01)
    assert protocol.status_flags(decoded.status) == {
        'position': True, 'velocity': False, 'attitude': True, 'heading': False}
    assert decoded.poll_data == (7, 8, 9) and decoded.poll_type == 2
    assert decoded.time_of_week_s == pytest.approx(100.0)


@pytest.mark.parametrize('length', [58, 63])
def test_both_frame_lengths_round_trip_fixed_and_detected(length):
    original = frame(roll_deg=12.3, heading_deg=-45.0, gps_week=2400, length=length)
    data = protocol.encode(original)
    assert len(data) == length and data[:3] == protocol.HEADER
    for fixed in (0, length):
        decoded = parse_one(data, fixed)
        assert decoded.length == length
        assert decoded.roll_deg == pytest.approx(12.3, abs=protocol.ANGLE_SCALE)
    assert parse_one(data).gps_week == (2400 if length == 63 else None)


def test_byte_order_is_a_choice_until_the_real_unit_settles_it():
    original = frame(roll_deg=12.3, heading_deg=-45.0, latitude_deg=23.0463, gps_week=2400,
                     length=63)
    big = protocol.encode(original, 'big')
    assert big[3:5] == struct.pack('>h', round(12.3 / protocol.ANGLE_SCALE))
    raw = protocol.FrameParser().feed(big * 4)[0]  # framing is order-free
    decoded = protocol.decode(raw, 'big')
    assert decoded.roll_deg == pytest.approx(12.3, abs=protocol.ANGLE_SCALE)
    assert decoded.latitude_deg == pytest.approx(23.0463) and decoded.gps_week == 2400
    assert protocol.decode(raw, 'little').roll_deg != pytest.approx(12.3, abs=1.0)


def rep103_expected(roll_deg, pitch_deg, heading_deg):
    """R_ENU<-FLU built from matrices: R_NED<-FRD = Rz(heading) Ry(pitch) Rx(roll)."""
    r, p, y = (math.radians(a) for a in (roll_deg, pitch_deg, heading_deg))
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    ned_to_enu = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])
    flu_to_frd = np.diag([1, -1, -1])
    return ned_to_enu @ (rz @ ry @ rx) @ flu_to_frd


ATTITUDES = [  # roll, pitch, heading (deg)
    (0, 0, 0), (0, 0, 90), (0, 0, 180), (0, 0, -90), (0, 80, 30), (0, -80, -120),
    (30, 0, 45), (-30, 10, 200), (15, -25, -170), (-5, 45, 90),
]


@pytest.mark.parametrize('roll, pitch, heading', ATTITUDES)
def test_conversion_table_to_rep103(roll, pitch, heading):
    gyro = (10.0, -20.0, 30.0)  # deg/s, FRD
    accel = (0.1, -0.2, -0.97)  # g, FRD
    f = parse_one(protocol.encode(frame(roll_deg=roll, pitch_deg=pitch, heading_deg=heading,
                                        gyro_deg_s=gyro, accel_g=accel)))
    sample = protocol.to_imu_sample(f, 0, protocol.PolledFields())
    got = rotation_matrix(sample.orientation)
    assert np.abs(got - rep103_expected(roll, pitch, heading)).max() < 3 * ANGLE_Q
    w_tol = math.radians(protocol.GYRO_SCALE)
    assert sample.angular_velocity == pytest.approx(
        [math.radians(10), math.radians(20), math.radians(-30)], abs=w_tol)
    a_tol = protocol.ACCEL_SCALE * STANDARD_GRAVITY
    assert sample.linear_acceleration == pytest.approx(
        [0.1 * STANDARD_GRAVITY, 0.2 * STANDARD_GRAVITY, 0.97 * STANDARD_GRAVITY], abs=a_tol)


def test_level_at_rest_and_heading_east():
    f = parse_one(protocol.encode(frame(heading_deg=90.0)))
    sample = protocol.to_imu_sample(f, 0, protocol.PolledFields())
    assert sample.linear_acceleration[2] == pytest.approx(9.81, abs=0.01)  # +g up, REP-145
    _x, _y, z, w = sample.orientation
    assert 2 * math.atan2(z, w) == pytest.approx(0.0, abs=ANGLE_Q)  # east is ENU yaw 0
    north = protocol.to_imu_sample(parse_one(protocol.encode(frame(heading_deg=0.0))), 0,
                                   protocol.PolledFields())
    assert rotation_matrix(north.orientation) @ [1, 0, 0] == pytest.approx([0, 1, 0], abs=1e-3)


def test_covariances_from_sigma_overrides_or_not_reported():
    polled = protocol.PolledFields()
    f = parse_one(protocol.encode(frame()))
    sample = protocol.to_imu_sample(f, 0, polled)
    for cov in (sample.orientation_covariance, sample.angular_velocity_covariance,
                sample.linear_acceleration_covariance):
        assert cov[0] == -1.0
    polled.update(frame(poll_type=protocol.POLL_ATTITUDE_SIGMA,
                        poll_data=(round(100 * math.log(0.5)),) * 3))
    assert polled.attitude_sigma_deg == pytest.approx((0.5,) * 3, rel=0.01)
    sample = protocol.to_imu_sample(f, 0, polled, angular_velocity_stddev=0.01)
    assert sample.orientation_covariance[0] == pytest.approx(math.radians(0.5) ** 2, rel=0.02)
    assert sample.angular_velocity_covariance[4] == pytest.approx(1e-4)
    assert sample.linear_acceleration_covariance[0] == -1.0


def test_polled_temperature_and_solution():
    polled = protocol.PolledFields()
    polled.update(frame(poll_type=protocol.POLL_TEMPERATURE, poll_data=(round(35 * 32768 / 200), 0, 0)))
    polled.update(frame(poll_type=protocol.POLL_SOLUTION, poll_data=(4, 14, 4)))
    assert polled.temperature_c == pytest.approx(35.0, abs=0.01)
    assert polled.solution == {'position_type': 4, 'satellites': 14, 'heading_type': 4}


def test_parser_resyncs_after_corruption_and_keeps_partial_headers():
    good = [protocol.encode(frame(time_of_week_s=100 + k * 0.004)) for k in range(4)]
    bad = bytearray(good[1])
    bad[20] ^= 0x10
    stream = b'\x00\xbd\x11' + good[0] + bytes(bad) + good[2] + good[3] + b'\xbd\xdb'
    parser = protocol.FrameParser(58)
    out = []
    for i in range(0, len(stream), 5):
        out += parser.feed(stream[i:i + 5])
    assert [protocol.decode(f).time_of_week_s for f in out] == pytest.approx([100, 100.008, 100.012])
    assert parser.checksum_failures == 1
    assert parser.bytes_discarded == 3 + 58
    assert bytes(parser.buffer) == b'\xbd\xdb'


def test_parser_buffer_is_capped():
    parser = protocol.FrameParser()
    parser.feed(protocol.HEADER + bytes(100))
    parser.feed(b'\x01' * 10000)
    assert len(parser.buffer) <= protocol.MAX_BUFFER


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=300), max_size=20), st.sampled_from([0, 58, 63]))
def test_fuzz_parser_never_raises_and_only_yields_valid_frames(chunks, length):
    parser = protocol.FrameParser(length)
    fed = framed = 0
    for chunk in chunks:
        fed += len(chunk)
        for f in parser.feed(chunk):
            assert f[:3] == protocol.HEADER and len(f) in protocol.FRAME_LENGTHS
            assert protocol.xor(f[:-1]) == f[-1]
            protocol.decode(f)
            framed += len(f)
    # every byte is in a frame, counted as discarded, or still buffered
    assert framed + parser.bytes_discarded + len(parser.buffer) == fed
    assert len(parser.buffer) <= protocol.MAX_BUFFER


@settings(max_examples=100, deadline=None)
@given(st.lists(st.sampled_from(['good', 'flip', 'garbage', 'drop']), min_size=1, max_size=30))
def test_fuzz_every_intact_frame_comes_out(events):
    stream, expected = b'', []
    for k, event in enumerate(events):
        data = bytearray(protocol.encode(frame(time_of_week_s=100 + k * 0.004)))
        if event == 'flip':
            data[30] ^= 0x04
        elif event == 'drop':
            del data[40]
        elif event == 'garbage':
            stream += bytes(range(1, 30))
        if event in ('good', 'garbage'):
            expected.append(100 + k * 0.004)
        stream += bytes(data)
    parser = protocol.FrameParser(58)
    out = parser.feed(stream + protocol.HEADER)
    assert [protocol.decode(f).time_of_week_s for f in out] == pytest.approx(expected)


def test_device_clock_keeps_device_spacing_under_host_jitter():
    clock = protocol.DeviceClock()
    rng = np.random.default_rng(0)
    stamps = [clock.stamp(100 + k * 0.004, 5_000_000_000 + k * 4_000_000
                          + int(rng.exponential(2e6))) for k in range(5000)]
    spacing = np.diff(stamps) * 1e-6
    assert np.abs(spacing[100:] - 4.0).max() < 0.1  # ms
    assert (np.diff(stamps) > 0).all()


def test_device_clock_resets_on_jumps_and_never_goes_back():
    clock = protocol.DeviceClock()
    a = clock.stamp(100.0, 10_000_000_000)
    b = clock.stamp(100.004, 10_004_000_000)
    c = clock.stamp(5.0, 10_008_000_000)  # the INS restarted its clock
    assert clock.resets == 1 and a < b < c
    d = clock.stamp(5.004, 9_000_000_000)  # host time stepped back: still monotonic
    assert d > c


# -- the whole value range of every field, both lengths, both byte orders ----------------
# The layout of docs/hardware/ins550.md, written out here on its own so that the
# codec is checked against the table, not against itself.
REFERENCE_LAYOUT = '3s9h3i3hB6s3hIB'  # header .. poll type (bytes 0..56)
I16 = st.integers(-2**15, 2**15 - 1)
I32 = st.integers(-2**31, 2**31 - 1)
U8 = st.integers(0, 255)
U32 = st.integers(0, 2**32 - 1)
RAW_FIELDS = st.fixed_dictionaries({
    'attitude': st.tuples(I16, I16, I16), 'gyro': st.tuples(I16, I16, I16),
    'accel': st.tuples(I16, I16, I16), 'position': st.tuples(I32, I32, I32),
    'velocity': st.tuples(I16, I16, I16), 'status': U8, 'poll_data': st.tuples(I16, I16, I16),
    'time_of_week': U32, 'poll_type': U8, 'gps_week': U32})


def reference_xor(data):
    return functools.reduce(operator.xor, data, 0)


def raw_frame(fields, length, byte_order):
    order = protocol.BYTE_ORDERS[byte_order]
    body = struct.pack(order + REFERENCE_LAYOUT, protocol.HEADER, *fields['attitude'],
                       *fields['gyro'], *fields['accel'], *fields['position'],
                       *fields['velocity'], fields['status'], bytes(6), *fields['poll_data'],
                       fields['time_of_week'], fields['poll_type'])
    data = body + bytes([reference_xor(body)])
    if length == 63:
        data += struct.pack(order + 'I', fields['gps_week'])
        data += bytes([reference_xor(data)])
    return data


def check_decoded(decoded, fields, length):
    """Every field at its reference scale and signedness."""
    roll, pitch, heading = fields['attitude']
    assert (decoded.roll_deg, decoded.pitch_deg, decoded.heading_deg) == pytest.approx(
        (roll * 360 / 32768, pitch * 360 / 32768, heading * 360 / 32768))
    assert decoded.gyro_deg_s == pytest.approx([v * 300 / 32768 for v in fields['gyro']])
    assert decoded.accel_g == pytest.approx([v * 12 / 32768 for v in fields['accel']])
    latitude, longitude, altitude = fields['position']
    assert (decoded.latitude_deg, decoded.longitude_deg, decoded.altitude_m) == pytest.approx(
        (latitude * 1e-7, longitude * 1e-7, altitude * 1e-3))
    assert decoded.velocity_ned_m_s == pytest.approx(
        [v * 100 / 32768 for v in fields['velocity']])
    assert decoded.status == fields['status'] and decoded.poll_type == fields['poll_type']
    assert decoded.poll_data == fields['poll_data']
    assert decoded.time_of_week_s == pytest.approx(fields['time_of_week'] * 0.25e-3)
    assert decoded.gps_week == (fields['gps_week'] if length == 63 else None)
    assert decoded.length == length


@settings(max_examples=100, deadline=None)
@given(st.lists(RAW_FIELDS, min_size=protocol.FrameParser.LOCK_FRAMES + 1, max_size=12),
       st.sampled_from(protocol.FRAME_LENGTHS), st.sampled_from(tuple(protocol.BYTE_ORDERS)),
       st.sampled_from(['auto', 'fixed']), st.integers(1, 70))
def test_a_clean_stream_yields_every_frame_in_order_at_its_length(
        frames, length, byte_order, mode, chunk):
    stream = [raw_frame(fields, length, byte_order) for fields in frames]
    data = b''.join(stream)
    parser = protocol.FrameParser(0 if mode == 'auto' else length)
    out = []
    for i in range(0, len(data), chunk):  # as the serial port hands it over
        out += parser.feed(data[i:i + chunk])
    assert out == stream
    assert parser.locked_length == length and parser.checksum_failures == 0
    for raw, fields in zip(out, frames):
        decoded = protocol.decode(raw, byte_order)
        check_decoded(decoded, fields, length)
        # the emulator's side: it encodes every value the device can send, back to the byte
        assert protocol.encode(decoded, byte_order) == raw


GARBAGE = st.binary(min_size=1, max_size=40).filter(lambda g: protocol.HEADER not in g)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(RAW_FIELDS, st.one_of(st.none(), GARBAGE)), min_size=1, max_size=20),
       st.sampled_from(protocol.FRAME_LENGTHS), st.sampled_from(tuple(protocol.BYTE_ORDERS)),
       st.sampled_from(['auto', 'fixed']))
def test_a_stream_with_garbage_yields_every_intact_frame(events, length, byte_order, mode):
    """Line noise before any frame (never a whole header: that would be a frame start).
    Detection needs a clean run somewhere: the stream ends with one."""
    intact, data = [], b''
    clean_run = [(events[k % len(events)][0], None)
                 for k in range(protocol.FrameParser.LOCK_FRAMES + 1)]
    for fields, garbage in events + clean_run:
        frame_bytes = raw_frame(fields, length, byte_order)
        data += (garbage or b'') + frame_bytes
        intact.append(frame_bytes)
    parser = protocol.FrameParser(0 if mode == 'auto' else length)
    out = parser.feed(data)
    remaining = iter(out)  # every intact frame, in order; anything else only if valid
    assert all(any(got == want for got in remaining) for want in intact), 'a frame was lost'
    assert all(len(f) == length and protocol.xor(f[:-1]) == f[-1] for f in out)


def test_level_attitudes_whose_long_checksum_matches_by_chance_lose_no_frame():
    """In a stream of 58-byte frames, bytes 0..61 XOR to header ^ roll low byte (a whole
    58-byte frame XORs to 0), and byte 62 is the roll high byte: at 256 roll values the
    63-byte checksum matches every frame. Detection must still choose 58."""
    chance = [lo | (lo ^ 0xBD ^ 0xDB ^ 0x0B) << 8 for lo in range(256)]
    for raw_roll in chance:
        roll_deg = struct.unpack('<h', struct.pack('<H', raw_roll))[0] * protocol.ANGLE_SCALE
        stream = [protocol.encode(frame(roll_deg=roll_deg, time_of_week_s=100 + k * 0.004))
                  for k in range(20)]
        assert protocol.xor(b''.join(stream)[:62]) == b''.join(stream)[62]  # the trap is set
        parser = protocol.FrameParser()
        assert parser.feed(b''.join(stream)) == stream, f'roll {roll_deg:.3f} deg'


def test_signed_altitude_below_the_datum():
    decoded = parse_one(protocol.encode(frame(altitude_m=-12.5)))
    assert decoded.altitude_m == pytest.approx(-12.5)


def test_a_device_that_changes_its_format_is_detected_again():
    short = [protocol.encode(frame(time_of_week_s=100 + k * 0.004)) for k in range(20)]
    long = [protocol.encode(frame(time_of_week_s=200 + k * 0.004, gps_week=2400, length=63))
            for k in range(40)]
    parser = protocol.FrameParser()
    assert parser.feed(b''.join(short)) == short and parser.locked_length == 58
    out = parser.feed(b''.join(long))
    assert parser.locked_length == 63 and parser.locks == 2
    assert out[-20:] == long[-20:]


# -- every rule pinned down: clamps, wraps, lock and unlock at their counts, exact clocks ---
def level_frames(count, length=58, **fields):
    return [protocol.encode(frame(time_of_week_s=100 + k * 0.004, gps_week=2400, length=length,
                                  **fields)) for k in range(count)]


def test_the_checksum_is_a_plain_xor():
    assert protocol.xor(b'') == 0 and protocol.xor(b'\x01\x02\x04') == 7
    assert protocol.xor(protocol.HEADER) == 0xBD ^ 0xDB ^ 0x0B


def test_encode_clamps_and_wraps_to_what_the_fields_hold():
    def raw(**fields):
        return struct.unpack_from('<3x9h3i', protocol.encode(frame(**fields)))
    assert raw(gyro_deg_s=(1e6, -1e6, 0))[3:5] == (32767, -32768)
    assert raw(latitude_deg=300.0, longitude_deg=-300.0)[9:11] == (2**31 - 1, -2**31)
    assert raw(altitude_m=1e7)[11] == 2**31 - 1 and raw(altitude_m=-1e7)[11] == -2**31
    lsb = protocol.ANGLE_SCALE
    for angle, expected in ((360.0, 0), (-360.0, -32768), (360.5, round(0.5 / lsb)),
                            (-360.5, round(-0.5 / lsb)), (365.0, round(5.0 / lsb)),
                            (359.99, 32767), (-725.0, round(-5.0 / lsb))):
        assert raw(roll_deg=angle)[0] == expected, angle
    week_s = 2**32 * protocol.TIME_SCALE_S
    decoded = protocol.decode(protocol.encode(frame(time_of_week_s=week_s + 1.0)))
    assert decoded.time_of_week_s == pytest.approx(1.0)


def test_a_fixed_length_parser_takes_one_frame_at_once():
    with pytest.raises(ValueError) as error:
        protocol.FrameParser(60)
    assert str(error.value) == 'frame_length must be 0 (auto), 58 or 63, not 60'
    parser = protocol.FrameParser(58)
    assert parser.frame_length == 58 and parser.locked_length == 58
    one = level_frames(1)[0]
    assert parser.feed(one) == [one] and parser.frames == 1
    assert parser.feed(one + one) == [one, one] and parser.frames == 3


def test_detection_needs_exactly_lock_frames_confirmed():
    frames = level_frames(5)
    parser = protocol.FrameParser()
    assert parser.feed(b''.join(frames[:2]) + protocol.HEADER) == []  # two confirmed: not yet
    assert parser.locked_length is None and parser.locks == 0
    out = parser.feed(frames[2][3:])  # the third frame, whose header came already
    assert out == [] and parser.locked_length is None  # its own header is still to come
    out = parser.feed(protocol.HEADER)
    assert out == frames[:3] and parser.locked_length == 58 and parser.locks == 1
    assert parser.feed(frames[3][3:]) == [frames[3]]  # locked: no wait for the next header


def test_unlock_after_exactly_ten_failures():
    good = level_frames(4)
    parser = protocol.FrameParser()
    parser.feed(b''.join(good))
    bad = bytearray(good[0])
    bad[30] ^= 0xFF
    parser.feed(bytes(bad) * 9)
    assert parser.locked_length == 58 and parser.checksum_failures == 9
    parser.feed(bytes(bad))
    assert parser.locked_length is None and parser.checksum_failures == 10
    relocked = protocol.FrameParser()
    relocked.feed(b''.join(good))
    for frame_bytes in level_frames(9):  # each followed by noise, not by a header
        relocked.feed(frame_bytes + b'\x01\x02')
    assert relocked.locked_length == 58
    relocked.feed(level_frames(1)[0] + b'\x01\x02')
    assert relocked.locked_length is None


def test_noise_is_counted_to_the_byte():
    parser = protocol.FrameParser()
    parser.feed(b'\x01\x02\x03')
    assert parser.bytes_discarded == 3 and bytes(parser.buffer) == b''
    parser.feed(b'\x04\xbd')
    assert parser.bytes_discarded == 4 and bytes(parser.buffer) == b'\xbd'
    locked = protocol.FrameParser(58)
    bad = bytearray(level_frames(1)[0])
    bad[20] ^= 1
    assert locked.feed(bytes(bad) + level_frames(1)[0]) == level_frames(1)
    assert locked.checksum_failures == 1 and locked.bytes_discarded == 58


def test_the_buffer_is_capped_to_exactly_max_buffer():
    parser = protocol.FrameParser()
    parser.feed(protocol.HEADER + bytes(protocol.MAX_BUFFER + 100))
    assert len(parser.buffer) == protocol.MAX_BUFFER
    assert parser.bytes_discarded == 103


def test_polled_fields_each_in_its_place():
    polled = protocol.PolledFields()
    for poll_type, data in ((0, (0, 100, 200)), (1, (-100, 0, 100)), (2, (10, 20, 30))):
        polled.update(frame(poll_type=poll_type, poll_data=data))
    assert polled.position_sigma_m == pytest.approx((1.0, math.e, math.e ** 2))
    assert polled.velocity_sigma_m_s == pytest.approx((1 / math.e, 1.0, math.e))
    assert polled.attitude_sigma_deg == pytest.approx(tuple(math.exp(d / 100) for d in (10, 20, 30)))
    polled.update(frame(poll_type=22, poll_data=(32767, 0, 0)))
    assert polled.temperature_c == 32767 * 200.0 / 32768
    polled.update(frame(poll_type=99, poll_data=(1, 2, 3)))  # unknown: no field changes
    assert polled.solution is None


def test_covariances_exactly():
    f = parse_one(protocol.encode(frame()))
    polled = protocol.PolledFields()
    polled.update(frame(poll_type=2, poll_data=(0, 100, 200)))
    sample = protocol.to_imu_sample(f, 123, polled, 0.0, 0.5, 0.25)
    assert sample.stamp_ns == 123
    r = [math.radians(s) for s in (1.0, math.e, math.e ** 2)]
    assert sample.orientation_covariance == pytest.approx(
        (r[0] ** 2, 0, 0, 0, r[1] ** 2, 0, 0, 0, r[2] ** 2))
    assert sample.angular_velocity_covariance == (0.25, 0, 0, 0, 0.25, 0, 0, 0, 0.25)
    assert sample.linear_acceleration_covariance == (0.0625, 0, 0, 0, 0.0625, 0, 0, 0, 0.0625)
    small = protocol.to_imu_sample(f, 0, protocol.PolledFields(), 0.5)
    assert small.orientation_covariance == (0.25, 0, 0, 0, 0.25, 0, 0, 0, 0.25)


def test_device_clock_exact_values():
    clock = protocol.DeviceClock(window_frames=3, max_slew_ns=1000, jump_ns=10_000)

    def stamp(k, delay_ns):
        """Frame k, 1 ms apart, arriving delay_ns after the 4 s the clocks are apart."""
        return clock.stamp(1.0 + k * 0.001, 5_000_000_000 + k * 1_000_000 + delay_ns) \
            - (5_000_000_000 + k * 1_000_000)

    # the first window follows the least delay at once: 300, then 100 ns
    assert [stamp(0, 300), stamp(1, 100), stamp(2, 200)] == [300, 100, 100]
    # after it, by at most the slew a frame, towards the least of the last three
    assert stamp(3, -3_000) == -900
    assert [stamp(4, 5_000), stamp(5, 5_000)] == [-1_900, -2_900]
    assert stamp(6, 5_000) == -1_900  # the early frame left the window: the least is 5000
    assert clock.offset_ns == 4_000_000_000 - 1_900 and clock.resets == 0
    # a host 10 us off the mapping is not yet a jump; one more ns is
    stamp(7, -1_900 + 10_000)
    assert clock.resets == 0 and clock.offset_ns == 4_000_000_000 - 900
    stamp(8, -900 + 10_001)
    assert clock.resets == 1 and clock.offset_ns == 4_000_000_000 - 900 + 10_001
    clock.reset()
    assert clock.offset_ns is None  # the next stamp starts again
    assert clock.stamp(0.5, 6_000_000_000) == 6_000_000_000 and clock.resets == 1
    assert clock.stamp(0.5, 6_000_000_100) == 6_000_000_100 and clock.resets == 2  # repeated
    assert clock.monotonic(6_000_000_050) == 6_000_000_101
    assert clock.monotonic(6_000_000_102) == 6_000_000_102


def test_device_clock_defaults_and_equal_stamps():
    clock = protocol.DeviceClock()  # the driver's: a 250-frame window, slew 10 us, jump 1 s
    clock.stamp(1.0, 5_000_000_000)
    for k in range(1, 250):
        clock.stamp(1.0 + k * 0.004, 5_000_000_000 + k * 4_000_000 + 100_000)  # 100 us late
    assert clock.offset_ns == 4_000_000_000  # the least delay of the first window
    clock.stamp(1.0 + 250 * 0.004, 5_000_000_000 + 250 * 4_000_000 + 100_000)
    assert clock.offset_ns == 4_000_010_000  # the early frame left: slewed 10 us up
    clock.stamp(2.004, 2_004_000_000 + clock.offset_ns + 1_000_000_000)  # 1 s off: not a jump
    assert clock.resets == 0
    clock.stamp(2.008, 2_008_000_000 + clock.offset_ns + 1_000_000_001)  # beyond 1 s: a jump
    assert clock.resets == 1
    last = clock.last_stamp_ns
    assert clock.monotonic(last) == last + 1  # an equal stamp is moved on too


def _frames(count, start_host_ns=7_000_000_000, period_ns=4_000_000):
    """(device time s, host send time ns) of a stream that starts at device time 100 s."""
    return [(100 + k * period_ns * 1e-9, start_host_ns + k * period_ns) for k in range(count)]


def test_device_clock_takes_a_backlog_at_start_for_what_it_is():
    """The port held 0.4 s of frames before the driver opened it: they come in one read.
    From the end of the backlog on the stamps sit at the frames' send times plus the least
    delay (0.2 ms) and the least jitter seen so far, not 0.4 s late; after the first window,
    within 20 us."""
    clock = protocol.DeviceClock()
    rng = np.random.default_rng(1)
    frames = _frames(2000)
    backlog = 100
    read_at = frames[backlog][1] + 200_000
    errors = []
    for k, (device_s, sent_ns) in enumerate(frames):
        arrived = read_at if k < backlog else sent_ns + 200_000 + int(rng.exponential(1e6))
        errors.append(clock.stamp(device_s, arrived) - sent_ns)
    errors = np.array(errors) - 200_000  # ns
    assert np.abs(errors[backlog + 10:]).max() < 1_000_000
    assert np.abs(errors[clock.window_frames:]).max() < 20_000
    assert (np.diff([clock.stamp(*f) for f in _frames(3, read_at + 10**9)]) > 0).all()


def test_device_clock_a_stalled_host_moves_no_stamp():
    """A reader kept off the CPU for 300 ms gets the frames of that time in one burst: their
    stamps keep the device's spacing."""
    clock = protocol.DeviceClock()
    stamps = []
    for k, (device_s, sent_ns) in enumerate(_frames(1500)):
        arrived = sent_ns + 500_000
        if 1000 <= k < 1075:
            arrived = _frames(1075)[-1][1] + 500_000
        stamps.append(clock.stamp(device_s, arrived))
    assert np.abs(np.diff(stamps) - 4_000_000).max() < 20_000


def test_device_clock_follows_a_drifting_device_clock():
    """A device clock 100 ppm slow against the host's: the mapping follows it within a
    slew step's worth of its drift a frame."""
    clock = protocol.DeviceClock()
    errors = []
    for k, (_, sent_ns) in enumerate(_frames(15_000)):  # 60 s
        device_s = 100 + k * 0.004 * (1 - 100e-6)
        errors.append(clock.stamp(device_s, sent_ns + 300_000) - sent_ns)
    assert np.abs(np.array(errors[300:]) - 300_000).max() < 500_000  # ns
