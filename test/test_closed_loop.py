"""The paper's strategy against the plant, without ROS (jethr2_trials.offline): the issue's
flight acceptance with as-built disturbances, quickly, for several seeds."""
import numpy as np
import pytest

from jethr2_control.supervisor import Phase
from jethr2_msgs_py.robot_model import PAPER_POSTURE
from jethr2_trials.offline import fly
from jethr2_trials.paper_experiment import PAPER_CONTROLLER

PAPER = {'mission': 'paper', **PAPER_CONTROLLER}


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_both_loops_fly_stably(seed):
    trial = fly('pitch_yaw', duration_s=3.0, seed=seed, control=PAPER)
    assert trial.liftoff_t is not None and trial.liftoff_t < 1.0
    after = trial.after_liftoff()
    within_2s = after & (trial.t <= trial.liftoff_t + 2.0)
    assert trial.height[within_2s].max() >= 1.0
    assert np.abs(trial.pitch[after]).max() <= 5.0
    assert np.abs(trial.yaw[after]).max() <= 10.0
    # the feet move smoothly: no chatter from the D terms (the ankle turns 3.3 deg/sample)
    for foot in (trial.foot_left, trial.foot_right):
        assert np.std(np.diff(foot[after])) < 1.0


def test_the_paths_between_plant_and_controller_carry_what_they_return():
    """imu_path and fan_path stand for a driver and a bridge: the controller sees what the
    first returns, the fans get what the second returns."""
    seen, sent = [], []

    def imu_path(sample):
        seen.append(sample.stamp_ns)
        return sample

    def fan_path(thrusts, time_ns):
        sent.append(time_ns)
        return {fan: 0.0 for fan in thrusts}  # a bridge that never lets a fan run
    trial = fly('pitch_yaw', duration_s=1.5, seed=0, control=PAPER, imu_path=imu_path,
                fan_path=fan_path)
    assert trial.liftoff_t is None and np.abs(trial.height).max() < 0.01
    assert len(seen) >= 1.5 * 250 and sent == sorted(sent) and len(sent) >= 1.5 * 250
    assert trial.thrusts.max() > 20.0  # the controller commanded a takeoff


@pytest.mark.parametrize('condition, angle, at_least_deg', [
    ('off', 'pitch', 25.0), ('pitch_only', 'yaw', 40.0)])
def test_without_a_loop_the_paper_s_dive_and_spin_appear(condition, angle, at_least_deg):
    trial = fly(condition, duration_s=2.5, seed=0, control=PAPER)
    window = trial.after_liftoff() & (trial.t <= trial.liftoff_t + 1.5)
    assert np.abs(getattr(trial, angle)[window]).max() >= at_least_deg


@pytest.mark.slow
def test_the_hover_mission_offline_climbs_holds_lands_and_disarms():
    trial = fly('pitch_yaw', 12.0, seed=7, control={'mission': 'hover'})
    status = trial.controller.status
    assert status.phase == Phase.DISARMED and status.reason.startswith('landed: touched down')
    liftoff = trial.liftoff_t
    touchdown = (status.touchdown_stamp_ns - trial.controller._takeoff_stamp_ns) * 1e-9
    near = np.nonzero(np.abs(trial.height - 1.0) <= 0.05)[0]
    assert trial.t[near[0]] - liftoff <= 4.0
    hold = (trial.t >= trial.t[near[0]]) & (trial.t <= trial.t[near[0]] + 3.0)
    assert np.sqrt(np.mean((trial.height[hold] - 1.0) ** 2)) <= 0.05
    flight = (trial.t >= liftoff + 1.0) & (trial.t <= touchdown)
    assert np.abs(trial.roll[flight]).max() <= 2.0
    assert np.abs(trial.pitch[flight]).max() <= 2.0
    assert np.abs(trial.yaw[flight]).max() <= 5.0
    assert trial.thrusts[-1].max() == 0.0


@pytest.mark.slow
def test_the_feet_do_not_chatter_in_a_hover_with_slow_sensors_and_joints():
    """A robot with 7 ms of IMU and 8 ms of joint latency, flown as issue 12's campaign flew
    its trial 6 in P1: at the old 15 Hz rate filter the pitch loop swung its feet +-10 deg at
    about 23 Hz; at the default it does not. (In P0 neither filter makes it chatter.)"""
    from jethr2_trials import campaign, uncertainty
    from jethr2_trials.analysis import standing_time_s
    plant = uncertainty.plant_parameters(uncertainty.draw(3, 6, 1.0))
    assert plant['imu_latency_s'] > 0.006 and plant['joint_latency_s'] > 0.008
    steps = {}
    for hz in (15.0, None):
        control = {**campaign.Campaign(1, 3, 'hover').controller_parameters(),
                   **({'rate_filter_hz': hz} if hz else {})}
        trial = fly('pitch_yaw', standing_time_s(control) + 6.0,
                    seed=uncertainty.trial_seed(3, 6), posture=PAPER_POSTURE, plant=plant,
                    control=control, standing_s=0.0)
        hover = (trial.t > trial.liftoff_t + 3.0) & (trial.t < trial.liftoff_t + 5.0)
        steps[hz] = np.percentile(np.abs(np.diff(trial.foot_left[hover])), 95)
    assert steps[15.0] > 2.0 and steps[None] < 1.0


@pytest.mark.slow
def test_the_paper_build_re_balanced_20_mm_back_meets_issue_11():
    """As shipped, its CoM 36 mm ahead is more than the fans can trim at hover thrust
    (tvc_controller's balance warning): it drifts and tips over on touchdown. With the CoM
    20 mm further back, seed 7 meets every hover criterion (README, "The paper build")."""
    from jethr2_sim.physics import BUILDS
    from jethr2_trials.analysis import compute_metrics, standing_time_s
    from jethr2_trials.success import RULES
    shipped = BUILDS['paper']['com_offset_m']
    assert shipped == [0.036, 0.0, 0.0]
    control = {'mission': 'hover', 'hover_height_m': 1.0, 'hover_time_s': 3.0}
    trial = fly('pitch_yaw', standing_time_s(control) + 12.0, seed=7, control=control,
                plant={'build': 'paper', 'com_offset_m': [shipped[0] - 0.020, 0.0, 0.0]},
                standing_s=0.0)
    metrics = compute_metrics(trial.recording(), 12.0, 1.0, 3.0)
    metrics['failsafes'] = trial.controller.status.counters['failsafes']
    assert RULES['hover'].check(metrics) is None, metrics
    assert trial.controller.attitude.trim.balance(shipped[0]).warning() is not None
