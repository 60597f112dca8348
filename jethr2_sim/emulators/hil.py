"""Hardware in the loop: the plant's physics behind the devices' own wire protocols.

HilDevices ties a JetHR2Physics to the emulators of the robot's devices, each step:
- Maestro: the pulse on each fan's channel becomes that fan's thrust command through the
  inverse of its calibration curve (config/fans.yaml); no pulse (power-up) or the idle
  pulse is no thrust;
- ODrive: an axis in closed loop moves its joint's target to its input position, through
  the gear ratio, direction and zero offset of config/joints.yaml; the encoder estimates
  and Iq the axes report are the simulated joints' (the emulator's own motion model off);
- then one physics step, and the INS550 sends the IMU sample the step produced (the
  plant's sensor model: noise, bias, latency), seen through the sensor's frame on its mount
  (jethr2_sim.bench_faults), the TFmini-S each range reading when due.
An encoder offset makes an axis report its joint that much away from where it is: a slipped
encoder or a homing gone wrong, for the bench checks to find.
No ROS here: jethr2_sim.hil_node is its node. It lives with the emulators: like them it
speaks the devices' side of jethr2_hw's codecs and calibrations.
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

from jethr2_hw.fans.thrust_curve import load_curves
from jethr2_hw.odrive.cansimple import AxisState
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_msgs_py import contract
from jethr2_msgs_py.contract import STANDARD_GRAVITY
from jethr2_msgs_py.rotations import euler_from_quaternion
from jethr2_msgs_py.samples import ImuSample
from jethr2_sim.bench_faults import ImuFrame
from jethr2_sim.emulators.ins550 import InsState

TFMINI_STRENGTH = 2000  # a good return: the driver takes the distance
FARTHEST_CM = 2**15 - 1  # the distance field is an int16


def ins_state(sample: ImuSample) -> InsState:
    """What the INS550 reports for a REP-145 sample (FLU body in ENU): roll, pitch and
    heading of FRD in NED, gyro and specific force in FRD; the inverse of the driver's
    conversion (jethr2_hw.ins550.protocol.to_imu_sample)."""
    roll, pitch, yaw = euler_from_quaternion(sample.orientation)
    heading = math.degrees(math.pi / 2 - yaw) % 360.0
    wx, wy, wz = (math.degrees(w) for w in sample.angular_velocity)
    ax, ay, az = (a / STANDARD_GRAVITY for a in sample.linear_acceleration)
    return InsState(roll_deg=math.degrees(roll), pitch_deg=-math.degrees(pitch),
                    heading_deg=heading, gyro_deg_s=(wx, -wy, -wz), accel_g=(ax, -ay, -az))


def tfmini_distance_cm(distance_m: float) -> int:
    """The TFmini-S's distance field [cm] for a REP-117 reading: -inf (too close) as 0 cm,
    +inf (no ground within range) as the field's largest distance, NaN as the weak-signal
    code -1."""
    if distance_m == -math.inf:
        return 0
    if distance_m == math.inf:
        return FARTHEST_CM
    if math.isnan(distance_m):
        return -1
    return min(FARTHEST_CM, round(distance_m * 100))


def load_calibrations(joints_path, fans_path) -> tuple[dict[str, Any], dict[str, Any]]:
    """({joint: JointAxis}, {fan: ThrustCurve}) of the robot's config files: the same
    gear ratios, directions and curves the bridges use, inverted here."""
    return (load_joint_axes(joints_path, contract.JOINT_NAMES),
            load_curves(fans_path, contract.FAN_NAMES))


def thrust_of_pulse(curve: Any, pulse_us: float | None) -> float:
    """The thrust [N] a fan makes on a Maestro channel's pulse (None: no pulses): the inverse
    of its curve, nothing at or below the ESC's idle pulse."""
    if pulse_us is None or pulse_us <= curve.idle_pulse_us:
        return 0.0
    return curve.thrust_at(pulse_us)


class HilDevices:
    def __init__(self, physics: Any, ins: Any, odrives: Any, maestro: Any,
                 joint_axes: Mapping[str, Any], fan_channels: Mapping[str, int],
                 curves: Mapping[str, Any], tfmini: Any | None = None,
                 imu_frame: ImuFrame | None = None,
                 encoder_offsets_rad: Mapping[str, float] | None = None):
        self.physics = physics
        self.imu_frame = imu_frame or ImuFrame()
        self.encoder_offsets_rad = dict(encoder_offsets_rad or {})
        self.ins, self.odrives, self.maestro, self.tfmini = ins, odrives, maestro, tfmini
        self.joint_axes = dict(joint_axes)
        self.fan_channels = dict(fan_channels)
        self.curves = dict(curves)
        self.state = InsState()  # level and at rest until the first sample
        self.distance_cm = tfmini_distance_cm(physics.range_measurement())
        self.ins.trajectory = lambda t: self.state  # the frame carries the newest sample
        # a real INS keeps real time, however slowly the host makes the samples
        started = time.monotonic()
        self.ins.clock_s = lambda: time.monotonic() - started
        if tfmini is not None:
            tfmini.trajectory = lambda t: (self.distance_cm, TFMINI_STRENGTH)
        self.odrives.simulate_motion = False
        self._write_joints()

    def fan_thrusts(self) -> dict[str, float]:
        """{fan: thrust [N]} of the pulses on the Maestro now."""
        return {fan: thrust_of_pulse(self.curves[fan], self.maestro.pulse_us(channel))
                for fan, channel in self.fan_channels.items()}

    def step(self) -> ImuSample | None:
        """One IMU period: devices in, physics, devices out. The sample, if one is due."""
        self.physics.set_fan_commands(self.fan_thrusts())
        targets = {}
        with self.odrives.lock:
            for name, joint in self.joint_axes.items():
                axis = self.odrives.axes[joint.node_id]
                if axis.state == AxisState.CLOSED_LOOP_CONTROL:  # it drives its joint
                    targets[name] = joint.to_joint_angle(axis.input_pos)
        if targets:
            self.physics.set_joint_targets(targets)
        sample = self.physics.step()
        self._write_joints()
        self.imu_frame.advance(self.physics.dt)
        if sample is not None:
            sample = self.imu_frame.sense(sample)
            self.state = ins_state(sample)
            self.ins.emit()
        distance = self.physics.range_due()
        if distance is not None and self.tfmini is not None:
            self.distance_cm = tfmini_distance_cm(distance)
            self.tfmini.emit()
        return sample

    def _write_joints(self) -> None:
        states = self.physics.joint_states()
        with self.odrives.lock:
            for name, joint in self.joint_axes.items():
                position, velocity, effort = states[name]
                axis = self.odrives.axes[joint.node_id]
                axis.position = joint.to_motor_turns(
                    position + self.encoder_offsets_rad.get(name, 0.0))
                axis.velocity = joint.to_motor_velocity(velocity)
                axis.iq_measured = axis.iq_setpoint = joint.iq_for_joint_torque(effort)
