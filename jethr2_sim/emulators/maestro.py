"""A Pololu Maestro on a pseudo-terminal: parses the compact and Pololu protocols' Set
Target, Set Multiple Targets, Get Position and Get Errors, keeps the error register, and exposes the pulse
width of every channel (for the tests now, for the plant's fans in hardware-in-the-loop
later). With a serial timeout set, as in the Maestro's own settings, a silent host sends
every channel to its home position (home 0: no pulses, the Maestro's default). A channel
in `inputs` is one set as an analog input: Get Position answers its voltage, read through a
callable (hardware in the loop: the plant's fan pack behind its divider).

  python -m jethr2_sim.emulators.maestro --link /tmp/maestro
"""
import threading
import time

from jethr2_hw.fans import maestro
from jethr2_sim.emulators.pty_device import PtyDevice, device_parser, serve

CHANNELS = 24


class MaestroEmulator:
    def __init__(self, device, device_number=maestro.DEFAULT_DEVICE, serial_timeout_s=0.0,
                 home_us=None):
        self.device = device
        self.device_number = device_number
        self.serial_timeout_s = serial_timeout_s  # 0: off, the Maestro's default
        # home position per channel from 0 [us]; channels beyond the list are left alone
        self.home_targets = [round(4 * p) for p in (home_us or [0] * CHANNELS)]
        self.errors = 0  # the error register, cleared by Get Errors
        self.targets = [0] * CHANNELS  # quarter-us; 0 = no pulses (as at power-up)
        self._last_command_s = time.monotonic()
        self._timed_out = False
        self.history = []  # (monotonic time, channel, pulse us)
        self.unknown_bytes = 0
        self.inputs = {}  # channel -> callable giving the volts on its pin
        self.lock = threading.Lock()
        self._buffer = bytearray()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self.run, daemon=True, name='maestro')

    def pulse_us(self, channel):
        """The pulse width a channel outputs, or None while it sends no pulses."""
        with self.lock:
            target = self.targets[channel]
        return target / 4 if target else None

    def pulses_since(self, start, channel):
        with self.lock:
            return [(t, p) for t, c, p in self.history if c == channel and t >= start]

    def feed(self, data):
        self._buffer += data
        while self._buffer:
            used = self._command()
            if used is None:
                return
            del self._buffer[:used]

    def _command(self):
        """Bytes used by the command at the buffer's start; None to wait for more."""
        data = self._buffer
        if data[0] == maestro.POLOLU_START:  # 0xAA, device, command & 0x7F, payload
            if len(data) < 3:
                return None
            used = self._compact(data[2] | 0x80, data[3:], data[1] == self.device_number)
            return None if used is None else 2 + used
        return self._compact(data[0], data[1:], True)

    def _compact(self, command, payload, mine):
        """Bytes used by command and its payload; None to wait for more. A command for
        another device number is consumed and ignored."""
        if command == maestro.SET_TARGET:
            if len(payload) < 3:
                return None
            if mine:
                self._set(payload[0], payload[1] | payload[2] << 7)
            return 4
        if command == maestro.SET_MULTIPLE_TARGETS:
            if len(payload) < 2 or len(payload) < 2 + 2 * payload[0]:
                return None
            for i in range(payload[0] if mine else 0):
                self._set(payload[1] + i, payload[2 + 2 * i] | payload[3 + 2 * i] << 7)
            return 3 + 2 * payload[0]
        if command == maestro.GET_ERRORS:
            if mine:
                with self.lock:
                    errors, self.errors = self.errors, 0
                    self._heard()
                self.device.write(bytes([errors & 0xFF, errors >> 8]))
            return 1
        if command == maestro.GET_POSITION:
            if not payload:
                return None
            if mine:
                self.device.write(self._position(payload[0]).to_bytes(2, 'little'))
            return 2
        self.unknown_bytes += 1
        with self.lock:
            self.errors |= 1 << maestro.ERROR_BITS.index('serial protocol error')
        return 1

    def _position(self, channel):
        """Get Position's answer: an input's 0-1023 for 0-5 V, else the channel's target."""
        with self.lock:
            self._heard()
            if channel in self.inputs:
                volts = min(5.0, max(0.0, self.inputs[channel]()))
                return round(volts / 5.0 * maestro.ANALOG_FULL_SCALE)
            return self.targets[channel] if channel < CHANNELS else 0

    def _heard(self):
        """A valid command: the serial timeout starts again. Under the lock."""
        self._last_command_s = time.monotonic()
        self._timed_out = False

    def _check_serial_timeout(self):
        now = time.monotonic()
        with self.lock:
            if (self.serial_timeout_s and not self._timed_out
                    and now - self._last_command_s > self.serial_timeout_s):
                self._timed_out = True
                self.errors |= maestro.SERIAL_TIMEOUT
                for channel, home in enumerate(self.home_targets):  # every error goes home
                    if self.targets[channel] != home:
                        self.targets[channel] = home
                        self.history.append((now, channel, home / 4))

    def _set(self, channel, target):
        if channel >= CHANNELS:
            return
        with self.lock:
            self.targets[channel] = target
            self.history.append((time.monotonic(), channel, target / 4))
            self._heard()

    def run(self):
        while not self._stop.is_set():
            if self.device.wait_readable(0.005):
                self.feed(self.device.read())
            self._check_serial_timeout()

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)


def main(argv=None):
    parser = device_parser('Pololu Maestro emulator on a pseudo-terminal')
    parser.add_argument('--serial-timeout', type=float, default=0.0,
                        help='seconds of host silence before every channel goes home (0: off)')
    parser.add_argument('--home-us', type=float, default=0.0,
                        help='home pulse of every channel [us] (0: no pulses)')
    args = parser.parse_args(argv)
    device = PtyDevice(args.link)
    emulator = MaestroEmulator(device, serial_timeout_s=args.serial_timeout,
                               home_us=[args.home_us] * CHANNELS)
    serve(emulator.run, device.close, f'Maestro emulator at {args.link}',
          args.realtime_priority)


if __name__ == '__main__':
    main()
