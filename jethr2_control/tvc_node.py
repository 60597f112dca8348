"""tvc_controller: the thrust-vector attitude controller node.

A thin shell around jethr2_control.controller.TvcController: every IMU sample runs one
control step and the answer is published on joint_commands and fan_commands, stamped
with the sample's stamp. It works the same against sim_plant and against the hardware
bridges.
"""
import math

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import Imu, JointState, Range
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from jethr2_control.config import PARAMETERS, ControllerConfig
from jethr2_control.controller import TvcController
from jethr2_control.supervisor import Phase, Refusal, Refused
from jethr2_msgs_py import contract, qos, resources
from jethr2_msgs_py.convert import (
    JointStateWriter,
    StatusWriter,
    imu_from_msg,
    named_values,
    ns_from_time,
)
from jethr2_msgs_py.node_cli import NodeInfo
from jethr2_msgs_py.robot_model import RobotModel, load_postures
from jethr2_msgs_py.ros_node import (
    LEVELS,
    LeanNode,
    TakenByOwner,
    Throttled,
    declare_parameters,
    diagnostic_array,
    run_node,
    take_pending,
    with_queued,
)
from jethr2_msgs_py.samples import CommandError
from jethr2_msgs_py.timing import ArrivalGaps

DIAGNOSTICS_PERIOD_S = 1.0
# the status's level by phase, as in the diagnostics
PHASE_LEVELS = {Phase.FAILSAFE: 'ERROR', Phase.EMERGENCY_STOP: 'ERROR'}


