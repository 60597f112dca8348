"""The TFmini-S frame codec and parser against the reference layout
(docs/hardware/tfmini-s.md, from Benewake's manual),
written out here byte by byte, over every field's range."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jethr2_hw.tfmini import protocol
from jethr2_hw.tfmini.protocol import Reading, TfminiFrame

INT16 = st.integers(-2**15, 2**15 - 1)
UINT16 = st.integers(0, 2**16 - 1)
FRAMES = st.builds(TfminiFrame, INT16, UINT16, UINT16)


def reference_bytes(distance, strength, temperature):
    """The manual's table: 59 59, Dist_L Dist_H (int16), Strength_L/H, Temp_L/H, checksum."""
    d = distance & 0xFFFF
    body = [0x59, 0x59, d & 0xFF, d >> 8, strength & 0xFF, strength >> 8,
            temperature & 0xFF, temperature >> 8]
    return bytes([*body, sum(body) & 255])


@settings(max_examples=500, deadline=None)
@given(INT16, UINT16, UINT16)
def test_every_field_over_its_range_matches_the_reference_layout(distance, strength, temperature):
    raw = reference_bytes(distance, strength, temperature)
    assert protocol.encode(TfminiFrame(distance, strength, temperature)) == raw
    assert protocol.decode(raw) == TfminiFrame(distance, strength, temperature)
    assert protocol.FrameParser().feed(raw) == [raw]


def test_a_known_frame():
    # 1.23 m, strength 2 000, 35 deg C: (35 + 256) * 8 = 2 328 = 0x0918
    raw = bytes([0x59, 0x59, 0x7B, 0x00, 0xD0, 0x07, 0x18, 0x09, 0x25])  # 549 & 0xFF
    frame = protocol.decode(raw)
    assert (frame.distance_cm, frame.strength, frame.temperature_c) == (123, 2000, 35.0)
    assert protocol.checksum(raw[:8]) == raw[8]
    assert protocol.to_range(frame, 0.1, 12.0) == (1.23, Reading.OK)


@pytest.mark.parametrize('code, reading', [
    (-1, Reading.WEAK_SIGNAL), (-2, Reading.STRENGTH_SATURATED), (-4, Reading.AMBIENT_SATURATED),
    (-3, Reading.UNKNOWN_CODE), (-5, Reading.UNKNOWN_CODE), (-32768, Reading.UNKNOWN_CODE)])
def test_negative_distances_are_codes_published_as_nan(code, reading):
    distance, kind = protocol.to_range(TfminiFrame(code, 65535, 0), 0.1, 12.0)
    assert math.isnan(distance) and kind is reading


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**15 - 1), st.floats(0.0, 1.0), st.floats(1.0, 20.0))
def test_distances_follow_rep117_and_are_never_clamped(distance_cm, min_m, max_m):
    distance, kind = protocol.to_range(TfminiFrame(distance_cm, 1000, 0), min_m, max_m)
    metres = distance_cm / 100.0
    if metres < min_m:
        assert (distance, kind) == (-math.inf, Reading.TOO_CLOSE)
    elif metres > max_m:
        assert (distance, kind) == (math.inf, Reading.OUT_OF_RANGE)
    else:
        assert (distance, kind) == (metres, Reading.OK)


def test_the_range_edges_belong_to_the_range():
    assert protocol.to_range(TfminiFrame(10, 1000, 0), 0.1, 12.0) == (0.1, Reading.OK)
    assert protocol.to_range(TfminiFrame(1200, 1000, 0), 0.1, 12.0) == (12.0, Reading.OK)
    assert protocol.to_range(TfminiFrame(9, 1000, 0), 0.1, 12.0)[1] is Reading.TOO_CLOSE
    assert protocol.to_range(TfminiFrame(1201, 1000, 0), 0.1, 12.0)[1] is Reading.OUT_OF_RANGE


@settings(max_examples=200, deadline=None)
@given(st.lists(FRAMES, min_size=1, max_size=40), st.lists(st.integers(1, 20), min_size=1))
def test_a_clean_stream_in_any_chunks_yields_every_frame_in_order(frames, chunks):
    stream = b''.join(map(protocol.encode, frames))
    parser = protocol.FrameParser()
    out, position, k = [], 0, 0
    while position < len(stream):
        size = chunks[k % len(chunks)]
        out += parser.feed(stream[position:position + size])
        position, k = position + size, k + 1
    assert [protocol.decode(raw) for raw in out] == frames
    assert parser.frames == len(frames)
    assert parser.checksum_failures == 0 and parser.bytes_discarded == 0


def no_header_byte(frame):
    return 0x59 not in protocol.encode(frame)[2:]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(FRAMES.filter(no_header_byte), st.binary(max_size=12), st.booleans()),
                min_size=1, max_size=30))
def test_garbage_and_corrupt_frames_cost_no_intact_frame(items):
    """Garbage between frames and frames with a flipped bit: every intact frame comes out,
    in order, and nothing else. (Header bytes inside a broken frame are the next test's.)"""
    stream, intact = b'', []
    for frame, garbage, corrupt in items:
        raw = bytearray(protocol.encode(frame))
        if corrupt:
            # a flipped checksum that reads 0x59 would be a header byte: the next test's case
            raw[8] ^= 0x01 if raw[8] ^ 0x01 != 0x59 else 0x02
        else:
            intact.append(frame)
        stream += bytes(b for b in garbage if b != 0x59) + bytes(raw)
    parser = protocol.FrameParser()
    assert [protocol.decode(raw) for raw in parser.feed(stream)] == intact
    assert parser.frames == len(intact)
    assert parser.checksum_failures == len(items) - len(intact)


def test_a_header_inside_a_frame_does_not_lose_the_next_one():
    inner = protocol.encode(TfminiFrame(0x5959, 0x5959, 0x5959))  # headers in every field
    good = protocol.encode(TfminiFrame(150, 3000, 2328))
    broken = inner[:8] + bytes([inner[8] ^ 0xFF])
    parser = protocol.FrameParser()
    assert [protocol.decode(r) for r in parser.feed(broken + good)] == [protocol.decode(good)]
    assert parser.checksum_failures >= 1
    assert protocol.FrameParser().feed(inner) == [inner]


def test_a_stray_header_byte_right_before_a_frame():
    good = protocol.encode(TfminiFrame(150, 3000, 2328))
    parser = protocol.FrameParser()
    assert parser.feed(b'\x59' + good) == [good]  # 59 59 59 ... fails, one byte on: the frame
    assert (parser.checksum_failures, parser.bytes_discarded, parser.frames) == (1, 1, 1)


def test_a_split_header_is_kept_for_the_next_read():
    raw = protocol.encode(TfminiFrame(77, 500, 2328))
    parser = protocol.FrameParser()
    assert parser.feed(b'\x00\x01' + raw[:1]) == []
    assert parser.feed(raw[1:]) == [raw]
    assert parser.bytes_discarded == 2
