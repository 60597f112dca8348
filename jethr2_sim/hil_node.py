"""hil_plant: the simulated robot behind its devices' wire protocols (hardware in the loop).

Where sim_plant publishes the sensors and takes the commands as ROS topics, hil_plant
serves them through the emulated devices on pseudo-terminals, so that the hardware stack
flies the simulation unchanged: imu_driver reads the INS550's frames, odrive_bridge
speaks CAN Simple over slcan to the ten axes, fan_bridge writes Maestro pulses,
range_driver reads the TFmini-S. jethr2_sim.emulators.hil.HilDevices does the exchange; this node
steps it in real time (the devices run on the wall clock), and publishes ground_truth/odom
and its diagnostics, stamped on the wall clock as the drivers stamp theirs.
"""
import dataclasses
import math
import os
import tempfile

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType

from jethr2_msgs_py import contract, qos, resources
from jethr2_msgs_py.convert import odometry_msg
from jethr2_msgs_py.node_cli import NodeInfo
from jethr2_msgs_py.params import ParamSpec
from jethr2_msgs_py.robot_model import DEFAULT_POSTURE, POSTURES, load_postures
from jethr2_msgs_py.ros_node import LeanNode, declare_parameters, diagnostic_array, run_node
from jethr2_sim.bench_faults import ImuFrame
from jethr2_sim.emulators.hil import HilDevices, load_calibrations
from jethr2_sim.emulators.ins550 import Ins550Emulator
from jethr2_sim.emulators.maestro import MaestroEmulator
from jethr2_sim.emulators.odrive import OdriveEmulator
from jethr2_sim.emulators.pty_device import PtyDevice
from jethr2_sim.emulators.slcan import SlcanDevice
from jethr2_sim.emulators.tfmini import TfminiEmulator
from jethr2_sim.pacing import Action, Pacer
from jethr2_sim.physics import PLANT_PARAMETERS, JetHR2Physics, plant_config

DEVICE_DIR = os.path.join(tempfile.gettempdir(), 'jethr2_hil')
NODE_PARAMETERS = (
    ParamSpec('ins550_link', os.path.join(DEVICE_DIR, 'ins550'),
              "where the INS550's pty appears (imu_driver's port)"),
    ParamSpec('maestro_link', os.path.join(DEVICE_DIR, 'maestro'),
              "where the Maestro's pty appears (fan_bridge's port)"),
    ParamSpec('tfmini_link', os.path.join(DEVICE_DIR, 'tfmini'),
              "where the TFmini-S's pty appears (range_driver's port)"),
    ParamSpec('slcan_link', os.path.join(DEVICE_DIR, 'can0'),
              "where the slcan adapter's pty appears (odrive_bridge's can_channel)"),
    ParamSpec('maestro_channels', [0, 1, 2, 3],
              f'Maestro channel of each fan, in the order {", ".join(contract.FAN_NAMES)}'),
    ParamSpec('joints_file', 'joints.yaml', 'ODrive axes of the joints: a path or a name in config/'),
    ParamSpec('calibration_file', 'fans.yaml', 'thrust vs pulse tables: a path or a name in config/'),
    ParamSpec('posture', DEFAULT_POSTURE, 'posture the robot starts standing in',
              choices=POSTURES),
    ParamSpec('postures_file', 'postures.yaml', 'posture table: a path or a name in config/'),
    ParamSpec('seed', 0, 'seed of every random draw (noise, biases)', 0, 2**31 - 1),
    ParamSpec('fan_pack_voltage_v', 49.0, "the fan pack's voltage, read by the Maestro's "
              'input fan_pack_channel through a divider of fan_pack_divider_ratio', 0.0, 60.0,
              unit='V'),
    ParamSpec('fan_pack_channel', 4, 'Maestro analog input the fan pack divider is wired to',
              0, 11),
    ParamSpec('fan_pack_divider_ratio', 11.0, 'pack voltage over the voltage on that input',
              1.0, 100.0),
    ParamSpec('motor_pack_voltage_v', 24.5, 'the motor pack (6S) as each ODrive reports its bus '
              'voltage', 0.0, 60.0, unit='V'),
)
# What a bench test does to the robot (jethr2_sim.bench_faults); nothing by default.
BENCH_PARAMETERS = (
    ParamSpec('imu_mount_rpy_deg', [0.0, 0.0, 0.0], "the INS550's mounting rotation against "
              'base_link (roll, pitch, yaw) that the drivers do not know of', unit='deg'),
    ParamSpec('motor_error_joint', '', 'a joint whose ODrive axis has a motor error '
              '(DRV_FAULT) from the start; empty: none', choices=('', *contract.JOINT_NAMES)),
    ParamSpec('encoder_offset_joint', '', 'a joint whose encoder reads encoder_offset_deg away '
              'from where the joint is; empty: none', choices=('', *contract.JOINT_NAMES)),
    ParamSpec('encoder_offset_deg', 0.0, 'that encoder error', -360.0, 360.0, unit='deg'),
)
# Set at run time: the robot tipped by hand (the mounting-sign test).
HAND_TILT = ParamSpec('hand_tilt_rpy_deg', [0.0, 0.0, 0.0], 'rotation a person gives the robot '
                      'by hand about its own axes (roll, pitch, yaw), reached at 30 deg/s; the '
                      'IMU alone feels it', unit='deg')
MOTOR_ERROR_BITS = 0x8  # DRV_FAULT
DIAGNOSTICS_PERIOD_S = 1.0


