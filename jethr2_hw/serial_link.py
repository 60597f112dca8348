"""A serial port held open by a thread of its own: it reads in blocking mode, hands the
bytes to a callback, and when the device vanishes it says so and reopens the port every
reconnect_period until it is back. No ROS here; the nodes give it their callbacks."""
import threading

import serial


class SerialLink:
    def __init__(self, port, baud, on_data, on_state, reconnect_period_s=1.0,
                 read_timeout_s=0.05):
        self.port, self.baud = port, baud
        self.on_data = on_data  # bytes -> None, called from the link's thread
        self.on_state = on_state  # (connected: bool, message: str) -> None
        self.reconnect_period_s = reconnect_period_s
        self.read_timeout_s = read_timeout_s
        self.connected = False
        self.reconnects = 0
        self.last_error = ''
        self._serial = None
        self._write_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f'serial {port}', daemon=True)

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)
        self._close()

    def write(self, data):
        """True if the bytes went out; False while the device is away."""
        with self._write_lock:
            if self._serial is None:
                return False
            try:
                self._serial.write(data)
                return True
            except (serial.SerialException, OSError) as error:
                failure = error
        self._lost(failure)  # outside the lock: closing takes it again
        return False

    def _run(self):
        opened_before = False
        while not self._stop.is_set():
            try:
                with self._write_lock:
                    self._serial = serial.Serial(self.port, self.baud,
                                                 timeout=self.read_timeout_s)
            except (serial.SerialException, OSError) as error:
                self._report(False, f'cannot open {self.port}: {error}')
                self._stop.wait(self.reconnect_period_s)
                continue
            if opened_before:
                self.reconnects += 1
            opened_before = True
            self._report(True, f'{self.port} open')
            self._read_until_lost()

    def _read_until_lost(self):
        link = self._serial
        while not self._stop.is_set() and link is self._serial:
            try:
                data = link.read(max(1, link.in_waiting))
            except (serial.SerialException, OSError, TypeError) as error:
                # TypeError: pyserial's read after a concurrent close
                self._lost(error)
                self._stop.wait(self.reconnect_period_s)
                return
            if data:
                self.on_data(data)

    def _lost(self, error):
        self._close()
        self._report(False, f'{self.port} lost: {error}')

    def _close(self):
        with self._write_lock:
            link, self._serial = self._serial, None
        if link is not None:
            try:
                link.close()
            except (serial.SerialException, OSError):
                pass

    def _report(self, connected, message):
        changed = connected != self.connected or message != self.last_error
        self.connected = connected
        self.last_error = message
        if changed:
            self.on_state(connected, message)
