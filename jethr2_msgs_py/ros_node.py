"""Node-layer helpers shared by every Jet-HR2 node: parameters declared from ParamSpecs
with descriptors and ranges, diagnostics messages, and the main() of the ROS 2 examples."""
import gc
import signal
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

SIGNAL_POLL_S = 0.1
DRAIN_LIMIT_S = 1.0  # how long a stopping node may keep taking what has arrived
DRAIN_QUIET_S = 0.1  # no new message for this long: everything that had arrived is taken
LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
          'ERROR': DiagnosticStatus.ERROR, 'STALE': DiagnosticStatus.STALE}


def _descriptor(spec, read_only):
    description = spec.description
    if spec.choices:
        description += f' (one of: {", ".join(map(str, spec.choices))})'
    descriptor = ParameterDescriptor(description=description,
                                     read_only=read_only or spec.read_only)
    value = spec.default
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return descriptor
    if spec.min is not None and spec.max is not None:
        if isinstance(value, int):
            descriptor.integer_range = [IntegerRange(
                from_value=int(spec.min), to_value=int(spec.max), step=0)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.min), to_value=float(spec.max), step=0.0)]
    return descriptor


def declare_parameters(node, specs, read_only=True):
    """Declare every spec; returns {name: value}. Values outside a range are refused by
    rclpy itself; choices and cross-checks by the callback installed here.

    read_only: the node reads its values once, at start-up, so a later `ros2 param set`
    is refused ("read-only") instead of being accepted and silently ignored. A node that
    applies changes at run time passes False."""
    by_name = {spec.name: spec for spec in specs}
    values = {}
    for spec in specs:
        values[spec.name] = node.declare_parameter(
            spec.name, spec.default, _descriptor(spec, read_only)).value
        problem = spec.check(values[spec.name])
        if problem:
            raise ValueError(problem)

    def check(parameters):
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            problem = spec.check(parameter.value) if spec else None
            if problem:
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(check)
    return values


def diagnostic_array(stamp, statuses):
    """statuses: iterable of (name, hardware_id, level 'OK'/'WARN'/..., message, {key: value})."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    for name, hardware_id, level, message, values in statuses:
        msg.status.append(DiagnosticStatus(
            level=LEVELS[level], name=name, hardware_id=hardware_id, message=message,
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()]))
    return msg


class StopRequest:
    """The SIGINT/SIGTERM handler of a node process. The first signal asks the spin loop to
    end between two callbacks, so that no callback is cut in half (a bag segment moved but
    not yet listed, a frame half written); a second one interrupts at once, for a callback
    that hangs."""

    def __init__(self):
        self.requested = False

    def __call__(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True


def drain(executor, progress, limit_s=DRAIN_LIMIT_S):
    """Spin until progress() stops changing (what had arrived is taken) or limit_s passes."""
    deadline = time.monotonic() + limit_s
    before = None
    while time.monotonic() < deadline and progress() != before:
        before = progress()
        executor.spin_once(timeout_sec=DRAIN_QUIET_S)


def run_node(node_factory, args=None, drain_progress=None):
    """main() of ros2/examples: init, spin, and on Ctrl-C, SIGTERM or an external
    shutdown destroy the node (its destroy_node puts devices in their safe state) and
    try_shutdown. drain_progress(node): a node that must not lose what has already reached
    its process (the recorder) takes it first, for as long as that count grows."""
    # rclpy's own SIGINT handler would invalidate the context before destroy_node runs;
    # with ours the node still logs and reaches its devices there.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    # Explicit, since a process started in the background inherits SIGINT ignored.
    stop = StopRequest()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    node = None
    try:
        node = node_factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # What start-up built (robot model, tables, PyBullet's world) lives as long as the
        # process: out of the collector's generations, a full collection no longer walks it
        # in the middle of the control loop.
        gc.freeze()
        # A bounded wait: with rclpy's handler off nothing else wakes the executor for a
        # signal (a node on sim time without /clock has no timer firing).
        while rclpy.ok() and not stop.requested:
            executor.spin_once(timeout_sec=SIGNAL_POLL_S)
        if drain_progress is not None and rclpy.ok():
            drain(executor, lambda: drain_progress(node))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError, ParameterException) as error:
        if node is not None:
            raise
        # Bad parameters or configuration: say so plainly instead of a traceback.
        print(f'error: {error}', file=sys.stderr)
        sys.exit(2)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
