"""range_driver: the TFmini-S downward rangefinder as REP-117 altimeter/range.

A thread of its own reads the port (pyserial) and parses with jethr2_hw.tfmini.protocol;
the port is reopened by itself after the device vanishes. Every checksum-valid frame is
published, stamped with the host receive time (never backwards): a distance in range as
it is, a code or a distance out of range as NaN / -inf / +inf, never clamped, and counted
by kind in the diagnostics.
"""
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Range

from jethr2_hw.serial_node import SerialSensorNode
from jethr2_hw.tfmini import protocol
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import range_msg, time_from_ns
from jethr2_msgs_py.node_cli import NodeInfo
from jethr2_msgs_py.params import ParamSpec
from jethr2_msgs_py.ros_node import declare_parameters, diagnostic_array, run_node

BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
PARAMETERS = (
    ParamSpec('port', '/dev/ttyUSB1', 'serial port of the TFmini-S'),
    ParamSpec('baud', 115200, 'baud rate (the sensor default: 115200)', choices=BAUDS),
    ParamSpec('frame_id', contract.RANGE_FRAME, 'frame_id of altimeter/range'),
    ParamSpec('min_range_m', contract.RANGE_MIN_M, 'closest distance the sensor measures [m]',
              0.0, 1.0),
    ParamSpec('max_range_m', contract.RANGE_MAX_M, 'farthest distance trusted [m] (manual A00: '
              '12, A01: 20)', 1.0, 20.0),
    ParamSpec('field_of_view_rad', contract.RANGE_FIELD_OF_VIEW_RAD, 'beam width [rad] (about '
              '2 deg; 2-3.5 deg by revision)', 0.001, 0.2),
    ParamSpec('time_offset', 0.0, 'added to every stamp [s] (transport latency)', -1.0, 1.0),
    ParamSpec('reconnect_period', 1.0, 'seconds between attempts to reopen a lost port',
              0.05, 60.0),
    ParamSpec('stale_timeout', 0.1, 'no frame for this long is a stale stream [s]', 0.01, 10.0),
)
DIAGNOSTICS_PERIOD_S = 1.0


class RangeDriverNode(SerialSensorNode):
    INFO = NodeInfo(
        'range_driver', __doc__.split('\n')[0].partition(': ')[2], PARAMETERS,
        publishes=((contract.TOPIC_RANGE, 'sensor_msgs/Range', 'REP-117, 100 Hz'),
                   (contract.TOPIC_DIAGNOSTICS, 'diagnostic_msgs/DiagnosticArray', '1 Hz')))

    def __init__(self, **node_options):
        super().__init__('range_driver', **node_options)
        self.values = declare_parameters(self, PARAMETERS)
        self.parser = protocol.FrameParser()
        self.readings = Counter()  # protocol.Reading -> frames
        self.unknown_codes = Counter()  # distance code -> frames
        self.latest = None  # (frame, its reading): one attribute, so the two always match
        self.last_stamp_ns = None
        self.range_pub = self.create_publisher(Range, contract.TOPIC_RANGE, qos.PUBLISH)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, 10)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)
        self.start_link()

    # -- the reader thread ---------------------------------------------------------
    def on_bytes(self, data):
        for raw in self.parser.feed(data):
            frame = protocol.decode(raw)
            distance, reading = protocol.to_range(
                frame, self.values['min_range_m'], self.values['max_range_m'])
            self.readings[reading] += 1
            if reading is protocol.Reading.UNKNOWN_CODE:
                self.unknown_codes[frame.distance_cm] += 1
            host_ns = self.get_clock().now().nanoseconds
            stamp = host_ns + round(self.values['time_offset'] * 1e9)
            if self.last_stamp_ns is not None and stamp <= self.last_stamp_ns:
                stamp = self.last_stamp_ns + 1
            self.last_stamp_ns = stamp
            self.latest, self.last_frame_ns = (frame, reading), host_ns
            values = self.values
            self.range_pub.publish(range_msg(
                stamp, distance, values['min_range_m'], values['max_range_m'],
                values['field_of_view_rad'], values['frame_id']))

    # -- diagnostics -----------------------------------------------------------------
    def publish_diagnostics(self):
        now = self.get_clock().now().nanoseconds
        values = {'port': self.values['port'], 'frames': self.parser.frames,
                  'checksum_failures': self.parser.checksum_failures,
                  'bytes_discarded': self.parser.bytes_discarded,
                  'reconnects': self.link.reconnects,
                  **{reading.name.lower(): self.readings[reading] for reading in protocol.Reading}}
        if self.unknown_codes:
            values['unknown_codes'] = ', '.join(
                f'{code}: {count}' for code, count in sorted(self.unknown_codes.items()))
        problem = self.stream_problem(now, 'wrong port or baud?')
        if problem:
            level, message = 'ERROR', problem
        else:
            frame, reading = self.latest
            values.update({'strength': frame.strength,
                           'temperature_c': f'{frame.temperature_c:.1f}'})
            level = 'OK' if reading in (protocol.Reading.OK, protocol.Reading.OUT_OF_RANGE) else 'WARN'
            message = reading.value if reading is not protocol.Reading.UNKNOWN_CODE else (
                f'unknown distance code {frame.distance_cm}')
        self.diagnostics_pub.publish(diagnostic_array(
            time_from_ns(now), [('range_driver: TFmini-S', self.values['port'], level, message,
                                 values)]))


def main(args=None):
    run_node(RangeDriverNode, args)


if __name__ == '__main__':
    main()