class TvcControllerNode(LeanNode):
    INFO = NodeInfo(
        'tvc_controller', __doc__.split('\n')[0].partition(': ')[2], PARAMETERS,
        publishes=((contract.TOPIC_JOINT_COMMANDS, 'sensor_msgs/JointState', 'position targets [rad]'),
                   (contract.TOPIC_FAN_COMMANDS, 'sensor_msgs/JointState', 'effort = thrust [N]'),
                   (contract.TOPIC_CONTROLLER_STATUS, 'diagnostic_msgs/DiagnosticArray', 'every step'),
                   (contract.TOPIC_CONTROLLER_PARAMETERS, 'diagnostic_msgs/DiagnosticArray', 'latched'),
                   (contract.TOPIC_DIAGNOSTICS, 'diagnostic_msgs/DiagnosticArray', '1 Hz')),
        subscribes=((contract.TOPIC_IMU, 'sensor_msgs/Imu', 'steps the loop'),
                    (contract.TOPIC_RANGE, 'sensor_msgs/Range', 'the height estimate'),
                    (contract.TOPIC_JOINT_STATES, 'sensor_msgs/JointState', 'arming, standing CoM'),
                    (contract.TOPIC_EMERGENCY_STOP, 'std_msgs/Bool', 'latched zero thrust')),
        services=((contract.SERVICE_ARM, 'std_srvs/SetBool', 'arm; false disarms'),
                  (contract.SERVICE_TAKEOFF, 'std_srvs/Trigger', 'start the mission'),
                  (contract.SERVICE_LAND, 'std_srvs/Trigger', 'land')))

    def __init__(self, **node_options):
        super().__init__('tvc_controller', **node_options)
        config = ControllerConfig.from_mapping(
            declare_parameters(self, PARAMETERS, read_only=False))
        postures, _ = load_postures(resources.config_path(config.postures_file))
        self.controller = TvcController(
            config, postures, RobotModel.from_file(resources.urdf_path()))
        self.add_on_set_parameters_callback(self._refuse_while_armed)
        self.add_post_set_parameters_callback(self._rebuild)
        self._postures = postures
        self._last_phase = None
        self.rejected = {'imu_wrong_frame': 0, 'joint_states_rejected': 0}
        # a logger per kind of refused sample, so that one kind's throttle hides no other
        self._refusal_loggers = {kind: Throttled(self.get_logger().get_child(kind.value))
                                 for kind in Refusal}
        self._wrong_frame_log = Throttled(self.get_logger())
        self._joint_states_log = Throttled(self.get_logger())
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)  # gaps in wall time, on sim time too
        self.imu_gaps = ArrivalGaps()

        self.joint_pub = self.create_publisher(
            JointState, contract.TOPIC_JOINT_COMMANDS, qos.COMMANDS)
        self.fan_pub = self.create_publisher(
            JointState, contract.TOPIC_FAN_COMMANDS, qos.COMMANDS)
        self._joint_commands = JointStateWriter(contract.JOINT_NAMES)
        self._fan_commands = JointStateWriter(contract.FAN_NAMES)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, 10)
        self.status_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_CONTROLLER_STATUS, qos.PUBLISH)
        self._status = StatusWriter('tvc_controller: status', self.get_fully_qualified_name())
        self.parameters_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_CONTROLLER_PARAMETERS, qos.LATCHED)
        self.publish_parameters()
        # Range readings and joint states are taken when they are needed: with each IMU
        # sample (the readings before its step, which fuses them; the joint states, which
        # no step's commands need, after), on the watchdog's ticks while no sample comes,
        # before arming and the diagnostics. Waking the executor for each of them cost
        # the node more than its control step.
        taken = TakenByOwner()
        self._range_sub = self.create_subscription(
            Range, contract.TOPIC_RANGE, self.on_range, qos.RANGE_SUBSCRIBE,
            callback_group=taken)
        self._joint_states_sub = self.create_subscription(
            JointState, contract.TOPIC_JOINT_STATES, self.on_joint_states,
            qos.STATES_SUBSCRIBE, callback_group=taken)
        self._imu_sub = self.create_subscription(
            Imu, contract.TOPIC_IMU, self.on_imu, qos.SENSOR_SUBSCRIBE)
        self.create_subscription(
            Bool, contract.TOPIC_EMERGENCY_STOP, self.on_emergency_stop, qos.LATCHED)
        self.create_service(SetBool, contract.SERVICE_ARM, self.on_arm)
        self.create_service(Trigger, contract.SERVICE_TAKEOFF, self.on_takeoff)
        self.create_service(Trigger, contract.SERVICE_LAND, self.on_land)
        self._watchdog = self.create_timer(config.imu_period_s, self.on_watchdog)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)

    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    # -- parameters ----------------------------------------------------------------
    def _refuse_while_armed(self, parameters):
        if self.controller.status.phase not in (Phase.DISARMED, Phase.EMERGENCY_STOP):
            return SetParametersResult(
                successful=False, reason='parameters change only while disarmed')
        return SetParametersResult(successful=True)

    def _rebuild(self, parameters):
        config = ControllerConfig.from_mapping(
            {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS})
        previous = self.controller
        self.controller = TvcController(config, self._postures, previous.model)
        self.controller.set_emergency_stop(previous.emergency_stop)
        self.publish_parameters()
        self.get_logger().info(
            'parameters changed: ' + ', '.join(f'{p.name}={p.value}' for p in parameters))

    # -- inputs --------------------------------------------------------------------
    def take_sensors(self):
        """The range readings and joint states that have arrived, in that order."""
        self._take(self._range_sub)
        self._take(self._joint_states_sub)

    @staticmethod
    def _take(subscription):
        for msg, _ in take_pending(subscription):
            subscription.callback(msg)

    def on_imu(self, msg):
        """Steps on this sample and on any queued behind it, in order, and publishes the
        commands of the newest only: a node that fell behind answers the sample the plant
        or the robot is at now, instead of working through stale ones, each a publish late
        (bench/README)."""
        self._step_all(with_queued(msg, self._imu_sub))

    def _step_all(self, samples):
        """on_imu's work on samples, in arrival order: taken as one batch, so that none
        taken later steps before them."""
        self.imu_gaps.arrived(self._wall.now().nanoseconds)
        self._take(self._range_sub)
        for sample in samples[:-1]:
            self._step(sample, publish=False)
        self._step(samples[-1])
        self._take(self._joint_states_sub)
        self._log_phase()

    def _step(self, msg, publish=True):
        frame = self.controller.config.imu_frame_id  # rebuilt on every parameter change
        if frame and msg.header.frame_id != frame:
            self.rejected['imu_wrong_frame'] += 1
            self._wrong_frame_log.warn(f'IMU sample in frame {msg.header.frame_id!r}, not '
                                       f'{frame!r}: dropped')
            return
        result = self.controller.update(imu_from_msg(msg), self._now_ns())
        if isinstance(result, Refused):
            self._refusal_loggers[result.kind].warn(f'{result.reason}: dropped')
        else:
            if publish:
                self.publish(result)
            # the watchdog fires only after a period without an accepted sample: ticking
            # beside a flowing IMU it doubled the node's wake-ups
            self._watchdog.reset()

    def on_range(self, msg):
        """REP-117: +-inf and NaN are no reading; the estimate counts them."""
        self.controller.range_received(ns_from_time(msg.header.stamp), msg.range)

    def on_joint_states(self, msg):
        """Only a well-formed message shows that the joints are alive (arming asks)."""
        try:
            if not named_values(msg, 'position', contract.JOINT_NAMES):
                raise CommandError('no joint in it')
        except CommandError as error:
            self.rejected['joint_states_rejected'] += 1
            self._joint_states_log.warn(f'joint_states dropped: {error}')
            return
        efforts = dict(zip(msg.name, msg.effort)) if len(msg.effort) == len(msg.name) else {}
        ankles = tuple(efforts.get(f'{leg}_ankle_pitch', math.nan) for leg in contract.LEGS)
        self.controller.joint_states_received(
            self._now_ns(), ankles if all(math.isfinite(e) for e in ankles) else None,
            ns_from_time(msg.header.stamp))

    def on_emergency_stop(self, msg):
        self.controller.set_emergency_stop(msg.data)
        if msg.data:
            self.publish_zero_thrust()
        self._log_phase()

    def on_watchdog(self):
        # rclpy runs a due timer before a ready subscription: after this process was kept
        # off the CPU, a sample may wait behind this tick. It is the silence of the IMU that
        # counts, not this node's. Taken here, they are stepped as one batch: each passed
        # to on_imu, which takes what queued since, the later would step before the rest.
        if samples := [msg for msg, _ in take_pending(self._imu_sub)]:
            self._step_all(samples)
        self.take_sensors()  # it ticks only while no IMU sample comes
        commands = self.controller.check_watchdog(self._now_ns())
        if commands is not None:
            self.publish(commands)
        self._log_phase()

    def on_arm(self, request, response):
        self.take_sensors()  # the freshness of the joint states decides
        response.success, response.message = self.controller.arm(request.data, self._now_ns())
        self._answer('arm' if request.data else 'disarm', response)
        return response

    def on_takeoff(self, request, response):
        response.success, response.message = self.controller.takeoff()
        self._answer('takeoff', response)
        return response

    def on_land(self, request, response):
        response.success, response.message = self.controller.land()
        self._answer('land', response)
        return response

    # -- outputs -------------------------------------------------------------------
    def publish(self, commands):
        self.joint_pub.publish(self._joint_commands.named(
            commands.stamp_ns, 'position', commands.joint_positions))
        self.fan_pub.publish(self._fan_commands.named(
            commands.stamp_ns, 'effort', commands.fan_thrusts_n))
        self.publish_status(commands.stamp_ns)

    def publish_zero_thrust(self):
        stamp = (self.controller.last_sample.stamp_ns if self.controller.last_sample
                 else self._now_ns())
        self.fan_pub.publish(self._fan_commands.msg(stamp, effort=[0.0] * len(contract.FAN_NAMES)))
        self.publish_status(stamp)

    def publish_status(self, stamp_ns):
        """The state after the step whose commands went out stamped stamp_ns."""
        status = self.controller.status
        self.status_pub.publish(self._status.msg(
            stamp_ns, LEVELS[PHASE_LEVELS.get(status.phase, 'OK')], status.reason,
            self.controller.telemetry()))

    def publish_parameters(self):
        values = self.controller.config.as_dict()
        self.parameters_pub.publish(diagnostic_array(
            self.get_clock().now().to_msg(),
            [('tvc_controller: parameters', self.get_fully_qualified_name(), 'OK',
              f'{len(values)} parameters', values)]))

    def _answer(self, request, response):
        if response.success:
            self.get_logger().info(f'{request}: {response.message}')
        else:
            self.get_logger().warn(f'{request} refused: {response.message}')
        self._log_phase()

    def _log_phase(self):
        status = self.controller.status
        key = (status.phase, status.reason, status.airborne)
        if key == self._last_phase:
            return
        self._last_phase = key
        text = f'phase {status.phase.value}{" (airborne)" if status.airborne else ""}: ' \
            f'{status.reason}'
        if status.phase in (Phase.FAILSAFE, Phase.EMERGENCY_STOP):
            self.get_logger().warn(text)
        else:
            self.get_logger().info(text)
        if status.phase == Phase.TAKEOFF and not status.airborne:  # once a flight
            balance = self.controller.balance_now()
            warning = balance.warning() if balance is not None else None
            if warning is not None:
                self.get_logger().warn(warning)  # the diagnostics repeat it

    def publish_diagnostics(self):
        self.take_sensors()  # counted, and their queues kept short, while no IMU flows
        status = self.controller.status
        level = PHASE_LEVELS.get(status.phase, 'OK')
        values = {'phase': status.phase.value, 'airborne': status.airborne,
                  'thrust_per_fan_n': f'{self.controller.thrust_n:.2f}',
                  **status.counters, **self.rejected}
        height = self.controller.height
        values.update({'height_estimate_m': f'{height.height:.3f}',
                       'climb_rate_estimate_m_s': f'{height.climb_rate:.3f}',
                       'roll_differential_n': f'{status.roll_differential_n:.2f}',
                       'pitch_trim_n': f'{status.pitch_trim_n:.2f}',
                       'lift_gain': f'{self.controller.altitude.lift.gain:.3f}',
                       'thrust_saturated': status.thrust_saturated, **height.counters,
                       **self.imu_gaps.report(self._wall.now().nanoseconds, 'imu')})
        if status.height_setpoint_m is not None:
            values['height_setpoint_m'] = f'{status.height_setpoint_m:.3f}'
        message = status.reason
        com = self.controller.com_ahead_of_model_m()
        if com is not None:
            values['com_ahead_of_model_mm'] = f'{com * 1e3:.1f}'
        balance = self.controller.balance_now()
        if balance is not None:
            values['pitch_trim_needed_at_hover_n'] = f'{balance.needed_n:.1f}'
            values['pitch_trim_available_at_hover_n'] = f'{balance.available_n:.1f}'
            warning = balance.warning()
            if warning is not None and level == 'OK':
                level, message = 'WARN', f'{message}; {warning}'
        if status.foot is not None:
            values['foot_pitch_left_deg'] = f'{math.degrees(status.foot.left):.2f}'
            values['foot_pitch_right_deg'] = f'{math.degrees(status.foot.right):.2f}'
        self.diagnostics_pub.publish(diagnostic_array(
            self.get_clock().now().to_msg(),
            [('tvc_controller: takeoff', self.get_fully_qualified_name(), level,
              message, values)]))


def main(args=None):
    run_node(TvcControllerNode, args)


if __name__ == '__main__':
    main()
