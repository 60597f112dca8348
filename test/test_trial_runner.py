"""takeoff_trial's judgement of the recorder's reports, without processes."""
from jethr2_trials.takeoff_trial import unchanged_for_s


def test_counts_are_unchanged_from_the_first_of_the_equal_reports_that_end_them():
    reports = [(0.0, {'imu': 1}), (0.5, {'imu': 2}), (1.0, {'imu': 3}), (1.5, {'imu': 3}),
               (2.0, {'imu': 3})]
    assert unchanged_for_s(reports) == 1.0
    assert unchanged_for_s(reports[:3]) == 0.0
    assert unchanged_for_s([]) == 0.0


def test_counts_that_move_again_start_their_stillness_over():
    """A repair that lands after a pause in the counts (samples held behind a lost one)."""
    still = [(t * 0.5, {'range': 225}) for t in range(6)]
    repaired = still + [(3.0, {'range': 372}), (3.5, {'range': 372})]
    assert unchanged_for_s(still) == 2.5
    assert unchanged_for_s(repaired) == 0.5
