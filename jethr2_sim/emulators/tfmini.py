"""A TFmini-S on a pseudo-terminal: 9-byte frames at 100 Hz from a distance trajectory,
with fault injection (corrupted frames, garbage with headers in it, unplug/replug). The
test double of range_driver.

  python -m jethr2_sim.emulators.tfmini --link /tmp/tfmini [--distance-cm 123] [--corrupt 0.01]
"""
import random

from jethr2_hw.tfmini import protocol
from jethr2_sim.emulators.pty_device import PtyDevice, device_parser, serve
from jethr2_sim.emulators.stream import StreamEmulator

TEMPERATURE_RAW = (35 + 256) * 8  # 35 deg C


def standing(t):
    """(distance code or cm, strength) of the pelvis above the floor, standing."""
    return 42, 2000


class TfminiEmulator(StreamEmulator):
    """Writes frame k at k / rate_hz. trajectory: t [s] -> (distance_cm, strength)."""

    def __init__(self, device, trajectory=standing, rate_hz=100.0, seed=0,
                 corrupt_fraction=0.0, garbage_fraction=0.0):
        super().__init__(rate_hz)
        self.device = device
        self.trajectory = trajectory
        self.rng = random.Random(seed)
        self.corrupt_fraction = corrupt_fraction
        self.garbage_fraction = garbage_fraction

    def frame(self, k):
        distance_cm, strength = self.trajectory(k / self.rate_hz)
        return protocol.encode(protocol.TfminiFrame(distance_cm, strength, TEMPERATURE_RAW))

    def emit(self):
        k = self.index
        data = bytearray(self.frame(k))
        faulty = self.rng.random() < self.corrupt_fraction
        if faulty:
            data[self.rng.randrange(2, len(data))] ^= 1 << self.rng.randrange(8)
        if self.rng.random() < self.garbage_fraction:
            # garbage that holds a header: the parser must resynchronise, not trust it
            data = bytearray(protocol.HEADER + bytes(self.rng.randrange(256) for _ in range(3))) + data
        written = self.device.write(bytes(data))
        if written == len(data):
            (self.sent_corrupt if faulty else self.sent_valid).append(  # (index, distance_cm)
                (k, protocol.decode(self.frame(k)).distance_cm))
        self.index += 1
        return k


def main(argv=None):
    parser = device_parser('TFmini-S emulator on a pseudo-terminal')
    parser.add_argument('--distance-cm', type=int, default=42, help='distance or code to send')
    parser.add_argument('--corrupt', type=float, default=0.0, help='fraction of corrupt frames')
    parser.add_argument('--garbage', type=float, default=0.0, help='fraction with garbage before')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    device = PtyDevice(args.link)
    emulator = TfminiEmulator(device, lambda t: (args.distance_cm, 2000), seed=args.seed,
                              corrupt_fraction=args.corrupt, garbage_fraction=args.garbage)
    serve(emulator.run, device.close, f'TFmini-S emulator at {args.link}',
          args.realtime_priority)


if __name__ == '__main__':
    main()
