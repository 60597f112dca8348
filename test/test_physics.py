"""The PyBullet backend: the robot stands, the IMU obeys REP-145, the fans obey their
model, the paper's error sources do what they say, and a seed reproduces a run."""
import math

import numpy as np
import pytest

from jethr2_msgs_py import contract, resources
from jethr2_msgs_py.params import defaults
from jethr2_msgs_py.rotations import euler_from_quaternion, quaternion_from_euler, rotation_matrix
from jethr2_sim.physics import (
    BUILDS,
    PLANT_PARAMETERS,
    FanModel,
    JetHR2Physics,
    PlantConfig,
    plant_config,
)

QUIET = dict(gyro_noise_rad_s=0.0, accel_noise_m_s2=0.0, orientation_noise_rad=0.0,
             gyro_bias_rad_s=0.0, accel_bias_m_s2=0.0)


@pytest.fixture
def physics(postures):
    created = []

    def make(seed=0, **overrides):
        sim = JetHR2Physics(resources.urdf_path(), postures['P1'].joint_positions,
                            PlantConfig.as_built(**overrides), seed=seed)
        created.append(sim)
        return sim
    yield make
    for sim in created:
        sim.close()


def run(sim, seconds):
    samples = [sim.step() for _ in range(round(seconds * sim.config.imu_rate_hz))]
    return [s for s in samples if s is not None]


def test_stands_still_in_the_posture_and_the_imu_reads_gravity(physics):
    sim = physics(**QUIET)
    start = sim.body_state()
    samples = run(sim, 1.0)
    end = sim.body_state()
    assert np.allclose(start.position, end.position, atol=1e-3)
    roll, pitch, _ = euler_from_quaternion(end.orientation)
    assert abs(roll) < math.radians(0.5) and abs(pitch) < math.radians(0.5)
    accel = np.array(samples[-1].linear_acceleration)
    assert accel == pytest.approx([0.0, 0.0, 9.81], abs=0.05)  # REP-145: +g on z at rest
    assert np.abs(samples[-1].angular_velocity).max() < 1e-3
    joints = sim.joint_states()
    assert set(joints) == set(contract.JOINT_NAMES)


def test_imu_latency_delays_samples_and_stamps_are_measurement_times(physics):
    sim = physics(imu_latency_s=0.008)
    assert sim.step() is None and sim.step() is None
    third = sim.step()
    assert third.stamp_ns == sim.imu_period_ns  # measured one period in, published two later
    assert sim.time_ns == 3 * sim.imu_period_ns


def test_fan_lag_is_first_order():
    fans = FanModel(0.08, {})
    for _ in range(80):
        thrust = fans.step({contract.WAIST_FRONT_FAN: 10.0}, 0.001)
    assert thrust[contract.WAIST_FRONT_FAN] == pytest.approx(10 * (1 - math.exp(-1)), rel=0.01)
    assert FanModel(0.0, {contract.LEFT_FOOT_FAN: 0.1}).step(
        {contract.LEFT_FOOT_FAN: 10.0}, 0.001)[contract.LEFT_FOOT_FAN] == pytest.approx(11.0)


def test_equal_thrust_lifts_off_and_the_com_offset_dives(physics):
    """With all fans equal and no vectoring, the CoM ahead of the fans' centre dives the
    robot nose down (the paper's 'off' condition); a larger offset dives faster."""
    pitches = []
    for offset in (0.0, 0.03):
        sim = physics(com_offset_m=(offset, 0.0, 0.0), ankle_position_error_deg=0.0, **QUIET)
        sim.set_fan_commands({name: 48.0 for name in contract.FAN_NAMES})
        z0 = sim.body_state().position[2]
        run(sim, 0.4)  # liftoff comes at about 0.2 s; later the dive ends on the ground
        body = sim.body_state()
        assert body.position[2] > z0 + 0.02
        pitches.append(euler_from_quaternion(body.orientation)[1])
    assert 0 < pitches[0] < pitches[1]


