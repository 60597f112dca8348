"""Hardware in the loop without ROS: the INS550 frame of a sample comes back through the
driver's own conversion as that sample, and HilDevices moves pulses, CAN positions and
frames between the emulators and the physics."""
import math

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jethr2_hw.fans import maestro
from jethr2_hw.fans.thrust_curve import load_curves
from jethr2_hw.ins550 import protocol
from jethr2_hw.odrive import cansimple as cs
from jethr2_hw.odrive.cansimple import AxisState
from jethr2_hw.odrive.joints import load_joint_axes
from jethr2_msgs_py import contract, resources
from jethr2_msgs_py.contract import STANDARD_GRAVITY
from jethr2_msgs_py.robot_model import load_postures
from jethr2_msgs_py.rotations import quaternion_from_euler
from jethr2_msgs_py.samples import ImuSample
from jethr2_sim.emulators.hil import FARTHEST_CM, HilDevices, ins_state, tfmini_distance_cm
from jethr2_sim.emulators.ins550 import Ins550Emulator
from jethr2_sim.emulators.maestro import MaestroEmulator
from jethr2_sim.emulators.odrive import OdriveEmulator
from jethr2_sim.emulators.stream import RECORD_FRAMES
from jethr2_sim.emulators.tfmini import TfminiEmulator
from jethr2_sim.physics import JetHR2Physics

angles = st.floats(-math.pi + 1e-3, math.pi - 1e-3)
rates = st.floats(-4.0, 4.0)  # rad/s, inside the INS's 300 deg/s
forces = st.floats(-100.0, 100.0)  # m/s^2, inside its 12 g


@settings(max_examples=300)
@given(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), angles,
       st.tuples(rates, rates, rates), st.tuples(forces, forces, forces))
def test_the_frame_of_a_sample_decodes_to_that_sample(roll, pitch, yaw, rate, force):
    sample = ImuSample(0, tuple(quaternion_from_euler(roll, pitch, yaw)), rate, force)
    state = ins_state(sample)
    frame = protocol.decode(protocol.encode(protocol.Ins550Frame(
        state.roll_deg, state.pitch_deg, state.heading_deg, state.gyro_deg_s, state.accel_g,
        0.0, 0.0, 0.0, (0.0, 0.0, 0.0), 0b1111, (0, 0, 0), 0.0, protocol.POLL_SOLUTION)))
    back = protocol.to_imu_sample(frame, 0, protocol.PolledFields())
    dot = abs(float(np.dot(back.orientation, sample.orientation)))
    assert dot == pytest.approx(1.0, abs=1e-7)  # the same rotation (q and -q alike)
    assert back.angular_velocity == pytest.approx(rate, abs=math.radians(protocol.GYRO_SCALE))
    assert back.linear_acceleration == pytest.approx(
        force, abs=protocol.ACCEL_SCALE * STANDARD_GRAVITY)


def test_the_rangefinder_field_of_each_kind_of_reading():
    assert [tfmini_distance_cm(d) for d in (0.423, -math.inf, math.inf, math.nan, 1e6)] == [
        42, 0, FARTHEST_CM, -1, FARTHEST_CM]


class Written:
    """A device that keeps what the INS550 emulator writes."""

    def __init__(self):
        self.frames = []

    def write(self, data):
        self.frames.append(data)
        return len(data)


@pytest.fixture
def hil():
    postures, _ = load_postures(resources.config_path('postures.yaml'))
    physics = JetHR2Physics(resources.urdf_path(), postures['P1'].joint_positions)
    joints = load_joint_axes(resources.config_path('joints.yaml'), contract.JOINT_NAMES)
    bus = can.Bus(interface='virtual', channel='hil-test')
    devices = HilDevices(
        physics, Ins550Emulator(Written()),
        OdriveEmulator(bus, [j.node_id for j in joints.values()]), MaestroEmulator(Written()),
        joints, {fan: i for i, fan in enumerate(contract.FAN_NAMES)},
        load_curves(resources.config_path('fans.yaml'), contract.FAN_NAMES))
    yield devices, physics, joints
    physics.close()
    bus.shutdown()


