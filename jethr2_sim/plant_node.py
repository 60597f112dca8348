"""sim_plant: the PyBullet plant as a ROS 2 node (crazyflie_sim style).

The node orchestrates: commands in -> JetHR2Physics.step() -> publish. The backend owns
the clock; this node publishes it on /clock, so the other nodes run on sim time. When to
step (lockstep, realtime, fast) is jethr2_sim.pacing's decision: the node tells its Pacer
what it published and what was answered, and does what the Pacer says.
"""

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState, Range
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from jethr2_msgs_py import contract, qos, resources
from jethr2_msgs_py.convert import (
    JointStateWriter,
    imu_to_msg,
    named_values,
    ns_from_time,
    odometry_msg,
    range_msg,
    time_from_ns,
)
from jethr2_msgs_py.node_cli import NodeInfo
from jethr2_msgs_py.params import ParamSpec
from jethr2_msgs_py.robot_model import DEFAULT_POSTURE, POSTURES, load_postures
from jethr2_msgs_py.ros_node import (
    LeanNode,
    Throttled,
    declare_parameters,
    diagnostic_array,
    run_node,
    with_queued,
)
from jethr2_msgs_py.samples import CommandError
from jethr2_sim.pacing import MODES, Action, Pacer
from jethr2_sim.physics import PLANT_PARAMETERS, JetHR2Physics, plant_config

NODE_PARAMETERS = (
    ParamSpec('posture', DEFAULT_POSTURE, 'posture the robot starts standing in',
              choices=POSTURES),
    ParamSpec('postures_file', 'postures.yaml', 'posture table: a path or a name in config/'),
    ParamSpec('seed', 0, 'seed of every random draw (noise, biases)', 0, 2**31 - 1),
    ParamSpec('pacing', 'lockstep', 'how simulation time advances',
              choices=MODES),
    ParamSpec('start_paused', False, 'start with simulation time frozen (service pause)'),
    ParamSpec('lockstep_resend_s', 0.05, 'wall time before an unanswered sample is resent [s]',
              0.001, 10.0),
    ParamSpec('lockstep_timeout_s', 2.0, 'wall time before stepping without an answer [s]',
              0.01, 60.0),
    ParamSpec('joint_limit_tolerance_rad', 0.001, 'how far beyond a URDF limit a joint command '
              'may be before it is rejected [rad]', 0.0, 0.1),
    # fault injection, for failsafe trials: the IMU falls silent, the other streams go on
    ParamSpec('imu_dropout_start_s', 0.0, 'sim time from which no IMU sample is published '
              '(a vanished IMU) [s]', 0.0, 3600.0),
    ParamSpec('imu_dropout_duration_s', 0.0, 'how long the IMU dropout lasts [s]; 0 = none',
              0.0, 3600.0),
)
FAST_BUDGET_NS = 20_000_000  # wall time per poll spent stepping (fast pacing)
DIAGNOSTICS_PERIOD_S = 1.0
# Paused before the first step, the rangefinder still sees the ground: its reading is
# repeated (same stamp), so that a controller whose subscription matched after it can arm.
PAUSED_RANGE_PERIOD_S = 0.1