def test_a_tilted_foot_fan_axis_leans_only_the_foot_fans_thrust(physics):
    """foot_fan_tilt_deg leans the foot fans' thrust axis about the foot's y axis by that
    angle; the waist fans push along their own axis. Each fan's force is its thrust."""
    sim = physics(foot_fan_tilt_deg=10.0, **QUIET)
    sim.set_fan_commands({name: 30.0 for name in contract.FAN_NAMES})
    run(sim, 0.1)
    applied = []
    sim._p.applyExternalForce = lambda body, link, force, pos, frame: applied.append(
        (link, np.array(force)))
    sim.step()
    by_link = {link: force for link, force in applied[-len(contract.FAN_NAMES):]}
    thrusts = sim.fan_thrusts()
    for name in contract.FAN_NAMES:
        force = by_link[sim.link_index[name]]
        _, orientation = sim.link_pose(name)
        local = np.array(rotation_matrix(orientation)).T @ force
        tilt = 10.0 if name in (contract.LEFT_FOOT_FAN, contract.RIGHT_FOOT_FAN) else 0.0
        assert np.linalg.norm(force) == pytest.approx(thrusts[name], rel=0.01)
        assert math.degrees(math.atan2(local[0], local[2])) == pytest.approx(tilt, abs=0.05)
        assert local[1] == pytest.approx(0.0, abs=1e-3 * thrusts[name])  # pose read a step on


def test_ankle_error_makes_the_robot_spin(physics):
    yaws = {}
    for error in (0.0, 4.0):
        sim = physics(ankle_position_error_deg=error, fan_thrust_error=[0, 0, 0, 0], **QUIET)
        sim.set_fan_commands({name: 48.0 for name in contract.FAN_NAMES})
        run(sim, 0.4)
        yaws[error] = euler_from_quaternion(sim.body_state().orientation)[2]
    # left ankle ahead: its thrust tilts forward at +y, a clockwise (negative) yaw torque
    assert abs(yaws[0.0]) < math.radians(1.0)
    assert yaws[4.0] < -math.radians(3.0)


def test_rotor_reaction_torque_turns_the_body_against_the_rotor(physics):
    sim = physics(ankle_position_error_deg=0.0, fan_thrust_error=[0, 0, 0, 0],
                  fan_spin_direction=[1, 1, 1, 1], fan_reaction_torque_m=0.05, **QUIET)
    sim.set_fan_commands({name: 48.0 for name in contract.FAN_NAMES})
    run(sim, 0.3)  # soon after liftoff, before the yaw wraps past 180 deg
    assert euler_from_quaternion(sim.body_state().orientation)[2] < -math.radians(10)


def test_a_seed_reproduces_a_run_and_another_seed_does_not(physics):
    def imu_trace(seed):
        sim = physics(seed=seed)
        sim.set_fan_commands({name: 30.0 for name in contract.FAN_NAMES})
        return [s.angular_velocity for s in run(sim, 0.2)]
    assert imu_trace(3) == imu_trace(3)
    assert imu_trace(3) != imu_trace(4)


def test_plant_config_checks_per_fan_lists():
    values = defaults(PLANT_PARAMETERS)
    assert plant_config(values).fan_spin_direction[contract.WAIST_REAR_FAN] == -1
    with pytest.raises(ValueError, match='fan_thrust_error needs 4 values'):
        plant_config({**values, 'fan_thrust_error': [0.0]})


def range_link_height(sim):
    return sim.link_pose(contract.RANGE_FRAME)[0][2]


def test_the_rangefinder_measures_along_its_beam_to_the_ground(physics):
    sim = physics(range_noise_m=0.0)
    standing = range_link_height(sim)
    assert 0.3 < standing < 1.0  # under the pelvis, the robot standing
    assert sim.range_measurement() == pytest.approx(standing, abs=0.005)  # whole cm
    for roll_deg in (20.0, -35.0):  # tilted: the slant range, longer than the height
        sim.set_base_pose((0.0, 0.0, 2.0), quaternion_from_euler(math.radians(roll_deg), 0, 0))
        height = range_link_height(sim)
        assert sim.range_measurement() == pytest.approx(
            height / math.cos(math.radians(roll_deg)), abs=0.006)
    sim.set_base_pose((0.0, 0.0, 2.0), (1.0, 0.0, 0.0, 0.0))  # upside down: the beam sees sky
    assert sim.range_measurement() == math.inf
    sim.set_base_pose((0.0, 0.0, 30.0), (0.0, 0.0, 0.0, 1.0))  # beyond 12 m
    assert sim.range_measurement() == math.inf
    sim.set_base_pose((0.0, 0.0, 0.1), (0.0, 0.0, 0.0, 1.0))  # sensor a few cm off the floor
    assert sim.range_measurement() == -math.inf


