"""INS550 parser speed: frames/s through FrameParser alone, and with decoding and the
REP-145 conversion that imu_driver does per frame. The INS sends 250 frames/s.

Run: ./tasks bench ins550 (figures: bench/README.md)."""
import time

from jethr2_hw.ins550 import protocol
from jethr2_sim.emulators.ins550 import Ins550Emulator

FRAMES = 20000
CHUNK = 512  # bytes per read, as a USB-serial adapter hands them over


class _Sink:
    def write(self, data):
        return len(data)


def main():
    emulator = Ins550Emulator(_Sink())
    stream = b''.join(emulator.frame(k) for k in range(FRAMES))
    chunks = [stream[i:i + CHUNK] for i in range(0, len(stream), CHUNK)]
    parser = protocol.FrameParser()
    start = time.perf_counter()
    frames = [f for chunk in chunks for f in parser.feed(chunk)]
    parse_s = time.perf_counter() - start
    polled = protocol.PolledFields()
    start = time.perf_counter()
    for raw in frames:
        frame = protocol.decode(raw)
        polled.update(frame)
        protocol.to_imu_sample(frame, 0, polled)
    convert_s = time.perf_counter() - start
    assert len(frames) == FRAMES
    print(f'INS550 parser: {FRAMES / parse_s:.0f} frames/s; with decode and REP-145 '
          f'conversion: {FRAMES / (parse_s + convert_s):.0f} frames/s (the INS sends 250)')


if __name__ == '__main__':
    main()
