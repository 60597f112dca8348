"""A device that streams frames at a fixed rate: the thread and schedule that the INS550
and TFmini-S emulators share. A subclass writes one frame per emit()."""
import threading
import time
from collections import deque

# what a test reads back of the frames written (intact or corrupted): the last this many,
# so that a plant serving a device for hours does not keep every frame's record
RECORD_FRAMES = 100_000


class StreamEmulator:
    def __init__(self, rate_hz):
        self.rate_hz = rate_hz
        self.index = 0  # the next frame's number
        self.sent_valid = deque(maxlen=RECORD_FRAMES)  # the frames written intact, oldest first
        self.sent_corrupt = deque(maxlen=RECORD_FRAMES)  # written with an injected fault
        self._stop = threading.Event()
        self._thread = None

    def emit(self):
        raise NotImplementedError

    def start(self, frames=None):
        self._thread = threading.Thread(target=self.run, args=(frames,), daemon=True)
        self._thread.start()

    def run(self, frames=None):
        """Emit at rate_hz on an absolute schedule until stop() or `frames` frames."""
        period = 1.0 / self.rate_hz
        next_time = time.monotonic()
        sent = 0
        while not self._stop.is_set() and (frames is None or sent < frames):
            self.emit()
            sent += 1
            next_time += period
            delay = next_time - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            # behind (this process stalled): catch up in a burst, as the bytes a real device
            # sent during a host stall arrive together; its clock never skips

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