def test_enabling_the_axes_leaves_the_standing_ankle_torque_alone(hil):
    """odrive_bridge's enable: each axis holds where its encoder reads, then takes the
    posture again. The sum of the ankle efforts, from which the controller estimates the
    CoM while standing, stays what it was (it swung by +-12 N m when the encoder read the
    foot, ankle error included, and holding it moved the foot by that error)."""
    devices, physics, joints = hil

    def ankle_torque():
        states = physics.joint_states()
        return states['left_ankle_pitch'][2] + states['right_ankle_pitch'][2]

    for _ in range(50):
        devices.step()
    standing = ankle_torque()
    for joint in joints.values():
        arbitration, data, _ = cs.set_axis_requested_state(
            joint.node_id, AxisState.CLOSED_LOOP_CONTROL)
        devices.odrives.handle(can.Message(arbitration_id=arbitration, is_extended_id=False,
                                           data=data))
    seen = []
    for _ in range(50):
        devices.step()
        seen.append(ankle_torque())
    posture = load_postures(resources.config_path('postures.yaml'))[0]['P1'].joint_positions
    for name, joint in joints.items():
        devices.odrives.axes[joint.node_id].input_pos = joint.to_motor_turns(posture[name])
    for _ in range(125):
        devices.step()
        seen.append(ankle_torque())
    assert seen == pytest.approx([standing] * len(seen), abs=1.0)  # N m: the sag settling


def test_devices_and_physics_exchange_pulses_positions_and_frames(hil):
    devices, physics, joints = hil
    assert set(devices.fan_thrusts().values()) == {0.0}  # no pulses yet: the fans are off
    curve = devices.curves[contract.WAIST_FRONT_FAN]
    devices.maestro.feed(maestro.set_target(0, curve.pulse_for(20.0)))
    assert devices.fan_thrusts()[contract.WAIST_FRONT_FAN] == pytest.approx(20.0, abs=0.05)
    knee = joints['left_knee']
    axis = devices.odrives.axes[knee.node_id]
    standing = physics.joint_states()['left_knee'][0]
    assert axis.position == pytest.approx(knee.to_motor_turns(standing))  # from the start
    axis.state, axis.input_pos = AxisState.CLOSED_LOOP_CONTROL, knee.to_motor_turns(1.0)
    frames = 0
    for _ in range(250):
        if devices.step() is not None:
            frames += 1
    assert physics.joint_targets['left_knee'] == pytest.approx(1.0)
    assert axis.position == pytest.approx(knee.to_motor_turns(physics.joint_states()['left_knee'][0]))
    assert physics.fan_commands[contract.WAIST_FRONT_FAN] == pytest.approx(20.0, abs=0.05)
    assert len(devices.ins.device.frames) == frames >= 240  # one frame a sample


def test_an_emulator_serving_for_hours_keeps_only_the_newest_records():
    """hil_plant serves its devices as long as it runs: what the stream emulators record of
    the frames they wrote, for tests to read back, is bounded."""
    emulator = TfminiEmulator(Written())
    for _ in range(RECORD_FRAMES + 10):
        emulator.emit()
    assert len(emulator.sent_valid) == RECORD_FRAMES
    assert emulator.sent_valid[0][0] == 10 and emulator.sent_valid[-1][0] == RECORD_FRAMES + 9


def test_an_imu_turned_on_its_mount_or_tipped_by_hand_reads_as_rep_103_says():
    from jethr2_sim.bench_faults import ImuFrame
    level = ImuSample(0, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 9.81))
    assert ImuFrame().sense(level) is level  # nothing turned: the sample as it was
    upside_down = ImuFrame((180.0, 0.0, 0.0)).sense(level)
    assert upside_down.linear_acceleration == pytest.approx((0.0, 0.0, -9.81), abs=1e-9)
    hand = ImuFrame()
    hand.tip_to((0.0, 15.0, 0.0))  # nose down
    hand.advance(0.1)
    moving = hand.sense(level)
    assert moving.angular_velocity[1] == pytest.approx(math.radians(30.0))  # the hand's pace
    for _ in range(10):
        hand.advance(0.1)
    held = hand.sense(level)
    assert held.angular_velocity == pytest.approx((0.0, 0.0, 0.0))
    assert held.linear_acceleration[0] == pytest.approx(-9.81 * math.sin(math.radians(15.0)))
    assert math.degrees(math.asin(2 * held.orientation[1] * held.orientation[3])) == \
        pytest.approx(15.0)
