"""Device links held open by a thread of their own: the thread reads in blocking mode and
hands what it reads to a callback; when the device vanishes it says so and reopens it every
reconnect_period until it is back. A serial port (pyserial) and a CAN bus (python-can)
share that life; only how they open, read, write and close differs. No ROS here: the nodes
give the links their callbacks."""
import contextlib
import threading
from collections.abc import Callable, Iterable
from typing import Any

import can
import serial

from jethr2_hw.slcan import BufferedSlcanBus


class DeviceLink:
    """The reconnecting thread; subclasses say how to open, read, write and close."""

    errors: tuple[type[BaseException], ...] = (OSError,)  # what a vanished device raises

    def __init__(self, name: str, on_data: Callable[[Any], None],
                 on_state: Callable[[bool, str], None], reconnect_period_s: float,
                 read_timeout_s: float):
        self.name = name
        self.read_timeout_s = read_timeout_s  # a read returns at least this often
        self.on_data = on_data  # called from the link's thread with what _read returned
        self.on_state = on_state  # (connected: bool, message: str) -> None
        self.reconnect_period_s = reconnect_period_s
        self.connected = False
        self.reconnects = 0
        self.last_error = ''
        self._device: Any = None
        self._write_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.ident is not None:  # a link never started has no thread to end
            self._thread.join(timeout=5)
        self._close()

    @property
    def running(self) -> bool:
        return self._thread.is_alive() and not self._stop.is_set()

    def write(self, *items: Any) -> bool:
        """True if every item went out; False while the device is away or refused one."""
        with self._write_lock:
            if self._device is None:
                return False
            try:
                self._write_all(self._device, items)
                return True
            except self.errors as error:
                failure = error
        self._write_failed(failure)  # outside the lock: closing takes it again
        return False

    def _run(self) -> None:
        opened_before = False
        while not self._stop.is_set():
            try:
                device = self._open()
            except self.errors as error:
                self._report(False, f'cannot open {self.name}: {error}')
                self._stop.wait(self.reconnect_period_s)
                continue
            with self._write_lock:
                self._device = device
            if opened_before:
                self.reconnects += 1
            opened_before = True
            self._report(True, f'{self.name} open')
            self._read_until_lost(device)

    def _read_until_lost(self, device: Any) -> None:
        while not self._stop.is_set() and device is self._device:
            try:
                data = self._read(device)
            except self.errors as error:
                self._lost(error)
                self._stop.wait(self.reconnect_period_s)
                return
            if data:
                self.on_data(data)

    def _write_all(self, device: Any, items: Iterable[Any]) -> None:
        for item in items:
            self._write(device, item)

    def _write_failed(self, error: BaseException) -> None:
        self._lost(error)

    def _lost(self, error: BaseException) -> None:
        self._close()
        self._report(False, f'{self.name} lost: {error}')

    def _close(self) -> None:
        with self._write_lock:
            device, self._device = self._device, None
        if device is not None:
            with contextlib.suppress(*self.errors):
                self._shut(device)

    def _open(self) -> Any:
        raise NotImplementedError

    def _read(self, device: Any) -> Any:
        raise NotImplementedError

    def _write(self, device: Any, item: Any) -> None:
        raise NotImplementedError

    def _shut(self, device: Any) -> None:
        raise NotImplementedError

    def _report(self, connected: bool, message: str) -> None:
        changed = connected != self.connected or message != self.last_error
        self.connected = connected
        self.last_error = message
        if changed:
            self.on_state(connected, message)


class SerialLink(DeviceLink):
    """A serial port; on_data gets bytes."""

    HELD_ELSEWHERE = 'exclusively lock'  # pyserial's words when another process holds the port

    # TypeError: pyserial's read after a concurrent close
    errors = (serial.SerialException, OSError, TypeError)

    def __init__(self, port: str, baud: int, on_data: Callable[[bytes], None],
                 on_state: Callable[[bool, str], None], reconnect_period_s: float = 1.0,
                 read_timeout_s: float = 0.05):
        super().__init__(port, on_data, on_state, reconnect_period_s, read_timeout_s)
        self.port, self.baud = port, baud

    def _open(self) -> serial.Serial:
        # exclusive: the OS's lock on the port refuses a second process (a twin driver that
        # did not see this one in time), rather than leaving the two to share the bytes
        return serial.Serial(self.port, self.baud, timeout=self.read_timeout_s, exclusive=True)

    def _read(self, port: serial.Serial) -> bytes:
        return port.read(max(1, port.in_waiting))

    def _write(self, port: serial.Serial, data: bytes) -> None:
        port.write(data)

    def _shut(self, port: serial.Serial) -> None:
        port.close()


class CanLink(DeviceLink):
    """A python-can bus; on_data gets one can.Message. A refused send (bus off, a full
    transmit queue) and a line the adapter garbled (python-can's slcan parser raises
    ValueError) are counted, not taken for a lost adapter: reading tells that."""

    errors = (can.CanError, OSError, ValueError)

    def __init__(self, interface: str, channel: str, on_data: Callable[[can.Message], None],
                 on_state: Callable[[bool, str], None], reconnect_period_s: float = 1.0,
                 read_timeout_s: float = 0.05, **bus_options: Any):
        super().__init__(f'{interface}:{channel}', on_data, on_state, reconnect_period_s,
                         read_timeout_s)
        self.interface, self.channel, self.bus_options = interface, channel, bus_options
        self.send_failures = 0
        self.last_send_error = ''
        self.malformed_frames = 0

    def _open(self) -> can.BusABC:
        if self.interface == 'slcan':
            return BufferedSlcanBus(channel=self.channel, **self.bus_options)
        return can.Bus(interface=self.interface, channel=self.channel, **self.bus_options)

    def _read(self, bus: can.BusABC) -> can.Message | None:
        try:
            return bus.recv(self.read_timeout_s)
        except ValueError:
            self.malformed_frames += 1
            return None

    def _write(self, bus: can.BusABC, msg: can.Message) -> None:
        bus.send(msg)

    def _write_all(self, bus: can.BusABC, msgs: Iterable[can.Message]) -> None:
        if isinstance(bus, BufferedSlcanBus):
            bus.send_all(msgs)
        else:
            super()._write_all(bus, msgs)

    def _write_failed(self, error: BaseException) -> None:
        self.send_failures += 1
        self.last_send_error = f'{type(error).__name__} {error}'.strip()

    def _shut(self, bus: can.BusABC) -> None:
        bus.shutdown()
