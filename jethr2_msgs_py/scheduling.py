"""A process's own scheduling, for the nodes (SCHEDULING_PARAMETERS) and for the device
emulators that stand for hardware keeping its own time. No ROS here."""
import argparse
import contextlib
import os
from collections.abc import Callable


def _each_thread(apply: Callable[[int], None]) -> str | None:
    """apply(thread id) for every thread of this process (threads it starts later inherit
    what their parent has). None when done, else why not."""
    try:
        for thread in os.listdir('/proc/self/task'):
            with contextlib.suppress(ProcessLookupError):  # it ended meanwhile
                apply(int(thread))
    except OSError as error:
        return str(error)
    return None


def set_realtime_priority(priority: int) -> str | None:
    """SCHED_FIFO at priority (1-99) for the whole process; None, or why it was refused.
    The kernel's real-time throttling leaves the other processes 5 % of each core, so a
    busy loop here cannot lock the machine."""
    param = os.sched_param(priority)
    refused = _each_thread(lambda thread: os.sched_setscheduler(thread, os.SCHED_FIFO, param))
    return refused and f'SCHED_FIFO {priority} refused: {refused}'


def set_cpu_affinity(mask: int) -> str | None:
    """The process onto the CPUs of mask (bit n = CPU n); None, or why it was refused."""
    cpus = {n for n in range(mask.bit_length()) if mask >> n & 1}
    refused = _each_thread(lambda thread: os.sched_setaffinity(thread, cpus))
    return refused and f'CPU affinity {sorted(cpus)} refused: {refused}'


def priority_argument(text: str) -> int:
    """argparse type of a command line's SCHED_FIFO priority: 0 (the normal scheduler) to 99."""
    try:
        priority = int(text)
    except ValueError:
        priority = -1
    if not 0 <= priority <= 99:
        raise argparse.ArgumentTypeError(f'{text!r}: a SCHED_FIFO priority is 0-99 '
                                         '(0 = the normal scheduler)')
    return priority
