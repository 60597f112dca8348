"""An INS550 on a pseudo-terminal: "BD DB 0B" frames at 250 Hz from an attitude, rate and
acceleration trajectory, with fault injection (corrupted frames, dropped bytes, garbage,
unplug/replug). The test double of imu_driver now, the plant's IMU in hardware-in-the-loop
later.

  python -m jethr2_sim.emulators.ins550 --link /tmp/ins550 [--corrupt 0.01] [--garbage 0.01]
"""
import math
import random
from dataclasses import dataclass

from jethr2_hw.ins550 import protocol
from jethr2_sim.emulators.pty_device import PtyDevice, device_parser, serve
from jethr2_sim.emulators.stream import StreamEmulator

POLL_CYCLE = (protocol.POLL_POSITION_SIGMA, protocol.POLL_VELOCITY_SIGMA,
              protocol.POLL_ATTITUDE_SIGMA, protocol.POLL_TEMPERATURE, protocol.POLL_SOLUTION)


@dataclass
class InsState:
    """What the INS measures at one instant, in its own frames (FRD body, NED world)."""

    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    heading_deg: float = 0.0
    gyro_deg_s: tuple = (0.0, 0.0, 0.0)
    accel_g: tuple = (0.0, 0.0, -1.0)  # at rest, level: gravity reads -1 g on down
    velocity_ned_m_s: tuple = (0.0, 0.0, 0.0)
    status: int = 0b1111


def at_rest(t):
    return InsState()


def polled_data(poll_type, temperature_c=35.0, attitude_sigma_deg=0.05):
    if poll_type == protocol.POLL_TEMPERATURE:
        return (round(temperature_c * 32768 / 200), 0, 0)
    if poll_type == protocol.POLL_SOLUTION:
        return (4, 14, 4)  # RTK-fixed-like position and heading, 14 satellites
    sigma = {protocol.POLL_POSITION_SIGMA: 0.02, protocol.POLL_VELOCITY_SIGMA: 0.01,
             protocol.POLL_ATTITUDE_SIGMA: attitude_sigma_deg}[poll_type]
    return (round(100 * math.log(sigma)),) * 3


class Ins550Emulator(StreamEmulator):
    """Writes frame k at k / rate_hz on the device. trajectory: t [s] -> InsState."""

    def __init__(self, device, trajectory=at_rest, rate_hz=250.0, frame_length=58, seed=0,
                 corrupt_fraction=0.0, garbage_fraction=0.0, drop_byte_fraction=0.0,
                 time_of_week_start_s=100.0, byte_order='little'):
        super().__init__(rate_hz)
        self.device = device
        self.trajectory = trajectory
        self.frame_length = frame_length
        self.byte_order = byte_order
        self.rng = random.Random(seed)
        self.corrupt_fraction = corrupt_fraction
        self.garbage_fraction = garbage_fraction
        self.drop_byte_fraction = drop_byte_fraction
        self.time_of_week_start_s = time_of_week_start_s
        self.garbage_bytes = 0
        # seconds since start for the frames' GPS time; None: frame k's schedule, k / rate_hz
        # (hardware in the loop sends frames as the physics makes them, on the wall clock)
        self.clock_s = None

    def frame(self, k):
        state = self.trajectory(k / self.rate_hz)
        poll = POLL_CYCLE[k % len(POLL_CYCLE)]
        return protocol.encode(protocol.Ins550Frame(
            roll_deg=state.roll_deg, pitch_deg=state.pitch_deg, heading_deg=state.heading_deg,
            gyro_deg_s=state.gyro_deg_s, accel_g=state.accel_g, latitude_deg=23.0463,
            longitude_deg=113.3923, altitude_m=12.0, velocity_ned_m_s=state.velocity_ned_m_s,
            status=state.status, poll_data=polled_data(poll),
            time_of_week_s=self.time_of_week_start_s + (
                k / self.rate_hz if self.clock_s is None else self.clock_s()), poll_type=poll,
            gps_week=2400, length=self.frame_length), self.byte_order)

    def emit(self):
        """Write the next frame (with any injected fault); returns its index."""
        k = self.index
        data = bytearray(self.frame(k))
        faulty = False
        if self.rng.random() < self.corrupt_fraction:
            # a bit flip after the header: the checksum must catch it
            data[self.rng.randrange(3, len(data) - 1)] ^= 1 << self.rng.randrange(8)
            faulty = True
        elif self.rng.random() < self.drop_byte_fraction:
            del data[self.rng.randrange(3, len(data))]
            faulty = True
        if self.rng.random() < self.garbage_fraction:
            # line noise, without the header's first byte so it never fakes a frame start
            garbage = bytes(self.rng.choice([b for b in range(256) if b != 0xBD])
                            for _ in range(self.rng.randrange(1, 40)))
            data = bytearray(garbage) + data
            self.garbage_bytes += len(garbage)
        written = self.device.write(bytes(data))
        if written == len(data) and not faulty:
            self.sent_valid.append(k)
        elif faulty and written == len(data):
            self.sent_corrupt.append(k)
        self.index += 1
        return k


def main(argv=None):
    parser = device_parser('INS550 emulator on a pseudo-terminal')
    parser.add_argument('--frame-length', type=int, choices=(58, 63), default=58)
    parser.add_argument('--corrupt', type=float, default=0.0, help='fraction of corrupt frames')
    parser.add_argument('--garbage', type=float, default=0.0, help='fraction with garbage before')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--byte-order', choices=tuple(protocol.BYTE_ORDERS), default='little')
    args = parser.parse_args(argv)
    device = PtyDevice(args.link)
    emulator = Ins550Emulator(device, frame_length=args.frame_length, seed=args.seed,
                              corrupt_fraction=args.corrupt, garbage_fraction=args.garbage,
                              byte_order=args.byte_order)
    serve(emulator.run, device.close, f'INS550 emulator at {args.link}',
          args.realtime_priority)


if __name__ == '__main__':
    main()
