"""imu_driver: the INS550's 250 Hz serial stream as REP-145 imu/data.

A thread of its own reads the port (pyserial) and parses with jethr2_hw.ins550.protocol;
the port is reopened by itself after the device vanishes. Stamps: `device` maps the INS's
0.25 ms clock to ROS time (filtered offset, reset on jumps); `host` uses the receive time.
Either way they never go backwards.
"""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistWithCovarianceStamped
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from jethr2_hw.ins550 import protocol
from jethr2_hw.serial_node import SerialSensorNode
from jethr2_msgs_py import contract, qos
from jethr2_msgs_py.convert import imu_to_msg, time_from_ns
from jethr2_msgs_py.node_cli import NodeInfo
from jethr2_msgs_py.params import ParamSpec
from jethr2_msgs_py.ros_node import declare_parameters, diagnostic_array, run_node

BAUDS = (115200, 230400, 460800, 921600)
PARAMETERS = (
    ParamSpec('port', '/dev/ttyUSB0', 'serial port of the INS550'),
    ParamSpec('baud', 230400, 'baud rate (250 Hz x 58 B needs 230400)', choices=BAUDS),
    ParamSpec('frame_length', 0, 'frame length in bytes; 0 = detect 58 or 63',
              choices=(0, 58, 63)),
    ParamSpec('byte_order', 'little', 'order of multi-byte fields: the open drivers read '
              'little, one vendor script says big; confirm with a hex dump of the unit',
              choices=tuple(protocol.BYTE_ORDERS)),
    ParamSpec('frame_id', contract.IMU_FRAME, 'frame_id of imu/data (the sensor frame)'),
    ParamSpec('time_source', 'device', 'stamps from the INS clock or the host receive time',
              choices=('device', 'host')),
    ParamSpec('time_offset', 0.0, 'added to every stamp [s] (transport latency)', -1.0, 1.0),
    ParamSpec('orientation_stddev', 0.0, 'orientation stddev [rad]; 0 = the INS sigma when '
              'reported, else not reported (-1)', 0.0, 3.2),
    ParamSpec('angular_velocity_stddev', 0.0, 'gyro stddev [rad/s]; 0 = not reported (-1)',
              0.0, 10.0),
    ParamSpec('linear_acceleration_stddev', 0.0, 'accelerometer stddev [m/s^2]; 0 = not '
              'reported (-1)', 0.0, 100.0),
    ParamSpec('reconnect_period', 1.0, 'seconds between attempts to reopen a lost port',
              0.05, 60.0),
    ParamSpec('stale_timeout', 0.1, 'no frame for this long is a stale stream [s]', 0.01, 10.0),
    ParamSpec('publish_velocity', False, f'publish the INS velocity (ENU) on '
              f'{contract.TOPIC_INS_VELOCITY}'),
    ParamSpec('publish_fix', False, f'publish the GNSS position on {contract.TOPIC_INS_FIX}'),
)
DIAGNOSTICS_PERIOD_S = 1.0


