"""compute_metrics' judged windows on a synthetic trial: the sample at a window's very end
counts, though the offline loop's summed clock puts it a hair past the end; the next
sample does not."""
import math

import numpy as np
import pytest

from jethr2_trials.analysis import CLIMB_WINDOW_S, Series, Trial, compute_metrics

PERIOD_S = 0.004  # the IMU's 250 Hz grid
# the clock summed period by period, as the offline loop keeps it: sample 600 lies
# 2.0000000000000013 s after sample 100, the liftoff
CLOCK_S = np.cumsum(np.full(800, PERIOD_S)) - PERIOD_S
LIFTOFF = 100
WINDOW_END = LIFTOFF + round(CLIMB_WINDOW_S / PERIOD_S)


def trial_with_yaw_spike(spike):
    """Takeoff at 0, climbing from sample LIFTOFF, level but for 20 deg of yaw at sample
    spike."""
    t = CLOCK_S
    height = np.where(t >= t[LIFTOFF], 0.02 + (t - t[LIFTOFF]), 0.0)
    attitude = np.zeros((len(t), 3))
    attitude[spike, 2] = math.radians(20.0)
    return Trial(Series(t, attitude), 'ground_truth', Series(t, height),
                 Series(np.array([0.0]), np.full((1, 4), 48.0)),
                 Series(np.zeros(0), np.zeros((0, 2))), Series(np.zeros(0), np.zeros(0)))


@pytest.mark.parametrize('spike, counted', [(WINDOW_END, True), (WINDOW_END + 1, False)])
def test_the_climb_window_ends_at_its_last_sample_and_not_after(spike, counted):
    assert CLOCK_S[WINDOW_END] - CLOCK_S[LIFTOFF] > CLIMB_WINDOW_S  # the hair past the end
    metrics = compute_metrics(trial_with_yaw_spike(spike), 3.0)
    assert metrics['liftoff_time_s'] == pytest.approx(CLOCK_S[LIFTOFF])
    assert metrics['yaw_abs_max_within_2s_deg'] == pytest.approx(20.0 if counted else 0.0)
    assert metrics['yaw_max_deg'] == pytest.approx(20.0)  # the whole flight sees it either way