class SimPlantNode(LeanNode):
    INFO = NodeInfo(
        'sim_plant', __doc__.split('\n')[0].partition(': ')[2], NODE_PARAMETERS + PLANT_PARAMETERS,
        publishes=((contract.TOPIC_CLOCK, 'rosgraph_msgs/Clock', 'sim time'),
                   (contract.TOPIC_IMU, 'sensor_msgs/Imu', '250 Hz'),
                   (contract.TOPIC_RANGE, 'sensor_msgs/Range', 'the downward rangefinder'),
                   (contract.TOPIC_JOINT_STATES, 'sensor_msgs/JointState', 'drive side'),
                   (contract.TOPIC_FAN_STATES, 'sensor_msgs/JointState', 'thrust after the lag'),
                   (contract.TOPIC_GROUND_TRUTH, 'nav_msgs/Odometry', 'base_link in the world'),
                   (contract.TOPIC_DIAGNOSTICS, 'diagnostic_msgs/DiagnosticArray', '1 Hz')),
        subscribes=((contract.TOPIC_JOINT_COMMANDS, 'sensor_msgs/JointState', 'position targets'),
                    (contract.TOPIC_FAN_COMMANDS, 'sensor_msgs/JointState', 'thrust [N]'),
                    (contract.TOPIC_EMERGENCY_STOP, 'std_msgs/Bool', 'latched')),
        services=((contract.SERVICE_PAUSE, 'std_srvs/SetBool', 'true pauses, false runs'),))

    def __init__(self, **node_options):
        super().__init__('sim_plant', **node_options)
        values = declare_parameters(self, NODE_PARAMETERS + PLANT_PARAMETERS)
        self.values = values
        postures, _ = load_postures(resources.config_path(values['postures_file']))
        self.physics = JetHR2Physics(
            resources.urdf_path(), postures[values['posture']].joint_positions,
            plant_config(values), seed=values['seed'])
        self.model = self.physics.model
        self.paused = values['start_paused']
        self._ever_run = not self.paused  # unpaused once: the plant has left its start
        self.emergency_stop = False
        self.counters = {'steps': 0, 'rejected_joint_commands': 0, 'rejected_fan_commands': 0,
                         'imu_samples_withheld': 0}
        self._rejected_logs = {topic: Throttled(self.get_logger())
                               for topic in (contract.TOPIC_JOINT_COMMANDS,
                                             contract.TOPIC_FAN_COMMANDS)}
        self._lockstep_log = Throttled(self.get_logger(), 5.0)
        self.pacer = Pacer(values['pacing'], self.physics.imu_period_ns,
                           round(values['lockstep_resend_s'] * 1e9),
                           round(values['lockstep_timeout_s'] * 1e9))
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        start_ns = round(values['imu_dropout_start_s'] * 1e9)
        self._imu_dropout_ns = (start_ns, start_ns + round(values['imu_dropout_duration_s'] * 1e9))
        self._last_sample = None
        self._last_range = None

        pub = qos.PUBLISH
        # Latched, so a late joiner learns the sim time even while the plant is paused.
        self.clock_pub = self.create_publisher(ClockMsg, contract.TOPIC_CLOCK, qos.LATCHED)
        self.imu_pub = self.create_publisher(Imu, contract.TOPIC_IMU, pub)
        self.joint_pub = self.create_publisher(JointState, contract.TOPIC_JOINT_STATES, pub)
        self.fan_pub = self.create_publisher(JointState, contract.TOPIC_FAN_STATES, pub)
        self.odom_pub = self.create_publisher(Odometry, contract.TOPIC_GROUND_TRUTH, pub)
        self.range_pub = self.create_publisher(Range, contract.TOPIC_RANGE, pub)
        self._joint_states = JointStateWriter(self.physics.joint_states())
        self._fan_states = JointStateWriter(self.physics.fan_thrusts())
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, 10)
        self.joint_commands_sub = self.create_subscription(
            JointState, contract.TOPIC_JOINT_COMMANDS, self.on_joint_commands, qos.COMMANDS)
        self.fan_commands_sub = self.create_subscription(
            JointState, contract.TOPIC_FAN_COMMANDS, self.on_fan_commands, qos.COMMANDS)
        self.create_subscription(Bool, contract.TOPIC_EMERGENCY_STOP, self.on_emergency_stop,
                                 qos.LATCHED)
        self.create_service(SetBool, contract.SERVICE_PAUSE, self.on_pause)
        # once an IMU period, as hil_plant: lockstep steps on each answer, not on this
        # timer, and real time keeps the pacer's grid, a fixed phase behind it
        self.create_timer(self.physics.imu_period_ns * 1e-9, self.pace, clock=self._wall)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=self._wall)
        self.create_timer(PAUSED_RANGE_PERIOD_S, self._repeat_range_while_paused,
                          clock=self._wall)

    def destroy_node(self):
        self.physics.close()
        super().destroy_node()

    # -- commands ------------------------------------------------------------------
    def on_joint_commands(self, msg):
        self._take_commands(msg, self.joint_commands_sub, self._apply_joint_commands)

    def on_fan_commands(self, msg):
        self._take_commands(msg, self.fan_commands_sub, self._apply_fan_commands)

    def _take_commands(self, msg, subscription, apply):
        """This command and those queued behind it, each checked and counted, then one
        pace: the newest is the one flown. Paced one by one, a realtime plant behind its
        clock found a step due on every one, and its queue never drained."""
        # a list, not a generator: any() would stop applying at the first answer
        if any([apply(command) for command in with_queued(msg, subscription)]):
            self.pace()

    def _apply_joint_commands(self, msg):
        try:
            targets = named_values(msg, 'position', contract.JOINT_NAMES)
            tolerance = self.values['joint_limit_tolerance_rad']
            for name, target in targets.items():
                low, high = self.model.limits(name)
                if not low - tolerance <= target <= high + tolerance:
                    raise CommandError(
                        f'{name} = {target:.4f} rad is outside [{low:.4f}, {high:.4f}]')
        except CommandError as error:
            self._reject('rejected_joint_commands', contract.TOPIC_JOINT_COMMANDS, error)
            return False
        self.physics.set_joint_targets(targets)
        return self.pacer.answer(contract.TOPIC_JOINT_COMMANDS, ns_from_time(msg.header.stamp))

    def _apply_fan_commands(self, msg):
        try:
            thrusts = named_values(msg, 'effort', contract.FAN_NAMES)
            limit = self.physics.config.max_fan_thrust_n
            for name, thrust in thrusts.items():
                if not 0.0 <= thrust <= limit:
                    raise CommandError(f'{name} thrust {thrust:.2f} N is outside [0, {limit}] N')
        except CommandError as error:
            self._reject('rejected_fan_commands', contract.TOPIC_FAN_COMMANDS, error)
            return False
        if not self.emergency_stop:
            self.physics.set_fan_commands(thrusts)
        return self.pacer.answer(contract.TOPIC_FAN_COMMANDS, ns_from_time(msg.header.stamp))

    def _reject(self, counter, topic, error):
        self.counters[counter] += 1
        self._rejected_logs[topic].error(f'{topic} rejected, not applied: {error}')

    def on_emergency_stop(self, msg):
        self.emergency_stop = bool(msg.data)
        if self.emergency_stop:
            # The plant plays the ESCs: they go idle at once.
            self.physics.set_fan_commands({name: 0.0 for name in contract.FAN_NAMES})
            self.get_logger().warn('emergency stop: fans idle until it is released')
        else:
            self.get_logger().info('emergency stop released')

    def on_pause(self, request, response):
        self.paused = bool(request.data)
        self._ever_run = self._ever_run or not self.paused
        response.success = True
        response.message = 'paused' if self.paused else 'running'
        self.get_logger().info(f'simulation {response.message} at '
                               f'{self.physics.time_ns * 1e-9:.3f} s')
        self.pace()
        return response

    # -- stepping ------------------------------------------------------------------
    def pace(self):
        """Does what the pacer says until it says wait (fast pacing: within a budget)."""
        deadline_ns = self._wall_ns() + FAST_BUDGET_NS
        while (action := self.pacer.poll(self._wall_ns(), self.paused)) is not Action.WAIT:
            if action is Action.RESEND:
                self._publish(self._last_sample, resend=True)
                return
            if action is Action.STEP_UNANSWERED:
                self._lockstep_log.warn(
                    f'lockstep: no answer to the sample at '
                    f'{self.pacer.awaiting_stamp_ns * 1e-9:.3f} s within '
                    f'{self.values["lockstep_timeout_s"]} s; stepping anyway')
            self.step_and_publish()
            if self._wall_ns() >= deadline_ns:
                return

    def _wall_ns(self):
        return self._wall.now().nanoseconds

    def step_and_publish(self):
        sample = self.physics.step()
        self.counters['steps'] += 1
        self._publish(sample)

    def _publish(self, sample, resend=False):
        physics = self.physics
        stamp = time_from_ns(physics.time_ns)
        self.clock_pub.publish(ClockMsg(clock=stamp))
        # before the IMU sample, so that it is in when the sample that fuses it comes; a
        # resend repeats the last reading too (a controller that joined late needs one)
        self._publish_range(resend)
        if sample is None:
            # The IMU latency queue is still filling. States published now would reach only
            # the subscribers that matched early: a controller's standing CoM, averaging
            # them, would differ with who did, and so would a lockstep trial.
            return
        start_ns, end_ns = self._imu_dropout_ns  # a resend is of a published sample
        if start_ns <= sample.stamp_ns < end_ns:
            self.counters['imu_samples_withheld'] += 1
            self.pacer.withheld(self._wall_ns())
        else:
            self.imu_pub.publish(imu_to_msg(sample))
            self._last_sample = sample
            self.pacer.published(sample.stamp_ns, self._wall_ns())
        self.joint_pub.publish(self._joint_states.msg(
            physics.time_ns, *zip(*physics.joint_states().values())))
        if not resend:
            self.fan_pub.publish(self._fan_states.named(
                physics.time_ns, 'effort', physics.fan_thrusts()))
            self.odom_pub.publish(odometry_msg(physics.body_state()))

    def _publish_range(self, resend):
        """When the rangefinder has a reading (100 Hz beside a 250 Hz IMU)."""
        if resend:
            if self._last_range is not None:
                self.range_pub.publish(self._last_range)
            return
        distance = self.physics.range_due()
        if distance is not None:
            cfg = self.physics.config
            self._last_range = range_msg(self.physics.time_ns, distance, cfg.range_min_m,
                                         cfg.range_max_m, contract.RANGE_FIELD_OF_VIEW_RAD)
            self.range_pub.publish(self._last_range)

    def _repeat_range_while_paused(self):
        """Only until the plant is first unpaused: paused later (a trial's end), the streams
        must go quiet, so that a recorder can be seen to have caught up. Not "until the second
        step": with an IMU latency beyond one period the start takes two."""
        if self.paused and self._last_range is not None and not self._ever_run:
            self.range_pub.publish(self._last_range)

    def publish_diagnostics(self):
        rejected = self.counters['rejected_joint_commands'] + self.counters['rejected_fan_commands']
        level = 'WARN' if rejected or self.pacer.counters['lockstep_timeouts'] else 'OK'
        message = 'paused' if self.paused else f'{self.values["pacing"]} pacing'
        if self.emergency_stop:
            level, message = 'WARN', 'emergency stop: fans idle'
        values = {'sim_time_s': f'{self.physics.time_ns * 1e-9:.3f}', **self.counters,
                  **self.pacer.counters}
        self.diagnostics_pub.publish(diagnostic_array(
            self.get_clock().now().to_msg(),
            [('sim_plant', self.get_fully_qualified_name(), level, message, values)]))


def main(args=None):
    run_node(SimPlantNode, args)


if __name__ == '__main__':
    main()