class ImuDriverNode(SerialSensorNode):
    INFO = NodeInfo(
        'imu_driver', __doc__.split('\n')[0].partition(': ')[2], PARAMETERS,
        publishes=((contract.TOPIC_IMU, 'sensor_msgs/Imu', 'REP-145 in frame_id, 250 Hz'),
                   (contract.TOPIC_INS_VELOCITY, 'geometry_msgs/TwistWithCovarianceStamped',
                    'ENU, with publish_velocity'),
                   (contract.TOPIC_INS_FIX, 'sensor_msgs/NavSatFix', 'with publish_fix'),
                   (contract.TOPIC_DIAGNOSTICS, 'diagnostic_msgs/DiagnosticArray', '1 Hz')))

    def __init__(self, **node_options):
        super().__init__('imu_driver', **node_options)
        self.values = declare_parameters(self, PARAMETERS)
        self.parser = protocol.FrameParser(self.values['frame_length'])
        self.polled = protocol.PolledFields()
        self.clock_map = protocol.DeviceClock()
        self.last_frame = None
        self.published = 0
        self._published_at_last_report = 0
        self._last_report_ns = None
        self.imu_pub = self.create_publisher(Imu, contract.TOPIC_IMU, qos.PUBLISH)
        self.velocity_pub = (self.create_publisher(
            TwistWithCovarianceStamped, contract.TOPIC_INS_VELOCITY, qos.PUBLISH)
            if self.values['publish_velocity'] else None)
        self.fix_pub = (self.create_publisher(NavSatFix, contract.TOPIC_INS_FIX, qos.PUBLISH)
                        if self.values['publish_fix'] else None)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, 10)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)
        self.start_link()

    # -- the reader thread ---------------------------------------------------------
    def on_link_state(self, connected, message):
        super().on_link_state(connected, message)
        if not connected:
            self.clock_map.reset()  # a replugged INS may restart its clock

    def on_bytes(self, data):
        for raw in self.parser.feed(data):
            frame = protocol.decode(raw, self.values['byte_order'])
            self.polled.update(frame)
            host_ns = self.get_clock().now().nanoseconds
            offset_ns = round(self.values['time_offset'] * 1e9)
            if self.values['time_source'] == 'device':
                stamp = self.clock_map.stamp(frame.time_of_week_s, host_ns) + offset_ns
            else:
                stamp = self.clock_map.monotonic(host_ns + offset_ns)
            self.last_frame, self.last_frame_ns = frame, host_ns
            sample = protocol.to_imu_sample(
                frame, stamp, self.polled, self.values['orientation_stddev'],
                self.values['angular_velocity_stddev'], self.values['linear_acceleration_stddev'])
            self.imu_pub.publish(imu_to_msg(sample, self.values['frame_id']))
            self.published += 1
            if self.velocity_pub is not None:
                self.velocity_pub.publish(self._velocity_msg(frame, stamp))
            if self.fix_pub is not None:
                self.fix_pub.publish(self._fix_msg(frame, stamp))

    def _velocity_msg(self, frame, stamp):
        msg = TwistWithCovarianceStamped()
        msg.header.stamp = time_from_ns(stamp)
        msg.header.frame_id = contract.WORLD_FRAME
        north, east, down = frame.velocity_ned_m_s
        msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = (
            east, north, -down)
        sigma = self.polled.velocity_sigma_m_s
        covariance = [0.0] * 36
        if sigma is None:
            covariance[0] = -1.0
        else:
            covariance[0], covariance[7], covariance[14] = sigma[1] ** 2, sigma[0] ** 2, sigma[2] ** 2
        msg.twist.covariance = covariance
        return msg

    def _fix_msg(self, frame, stamp):
        msg = NavSatFix()
        msg.header.stamp = time_from_ns(stamp)
        msg.header.frame_id = self.values['frame_id']
        msg.latitude, msg.longitude, msg.altitude = (
            frame.latitude_deg, frame.longitude_deg, frame.altitude_m)
        msg.status.status = (NavSatStatus.STATUS_FIX
                             if protocol.status_flags(frame.status)['position']
                             else NavSatStatus.STATUS_NO_FIX)
        msg.status.service = NavSatStatus.SERVICE_GPS
        sigma = self.polled.position_sigma_m
        if sigma is None:
            msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
        else:
            north, east, up = sigma
            msg.position_covariance = [east ** 2, 0.0, 0.0, 0.0, north ** 2, 0.0, 0.0, 0.0, up ** 2]
            msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
        return msg

    # -- diagnostics -----------------------------------------------------------------
    def publish_diagnostics(self):
        now = self.get_clock().now().nanoseconds
        rate = 0.0
        if self._last_report_ns is not None and now > self._last_report_ns:
            rate = (self.published - self._published_at_last_report) / (
                (now - self._last_report_ns) * 1e-9)
        self._last_report_ns, self._published_at_last_report = now, self.published
        values = {'port': self.values['port'], 'frame_rate_hz': f'{rate:.1f}',
                  'frames': self.parser.frames, 'checksum_failures': self.parser.checksum_failures,
                  'bytes_discarded': self.parser.bytes_discarded,
                  'reconnects': self.link.reconnects,
                  'frame_length': self.parser.locked_length or 'detecting',
                  'frame_length_locks': self.parser.locks,
                  'time_source': self.values['time_source'],
                  'clock_resets': self.clock_map.resets}
        problem = self.stream_problem(now, 'wrong port, baud or frame length?')
        if problem:
            level, message = 'ERROR', problem
        else:
            flags = protocol.status_flags(self.last_frame.status)
            values.update({f'initialised_{k}': v for k, v in flags.items()})
            if self.polled.temperature_c is not None:
                values['temperature_c'] = f'{self.polled.temperature_c:.1f}'
            if self.polled.attitude_sigma_deg is not None:
                values['attitude_sigma_deg'] = ' '.join(
                    f'{s:.3f}' for s in self.polled.attitude_sigma_deg)
            if self.polled.solution is not None:
                values.update({f'gnss_{k}': v for k, v in self.polled.solution.items()})
            if not flags['attitude']:
                level, message = 'WARN', 'attitude not initialised yet'
            else:
                level, message = 'OK', f'{rate:.0f} Hz'
        self.diagnostics_pub.publish(diagnostic_array(
            time_from_ns(now), [('imu_driver: INS550', self.values['port'], level, message,
                                 values)]))


def main(args=None):
    run_node(ImuDriverNode, args)


if __name__ == '__main__':
    main()
