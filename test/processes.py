"""Stopping the node processes that tests start, so that none outlives its test."""
import signal
import subprocess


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
