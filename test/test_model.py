"""The force model (eqs. 1-3) against hand-worked cases and an independent r x F sum, and
the pitch- and roll-torque bounds against hand-worked and brute-force optima."""
import dataclasses
import json
import math

import numpy as np
import pytest

from jethr2_control import torque_bounds
from jethr2_control.model import (
    ForceModelParameters,
    _fan_roll_terms,
    _tvc_range_at,
    fan_out_limit,
    net_wrench,
    pitch_torque,
    pitch_torque_bounds,
    roll_torque_bounds,
)
from jethr2_msgs_py.contract import GRAVITY

SIMPLE = ForceModelParameters(mass=17.0, waist_fan_spacing=0.3, foot_fan_spacing=0.2,
                              com=(0.0, -0.25), foot_fan=(0.0, -0.6),
                              foot_pitch_range=(-math.pi / 2, math.pi / 2))


def rxf_wrench(params, thrusts, angles, body_pitch):
    """Sum of r x F over the four fans at their REP-103 positions, then to the world."""
    x_c, z_c = params.com
    p_fx, p_fz = params.foot_fan
    com = np.array([x_c, 0.0, z_c])
    fans = [((params.waist_fan_spacing / 2, 0, 0), 0.0), ((-params.waist_fan_spacing / 2, 0, 0), 0.0),
            ((p_fx, params.foot_fan_spacing / 2, p_fz), angles[0]),
            ((p_fx, -params.foot_fan_spacing / 2, p_fz), angles[1])]
    force, torque = np.zeros(3), np.zeros(3)
    for (position, angle), thrust in zip(fans, thrusts):
        f = thrust * np.array([math.sin(angle), 0.0, math.cos(angle)])
        force += f
        torque += np.cross(np.array(position) - com, f)
    c, s = math.cos(body_pitch), math.sin(body_pitch)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return rot @ force - [0, 0, params.mass * GRAVITY], rot @ torque


def test_hover_with_the_com_over_the_fans_has_no_torque():
    force, torque = net_wrench(SIMPLE, 41.7, 41.7, 41.7, 41.7, 0.0, 0.0, 0.0)
    assert force == pytest.approx([0.0, 0.0, 4 * 41.7 - 17.0 * GRAVITY])
    assert torque == pytest.approx([0.0, 0.0, 0.0])


def test_feet_tilted_forward_pitch_the_nose_up():
    # T_y3 = -(f_L sin + f_R sin)(z_c - p_fz) = -(2 * 40 * 0.5) * 0.35 = -14 N m
    assert pitch_torque(SIMPLE, 0, 0, 40, 40, math.radians(30), math.radians(30)) == pytest.approx(-14.0)


def test_the_rear_fan_pitches_the_nose_down():
    # T_y1 = f_B (L/2 + x_c) = 10 * 0.15
    assert pitch_torque(SIMPLE, 0, 10, 0, 0, 0, 0) == pytest.approx(1.5)


def test_left_foot_ahead_yaws_clockwise_and_more_lift_on_the_left_rolls_right():
    _, torque = net_wrench(SIMPLE, 0, 0, 30, 0, math.pi / 2, 0.0, 0.0)
    assert torque[2] == pytest.approx(-0.1 * 30)  # left foot at +y, force +x
    _, torque = net_wrench(SIMPLE, 0, 0, 30, 20, 0.0, 0.0, 0.0)
    assert torque[0] == pytest.approx(0.1 * 10)  # positive roll: left side up


def test_body_pitch_turns_the_thrust_forward():
    force, _ = net_wrench(SIMPLE, 50, 50, 50, 50, 0, 0, math.radians(30))
    assert force[0] == pytest.approx(200 * 0.5) and force[2] == pytest.approx(
        200 * math.cos(math.radians(30)) - 17 * GRAVITY)


@pytest.mark.parametrize('seed', range(5))
def test_equations_match_an_independent_r_cross_f_sum(seed):
    rng = np.random.default_rng(seed)
    params = ForceModelParameters(17.0, 0.3, 0.2, (0.025, -0.243), (0.02, -0.61), (-1.2, 1.5))
    thrusts = rng.uniform(0, 50, 4)
    angles = rng.uniform(-1, 1, 2)
    pitch = rng.uniform(-0.5, 0.5)
    expected = rxf_wrench(params, thrusts, angles, pitch)
    got = net_wrench(params, *thrusts, *angles, pitch)
    assert got[0] == pytest.approx(expected[0]) and got[1] == pytest.approx(expected[1])