def test_rangefinder_noise_has_its_sigma_and_leaves_the_imu_draws_alone(physics):
    noisy = physics(range_noise_m=0.02)
    readings = np.array([noisy.range_measurement() for _ in range(2000)])
    assert readings.std() == pytest.approx(0.02, rel=0.15)
    assert readings.mean() == pytest.approx(range_link_height(noisy), abs=0.003)
    # the IMU sees the same noise whether or not the rangefinder was read in between
    quiet = physics(range_noise_m=0.02)
    assert run(noisy, 0.2) == run(quiet, 0.2)


def test_a_build_sets_the_errors_left_at_their_defaults_only():
    paper = plant_config({**defaults(PLANT_PARAMETERS), 'build': 'paper'})
    assert paper.com_offset_m == tuple(BUILDS['paper']['com_offset_m'])
    assert paper.ankle_backlash_deg == BUILDS['paper']['ankle_backlash_deg']
    mine = plant_config({**defaults(PLANT_PARAMETERS), 'build': 'paper',
                         'com_offset_m': [0.02, 0.0, 0.0]})
    assert mine.com_offset_m == (0.02, 0.0, 0.0)  # given explicitly: it wins
    assert mine.ankle_position_error_deg == BUILDS['paper']['ankle_position_error_deg']
    nominal = plant_config(defaults(PLANT_PARAMETERS))
    assert nominal.com_offset_m == (0.005, 0.0, 0.0) and nominal.ankle_backlash_deg == 0.0


def test_the_ankles_drives_read_the_command_and_holding_it_moves_no_foot(physics):
    """The ankle error and play lie between the drive and the foot: the drive's encoder
    reads the commanded angle, the foot sits the error away, and a drive told to hold where
    it reads (an ODrive entering closed loop) leaves the foot where it is."""
    sim = physics(ankle_position_error_deg=2.0, ankle_backlash_deg=1.0, **QUIET)
    run(sim, 0.5)
    ankles = ('left_ankle_pitch', 'right_ankle_pitch')
    read = {name: sim.joint_states()[name][0] for name in ankles}
    for name in ankles:
        assert read[name] == pytest.approx(sim.joint_targets[name], abs=math.radians(0.1))
    feet = [s[0] for s in sim._p.getJointStates(sim.robot, [sim.joint_index[n] for n in ankles])]
    assert math.degrees(feet[0] - feet[1]) == pytest.approx(2.0, abs=0.1)  # left minus right
    sim.set_joint_targets(read)
    run(sim, 0.2)
    after = [s[0] for s in sim._p.getJointStates(sim.robot, [sim.joint_index[n] for n in ankles])]
    assert after == pytest.approx(feet, abs=math.radians(0.05))


def test_ankle_play_holds_the_foot_until_the_command_takes_it_up(physics):
    sim = physics(ankle_backlash_deg=2.0, ankle_position_error_deg=0.0)
    name = 'right_ankle_pitch'
    start = sim.joint_targets[name]
    held = []
    for offset_deg in (0.0, 0.8, -0.8, 3.0, 2.5):
        sim.set_joint_targets({name: start + math.radians(offset_deg)})
        held.append(math.degrees(sim._ankle_output[name] - start))
    # +-0.8 deg stays inside the 1 deg half-play; 3 deg drags the foot to 2; 2.5 leaves it
    assert held == pytest.approx([0.0, 0.0, 0.0, 2.0, 2.0])


def test_joint_commands_act_after_the_latency(physics):
    sim = physics(joint_latency_s=0.02)
    name = 'left_knee'
    sim.set_joint_targets({name: sim.joint_targets[name] + 0.1})
    for _ in range(4):  # 16 ms: not yet
        sim.step()
    assert sim._pending_targets
    for _ in range(2):  # by 24 ms
        sim.step()
    assert not sim._pending_targets


def test_a_heavier_robot_needs_more_thrust_to_leave_the_ground(physics):
    """48 N a fan lifts the nominal robot within a second, not one 10 % heavier."""
    climbed = {}
    for mass_error in (0.0, 0.1):
        sim = physics(mass_error=mass_error, fan_thrust_error=[0.0] * 4, **QUIET)
        sim.set_fan_commands({name: 48.0 for name in contract.FAN_NAMES})
        z0 = sim.body_state().position[2]
        run(sim, 1.0)
        climbed[mass_error] = sim.body_state().position[2] - z0
    assert climbed[0.0] > 0.1
    assert climbed[0.1] < 0.01

