"""A serial device's end of a pseudo-terminal, reachable at a stable path.

The host opens `link` (a symlink to the pty's slave, as udev gives /dev/ttyUSB0), so the
device can be unplugged (the host then reads EIO) and plugged again under the same name.
Writes never block: like a UART without flow control, bytes the host does not read in
time are dropped and counted. Reads and writes may race an unplug from another thread: they
then act as if the device were already gone.
"""
import argparse
import errno
import os
import select
import signal
import sys
import time
import tty
from pathlib import Path

from jethr2_msgs_py.scheduling import priority_argument, set_realtime_priority

# nothing to read or no room (EAGAIN), the host side closed (EIO), unplugged meanwhile (EBADF)
GONE = (errno.EAGAIN, errno.EIO, errno.EBADF)


class PtyDevice:
    def __init__(self, link):
        self.link = Path(link)
        self.master = None
        self._slave = None
        self.bytes_dropped = 0
        self.plug()

    @property
    def plugged(self):
        return self.master is not None

    def plug(self):
        if self.plugged:
            return
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline: bytes pass as they are
        os.set_blocking(master, False)
        temporary = self.link.with_name(self.link.name + '.new')
        temporary.unlink(missing_ok=True)
        temporary.symlink_to(os.ttyname(slave))
        temporary.replace(self.link)
        # the device keeps the slave open too, so the pty lives while the host reconnects
        self.master, self._slave = master, slave

    def unplug(self):
        if not self.plugged:
            return
        self.link.unlink(missing_ok=True)
        for fd in (self.master, self._slave):
            os.close(fd)
        self.master = self._slave = None

    def write(self, data):
        """Bytes that do not fit the pty now are dropped and counted; returns how many went."""
        written = self.write_some(data)
        self.bytes_dropped += len(data) - written
        return written

    def write_some(self, data):
        """As many bytes as fit the pty now (0 while unplugged); the caller keeps the rest."""
        master = self.master
        if master is None:
            return 0
        try:
            return os.write(master, data)
        except OSError as error:
            if error.errno not in GONE:
                raise
            return 0

    def wait_readable(self, timeout_s):
        """True once the host has sent something; False after timeout_s or while unplugged."""
        master = self.master
        if master is None:
            time.sleep(timeout_s)
            return False
        try:
            ready, _, _ = select.select([master], [], [], timeout_s)
        except (OSError, ValueError):  # unplugged by another thread meanwhile
            return False
        return bool(ready)

    def read(self, size=4096):
        """What the host sent, without blocking (b'' when nothing)."""
        master = self.master
        if master is None:
            return b''
        try:
            return os.read(master, size)
        except OSError as error:
            if error.errno in GONE:
                return b''
            raise

    def close(self):
        self.unplug()


def device_parser(description, link_option='--link'):
    """The command line every pty emulator shares: where its device appears, and the
    scheduling of the process that stands for a device keeping its own time."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument(link_option, required=True, help='path of the symlink to the pty')
    parser.add_argument('--realtime-priority', type=priority_argument, default=0,
                        metavar='0-99', help='SCHED_FIFO priority of the emulator: on a loaded '
                        'host it then keeps its device\'s timing, as hardware does; 0 = the '
                        'normal scheduler')
    return parser


def serve(run, release, banner, realtime_priority=0):
    """The command-line life of an emulator: say where it is, run until Ctrl-C or SIGTERM,
    and release its device (the host then sees it vanish). A refused realtime_priority is
    a warning: it runs on as the system schedules it."""
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.default_int_handler)
    refused = realtime_priority and set_realtime_priority(realtime_priority)
    if refused:
        print(f'warning: {refused}; running on without it', file=sys.stderr, flush=True)
    print(banner, flush=True)
    try:
        run()
    except KeyboardInterrupt:
        pass
    finally:
        release()
