"""CPU time of a process, or of one of its threads, from /proc: the benches' shares."""
import os
from pathlib import Path


def cpu_seconds(pid, thread=None):
    """utime + stime [s] of process pid, or of its thread (a native thread id) if given."""
    stat = Path(f'/proc/{pid}/stat' if thread is None else f'/proc/{pid}/task/{thread}/stat')
    fields = stat.read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
