"""Stopping the node processes that tests start, so that none outlives its test, and
seeing which still run."""
import signal
import subprocess
from pathlib import Path


def stop(process, signal_number=signal.SIGINT, timeout_s=30.0):
    """Signal the process and wait; kill it if it does not exit. Returns its output."""
    if process.poll() is None:
        process.send_signal(signal_number)
    try:
        output = process.communicate(timeout=timeout_s)[0]
    except subprocess.TimeoutExpired:
        process.kill()
        output = process.communicate()[0]
        output = (output or b'') + b'\n(did not stop on the signal: killed)'
    return output.decode(errors='replace') if isinstance(output, bytes) else output


def live_processes():
    """{pid: (process group, command line)} of every process that still runs; a zombie has
    ended (a container's init may never reap one)."""
    live = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            state, _, group = (entry / 'stat').read_text().rsplit(')', 1)[1].split()[:3]
            command = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode(
                errors='replace')
        except OSError:  # it ended meanwhile
            continue
        if state not in 'ZX':
            live[int(entry.name)] = (int(group), command)
    return live