class HilPlantNode(LeanNode):
    INFO = NodeInfo(
        'hil_plant', __doc__.split('\n')[0].partition(': ')[2],
        (*NODE_PARAMETERS, *BENCH_PARAMETERS, HAND_TILT, *PLANT_PARAMETERS),
        publishes=((contract.TOPIC_GROUND_TRUTH, 'nav_msgs/Odometry', 'base_link in the world'),
                   (contract.TOPIC_DIAGNOSTICS, 'diagnostic_msgs/DiagnosticArray', '1 Hz')))

    def __init__(self, **node_options):
        super().__init__('hil_plant', **node_options)
        values = declare_parameters(self, NODE_PARAMETERS + BENCH_PARAMETERS + PLANT_PARAMETERS)
        declare_parameters(self, (HAND_TILT,), read_only=False)
        self.values = values
        channels = list(values['maestro_channels'])
        if len(channels) != len(contract.FAN_NAMES) or len(set(channels)) != len(channels):
            raise ValueError(f'maestro_channels needs {len(contract.FAN_NAMES)} distinct channels')
        postures, _ = load_postures(resources.config_path(values['postures_file']))
        joints, curves = load_calibrations(resources.config_path(values['joints_file']),
                                           resources.config_path(values['calibration_file']))
        self.physics = JetHR2Physics(
            resources.urdf_path(), postures[values['posture']].joint_positions,
            plant_config(values), seed=values['seed'])
        for name in ('ins550_link', 'maestro_link', 'tfmini_link', 'slcan_link'):
            os.makedirs(os.path.dirname(values[name]) or '.', exist_ok=True)
        self.ins_device = PtyDevice(values['ins550_link'])
        self.maestro_device = PtyDevice(values['maestro_link'])
        self.tfmini_device = PtyDevice(values['tfmini_link'])
        self.can_device = SlcanDevice(values['slcan_link'])
        self.maestro = MaestroEmulator(self.maestro_device)
        self.odrives = OdriveEmulator(self.can_device, [j.node_id for j in joints.values()])
        self.odrives.vbus_v = values['motor_pack_voltage_v']
        if values['motor_error_joint']:
            self.odrives.inject_motor_error(joints[values['motor_error_joint']].node_id,
                                            MOTOR_ERROR_BITS)
        self.maestro.inputs[values['fan_pack_channel']] = (
            lambda: values['fan_pack_voltage_v'] / values['fan_pack_divider_ratio'])
        offsets = ({values['encoder_offset_joint']: math.radians(values['encoder_offset_deg'])}
                   if values['encoder_offset_joint'] else {})
        self.imu_frame = ImuFrame(values['imu_mount_rpy_deg'])
        self.devices = HilDevices(
            self.physics, Ins550Emulator(self.ins_device), self.odrives, self.maestro, joints,
            dict(zip(contract.FAN_NAMES, channels)), curves,
            TfminiEmulator(self.tfmini_device), self.imu_frame, offsets)
        self.add_post_set_parameters_callback(self.on_parameters_set)
        self.pacer = Pacer('realtime', self.physics.imu_period_ns, 0, 0)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.steps = 0

        self.odom_pub = self.create_publisher(Odometry, contract.TOPIC_GROUND_TRUTH, qos.PUBLISH)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, 10)
        # once an IMU period: each wake-up of the executor costs, and the steps keep to
        # the pacer's real-time grid, only a fixed phase behind it
        self.create_timer(self.physics.imu_period_ns * 1e-9, self.pace, clock=self._wall)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=self._wall)
        self.maestro.start()
        self.odrives.start()

    def on_parameters_set(self, parameters):
        for parameter in parameters:
            if parameter.name == HAND_TILT.name:
                self.imu_frame.tip_to(parameter.value)
                self.get_logger().info(f'tipped by hand to {list(parameter.value)} deg')

    def destroy_node(self):
        self.maestro.stop()
        self.odrives.stop()
        for device in (self.ins_device, self.maestro_device, self.tfmini_device):
            device.close()
        self.can_device.shutdown()
        self.physics.close()
        super().destroy_node()

    def pace(self):
        while self.pacer.poll(self._wall.now().nanoseconds, paused=False) is not Action.WAIT:
            sample = self.devices.step()
            self.steps += 1
            if sample is not None:
                self.pacer.published(sample.stamp_ns, self._wall.now().nanoseconds)
            # stamped when measured, as a motion-capture system would: the drivers stamp the
            # devices' data on the same clock as it arrives
            self.odom_pub.publish(odometry_msg(dataclasses.replace(
                self.physics.body_state(), stamp_ns=self.get_clock().now().nanoseconds)))

    def publish_diagnostics(self):
        values = {'sim_time_s': f'{self.physics.time_ns * 1e-9:.3f}', 'steps': self.steps,
                  'ins550': self.values['ins550_link'], 'maestro': self.values['maestro_link'],
                  'tfmini': self.values['tfmini_link'], 'slcan': self.values['slcan_link'],
                  'can_frames_received': self.odrives.frames_received,
                  **{f'thrust_{fan}_n': f'{thrust:.2f}'
                     for fan, thrust in self.devices.fan_thrusts().items()}}
        self.diagnostics_pub.publish(diagnostic_array(
            self.get_clock().now().to_msg(),
            [('hil_plant', self.get_fully_qualified_name(), 'OK', 'real time, devices on ptys',
              values)]))


def main(args=None):
    run_node(HilPlantNode, args)


if __name__ == '__main__':
    main()
