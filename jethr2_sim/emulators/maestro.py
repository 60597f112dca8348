"""A Pololu Maestro on a pseudo-terminal: parses the compact and Pololu protocols' Set
Target and Set Multiple Targets, and exposes the pulse width of every channel (for the
tests now, for the plant's fans in hardware-in-the-loop later).

  python -m jethr2_sim.emulators.maestro --link /tmp/maestro
"""
import argparse
import threading
import time

from jethr2_hw.fans import maestro
from jethr2_sim.emulators.pty_device import PtyDevice, serve

CHANNELS = 24


class MaestroEmulator:
    def __init__(self, device, device_number=maestro.DEFAULT_DEVICE):
        self.device = device
        self.device_number = device_number
        self.targets = [0] * CHANNELS  # quarter-us; 0 = no pulses (as at power-up)
        self.history = []  # (monotonic time, channel, pulse us)
        self.unknown_bytes = 0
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
        if data[0] == maestro.SET_TARGET:
            if len(data) < 4:
                return None
            self._set(data[1], data[2] | data[3] << 7)
            return 4
        if data[0] == maestro.POLOLU_START:
            if len(data) < 6:
                return None
            if data[1] == self.device_number and data[2] == maestro.SET_TARGET & 0x7F:
                self._set(data[3], data[4] | data[5] << 7)
            return 6
        if data[0] == maestro.SET_MULTIPLE_TARGETS:
            if len(data) < 3 or len(data) < 3 + 2 * data[1]:
                return None
            for i in range(data[1]):
                self._set(data[2] + i, data[3 + 2 * i] | data[4 + 2 * i] << 7)
            return 3 + 2 * data[1]
        self.unknown_bytes += 1
        return 1

    def _set(self, channel, target):
        if channel >= CHANNELS:
            return
        with self.lock:
            self.targets[channel] = target
            self.history.append((time.monotonic(), channel, target / 4))

    def run(self):
        while not self._stop.is_set():
            if self.device.wait_readable(0.01):
                self.feed(self.device.read())

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)


def main(argv=None):
    parser = argparse.ArgumentParser(description='Pololu Maestro emulator on a pseudo-terminal')
    parser.add_argument('--link', required=True)
    args = parser.parse_args(argv)
    device = PtyDevice(args.link)
    emulator = MaestroEmulator(device)
    serve(emulator.run, device.close, f'Maestro emulator at {args.link}')


if __name__ == '__main__':
    main()
