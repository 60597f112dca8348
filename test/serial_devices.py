"""Checks that every serial sensor driver must pass, against its emulator's pty."""
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter


def unplug_and_replug(spinner, device, link, messages, diagnostics, frames_after=20):
    """Unplugged under a streaming driver, the device is an ERROR in the diagnostics;
    plugged back, the frames come again after one reconnect."""
    device.unplug()
    spinner.until(lambda: not link.connected, 5.0, 'the driver to notice')
    diagnostics.clear()
    spinner.until(lambda: any(s.level == DiagnosticStatus.ERROR for s in diagnostics),
                  5.0, 'diagnostics ERROR')
    before = len(messages)
    device.plug()
    spinner.until(lambda: len(messages) > before + frames_after, 10.0, 'frames after replugging')
    assert link.reconnects == 1


def missing_port_reported(spinner, diagnostics):
    """A driver started on a port that is not there says so."""
    spinner.until(lambda: diagnostics, 5.0, 'diagnostics')
    status = diagnostics[-1]
    return status.level == DiagnosticStatus.ERROR and 'cannot open' in status.message


def driver_on(node_class, context, port, **values):
    """A driver node on the given port, with parameter overrides."""
    return node_class(context=context, parameter_overrides=[
        Parameter('port', value=str(port)),
        *(Parameter(k, value=v) for k, v in values.items())])