@pytest.fixture(scope='module')
def posture_params():
    return {name: torque_bounds.parameters(name) for name in torque_bounds.POSTURES}


def test_dt_bound_at_level_pitch_by_hand(posture_params):
    p = posture_params['P1']
    x_c, _ = p.com
    half = p.waist_fan_spacing / 2
    # max: rear and both feet at 50 N, the front fan gives the rest of the weight
    expected_max = (50 * (half + x_c) + 100 * (x_c - p.foot_fan[0])
                    - (p.mass * GRAVITY - 150) * (half - x_c))
    assert pitch_torque_bounds(p, 'dt', 0.0)[1] == pytest.approx(expected_max, abs=1e-9)


@pytest.mark.slow  # a fine sweep of the force model, 2 s each
@pytest.mark.parametrize('name', ['P1', 'P2', 'P3'])
def test_tvc_bounds_exceed_dt_bounds_at_every_pitch(posture_params, name):
    for deg in range(-30, 31, 5):
        dt_min, dt_max = pitch_torque_bounds(posture_params[name], 'dt', math.radians(deg))
        tvc_min, tvc_max = pitch_torque_bounds(posture_params[name], 'tvc', math.radians(deg))
        assert tvc_max > dt_max and tvc_min < dt_min, deg


@pytest.mark.slow  # a fine sweep of the force model, 2 s each
@pytest.mark.parametrize('deg', [-20, 0, 12])
def test_tvc_bound_is_the_optimum_to_a_hundredth(posture_params, deg):
    p = posture_params['P3']
    pitch = math.radians(deg)
    tau_min, tau_max = pitch_torque_bounds(p, 'tvc', pitch)
    dense = [_tvc_range_at(p, pitch, phi) for phi in np.linspace(*p.foot_pitch_range, 40001)]
    dense = [r for r in dense if r]
    assert tau_max == pytest.approx(max(r[1] for r in dense), abs=0.01)
    assert tau_min == pytest.approx(min(r[0] for r in dense), abs=0.01)
    # no feasible random command exceeds the bounds
    rng = np.random.default_rng(1)
    for _ in range(2000):
        f_w, f_f = rng.uniform(0, 50, 2)
        phi = rng.uniform(*p.foot_pitch_range)
        lift = 2 * f_w * math.cos(pitch) + 2 * f_f * math.cos(pitch + phi)
        if lift >= p.mass * GRAVITY:
            tau = pitch_torque(p, f_w, f_w, f_f, f_f, phi, phi)
            assert tau_min - 1e-9 <= tau <= tau_max + 1e-9


def test_no_bounds_when_the_fans_cannot_hold_the_weight(posture_params):
    assert pitch_torque_bounds(posture_params['P1'], 'dt', math.radians(40)) is None


def test_cli_json_and_spacing(capsys):
    assert torque_bounds.main(['--posture', 'P1', '--method', 'tvc', '--pitch-deg', '5', '--json']) == 0
    printed = json.loads(capsys.readouterr().out)
    assert set(printed) == {'tau_min', 'tau_max'} and printed['tau_min'] < 0 < printed['tau_max']
    torque_bounds.main(['--method', 'dt', '--json'])
    default = json.loads(capsys.readouterr().out)
    torque_bounds.main(['--method', 'dt', '--json', '--waist-fan-spacing', '0.9'])
    wide = json.loads(capsys.readouterr().out)
    assert wide['tau_max'] > 2 * default['tau_max']  # DT needs a wider waist to compete


@pytest.mark.slow
def test_plot_writes_fig5_and_prints_ratios(tmp_path, capsys, monkeypatch):
    # the pitches the ratio table prints, not the figure's fine grid: the same code, 5x faster
    monkeypatch.setattr(torque_bounds, 'PLOT_PITCH_DEG', np.array([-30.0, -15.0, 0.0, 15.0, 30.0]))
    assert torque_bounds.main(['--plot', str(tmp_path / 'fig5.png')]) == 0
    assert (tmp_path / 'fig5.png').stat().st_size > 10_000
    assert 'TVC/DT max' in capsys.readouterr().out


