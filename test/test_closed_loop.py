"""The paper's strategy against the plant, without ROS (jethr2_sim.offline): the issue's
flight acceptance with as-built disturbances, quickly, for several seeds."""
import numpy as np
import pytest

from jethr2_sim.offline import fly


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_both_loops_fly_stably(seed):
    trial = fly('pitch_yaw', duration_s=3.0, seed=seed)
    assert trial.liftoff_t is not None and trial.liftoff_t < 1.0
    after = trial.after_liftoff()
    within_2s = after & (trial.t <= trial.liftoff_t + 2.0)
    assert trial.height[within_2s].max() >= 1.0
    assert np.abs(trial.pitch[after]).max() <= 5.0
    assert np.abs(trial.yaw[after]).max() <= 10.0