def test_roll_bounds_of_the_foot_fans_thrust_difference_by_hand(robot_model, postures):
    """Level, the weight needs 166.8 N: waist fans and one foot fan at 50 N, the other foot
    fan at the rest; the roll torque is L_f / 2 times the difference."""
    weight = robot_model.total_mass * 9.81
    low, high = roll_torque_bounds(robot_model, postures['P1'], 'dt', 0.0)
    assert high == pytest.approx(0.1 * (50.0 - (weight - 150.0)), abs=1e-6)
    assert low == pytest.approx(-high)
    tilted = roll_torque_bounds(robot_model, postures['P1'], 'dt', math.radians(30))
    assert tilted[1] < high  # tilted, more of the thrust goes to holding the weight
    assert roll_torque_bounds(robot_model, postures['P1'], 'dt', math.radians(60)) is None


def test_a_hip_rolled_outward_rolls_the_body_the_other_way(robot_model, postures):
    """The swung-out leg moves the CoM towards it further than the tilted thrust pushes
    back: the left hip rolled out makes a negative roll torque (README, roll control)."""
    joints = dict(postures['P1'].joint_positions)
    joints['left_hip_roll'] = math.radians(10)
    torque, _ = _fan_roll_terms(robot_model, joints, 0.0)
    assert torque.sum() * 41.7 == pytest.approx(-1.9, abs=0.1)


def test_torque_bounds_roll_cli(capsys):
    assert torque_bounds.main(['--axis', 'roll', '--method', 'dt', '--json']) == 0
    assert json.loads(capsys.readouterr().out) == {'tau_min': -3.32, 'tau_max': 3.32}
    with pytest.raises(SystemExit):
        torque_bounds.main(['--axis', 'roll', '--method', 'tvc'])


def test_a_lost_waist_fan_leaves_the_feet_vectoring_against_the_other_one(capsys):
    postures, model = torque_bounds.robot()
    front = fan_out_limit(model, postures['P0'], 'waist_front_fan')
    rear = fan_out_limit(model, postures['P0'], 'waist_rear_fan')
    assert front.lift_n == pytest.approx(rear.lift_n, abs=0.5)  # the robot is symmetric
    # by hand: the rear fan's 50 N at 0.15 m behind the CoM, against the foot fans' push
    # 0.41 m below it: sin(theta) = 50 * 0.15 / (0.41 * 100), lift 50 + 100 cos(theta)
    assert 140.0 < front.lift_n < 150.0 and front.horizontal_n > 15.0
    assert all(pitch > 5.0 for pitch in front.foot_pitch_deg.values())  # toes down, forward
    weight = model.total_mass * GRAVITY
    speed = front.touchdown_speed(model.total_mass, 1.0)
    assert speed == pytest.approx(math.sqrt(2 * (GRAVITY - front.lift_n / model.total_mass)))
    assert dataclasses.replace(front, lift_n=weight).touchdown_speed(model.total_mass, 1.0) == 0.0


def test_a_lost_foot_fan_leaves_only_the_waist_fans_level():
    postures, model = torque_bounds.robot()
    for fan, other in (('left_foot_fan', 'right_foot_fan'), ('right_foot_fan', 'left_foot_fan')):
        limit = fan_out_limit(model, postures['P0'], fan)
        # the other foot fan rolls the robot and nothing at y = 0 can hold that
        assert limit.thrusts_n[other] == pytest.approx(0.0, abs=1e-6)
        assert limit.lift_n == pytest.approx(100.0, abs=0.5)
    with pytest.raises(ValueError, match='unknown fan'):
        fan_out_limit(model, postures['P0'], 'tail_fan')


def test_cli_fan_out_table_and_json(capsys):
    assert torque_bounds.main(['--fan-out', 'left_foot_fan', '--posture', 'P0', '--json']) == 0
    [row] = json.loads(capsys.readouterr().out)
    assert row['lost'] == 'left_foot_fan' and row['touchdown_speed_m_s'] > 2.0
    with pytest.raises(SystemExit):
        torque_bounds.main(['--fan-out', 'tail_fan'])
